//! Left-right mirroring of BVH takes: each take's mirror image, so that a model learns as many
//! turns to the right as to the left.
//!
//! The mirror image moves every joint where its partner's reflection in the world moves: the
//! left hand where the right one was, x negated. A rig's joint frames need not be mirror images
//! of their partners'. Bandai-Namco's lateral axis is y in `Hips` and z in `Chest`, and its right
//! arm points along -x where the left points along +x. So each joint `k` gets its own
//! reflection `Q_k`, a sign on each local axis, that takes its children's offsets to their
//! partners'. With `W` the world reflection, a mirrored joint's world rotation is
//! `W * G_partner * Q_k` (proper again); its local rotation `Q_parent * R_partner * Q_k` and its
//! local translation `Q_parent * t_partner`. Where the offsets leave a choice, as along a single
//! bone, the take itself decides: the candidate whose mirrored rotations lie nearest the joint's
//! own, as a wrong twist about the bone would not.

use glam::{DMat3, DQuat, DVec3};
use ndarray::{Array2, ArrayView2};

use crate::error::{Error, Result};
use crate::fk::{local_rotation, local_translation};
use crate::rotation::{euler_to_quat, quat_to_euler};
use crate::skeleton::{JointRotation, RotationOrder, Skeleton};

/// The world's reflection: x negated, y (up) and z kept.
const WORLD: DVec3 = DVec3::new(-1.0, 1.0, 1.0);

/// The reflections a joint's frame may take: one or all three axes negated.
const CANDIDATES: [DVec3; 4] = [
    DVec3::new(-1.0, 1.0, 1.0),
    DVec3::new(1.0, -1.0, 1.0),
    DVec3::new(1.0, 1.0, -1.0),
    DVec3::new(-1.0, -1.0, -1.0),
];

/// How far, as a share of the bone's length, a child's mirrored offset may miss its partner's.
const SYMMETRY_TOLERANCE: f64 = 0.25;

/// How one skeleton's frames are mirrored: each joint's partner and reflection.
#[derive(Clone, Debug)]
pub struct Mirror {
    partner: Vec<usize>,
    flip: Vec<DVec3>,
    /// The joints down to the body's root, whose translations carry its travel.
    travels: Vec<bool>,
}

/// The names `name`'s left-right partner may have: `_L` / `_R`, `.L` / `.R`, `Left` / `Right`,
/// or a leading `L` / `R` (CMU's `LHipJoint`, `lhand`). A joint none of whose names exists sits
/// on the body's midline.
fn partner_names(name: &str) -> Vec<String> {
    let mut names = Vec::new();
    for (from, to) in [("_L", "_R"), ("_R", "_L"), (".L", ".R"), (".R", ".L")] {
        for (from, to) in [(from, to), (&from.to_lowercase(), &to.to_lowercase())] {
            if let Some(stem) = name.strip_suffix(from) {
                names.push(format!("{stem}{to}"));
            }
        }
    }
    for (from, to) in [
        ("Left", "Right"),
        ("Right", "Left"),
        ("left", "right"),
        ("right", "left"),
    ] {
        if name.contains(from) {
            names.push(name.replacen(from, to, 1));
        }
    }
    for (from, to) in [('L', 'R'), ('R', 'L'), ('l', 'r'), ('r', 'l')] {
        if let Some(rest) = name.strip_prefix(from) {
            names.push(format!("{to}{rest}"));
        }
    }
    names
}

/// Euler angles (radians) of `q` in `order`, of its two solutions and every turn of each
/// angle the one nearest `near`: so that a mirrored take stays as continuous as the original.
fn nearest_euler(order: RotationOrder, q: DQuat, near: [f64; 3]) -> [f64; 3] {
    use std::f64::consts::{PI, TAU};
    let [a, b, c] = quat_to_euler(order, q);
    let unwrap = |v: f64, to: f64| v - TAU * ((v - to) / TAU).round();
    let mut best = [a, b, c];
    let mut best_gap = f64::INFINITY;
    for angles in [[a, b, c], [a + PI, PI - b, c + PI]] {
        // The second solution holds for some orders only; keep it where it gives `q` again.
        if euler_to_quat(order, angles).dot(q).abs() < 1.0 - 1e-9 {
            continue;
        }
        let angles = [0, 1, 2].map(|i| unwrap(angles[i], near[i]));
        let gap: f64 = (0..3).map(|i| (angles[i] - near[i]).powi(2)).sum();
        if gap < best_gap {
            (best, best_gap) = (angles, gap);
        }
    }
    best
}

