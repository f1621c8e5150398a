//! The dependency-graph F1 of the paper's section 4.5 (Table 4): whether a long prediction keeps
//! the coordination between body parts that the truth shows, whatever the exact poses.
//!
//! For five main joints (right leg, left leg, spine, left arm, right arm) a 3rd-order polynomial
//! regresses each joint's state from every other joint's along the sequence. A small residual means
//! the two move together (the paper: a nonlinear extension of inverse Pearson correlation). Joint
//! `i` gets an edge to `j` where its residual from `j` is below the median of its residuals from
//! all the others, and the F1 score compares the graph of the prediction with the truth's.
//!
//! Choices the paper leaves open, made here:
//! - **State.** A main joint is a group of skeleton joints ([`MainJoints`]); its state in a frame is
//!   the centroid of the group's forward-kinematics positions in the body root's frame
//!   ([`Relative::RootFrame`]). Removing the root's translation and rotation keeps walking in a
//!   circle from making every part look dependent on every other through the heading alone, and
//!   one 3-D point per part keeps the fit well posed on 2 s (50 frames at 25 fps).
//! - **Polynomial.** The full cubic in the three coordinates of the predicting joint (20 terms with
//!   the constant), each coordinate standardised first, fitted by least squares to all three
//!   coordinates of the predicted joint.
//! - **Residual.** `sqrt(SS_res / SS_tot)`: the residual norm divided by the predicted joint's own
//!   spread about its mean, i.e. `sqrt(1 - R^2)`. The graph is the same as with raw residuals (a
//!   row's threshold scales with the row), but the residual is unitless and a joint that does not
//!   move at all can be told apart: it has no residuals (`NaN`, `null` in JSON) and no edges.
//! - **Matrix.** The 5 x 5 matrix includes the diagonal (a joint predicts itself with residual 0, so
//!   it always has its self-loop unless it is still). With 4 distinct residuals per row and 2
//!   below their median, a graph has 15 edges and F1 moves in steps of 1/15, consistent with every
//!   value in the paper's Table 4 (0.60, 0.67, 0.73, 0.80, 0.87, 0.93; off the diagonal the steps
//!   would be tenths). [`DependencyScore::f1_off_diagonal`] leaves the
//!   diagonal out.
//! - **Horizon.** The graph at horizon `h` frames is fitted on the first `h` predicted frames.

use daelstm_core::body_parts::BodyPart;
use daelstm_core::{Error, Result, Skeleton};
use ndarray::{Array2, ArrayView2, s};
use serde::Serialize;

use crate::body::{Relative, check_pair, relative_positions};

/// The paper's horizons, in seconds (Table 4).
pub const PAPER_HORIZONS_S: [f64; 4] = [2.0, 4.0, 8.0, 12.0];

/// The paper's five main joints, in its order.
pub const MAIN_JOINT_NAMES: [&str; 5] = ["RightLeg", "LeftLeg", "Spine", "LeftArm", "RightArm"];

/// The fewest frames a graph is fitted on: twice the 20 terms of the cubic, so that the fit cannot
/// simply pass through every frame.
pub const MIN_FRAMES: usize = 40;

/// Residual differences below this count as ties: joints predicted equally well from two others
/// (affine copies of one another) must not get an edge from rounding noise.
const TIE: f64 = 1e-9;

/// Human3.6M joints (Martinez et al.'s names) of each main joint. The hips and the spine base are
/// included although they hardly move in the root's frame: they only shift the centroid, whose
/// motion is what is regressed.
const H36M_GROUPS: [(&str, [&str; 4]); 5] = [
    (
        "RightLeg",
        ["RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"],
    ),
    (
        "LeftLeg",
        ["LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"],
    ),
    ("Spine", ["Spine", "Spine1", "Neck", "Head"]),
    (
        "LeftArm",
        ["LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"],
    ),
    (
        "RightArm",
        ["RightShoulder", "RightArm", "RightForeArm", "RightHand"],
    ),
];

/// The main joints of a skeleton: named groups of its joints.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MainJoints {
    /// Each main joint's name and the skeleton joints (indices) it averages.
    pub groups: Vec<(String, Vec<usize>)>,
}

