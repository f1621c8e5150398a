//! Every metric of `daelstm score` over one group of test windows (an action): the predictor is
//! seeded with each window's seed frames, rolled out over the window's ground truth, and the
//! rollouts are scored against it metric by metric, each averaged over the windows.

use daelstm_core::{Error, Motion, Result, Skeleton};
use ndarray::{Array2, ArrayView2, Axis, concatenate, s};
use std::sync::Arc;

use crate::classifier::ActionClassifier;
use crate::dependency::{MainJoints, PAPER_HORIZONS_S, dependency_f1, horizon_frames};
use crate::energy::energy;
use crate::euler::{channel_errors, frame_errors, joint_channel_errors, joint_errors, to_euler};
use crate::mpjpe::mpjpe;
use crate::npss::{Spectrum, euler_features, npss_batch};
use crate::plausibility::{Checks, MotionRange};
use crate::position::cm_per_joint;

mod metric;
mod scores;
#[cfg(test)]
mod tests;

pub use metric::{ALL_METRICS, Metric};
pub use scores::{AtHorizons, CheckSecond, ClassAt, EnergySecond, GroupScore, JointScore};

/// One test window: where it is, its seed and the truth that follows.
#[derive(Clone, Debug)]
pub struct TestCase {
    /// Where the window is, e.g. `S5/walking_1@1087`.
    pub id: String,
    /// Seed full frames.
    pub seed: Array2<f64>,
    /// Ground-truth full frames after the seed. A group's windows may differ in length: each is
    /// scored up to its own last frame.
    pub target: Array2<f64>,
}

/// The windows of one group (an action), all of one skeleton and frame rate.
#[derive(Clone, Debug)]
pub struct WindowGroup {
    /// The group's label: the action, which is also the class the classifier should see.
    pub label: String,
    /// Where its windows come from (`S5`, a list of files ...).
    pub source: String,
    /// The windows.
    pub cases: Vec<TestCase>,
}

/// How one group is scored.
pub struct Evaluation<'a> {
    /// The skeleton of every frame.
    pub skeleton: Arc<Skeleton>,
    /// Frames per second of the windows.
    pub fps: f64,
    /// What to measure.
    pub metrics: &'a [Metric],
    /// Horizons in milliseconds at which per-frame errors are reported.
    pub horizons_ms: Vec<u32>,
    /// For [`Metric::Classifier`].
    pub classifier: Option<&'a ActionClassifier>,
    /// For [`Metric::Plausible`]: the bounds of the training motion.
    pub range: Option<&'a MotionRange>,
}

