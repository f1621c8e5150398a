//! MPJPE: mean per-joint position error, frame by frame, between predicted and true full frames.
//!
//! Both sequences go through forward kinematics; each frame's joint positions are taken relative to
//! the body root's position in that frame (the root translation is removed, as the Euler-angle
//! protocol zeroes it for Human3.6M), and the error of a frame is the mean over the scored joints
//! of the Euclidean distance between true and predicted position. The unit is the skeleton's: mm
//! for [`Skeleton::h36m`] (multiply by millimetres per unit for another skeleton).
//! [`Body`] chooses the root, the joints and whether heading counts too.

use daelstm_core::{Error, Result, Skeleton};
use ndarray::{ArrayView2, s};

use crate::body::{Body, check_pair, relative_positions};
use crate::euler::REPORT_FRAMES;

/// MPJPE at every frame with [`Body::new`]'s defaults: positions relative to the body root's
/// position (heading kept), averaged over [`crate::body::default_joints`] (for Human3.6M the 22 joints
/// of LTD / HRI). `gt` and `pred` are `[frames, channels]` full frames of `skeleton`.
pub fn mpjpe(skeleton: &Skeleton, gt: ArrayView2<f64>, pred: ArrayView2<f64>) -> Result<Vec<f64>> {
    mpjpe_with(skeleton, &Body::new(skeleton), gt, pred)
}

/// MPJPE at every frame over `body`'s joints, measured as `body` says.
pub fn mpjpe_with(
    skeleton: &Skeleton,
    body: &Body,
    gt: ArrayView2<f64>,
    pred: ArrayView2<f64>,
) -> Result<Vec<f64>> {
    check_pair("mpjpe", skeleton, gt, pred)?;
    if body.joints.is_empty() || body.joints.iter().any(|&j| j >= skeleton.len()) {
        return Err(Error::invalid(
            "mpjpe",
            "the scored joints must be joints of the skeleton, at least one",
        ));
    }
    let g = relative_positions(skeleton, gt, body.root, body.relative)?;
    let p = relative_positions(skeleton, pred, body.root, body.relative)?;
    Ok((0..gt.nrows())
        .map(|t| {
            let sum: f64 = body
                .joints
                .iter()
                .map(|&j| {
                    let d = &g.slice(s![t, j, ..]) - &p.slice(s![t, j, ..]);
                    d.dot(&d).sqrt()
                })
                .sum();
            sum / body.joints.len() as f64
        })
        .collect())
}

/// The 0-based predicted frame at `ms` milliseconds after the last seed frame at `fps`: frame
/// `round(ms * fps / 1000) - 1`, so that at 25 fps 80 ms is frame 1 and 1000 ms frame 24, the
/// Euler protocol's [`REPORT_FRAMES`]. Rates that do not divide a horizon into whole frames round
/// to the nearest frame.
pub fn frame_at_ms(ms: f64, fps: f64) -> Result<usize> {
    let frames = (ms * fps / 1000.0).round();
    if !(frames >= 1.0 && frames.is_finite()) {
        return Err(Error::invalid(
            "horizon",
            format!("{ms} ms at {fps} fps is less than one frame"),
        ));
    }
    Ok(frames as usize - 1)
}

/// Per-frame errors (of any metric: MPJPE, cm per joint, Euler) at horizons given in
/// milliseconds, `(ms, error)`, using [`frame_at_ms`].
pub fn at_horizons_ms(per_frame: &[f64], fps: f64, horizons_ms: &[u32]) -> Result<Vec<(u32, f64)>> {
    horizons_ms
        .iter()
        .map(|&ms| {
            let f = frame_at_ms(ms.into(), fps)?;
            per_frame.get(f).map(|&e| (ms, e)).ok_or_else(|| {
                Error::invalid(
                    "horizon",
                    format!(
                        "{ms} ms is frame {f} at {fps} fps but only {} frames were scored",
                        per_frame.len()
                    ),
                )
            })
        })
        .collect()
}