impl MainJoints {
    /// The default for `skeleton`: [`MainJoints::h36m`] where it has the Human3.6M joint names,
    /// else [`MainJoints::by_pattern`].
    pub fn for_skeleton(skeleton: &Skeleton) -> Result<MainJoints> {
        MainJoints::h36m(skeleton).or_else(|_| MainJoints::by_pattern(skeleton))
    }

    /// The Human3.6M groups, by Martinez et al.'s joint names: thigh, knee, ankle and toe for a
    /// leg; spine, upper spine, neck and head; shoulder, upper arm, forearm and hand for an arm.
    pub fn h36m(skeleton: &Skeleton) -> Result<MainJoints> {
        let groups: Vec<(&str, &[&str])> = H36M_GROUPS
            .iter()
            .map(|(name, joints)| (*name, &joints[..]))
            .collect();
        MainJoints::from_names(skeleton, &groups)
    }

    /// Groups found by common BVH naming ([`BodyPart::of_name`]). Fingers, thumbs and end sites
    /// are left out: they are small, noisy, and not in the paper's parts.
    pub fn by_pattern(skeleton: &Skeleton) -> Result<MainJoints> {
        let mut groups: Vec<(String, Vec<usize>)> = MAIN_JOINT_NAMES
            .iter()
            .map(|n| (n.to_string(), Vec::new()))
            .collect();
        for (j, joint) in skeleton.joints().iter().enumerate() {
            if let Some(part) = BodyPart::of_name(&joint.name) {
                groups[part as usize].1.push(j);
            }
        }
        if let Some((name, _)) = groups.iter().find(|(_, joints)| joints.is_empty()) {
            return Err(Error::invalid(
                "main joints",
                format!(
                    "no joint of the skeleton is named like a {name}: pass the groups by name \
                     (MainJoints::from_names)"
                ),
            ));
        }
        Ok(MainJoints { groups })
    }