impl Evaluation<'_> {
    fn wants(&self, m: Metric) -> bool {
        self.metrics.contains(&m)
    }

    /// Whether the frames are exp-map data, on which the protocol's Euler-angle error applies. A
    /// BVH file's Euler channels are not the protocol's angles; they get [`channel_errors`].
    pub fn has_euler(&self) -> bool {
        (0..self.skeleton.len()).any(|j| {
            matches!(
                self.skeleton.rotation(j),
                daelstm_core::JointRotation::ExpMap(_)
            )
        })
    }

    /// Scores `method` on `group`. `predict(seeds, frames)` returns the predicted full frames of
    /// every seed: all windows are rolled out as one batch, as long as the longest. The errors
    /// at each frame average the windows that reach it; the measures over the whole horizon
    /// take the windows as long as the longest.
    pub fn score(
        &self,
        method: &str,
        group: &WindowGroup,
        predict: impl FnOnce(&[ArrayView2<f64>], usize) -> Result<Vec<Array2<f64>>>,
    ) -> Result<GroupScore> {
        let seeds: Vec<_> = group.cases.iter().map(|c| c.seed.view()).collect();
        let frames = group.cases.iter().map(|c| c.target.nrows()).max();
        let frames = frames.unwrap_or(0);
        let mut predictions = predict(&seeds, frames)?;
        for (p, c) in predictions.iter_mut().zip(&group.cases) {
            if p.ncols() == c.target.ncols() && p.nrows() > c.target.nrows() {
                *p = p.slice(s![..c.target.nrows(), ..]).to_owned();
            }
            if p.dim() != c.target.dim() {
                return Err(Error::invalid(
                    method,
                    format!(
                        "predicted {:?} frames for a {:?} window",
                        p.dim(),
                        c.target.dim()
                    ),
                ));
            }
        }
        let pairs: Vec<(&TestCase, &Array2<f64>)> = group.cases.iter().zip(&predictions).collect();
        if pairs.is_empty() || predictions.len() != group.cases.len() {
            return Err(Error::invalid(
                &group.label,
                format!(
                    "{} predictions for {} test windows",
                    predictions.len(),
                    group.cases.len()
                ),
            ));
        }
        let whole: Vec<(&TestCase, &Array2<f64>)> = pairs
            .iter()
            .copied()
            .filter(|(c, _)| c.target.nrows() == frames)
            .collect();
        let mean_curve = |per: Vec<Vec<f64>>| -> Vec<f64> {
            (0..frames)
                .map(|t| {
                    let reach = per.iter().filter_map(|v| v.get(t));
                    let (sum, n) = reach.fold((0.0, 0), |(s, n), e| (s + e, n + 1));
                    sum / n as f64
                })
                .collect()
        };
        let at = |unit: &str, per_frame: Vec<f64>| -> Result<AtHorizons> {
            let horizons: Vec<u32> = self
                .horizons_ms
                .iter()
                .copied()
                .filter(|&ms| (ms as f64 * self.fps / 1000.0).round() as usize <= frames)
                .collect();
            let values = crate::mpjpe::at_horizons_ms(&per_frame, self.fps, &horizons)?;
            let windows = horizons
                .iter()
                .map(|&ms| {
                    let f = crate::mpjpe::frame_at_ms(ms.into(), self.fps).unwrap_or(0);
                    pairs.iter().filter(|(c, _)| c.target.nrows() > f).count()
                })
                .collect();
            Ok(AtHorizons {
                unit: unit.into(),
                values,
                windows,
                per_frame,
            })
        };
        let sk = &*self.skeleton;
        // Both Euler measures read the same angles: convert each window once.
        let angles: Vec<(Array2<f64>, Array2<f64>)> =
            if (self.wants(Metric::Euler) || self.wants(Metric::Joints)) && self.has_euler() {
                pairs
                    .iter()
                    .map(|(c, p)| (to_euler(sk, c.target.view()), to_euler(sk, p.view())))
                    .collect()
            } else {
                Vec::new()
            };
        let euler = if self.wants(Metric::Euler) && !angles.is_empty() {
            let per = angles
                .iter()
                .map(|(g, p)| frame_errors(g.view(), p.view()))
                .collect();
            Some(at("rad", mean_curve(per))?)
        } else if self.wants(Metric::Euler) && !sk.euler_columns().is_empty() {
            let per = pairs
                .iter()
                .map(|(c, p)| channel_errors(sk, c.target.view(), p.view()))
                .collect();
            Some(at("rad, BVH channels", mean_curve(per))?)
        } else {
            None
        };
        // Per window, each joint's error: on the protocol's angles, or a BVH file's channels.
        let by_joint: Vec<Vec<(usize, Vec<f64>)>> = if !self.wants(Metric::Joints) {
            Vec::new()
        } else if !angles.is_empty() {
            angles
                .iter()
                .map(|(g, p)| joint_errors(sk, g.view(), p.view()))
                .collect()
        } else {
            pairs
                .iter()
                .map(|(c, p)| joint_channel_errors(sk, c.target.view(), p.view()))
                .collect()
        };
        let joints = if !by_joint.is_empty() && !by_joint[0].is_empty() {
            let mut per_joint: Vec<(usize, Vec<Vec<f64>>)> = Vec::new();
            for errors in by_joint {
                if per_joint.is_empty() {
                    per_joint = errors.iter().map(|(j, _)| (*j, Vec::new())).collect();
                }
                for ((_, all), (_, e)) in per_joint.iter_mut().zip(errors) {
                    all.push(e);
                }
            }
            let mut scores = Vec::new();
            for (j, per) in per_joint {
                let curve = at("rad", mean_curve(per))?;
                if curve.per_frame.iter().any(|&e| e > 0.0) {
                    scores.push(JointScore {
                        joint: sk.joints()[j].name.clone(),
                        values: curve.values,
                    });
                }
            }
            Some(scores)
        } else {
            None
        };
        let position = if self.wants(Metric::Mpjpe) {
            let (unit, per) = if self.has_euler() {
                let unit = if sk.same_layout(&Skeleton::h36m()) {
                    "mm"
                } else {
                    "skeleton units"
                };
                let per = pairs
                    .iter()
                    .map(|(c, p)| mpjpe(sk, c.target.view(), p.view()))
                    .collect::<Result<_>>()?;
                (unit, per)
            } else {
                let motion =
                    |f: &Array2<f64>| Motion::new(self.skeleton.clone(), self.fps, f.clone());
                let per = pairs
                    .iter()
                    .map(|(c, p)| cm_per_joint(&motion(&c.target)?, &motion(p)?))
                    .collect::<Result<_>>()?;
                ("cm/joint", per)
            };
            Some(at(unit, mean_curve(per))?)
        } else {
            None
        };
        let mut graphs = None;
        let f1 = if self.wants(Metric::F1) {
            let seconds: Vec<f64> = PAPER_HORIZONS_S
                .into_iter()
                .filter(|&s| (s * self.fps).round() as usize <= frames)
                .collect();
            let joints = MainJoints::for_skeleton(sk)?;
            let horizons = horizon_frames(&seconds, self.fps);
            let mut sums = vec![0.0; seconds.len()];
            for (c, p) in &whole {
                let scores = dependency_f1(sk, &joints, c.target.view(), p.view(), &horizons)?;
                if let (None, Some(last)) = (&graphs, scores.last()) {
                    graphs = Some((last.truth.clone(), last.pred.clone()));
                }
                for (sum, d) in sums.iter_mut().zip(scores) {
                    *sum += d.f1;
                }
            }
            Some(
                seconds
                    .into_iter()
                    .zip(sums)
                    .map(|(s, sum)| (s, sum / whole.len() as f64))
                    .collect(),
            )
        } else {
            None
        };
        let (classifier, rival) = match (self.wants(Metric::Classifier), self.classifier) {
            (true, Some(c)) => {
                let p = class_probability(c, &group.label, &whole, self.fps)?;
                (Some(p.seed), Some(p.rival))
            }
            _ => (None, None),
        };
        let npss = if self.wants(Metric::Npss) {
            let features = whole
                .iter()
                .map(|(c, p)| self.npss_features(c.target.view(), p.view()))
                .collect::<Result<Vec<_>>>()?;
            let views: Vec<_> = features.iter().map(|(g, p)| (g.view(), p.view())).collect();
            Some(npss_batch(&views, Spectrum::Power)?)
        } else {
            None
        };
        let energy = if self.wants(Metric::Energy) {
            let bins = whole
                .iter()
                .map(|(c, p)| energy(sk, c.target.view(), p.view(), self.fps))
                .collect::<Result<Vec<_>>>()?;
            Some(
                (0..bins[0].len())
                    .map(|i| {
                        let mean = |f: &dyn Fn(&crate::energy::EnergyBin) -> f64| {
                            bins.iter().map(|b| f(&b[i])).sum::<f64>() / bins.len() as f64
                        };
                        let (truth_speed, pred_speed) =
                            (mean(&|b| b.truth_speed), mean(&|b| b.pred_speed));
                        EnergySecond {
                            second: bins[0][i].second,
                            truth_speed,
                            pred_speed,
                            ratio: (truth_speed > 0.0).then(|| pred_speed / truth_speed),
                        }
                    })
                    .collect(),
            )
        } else {
            None
        };
        let checks = match (self.wants(Metric::Plausible), self.range) {
            (true, Some(range)) => Some(self.checks(range, &whole)?),
            (true, None) => {
                return Err(Error::invalid(
                    "plausible",
                    "needs the training motion's range to measure against",
                ));
            }
            _ => None,
        };
        Ok(GroupScore {
            method: method.into(),
            group: group.label.clone(),
            windows: pairs.len(),
            windows_whole: whole.len(),
            euler,
            joints,
            position,
            f1,
            graphs,
            classifier,
            rival,
            npss,
            energy,
            checks,
        })
    }

    /// [`Metric::Plausible`]: each window's prediction and truth checked second by second on
    /// the floor of its seed, then averaged over the windows.
    fn checks(
        &self,
        range: &MotionRange,
        pairs: &[(&TestCase, &Array2<f64>)],
    ) -> Result<Vec<CheckSecond>> {
        let sk = &*self.skeleton;
        let spans =
            |frames: ArrayView2<f64>, floor| range.check_spans(sk, frames, self.fps, 1.0, floor);
        let mut per_window = Vec::new();
        for (case, pred) in pairs {
            let floor = range.floor(sk, case.seed.view());
            per_window.push((
                spans(pred.view(), floor)?,
                spans(case.target.view(), floor)?,
            ));
        }
        let seconds = per_window.iter().map(|(p, _)| p.len()).min().unwrap_or(0);
        // Exp-map data places the root relative to its start, not on a floor.
        let skating = !self.has_euler();
        Ok((0..seconds)
            .map(|k| {
                let mean = |f: &dyn Fn(&Checks) -> f64, truth: bool| {
                    per_window
                        .iter()
                        .map(|(p, t)| f(if truth { &t[k] } else { &p[k] }))
                        .sum::<f64>()
                        / per_window.len() as f64
                };
                let skate = |truth: bool| {
                    let v: Vec<f64> = per_window
                        .iter()
                        .filter_map(|(p, t)| {
                            if truth {
                                t[k].skating_cm_s
                            } else {
                                p[k].skating_cm_s
                            }
                        })
                        .collect();
                    (skating && !v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
                };
                CheckSecond {
                    second: k,
                    plausible: mean(&|c| c.plausible, false),
                    truth_plausible: mean(&|c| c.plausible, true),
                    height_outside: mean(&|c| c.height_outside, false),
                    tilted: mean(&|c| c.tilted, false),
                    max_tilt_deg: per_window
                        .iter()
                        .map(|(p, _)| p[k].max_tilt_deg)
                        .fold(0.0, f64::max),
                    skating_cm_s: skate(false),
                    truth_skating_cm_s: skate(true),
                    stance_cm: mean(&|c| c.stance_cm, false),
                    truth_stance_cm: mean(&|c| c.stance_cm, true),
                }
            })
            .collect())
    }

    /// NPSS compares spectra of angles on exp-map data (the reference's choice) and of
    /// root-relative joint positions on BVH data, whose Euler channels wrap around.
    fn npss_features(
        &self,
        gt: ArrayView2<f64>,
        pred: ArrayView2<f64>,
    ) -> Result<(Array2<f64>, Array2<f64>)> {
        if self.has_euler() {
            return euler_features(&self.skeleton, gt, pred);
        }
        let body = crate::body::Body::new(&self.skeleton);
        let flat = |f: ArrayView2<f64>| -> Result<Array2<f64>> {
            let p = crate::body::relative_positions(&self.skeleton, f, body.root, body.relative)?;
            let p = p.select(Axis(1), &body.joints);
            let n = p.len_of(Axis(0));
            // Logical order, whatever the selection's memory layout.
            Array2::from_shape_vec((n, body.joints.len() * 3), p.iter().copied().collect())
                .map_err(|e| Error::invalid("npss", e.to_string()))
        };
        Ok((flat(gt)?, flat(pred)?))
    }
}

