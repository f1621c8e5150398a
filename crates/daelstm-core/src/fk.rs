//! Forward kinematics: joint positions from a skeleton's offsets and a frame's channels.
//!
//! Column-vector convention throughout: a joint's world rotation is `W = W_parent * L` and its
//! position `p = p_parent + W_parent * t`, where `L` is its local rotation and `t` its local
//! translation. For the exp-map data this reproduces Martinez et al.'s row-vector
//! `xyz = offset * R_parent + xyz_parent` (see [`crate::rotation`] for the one sign flip).

use glam::{DQuat, DVec3};
use ndarray::{Array3, ArrayView1};

use crate::motion::Motion;
use crate::rotation::{euler_to_quat, local_from_file_expmap};
use crate::skeleton::{JointRotation, Skeleton};

/// Joint `j`'s local rotation in `frame`.
pub fn local_rotation(skeleton: &Skeleton, j: usize, frame: ArrayView1<f64>) -> DQuat {
    rotation_from(skeleton.rotation(j), frame)
}

/// The rotation that `rotation`'s channels hold in `frame`.
pub fn rotation_from(rotation: JointRotation, frame: ArrayView1<f64>) -> DQuat {
    match rotation {
        JointRotation::None => DQuat::IDENTITY,
        JointRotation::Euler(order, cols) => {
            euler_to_quat(order, cols.map(|c| frame[c].to_radians()))
        }
        JointRotation::ExpMap(cols) => {
            local_from_file_expmap(DVec3::from_array(cols.map(|c| frame[c])))
        }
    }
}

/// Joint `j`'s local translation in `frame`: its position channels where it has them (BVH files
/// give the full translation there, as Blender and most importers read it), its offset elsewhere.
pub fn local_translation(skeleton: &Skeleton, j: usize, frame: ArrayView1<f64>) -> DVec3 {
    let mut t = skeleton.joints()[j].offset;
    for (axis, col) in skeleton.position_columns(j).into_iter().enumerate() {
        if let Some(c) = col {
            t[axis] = frame[c];
        }
    }
    t
}

/// World position and rotation of every joint for one frame.
pub fn pose(skeleton: &Skeleton, frame: ArrayView1<f64>) -> Vec<(DVec3, DQuat)> {
    let mut world = vec![(DVec3::ZERO, DQuat::IDENTITY); skeleton.len()];
    pose_into(skeleton, frame, &mut world);
    world
}

/// [`pose`] into `world` (one entry per joint), without allocating.
pub fn pose_into(skeleton: &Skeleton, frame: ArrayView1<f64>, world: &mut [(DVec3, DQuat)]) {
    for (j, joint) in skeleton.joints().iter().enumerate() {
        let t = local_translation(skeleton, j, frame);
        let l = local_rotation(skeleton, j, frame);
        // Parents precede children (Skeleton::new checks it), so world[p] is already known.
        world[j] = match joint.parent {
            None => (t, l),
            Some(p) => {
                let (pp, pr) = world[p];
                (pp + pr * t, pr * l)
            }
        };
    }
}

/// Joint positions of every frame, `[frames, joints, 3]`, in the skeleton's unit.
pub fn positions(motion: &Motion) -> Array3<f64> {
    let skeleton = &motion.skeleton;
    let mut out = Array3::zeros((motion.num_frames(), skeleton.len(), 3));
    for (t, frame) in motion.frames.outer_iter().enumerate() {
        for (j, (p, _)) in pose(skeleton, frame).into_iter().enumerate() {
            for k in 0..3 {
                out[[t, j, k]] = p[k];
            }
        }
    }
    out
}

