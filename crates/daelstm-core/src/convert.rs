//! Re-expressing a motion's rotations: exp-map text to BVH Euler channels (so a Human3.6M clip opens
//! in Blender) and BVH to exp-map features. Positions stay as they are, so FK is unchanged.

use std::sync::Arc;

use ndarray::Array2;

use crate::error::Result;
use crate::fk::local_rotation;
use crate::motion::Motion;
use crate::rotation::{file_expmap_from_local, quat_to_euler};
use crate::skeleton::{Axis, Channel, Joint, JointRotation, RotationOrder, Skeleton};

/// How rotations are written after conversion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RotationFormat {
    /// BVH Euler channels (degrees) in this order.
    Euler(RotationOrder),
    /// Exp-map channels in the convention of the Human3.6M / CMU files.
    ExpMap,
}

/// `motion` with every joint's rotation channels rewritten in `format` (position channels first,
/// then the three rotation channels, as BVH exporters write them).
pub fn convert_rotations(motion: &Motion, format: RotationFormat) -> Result<Motion> {
    let src = &motion.skeleton;
    let rotation_channels: [Channel; 3] = match format {
        RotationFormat::Euler(order) => order.0.map(Channel::Rotation),
        RotationFormat::ExpMap => [Axis::X, Axis::Y, Axis::Z].map(Channel::ExpMap),
    };
    let joints: Vec<Joint> = src
        .joints()
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            let mut channels: Vec<Channel> = joint
                .channels
                .iter()
                .filter(|c| matches!(c, Channel::Position(_)))
                .copied()
                .collect();
            if src.rotation(j) != JointRotation::None {
                channels.extend(rotation_channels);
            }
            Joint {
                channels,
                ..joint.clone()
            }
        })
        .collect();
    let dst = Skeleton::new(joints)?;
    let mut frames = Array2::zeros((motion.num_frames(), dst.num_channels()));
    for (frame, mut out) in motion.frames.outer_iter().zip(frames.outer_iter_mut()) {
        for j in 0..src.len() {
            for (from, to) in src
                .position_columns(j)
                .into_iter()
                .zip(dst.position_columns(j))
            {
                if let (Some(from), Some(to)) = (from, to) {
                    out[to] = frame[from];
                }
            }
            let q = local_rotation(src, j, frame);
            let values = match (dst.rotation(j), format) {
                (JointRotation::None, _) => continue,
                (_, RotationFormat::Euler(order)) => quat_to_euler(order, q).map(f64::to_degrees),
                (_, RotationFormat::ExpMap) => file_expmap_from_local(q).to_array(),
            };
            let cols = match dst.rotation(j) {
                JointRotation::Euler(_, cols) | JointRotation::ExpMap(cols) => cols,
                JointRotation::None => unreachable!("skipped above"),
            };
            for (c, v) in cols.into_iter().zip(values) {
                out[c] = v;
            }
        }
    }
    Motion::new(Arc::new(dst), motion.fps, frames)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::positions;

    #[test]
    fn expmap_to_euler_and_back_keeps_joint_positions() {
        let s = Arc::new(Skeleton::h36m());
        let frames = Array2::from_shape_fn((3, 99), |(t, c)| {
            ((t * 13 + c * 29) % 31) as f64 * 0.07 - 1.0
        });
        let m = Motion::new(s, 50.0, frames).unwrap();
        let zxy = RotationOrder([Axis::Z, Axis::X, Axis::Y]);
        let euler = convert_rotations(&m, RotationFormat::Euler(zxy)).unwrap();
        assert_eq!(euler.skeleton.num_channels(), 99);
        assert_eq!(
            euler.skeleton.rotation(3),
            JointRotation::Euler(zxy, [12, 13, 14])
        );
        let back = convert_rotations(&euler, RotationFormat::ExpMap).unwrap();
        for other in [&euler, &back] {
            let d = &positions(&m) - &positions(other);
            assert!(
                d.iter().all(|v| v.abs() < 1e-6),
                "{}",
                d.iter().fold(0.0f64, |a, v| a.max(v.abs()))
            );
        }
    }
}
