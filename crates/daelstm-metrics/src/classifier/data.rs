//! The classifier's data: clip labels, motion features (positions and velocities), their mirror
//! image, and the split into training, validation and held-out clips.

use std::sync::Arc;

use daelstm_core::dataset::{DataSpec, DatasetKind, H36M_TEST_SUBJECT, H36M_TRAIN_SUBJECTS};
use daelstm_core::features::{Normalizer, RootMotion, Scaling};
use daelstm_core::fk::pose;
use daelstm_core::train::data::{TrainData, VALIDATION_SHARE};
use daelstm_core::{Error, Result, Skeleton};
use ndarray::{Array2, ArrayView2, s};

use crate::body::{Relative, default_joints, relative_positions};

/// Seconds of motion the classifier sees at once.
pub const WINDOW_SECONDS: f64 = 2.0;

/// Per frame: every scored joint's position in the body root's frame, the same positions'
/// velocities, and the root's velocity in its own frame (all per second). The positions are the
/// pose whatever the heading; the velocities tell motion from a held pose (a frozen mid-stride
/// pose is not walking) and walking from standing, without saying where the walk goes.
pub fn motion_features(
    skeleton: &Skeleton,
    frames: ArrayView2<f64>,
    fps: f64,
) -> Result<Array2<f64>> {
    let root = skeleton.body_root();
    let joints = default_joints(skeleton);
    let rel = relative_positions(skeleton, frames, root, Relative::RootFrame)?;
    let world: Vec<_> = frames
        .outer_iter()
        .map(|f| pose(skeleton, f)[root])
        .collect();
    let (n, k) = (frames.nrows(), joints.len() * 3);
    let mut out = Array2::zeros((n, 2 * k + 3));
    for t in 0..n {
        // Frame 0 has no predecessor: it takes the velocity into frame 1.
        let (a, b) = if t == 0 {
            (0, 1.min(n - 1))
        } else {
            (t - 1, t)
        };
        for (i, &j) in joints.iter().enumerate() {
            for d in 0..3 {
                out[[t, 3 * i + d]] = rel[[t, j, d]];
                out[[t, k + 3 * i + d]] = (rel[[b, j, d]] - rel[[a, j, d]]) * fps;
            }
        }
        let v = world[b].1.inverse() * (world[b].0 - world[a].0) * fps;
        for d in 0..3 {
            out[[t, 2 * k + d]] = v[d];
        }
    }
    Ok(out)
}

/// Left and right swapped in [`motion_features`]: the same action seen in a mirror, which
/// doubles the styles the classifier learns from (an actor who smokes with the left hand).
struct Mirror {
    /// The feature column each column takes its value from.
    source: Vec<usize>,
    /// Columns whose sign flips: the lateral axis of every position and velocity.
    flip: Vec<usize>,
}

impl Mirror {
    /// `None` when a joint's partner is missing or the body has no left and right.
    fn of(skeleton: &Skeleton) -> Option<Mirror> {
        let joints = default_joints(skeleton);
        let names: Vec<&str> = joints
            .iter()
            .map(|&j| skeleton.joints()[j].name.as_str())
            .collect();
        let swap = |n: &str| {
            for (a, b) in [
                ("Left", "Right"),
                ("left", "right"),
                ("Right", "Left"),
                ("right", "left"),
            ] {
                if n.contains(a) {
                    return n.replacen(a, b, 1);
                }
            }
            n.to_string()
        };
        let partner: Vec<usize> = names
            .iter()
            .map(|n| names.iter().position(|m| *m == swap(n)))
            .collect::<Option<_>>()?;
        // The lateral axis: where a left joint and its partner differ most in the rest pose.
        let pair = (0..joints.len()).find(|&i| partner[i] != i)?;
        let rest = |j: usize| skeleton.rest_position(j);
        let d = (rest(joints[pair]) - rest(joints[partner[pair]]))
            .abs()
            .to_array();
        let axis = (0..3).max_by(|&a, &b| d[a].total_cmp(&d[b]))?;
        let k = joints.len() * 3;
        let mut source: Vec<usize> = (0..2 * k + 3).collect();
        let mut flip = Vec::new();
        for block in [0, k] {
            for (i, &p) in partner.iter().enumerate() {
                for a in 0..3 {
                    source[block + 3 * i + a] = block + 3 * p + a;
                }
                flip.push(block + 3 * i + axis);
            }
        }
        flip.push(2 * k + axis);
        Some(Mirror { source, flip })
    }

