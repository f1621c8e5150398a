//! Rotations: exp-map, quaternion, rotation matrix and Euler angles, built on glam (f64).
//!
//! Two conventions meet here. BVH and glam rotate column vectors: a BVH joint with channels
//! `Zrotation Xrotation Yrotation` has the local rotation `Rz * Rx * Ry`, which is glam's intrinsic
//! [`glam::EulerRot::ZXY`]. The Human3.6M / CMU exp-map files come from code that multiplies *row*
//! vectors (`x * R`, Martinez et al.'s `forward_kinematics.py`): the Rodrigues matrix of an exp-map
//! `r` there acts as its transpose on column vectors. So a file's exp-map `r` is the column-vector
//! rotation by `-r`; [`local_from_file_expmap`] and [`file_expmap_from_local`] make that one flip.

use glam::{DMat3, DQuat, DVec3, EulerRot};

use crate::skeleton::{Axis, RotationOrder};

/// The rotation by angle `|r|` about the axis `r / |r|`.
pub fn expmap_to_quat(r: DVec3) -> DQuat {
    let angle = r.length();
    if angle < 1e-12 {
        // First-order expansion keeps tiny rotations smooth instead of dividing by zero.
        return DQuat::from_xyzw(r.x / 2.0, r.y / 2.0, r.z / 2.0, 1.0).normalize();
    }
    DQuat::from_axis_angle(r / angle, angle)
}

/// The exp-map of `q` with angle in `[0, pi]` (the shorter of `q` and `-q`).
pub fn quat_to_expmap(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q }.normalize();
    let v = q.xyz();
    let s = v.length();
    if s < 1e-12 {
        return 2.0 * v;
    }
    // atan2 is accurate at both ends, where acos(w) or asin(s) lose digits.
    let angle = 2.0 * s.atan2(q.w);
    v * (angle / s)
}

/// The column-vector local rotation stored as exp-map `r` in a Human3.6M / CMU exp-map file.
pub fn local_from_file_expmap(r: DVec3) -> DQuat {
    expmap_to_quat(-r)
}

/// The exp-map a Human3.6M / CMU file would store for the column-vector local rotation `q`.
pub fn file_expmap_from_local(q: DQuat) -> DVec3 {
    -quat_to_expmap(q)
}

fn glam_order(order: RotationOrder) -> EulerRot {
    use Axis::*;
    match order.0 {
        [X, Y, Z] => EulerRot::XYZ,
        [X, Z, Y] => EulerRot::XZY,
        [Y, X, Z] => EulerRot::YXZ,
        [Y, Z, X] => EulerRot::YZX,
        [Z, X, Y] => EulerRot::ZXY,
        [Z, Y, X] => EulerRot::ZYX,
        // Skeleton::new rejects repeated axes, so no BVH joint reaches here.
        other => panic!("rotation order {other:?} repeats an axis"),
    }
}

/// The rotation `R_a(angles[0]) * R_b(angles[1]) * R_c(angles[2])` of BVH order `abc`, angles in
/// radians.
pub fn euler_to_quat(order: RotationOrder, angles: [f64; 3]) -> DQuat {
    DQuat::from_euler(glam_order(order), angles[0], angles[1], angles[2])
}

/// Euler angles (radians) of `q` in BVH order `order`; the middle angle is in `[-pi/2, pi/2]`.
pub fn quat_to_euler(order: RotationOrder, q: DQuat) -> [f64; 3] {
    let (a, b, c) = q.to_euler(glam_order(order));
    [a, b, c]
}

/// A row-major 3x3 matrix, indexed `m[row][col]` as in numpy.
pub type RowMajor = [[f64; 3]; 3];

