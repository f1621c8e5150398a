//! The collapse detector: how much a prediction still moves compared with the ground truth.
//!
//! Models trained to minimise a per-frame distance learn that standing still near the mean pose is
//! a safe bet (the paper's Figure 3: LSTM-3LR "quickly converges to a safe mean configuration"),
//! and position errors reward that at long horizons. Energy makes it visible: the mean joint speed
//! of the prediction divided by that of the truth, per second of horizon. A frozen pose scores 0,
//! a prediction that moves as fast as the truth 1, whatever it does; jitter scores above 1.

use daelstm_core::{Error, Result, Skeleton};
use ndarray::{ArrayView2, ArrayView3, s};
use serde::Serialize;

use crate::body::{Body, check_pair, relative_positions};

/// One second of horizon.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EnergyBin {
    /// Which second, from 0: frames `[second * B, (second + 1) * B)` where `B = round(fps)`.
    pub second: usize,
    /// Number of frame-to-frame steps in the bin (one fewer in the first: frame 0 has no
    /// predecessor; the last bin may be short).
    pub steps: usize,
    /// The truth's mean joint speed in the bin, in skeleton units per second.
    pub truth_speed: f64,
    /// The prediction's mean joint speed in the bin, in skeleton units per second.
    pub pred_speed: f64,
    /// `pred_speed / truth_speed`; `None` where the truth does not move at all.
    pub ratio: Option<f64>,
}

/// Energy per second with [`Body::new`]'s defaults (joint positions relative to the body root's
/// position, over [`crate::body::default_joints`]), for `[frames, channels]` full frames at `fps`.
pub fn energy(
    skeleton: &Skeleton,
    gt: ArrayView2<f64>,
    pred: ArrayView2<f64>,
    fps: f64,
) -> Result<Vec<EnergyBin>> {
    energy_with(skeleton, &Body::new(skeleton), gt, pred, fps)
}

/// Energy per second over `body`'s joints, measured as `body` says. Root-relative positions keep
/// a model that slides a frozen pose across the floor at 0: travel is not motion of the body.
pub fn energy_with(
    skeleton: &Skeleton,
    body: &Body,
    gt: ArrayView2<f64>,
    pred: ArrayView2<f64>,
    fps: f64,
) -> Result<Vec<EnergyBin>> {
    check_pair("energy", skeleton, gt, pred)?;
    if !(fps.is_finite() && fps >= 1.0) {
        return Err(Error::invalid(
            "energy",
            format!("frame rate {fps} is below 1 fps"),
        ));
    }
    if body.joints.is_empty() || body.joints.iter().any(|&j| j >= skeleton.len()) {
        return Err(Error::invalid(
            "energy",
            "the joints must be joints of the skeleton, at least one",
        ));
    }
    let truth = step_speeds(
        relative_positions(skeleton, gt, body.root, body.relative)?.view(),
        &body.joints,
        fps,
    );
    let predicted = step_speeds(
        relative_positions(skeleton, pred, body.root, body.relative)?.view(),
        &body.joints,
        fps,
    );
    // Step t - 1 arrives at frame t; a bin holds the steps arriving at its frames.
    let bin = fps.round() as usize;
    let frames = gt.nrows();
    Ok((0..frames.div_ceil(bin))
        .filter_map(|second| {
            let first_step = (second * bin).max(1) - 1;
            let end_step = ((second + 1) * bin).min(frames) - 1;
            if end_step <= first_step {
                return None;
            }
            let mean = |v: &[f64]| {
                v[first_step..end_step].iter().sum::<f64>() / (end_step - first_step) as f64
            };
            let (truth_speed, pred_speed) = (mean(&truth), mean(&predicted));
            Some(EnergyBin {
                second,
                steps: end_step - first_step,
                truth_speed,
                pred_speed,
                // Ratio of the bin's means rather than the mean of per-step ratios: a truth that
                // pauses for a frame would otherwise blow the ratio up.
                ratio: (truth_speed > 0.0).then(|| pred_speed / truth_speed),
            })
        })
        .collect())
}