    fn apply(&self, features: &Array2<f64>) -> Array2<f64> {
        let mut out = features.select(ndarray::Axis(1), &self.source);
        for &c in &self.flip {
            out.column_mut(c).mapv_inplace(|v| -v);
        }
        out
    }
}

/// The class of a clip: its action for Human3.6M and CMU; for BVH files, the content of a
/// Bandai-Namco name (`dataset-1_{content}_{style}_{take}`), else the folder the file is in.
pub fn label_of(kind: DatasetKind, clip: &daelstm_core::dataset::Clip) -> Option<String> {
    match kind {
        DatasetKind::H36m | DatasetKind::CmuExpmap => Some(clip.action.clone()),
        DatasetKind::Bvh => {
            let parts: Vec<&str> = clip.action.split('_').collect();
            if parts.len() == 4 && parts[0].starts_with("dataset-") {
                Some(parts[1].to_string())
            } else {
                (!clip.subject.is_empty()).then(|| clip.subject.clone())
            }
        }
    }
}

/// Labelled clips of a dataset, as [`motion_features`], split into training and held-out clips.
pub struct LabelledData {
    /// Class names, sorted.
    pub classes: Vec<String>,
    /// The skeleton of every clip.
    pub skeleton: Arc<Skeleton>,
    /// Frame rate after resampling.
    pub fps: f64,
    /// `(class, features)` of the training clips, each after its mirror image.
    pub train: Vec<(usize, Array2<f64>)>,
    /// `(class, features)` of the held-out clips: Human3.6M's test subject S5, CMU's `test` split,
    /// or every fifth file of each BVH class (at least one of a class with two or more).
    pub held_out: Vec<(usize, Array2<f64>)>,
    /// What was used.
    pub description: String,
    /// Statistics of the training clips' full frames.
    pub frame_normalizer: Normalizer,
    /// Statistics of the training clips' features.
    pub features_normalizer: Normalizer,
}

impl LabelledData {
    /// Loads and labels `spec` at `fps` (Human3.6M: 25 fps unless given; others: the files' own).
    pub fn load(spec: &DataSpec, fps: Option<f64>) -> Result<Self> {
        let index = spec.index()?;
        let rate = match spec.kind {
            DatasetKind::H36m => Some(fps.unwrap_or(25.0)),
            _ => fps,
        };
        let mut labelled = Vec::new();
        for clip in &index.clips {
            let Some(label) = label_of(spec.kind, clip) else {
                continue;
            };
            let held_out = match spec.kind {
                DatasetKind::H36m => {
                    if clip.subject == format!("S{H36M_TEST_SUBJECT}") {
                        true
                    } else if H36M_TRAIN_SUBJECTS
                        .iter()
                        .any(|s| clip.subject == format!("S{s}"))
                    {
                        false
                    } else {
                        continue;
                    }
                }
                DatasetKind::CmuExpmap => clip.subject == "test",
                DatasetKind::Bvh => false, // decided per class below
            };
            let m = index.load(clip)?;
            let m = match rate {
                Some(f) => m.resample(f)?,
                None => m,
            };
            labelled.push((label, held_out, m));
        }
        let Some((_, _, first)) = labelled.first() else {
            return Err(Error::invalid(
                spec.dir.display().to_string(),
                "no labelled clips: BVH files need Bandai-Namco names or one folder per class",
            ));
        };
        let (skeleton, fps) = (first.skeleton.clone(), first.fps);
        labelled.retain(|(_, _, m)| m.skeleton.same_layout(&skeleton) && m.fps == fps);
        let mut classes: Vec<String> = labelled.iter().map(|(l, _, _)| l.clone()).collect();
        classes.sort();
        classes.dedup();
        if spec.kind == DatasetKind::Bvh {
            for class in &classes {
                let members: Vec<usize> = (0..labelled.len())
                    .filter(|&i| &labelled[i].0 == class)
                    .collect();
                let mut any = false;
                for (k, &i) in members.iter().enumerate() {
                    if k % 5 == 4 {
                        labelled[i].1 = true;
                        any = true;
                    }
                }
                if !any && members.len() >= 2 {
                    labelled[*members.last().expect("two members")].1 = true;
                }
            }
        }
        let (mut train, mut held_out) = (Vec::new(), Vec::new());
        let frames: Vec<_> = labelled
            .iter()
            .filter(|(_, held, _)| !held)
            .map(|(_, _, m)| m.frames.view())
            .collect();
        let frame_normalizer = Normalizer::fit(Scaling::MeanStd, &frames)?;
        let mirror = Mirror::of(&skeleton);
        for (label, held, m) in &labelled {
            let class = classes.binary_search(label).expect("a listed class");
            let features = motion_features(&skeleton, m.frames.view(), fps)?;
            if *held {
                held_out.push((class, features));
            } else {
                if let Some(mirror) = &mirror {
                    train.push((class, mirror.apply(&features)));
                }
                train.push((class, features));
            }
        }
        let description = format!(
            "{} ({:?}), {} classes, {} training and {} held-out clips at {fps} fps{}",
            spec.dir.display(),
            spec.kind,
            classes.len(),
            train.len(),
            held_out.len(),
            index
                .copies_note(&[])
                .map_or(String::new(), |n| format!("; {n}"))
        );
        let views: Vec<_> = train
            .iter()
            .map(|(_, f): &(usize, Array2<f64>)| f.view())
            .collect();
        let features_normalizer = Normalizer::fit(Scaling::MeanStd, &views)?;
        Ok(LabelledData {
            frame_normalizer,
            features_normalizer,
            classes,
            skeleton,
            fps,
            train,
            held_out,
            description,
        })
    }
}

