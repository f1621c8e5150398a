//! Features: the normalised vector a model sees for each frame.
//!
//! Per-dimension statistics come from the training clips. Dimensions whose standard deviation is
//! below [`CONSTANT_STD`] carry no motion (end sites, fixed finger joints, the root's unused
//! rotation ...) and are dropped from the model's input, then restored to their training mean.
//!
//! Euler angles wrap: a BVH joint held near 180 degrees jumps between +179 and -179, which is a
//! tiny turn but, scaled, the whole range of the feature, and a model then predicts the mean of
//! the two. So [`Normalizer::fit_angles`] finds each Euler channel's circular mean over the
//! training frames and takes every value at the turn within 180 degrees of it: the cut moves to
//! the opposite side, a pose the joint rarely holds. Values then come back from the model at that
//! turn, which is the same rotation.
//!
//! A joint below the body root whose Euler angles come near gimbal lock is read instead as one
//! rotation vector from its mean training rotation ([`rotation_vectors`]): a model that predicts
//! locked angles apart mixes them into rotations the data never holds.
//!
//! Before that, [`RootMotion`] may turn the root's horizontal position into its step from the
//! previous frame, so that a model of BVH takes does not depend on where in the room each was
//! recorded; [`RootTrack`] integrates the steps of a rollout back into positions.

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::skeleton::Skeleton;
use crate::steering::{CONTROL_WIDTH, FacingTrack, Steering};

pub mod rotation_vectors;

pub use rotation_vectors::{VectorJoint, vector_joints};

/// Standard deviation below which a dimension counts as constant (Martinez et al.).
pub const CONSTANT_STD: f64 = 1e-4;

/// How kept dimensions are scaled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scaling {
    /// `(x - min) / (max - min)`, into `[0, 1]`: the paper's choice (section 4.2).
    MinMax,
    /// `(x - mean) / std`: Martinez et al.'s choice.
    MeanStd,
}

/// Statistics of the training frames, and the map between full frames and model features.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// How kept dimensions are scaled.
    pub scaling: Scaling,
    /// Per-dimension mean of the training frames.
    pub mean: Vec<f64>,
    /// Per-dimension population standard deviation (numpy's default).
    pub std: Vec<f64>,
    /// Per-dimension minimum.
    pub min: Vec<f64>,
    /// Per-dimension maximum.
    pub max: Vec<f64>,
    /// Indices of the dimensions that are not constant: the model's features, in order.
    pub kept: Vec<usize>,
    /// Per dimension, for Euler angles (degrees): the centre of the turn values are taken at,
    /// see the module docs. Empty when no dimension is an angle (and in runs made before this
    /// existed, which saw angles as recorded).
    #[serde(default)]
    pub angle_centre: Vec<Option<f64>>,
    /// Joints whose three Euler channels are read as one rotation vector, in degrees; their
    /// columns' statistics are the vectors'. Empty for exp-map data, and in runs made before
    /// this existed, which read each angle on its own.
    #[serde(default)]
    pub vector_joints: Vec<VectorJoint>,
}

/// `v` degrees at the turn within 180 degrees of `centre`.
pub(crate) fn wrap_degrees(v: f64, centre: f64) -> f64 {
    v - 360.0 * ((v - centre) / 360.0).round()
}