impl Mirror {
    /// The mirror of `skeleton`, its joints' reflections fitted to its offsets and, where those
    /// leave a choice, to `frames` of one take. An error names a joint whose partner is missing
    /// or sits elsewhere in the hierarchy, or whose children have no mirror image.
    pub fn new(skeleton: &Skeleton, frames: ArrayView2<f64>) -> Result<Self> {
        let joints = skeleton.joints();
        let mut partner: Vec<usize> = (0..joints.len()).collect();
        for (k, joint) in joints.iter().enumerate() {
            if let Some(p) = partner_names(&joint.name)
                .iter()
                .find_map(|n| skeleton.find(n))
            {
                partner[k] = p;
            }
        }
        for (k, joint) in joints.iter().enumerate() {
            if let JointRotation::ExpMap(_) = skeleton.rotation(k) {
                return Err(Error::invalid(
                    &joint.name,
                    "mirroring reads BVH Euler angles",
                ));
            }
            let mirrored_parent = joints[k].parent.map(|p| partner[p]);
            if partner[partner[k]] != k || joints[partner[k]].parent != mirrored_parent {
                return Err(Error::invalid(
                    &joint.name,
                    format!(
                        "its partner `{}` has another parent",
                        joints[partner[k]].name
                    ),
                ));
            }
        }
        // The joints down to the body's root carry its travel, not a rest offset.
        let mut travels = vec![false; joints.len()];
        let mut j = skeleton.body_root();
        loop {
            travels[j] = true;
            match joints[j].parent {
                Some(p) => j = p,
                None => break,
            }
        }
        let first = frames.row(0);
        let mut flip = vec![WORLD; joints.len()];
        // Other joints keep their own translations: Bandai-Namco's repeat each offset, which
        // differs left to right by up to 0.4 mm, and a mirrored copy of the partner's would make
        // those channels tell mirrored takes apart.
        for k in 0..joints.len() {
            let above = joints[k].parent.map_or(WORLD, |p| flip[p]);
            // Each candidate's worst miss over k's children and end site.
            let mut bones: Vec<(DVec3, DVec3)> = (0..joints.len())
                .filter(|&d| joints[d].parent == Some(k) && !travels[d])
                .map(|d| {
                    (
                        local_translation(skeleton, d, first),
                        local_translation(skeleton, partner[d], first),
                    )
                })
                .collect();
            if let (Some(own), Some(theirs)) = (joints[k].end_site, joints[partner[k]].end_site) {
                bones.push((own, theirs));
            }
            let miss = |s: DVec3| {
                bones
                    .iter()
                    .map(|(own, theirs)| (s * *own - *theirs).length() / own.length().max(1e-9))
                    .fold(0.0, f64::max)
            };
            let misses = CANDIDATES.map(miss);
            let least = misses.iter().copied().fold(f64::INFINITY, f64::min);
            if least > SYMMETRY_TOLERANCE {
                return Err(Error::invalid(
                    &joints[k].name,
                    format!(
                        "its children have no mirror image in `{}`'s: their offsets miss by {:.0}%",
                        joints[partner[k]].name,
                        100.0 * least
                    ),
                ));
            }
            // Among the fitting candidates, the one whose mirrored rotations of the take lie
            // nearest the joint's own.
            let likeness = |s: DVec3| -> f64 {
                frames
                    .outer_iter()
                    .map(|f| {
                        let theirs = local_rotation(skeleton, partner[k], f);
                        let mirrored = reflect(above, theirs, s);
                        mirrored.dot(local_rotation(skeleton, k, f)).abs()
                    })
                    .sum()
            };
            flip[k] = (0..CANDIDATES.len())
                .filter(|&i| misses[i] <= least + 0.02)
                .map(|i| (likeness(CANDIDATES[i]), CANDIDATES[i]))
                .max_by(|a, b| a.0.total_cmp(&b.0))
                .expect("the least miss fits")
                .1;
        }
        Ok(Mirror {
            partner,
            flip,
            travels,
        })
    }