    /// Groups given by the caller: `(main joint name, skeleton joint names)`, at least three groups
    /// (a median needs two residuals), each of at least one joint.
    pub fn from_names(skeleton: &Skeleton, groups: &[(&str, &[&str])]) -> Result<MainJoints> {
        if groups.len() < 3 {
            return Err(Error::invalid("main joints", "need at least three groups"));
        }
        let groups = groups
            .iter()
            .map(|(name, joints)| {
                if joints.is_empty() {
                    return Err(Error::invalid(
                        "main joints",
                        format!("{name} has no joints"),
                    ));
                }
                let indices = joints
                    .iter()
                    .map(|j| {
                        skeleton.find(j).ok_or_else(|| {
                            Error::invalid("main joints", format!("{name}: no joint `{j}`"))
                        })
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok((name.to_string(), indices))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(MainJoints { groups })
    }

    /// The names of the main joints, in order.
    pub fn names(&self) -> Vec<String> {
        self.groups.iter().map(|(n, _)| n.clone()).collect()
    }
}

/// Each main joint's state per frame, `[frames, 3]`: the centroid of its group's positions in the
/// body root's frame (see the module docs).
pub fn joint_states(
    skeleton: &Skeleton,
    joints: &MainJoints,
    frames: ArrayView2<f64>,
) -> Result<Vec<Array2<f64>>> {
    if let Some((name, _)) = joints
        .groups
        .iter()
        .find(|(_, g)| g.is_empty() || g.iter().any(|&j| j >= skeleton.len()))
    {
        return Err(Error::invalid(
            "main joints",
            format!("{name} has no joints or one outside the skeleton"),
        ));
    }
    let p = relative_positions(skeleton, frames, skeleton.body_root(), Relative::RootFrame)?;
    Ok(joints
        .groups
        .iter()
        .map(|(_, group)| {
            Array2::from_shape_fn((frames.nrows(), 3), |(t, k)| {
                group.iter().map(|&j| p[[t, j, k]]).sum::<f64>() / group.len() as f64
            })
        })
        .collect())
}

/// A dependency graph over the main joints.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Graph {
    /// The main joints, in order.
    pub names: Vec<String>,
    /// `residual[i][j]`: joint `i`'s normalised residual when regressed from joint `j`; 0 on the
    /// diagonal; `NaN` along a row whose joint does not move.
    pub residual: Vec<Vec<f64>>,
    /// `edges[i][j]`: `residual[i][j]` is below the median of row `i`'s off-diagonal residuals.
    pub edges: Vec<Vec<bool>>,
}

impl Graph {
    /// Number of edges, self-loops included.
    pub fn edge_count(&self) -> usize {
        self.edges.iter().flatten().filter(|&&e| e).count()
    }
}

/// The dependency graph of main-joint states (each `[frames, k]`, all with the same frames, at
/// least [`MIN_FRAMES`]), for states of the caller's own choosing.
pub fn graph_from_states(names: Vec<String>, states: &[ArrayView2<f64>]) -> Result<Graph> {
    let n = states.len();
    if n < 3 || names.len() != n {
        return Err(Error::invalid(
            "dependency graph",
            format!(
                "{n} states and {} names: need at least three of each, as many",
                names.len()
            ),
        ));
    }
    let frames = states[0].nrows();
    if frames < MIN_FRAMES || states.iter().any(|s| s.nrows() != frames || s.ncols() == 0) {
        return Err(Error::invalid(
            "dependency graph",
            format!("states need equally many frames, at least {MIN_FRAMES}"),
        ));
    }
    if states.iter().any(|s| s.iter().any(|v| !v.is_finite())) {
        return Err(Error::invalid("dependency graph", "a state is not finite"));
    }
    let bases: Vec<Vec<Vec<f64>>> = states.iter().map(|s| cubic_basis(*s)).collect();
    let mut residual = vec![vec![0.0; n]; n];
    let mut edges = vec![vec![false; n]; n];
    for i in 0..n {
        let Some(spread) = spread(states[i]) else {
            residual[i].fill(f64::NAN);
            continue;
        };
        for j in (0..n).filter(|&j| j != i) {
            residual[i][j] = (residual_ss(&bases[j], states[i]) / spread).sqrt();
        }
        let mut others: Vec<f64> = (0..n).filter(|&j| j != i).map(|j| residual[i][j]).collect();
        let threshold = median(&mut others);
        for j in 0..n {
            edges[i][j] = residual[i][j] < threshold - TIE;
        }
    }
    Ok(Graph {
        names,
        residual,
        edges,
    })
}

/// The sum of squares of `y`'s columns about their means; `None` where `y` does not move, so that
/// rounding noise in a frozen state is not fitted as if it were motion.
fn spread(y: ArrayView2<f64>) -> Option<f64> {
    let scale = 1.0 + y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let ss: f64 = y
        .columns()
        .into_iter()
        .map(|c| {
            let mean = c.mean().unwrap_or(0.0);
            c.iter().map(|v| (v - mean).powi(2)).sum::<f64>()
        })
        .sum();
    (ss > (1e-9 * scale).powi(2) * y.nrows() as f64).then_some(ss)
}

/// The median of `v` (numpy's: the mean of the middle two for an even count).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len().is_multiple_of(2) {
        (v[m - 1] + v[m]) / 2.0
    } else {
        v[m]
    }
}

/// An orthonormal basis (columns of length `frames`) of the span of every monomial of total degree
/// at most 3 in `x`'s standardised columns, the constant included. Only the span matters for a
/// least-squares residual, so it is built by modified Gram-Schmidt, twice over ("twice is enough"
/// for orthogonality), dropping monomials that add nothing new: a constant coordinate, or one that
/// is a function of the others already in the basis, is harmless.
fn cubic_basis(x: ArrayView2<f64>) -> Vec<Vec<f64>> {
    let frames = x.nrows();
    // Standardise each coordinate: cubes of raw millimetres would make the monomials differ by many
    // orders of magnitude and the projection lose digits. A coordinate that does not move is dropped
    // (dividing its rounding noise by its tiny spread would invent a signal).
    let coords: Vec<Vec<f64>> = x
        .columns()
        .into_iter()
        .filter_map(|c| {
            let mean = c.mean().unwrap_or(0.0);
            let std = c.std(0.0);
            let scale = 1.0 + c.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            (std > 1e-9 * scale).then(|| c.iter().map(|v| (v - mean) / std).collect())
        })
        .collect();
    let d = coords.len();
    let mut monomials: Vec<Vec<f64>> = vec![vec![1.0; frames]];
    for a in 0..d {
        monomials.push(coords[a].clone());
        for b in a..d {
            monomials.push((0..frames).map(|t| coords[a][t] * coords[b][t]).collect());
            for c in b..d {
                monomials.push(
                    (0..frames)
                        .map(|t| coords[a][t] * coords[b][t] * coords[c][t])
                        .collect(),
                );
            }
        }
    }
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(monomials.len());
    for mut v in monomials {
        let norm0 = dot(&v, &v).sqrt();
        for _ in 0..2 {
            for q in &basis {
                let c = dot(q, &v);
                v.iter_mut().zip(q).for_each(|(vi, qi)| *vi -= c * qi);
            }
        }
        let norm = dot(&v, &v).sqrt();
        // What is left of a monomial already in the span is rounding noise, ~1e-16 of its norm.
        if norm > 1e-9 * norm0 {
            v.iter_mut().for_each(|vi| *vi /= norm);
            basis.push(v);
        }
    }
    basis
}

/// Sum of squared least-squares residuals of `y`'s columns projected on the span of `basis`.
fn residual_ss(basis: &[Vec<f64>], y: ArrayView2<f64>) -> f64 {
    y.columns()
        .into_iter()
        .map(|c| {
            let mut r = c.to_vec();
            for _ in 0..2 {
                for q in basis {
                    let k = dot(q, &r);
                    r.iter_mut().zip(q).for_each(|(ri, qi)| *ri -= k * qi);
                }
            }
            dot(&r, &r)
        })
        .sum()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// F1 of `pred`'s edges against `truth`'s, `2 TP / (|truth| + |pred|)`, over the whole matrix
/// (`diagonal`) or without it. 1 when neither has an edge: they agree that nothing depends on
/// anything.
pub fn f1(truth: &Graph, pred: &Graph, diagonal: bool) -> f64 {
    let (mut tp, mut count) = (0usize, 0usize);
    for (i, (t, p)) in truth.edges.iter().zip(&pred.edges).enumerate() {
        for (j, (&a, &b)) in t.iter().zip(p).enumerate() {
            if i == j && !diagonal {
                continue;
            }
            tp += usize::from(a && b);
            count += usize::from(a) + usize::from(b);
        }
    }
    if count == 0 {
        1.0
    } else {
        2.0 * tp as f64 / count as f64
    }
}

/// The dependency F1 at one horizon.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DependencyScore {
    /// The horizon: the graphs are fitted on the first `frames` predicted frames.
    pub frames: usize,
    /// F1 over the whole 5 x 5 matrix, diagonal included: the paper's Table 4.
    pub f1: f64,
    /// F1 over the off-diagonal entries only.
    pub f1_off_diagonal: f64,
    /// The ground truth's graph.
    pub truth: Graph,
    /// The prediction's graph.
    pub pred: Graph,
}

/// The horizons in frames of `seconds` at `fps` (e.g. [`PAPER_HORIZONS_S`] at 25 fps: 50, 100,
/// 200, 300).
pub fn horizon_frames(seconds: &[f64], fps: f64) -> Vec<usize> {
    seconds.iter().map(|s| (s * fps).round() as usize).collect()
}

/// The dependency F1 between ground truth and prediction (`[frames, channels]` full frames of
/// `skeleton`) at each horizon in `horizons` (frames, from [`MIN_FRAMES`] up to the sequence's
/// length), with main joints `joints` (e.g. [`MainJoints::for_skeleton`]).
pub fn dependency_f1(
    skeleton: &Skeleton,
    joints: &MainJoints,
    gt: ArrayView2<f64>,
    pred: ArrayView2<f64>,
    horizons: &[usize],
) -> Result<Vec<DependencyScore>> {
    check_pair("dependency f1", skeleton, gt, pred)?;
    if let Some(h) = horizons.iter().find(|&&h| h < MIN_FRAMES || h > gt.nrows()) {
        return Err(Error::invalid(
            "dependency f1",
            format!(
                "horizon {h} frames: need {MIN_FRAMES} to {} (the frames given)",
                gt.nrows()
            ),
        ));
    }
    let truth = joint_states(skeleton, joints, gt)?;
    let predicted = joint_states(skeleton, joints, pred)?;
    horizons
        .iter()
        .map(|&h| {
            let graph = |states: &[Array2<f64>]| {
                let views: Vec<_> = states.iter().map(|s| s.slice(s![..h, ..])).collect();
                graph_from_states(joints.names(), &views)
            };
            let (truth, pred) = (graph(&truth)?, graph(&predicted)?);
            Ok(DependencyScore {
                frames: h,
                f1: f1(&truth, &pred, true),
                f1_off_diagonal: f1(&truth, &pred, false),
                truth,
                pred,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::zero_velocity;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("J{i}")).collect()
    }

    /// Two clusters: J0, J1, J2 affine in u; J3 = v and J4 a monotone cubic of v.
    fn clustered(frames: usize) -> Vec<Array2<f64>> {
        let u = |t: usize| (0.05 * t as f64).sin();
        let v = |t: usize| (0.23 * t as f64 + 1.0).cos();
        let column = |f: &dyn Fn(usize) -> f64| Array2::from_shape_fn((frames, 1), |(t, _)| f(t));
        vec![
            column(&u),
            column(&|t| 2.0 * u(t) + 1.0),
            column(&|t| 0.5 - u(t)),
            column(&v),
            column(&|t| v(t).powi(3) + 0.3 * v(t)),
        ]
    }

    fn graph(states: &[Array2<f64>]) -> Graph {
        let views: Vec<_> = states.iter().map(|s| s.view()).collect();
        graph_from_states(names(states.len()), &views).unwrap()
    }

    #[test]
    fn a_constructed_case_gives_the_known_graph() {
        let g = graph(&clustered(200));
        // J0..J2 predict one another exactly (residual ~1e-15), far better than from u's
        // independent v: each has edges to the other two. J3 and J4 are equally badly predicted
        // from the three affine copies of u (a tie at the median, so no edge) and well from each
        // other: one edge each. Every moving joint predicts itself: 5 self-loops, 13 edges.
        let mut expected = vec![vec![false; 5]; 5];
        for (i, row) in expected.iter_mut().enumerate() {
            row[i] = true;
        }
        for (i, j) in [
            (0, 1),
            (0, 2),
            (1, 0),
            (1, 2),
            (2, 0),
            (2, 1),
            (3, 4),
            (4, 3),
        ] {
            expected[i][j] = true;
        }
        assert_eq!(g.edges, expected, "{:?}", g.residual);
        assert!(g.residual[4][3] < 1e-9 && g.residual[0][1] < 1e-9);
        assert!(
            g.residual[3][0] > 0.99 && g.residual[3][4] < 0.2,
            "{:?}",
            g.residual
        );
        assert_eq!(g.edge_count(), 13);
        assert_eq!(f1(&g, &g, true), 1.0);
    }

    #[test]
    fn f1_counts_edges_by_hand() {
        let g = graph(&clustered(200));
        let mut p = g.clone();
        // Drop 3->4 (a miss) and add 3->0 (a false alarm): TP 12 of 13 + 13 edges, F1 = 24 / 26;
        // off the diagonal TP 7, 8 + 8 edges, F1 = 14 / 16.
        p.edges[3][4] = false;
        p.edges[3][0] = true;
        assert!((f1(&g, &p, true) - 24.0 / 26.0).abs() < 1e-12);
        assert!((f1(&g, &p, false) - 14.0 / 16.0).abs() < 1e-12);
        // A still joint has no residuals and no edges; all-still graphs agree perfectly.
        let mut still = clustered(60);
        still[4].fill(0.25);
        let s = graph(&still);
        assert!(s.residual[4].iter().all(|r| r.is_nan()) && !s.edges[4].iter().any(|&e| e));
        let frozen: Vec<_> = (0..5).map(|_| Array2::from_elem((60, 3), 7.0)).collect();
        let empty = graph(&frozen);
        assert_eq!((empty.edge_count(), f1(&empty, &empty, true)), (0, 1.0));
        assert_eq!(f1(&g, &empty, true), 0.0);
        assert!(graph_from_states(names(5), &[still[0].slice(s![..30, ..]); 5]).is_err());
    }

    #[test]
    fn main_joints_are_found_by_name() {
        let h36m = MainJoints::for_skeleton(&Skeleton::h36m()).unwrap();
        assert_eq!(h36m.names(), MAIN_JOINT_NAMES);
        assert_eq!(MAIN_JOINT_NAMES, BodyPart::ALL.map(BodyPart::name));
        assert_eq!(h36m.groups[0].1, [1, 2, 3, 4]);
        let names = |path: &str| {
            let m = crate::fixture(path);
            let j = MainJoints::for_skeleton(&m.skeleton).unwrap();
            j.groups
                .iter()
                .map(|(_, g)| {
                    g.iter()
                        .map(|&i| m.skeleton.joints()[i].name.clone())
                        .collect::<Vec<_>>()
                        .join(" ")
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(
            names("cmu/131_01.bvh"),
            [
                "RHipJoint RightHip RightKnee RightAnkle RightToe",
                "LHipJoint LeftHip LeftKnee LeftAnkle LeftToe",
                "lowerback Chest Chest2 lowerneck Neck Head",
                "LeftCollar LeftShoulder LeftElbow LeftWrist lhand",
                "RightCollar RightShoulder RightElbow RightWrist rhand",
            ]
        );
        assert_eq!(
            names("bandai/dataset-1_walk_normal_002.bvh"),
            [
                "UpperLeg_R LowerLeg_R Foot_R Toes_R",
                "UpperLeg_L LowerLeg_L Foot_L Toes_L",
                "Spine Chest Neck Head",
                "Shoulder_L UpperArm_L LowerArm_L Hand_L",
                "Shoulder_R UpperArm_R LowerArm_R Hand_R",
            ]
        );
        for name in ["lhumerus", "rfemur", "mixamorig:LeftForeArm", "Thigh.R"] {
            assert!(BodyPart::of_name(name).is_some(), "{name}");
        }
        for name in ["lowerback", "Hips", "LeftHandIndex1", "RightToeSite"] {
            assert_ne!(
                BodyPart::of_name(name).map(|p| p != BodyPart::Torso),
                Some(true),
                "{name}"
            );
        }
        let custom = MainJoints::from_names(
            &Skeleton::h36m(),
            &[
                ("a", &["Head"]),
                ("b", &["LeftHand"]),
                ("c", &["RightFoot"]),
            ],
        )
        .unwrap();
        assert_eq!(custom.groups[2].1, [3]);
        let nope: &[&str] = &["Nope"];
        assert!(MainJoints::from_names(&Skeleton::h36m(), &[("a", nope); 3]).is_err());
    }

    #[test]
    fn cmu_truth_scores_one_and_a_frozen_pose_zero() {
        let m = crate::fixture("cmu/131_01.bvh").resample(30.0).unwrap();
        let joints = MainJoints::for_skeleton(&m.skeleton).unwrap();
        // 120 -> 30 fps (25 does not divide 120): 248 frames, 6 s of truth and lags up to 2 s.
        let len = 180;
        let horizons = horizon_frames(&[2.0, 4.0, 6.0], m.fps);
        assert_eq!(horizons, [60, 120, 180]);
        let gt = m.frames.slice(s![..len, ..]);
        let same = dependency_f1(&m.skeleton, &joints, gt, gt, &horizons).unwrap();
        for score in &same {
            assert_eq!((score.f1, score.f1_off_diagonal), (1.0, 1.0));
            assert_eq!(score.truth.edge_count(), 15, "{:?}", score.truth.residual);
        }
        let frozen = zero_velocity(m.frames.slice(s![..1, ..]), len);
        let zero = dependency_f1(&m.skeleton, &joints, gt, frozen.view(), &horizons).unwrap();
        assert!(zero.iter().all(|s| s.f1 == 0.0 && s.pred.edge_count() == 0));
        for lag in [6, 30, 60] {
            let late = m.frames.slice(s![lag..lag + len, ..]);
            let f: Vec<String> = dependency_f1(&m.skeleton, &joints, gt, late, &horizons)
                .unwrap()
                .iter()
                .map(|s| format!("{:.3} ({:.3})", s.f1, s.f1_off_diagonal))
                .collect();
            println!("CMU 131_01 30 fps, truth {lag} frames later: F1 at 2/4/6 s {f:?}");
        }
        for (i, row) in same[2].truth.edges.iter().enumerate() {
            println!(
                "truth 6 s {:>8}: {row:?} {:.3?}",
                joints.names()[i],
                same[2].truth.residual[i]
            );
        }
        assert!(dependency_f1(&m.skeleton, &joints, gt, gt, &[30]).is_err());
        assert!(dependency_f1(&m.skeleton, &joints, gt, gt, &[181]).is_err());
    }
}