impl Normalizer {
    /// Statistics over every frame of `clips` (all of the same width).
    pub fn fit<'a>(scaling: Scaling, clips: &[ArrayView2<'a, f64>]) -> Result<Self> {
        Self::fit_angles(scaling, clips, &[])
    }

    /// [`Self::fit`] where the dimensions `angles` are Euler angles in degrees: each is centred
    /// on its circular mean and its values taken within 180 degrees of that (module docs).
    pub fn fit_angles(
        scaling: Scaling,
        clips: &[ArrayView2<'_, f64>],
        angles: &[usize],
    ) -> Result<Self> {
        Self::fit_joints(scaling, clips, angles, &[])
    }

    /// [`Self::fit_angles`] where the Euler angles of each joint of `vectors` (its index, order
    /// and columns, as [`vector_joints`] gives them) are read as one rotation vector from its
    /// mean.
    pub fn fit_joints(
        scaling: Scaling,
        clips: &[ArrayView2<'_, f64>],
        angles: &[usize],
        vectors: &[(usize, crate::skeleton::RotationOrder, [usize; 3])],
    ) -> Result<Self> {
        let dim = clips.first().map_or(0, |c| c.ncols());
        if vectors.iter().flat_map(|(.., c)| c).any(|&c| c >= dim) {
            return Err(Error::invalid(
                "normalisation",
                format!("a joint's rotation columns lie beyond the frames' {dim}"),
            ));
        }
        let vector_joints: Vec<VectorJoint> = vectors
            .iter()
            .map(|&(_, order, columns)| VectorJoint::fit(order, columns, clips))
            .collect();
        let in_vector = |d: usize| vector_joints.iter().any(|v| v.columns.contains(&d));
        let mut angle_centre = vec![None; if angles.is_empty() { 0 } else { dim }];
        for &d in angles.iter().filter(|&&d| d < dim && !in_vector(d)) {
            let (sin, cos) = clips
                .iter()
                .flat_map(|c| c.column(d).to_vec())
                .fold((0.0, 0.0), |(s, c), v: f64| {
                    (s + v.to_radians().sin(), c + v.to_radians().cos())
                });
            angle_centre[d] = Some(sin.atan2(cos).to_degrees());
        }
        let wrapped: Vec<ndarray::Array2<f64>> = clips
            .iter()
            .map(|c| {
                // Row-major, whatever the caller's layout: each row is then one slice.
                let mut c = c.as_standard_layout().into_owned();
                for (d, centre) in angle_centre.iter().enumerate() {
                    if let Some(centre) = centre {
                        c.column_mut(d).mapv_inplace(|v| wrap_degrees(v, *centre));
                    }
                }
                for mut row in c.outer_iter_mut() {
                    let row = row
                        .as_slice_mut()
                        .expect("a row-major array's rows are slices");
                    vector_joints.iter().for_each(|v| v.encode_in_place(row));
                }
                c
            })
            .collect();
        let clips: Vec<_> = wrapped.iter().map(|c| c.view()).collect();
        let clips = clips.as_slice();
        let frames: usize = clips.iter().map(|c| c.nrows()).sum();
        if frames == 0 || clips.iter().any(|c| c.ncols() != dim) {
            return Err(Error::invalid(
                "normalisation",
                "needs at least one frame, and clips of one width",
            ));
        }
        let mut mean = vec![0.0; dim];
        let mut min = vec![f64::INFINITY; dim];
        let mut max = vec![f64::NEG_INFINITY; dim];
        for row in clips.iter().flat_map(|c| c.outer_iter()) {
            for (d, &v) in row.iter().enumerate() {
                mean[d] += v;
                min[d] = min[d].min(v);
                max[d] = max[d].max(v);
            }
        }
        mean.iter_mut().for_each(|m| *m /= frames as f64);
        // Two passes: the sum of squared deviations is exact where sum-of-squares would cancel.
        let mut var = vec![0.0; dim];
        for row in clips.iter().flat_map(|c| c.outer_iter()) {
            for (d, &v) in row.iter().enumerate() {
                var[d] += (v - mean[d]).powi(2);
            }
        }
        let std: Vec<f64> = var.iter().map(|v| (v / frames as f64).sqrt()).collect();
        let kept = (0..dim).filter(|&d| std[d] >= CONSTANT_STD).collect();
        Ok(Normalizer {
            scaling,
            mean,
            std,
            min,
            max,
            kept,
            angle_centre,
            vector_joints,
        })
    }

    /// Dimension `d`'s value `v` as the statistics saw it (an angle at its turn).
    fn seen(&self, d: usize, v: f64) -> f64 {
        match self.angle_centre.get(d) {
            Some(Some(centre)) => wrap_degrees(v, *centre),
            _ => v,
        }
    }

    /// Width of a full frame.
    pub fn frame_dim(&self) -> usize {
        self.mean.len()
    }

    /// Width of a model feature vector (the kept dimensions).
    pub fn feature_dim(&self) -> usize {
        self.kept.len()
    }

    fn scale(&self, d: usize) -> (f64, f64) {
        match self.scaling {
            Scaling::MinMax => (self.min[d], self.max[d] - self.min[d]),
            Scaling::MeanStd => (self.mean[d], self.std[d]),
        }
    }

    /// Model features of full frames `[frames, frame_dim]` -> `[frames, feature_dim]`.
    pub fn normalize(&self, frames: ArrayView2<f64>) -> Result<Array2<f32>> {
        self.check_width(frames.ncols(), self.frame_dim(), "frames")?;
        let mut out = Array2::zeros((frames.nrows(), self.feature_dim()));
        for (frame, mut f) in frames.outer_iter().zip(out.outer_iter_mut()) {
            let f = f.as_slice_mut().expect("a fresh array is contiguous");
            match frame.as_slice() {
                Some(frame) => self.normalize_into(frame, f),
                None => self.normalize_into(&frame.to_vec(), f),
            }
        }
        Ok(out)
    }

    /// Full frames of model features, constant dimensions restored to their training mean.
    pub fn denormalize(&self, features: ArrayView2<f32>) -> Result<Array2<f64>> {
        self.check_width(features.ncols(), self.feature_dim(), "features")?;
        let mut out = Array2::zeros((features.nrows(), self.frame_dim()));
        for (f, mut o) in features.outer_iter().zip(out.outer_iter_mut()) {
            let o = o.as_slice_mut().expect("a fresh array is contiguous");
            match f.as_slice() {
                Some(f) => self.denormalize_into(f, o),
                None => self.denormalize_into(&f.to_vec(), o),
            }
        }
        Ok(out)
    }

    /// One full frame of one feature vector, written into `frame` without allocating (the
    /// predictor's per-step path). Panics unless the widths are `feature_dim` and `frame_dim`.
    pub fn denormalize_into(&self, features: &[f32], frame: &mut [f64]) {
        assert_eq!(features.len(), self.feature_dim(), "feature width");
        assert_eq!(frame.len(), self.frame_dim(), "frame width");
        frame.copy_from_slice(&self.mean);
        for (&d, &x) in self.kept.iter().zip(features) {
            let (offset, scale) = self.scale(d);
            frame[d] = x as f64 * scale + offset;
        }
        self.vector_joints
            .iter()
            .for_each(|v| v.decode_in_place(frame));
    }

    /// One feature vector of one full frame, written into `features` without allocating.
    /// Panics unless the widths are `frame_dim` and `feature_dim`.
    pub fn normalize_into(&self, frame: &[f64], features: &mut [f32]) {
        assert_eq!(frame.len(), self.frame_dim(), "frame width");
        assert_eq!(features.len(), self.feature_dim(), "feature width");
        for (&d, x) in self.kept.iter().zip(features.iter_mut()) {
            let (offset, scale) = self.scale(d);
            *x = ((self.seen(d, frame[d]) - offset) / scale) as f32;
        }
        for joint in &self.vector_joints {
            for (d, v) in joint.columns.into_iter().zip(joint.encode(frame)) {
                if let Ok(k) = self.kept.binary_search(&d) {
                    let (offset, scale) = self.scale(d);
                    features[k] = ((v - offset) / scale) as f32;
                }
            }
        }
    }

    /// Writes dimension `d`'s feature of `value` into `features`, if `d` is kept. Allocates
    /// nothing. A joint read as a rotation vector has no one dimension to set: `d` must not be
    /// one of its columns.
    pub fn set_feature(&self, d: usize, value: f64, features: &mut [f32]) {
        debug_assert!(
            !self.vector_joints.iter().any(|v| v.columns.contains(&d)),
            "column {d} is part of a rotation vector"
        );
        if let Some(k) = self.kept.iter().position(|&kept| kept == d) {
            let (offset, scale) = self.scale(d);
            features[k] = ((self.seen(d, value) - offset) / scale) as f32;
        }
    }

    /// `denormalize(normalize(frames))`: what a model's view of the data looks like in full frames.
    pub fn round_trip(&self, frames: ArrayView2<f64>) -> Result<Array2<f64>> {
        self.denormalize(self.normalize(frames)?.view())
    }

    fn check_width(&self, got: usize, want: usize, what: &str) -> Result<()> {
        if got == want {
            Ok(())
        } else {
            Err(Error::invalid(
                "normalisation",
                format!("{what} have {got} dimensions, the statistics {want}"),
            ))
        }
    }
}

/// How the root's horizontal position (x and z; y is up) reaches the model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RootMotion {
    /// As recorded. Human3.6M's protocol trains so (its takes share one capture volume) and its
    /// metrics ignore the root.
    #[default]
    Absolute,
    /// The root joint's, as the step from the previous frame: what runs made before [`Self::Steps`]
    /// saw.
    Velocity,
    /// Every joint's horizontal position channels as the step from the previous frame, so that
    /// the joint that travels is covered wherever it is: the root in CMU's files, `Hips` below a
    /// `joint_Root` that stays at the origin in Bandai-Namco's. A take recorded elsewhere in the
    /// room is then no extrapolation for the model, and a rollout walks on from wherever its seed
    /// ends. (Joints whose position channels only repeat their offset get steps of 0, which the
    /// normaliser drops as constant.)
    Steps,
    /// The body root's step and rotation in the previous frame's facing, then a control per
    /// frame: a steerable model ([`crate::steering`]).
    Facing(Steering),
}