/// Mean speed over `joints` of each step between consecutive frames of `positions`
/// `[frames, joints, 3]`, in units per second: `frames - 1` values.
pub fn step_speeds(positions: ArrayView3<f64>, joints: &[usize], fps: f64) -> Vec<f64> {
    (1..positions.shape()[0])
        .map(|t| {
            let sum: f64 = joints
                .iter()
                .map(|&j| {
                    let d = &positions.slice(s![t, j, ..]) - &positions.slice(s![t - 1, j, ..]);
                    d.dot(&d).sqrt()
                })
                .sum();
            sum / joints.len() as f64 * fps
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::zero_velocity;
    use ndarray::Array2;

    #[test]
    fn a_knee_swinging_at_half_the_rate_has_the_hand_computed_ratio() {
        // The right knee (exp-map columns 9..12) bends about x by `rate` radians per frame. Each
        // step moves the foot, toe base and toe site along a chord 2 r sin(rate / 2), r being their
        // distance from the knee; the other 19 of the 22 scored joints stay put.
        let s = Skeleton::h36m();
        let (fps, rate) = (25.0, 0.02);
        let frames = |rate: f64| {
            Array2::from_shape_fn(
                (60, 99),
                |(t, c)| if c == 9 { rate * t as f64 } else { 0.0 },
            )
        };
        let (gt, pred) = (frames(rate), frames(rate / 2.0));
        let foot = 454.206447;
        let radii = foot
            + (foot * foot + 162.767078f64.powi(2)).sqrt()
            + (foot * foot + (162.767078f64 + 74.999437).powi(2)).sqrt();
        let speed = |rate: f64| 2.0 * (rate / 2.0).sin() * radii / 22.0 * fps;
        let bins = energy(&s, gt.view(), pred.view(), fps).unwrap();
        // 60 frames at 25 fps: bins of 25, 25 and 10 frames, with 24, 25 and 10 steps.
        assert_eq!(
            bins.iter().map(|b| b.steps).collect::<Vec<_>>(),
            [24, 25, 10]
        );
        for b in &bins {
            assert!((b.truth_speed - speed(rate)).abs() < 1e-9);
            assert!((b.pred_speed - speed(rate / 2.0)).abs() < 1e-9);
            let expected = (rate / 4.0).sin() / (rate / 2.0).sin();
            assert!((b.ratio.unwrap() - expected).abs() < 1e-12);
        }
        // A truth that never moves has no ratio.
        let still = Array2::zeros((30, 99));
        assert_eq!(
            energy(&s, still.view(), gt.slice(s![..30, ..]), fps).unwrap()[0].ratio,
            None
        );
    }

    #[test]
    fn cmu_truth_scores_one_zero_velocity_zero_and_double_speed_two() {
        let m = crate::fixture("cmu/131_01.bvh");
        // 3 s from frame 150 (994 frames in all).
        let (start, len) = (150, 360);
        let gt = m.frames.slice(s![start..start + len, ..]);
        let frozen = zero_velocity(m.frames.slice(s![..start, ..]), len);
        let truth = energy(&m.skeleton, gt, gt, m.fps).unwrap();
        let zero = energy(&m.skeleton, gt, frozen.view(), m.fps).unwrap();
        assert_eq!(truth.len(), 3);
        for (t, z) in truth.iter().zip(&zero) {
            println!(
                "CMU 131_01 second {}: truth speed {:.3} units/s, ratio truth {:?}, zero-velocity {:?}",
                t.second, t.truth_speed, t.ratio, z.ratio
            );
            assert_eq!(t.ratio, Some(1.0));
            assert_eq!(z.ratio, Some(0.0));
        }
        // The next 6 s played twice as fast (every other frame) moves twice as fast as those 6 s
        // at their own pace, a little less: each double step is a chord of two single ones.
        let body = Body::new(&m.skeleton);
        let mean_speed = |frames: ArrayView2<f64>| {
            let p = relative_positions(&m.skeleton, frames, body.root, body.relative).unwrap();
            let v = step_speeds(p.view(), &body.joints, m.fps);
            v.iter().sum::<f64>() / v.len() as f64
        };
        let ratio = mean_speed(m.frames.slice(s![start..start + 2 * len;2, ..]))
            / mean_speed(m.frames.slice(s![start..start + 2 * len, ..]));
        println!("CMU 131_01: double speed / own pace over 6 s: {ratio:.4}");
        assert!((1.9..=2.0).contains(&ratio), "{ratio}");
    }
}