/// Martinez et al.'s `expmap2rotmat`, digit for digit: Rodrigues' formula with numpy's float32
/// epsilon added to the angle before dividing, so that a zero exp-map gives the identity.
pub fn martinez_expmap2rotmat(r: [f64; 3]) -> RowMajor {
    let theta = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    let eps = f32::EPSILON as f64;
    let [x, y, z] = r.map(|v| v / (theta + eps));
    let k = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]];
    let (sin, one_minus_cos) = (theta.sin(), 1.0 - theta.cos());
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let kk: f64 = (0..3).map(|l| k[i][l] * k[l][j]).sum();
            m[i][j] = f64::from(u8::from(i == j)) + sin * k[i][j] + one_minus_cos * kk;
        }
    }
    m
}

/// Martinez et al.'s `rotmat2euler`, branch for branch, including the gimbal case `R[0,2] = +-1`.
/// The angles `[e1, e2, e3]` satisfy `R^T = Rz(e3) * Ry(e2) * Rx(e1)`.
pub fn martinez_rotmat2euler(r: &RowMajor) -> [f64; 3] {
    let half_pi = std::f64::consts::FRAC_PI_2;
    if r[0][2] == 1.0 || r[0][2] == -1.0 {
        let e3 = 0.0;
        let delta = r[0][1].atan2(r[0][2]);
        if r[0][2] == -1.0 {
            [e3 + delta, half_pi, e3]
        } else {
            [-e3 + delta, -half_pi, e3]
        }
    } else {
        let e2 = -r[0][2].asin();
        let c = e2.cos();
        let e1 = (r[1][2] / c).atan2(r[2][2] / c);
        let e3 = (r[0][1] / c).atan2(r[0][0] / c);
        [e1, e2, e3]
    }
}

/// The Euler angles of the Martinez protocol for one exp-map triple of a file.
pub fn martinez_euler(r: [f64; 3]) -> [f64; 3] {
    martinez_rotmat2euler(&martinez_expmap2rotmat(r))
}

