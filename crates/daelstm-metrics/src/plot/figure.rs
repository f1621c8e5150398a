//! Stick figures: joint positions from forward kinematics, put into one display frame (y up, the
//! floor at 0, about a metre per unit) that every picture kind draws from, and the side of the body
//! each bone is on, so that left and right limbs get different colours.
//!
//! Motion files disagree on the up axis (BVH: Y; Martinez's Human3.6M skeleton: another) and on
//! units (millimetres, centimetres, inches), so both are read off the first sequence (the ground
//! truth, by convention) and applied to all: predictions stay comparable with the truth.

use daelstm_core::fk::positions;
use daelstm_core::{Error, Result, Skeleton};
use ndarray::{Array3, Axis};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DrawResult, Sequence};
use crate::dependency::MainJoints;

/// The height the first sequence's first pose is scaled to, in display units: a body of about
/// 1.7 m, whatever the file's unit.
pub const BODY_HEIGHT: f64 = 1.7;

/// How far the strip and GIF views turn away from a pure side view (radians): enough to see both
/// arms and both legs, little enough that a walk still reads left to right.
const OBLIQUE: f64 = 0.45;

/// The side of the body a joint is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The body's left (drawn blue).
    Left,
    /// The body's right (drawn red).
    Right,
    /// Hips, spine, neck and head (drawn dark grey).
    Centre,
}

impl Side {
    /// The colour bones on this side are drawn in.
    pub fn color(self) -> RGBColor {
        match self {
            Side::Left => RGBColor(31, 119, 180),
            Side::Right => RGBColor(214, 39, 40),
            Side::Centre => RGBColor(60, 60, 60),
        }
    }

    /// The number the HTML viewer's script uses for it.
    pub(crate) fn code(self) -> u8 {
        match self {
            Side::Centre => 0,
            Side::Left => 1,
            Side::Right => 2,
        }
    }
}

/// Each joint's side: a joint in a left or right leg or arm of [`MainJoints::for_skeleton`] is on
/// that side, and joints outside the groups (fingers, toe tips, end sites) take their parent's
/// side, so that a left hand's fingers are left too. A skeleton whose limbs cannot be told by name
/// is drawn all in the centre colour.
pub fn sides(skeleton: &Skeleton) -> Vec<Side> {
    let groups = MainJoints::for_skeleton(skeleton).ok();
    let mut sides: Vec<Side> = Vec::with_capacity(skeleton.len());
    for (j, joint) in skeleton.joints().iter().enumerate() {
        let grouped = groups.as_ref().and_then(|g| {
            g.groups
                .iter()
                .find(|(_, members)| members.contains(&j))
                .map(|(name, _)| name.as_str())
        });
        let side = match grouped {
            Some(name) if name.starts_with("Left") => Side::Left,
            Some(name) if name.starts_with("Right") => Side::Right,
            Some(_) => Side::Centre,
            // Parents precede children, so the parent's side is known.
            None => joint.parent.map_or(Side::Centre, |p| sides[p]),
        };
        sides.push(side);
    }
    sides
}

/// One sequence in display coordinates.
#[derive(Clone, Debug)]
pub struct Track {
    /// Its label.
    pub name: String,
    /// Frames per second.
    pub fps: f64,
    /// `[frames, joints, 3]`: x and z horizontal, y up, the first sequence's first pose standing
    /// on y = 0 with its body root above the origin, [`BODY_HEIGHT`] tall.
    pub points: Array3<f64>,
}

impl Track {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.points.dim().0
    }

    /// The frame shown at `seconds` from the start: the last one once the track has ended.
    pub fn frame_at(&self, seconds: f64) -> usize {
        ((seconds * self.fps).round().max(0.0) as usize).min(self.frames().saturating_sub(1))
    }

    /// Duration in seconds.
    pub fn seconds(&self) -> f64 {
        self.frames() as f64 / self.fps
    }
}

/// Sequences of one skeleton, ready to draw.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Each joint's parent.
    pub parents: Vec<Option<usize>>,
    /// Each joint's side.
    pub sides: Vec<Side>,
    /// The body root (see [`Skeleton::body_root`]): what a view follows.
    pub root: usize,
    /// The tracks, in the order given.
    pub tracks: Vec<Track>,
    /// Horizontal angle (radians, in the x-z plane from +x towards +z) of the oblique side view of
    /// the first pose: the screen's x axis in strips and GIFs, the HTML viewer's starting yaw.
    pub view: f64,
}