impl RootMotion {
    /// The columns of `skeleton`'s frames this turns into steps from the previous frame: x and
    /// z position channels.
    pub fn columns(self, skeleton: &Skeleton) -> Vec<usize> {
        let horizontal = |j: usize| {
            let [x, _, z] = skeleton.position_columns(j);
            [x, z].into_iter().flatten()
        };
        match self {
            RootMotion::Absolute => Vec::new(),
            RootMotion::Velocity => horizontal(0).collect(),
            RootMotion::Steps => (0..skeleton.len()).flat_map(horizontal).collect(),
            // Steering::encode turns the body root's columns itself.
            RootMotion::Facing(_) => Vec::new(),
        }
    }

    /// Columns the model's data adds after the skeleton's channels: a steerable model's control.
    pub fn extra_columns(self) -> usize {
        match self {
            RootMotion::Facing(_) => CONTROL_WIDTH,
            _ => 0,
        }
    }

    /// Recorded `frames` of `skeleton` as the model's data. The first frame, having no
    /// predecessor, repeats the second one's step.
    pub fn encode(self, skeleton: &Skeleton, frames: ArrayView2<f64>) -> Array2<f64> {
        if let RootMotion::Facing(steering) = self {
            return steering.encode(skeleton, frames);
        }
        let mut out = frames.to_owned();
        let n = frames.nrows();
        for c in self.columns(skeleton) {
            for t in 1..n {
                out[[t, c]] = frames[[t, c]] - frames[[t - 1, c]];
            }
            out[[0, c]] = if n > 1 { out[[1, c]] } else { 0.0 };
        }
        out
    }
}

