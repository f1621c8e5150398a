//! Every metric of `daelstm score` over one group of test windows (an action): the predictor is
//! seeded with each window's seed frames, rolled out over the window's ground truth, and the
//! rollouts are scored against it metric by metric, each averaged over the windows.

use std::fmt;
use std::str::FromStr;

use daelstm_core::{Error, Motion, Result, Skeleton};
use ndarray::{Array2, ArrayView2, Axis, concatenate, s};
use serde::Serialize;
use std::sync::Arc;

use crate::classifier::ActionClassifier;
use crate::dependency::{Graph, MainJoints, PAPER_HORIZONS_S, dependency_f1, horizon_frames};
use crate::energy::energy;
use crate::euler::{channel_errors, frame_errors, joint_channel_errors, joint_errors, to_euler};
use crate::mpjpe::mpjpe;
use crate::npss::{Spectrum, euler_features, npss_batch};
use crate::plausibility::{Checks, MotionRange};
use crate::position::cm_per_joint;

/// A measure `daelstm score --metrics` can report.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Metric {
    /// Martinez et al.'s Euler-angle error (exp-map data).
    Euler,
    /// The same error joint by joint: which joints it comes from.
    Joints,
    /// Joint-position error: MPJPE in the skeleton's unit (mm for Human3.6M) on exp-map data, the
    /// paper's cm per joint at 1.7 m on BVH data.
    Mpjpe,
    /// The dependency-graph F1 of section 4.5 at 2, 4, 8 and 12 s.
    F1,
    /// The probability an action classifier gives the seed's action, second by second.
    Classifier,
    /// Normalised power-spectrum similarity over the whole horizon.
    Npss,
    /// Predicted over true motion energy, second by second (the collapse detector).
    Energy,
    /// Second by second: frames whose joint angles lie in the training range, whether the root
    /// stays upright, and foot skating on BVH data.
    Plausible,
}

/// Every metric, in report order.
pub const ALL_METRICS: [Metric; 8] = [
    Metric::Euler,
    Metric::Joints,
    Metric::Mpjpe,
    Metric::F1,
    Metric::Classifier,
    Metric::Npss,
    Metric::Energy,
    Metric::Plausible,
];

impl FromStr for Metric {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        ALL_METRICS
            .into_iter()
            .find(|m| m.to_string() == s)
            .ok_or_else(|| {
                Error::invalid(
                    format!("metric `{s}`"),
                    "use euler, joints, mpjpe, f1, classifier, npss, energy or plausible",
                )
            })
    }
}

impl fmt::Display for Metric {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Metric::Euler => "euler",
            Metric::Joints => "joints",
            Metric::Mpjpe => "mpjpe",
            Metric::F1 => "f1",
            Metric::Classifier => "classifier",
            Metric::Npss => "npss",
            Metric::Energy => "energy",
            Metric::Plausible => "plausible",
        })
    }
}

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

/// A per-frame error reduced to its horizons.
#[derive(Clone, Debug, Serialize)]
pub struct AtHorizons {
    /// The unit (`rad`, `mm`, `cm/joint` ...).
    pub unit: String,
    /// `(milliseconds, error)`.
    pub values: Vec<(u32, f64)>,
    /// The windows long enough for each of `values`' horizons, which its error averages.
    pub windows: Vec<usize>,
    /// The mean over the windows at every predicted frame.
    pub per_frame: Vec<f64>,
}

/// The Euler-angle error of one joint (see [`joint_errors`]).
#[derive(Clone, Debug, Serialize)]
pub struct JointScore {
    /// The joint's name.
    pub joint: String,
    /// `(milliseconds, error in rad)`, the mean over the windows.
    pub values: Vec<(u32, f64)>,
}

/// Energy of one second of horizon, over all windows.
#[derive(Clone, Debug, Serialize)]
pub struct EnergySecond {
    /// Which second, from 0.
    pub second: usize,
    /// Mean joint speed of the truth.
    pub truth_speed: f64,
    /// Mean joint speed of the prediction.
    pub pred_speed: f64,
    /// `pred_speed / truth_speed`: 0 for a frozen pose, 1 for motion as lively as the truth.
    pub ratio: Option<f64>,
}

