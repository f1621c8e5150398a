//! Steering (the paper's section 6.5): a model that reads where its character should go.
//!
//! A character's facing is its body root's turn about the vertical: the twist about y of that
//! joint's rotation. A steerable model sees the root in the frame of the previous frame's facing:
//! its horizontal step and its rotation are turned back by that facing. Walking north and walking
//! east are then one motion to the model, and a character turning in circles never wraps an
//! angle. [`FacingTrack`] turns a rollout back into the room.
//!
//! Beside each frame the model reads a [`Control`]: the facing [`Steering::horizon`] frames
//! later, relative to the current one, and the root's speed over that time. Training derives it
//! from the clip itself, as PFNN and QuaterNet derive their trajectories; an engine sets it.

use glam::{DQuat, DVec3};
use ndarray::{Array2, ArrayView1, ArrayView2, ArrayViewMut1};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::fk::{pose, rotation_from};
use crate::rotation::{file_expmap_from_local, quat_to_euler};
use crate::skeleton::{JointRotation, Skeleton};

/// Columns a control takes beside the frame: the relative facing as cosine and sine, the speed.
pub const CONTROL_WIDTH: usize = 3;
/// How far ahead a control looks, in seconds.
pub const HORIZON_S: f64 = 0.5;
/// The figure height that speeds are measured against, as in the paper's section 4.4.
pub const FIGURE_HEIGHT_M: f64 = 1.7;
/// A character asked for less than this, in m/s, is stopping: it keeps its model's own pace,
/// and its foot plant holds the standing foot however the model swings it.
pub const STOP_SPEED: f64 = 0.3;

/// What a steerable model was trained with, saved in its run folder.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Steering {
    /// Frames ahead that a control describes.
    pub horizon: usize,
    /// Frames per second of the model.
    pub fps: f64,
    /// Skeleton units in one metre: the training figure's height over [`FIGURE_HEIGHT_M`].
    pub units_per_metre: f64,
}

/// Where one character should go.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Control {
    /// The facing wanted, in radians from the current one; positive turns left.
    pub heading: f64,
    /// The root's speed wanted over the floor, in m/s.
    pub speed: f64,
}

impl Control {
    /// The control's columns as the model reads them.
    pub fn columns(self) -> [f64; CONTROL_WIDTH] {
        [self.heading.cos(), self.heading.sin(), self.speed]
    }
}

/// `angle` taken into `(-pi, pi]`.
pub fn wrap(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let a = angle.rem_euclid(TAU);
    if a > PI { a - TAU } else { a }
}

/// The turn of `q` about the vertical: `q = R_y(yaw) * swing`, the swing about a horizontal axis.
pub fn yaw(q: DQuat) -> f64 {
    2.0 * q.y.atan2(q.w)
}

/// The body root's columns: its position and the rotation a facing is read from. The joints
/// above it (Bandai-Namco's `joint_Root`, which carries some takes across the room) are folded
/// into it: the model's data holds them at zero and the body root in the room.
#[derive(Clone, Debug)]
struct Root {
    joint: usize,
    x: usize,
    y: Option<usize>,
    z: usize,
    rotation: JointRotation,
    /// The channels of the joints above.
    above: Vec<usize>,
    /// Where the body root's parent lies with those channels at zero.
    origin: DVec3,
}

impl Root {
    fn of(skeleton: &Skeleton) -> Result<Root> {
        let joint = skeleton.body_root();
        let name = &skeleton.joints()[joint].name;
        let [x, y, z] = skeleton.position_columns(joint);
        let rotation = skeleton.rotation(joint);
        let (Some(x), Some(z), JointRotation::Euler(..) | JointRotation::ExpMap(_)) =
            (x, z, rotation)
        else {
            return Err(Error::invalid(
                "steering",
                format!(
                    "the body root `{name}` needs x and z position channels and rotation \
                     channels to be steered"
                ),
            ));
        };
        let parent = skeleton.joints()[joint].parent;
        let above = (0..joint).flat_map(|j| skeleton.channel_range(j)).collect();
        let zero = ndarray::Array1::zeros(skeleton.num_channels());
        let origin = parent.map_or(DVec3::ZERO, |p| pose(skeleton, zero.view())[p].0);
        Ok(Root {
            joint,
            x,
            y,
            z,
            rotation,
            above,
            origin,
        })
    }

