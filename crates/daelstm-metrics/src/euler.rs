//! The Euler-angle error of Martinez et al. (2017), the protocol behind the paper's Table 2.

use daelstm_core::rotation::martinez_euler;
use daelstm_core::{Channel, JointRotation, Skeleton};
use ndarray::{Array2, ArrayView2};

/// Standard deviation over a window's ground truth below which an Euler dimension is left out.
pub const MIN_STD: f64 = 1e-4;

/// Frames (0-based, 25 fps) at which the protocol reports, and their horizons in milliseconds.
pub const REPORT_FRAMES: [(usize, u32); 6] =
    [(1, 80), (3, 160), (7, 320), (9, 400), (13, 560), (24, 1000)];

/// Exp-map frames turned into Martinez's Euler angles: every exp-map triple through
/// `rotmat2euler(expmap2rotmat(.))`, then the global translation and the root's rotation set to
/// zero, since the protocol scores the pose, not where the body is or which way it faces.
pub fn to_euler(skeleton: &Skeleton, frames: ArrayView2<f64>) -> Array2<f64> {
    let mut out = frames.to_owned();
    for (j, joint) in skeleton.joints().iter().enumerate() {
        if let JointRotation::ExpMap(cols) = skeleton.rotation(j) {
            for mut row in out.outer_iter_mut() {
                let e = if joint.parent.is_none() {
                    [0.0; 3]
                } else {
                    martinez_euler(cols.map(|c| row[c]))
                };
                for (c, v) in cols.into_iter().zip(e) {
                    row[c] = v;
                }
            }
        }
        for (k, channel) in joint.channels.iter().enumerate() {
            if matches!(channel, Channel::Position(_)) {
                let c = skeleton.channel_range(j).start + k;
                out.column_mut(c).fill(0.0);
            }
        }
    }
    out
}

/// The Euler dimensions the protocol scores: those whose ground-truth standard deviation in this
/// window exceeds [`MIN_STD`].
fn used_dimensions(gt_euler: ArrayView2<f64>) -> Vec<usize> {
    (0..gt_euler.ncols())
        .filter(|&d| gt_euler.column(d).std(0.0) > MIN_STD)
        .collect()
}