/// The long-term checks of one second of horizon, over all windows (see [`MotionRange::check`]).
#[derive(Clone, Debug, Serialize)]
pub struct CheckSecond {
    /// Which second, from 0.
    pub second: usize,
    /// Share of predicted frames whose every joint angle lies in the training range.
    pub plausible: f64,
    /// The same share of the truth's frames.
    pub truth_plausible: f64,
    /// Share of predicted frames whose root height lies outside the training range.
    pub height_outside: f64,
    /// Share of predicted frames whose root tilts beyond the training range.
    pub tilted: f64,
    /// The largest root tilt of any window, in degrees.
    pub max_tilt_deg: f64,
    /// Mean foot skating in cm/s on BVH data; `None` on exp-map data, whose root is not placed
    /// in the room.
    pub skating_cm_s: Option<f64>,
    /// The truth's own skating.
    pub truth_skating_cm_s: Option<f64>,
}

impl CheckSecond {
    /// No frame of the second lies down, flies or tilts beyond the training range.
    pub fn upright(&self) -> bool {
        self.height_outside == 0.0 && self.tilted == 0.0
    }
}

/// Everything measured of one method on one group.
#[derive(Clone, Debug, Serialize)]
pub struct GroupScore {
    /// The method.
    pub method: String,
    /// The group's label.
    pub group: String,
    /// Windows scored.
    pub windows: usize,
    /// Windows as long as the longest, which the measures over the whole horizon (F1, the
    /// classifier, NPSS, energy and the checks) score.
    pub windows_whole: usize,
    /// Euler-angle error.
    pub euler: Option<AtHorizons>,
    /// Euler-angle error of each joint that moves in some window.
    pub joints: Option<Vec<JointScore>>,
    /// Joint-position error.
    pub position: Option<AtHorizons>,
    /// Dependency F1 (diagonal included, the paper's Table 4) `(seconds, mean F1)`.
    pub f1: Option<Vec<(f64, f64)>>,
    /// The first window's graphs at the longest F1 horizon, `(truth, prediction)`: the paper's
    /// Fig. 4 for this method.
    pub graphs: Option<(Graph, Graph)>,
    /// Mean probability of the seed's class `(seconds after the seed, probability)`.
    pub classifier: Option<Vec<(f64, f64)>>,
    /// NPSS over the whole horizon (lower is better; 0 for identical spectra).
    pub npss: Option<f64>,
    /// Energy per second.
    pub energy: Option<Vec<EnergySecond>>,
    /// Plausibility, upright and skating per second.
    pub checks: Option<Vec<CheckSecond>>,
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
        let classifier = match (self.wants(Metric::Classifier), self.classifier) {
            (true, Some(c)) => Some(class_probability(c, &group.label, &whole, self.fps)?),
            _ => None,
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

/// The classifier's probability of `label` on the last window of frames (seed and prediction
/// together) ending at each whole second of the horizon, averaged over the windows.
fn class_probability(
    classifier: &ActionClassifier,
    label: &str,
    pairs: &[(&TestCase, &Array2<f64>)],
    fps: f64,
) -> Result<Vec<(f64, f64)>> {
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
    Ok(ends
        .iter()
        .enumerate()
        .map(|(k, &end)| {
            let sum: f64 = (0..sequences.len())
                .map(|w| p[w * ends.len() + k][class])
                .sum();
            (end as f64 / fps, sum / sequences.len() as f64)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::zero_velocity;

    /// Four windows of 50 seed + 100 frames of the CMU 131 walk, at 30 fps.
    fn walk() -> (Arc<Skeleton>, WindowGroup) {
        let m = crate::fixture("cmu/131_01.bvh").resample(30.0).unwrap();
        let cases = (0..4)
            .map(|i| {
                let start = 20 + 20 * i;
                TestCase {
                    id: format!("131_01@{start}"),
                    seed: m.frames.slice(s![start..start + 50, ..]).to_owned(),
                    target: m.frames.slice(s![start + 50..start + 150, ..]).to_owned(),
                }
            })
            .collect();
        let group = WindowGroup {
            label: "walk".into(),
            source: "131_01".into(),
            cases,
        };
        (m.skeleton.clone(), group)
    }

    /// Every metric the walk's skeleton has, with the bounds of the walk's own take.
    fn evaluation(skeleton: Arc<Skeleton>) -> Evaluation<'static> {
        let train = crate::fixture("cmu/131_01.bvh").resample(30.0).unwrap();
        let range = MotionRange::fit(&skeleton, &[train.frames.view()], 30.0).unwrap();
        Evaluation {
            skeleton,
            fps: 30.0,
            metrics: &ALL_METRICS,
            horizons_ms: vec![80, 1000, 3000],
            classifier: None,
            // A test's few kilobytes, kept for the test binary's life.
            range: Some(Box::leak(Box::new(range))),
        }
    }

    #[test]
    fn the_truth_passes_the_checks_and_a_falling_root_fails_them() {
        let (skeleton, group) = walk();
        let ev = Evaluation {
            metrics: &[Metric::Plausible],
            ..evaluation(skeleton.clone())
        };
        let truth: Vec<Array2<f64>> = group.cases.iter().map(|c| c.target.clone()).collect();
        let checks = ev
            .score("truth", &group, |_, _| Ok(truth))
            .unwrap()
            .checks
            .unwrap();
        assert_eq!(
            checks.len(),
            4,
            "100 frames at 30 fps: three seconds and a rest"
        );
        for c in &checks {
            assert_eq!(c.plausible, c.truth_plausible);
            assert_eq!(c.skating_cm_s, c.truth_skating_cm_s);
            assert!(c.plausible > 0.9 && c.upright(), "{c:?}");
            assert!(c.skating_cm_s.is_some(), "a walk touches the floor");
        }
        // The root tipped forward by 3 degrees a frame: flat on the ground within a second.
        let x = skeleton.channel_range(0).start + 5;
        let fallen: Vec<Array2<f64>> = group
            .cases
            .iter()
            .map(|c| {
                let mut f = c.target.clone();
                for (t, mut row) in f.outer_iter_mut().enumerate() {
                    row[x] += (3.0 * (t + 1) as f64).min(90.0);
                }
                f
            })
            .collect();
        let checks = ev
            .score("fallen", &group, |_, _| Ok(fallen))
            .unwrap()
            .checks
            .unwrap();
        assert!(
            !checks[1].upright() && checks[1].max_tilt_deg > 80.0,
            "{:?}",
            checks[1]
        );
        let err = Evaluation { range: None, ..ev }
            .score("no range", &group, |s, n| {
                Ok(s.iter().map(|s| zero_velocity(*s, n)).collect())
            })
            .unwrap_err();
        assert!(err.to_string().contains("range"), "{err}");
    }

    #[test]
    fn the_truth_scores_perfectly_and_a_frozen_pose_has_no_energy() {
        let (skeleton, group) = walk();
        let ev = evaluation(skeleton);
        assert!(
            !ev.has_euler(),
            "BVH Euler channels are not the protocol's angles"
        );
        let truth: Vec<Array2<f64>> = group.cases.iter().map(|c| c.target.clone()).collect();
        let perfect = ev.score("truth", &group, |_, _| Ok(truth)).unwrap();
        let position = perfect.position.unwrap();
        assert_eq!(position.unit, "cm/joint");
        let ms: Vec<u32> = position.values.iter().map(|v| v.0).collect();
        assert_eq!(ms, [80, 1000, 3000], "every horizon within the 100 frames");
        assert!(position.per_frame.iter().all(|&e| e == 0.0));
        assert_eq!(perfect.npss, Some(0.0));
        assert_eq!(
            perfect.f1.unwrap(),
            [(2.0, 1.0)],
            "only 2 s fits in 100 frames at 30 fps"
        );
        for second in perfect.energy.unwrap() {
            assert!((second.ratio.unwrap() - 1.0).abs() < 1e-12);
        }
        let euler = perfect.euler.unwrap();
        assert_eq!(euler.unit, "rad, BVH channels");
        assert!(euler.per_frame.iter().all(|&e| e == 0.0));
        // By joint on the BVH channels: every joint exact, so none is listed as moving.
        assert!(perfect.joints.as_ref().is_some_and(|j| j.is_empty()));
        assert!(perfect.classifier.is_none());

        let frozen = ev
            .score("zero-velocity", &group, |seeds, n| {
                Ok(seeds.iter().map(|s| zero_velocity(*s, n)).collect())
            })
            .unwrap();
        let error = frozen.position.unwrap().per_frame;
        assert!(
            error[0] > 0.0 && error[99] > error[0],
            "a walk moves away from its last pose"
        );
        assert!(frozen.npss.unwrap() > 0.1, "{:?}", frozen.npss);
        for second in frozen.energy.unwrap() {
            assert_eq!(second.pred_speed, 0.0);
            assert_eq!(second.ratio, Some(0.0));
        }
    }

    #[test]
    fn a_prediction_of_the_wrong_length_is_refused() {
        let (skeleton, group) = walk();
        let err = evaluation(skeleton)
            .score("short", &group, |seeds, n| {
                Ok(seeds.iter().map(|s| zero_velocity(*s, n - 1)).collect())
            })
            .unwrap_err();
        assert!(err.to_string().contains("short"), "{err}");
    }

    #[test]
    fn metrics_parse_by_name() {
        for m in ALL_METRICS {
            assert_eq!(m.to_string().parse::<Metric>().unwrap(), m);
        }
        let err = "mpjep".parse::<Metric>().unwrap_err().to_string();
        assert!(err.contains("mpjep") && err.contains("npss"), "{err}");
    }
}
