//! Joint positions of full frames measured from the body's root: what the position-based metrics
//! ([`crate::mpjpe`], [`crate::energy`], [`crate::dependency`]) compare.
//!
//! A prediction is judged on its pose, not on where the body has travelled: like the Euler-angle
//! protocol, which zeroes the global translation before comparing, every frame's joint positions are
//! taken relative to the body root's position in that frame.

use daelstm_core::fk::pose;
use daelstm_core::motion::check_frames;
use daelstm_core::{Error, Result, Skeleton};
use ndarray::{Array3, ArrayView2};

/// What is removed from each frame's joint positions before they are compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relative {
    /// The root's position is subtracted (travel removed); which way the body faces still counts.
    /// The default for MPJPE and energy: the Euler protocol's treatment of root translation.
    RootPosition,
    /// The root's position is subtracted and the result expressed in the root's own axes, so that
    /// turning on the spot changes nothing either. For the Human3.6M skeleton this equals zeroing
    /// the root's exp-map before forward kinematics, as the Euler protocol and LTD do.
    RootFrame,
}

/// Which joints a position metric looks at and how their positions are made comparable.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// The joint positions are measured from: see [`Skeleton::body_root`].
    pub root: usize,
    /// How positions are made relative to the root: see [`Relative`].
    pub relative: Relative,
    /// The joints averaged over: see [`default_joints`].
    pub joints: Vec<usize>,
}

impl Body {
    /// The defaults for `skeleton`: [`Skeleton::body_root`], [`Relative::RootPosition`], [`default_joints`].
    pub fn new(skeleton: &Skeleton) -> Body {
        Body {
            root: skeleton.body_root(),
            relative: Relative::RootPosition,
            joints: default_joints(skeleton),
        }
    }

    /// The same joints with `relative` instead.
    pub fn with_relative(mut self, relative: Relative) -> Body {
        self.relative = relative;
        self
    }
}

/// Names of the 22 Human3.6M joints that LTD / HRI (Mao et al.) average position errors over: all
/// 32 but the root, the hips, `Spine` (0.1 mm from the root) and the joints that sit on another
/// joint (the shoulders on the neck, the thumbs on the hands, the wrist sites on the wrist ends).
pub const H36M_JOINTS: [&str; 22] = [
    "RightLeg",
    "RightFoot",
    "RightToeBase",
    "RightToeSite",
    "LeftLeg",
    "LeftFoot",
    "LeftToeBase",
    "LeftToeSite",
    "Spine1",
    "Neck",
    "Head",
    "HeadSite",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "LeftThumbSite",
    "LeftWristEnd",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "RightThumbSite",
    "RightWristEnd",
];

/// The joints a position metric averages over by default. For the Human3.6M layout,
/// [`H36M_JOINTS`], so that numbers can be set beside the literature's. Otherwise every joint below
/// the [`Skeleton::body_root`] except those with a zero offset and no translation channels, which sit exactly
/// on their parent and would count it twice. The root itself is left out: relative to itself it
/// never moves, so it would only dilute the mean; joints above it (a ground-level BVH root) are not
/// part of the body.
pub fn default_joints(skeleton: &Skeleton) -> Vec<usize> {
    if skeleton.same_layout(&Skeleton::h36m()) {
        return H36M_JOINTS
            .iter()
            .map(|n| {
                skeleton
                    .find(n)
                    .expect("the Human3.6M layout has these joints")
            })
            .collect();
    }
    let root = skeleton.body_root();
    let joints = skeleton.joints();
    let mut below = vec![false; joints.len()];
    below[root] = true;
    let mut out = Vec::new();
    // Parents precede children, so one pass in order marks every descendant.
    for (j, joint) in joints.iter().enumerate().skip(root + 1) {
        if let Some(p) = joint.parent
            && below[p]
        {
            below[j] = true;
            let on_parent = joint.offset.to_array() == [0.0; 3]
                && skeleton.position_columns(j).iter().all(Option::is_none);
            if !on_parent {
                out.push(j);
            }
        }
    }
    out
}