/// What [`class_probability`] measures, second by second.
struct ClassSeconds {
    /// The seed's class's mean probability.
    seed: Vec<(f64, f64)>,
    /// The likeliest other class.
    rival: Vec<ClassAt>,
}

/// The classifier's probability of `label` on the last window of frames (seed and prediction
/// together) ending at each whole second of the horizon, averaged over the windows; and the
/// likeliest other class by those averages, with its probability.
fn class_probability(
    classifier: &ActionClassifier,
    label: &str,
    pairs: &[(&TestCase, &Array2<f64>)],
    fps: f64,
) -> Result<ClassSeconds> {
    let class = classifier.class_index(label)?;
    let second = fps.round() as usize;
    let frames = pairs[0].0.target.nrows();
    let ends: Vec<usize> = (1..=frames / second).map(|k| k * second).collect();
    let sequences = pairs
        .iter()
        .map(|(case, pred)| {
            concatenate(Axis(0), &[case.seed.view(), pred.view()])
                .map_err(|e| Error::invalid("classifier", e.to_string()))
        })
        .collect::<Result<Vec<_>>>()?;
    let seed = pairs[0].0.seed.nrows();
    // Every (window, second) at once: one batch through the network.
    let views: Vec<_> = sequences
        .iter()
        .flat_map(|all| ends.iter().map(move |&end| all.slice(s![..seed + end, ..])))
        .collect();
    let p = classifier.probabilities(&views)?;
    let classes = classifier.classes();
    let (mut seed, mut rival) = (Vec::new(), Vec::new());
    for (k, &end) in ends.iter().enumerate() {
        let t = end as f64 / fps;
        let mean: Vec<f64> = (0..classes.len())
            .map(|c| {
                (0..sequences.len())
                    .map(|w| p[w * ends.len() + k][c])
                    .sum::<f64>()
                    / sequences.len() as f64
            })
            .collect();
        seed.push((t, mean[class]));
        if let Some(other) = (0..classes.len())
            .filter(|&c| c != class)
            .max_by(|&a, &b| mean[a].total_cmp(&mean[b]))
        {
            rival.push((t, classes[other].clone(), mean[other]));
        }
    }
    Ok(ClassSeconds { seed, rival })
}