/// Per-frame errors at the Euler protocol's horizons (80 ... 1000 ms, [`REPORT_FRAMES`]); the frames
/// must be at the protocol's 25 fps.
pub fn at_report_frames(per_frame: &[f64]) -> Result<Vec<(u32, f64)>> {
    let ms: Vec<u32> = REPORT_FRAMES.iter().map(|&(_, ms)| ms).collect();
    at_horizons_ms(per_frame, 25.0, &ms)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::Relative;
    use ndarray::Array2;

    #[test]
    fn horizons_match_the_protocol_frames() {
        for (frame, ms) in REPORT_FRAMES {
            assert_eq!(frame_at_ms(ms.into(), 25.0).unwrap(), frame);
        }
        assert_eq!(frame_at_ms(1000.0, 120.0).unwrap(), 119);
        assert!(frame_at_ms(10.0, 25.0).is_err());
        let curve: Vec<f64> = (0..25).map(f64::from).collect();
        assert_eq!(
            at_report_frames(&curve).unwrap(),
            [
                (80, 1.0),
                (160, 3.0),
                (320, 7.0),
                (400, 9.0),
                (560, 13.0),
                (1000, 24.0)
            ]
        );
        assert!(at_report_frames(&curve[..24]).is_err());
        assert_eq!(at_horizons_ms(&curve, 10.0, &[500]).unwrap(), [(500, 4.0)]);
    }

    #[test]
    fn a_bent_knee_moves_its_descendants_by_hand_computed_distances() {
        let s = Skeleton::h36m();
        let gt = Array2::zeros((2, 99));
        // Root translation alone changes nothing: positions are relative to the root.
        let mut pred = gt.clone();
        pred.column_mut(0).fill(1000.0);
        pred.column_mut(2).fill(-30.0);
        // (Up to rounding: positions 1000 mm out lose their last bits when the root is subtracted.)
        let e = mpjpe(&s, gt.view(), pred.view()).unwrap();
        assert!(e.iter().all(|&v| v < 1e-12), "{e:?}");
        // Bending the right knee (joint 2, exp-map columns 9..12) by 90 degrees about x swings the
        // foot (454.206447 mm below the knee) onto a quarter circle: chord sqrt(2) * 454.206447.
        // The toe base (162.767078 mm forward of the foot) and its site (74.999437 mm further)
        // turn rigidly with it, each moving sqrt(2) * its distance from the knee; the 22 scored
        // joints include foot, toe base and toe site, the other 19 do not move.
        pred.column_mut(9).fill(std::f64::consts::FRAC_PI_2);
        let dist = |a: f64, b: f64| (a * a + b * b).sqrt();
        let foot = 454.206447;
        let toe = dist(foot, 162.767078);
        let site = dist(foot, 162.767078 + 74.999437);
        let expected = 2f64.sqrt() * (foot + toe + site) / 22.0;
        for e in mpjpe(&s, gt.view(), pred.view()).unwrap() {
            assert!((e - expected).abs() < 1e-9, "{e} vs {expected}");
        }
        // The whole body turned about the vertical counts with heading kept, not in the root frame.
        let mut turned = gt.clone();
        turned.column_mut(4).fill(1.0);
        assert!(mpjpe(&s, gt.view(), turned.view()).unwrap()[0] > 10.0);
        let body = Body::new(&s).with_relative(Relative::RootFrame);
        let e = mpjpe_with(&s, &body, gt.view(), turned.view()).unwrap();
        assert!(e.iter().all(|&v| v < 1e-9));
    }

    #[test]
    fn cmu_clip_error_grows_with_a_time_shift() {
        let m = crate::fixture("cmu/131_01.bvh");
        let f = m.frames.view();
        let n = m.num_frames();
        assert!(mpjpe(&m.skeleton, f, f).unwrap().iter().all(|&e| e == 0.0));
        // The BVH unit in cm on the paper's 1.7 m skeleton (position.rs's scaling), for the record.
        let y = daelstm_core::fk::positions(&m)
            .slice(s![0, .., 1])
            .to_owned();
        let height = y.fold(f64::MIN, |a, &b| a.max(b)) - y.fold(f64::MAX, |a, &b| a.min(b));
        let cm = 170.0 / height;
        // Compare frames t and t + k over the same 900 frames for growing k.
        let mut last = 0.0;
        for k in [1, 2, 4, 8, 16, 32] {
            let e = mpjpe(
                &m.skeleton,
                f.slice(s![..900, ..]),
                f.slice(s![k..900 + k, ..]),
            )
            .unwrap();
            let mean = e.iter().sum::<f64>() / e.len() as f64;
            println!(
                "CMU 131_01 (120 fps), shift {k} frames: mean MPJPE {mean:.4} BVH units ({:.3} cm \
                 at 1.7 m)",
                mean * cm
            );
            assert!(mean > last, "shift {k}: {mean} after {last}");
            last = mean;
        }
        assert!(n >= 932 && height > 0.0);
    }
}