    /// The body root's place and rotation in the room.
    fn world(&self, skeleton: &Skeleton, frame: ArrayView1<f64>) -> (DVec3, DQuat) {
        pose(skeleton, frame)[self.joint]
    }

    /// The body root's channels of `frame` as the model reads them: its horizontal `step`, its
    /// `height` in the room and its rotation `turn` in the previous frame's facing, the joints
    /// above it at zero.
    fn set_model(&self, step: DVec3, height: f64, turn: DQuat, mut frame: ArrayViewMut1<f64>) {
        self.above.iter().for_each(|&c| frame[c] = 0.0);
        (frame[self.x], frame[self.z]) = (step.x, step.z);
        if let Some(y) = self.y {
            frame[y] = height - self.origin.y;
        }
        self.set_rotation(turn, frame);
    }

    fn rotation(&self, frame: ArrayView1<f64>) -> DQuat {
        rotation_from(self.rotation, frame)
    }

    fn set_rotation(&self, q: DQuat, mut frame: ArrayViewMut1<f64>) {
        match self.rotation {
            JointRotation::Euler(order, cols) => {
                let angles = quat_to_euler(order, q);
                for (c, a) in cols.into_iter().zip(angles) {
                    frame[c] = a.to_degrees();
                }
            }
            JointRotation::ExpMap(cols) => {
                let r = file_expmap_from_local(q);
                for (c, v) in cols.into_iter().zip(r.to_array()) {
                    frame[c] = v;
                }
            }
            JointRotation::None => unreachable!("Root::of requires rotation channels"),
        }
    }
}

impl Steering {
    /// Whether `skeleton` can be steered: its body root travels and turns by channels.
    pub fn supports(skeleton: &Skeleton) -> Result<()> {
        Root::of(skeleton).map(|_| ())
    }

    /// The steering of a model trained at `fps` on `skeleton`, whose figure stands as tall as
    /// in the first of `frames`. Fails when the skeleton's body root cannot travel and turn.
    pub fn new(skeleton: &Skeleton, fps: f64, frames: ArrayView2<f64>) -> Result<Steering> {
        Root::of(skeleton)?;
        let first = frames
            .outer_iter()
            .next()
            .ok_or_else(|| Error::invalid("steering", "needs at least one frame"))?;
        let heights: Vec<f64> = pose(skeleton, first).iter().map(|(p, _)| p.y).collect();
        let height = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - heights.iter().copied().fold(f64::INFINITY, f64::min);
        if height.is_nan() || height <= 0.0 {
            return Err(Error::invalid("steering", "the figure has no height"));
        }
        Ok(Steering {
            horizon: ((HORIZON_S * fps).round() as usize).max(1),
            fps,
            units_per_metre: height / FIGURE_HEIGHT_M,
        })
    }

    /// Recorded `frames` of `skeleton` as a steerable model's data: the body root's step and
    /// rotation in the previous frame's facing, then the [`Control`] columns. The first frame
    /// repeats the second one's step and turn. A frame with less than the horizon left reads
    /// its control from the frames there are; the last repeats the one before.
    pub fn encode(&self, skeleton: &Skeleton, frames: ArrayView2<f64>) -> Array2<f64> {
        let root = Root::of(skeleton).expect("a steered skeleton was checked by Steering::new");
        let (n, width) = frames.dim();
        let world: Vec<(DVec3, DQuat)> = frames
            .outer_iter()
            .map(|f| root.world(skeleton, f))
            .collect();
        let facing: Vec<f64> = world.iter().map(|&(_, q)| yaw(q)).collect();
        let at: Vec<DVec3> = world
            .iter()
            .map(|&(p, _)| DVec3::new(p.x, 0.0, p.z))
            .collect();
        let mut out = Array2::zeros((n, width + CONTROL_WIDTH));
        out.slice_mut(ndarray::s![.., ..width]).assign(&frames);
        for t in 0..n {
            let (before, now) = match t {
                0 if n > 1 => (0, 1),
                0 => (0, 0),
                _ => (t - 1, t),
            };
            let back = DQuat::from_rotation_y(-facing[before]);
            let step = back * (at[now] - at[before]);
            let row = out.row_mut(t);
            root.set_model(step, world[t].0.y, back * world[now].1, row);
        }
        for t in 0..n {
            let end = (t + self.horizon).min(n - 1);
            let control = if end > t {
                let distance = (at[end] - at[t]).length() / self.units_per_metre;
                Control {
                    heading: wrap(facing[end] - facing[t]),
                    speed: distance * self.fps / (end - t) as f64,
                }
            } else if t > 0 {
                let before = out.slice(ndarray::s![t - 1, width..]).to_owned();
                out.slice_mut(ndarray::s![t, width..]).assign(&before);
                continue;
            } else {
                Control::default()
            };
            for (k, v) in control.columns().into_iter().enumerate() {
                out[[t, width + k]] = v;
            }
        }
        out
    }