/// Per-frame Euclidean distance between `dims` of ground-truth and predicted Euler frames.
fn distance(gt_euler: ArrayView2<f64>, pred_euler: ArrayView2<f64>, dims: &[usize]) -> Vec<f64> {
    assert_eq!(
        gt_euler.dim(),
        pred_euler.dim(),
        "ground truth and prediction differ in shape"
    );
    gt_euler
        .outer_iter()
        .zip(pred_euler.outer_iter())
        .map(|(g, p)| {
            dims.iter()
                .map(|&d| (g[d] - p[d]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

/// Per-frame Euclidean distance between ground-truth and predicted Euler frames, over the dimensions
/// whose ground-truth standard deviation in this window exceeds [`MIN_STD`].
pub fn frame_errors(gt_euler: ArrayView2<f64>, pred_euler: ArrayView2<f64>) -> Vec<f64> {
    distance(gt_euler, pred_euler, &used_dimensions(gt_euler))
}

/// The Euler-angle error read on a BVH file's own rotation channels: per frame, the Euclidean
/// distance in radians over every joint's channels but the root's (as Martinez et al. leave out
/// the global rotation), each difference taken the short way round. The channels' orders are
/// the file's, and one rotation may have two Euler triples, so this is comparable between
/// models of one skeleton, not with Table 2's exp-map numbers.
pub fn channel_errors(skeleton: &Skeleton, gt: ArrayView2<f64>, pred: ArrayView2<f64>) -> Vec<f64> {
    let joints = joint_channel_errors(skeleton, gt, pred);
    (0..gt.nrows())
        .map(|t| joints.iter().map(|(_, e)| e[t].powi(2)).sum::<f64>().sqrt())
        .collect()
}

/// [`channel_errors`] split by joint: for every joint but the root with Euler channels, the
/// per-frame distance in radians over its own channels. The squares of a frame's joint errors
/// sum to the square of its [`channel_errors`].
pub fn joint_channel_errors(
    skeleton: &Skeleton,
    gt: ArrayView2<f64>,
    pred: ArrayView2<f64>,
) -> Vec<(usize, Vec<f64>)> {
    let euler = skeleton.euler_columns();
    (1..skeleton.len())
        .filter_map(|j| {
            let columns: Vec<usize> = skeleton
                .channel_range(j)
                .filter(|c| euler.contains(c))
                .collect();
            (!columns.is_empty()).then_some((j, columns))
        })
        .map(|(j, columns)| {
            let errors = gt
                .outer_iter()
                .zip(pred.outer_iter())
                .map(|(g, p)| {
                    columns
                        .iter()
                        .map(|&c| {
                            let d = (p[c] - g[c]).rem_euclid(360.0);
                            d.min(360.0 - d).to_radians().powi(2)
                        })
                        .sum::<f64>()
                        .sqrt()
                })
                .collect();
            (j, errors)
        })
        .collect()
}

/// [`frame_errors`] split by joint: for every joint of `skeleton` with an exp-map rotation, the
/// per-frame distance over its own scored dimensions (all zero where the window holds it still).
/// The squares of a frame's joint errors sum to the square of its [`frame_errors`], so they say
/// which joints a frame's error comes from.
pub fn joint_errors(
    skeleton: &Skeleton,
    gt_euler: ArrayView2<f64>,
    pred_euler: ArrayView2<f64>,
) -> Vec<(usize, Vec<f64>)> {
    let used = used_dimensions(gt_euler);
    (0..skeleton.len())
        .filter_map(|j| match skeleton.rotation(j) {
            JointRotation::ExpMap(cols) => {
                let dims: Vec<usize> = cols.into_iter().filter(|c| used.contains(c)).collect();
                Some((j, distance(gt_euler, pred_euler, &dims)))
            }
            _ => None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bvh_channel_errors_go_the_short_way_round_and_skip_the_root() {
        let m = crate::fixture("cmu/131_01.bvh");
        let truth = m.frames.slice(ndarray::s![..2, ..]);
        let mut pred = truth.to_owned();
        assert_eq!(channel_errors(&m.skeleton, truth, pred.view()), [0.0, 0.0]);
        // The root turned and moved: not counted.
        pred[[0, 0]] += 50.0;
        pred[[0, 3]] += 30.0;
        assert_eq!(channel_errors(&m.skeleton, truth, pred.view())[0], 0.0);
        // A knee 10 degrees off, and a wrist 350 degrees round, which is 10 the other way.
        let knee = m
            .skeleton
            .channel_range(m.skeleton.find("LeftKnee").unwrap())
            .start;
        let wrist = m
            .skeleton
            .channel_range(m.skeleton.find("LeftWrist").unwrap())
            .start;
        pred[[1, knee]] += 10.0;
        pred[[1, wrist]] += 350.0;
        let e = channel_errors(&m.skeleton, truth, pred.view())[1];
        assert!((e - 200f64.sqrt().to_radians()).abs() < 1e-9, "{e}");
        // By joint: each of the two 10 degrees off, every other joint exact.
        let by_joint = joint_channel_errors(&m.skeleton, truth, pred.view());
        let off: Vec<(&str, f64)> = by_joint
            .iter()
            .filter(|(_, e)| e[1] > 0.0)
            .map(|(j, e)| (m.skeleton.joints()[*j].name.as_str(), e[1].to_degrees()))
            .collect();
        assert_eq!(off.len(), 2, "{off:?}");
        assert!(
            off[0].0 == "LeftKnee" && (off[0].1 - 10.0).abs() < 1e-9,
            "{off:?}"
        );
        assert!(
            off[1].0 == "LeftWrist" && (off[1].1 - 10.0).abs() < 1e-9,
            "{off:?}"
        );
        assert!(
            by_joint.iter().all(|(j, _)| *j != 0),
            "the root is left out"
        );
    }
    use ndarray::Array2;

    #[test]
    fn identical_sequences_score_zero_and_root_is_ignored() {
        let s = Skeleton::h36m();
        let gt = Array2::from_shape_fn((10, 99), |(t, c)| ((t * 7 + c * 3) % 11) as f64 * 0.05);
        let e = to_euler(&s, gt.view());
        assert!(e.slice(ndarray::s![.., 0..6]).iter().all(|&v| v == 0.0));
        assert!(frame_errors(e.view(), e.view()).iter().all(|&v| v == 0.0));
        // Moving only the root changes nothing; moving a joint by a small x-rotation shows up as
        // exactly that angle on its first Euler dimension.
        let mut pred = gt.clone();
        pred.column_mut(0).mapv_inplace(|v| v + 100.0);
        pred.column_mut(4).mapv_inplace(|v| v + 0.3);
        assert_eq!(
            frame_errors(e.view(), to_euler(&s, pred.view()).view()),
            vec![0.0; 10]
        );
    }

    #[test]
    fn error_is_the_angle_on_used_dimensions() {
        // Joint 1 rotates about x only, by a varying angle; the prediction lags by 0.1 rad.
        let s = Skeleton::h36m();
        let gt = Array2::from_shape_fn((5, 99), |(t, c)| if c == 6 { 0.1 * t as f64 } else { 0.0 });
        let pred = gt.mapv(|v| if v != 0.0 { v - 0.1 } else { v });
        let mut pred = pred;
        pred[[0, 6]] = -0.1;
        let err = frame_errors(
            to_euler(&s, gt.view()).view(),
            to_euler(&s, pred.view()).view(),
        );
        for e in err {
            assert!((e - 0.1).abs() < 1e-6, "{e}");
        }
    }

    #[test]
    fn joint_errors_split_the_frame_error() {
        // Two joints move in the truth; the prediction gets one of them wrong by a known angle
        // and leaves the other frozen, so each joint's error is its own and their squares sum
        // to the frame's.
        let s = Skeleton::h36m();
        let (arm, leg) = (s.find("RightArm").unwrap(), s.find("LeftUpLeg").unwrap());
        let (JointRotation::ExpMap(a), JointRotation::ExpMap(l)) =
            (s.rotation(arm), s.rotation(leg))
        else {
            panic!("Human3.6M joints are exp-map");
        };
        let gt = Array2::from_shape_fn((6, 99), |(t, c)| {
            if c == a[0] || c == l[2] {
                0.05 * t as f64
            } else {
                0.0
            }
        });
        let mut pred = gt.clone();
        pred.column_mut(a[0]).mapv_inplace(|v| v + 0.2);
        pred.column_mut(l[2]).fill(0.0);
        let (g, p) = (to_euler(&s, gt.view()), to_euler(&s, pred.view()));
        let joints = joint_errors(&s, g.view(), p.view());
        let total = frame_errors(g.view(), p.view());
        for (t, &e) in total.iter().enumerate() {
            let squares: f64 = joints.iter().map(|(_, v)| v[t] * v[t]).sum();
            assert!(
                (squares - e * e).abs() < 1e-12,
                "frame {t}: {squares} vs {e}"
            );
        }
        for (j, errors) in &joints {
            let last = errors[5];
            match *j {
                j if j == arm => assert!((last - 0.2).abs() < 1e-6, "arm {last}"),
                j if j == leg => assert!((last - 0.25).abs() < 1e-6, "leg {last}"),
                _ => assert_eq!(last, 0.0, "joint {j}"),
            }
        }
    }
}
