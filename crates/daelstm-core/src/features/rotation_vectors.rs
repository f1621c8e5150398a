//! A BVH joint's Euler angles, read by the model as one rotation vector.
//!
//! Euler angles lock: where a joint's middle angle nears 90 degrees, its first and last angles
//! trade off, and a small bend of the body moves both far. Bandai-Namco's `Spine` sits there,
//! its middle angle at 83 degrees, and no one order keeps every joint of that rig clear
//! (`docs/experiments/2026-12-25-bvh-default.md`). A model that predicts the three angles apart
//! then mixes them into rotations the data never holds. So a joint near lock is read as the
//! rotation vector from its mean training rotation: three numbers that change as little as the
//! joint turns, whatever the order. The one cut lies 180 degrees from the mean, a turn the joint
//! rarely makes, as `Normalizer::fit_angles` puts an angle's cut. The plausibility check reads
//! rotations the same way.
//!
//! Read so, every joint below the body root kept Bandai-Namco's poses in range too, but slowed
//! its elderly walkers below the energy bar (`docs/experiments/2026-12-25-rotation-vectors.md`).
//! The body root stays in Euler angles: its facing turns all the way round in takes that walk
//! every way, and the root's own encodings ([`super::RootMotion`]) read it.

use glam::{DQuat, DVec3};
use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

use crate::rotation::{euler_to_quat, expmap_to_quat, quat_to_euler, quat_to_expmap};
use crate::skeleton::{Channel, JointRotation, RotationOrder, Skeleton};

/// One joint whose three Euler channels the model reads as a rotation vector, in degrees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VectorJoint {
    /// The frame columns of its Euler angles, in the order the file lists them.
    pub columns: [usize; 3],
    /// Their order.
    pub order: RotationOrder,
    /// Its mean rotation over the training frames, as a quaternion `[x, y, z, w]`.
    pub mean: [f64; 4],
}

impl VectorJoint {
    /// The joint at `columns` in `order`, its mean taken over every frame of `clips`. The mean
    /// quaternion is the normalised sum of the frames', each on the side of the sum so far, since
    /// `q` and `-q` are one rotation.
    pub fn fit(order: RotationOrder, columns: [usize; 3], clips: &[ArrayView2<f64>]) -> Self {
        let mut sum = glam::DVec4::ZERO;
        for row in clips.iter().flat_map(|c| c.outer_iter()) {
            let q = euler_to_quat(order, columns.map(|c| row[c].to_radians()));
            let v = glam::DVec4::from(q);
            sum += if v.dot(sum) < 0.0 { -v } else { v };
        }
        let mean = DQuat::from_vec4(sum).normalize();
        let mean = if mean.is_finite() {
            mean
        } else {
            DQuat::IDENTITY
        };
        VectorJoint {
            columns,
            order,
            mean: mean.to_array(),
        }
    }

    fn mean(&self) -> DQuat {
        DQuat::from_array(self.mean)
    }

    /// The rotation vector, in degrees, that takes the mean rotation to the one in `frame`.
    pub fn encode(&self, frame: &[f64]) -> [f64; 3] {
        let q = euler_to_quat(self.order, self.columns.map(|c| frame[c].to_radians()));
        quat_to_expmap(self.mean().inverse() * q)
            .to_array()
            .map(f64::to_degrees)
    }

    /// Writes the Euler angles, in degrees, of the rotation `vector` from the mean back into
    /// `frame`'s columns. Allocates nothing: the predictor calls it every step.
    pub fn decode(&self, vector: [f64; 3], frame: &mut [f64]) {
        let v = DVec3::from_array(vector.map(f64::to_radians));
        let q = self.mean() * expmap_to_quat(v);
        let angles = quat_to_euler(self.order, q);
        for (c, a) in self.columns.into_iter().zip(angles) {
            frame[c] = a.to_degrees();
        }
    }

    /// Reads the vector out of `frame`'s columns, as the normaliser leaves it, and writes the
    /// angles back in its place.
    pub fn decode_in_place(&self, frame: &mut [f64]) {
        let vector = self.columns.map(|c| frame[c]);
        self.decode(vector, frame);
    }