    /// The track of a rollout that continues from the last of the recorded `frames`.
    pub fn track(&self, skeleton: &Skeleton, frames: ArrayView2<f64>) -> FacingTrack {
        let root = Root::of(skeleton).expect("a steered skeleton was checked by Steering::new");
        let (facing, at) = match frames.outer_iter().last() {
            Some(f) => {
                let (p, q) = root.world(skeleton, f);
                (yaw(q), DVec3::new(p.x, 0.0, p.z))
            }
            None => (0.0, DVec3::ZERO),
        };
        FacingTrack {
            root,
            facing,
            stepped: facing,
            at,
        }
    }
}

/// Where one steered character is and faces: turns the frames its model predicts back into the
/// room, one at a time and without allocating.
#[derive(Clone, Debug)]
pub struct FacingTrack {
    root: Root,
    facing: f64,
    /// The facing that the last step was taken in: the one before the frame last decoded.
    stepped: f64,
    at: DVec3,
}

impl FacingTrack {
    /// The facing of the frame last decoded, in radians about the vertical (not wrapped).
    pub fn facing(&self) -> f64 {
        self.facing
    }

    /// The body root's horizontal position after the frame last decoded (y is 0).
    pub fn position(&self) -> DVec3 {
        self.at
    }

    /// Turns the character by `radians` about the vertical from its next frame on.
    pub fn turn(&mut self, radians: f64) {
        self.facing += radians;
    }

    /// Takes `shift` (x and z in the room, such as the foot plant's) back from the frame last
    /// decoded. Returns the shift in that frame's step, as the model reads the step.
    pub fn slide(&mut self, shift: [f64; 2]) -> [f64; 2] {
        let room = DVec3::new(shift[0], 0.0, shift[1]);
        self.at -= room;
        let step = DQuat::from_rotation_y(-self.stepped) * room;
        [step.x, step.z]
    }