/// The body root's Euler channels whose values spread over more than [`FLIP_SPREAD_DEG`] across
/// `clips` of `skeleton` (full frames), from the 5th to the 95th percentile about their circular
/// mean; empty unless two or more do. One such channel is the facing of takes that walk every
/// way. Two mean that the root's rotation flips with the facing. Bandai-Namco's dataset-2 `Hips`
/// lie along x at rest: its takes that walk there and back differ by 180 degrees in Z and Y.
/// CMU 131's exporter keeps the middle angle within 90 degrees: a take that turns round jumps
/// by 180 in Z and X. A model that reads the angles as recorded learns both, averages them and
/// lays the figure down. A steerable model reads the root in its facing
/// ([`RootMotion::Facing`]), the same either way.
pub fn root_channels_that_flip(skeleton: &Skeleton, clips: &[ArrayView2<f64>]) -> Vec<String> {
    use crate::skeleton::JointRotation;
    let root = skeleton.body_root();
    let JointRotation::Euler(order, cols) = skeleton.rotation(root) else {
        return Vec::new();
    };
    let mut wide = Vec::new();
    for (axis, c) in order.0.into_iter().zip(cols) {
        let values: Vec<f64> = clips.iter().flat_map(|f| f.column(c).to_vec()).collect();
        let (sin, cos) = values.iter().fold((0.0, 0.0), |(s, k), v| {
            (s + v.to_radians().sin(), k + v.to_radians().cos())
        });
        let centre = f64::atan2(sin, cos).to_degrees();
        let mut d: Vec<f64> = values
            .iter()
            .map(|&v| wrap_degrees(v, centre) - centre)
            .collect();
        if d.is_empty() {
            continue;
        }
        d.sort_by(f64::total_cmp);
        let at = |q: f64| d[((d.len() - 1) as f64 * q).round() as usize];
        if at(0.95) - at(0.05) > FLIP_SPREAD_DEG {
            wide.push(format!(
                "{} {}rotation",
                skeleton.joints()[root].name,
                axis.letter()
            ));
        }
    }
    if wide.len() >= 2 { wide } else { Vec::new() }
}