/// Lengths of every bone (joint to parent) in one frame of positions `[joints, 3]`; the root gets 0.
pub fn bone_lengths(skeleton: &Skeleton, positions: ndarray::ArrayView2<f64>) -> Vec<f64> {
    skeleton
        .joints()
        .iter()
        .enumerate()
        .map(|(j, joint)| match joint.parent {
            None => 0.0,
            Some(p) => {
                let d = &positions.row(j) - &positions.row(p);
                d.dot(&d).sqrt()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Axis, Channel, Joint};
    use ndarray::{Array1, Array2};
    use std::sync::Arc;

    /// Martinez et al.'s row-vector recursion, written out independently with plain arrays.
    fn martinez_fk(skeleton: &Skeleton, frame: &[f64]) -> Vec<[f64; 3]> {
        use crate::rotation::{RowMajor, martinez_expmap2rotmat};
        let matmul = |a: &RowMajor, b: &RowMajor| {
            let mut m = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
                }
            }
            m
        };
        let mut rot: Vec<RowMajor> = Vec::new();
        let mut xyz: Vec<[f64; 3]> = Vec::new();
        for (i, joint) in skeleton.joints().iter().enumerate() {
            let r = martinez_expmap2rotmat([frame[3 + 3 * i], frame[4 + 3 * i], frame[5 + 3 * i]]);
            let o = joint.offset.to_array();
            match joint.parent {
                None => {
                    rot.push(r);
                    xyz.push([o[0] + frame[0], o[1] + frame[1], o[2] + frame[2]]);
                }
                Some(p) => {
                    let rp = rot[p];
                    let x =
                        [0, 1, 2].map(|c| (0..3).map(|k| o[k] * rp[k][c]).sum::<f64>() + xyz[p][c]);
                    rot.push(matmul(&r, &rp));
                    xyz.push(x);
                }
            }
        }
        xyz
    }

    #[test]
    fn h36m_matches_martinez_row_vector_recursion() {
        let s = Skeleton::h36m();
        // A deterministic, non-trivial pose: every joint rotated by a different exp-map.
        let frame: Vec<f64> = (0..99)
            .map(|c| ((c * 37 % 23) as f64 - 11.0) * 0.09)
            .collect();
        let ours = pose(&s, Array1::from(frame.clone()).view());
        let theirs = martinez_fk(&s, &frame);
        for (j, ((p, _), q)) in ours.iter().zip(&theirs).enumerate() {
            // Martinez adds float32's epsilon to every angle before normalising the axis: a relative
            // 1e-7 per joint, so about 1e-4 mm over the 1 m chains; 1e-3 mm still catches any real
            // convention error (those move joints by centimetres).
            assert!(
                (*p - DVec3::from_array(*q)).length() < 1e-3,
                "joint {j}: {p} vs {q:?}"
            );
        }
    }

    #[test]
    fn bvh_fk_is_what_offsets_and_channels_imply() {
        // Root at (1, 2, 3) turned 90 degrees about y; a child one unit along x; a grandchild one
        // unit along x under a child turned 90 degrees about z.
        let joint = |name: &str, parent, offset, channels| Joint {
            name: name.into(),
            parent,
            offset,
            channels,
            end_site: None,
        };
        use Channel::*;
        let rot = vec![Rotation(Axis::Z), Rotation(Axis::X), Rotation(Axis::Y)];
        let s = Skeleton::new(vec![
            joint(
                "root",
                None,
                DVec3::ZERO,
                [Position(Axis::X), Position(Axis::Y), Position(Axis::Z)]
                    .into_iter()
                    .chain(rot.clone())
                    .collect(),
            ),
            joint("a", Some(0), DVec3::X, rot),
            joint("b", Some(1), DVec3::X, vec![]),
        ])
        .unwrap();
        let frames =
            Array2::from_shape_vec((1, 9), vec![1.0, 2.0, 3.0, 0.0, 0.0, 90.0, 90.0, 0.0, 0.0])
                .unwrap();
        let m = Motion::new(Arc::new(s), 30.0, frames).unwrap();
        let p = positions(&m);
        let at = |j: usize| DVec3::new(p[[0, j, 0]], p[[0, j, 1]], p[[0, j, 2]]);
        // Ry(90) maps +x to -z; then Rz(90) of `a` maps +x to +y, and Ry(90) leaves +y alone.
        assert!((at(0) - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-12);
        assert!((at(1) - DVec3::new(1.0, 2.0, 2.0)).length() < 1e-12);
        assert!((at(2) - DVec3::new(1.0, 3.0, 2.0)).length() < 1e-12);
        assert_eq!(
            bone_lengths(&m.skeleton, p.slice(ndarray::s![0, .., ..])),
            [0.0, 1.0, 1.0]
        );
    }
}