/// A glam matrix as row-major numbers.
pub fn to_row_major(m: DMat3) -> RowMajor {
    let c = m.to_cols_array_2d();
    [0, 1, 2].map(|i| [c[0][i], c[1][i], c[2][i]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn close(a: DQuat, b: DQuat, tol: f64) -> bool {
        // q and -q are the same rotation.
        a.dot(b).abs() > 1.0 - tol
    }

    fn vec3() -> impl Strategy<Value = DVec3> {
        (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z))
    }

    proptest! {
        #[test]
        fn expmap_quat_round_trip(r in vec3()) {
            prop_assume!(r.length() < PI - 1e-6);
            let back = quat_to_expmap(expmap_to_quat(r));
            prop_assert!((back - r).length() < 1e-9, "{r} -> {back}");
        }

        #[test]
        fn quat_matrix_round_trip(r in vec3()) {
            let q = expmap_to_quat(r);
            let m = DMat3::from_quat(q);
            prop_assert!(close(DQuat::from_mat3(&m), q, 1e-12));
            let v = DVec3::new(0.3, -1.2, 2.0);
            prop_assert!((m * v - q * v).length() < 1e-12);
        }

        #[test]
        fn euler_round_trip_in_every_order(a in -3.1..3.1f64, b in -1.55..1.55f64, c in -3.1..3.1f64) {
            for order in RotationOrder::ALL {
                let q = euler_to_quat(order, [a, b, c]);
                let back = quat_to_euler(order, q);
                prop_assert!(close(euler_to_quat(order, back), q, 1e-12), "{order}");
                prop_assert!((back[0] - a).abs() < 1e-7 && (back[1] - b).abs() < 1e-7 && (back[2] - c).abs() < 1e-7, "{order}: {back:?}");
            }
        }

        #[test]
        fn euler_order_is_bvh_composition(a in -3.1..3.1f64, b in -3.1..3.1f64, c in -3.1..3.1f64) {
            for order in RotationOrder::ALL {
                let axis = |x: Axis| [DVec3::X, DVec3::Y, DVec3::Z][x.index()];
                let [p, q, r] = order.0;
                let composed = DQuat::from_axis_angle(axis(p), a)
                    * DQuat::from_axis_angle(axis(q), b)
                    * DQuat::from_axis_angle(axis(r), c);
                prop_assert!(close(euler_to_quat(order, [a, b, c]), composed, 1e-12), "{order}");
            }
        }

        #[test]
        fn martinez_matrix_is_rodrigues(r in vec3()) {
            let m = martinez_expmap2rotmat(r.to_array());
            let g = to_row_major(DMat3::from_quat(expmap_to_quat(r)));
            for i in 0..3 { for j in 0..3 { prop_assert!((m[i][j] - g[i][j]).abs() < 1e-6); } }
        }

        #[test]
        fn martinez_euler_reconstructs_the_transpose(r in vec3()) {
            let m = martinez_expmap2rotmat(r.to_array());
            // Near gimbal lock (R[0,2] -> +-1) the division by cos(e2) magnifies the epsilon that
            // Martinez adds to the angle; the exact branches are tested in martinez_gimbal_branches.
            prop_assume!(m[0][2].abs() < 0.999);
            let [e1, e2, e3] = martinez_euler(r.to_array());
            let local = DMat3::from_rotation_z(e3) * DMat3::from_rotation_y(e2) * DMat3::from_rotation_x(e1);
            let t = to_row_major(local.transpose());
            for i in 0..3 { for j in 0..3 { prop_assert!((m[i][j] - t[i][j]).abs() < 1e-5); } }
            // ... which is the ZYX Euler decomposition of the file's column-vector local rotation.
            let zyx = quat_to_euler(RotationOrder([Axis::Z, Axis::Y, Axis::X]), local_from_file_expmap(r));
            let same = euler_to_quat(RotationOrder([Axis::Z, Axis::Y, Axis::X]), [e3, e2, e1]);
            prop_assert!(close(euler_to_quat(RotationOrder([Axis::Z, Axis::Y, Axis::X]), zyx), same, 1e-6));
        }

        #[test]
        fn file_expmap_convention_round_trips(r in vec3()) {
            prop_assume!(r.length() < PI - 1e-6);
            prop_assert!((file_expmap_from_local(local_from_file_expmap(r)) - r).length() < 1e-9);
        }
    }

    #[test]
    fn zero_rotation() {
        assert_eq!(expmap_to_quat(DVec3::ZERO), DQuat::IDENTITY);
        assert_eq!(quat_to_expmap(DQuat::IDENTITY), DVec3::ZERO);
        assert_eq!(martinez_euler([0.0; 3]), [0.0; 3]);
        let tiny = DVec3::new(1e-14, -2e-14, 0.0);
        assert!((quat_to_expmap(expmap_to_quat(tiny)) - tiny).length() < 1e-20);
    }

    #[test]
    fn angle_pi() {
        let r = DVec3::new(0.0, PI, 0.0);
        let q = expmap_to_quat(r);
        assert!((q.w).abs() < 1e-12);
        let back = quat_to_expmap(q);
        // +pi and -pi about the same axis are one rotation.
        assert!(
            (back.length() - PI).abs() < 1e-9 && back.y.abs() > PI - 1e-9,
            "{back}"
        );
        let m = martinez_expmap2rotmat(r.to_array());
        assert!((m[0][0] + 1.0).abs() < 1e-6 && (m[1][1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn martinez_gimbal_branches() {
        // R[0,2] = -1 exactly: e2 = +pi/2, e1 = atan2(R[0,1], -1), e3 = 0.
        let down = [[0.0, 0.5, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]];
        let e = martinez_rotmat2euler(&down);
        assert_eq!(e, [0.5f64.atan2(-1.0), PI / 2.0, 0.0]);
        let up = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]];
        assert_eq!(martinez_rotmat2euler(&up), [0.0, -PI / 2.0, 0.0]);
    }
}