/// How far a root's Euler channel may spread before [`root_channels_that_flip`] counts it.
/// CMU's locomotion walks spread their root's channels over 14-23 degrees, Bandai-Namco's
/// dataset-1 over 18-120, and its dataset-2 walks over 23-358.
pub const FLIP_SPREAD_DEG: f64 = 90.0;

/// Where the root of one predicted sequence is: turns the frames a model predicts (encoded by a
/// [`RootMotion`]) back into recorded ones, one at a time and without allocating.
#[derive(Clone, Debug)]
pub struct RootTrack {
    columns: Vec<usize>,
    at: Vec<f64>,
    /// A steered character's facing and place, which it decodes instead.
    facing: Option<FacingTrack>,
}

impl RootTrack {
    /// A track that continues from the last of the recorded `frames` (the seed).
    pub fn after(root: RootMotion, skeleton: &Skeleton, frames: ArrayView2<f64>) -> Self {
        let facing = match root {
            RootMotion::Facing(steering) => Some(steering.track(skeleton, frames)),
            _ => None,
        };
        let columns = root.columns(skeleton);
        let last = frames.nrows().checked_sub(1);
        let at = columns
            .iter()
            .map(|&c| last.map_or(0.0, |t| frames[[t, c]]))
            .collect();
        RootTrack {
            columns,
            at,
            facing,
        }
    }

    /// A steered character's facing and place, or none for other models.
    pub fn facing(&self) -> Option<&FacingTrack> {
        self.facing.as_ref()
    }

    /// A steered character's facing and place, to turn; none for other models.
    pub fn facing_mut(&mut self) -> Option<&mut FacingTrack> {
        self.facing.as_mut()
    }

    /// Takes `shift` back from the x and z `columns` of the frame last decoded (a correction
    /// such as the foot plant's). Returns the shift in the step features the model predicted.
    pub fn slide(&mut self, columns: [usize; 2], shift: [f64; 2]) -> [f64; 2] {
        if let Some(f) = &mut self.facing {
            return f.slide(shift);
        }
        for (c, by) in columns.into_iter().zip(shift) {
            if let Some(k) = self.columns.iter().position(|&k| k == c) {
                self.at[k] -= by;
            }
        }
        shift
    }

