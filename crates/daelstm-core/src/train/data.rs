//! Training data: clips of a dataset turned into normalised feature matrices, split into training
//! and validation parts.

use std::sync::Arc;

use ndarray::{Array2, s};

use crate::dataset::numpy_random::RandomState;
use crate::dataset::{DataSpec, DatasetKind, H36M_ACTIONS, H36M_TRAIN_SUBJECTS};
use crate::error::{Error, Result};
use crate::features::{Normalizer, RootMotion, RootTrack, Scaling};
use crate::skeleton::Skeleton;
use crate::steering::Steering;

/// Share of each clip (Human3.6M, CMU) or of the files (BVH) held out for validation.
pub const VALIDATION_SHARE: f64 = 0.1;

/// Which of `files` BVH files (those sharing the first file's channel layout and rate, in path
/// order) [`TrainData::load`] holds out for validation with `seed`: a tenth, at least one, never
/// all. `daelstm score` tests on the same files.
pub fn bvh_validation(files: usize, seed: u32) -> Vec<usize> {
    let mut rng = RandomState::new(seed);
    let n_valid = ((files as f64 * VALIDATION_SHARE).round() as usize).max(1);
    let mut order: Vec<usize> = (0..files).collect();
    // Fisher-Yates with our numpy-compatible generator: the split is reproducible.
    for i in (1..order.len()).rev() {
        order.swap(i, rng.randint(0, i as i64 + 1) as usize);
    }
    order[..n_valid.min(files.saturating_sub(1))].to_vec()
}

/// Normalised clips, ready for batching.
#[derive(Clone, Debug)]
pub struct TrainData {
    /// The skeleton every clip shares.
    pub skeleton: Arc<Skeleton>,
    /// Frame rate after resampling.
    pub fps: f64,
    /// How the root's horizontal position is given to the model: as steps for BVH takes, which
    /// each start somewhere else in the room; as recorded for the exp-map datasets (their
    /// protocols do so).
    pub root: RootMotion,
    /// Statistics of the training frames (encoded by `root`).
    pub normalizer: Normalizer,
    /// Training clips, `[frames, features]`.
    pub train: Vec<Array2<f32>>,
    /// Validation clips, `[frames, features]`.
    pub valid: Vec<Array2<f32>>,
    /// What was used, for logs and checkpoints.
    pub description: String,
    /// The only actions trained on ([`DataSpec::actions`]); empty for all.
    pub actions: Vec<String>,
    /// The actions whose one-hot each frame carries ([`DataSpec::action_input`]), in column
    /// order; empty for none.
    pub action_input: Vec<String>,
}