/// Checks a ground truth and a prediction: full frames of `skeleton`, equally many, at least one.
pub(crate) fn check_pair(
    context: &str,
    skeleton: &Skeleton,
    gt: ArrayView2<f64>,
    pred: ArrayView2<f64>,
) -> Result<()> {
    check_frames(context, skeleton, gt)?;
    check_frames(context, skeleton, pred)?;
    if gt.nrows() != pred.nrows() {
        return Err(Error::invalid(
            context,
            format!(
                "ground truth has {} frames but the prediction {}",
                gt.nrows(),
                pred.nrows()
            ),
        ));
    }
    if gt.nrows() == 0 {
        return Err(Error::invalid(context, "there are no frames"));
    }
    Ok(())
}

/// Forward-kinematics positions `[frames, joints, 3]` of every joint, in the skeleton's unit, with
/// the root's position (and for [`Relative::RootFrame`] its rotation) removed frame by frame.
pub fn relative_positions(
    skeleton: &Skeleton,
    frames: ArrayView2<f64>,
    root: usize,
    relative: Relative,
) -> Result<Array3<f64>> {
    check_frames("relative positions", skeleton, frames)?;
    if root >= skeleton.len() {
        return Err(Error::invalid(
            "relative positions",
            format!(
                "root {root} is not a joint of a {}-joint skeleton",
                skeleton.len()
            ),
        ));
    }
    let mut out = Array3::zeros((frames.nrows(), skeleton.len(), 3));
    for (t, frame) in frames.outer_iter().enumerate() {
        let world = pose(skeleton, frame);
        let (origin, turn) = world[root];
        for (j, (p, _)) in world.iter().enumerate() {
            let q = match relative {
                Relative::RootPosition => *p - origin,
                Relative::RootFrame => turn.inverse() * (*p - origin),
            };
            for k in 0..3 {
                out[[t, j, k]] = q[k];
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array2, s};

    use crate::fixture;

    #[test]
    fn body_root_skips_a_ground_joint_above_the_hips() {
        assert_eq!(Skeleton::h36m().body_root(), 0);
        let cmu = fixture("cmu/131_01.bvh");
        assert_eq!(cmu.skeleton.joints()[cmu.skeleton.body_root()].name, "Hips");
        let bandai = fixture("bandai/dataset-1_walk_normal_002.bvh");
        assert_eq!(
            bandai.skeleton.joints()[bandai.skeleton.body_root()].name,
            "Hips"
        );
        // No joint above the hips or on its parent is scored.
        let names: Vec<&str> = default_joints(&bandai.skeleton)
            .into_iter()
            .map(|j| bandai.skeleton.joints()[j].name.as_str())
            .collect();
        assert!(!names.contains(&"joint_Root") && !names.contains(&"Hips"));
        assert!(names.contains(&"Head") && names.contains(&"Toes_L"));
    }

    #[test]
    fn h36m_defaults_are_the_22_joints_of_ltd() {
        // LTD's `joint_to_ignore` is [0, 1, 6, 11, 16, 20, 23, 24, 28, 31] in this joint order.
        let ignored = [0, 1, 6, 11, 16, 20, 23, 24, 28, 31];
        let expected: Vec<usize> = (0..32).filter(|j| !ignored.contains(j)).collect();
        assert_eq!(default_joints(&Skeleton::h36m()), expected);
    }

    #[test]
    fn root_frame_removes_travel_and_heading() {
        let s = Skeleton::h36m();
        let frames = Array2::from_shape_fn((3, 99), |(t, c)| ((t + 2 * c) % 7) as f64 * 0.07);
        let rel = |f: &Array2<f64>, r| relative_positions(&s, f.view(), 0, r).unwrap();
        let close = |a: &Array3<f64>, b: &Array3<f64>| (a - b).iter().all(|d| d.abs() < 1e-9);
        // Travel changes neither; the root is at the origin in both.
        let mut moved = frames.clone();
        moved.slice_mut(s![.., 0..3]).mapv_inplace(|v| v + 500.0);
        for r in [Relative::RootPosition, Relative::RootFrame] {
            assert!(close(&rel(&moved, r), &rel(&frames, r)));
            assert!(
                rel(&frames, r)
                    .slice(s![.., 0, ..])
                    .iter()
                    .all(|&v| v == 0.0)
            );
        }
        // In the root's frame the root's rotation is gone: the same as zeroing its exp-map.
        let mut unturned = frames.clone();
        unturned.slice_mut(s![.., 3..6]).fill(0.0);
        let root_frame = rel(&frames, Relative::RootFrame);
        assert!(close(&root_frame, &rel(&unturned, Relative::RootPosition)));
        assert!(!close(&root_frame, &rel(&frames, Relative::RootPosition)));
    }
}