    /// Rewrites the predicted `frame` as a recorded one, and moves the track on to it.
    pub fn decode(&mut self, frame: &mut [f64]) {
        if let Some(f) = &mut self.facing {
            f.decode(frame);
            return;
        }
        for (&c, at) in self.columns.iter().zip(&mut self.at) {
            *at += frame[c];
            frame[c] = *at;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{ShapeBuilder, array, s};

    /// The CMU walk: encoded as steps and integrated back from its first frame, every frame comes
    /// back; only the root's x and z change, and a step is far smaller than the distance walked.
    #[test]
    fn root_velocity_round_trips_a_real_walk() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/cmu/131_01.bvh"
        );
        let walk = crate::io::bvh::load_bvh(path).unwrap();
        let (sk, frames) = (&walk.skeleton, walk.frames.view());
        assert_eq!(RootMotion::Absolute.encode(sk, frames), frames);
        let columns = RootMotion::Velocity.columns(sk);
        assert_eq!(columns, vec![0, 2]);
        let encoded = RootMotion::Velocity.encode(sk, frames);
        let mut track = RootTrack::after(RootMotion::Velocity, sk, frames.slice(s![..1, ..]));
        let mut worst: f64 = 0.0;
        for t in 1..walk.num_frames() {
            let mut frame = encoded.row(t).to_vec();
            track.decode(&mut frame);
            for (c, (&a, &b)) in frame.iter().zip(frames.row(t)).enumerate() {
                if !columns.contains(&c) {
                    assert_eq!(a, b, "channel {c} changed");
                }
                worst = worst.max((a - b).abs());
            }
        }
        assert!(worst < 1e-9, "integrated root drifts by {worst}");
        let travel = frames[[walk.num_frames() - 1, 2]] - frames[[0, 2]];
        let step = encoded.column(2).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(step * 20.0 < travel.abs(), "step {step}, travel {travel}");
    }

    /// A Bandai-Namco take beside the same take turned round flips two of its `Hips` angles, as
    /// a CMU 131 take that turns round does; the take alone and a CMU walk flip none.
    #[test]
    fn roots_whose_angles_flip_with_the_heading_are_named() {
        let load = |name: &str| {
            crate::io::bvh::load_bvh(format!(
                "{}/../../tests/fixtures/{name}",
                env!("CARGO_MANIFEST_DIR")
            ))
            .unwrap()
        };
        let walk = load("bandai2/dataset-2_walk_normal_008.bvh");
        let sk = &*walk.skeleton;
        let crate::skeleton::JointRotation::Euler(order, cols) = sk.rotation(sk.body_root()) else {
            panic!("Bandai-Namco's Hips turn by Euler angles");
        };
        let mut back = walk.frames.clone();
        for mut frame in back.outer_iter_mut() {
            let q = crate::fk::rotation_from(sk.rotation(sk.body_root()), frame.view());
            let turned = glam::DQuat::from_rotation_y(std::f64::consts::PI) * q;
            for (c, a) in cols
                .into_iter()
                .zip(crate::rotation::quat_to_euler(order, turned))
            {
                frame[c] = a.to_degrees();
            }
        }
        let flipped = root_channels_that_flip(sk, &[walk.frames.view(), back.view()]);
        assert_eq!(flipped, ["Hips Zrotation", "Hips Yrotation"]);
        assert!(root_channels_that_flip(sk, &[walk.frames.view()]).is_empty());
        // CMU's walk keeps its heading. The take of CMU 131 turns round, and its exporter keeps
        // Y, the middle angle, within 90 degrees: Z and X jump by 180 as well.
        let walk = load("cmu-walk/35_33.bvh");
        assert!(root_channels_that_flip(&walk.skeleton, &[walk.frames.view()]).is_empty());
        let turns = load("cmu/131_01.bvh");
        let flipped = root_channels_that_flip(&turns.skeleton, &[turns.frames.view()]);
        assert_eq!(
            flipped,
            ["Hips Zrotation", "Hips Yrotation", "Hips Xrotation"]
        );
    }