impl TrainData {
    /// Loads `spec`. Human3.6M: the training subjects (S1 S6 S7 S8 S9 S11) at 25 fps, the last
    /// tenth of every clip for validation, so that every action is validated and S5 stays unseen.
    /// CMU: the `train` split, likewise. BVH: every file with the first file's skeleton, resampled
    /// to `fps` when given, a tenth of the files (at least one) drawn with `seed` for validation;
    /// a single file validates on its last tenth. With `steer` (BVH only), a steerable model's
    /// data: the root in its facing, a control per frame, and each clip's last
    /// [`Steering::horizon`] frames left out, for they have no future to read a control from.
    /// [`DataSpec::actions`] keeps those actions' clips; [`DataSpec::action_input`] appends each
    /// clip's action as a one-hot after the channels ([`crate::action`]).
    pub fn load(
        spec: &DataSpec,
        fps: Option<f64>,
        scaling: Scaling,
        seed: u32,
        steer: bool,
    ) -> Result<Self> {
        let index = spec.index()?;
        let clips: Vec<_> = index
            .clips
            .iter()
            .filter(|c| match spec.kind {
                DatasetKind::H36m => H36M_TRAIN_SUBJECTS
                    .iter()
                    .any(|s| c.subject == format!("S{s}")),
                DatasetKind::CmuExpmap => c.subject == "train",
                DatasetKind::Bvh => true,
            })
            .filter(|c| spec.actions.is_empty() || spec.actions.contains(&c.action))
            .collect();
        if !spec.actions.is_empty() {
            if spec.kind == DatasetKind::Bvh {
                return Err(Error::invalid(
                    "--actions",
                    "BVH files name no action: put each action's takes in a folder of its own",
                ));
            }
            let known: Vec<&str> = index.clips.iter().map(|c| c.action.as_str()).collect();
            if let Some(bad) = spec.actions.iter().find(|a| !known.contains(&a.as_str())) {
                let mut names = known.clone();
                names.sort();
                names.dedup();
                return Err(Error::invalid(
                    "--actions",
                    format!(
                        "no `{bad}` clips in {}: the actions are {}",
                        spec.dir.display(),
                        names.join(", ")
                    ),
                ));
            }
        }
        let target_fps = match spec.kind {
            DatasetKind::H36m => Some(fps.unwrap_or(25.0)),
            _ => fps,
        };
        let mut motions = Vec::with_capacity(clips.len());
        for clip in &clips {
            let m = index.load(clip)?;
            motions.push(match target_fps {
                Some(f) => m.resample(f)?,
                None => m,
            });
        }
        let first = motions.first().ok_or_else(|| {
            Error::invalid(spec.dir.display().to_string(), "no training clips found")
        })?;
        let (skeleton, rate) = (first.skeleton.clone(), first.fps);
        // Bandai's clips, for one, come with slightly different offsets but one channel layout.
        let fits = |m: &crate::motion::Motion| m.skeleton.same_layout(&skeleton) && m.fps == rate;
        let skipped = motions.iter().filter(|m| !fits(m)).count();
        // The first skipped clip, and how it differs, so that a mixed folder is told apart.
        let first_skipped = motions
            .iter()
            .zip(&clips)
            .find(|(m, _)| !fits(m))
            .map(|(m, c)| {
                let why = skeleton
                    .layout_difference(&m.skeleton)
                    .unwrap_or_else(|| format!("{} fps against {rate}", m.fps));
                format!("{}: {why}", c.path.display())
            });
        let kept: Vec<bool> = motions.iter().map(fits).collect();
        let mut flags = kept.iter();
        motions.retain(|_| *flags.next().expect("a flag per motion"));
        let clip_actions: Vec<&str> = clips
            .iter()
            .zip(&kept)
            .filter(|(_, k)| **k)
            .map(|(c, _)| c.action.as_str())
            .collect();
        let action_input: Vec<String> = match (spec.action_input, spec.kind) {
            (false, _) => Vec::new(),
            (true, DatasetKind::Bvh) => {
                return Err(Error::invalid(
                    "--action-input",
                    "BVH files name no action: it needs Human3.6M or CMU exp-map data",
                ));
            }
            (true, DatasetKind::H36m) => H36M_ACTIONS.map(String::from).to_vec(),
            (true, DatasetKind::CmuExpmap) => {
                let mut names: Vec<String> = index.clips.iter().map(|c| c.action.clone()).collect();
                names.sort();
                names.dedup();
                names
            }
        };

        let root = match (spec.kind, steer) {
            (DatasetKind::Bvh, true) => {
                let first = motions.first().expect("the first clip fits");
                RootMotion::Facing(Steering::new(&skeleton, rate, first.frames.view())?)
            }
            (_, true) => {
                return Err(Error::invalid(
                    "--control",
                    "steering needs BVH takes (bvh:DIR), whose root travels",
                ));
            }
            (DatasetKind::Bvh, false) => RootMotion::Steps,
            _ => RootMotion::Absolute,
        };
        let future = match root {
            RootMotion::Facing(s) => s.horizon,
            _ => 0,
        };
        let (train_frames, valid_frames): (Vec<Array2<f64>>, Vec<Array2<f64>>) = match spec.kind {
            DatasetKind::Bvh => {
                let valid = bvh_validation(motions.len(), seed);
                let (mut t, mut v) = (Vec::new(), Vec::new());
                for (i, m) in motions.into_iter().enumerate() {
                    let frames = root.encode(&m.skeleton, m.frames.view());
                    let keep = frames.nrows().saturating_sub(future);
                    let frames = frames.slice(s![..keep, ..]).to_owned();
                    if valid.contains(&i) {
                        v.push(frames)
                    } else {
                        t.push(frames)
                    }
                }
                if v.is_empty() {
                    // One file has none to spare: its last tenth validates, as on Human3.6M.
                    t.into_iter().map(|f| split_tail(&f)).unzip()
                } else {
                    (t, v)
                }
            }
            _ => {
                let mut split = Vec::with_capacity(motions.len());
                for (m, action) in motions.iter().zip(&clip_actions) {
                    split.push(match action_input.is_empty() {
                        true => split_tail(&m.frames),
                        false => {
                            let one_hot = crate::action::one_hot(&action_input, action)?;
                            split_tail(&crate::action::append(m.frames.view(), &one_hot))
                        }
                    });
                }
                split.into_iter().unzip()
            }
        };
        let views: Vec<_> = train_frames.iter().map(|f| f.view()).collect();
        let near_lock = crate::features::vector_joints(&skeleton, &views);
        let normalizer =
            Normalizer::fit_joints(scaling, &views, &skeleton.euler_columns(), &near_lock)?;
        let features = |frames: &[Array2<f64>]| -> Result<Vec<Array2<f32>>> {
            frames
                .iter()
                .map(|f| normalizer.normalize(f.view()))
                .collect()
        };
        let (train, valid) = (features(&train_frames)?, features(&valid_frames)?);
        let near_lock: Vec<&str> = near_lock
            .iter()
            .map(|&(j, ..)| skeleton.joints()[j].name.as_str())
            .collect();
        let description = format!(
            "{} ({:?}{}), {} training and {} validation clips at {rate} fps, {} features of {}{}{}{}{}",
            spec.dir.display(),
            spec.kind,
            match spec.actions.as_slice() {
                [] => String::new(),
                a => format!(": {}", a.join(", ")),
            },
            train.len(),
            valid.len(),
            normalizer.feature_dim(),
            normalizer.frame_dim(),
            match (root, action_input.is_empty()) {
                (RootMotion::Steps, _) => ", horizontal positions as steps",
                (RootMotion::Facing(_), _) => ", the root in its facing, with controls",
                (_, false) => ", the action's one-hot beside each frame",
                _ => "",
            },
            match near_lock.as_slice() {
                [] => String::new(),
                names => format!(
                    "; {} near gimbal lock, read as rotation vectors",
                    names.join(", ")
                ),
            },
            match (skipped, first_skipped) {
                (1, Some(first)) =>
                    format!("; 1 clip of another skeleton or rate skipped ({first})"),
                (n, Some(first)) => format!(
                    "; {n} clips of another skeleton or rate than the first skipped (first {first})"
                ),
                _ => String::new(),
            },
            index
                .copies_note(&spec.actions)
                .map_or(String::new(), |n| format!("; {n}"))
        );
        Ok(TrainData {
            skeleton,
            fps: rate,
            root,
            normalizer,
            train,
            valid,
            description,
            actions: spec.actions.clone(),
            action_input,
        })
    }