    /// Rewrites the predicted `frame` (the skeleton's channels first) as a recorded one, and
    /// moves the track on to it.
    pub fn decode(&mut self, frame: &mut [f64]) {
        let turn = DQuat::from_rotation_y(self.facing);
        let local = self.root.rotation(ArrayView1::from(&*frame));
        let step = DVec3::new(frame[self.root.x], 0.0, frame[self.root.z]);
        self.at += turn * step;
        self.stepped = self.facing;
        self.facing += yaw(local);
        frame[self.root.x] = self.at.x - self.root.origin.x;
        frame[self.root.z] = self.at.z - self.root.origin.z;
        self.root
            .set_rotation(turn * local, ArrayViewMut1::from(frame));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::bvh::load_bvh;
    use crate::motion::Motion;

    fn fixture(name: &str) -> Motion {
        load_bvh(format!(
            "{}/../../tests/fixtures/{name}",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap()
    }

    /// The world positions of the body's joints (the body root and below) in every frame.
    fn positions(skeleton: &Skeleton, frames: ArrayView2<f64>) -> Vec<DVec3> {
        let body = skeleton.body_root();
        frames
            .outer_iter()
            .flat_map(|f| pose(skeleton, f).into_iter().skip(body).map(|(p, _)| p))
            .collect()
    }

    /// `frames` turned by `angle` about the vertical and moved, as a take recorded facing
    /// elsewhere in the room.
    fn turned(skeleton: &Skeleton, frames: ArrayView2<f64>, angle: f64) -> Array2<f64> {
        let root = Root::of(skeleton).unwrap();
        let q = DQuat::from_rotation_y(angle);
        let mut out = frames.to_owned();
        for mut row in out.outer_iter_mut() {
            let (p, r) = root.world(skeleton, row.view());
            let p = q * p + DVec3::new(300.0, 0.0, -120.0) - root.origin;
            root.set_model(
                DVec3::new(p.x, 0.0, p.z),
                p.y + root.origin.y,
                q * r,
                row.view_mut(),
            );
        }
        out
    }

    /// On Bandai-Namco's rig (`Hips` below a static `joint_Root`) and CMU's: a take encoded and
    /// decoded from its first frame gives every joint back where it was; the same take turned
    /// and moved elsewhere in the room is the same data to the model; and the control reads the
    /// take's own speed and turn.
    #[test]
    fn a_take_is_the_same_motion_wherever_it_faces() {
        for name in ["bandai/dataset-1_walk_normal_002.bvh", "cmu/131_01.bvh"] {
            let m = fixture(name);
            let (sk, frames) = (&*m.skeleton, m.frames.view());
            let steering = Steering::new(sk, m.fps, frames).unwrap();
            let encoded = steering.encode(sk, frames);
            let width = sk.num_channels();
            assert_eq!(encoded.ncols(), width + CONTROL_WIDTH);

            let mut track = steering.track(sk, frames.slice(ndarray::s![..1, ..]));
            let mut decoded = Array2::zeros((m.num_frames() - 1, encoded.ncols()));
            for (t, mut row) in decoded.outer_iter_mut().enumerate() {
                row.assign(&encoded.row(t + 1));
                track.decode(row.as_slice_mut().unwrap());
            }
            let (want, got) = (
                positions(sk, frames.slice(ndarray::s![1.., ..])),
                positions(sk, decoded.slice(ndarray::s![.., ..width])),
            );
            let worst = want
                .iter()
                .zip(&got)
                .map(|(a, b)| a.distance(*b))
                .fold(0.0, f64::max);

            assert!(worst < 1e-6, "{name}: decoded joints are {worst} off");

            let elsewhere = steering.encode(sk, turned(sk, frames, 2.5).view());
            let differ = (&elsewhere - &encoded)
                .iter()
                .fold(0.0f64, |a, d| a.max(d.abs()));
            // Euler angles come back as the same rotations, so compare them as positions too.
            let (a, b) = (
                positions(sk, encoded.slice(ndarray::s![.., ..width])),
                positions(sk, elsewhere.slice(ndarray::s![.., ..width])),
            );
            let moved = a
                .iter()
                .zip(&b)
                .map(|(a, b)| a.distance(*b))
                .fold(0.0, f64::max);
            assert!(
                moved < 1e-6,
                "{name}: turned take encodes {moved} apart (values {differ})"
            );
            let controls = |e: &Array2<f64>| e.slice(ndarray::s![.., width..]).to_owned();
            let gap = (&controls(&elsewhere) - &controls(&encoded))
                .iter()
                .fold(0.0f64, |a, d| a.max(d.abs()));
            assert!(gap < 1e-9, "{name}: controls differ by {gap}");

            // A walk: the speed is a walker's, the heading a unit vector.
            let c = encoded.row(m.num_frames() / 2);
            let speed = c[width + 2];
            assert!((0.5..2.5).contains(&speed), "{name}: {speed} m/s");
            let unit = c[width].hypot(c[width + 1]);
            assert!((unit - 1.0).abs() < 1e-9);
        }
    }

    /// A body root that cannot travel by channels is named.
    #[test]
    fn an_unsteerable_skeleton_is_named() {
        use crate::skeleton::{Axis, Channel, Joint};
        let rotations = [Axis::Z, Axis::X, Axis::Y].map(Channel::Rotation).to_vec();
        let joint = |name: &str, parent, channels| Joint {
            name: name.into(),
            parent,
            offset: DVec3::Y,
            channels,
            end_site: None,
        };
        let still = Skeleton::new(vec![
            joint("Hips", None, rotations),
            joint("LeftLeg", Some(0), vec![]),
            joint("RightLeg", Some(0), vec![]),
        ])
        .unwrap();
        let err = Steering::supports(&still).unwrap_err().to_string();
        assert!(
            err.contains("body root `Hips` needs x and z position"),
            "{err}"
        );
    }
}