    /// The mirror image of `frames` (all of this skeleton), channel for channel.
    pub fn apply(&self, skeleton: &Skeleton, frames: ArrayView2<f64>) -> Array2<f64> {
        let joints = skeleton.joints();
        let mut out = frames.to_owned();
        let mut previous: Vec<Option<[f64; 3]>> = vec![None; joints.len()];
        for (t, frame) in frames.outer_iter().enumerate() {
            for k in 0..joints.len() {
                let theirs = self.partner[k];
                let above = joints[k].parent.map_or(WORLD, |p| self.flip[p]);
                if self.travels[k] {
                    let moved = above * local_translation(skeleton, theirs, frame);
                    for (axis, col) in skeleton.position_columns(k).into_iter().enumerate() {
                        if let Some(c) = col {
                            out[[t, c]] = moved[axis];
                        }
                    }
                }
                if let JointRotation::Euler(order, cols) = skeleton.rotation(k) {
                    let q = reflect(above, local_rotation(skeleton, theirs, frame), self.flip[k]);
                    // The first frame starts from the partner's own angles, reflected axis by axis.
                    let near = previous[k].unwrap_or_else(|| {
                        let theirs_cols = match skeleton.rotation(theirs) {
                            JointRotation::Euler(_, c) => c,
                            _ => cols,
                        };
                        [0, 1, 2].map(|i| {
                            let axis = order.0[i].index();
                            -self.flip[k][axis] * frame[theirs_cols[i]].to_radians()
                        })
                    });
                    let angles = nearest_euler(order, q, near);
                    for i in 0..3 {
                        out[[t, cols[i]]] = angles[i].to_degrees();
                    }
                    previous[k] = Some(angles);
                }
            }
        }
        out
    }
}

/// `Q_above * r * Q_own` as a rotation: both reflections negate one or three axes, so their
/// product with `r` is proper.
fn reflect(above: DVec3, r: DQuat, own: DVec3) -> DQuat {
    let m = DMat3::from_diagonal(above) * DMat3::from_quat(r) * DMat3::from_diagonal(own);
    DQuat::from_mat3(&m).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::pose;
    use crate::io::bvh::load_bvh;
    use std::path::Path;

    fn fixture(rel: &str) -> crate::motion::Motion {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures");
        load_bvh(&root.join(rel)).unwrap()
    }

    /// Mirrored, every joint of a real take stands where its partner's reflection stood, to
    /// within `tolerance` (the rig's own asymmetry); a held channel stays held; and mirroring
    /// twice gives the take again.
    fn mirrors_a_take(rel: &str, tolerance: f64) {
        let m = fixture(rel);
        let s = &m.skeleton;
        let mirror = Mirror::new(s, m.frames.view()).unwrap();
        let mirrored = mirror.apply(s, m.frames.view());
        let twice = mirror.apply(s, mirrored.view());
        let (mut worst, mut worst_twice) = (0.0f64, 0.0f64);
        for t in 0..m.frames.nrows() {
            let (own, image) = (pose(s, m.frames.row(t)), pose(s, mirrored.row(t)));
            let again = pose(s, twice.row(t));
            for k in 0..s.len() {
                let seen = WORLD * own[mirror.partner[k]].0;
                worst = worst.max((image[k].0 - seen).length());
                worst_twice = worst_twice.max((again[k].0 - own[k].0).length());
            }
        }
        // A channel the take holds still stays as it was, so no channel tells mirrored takes
        // apart from recorded ones.
        for c in 0..m.frames.ncols() {
            let column = m.frames.column(c);
            let held = column.iter().all(|v| (v - column[0]).abs() < 1e-9);
            let moved = mirrored
                .column(c)
                .iter()
                .any(|v| (v - column[0]).abs() > 1e-6);
            assert!(
                !(held && moved),
                "{rel}: channel {c} is held, and mirrored it moves"
            );
        }
        assert!(
            worst < tolerance,
            "{rel}: a joint misses its partner's image by {worst}"
        );
        assert!(
            worst_twice < 1e-6,
            "{rel}: mirrored twice, a joint moves {worst_twice}"
        );
    }

    /// Bandai-Namco's rig, whose right arm's frames point the other way along x: within 1 mm
    /// (its offsets differ left to right by 0.4 mm).
    #[test]
    fn mirrors_a_bandai_walk() {
        mirrors_a_take("bandai2/dataset-2_walk_normal_008.bvh", 0.1);
    }

    /// CMU's rig, whose partners' offsets differ more: 0.6 of its units at worst, against legs
    /// about 16 long.
    #[test]
    fn mirrors_a_cmu_walk() {
        mirrors_a_take("cmu/131_01.bvh", 1.0);
    }

    #[test]
    fn partners_are_named_either_way() {
        assert!(partner_names("Shoulder_L").contains(&"Shoulder_R".into()));
        assert!(partner_names("LeftUpLeg").contains(&"RightUpLeg".into()));
        assert!(partner_names("lhand").contains(&"rhand".into()));
        assert!(partner_names("RHipJoint").contains(&"LHipJoint".into()));
        assert!(partner_names("Spine").is_empty());
    }
}