    /// The model features of a steerable model's controls and of an action input (none for
    /// other models): what a rollout reads from the data or the engine, not its own prediction.
    pub fn control_features(&self) -> Vec<usize> {
        let channels = self.skeleton.num_channels();
        (0..self.normalizer.feature_dim())
            .filter(|&k| self.normalizer.kept[k] >= channels)
            .collect()
    }

    /// The model features the posture term reads: every joint's rotation, the root's included,
    /// so that a leaning body pays as a straightening leg does. No position, where the body goes,
    /// and no control or action input.
    pub fn posture_features(&self) -> Vec<usize> {
        let skeleton = &self.skeleton;
        let positions: Vec<usize> = (0..skeleton.len())
            .flat_map(|j| skeleton.position_columns(j).into_iter().flatten())
            .collect();
        (0..self.normalizer.feature_dim())
            .filter(|&k| {
                let d = self.normalizer.kept[k];
                d < skeleton.num_channels() && !positions.contains(&d)
            })
            .collect()
    }

    /// Every training frame as one `[frames, features]` matrix (the D-AE ignores time).
    pub fn train_poses(&self) -> Array2<f32> {
        stack(&self.train)
    }

    /// The training clips as recorded full frames again (f32 features decoded, each joint's
    /// steps integrated from its offset): what range checks of a rollout compare with.
    pub fn train_frames(&self) -> Result<Vec<Array2<f64>>> {
        self.train
            .iter()
            .map(|clip| {
                let mut frames = self.normalizer.denormalize(clip.view())?;
                // Steps keep no place in the room, so each joint's steps start from its offset:
                // from zero, Bandai-Namco's joints, which give their offsets as position
                // channels, would fold onto one vertical line.
                let mut rest = Array2::zeros((1, frames.ncols()));
                let joints = self.skeleton.joints().iter().enumerate();
                for (j, joint) in joints.filter(|_| self.root == RootMotion::Steps) {
                    for (axis, c) in self.skeleton.position_columns(j).into_iter().enumerate() {
                        if let Some(c) = c {
                            rest[[0, c]] = joint.offset[axis];
                        }
                    }
                }
                let mut track = RootTrack::after(self.root, &self.skeleton, rest.view());
                for mut frame in frames.outer_iter_mut() {
                    track.decode(frame.as_slice_mut().expect("a fresh array is contiguous"));
                }
                let channels = self.skeleton.num_channels();
                Ok(frames.slice(s![.., ..channels]).to_owned())
            })
            .collect()
    }