    /// Writes the vector of `frame`'s angles into the same columns.
    pub fn encode_in_place(&self, frame: &mut [f64]) {
        let vector = self.encode(frame);
        for (c, v) in self.columns.into_iter().zip(vector) {
            frame[c] = v;
        }
    }
}

/// How near 90 degrees a joint's middle Euler angle must come, in some training frame, for the
/// model to read the joint as a rotation vector. In Bandai-Namco's walks `Spine` reaches 90,
/// `LowerArm_L` 70 and `UpperArm_L` 60, the next 51; CMU's thumbs and finger bases 79-88, the
/// next 59.
pub const LOCK_DEG: f64 = 60.0;

/// The joints of `skeleton` whose Euler angles a model of `clips` reads as rotation vectors,
/// each as its index, order and columns: each with three rotation channels whose middle angle,
/// taken within 90 degrees, passes [`LOCK_DEG`] in some frame. The body root and the joints
/// above it keep their angles.
pub fn vector_joints(
    skeleton: &Skeleton,
    clips: &[ArrayView2<f64>],
) -> Vec<(usize, RotationOrder, [usize; 3])> {
    let root = skeleton.body_root();
    let mut above = vec![false; skeleton.len()];
    let mut j = Some(root);
    while let Some(k) = j {
        above[k] = true;
        j = skeleton.joints()[k].parent;
    }
    let near_lock = |order: RotationOrder, columns: [usize; 3]| {
        clips.iter().flat_map(|c| c.outer_iter()).any(|row| {
            let q = euler_to_quat(order, columns.map(|c| row[c].to_radians()));
            quat_to_euler(order, q)[1].to_degrees().abs() > LOCK_DEG
        })
    };
    (0..skeleton.len())
        .filter(|&j| !above[j])
        .filter_map(|j| {
            let rotations = skeleton.joints()[j]
                .channels
                .iter()
                .filter(|c| matches!(c, Channel::Rotation(_)))
                .count();
            match skeleton.rotation(j) {
                JointRotation::Euler(order, columns) if rotations == 3 => Some((j, order, columns)),
                _ => None,
            }
        })
        .filter(|&(_, order, columns)| near_lock(order, columns))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Axis;
    use ndarray::Array2;

    /// Near lock, two poses a few degrees apart differ by far more in their Euler angles than in
    /// their vectors; each frame comes back as the same rotation.
    #[test]
    fn a_joint_near_lock_moves_its_vector_as_little_as_it_turns() {
        let order = RotationOrder([Axis::Z, Axis::X, Axis::Y]);
        // A bend about the locked middle axis X at 85 to 89 degrees, each with a small twist:
        // ZXY angles whose Z and Y swing far apart.
        let frames: Vec<[f64; 3]> = (0..5)
            .map(|i| {
                let q = euler_to_quat(order, [0.0, (85.0 + i as f64).to_radians(), 0.0])
                    * DQuat::from_rotation_z((3.0 * i as f64).to_radians());
                quat_to_euler(order, q).map(f64::to_degrees)
            })
            .collect();
        let clip = Array2::from_shape_fn((5, 3), |(t, k)| frames[t][k]);
        let joint = VectorJoint::fit(order, [0, 1, 2], &[clip.view()]);
        let euler_swing = frames
            .iter()
            .map(|f| (f[0] - frames[0][0]).abs().max((f[2] - frames[0][2]).abs()))
            .fold(0.0, f64::max);
        let vectors: Vec<[f64; 3]> = frames.iter().map(|f| joint.encode(f)).collect();
        let vector_swing = vectors
            .iter()
            .map(|v| DVec3::from_array(*v).distance(DVec3::from_array(vectors[0])))
            .fold(0.0, f64::max);
        let turned = 4.0f64.hypot(12.0);
        assert!(
            euler_swing > 2.0 * turned,
            "Euler angles swing {euler_swing}"
        );
        assert!(vector_swing < 1.2 * turned, "vectors swing {vector_swing}");
        for (f, v) in frames.iter().zip(&vectors) {
            let mut back = [0.0; 3];
            joint.decode(*v, &mut back);
            let (a, b) = (
                euler_to_quat(order, f.map(f64::to_radians)),
                euler_to_quat(order, back.map(f64::to_radians)),
            );
            assert!(a.dot(b).abs() > 1.0 - 1e-12, "{f:?} came back as {back:?}");
        }
    }
}