impl LabelledData {
    /// The training clips as the training loop takes them: features normalised by the statistics
    /// of the training clips, the last tenth of each clip for validation.
    pub fn train_data(&self) -> Result<TrainData> {
        let normalizer = &self.features_normalizer;
        let (mut train, mut valid) = (Vec::new(), Vec::new());
        for (_, f) in &self.train {
            let cut = f.nrows() - (f.nrows() as f64 * VALIDATION_SHARE) as usize;
            train.push(normalizer.normalize(f.slice(s![..cut, ..]))?);
            valid.push(normalizer.normalize(f.slice(s![cut.., ..]))?);
        }
        Ok(TrainData {
            skeleton: self.skeleton.clone(),
            fps: self.fps,
            // The classifier's own features place the body in its root's frame already.
            root: RootMotion::Absolute,
            normalizer: self.frame_normalizer.clone(),
            train,
            valid,
            description: self.description.clone(),
            actions: Vec::new(),
            action_input: Vec::new(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use daelstm_core::dataset::Clip;
    use std::path::PathBuf;

    #[test]
    fn features_ignore_where_the_take_was_recorded() {
        let m = crate::fixture("cmu/131_01.bvh");
        let frames = m.frames.slice(s![..60, ..]);
        let f = motion_features(&m.skeleton, frames, m.fps).unwrap();
        assert_eq!(f.ncols(), default_joints(&m.skeleton).len() * 6 + 3);
        // The root's position channels shifted by a constant: the same features.
        let mut moved = frames.to_owned();
        let root = m.skeleton.channel_range(0).start;
        moved
            .slice_mut(s![.., root..root + 3])
            .mapv_inplace(|v| v + 250.0);
        let g = motion_features(&m.skeleton, moved.view(), m.fps).unwrap();
        assert!((&f - &g).iter().all(|d| d.abs() < 1e-6));
        // The walk travels; a frozen frame does not.
        let speed = |f: &Array2<f64>, t: usize| {
            let n = f.ncols();
            f.slice(s![t, n - 3..])
                .iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
        };
        assert!(speed(&f, 30) > 1.0, "{}", speed(&f, 30));
        let still = Array2::from_shape_fn((5, frames.ncols()), |(_, c)| frames[[0, c]]);
        let s = motion_features(&m.skeleton, still.view(), m.fps).unwrap();
        assert!(
            s.slice(s![.., 3 * default_joints(&m.skeleton).len()..])
                .iter()
                .all(|&v| v == 0.0)
        );
    }

    #[test]
    fn bandai_files_are_labelled_by_content() {
        let clip = |subject: &str, stem: &str| Clip {
            subject: subject.into(),
            action: stem.into(),
            subaction: 1,
            path: PathBuf::from(format!("{stem}.bvh")),
        };
        let label = |c| label_of(DatasetKind::Bvh, &c);
        assert_eq!(
            label(clip("data", "dataset-1_walk-left_tired_001")),
            Some("walk-left".into())
        );
        assert_eq!(label(clip("jumps", "take7")), Some("jumps".into()));
        assert_eq!(label(clip("", "take7")), None);
        assert_eq!(
            label_of(DatasetKind::H36m, &clip("S5", "walking")),
            Some("walking".into())
        );
    }
}