    /// In Bandai-Namco's takes `joint_Root` stays at the origin and `Hips` below it travels:
    /// `Steps` makes the travelling joint's position steps (which `Velocity`, the root's alone,
    /// missed), and a track integrates them back exactly.
    #[test]
    fn steps_cover_the_joint_that_travels() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/bandai/dataset-1_walk_normal_002.bvh"
        );
        let walk = crate::io::bvh::load_bvh(path).unwrap();
        let (sk, frames) = (&walk.skeleton, walk.frames.view());
        let hips = sk.find("Hips").unwrap();
        let [Some(x), _, Some(z)] = sk.position_columns(hips) else {
            panic!("Hips has position channels");
        };
        let range = |c: usize, f: ArrayView2<f64>| {
            let col = f.column(c);
            col.fold(f64::MIN, |m, &v| m.max(v)) - col.fold(f64::MAX, |m, &v| m.min(v))
        };
        let travel = range(z, frames).max(range(x, frames));
        // (The fixture is one second of a walk nearly in place.)
        assert!(travel > 2.0, "Hips travel {travel} cm");
        assert!(!RootMotion::Velocity.columns(sk).contains(&z));
        let columns = RootMotion::Steps.columns(sk);
        assert!(columns.contains(&x) && columns.contains(&z));
        let encoded = RootMotion::Steps.encode(sk, frames);
        let mut track = RootTrack::after(RootMotion::Steps, sk, frames.slice(s![..1, ..]));
        for t in 1..walk.num_frames() {
            let mut frame = encoded.row(t).to_vec();
            track.decode(&mut frame);
            let worst = frame
                .iter()
                .zip(frames.row(t))
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(worst < 1e-9, "frame {t} off by {worst}");
        }
    }

    /// Bandai-Namco's walk, its joints near lock read as rotation vectors: every frame comes
    /// back as the same pose, by either path into features, and the `Spine` spreads over far
    /// fewer degrees as a vector than as Euler angles.
    #[test]
    fn rotation_vectors_keep_a_real_walk_and_calm_a_locked_spine() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/bandai2/dataset-2_walk_normal_008.bvh"
        );
        let walk = crate::io::bvh::load_bvh(path).unwrap();
        let (sk, frames) = (&walk.skeleton, walk.frames.view());
        let near = vector_joints(sk, &[frames]);
        let spine = sk.find("Spine").unwrap();
        let crate::skeleton::JointRotation::Euler(_, spine_cols) = sk.rotation(spine) else {
            panic!("Bandai-Namco's Spine has Euler channels");
        };
        assert!(near.iter().any(|&(j, ..)| j == spine));
        assert!(!near.iter().any(|&(j, ..)| j == sk.body_root()));
        // CMU's walk: only a thumb and a finger base come near lock, at 88 and 68 degrees.
        let cmu = crate::io::bvh::load_bvh(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/cmu-walk/35_33.bvh"
        ))
        .unwrap();
        let names: Vec<&str> = vector_joints(&cmu.skeleton, &[cmu.frames.view()])
            .iter()
            .map(|&(j, ..)| cmu.skeleton.joints()[j].name.as_str())
            .collect();
        assert_eq!(names, ["LeftFingerBase", "LThumb"]);
        let n = Normalizer::fit_joints(Scaling::MeanStd, &[frames], &sk.euler_columns(), &near)
            .unwrap();
        let features = n.normalize(frames).unwrap();
        let mut one = vec![0.0f32; n.feature_dim()];
        n.normalize_into(frames.row(7).as_slice().unwrap(), &mut one);
        assert_eq!(one.as_slice(), features.row(7).as_slice().unwrap());
        let back = n.denormalize(features.view()).unwrap();
        let mut worst: f64 = 0.0;
        for (a, b) in frames.outer_iter().zip(back.outer_iter()) {
            let (a, b) = (crate::fk::pose(sk, a), crate::fk::pose(sk, b));
            for ((pa, _), (pb, _)) in a.iter().zip(&b) {
                worst = worst.max(pa.distance(*pb));
            }
        }
        // f32 features of degrees: a few thousandths of a centimetre.
        assert!(worst < 0.01, "a joint moved {worst} cm");
        let plain =
            Normalizer::fit_angles(Scaling::MeanStd, &[frames], &sk.euler_columns()).unwrap();
        let euler_std: f64 = spine_cols.iter().map(|&c| plain.std[c]).sum();
        let vector_std: f64 = spine_cols.iter().map(|&c| n.std[c]).sum();
        assert!(
            vector_std < 0.5 * euler_std,
            "Spine: vector std {vector_std}, Euler {euler_std}"
        );
    }

    #[test]
    fn drops_constant_dims_and_restores_them() {
        let a = array![[1.0, 5.0, 0.0], [3.0, 5.0, 2.0]];
        let b = array![[2.0, 5.0, 4.0]];
        for scaling in [Scaling::MinMax, Scaling::MeanStd] {
            let n = Normalizer::fit(scaling, &[a.view(), b.view()]).unwrap();
            assert_eq!(n.kept, [0, 2]);
            // Clips in column-major order, as the classifier's windows come, fit alike.
            let mut by_column = Array2::zeros(a.dim().f());
            by_column.assign(&a);
            let n2 = Normalizer::fit(scaling, &[by_column.view(), b.view()]).unwrap();
            assert_eq!(n2, n);
            assert_eq!(n.mean, [2.0, 5.0, 2.0]);
            assert!((n.std[0] - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
            let f = n.normalize(a.view()).unwrap();
            assert_eq!(f.dim(), (2, 2));
            if scaling == Scaling::MinMax {
                assert_eq!(f, array![[0.0f32, 0.0], [1.0, 0.5]]);
            } else {
                assert!((f[[0, 0]] + 1.224_744_9).abs() < 1e-6);
            }
            let back = n.denormalize(f.view()).unwrap();
            assert!(back.iter().zip(&a).all(|(x, y)| (x - y).abs() < 1e-6));
            let json = serde_json::to_string(&n).unwrap();
            assert_eq!(serde_json::from_str::<Normalizer>(&json).unwrap(), n);
        }
    }

    /// A joint held near 180 degrees, recorded as +179 and -179 in turn: one cluster of values
    /// two degrees wide once centred, which the plain statistics see as 358 degrees wide.
    #[test]
    fn angles_near_the_cut_are_one_cluster() {
        let held = array![[179.0, 10.0], [-179.0, 11.0], [178.0, 12.0], [-177.0, 13.0]];
        let plain = Normalizer::fit(Scaling::MinMax, &[held.view()]).unwrap();
        assert_eq!(plain.max[0] - plain.min[0], 358.0);
        let n = Normalizer::fit_angles(Scaling::MinMax, &[held.view()], &[0]).unwrap();
        assert!(
            (n.max[0] - n.min[0] - 5.0).abs() < 1e-9,
            "{:?}",
            (n.min, n.max)
        );
        assert!(n.angle_centre[1].is_none());
        // Every path into features agrees, and the same rotation comes back.
        let f = n.normalize(held.view()).unwrap();
        let mut one = [0.0f32; 2];
        n.normalize_into(held.row(1).as_slice().unwrap(), &mut one);
        assert_eq!(one, [f[[1, 0]], f[[1, 1]]]);
        let back = n.denormalize(f.view()).unwrap();
        for (b, h) in back.iter().zip(&held) {
            let turns = (b - h) / 360.0;
            assert!((turns - turns.round()).abs() < 1e-9, "{b} is not {h}");
        }
        let column = back.column(0);
        let spread =
            column.fold(f64::MIN, |m, &v| m.max(v)) - column.fold(f64::MAX, |m, &v| m.min(v));
        assert!((spread - 5.0).abs() < 1e-4, "{column}");
        let json = serde_json::to_string(&n).unwrap();
        assert_eq!(serde_json::from_str::<Normalizer>(&json).unwrap(), n);
    }

    #[test]
    fn wrong_width_is_an_error() {
        let n =
            Normalizer::fit(Scaling::MeanStd, &[array![[1.0, 2.0], [2.0, 3.0]].view()]).unwrap();
        let err = n.normalize(array![[1.0, 2.0, 3.0]].view()).unwrap_err();
        assert!(
            err.to_string().contains("3 dimensions, the statistics 2"),
            "{err}"
        );
        assert!(Normalizer::fit(Scaling::MeanStd, &[]).is_err());
    }
}