    /// Every validation frame as one matrix.
    pub fn valid_poses(&self) -> Array2<f32> {
        stack(&self.valid)
    }
}

/// A clip's first nine tenths for training and its last tenth for validation.
fn split_tail(frames: &Array2<f64>) -> (Array2<f64>, Array2<f64>) {
    let n = frames.nrows();
    let cut = n - (n as f64 * VALIDATION_SHARE) as usize;
    (
        frames.slice(s![..cut, ..]).to_owned(),
        frames.slice(s![cut.., ..]).to_owned(),
    )
}

fn stack(clips: &[Array2<f32>]) -> Array2<f32> {
    let views: Vec<_> = clips.iter().map(|c| c.view()).collect();
    ndarray::concatenate(ndarray::Axis(0), &views).expect("clips share the feature width")
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Human3.6M's layout over `frames` frames in which every channel moves, normalised as
    /// training does: what tests of the posture term read.
    pub(crate) fn h36m_layout(frames: usize) -> TrainData {
        let skeleton = Skeleton::h36m();
        let channels = skeleton.num_channels();
        let clip =
            Array2::from_shape_fn((frames, channels), |(t, c)| ((t * 7 + c * 3) % 11) as f64);
        let normalizer = Normalizer::fit(Scaling::MeanStd, &[clip.view()]).unwrap();
        let train = vec![normalizer.normalize(clip.view()).unwrap()];
        TrainData {
            skeleton: Arc::new(skeleton),
            fps: 25.0,
            root: RootMotion::Absolute,
            normalizer,
            train,
            valid: Vec::new(),
            description: "moving frames".into(),
            actions: Vec::new(),
            action_input: Vec::new(),
        }
    }

    /// The posture term reads the root's rotation, exp-map columns 3 to 5 of Human3.6M's
    /// frames, beside the other joints', and none of its position columns 0 to 2.
    #[test]
    fn posture_features_hold_the_roots_rotation_and_no_position() {
        let data = h36m_layout(12);
        let read: Vec<usize> = data
            .posture_features()
            .iter()
            .map(|&k| data.normalizer.kept[k])
            .collect();
        assert_eq!(read[..3], [3, 4, 5]);
        assert_eq!(read.len(), data.normalizer.feature_dim() - 3);
        assert!(read.iter().all(|d| *d >= 3));
    }

    /// Bandai-Namco's take as training frames again keeps its figure: every joint lies where
    /// the recorded take has it, relative to the travelling `Hips`, to f32 precision.
    #[test]
    fn training_frames_of_steps_keep_every_joints_place() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/bandai2");
        let spec: DataSpec = format!("bvh:{dir}").parse().unwrap();
        let data = TrainData::load(&spec, None, Scaling::MinMax, 1, false).unwrap();
        assert_eq!(data.root, RootMotion::Steps);
        let recorded =
            crate::io::bvh::load_bvh(format!("{dir}/dataset-2_walk_normal_008.bvh")).unwrap();
        let frames = &data.train_frames().unwrap()[0];
        let hips = data.skeleton.body_root();
        let relative = |f: ndarray::ArrayView1<f64>| {
            let p = crate::fk::pose(&data.skeleton, f);
            // The body from the Hips down; `joint_Root` stays at the origin the steps forgot.
            p.iter()
                .skip(hips)
                .map(|q| q.0 - p[hips].0)
                .collect::<Vec<_>>()
        };
        let mut worst = 0.0f64;
        for (a, b) in frames.outer_iter().zip(recorded.frames.outer_iter()) {
            for (x, y) in relative(a).into_iter().zip(relative(b)) {
                worst = worst.max((x - y).length());
            }
        }
        // The figure is about 170 units tall; folded onto a line, joints move by tens.
        assert!(worst < 0.05, "a joint moved by {worst}");
    }
}