impl Scene {
    /// The joint positions of `sequences` in display coordinates. Every sequence must share the
    /// first one's skeleton layout and have a frame; the up axis, the unit and the view come from
    /// the first one's first frame.
    pub fn new(sequences: &[Sequence]) -> Result<Scene> {
        let first = sequences
            .first()
            .ok_or_else(|| Error::invalid("pictures", "no motion to draw"))?;
        let skeleton = &first.motion.skeleton;
        for s in sequences {
            if !s.motion.skeleton.same_layout(skeleton) {
                return Err(Error::invalid(
                    s.name,
                    format!(
                        "has another skeleton ({} joints) than {} ({} joints): draw motions of one skeleton together",
                        s.motion.skeleton.len(),
                        first.name,
                        skeleton.len()
                    ),
                ));
            }
            if s.motion.num_frames() == 0 {
                return Err(Error::invalid(s.name, "has no frames to draw"));
            }
        }
        let root = skeleton.body_root();
        let raw: Vec<Array3<f64>> = sequences.iter().map(|s| positions(s.motion)).collect();
        let (up, sign) = up_axis(skeleton, &raw[0], root);
        // Right-handed relabelling with y up: (x, y, z) = (w[b], s w[up], s w[a]), where
        // (up, a, b) is a cyclic order of the world axes (so e_up x e_a = e_b).
        let (a, b) = ((up + 1) % 3, (up + 2) % 3);
        let display = |p: &Array3<f64>| {
            let mut out = p.clone();
            for (mut o, w) in out.lanes_mut(Axis(2)).into_iter().zip(p.lanes(Axis(2))) {
                o[0] = w[b];
                o[1] = sign * w[up];
                o[2] = sign * w[a];
            }
            out
        };
        let mut tracks: Vec<Array3<f64>> = raw.iter().map(display).collect();
        // Joints above the body root (Bandai-Namco's `joint_Root`, iClone's `RL_BoneRoot`) stay
        // at the origin while the body walks away: drawn, they would be a bone from the floor to
        // the hips. They are drawn at the body root instead, with no bone into the body.
        let mut parents: Vec<Option<usize>> = skeleton.joints().iter().map(|j| j.parent).collect();
        let mut above = parents[root];
        parents[root] = None;
        while let Some(a) = above {
            for track in &mut tracks {
                let at_root = track.index_axis(Axis(1), root).to_owned();
                track.index_axis_mut(Axis(1), a).assign(&at_root);
            }
            above = parents[a];
        }
        let pose0 = tracks[0].index_axis(Axis(0), 0).to_owned();
        let (low, high) = pose0
            .column(1)
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &y| {
                (l.min(y), h.max(y))
            });
        let scale = if high - low > 1e-9 {
            BODY_HEIGHT / (high - low)
        } else {
            1.0
        };
        let origin = [pose0[[root, 0]], low, pose0[[root, 2]]];
        for track in &mut tracks {
            for mut p in track.lanes_mut(Axis(2)) {
                for k in 0..3 {
                    p[k] = (p[k] - origin[k]) * scale;
                }
            }
        }
        let sides = sides(skeleton);
        let view = view_angle(&sides, &tracks[0]);
        Ok(Scene {
            parents,
            sides,
            root,
            tracks: sequences
                .iter()
                .zip(tracks)
                .map(|(s, points)| Track {
                    name: s.name.to_string(),
                    fps: s.motion.fps,
                    points,
                })
                .collect(),
            view,
        })
    }

    /// Joint `j` of `track`'s frame `t` seen from the side: (screen x, height), with the body
    /// root's horizontal position at that frame removed when `centred`, so that a figure stays in
    /// its cell however far it walks.
    pub fn side_view(&self, track: usize, t: usize, centred: bool) -> Vec<(f64, f64)> {
        let p = &self.tracks[track].points;
        let (c, s) = (self.view.cos(), self.view.sin());
        let (rx, rz) = if centred {
            (p[[t, self.root, 0]], p[[t, self.root, 2]])
        } else {
            (0.0, 0.0)
        };
        (0..p.dim().1)
            .map(|j| {
                let (x, z) = (p[[t, j, 0]] - rx, p[[t, j, 2]] - rz);
                (c * x + s * z, p[[t, j, 1]])
            })
            .collect()
    }

    /// Draws a pose given by [`Scene::side_view`] on `area`, display unit `scale` pixels, the
    /// display origin (floor, centre) at pixel `origin`.
    pub(crate) fn draw_pose<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        pose: &[(f64, f64)],
        origin: (i32, i32),
        scale: f64,
        width: u32,
    ) -> DrawResult<DB> {
        let px = |(x, y): (f64, f64)| {
            (
                origin.0 + (x * scale).round() as i32,
                origin.1 - (y * scale).round() as i32,
            )
        };
        // Centre bones first, so that limbs crossing the spine stay visible.
        let mut order: Vec<usize> = (0..self.parents.len()).collect();
        order.sort_by_key(|&j| self.sides[j] != Side::Centre);
        for j in order {
            if let Some(p) = self.parents[j] {
                let style = self.sides[j].color().stroke_width(width);
                area.draw(&PathElement::new(vec![px(pose[p]), px(pose[j])], style))?;
            }
        }
        Ok(())
    }
}

/// The world axis pointing up and its sign: from the body root to the head
/// ([`Skeleton::head`]) in the first frame; failing that, the axis along which the pose is tallest.
fn up_axis(skeleton: &Skeleton, points: &Array3<f64>, root: usize) -> (usize, f64) {
    let at = |j: usize| [points[[0, j, 0]], points[[0, j, 1]], points[[0, j, 2]]];
    let largest = |v: [f64; 3]| {
        (0..3)
            .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))
            .expect("three axes")
    };
    if let Some(h) = skeleton.head() {
        let (r, h) = (at(root), at(h));
        let d = [h[0] - r[0], h[1] - r[1], h[2] - r[2]];
        let k = largest(d);
        if d[k].abs() > 1e-9 {
            return (k, d[k].signum());
        }
    }
    let mut extent = [0.0; 3];
    for (k, e) in extent.iter_mut().enumerate() {
        let column = points.slice(ndarray::s![0, .., k]);
        let (l, h) = column
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        *e = h - l;
    }
    (largest(extent), 1.0)
}

/// The oblique side view of `track`'s first pose: the facing direction is the horizontal
/// perpendicular to the line from the right-side joints to the left-side ones.
fn view_angle(sides: &[Side], track: &Array3<f64>) -> f64 {
    let mean = |side: Side| {
        let joints: Vec<usize> = (0..sides.len()).filter(|&j| sides[j] == side).collect();
        let n = joints.len().max(1) as f64;
        let sum = joints.iter().fold((0.0, 0.0), |(x, z), &j| {
            (x + track[[0, j, 0]], z + track[[0, j, 2]])
        });
        (sum.0 / n, sum.1 / n)
    };
    let (l, r) = (mean(Side::Left), mean(Side::Right));
    let lateral = (l.0 - r.0, l.1 - r.1);
    // With y up, the facing direction is lateral x up = (-lz, lx) in the x-z plane.
    let forward = if lateral.0.hypot(lateral.1) > 1e-9 {
        (-lateral.1, lateral.0)
    } else {
        (1.0, 0.0)
    };
    forward.1.atan2(forward.0) - OBLIQUE
}

#[cfg(test)]
mod tests {
    use super::*;
    use daelstm_core::Motion;

    use crate::fixture;

    #[test]
    fn a_ground_joint_above_the_hips_draws_no_bone_from_the_floor() {
        let m = fixture("bandai/dataset-1_walk_normal_002.bvh");
        let scene = Scene::new(&[Sequence {
            name: "truth",
            motion: &m,
        }])
        .unwrap();
        let (ground, hips) = (
            m.skeleton.find("joint_Root").unwrap(),
            m.skeleton.find("Hips").unwrap(),
        );
        assert_eq!(scene.root, hips);
        assert_eq!(scene.parents[hips], None);
        let p = &scene.tracks[0].points;
        assert_eq!(p.index_axis(Axis(1), ground), p.index_axis(Axis(1), hips));
    }

    #[test]
    fn limbs_get_sides_and_the_body_stands_up() {
        for path in ["cmu/131_01.bvh", "bandai/dataset-1_walk_normal_002.bvh"] {
            let m = fixture(path);
            let scene = Scene::new(&[Sequence {
                name: "truth",
                motion: &m,
            }])
            .unwrap();
            let s = &m.skeleton;
            let side = |name: &str| scene.sides[s.find(name).unwrap()];
            let (left_hand, right_foot, head) = if path.starts_with("cmu") {
                ("LeftWrist", "RightAnkle", "Head")
            } else {
                ("Hand_L", "Foot_R", "Head")
            };
            assert_eq!(side(left_hand), Side::Left, "{path}");
            assert_eq!(side(right_foot), Side::Right, "{path}");
            assert_eq!(side(head), Side::Centre, "{path}");
            // Standing: the head near the top of a 1.7-unit body, the feet near the floor.
            let p = &scene.tracks[0].points;
            let y = |name: &str| p[[0, s.find(name).unwrap(), 1]];
            assert!(
                y(head) > 1.3 && y(head) <= BODY_HEIGHT + 1e-9,
                "{path}: head {}",
                y(head)
            );
            assert!(y(right_foot) < 0.3, "{path}: foot {}", y(right_foot));
        }
    }

    #[test]
    fn the_h36m_skeleton_stands_up_too() {
        // Martinez's skeleton is not Y-up: the head must still come out above the feet.
        let s = std::sync::Arc::new(Skeleton::h36m());
        let m = Motion::new(s.clone(), 25.0, ndarray::Array2::zeros((2, 99))).unwrap();
        let scene = Scene::new(&[Sequence {
            name: "rest",
            motion: &m,
        }])
        .unwrap();
        let p = &scene.tracks[0].points;
        let y = |name: &str| p[[0, s.find(name).unwrap(), 1]];
        // The rest pose lifts the arms above the head, so the head is not the top: it must be
        // well above the body root, with the feet on the floor.
        let root = p[[0, scene.root, 1]];
        let (head, foot) = (y("Head"), y("LeftFoot"));
        assert!(
            head > root + 0.3 && root > foot + 0.5 && foot < 0.1,
            "head {head}, root {root}, foot {foot}"
        );
        assert_eq!(scene.sides[s.find("LeftHand").unwrap()], Side::Left);
        assert_eq!(scene.sides[s.find("RightToeSite").unwrap()], Side::Right);
    }
}
