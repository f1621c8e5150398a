//! The stepwise predictor an engine embeds: load a model once, prime it with a seed, then take
//! one pose per call. Poses come out as the model's feature vector, as the full frame of the
//! skeleton's channels, and as per-joint local rotations plus the root position, ready to drive
//! a skeleton. It runs on the hand-written [`Engine`], so a step allocates nothing.
//!
//! A batch of seeds advances together (a crowd of characters for the price of wider matrix
//! products); each sequence keeps its own recurrent state.

use std::ops::Deref;
use std::path::Path;
use std::sync::Arc;

use glam::{Quat, Vec3};
use ndarray::{Array2, ArrayView1, ArrayView2};

use super::Trained;
pub use super::engine::Precision;
use super::engine::{Engine, EngineState};
use super::foot_plant::FootPlant;
use super::pace::{MAX_PACE, MIN_PACE, Paced};
use crate::error::{Error, Result};
use crate::features::{RootMotion, RootTrack};
use crate::fk::{local_rotation, local_translation};
use crate::model::next_pose::NextPose;
use crate::run::RunState;
use crate::skeleton::Skeleton;
use crate::steering::{Control, STOP_SPEED};

/// A trained next-pose predictor, loaded once and shared by any number of [`Predictor`]s.
pub struct Model {
    run: RunState,
    engine: Engine,
}

impl Model {
    /// Loads the run folder at `path` (an `lstm3lr`, `erd`, `dae-lstm` or `srnn` run).
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        Ok(Self::from_trained(&Trained::load(path)?))
    }

    /// The same model as `trained`, laid out for stepping.
    pub fn from_trained(trained: &Trained) -> Self {
        Model {
            run: trained.state.clone(),
            engine: trained.model.engine(),
        }
    }

    /// `model` (built or trained in code) for frames of `run`'s skeleton and normaliser.
    pub fn new(run: RunState, model: &dyn NextPose) -> Self {
        Model {
            run,
            engine: Engine::from_model(model),
        }
    }

    /// The same model with its weights stored in `precision` (f32 unless chosen):
    /// `Model::load(path)?.with_precision(Precision::Bf16)` reads half the bytes per step, up to
    /// twice the frames per second at batch 1, each weight rounded to 8 significant bits;
    /// `Precision::Int8` a quarter, each weight row quantised to 255 levels.
    pub fn with_precision(self, precision: Precision) -> Self {
        Model {
            engine: self.engine.with_precision(precision),
            ..self
        }
    }

    /// What the run folder records: model, configs, data, command, normaliser.
    pub fn run(&self) -> &RunState {
        &self.run
    }

    /// The skeleton whose frames the model reads and writes.
    pub fn skeleton(&self) -> &Skeleton {
        &self.run.skeleton
    }

    /// Frames per second the model was trained at: one step is one frame of this rate.
    pub fn fps(&self) -> f64 {
        self.run.fps
    }

    /// The weights, laid out for stepping.
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// Writes `control` into sequence `i`'s pose of `input`, held within the range the model
    /// was trained on.
    fn set_control(&self, i: usize, control: Control, input: &mut [f32]) {
        let n = &self.run.normalizer;
        let dim = n.feature_dim();
        let channels = self.run.skeleton.num_channels();
        let features = &mut input[i * dim..(i + 1) * dim];
        for (k, v) in control.columns().into_iter().enumerate() {
            let d = channels + k;
            n.set_feature(d, v.clamp(n.min[d], n.max[d]), features);
        }
    }
}

/// One predicted pose of one sequence, borrowed from the predictor until its next step.
#[derive(Clone, Copy, Debug)]
pub struct Pose<'a> {
    /// The model's normalised feature vector.
    pub features: &'a [f32],
    /// The full frame: every channel of the skeleton, in file order and units.
    pub frame: &'a [f64],
    /// Each joint's rotation relative to its parent, in skeleton order.
    pub rotations: &'a [Quat],
    /// Each joint's translation from its parent: its position channels, or its offset. A rig
    /// whose body travels below a static root (Bandai-Namco's `joint_Root`) moves its hips here.
    pub translations: &'a [Vec3],
    /// The root joint's translation (its position channels, or its offset).
    pub root: Vec3,
}

/// The model a predictor steps: borrowed, or shared by a predictor that outlives any borrow
/// (a handle held across an engine's C calls).
enum Held<'m> {
    Borrowed(&'m Model),
    Shared(Arc<Model>),
}

impl Deref for Held<'_> {
    type Target = Model;

    fn deref(&self) -> &Model {
        match self {
            Held::Borrowed(m) => m,
            Held::Shared(m) => m,
        }
    }
}

/// Predicts, one frame per step, the motion that follows a batch of seeds.
pub struct Predictor<'m> {
    model: Held<'m>,
    state: EngineState,
    /// The predicted poses not yet fed back, `[batch, features]`.
    next: Vec<f32>,
    /// The poses being fed back, `[batch, features]`.
    fed: Vec<f32>,
    frames: Vec<f64>,
    /// Each sequence's root, integrated from the seed on (see [`crate::features::RootMotion`]).
    tracks: Vec<RootTrack>,
    /// Each sequence's foot plant, where its model's root travels by steps.
    plants: Vec<Option<FootPlant>>,
    /// Each sequence's action input ([`crate::action`]): its features and their values, held
    /// at the seed's at every step.
    acting: Vec<Vec<(usize, f32)>>,
    rotations: Vec<Quat>,
    translations: Vec<Vec3>,
    roots: Vec<Vec3>,
    started: bool,
    /// Each character's pace, once one is set ([`Self::pace`]).
    paced: Option<Box<Paced>>,
    /// Each sequence's last control ([`Self::steer`]), fed again to a second step of one
    /// advance: the model's own prediction of its control columns is no command.
    controls: Vec<Option<Control>>,
}

impl<'m> Predictor<'m> {
    /// Primes `model` with one seed `[frames, channels]` of full frames.
    pub fn new(model: &'m Model, seed: ArrayView2<f64>) -> Result<Self> {
        Self::batched(model, &[seed])
    }

    /// Primes `model` with several seeds of the same length, advanced together.
    pub fn batched(model: &'m Model, seeds: &[ArrayView2<f64>]) -> Result<Self> {
        Self::prime(Held::Borrowed(model), seeds, None)
    }

    /// Primes a model that reads its seed's action (`train --action-input`): `seeds` as in
    /// [`Self::batched`], each playing the action of the same place in `actions`.
    pub fn acting(model: &'m Model, seeds: &[ArrayView2<f64>], actions: &[&str]) -> Result<Self> {
        Self::prime(Held::Borrowed(model), seeds, Some(actions))
    }

    fn prime(held: Held<'m>, seeds: &[ArrayView2<f64>], actions: Option<&[&str]>) -> Result<Self> {
        let model = &*held;
        let classes = &model.run.action_input;
        let one_hots: Vec<Vec<f64>> = match actions {
            None if !classes.is_empty() => {
                return Err(Error::invalid(
                    "seed",
                    "this model reads the seed's action (train --action-input): name it \
                     (Predictor::acting, predict --action)",
                ));
            }
            None => vec![Vec::new(); seeds.len()],
            Some(_) if classes.is_empty() => {
                return Err(Error::invalid(
                    "action",
                    "this model was trained without --action-input: it reads no action",
                ));
            }
            Some(a) if a.len() != seeds.len() => {
                return Err(Error::invalid(
                    "action",
                    format!(
                        "{} actions for {} seeds: give one each",
                        a.len(),
                        seeds.len()
                    ),
                ));
            }
            Some(a) => a
                .iter()
                .map(|a| crate::action::one_hot(classes, a))
                .collect::<Result<_>>()?,
        };
        let normalizer = &model.run.normalizer;
        let (dim, frame_dim) = (normalizer.feature_dim(), normalizer.frame_dim());
        let batch = seeds.len();
        let len = seeds.first().map_or(0, |s| s.nrows());
        if batch == 0 || len == 0 || seeds.iter().any(|s| s.nrows() != len) {
            return Err(Error::invalid(
                "seed",
                "needs at least one seed, each with the same number (at least one) of frames",
            ));
        }
        let (root, skeleton) = (model.run.root, &model.run.skeleton);
        let features = seeds
            .iter()
            .zip(&one_hots)
            .map(|(s, one_hot)| {
                let encoded = root.encode(skeleton, *s);
                match one_hot.is_empty() {
                    true => normalizer.normalize(encoded.view()),
                    false => {
                        normalizer.normalize(crate::action::append(encoded.view(), one_hot).view())
                    }
                }
            })
            .collect::<Result<Vec<_>>>()?;
        // The action's features, at the values the seed gives them.
        let first_action = skeleton.num_channels() + root.extra_columns();
        let acting = features
            .iter()
            .map(|f| {
                let last = f.row(f.nrows() - 1);
                (0..dim)
                    .filter(|&k| !classes.is_empty() && normalizer.kept[k] >= first_action)
                    .map(|k| (k, last[k]))
                    .collect()
            })
            .collect();
        let tracks = seeds
            .iter()
            .map(|s| RootTrack::after(root, skeleton, *s))
            .collect();
        let plants = seeds
            .iter()
            .map(|s| FootPlant::new(skeleton, root, *s))
            .collect();
        let engine = &model.engine;
        let mut state = engine.state(batch);
        let (mut fed, next) = (vec![0.0; batch * dim], vec![0.0; batch * dim]);
        for t in 0..len {
            for (b, f) in features.iter().enumerate() {
                fed[b * dim..(b + 1) * dim]
                    .iter_mut()
                    .zip(f.row(t))
                    .for_each(|(x, &v)| *x = v);
            }
            // The last seed frame is stepped by the first advance, after any control is set.
            if t + 1 < len {
                engine.observe(&mut state, &fed);
            }
        }
        let joints = model.run.skeleton.len();
        Ok(Predictor {
            model: held,
            state,
            next,
            fed,
            frames: vec![0.0; batch * frame_dim],
            tracks,
            plants,
            acting,
            rotations: vec![Quat::IDENTITY; batch * joints],
            translations: vec![Vec3::ZERO; batch * joints],
            roots: vec![Vec3::ZERO; batch],
            started: false,
            paced: None,
            controls: vec![None; batch],
        })
    }

    /// [`Self::batched`] on a model it shares rather than borrows, so that the predictor can be
    /// kept anywhere: in an engine's handle table, another thread, a struct of its own.
    pub fn shared(model: Arc<Model>, seeds: &[ArrayView2<f64>]) -> Result<Predictor<'static>> {
        Predictor::prime(Held::Shared(model), seeds, None)
    }

    /// The model this predictor steps.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The same predictor with its root as the model predicts it, feet sliding, hovering or
    /// sinking where they do: for an engine that plants the feet itself, or to see what the
    /// model alone does.
    /// See [`super::foot_plant`].
    pub fn without_foot_plant(mut self) -> Self {
        self.plants.iter_mut().for_each(|p| *p = None);
        self
    }

    /// Sequences in the batch.
    pub fn batch(&self) -> usize {
        self.state.batch()
    }

    /// Bytes this predictor holds for its whole batch: the engine's state and scratch space,
    /// the poses, frames and joint transforms read out, and a paced batch's spare state and
    /// frames. Divide by [`Self::batch`] for one character.
    pub fn state_bytes(&self) -> usize {
        self.state.bytes()
            + (self.next.len() + self.fed.len()) * size_of::<f32>()
            + self.frames.len() * size_of::<f64>()
            + self.rotations.len() * size_of::<Quat>()
            + (self.translations.len() + self.roots.len()) * size_of::<Vec3>()
            + self.tracks.len() * size_of::<RootTrack>()
            + self
                .acting
                .iter()
                .map(|a| a.len() * size_of::<(usize, f32)>())
                .sum::<usize>()
            + self.controls.len() * size_of::<Option<Control>>()
            + self.paced.as_ref().map_or(0, |p| p.bytes())
    }

    /// Bytes of the recurrent state alone, for the whole batch: what a character remembers.
    pub fn recurrent_bytes(&self) -> usize {
        self.state.recurrent_bytes()
    }

    /// Advances every sequence by one frame; read the poses with [`Self::pose`]. The first call
    /// gives the frame right after the seed. A paced sequence ([`Self::pace`]) advances by its
    /// rate. Allocates nothing.
    pub fn advance(&mut self) {
        if self.paced.is_none() || !self.started {
            self.step_all();
            if let Some(mut paced) = self.paced.take() {
                // Pacing set before the first frame starts from it.
                for b in 0..self.batch() {
                    self.keep(&mut paced, b);
                    paced.clock[b] = paced.done[b];
                }
                self.paced = Some(paced);
            }
            return;
        }
        let mut paced = self.paced.take().expect("checked above");
        paced.tick();
        let frame_dim = self.model.run.normalizer.frame_dim();
        let dim = self.model.run.normalizer.feature_dim();
        while paced.behind() {
            for &b in &paced.rows {
                if let Some(control) = self.controls[b] {
                    self.model.set_control(b, control, &mut self.next);
                }
            }
            if paced.rows.len() == self.batch() {
                self.step_network();
            } else {
                let k = paced.rows.len();
                for (q, &b) in paced.rows.iter().enumerate() {
                    paced.input[q * dim..][..dim].copy_from_slice(&self.next[b * dim..][..dim]);
                }
                let stepped = self.model.engine.step_rows(
                    &mut self.state,
                    &mut paced.spare,
                    &paced.rows,
                    &paced.input[..k * dim],
                    &mut paced.output[..k * dim],
                );
                assert!(stepped, "Self::pace refuses engines that cannot step rows");
                for (q, &b) in paced.rows.iter().enumerate() {
                    self.next[b * dim..][..dim].copy_from_slice(&paced.output[q * dim..][..dim]);
                }
            }
            for q in 0..paced.rows.len() {
                let b = paced.rows[q];
                self.finish(b);
                self.keep(&mut paced, b);
            }
        }
        for b in 0..self.batch() {
            paced.show(b, &mut self.frames[b * frame_dim..][..frame_dim]);
            self.read_joints(b);
        }
        self.paced = Some(paced);
    }

    /// Hands sequence `b`'s new model frame to its pace.
    fn keep(&self, paced: &mut Paced, b: usize) {
        let frame_dim = self.model.run.normalizer.frame_dim();
        paced.stepped(b, &self.frames[b * frame_dim..][..frame_dim]);
    }

    /// Steps every sequence's network by one frame and finishes its pose.
    fn step_all(&mut self) {
        self.step_network();
        for b in 0..self.batch() {
            self.finish(b);
            self.read_joints(b);
        }
    }

    /// One network step of the whole batch, its predictions in `next`.
    fn step_network(&mut self) {
        if self.started {
            // The prediction becomes the next input: the model rolls out on its own output.
            std::mem::swap(&mut self.next, &mut self.fed);
        }
        self.model
            .engine
            .step(&mut self.state, &self.fed, &mut self.next);
        self.started = true;
    }

    /// Turns sequence `b`'s prediction in `next` into its full frame: the action held, the
    /// root integrated, the standing foot planted.
    fn finish(&mut self, b: usize) {
        let run = &self.model.run;
        let (dim, frame_dim) = (run.normalizer.feature_dim(), run.normalizer.frame_dim());
        let frame = &mut self.frames[b * frame_dim..(b + 1) * frame_dim];
        let next = &mut self.next[b * dim..(b + 1) * dim];
        for &(k, v) in &self.acting[b] {
            next[k] = v;
        }
        run.normalizer.denormalize_into(next, frame);
        let steps = self.plants[b]
            .as_ref()
            .map(|p| p.columns().map(|c| frame[c]));
        self.tracks[b].decode(frame);
        if let (Some(plant), Some(steps)) = (&mut self.plants[b], steps) {
            // A steerable model's swinging foot is let go, steered or on its own, or a shuffle
            // drags the body back; but a stop is the plant's: asked to stop, the model walks on.
            let swings_go = matches!(run.root, RootMotion::Facing(_))
                && self.controls[b].is_none_or(|c| c.speed >= STOP_SPEED);
            // The corrected step is what the model sees next, as if it had predicted it.
            let shift = plant.apply(&run.skeleton, frame, swings_go);
            let by = self.tracks[b].slide(plant.columns(), shift);
            for ((c, step), by) in plant.columns().into_iter().zip(steps).zip(by) {
                run.normalizer.set_feature(c, step - by, next);
            }
        }
    }

    /// Reads sequence `b`'s joint rotations and translations off its full frame.
    fn read_joints(&mut self, b: usize) {
        let run = &self.model.run;
        let frame_dim = run.normalizer.frame_dim();
        let joints = run.skeleton.len();
        let view = ArrayView1::from(&self.frames[b * frame_dim..(b + 1) * frame_dim]);
        for j in 0..joints {
            self.rotations[b * joints + j] = local_rotation(&run.skeleton, j, view).as_quat();
            self.translations[b * joints + j] = local_translation(&run.skeleton, j, view).as_vec3();
        }
        self.roots[b] = self.translations[b * joints];
    }

    /// Plays sequence `i` at `rate` model frames per [`Self::advance`] from the next one on:
    /// below 1 slower, above 1 faster, between [`MIN_PACE`] and [`MAX_PACE`]. Its poses are
    /// read between model frames. Steps of a batch whose sequences keep different paces cost
    /// the sequences stepped. The first call allocates scratch for the batch; the S-RNN's
    /// engine cannot step some sequences alone, and refuses. See [`super::pace`].
    pub fn pace(&mut self, i: usize, rate: f64) -> Result<()> {
        if !(MIN_PACE..=MAX_PACE).contains(&rate) {
            return Err(Error::invalid(
                "pace",
                format!("{rate} model frames a step: give {MIN_PACE} to {MAX_PACE}"),
            ));
        }
        if i >= self.batch() {
            return Err(Error::invalid(
                "pace",
                format!("sequence {i} of {}", self.batch()),
            ));
        }
        if self.paced.is_none() {
            let (engine, batch) = (&self.model.engine, self.batch());
            if !engine.steps_rows() {
                return Err(Error::invalid(
                    "pace",
                    "the S-RNN's engine steps its whole batch together: it cannot be paced",
                ));
            }
            let run = &self.model.run;
            self.paced = Some(Box::new(Paced::new(
                &run.skeleton,
                &self.frames,
                engine.state(batch),
                run.normalizer.feature_dim(),
            )));
        }
        self.paced.as_mut().expect("made above").rate[i] = rate;
        Ok(())
    }

    /// Sequence `i`'s pace: model frames per advance, 1 unless [`Self::pace`] set another.
    pub fn pace_rate(&self, i: usize) -> f64 {
        self.paced.as_ref().map_or(1.0, |p| p.rate[i])
    }

    /// Asks sequence `i` of a steerable model for `control` from its next step on; without a
    /// call the model goes on as it predicts itself. The control is held within the range the
    /// model was trained on. Fails for a model trained without `--control`.
    pub fn steer(&mut self, i: usize, control: Control) -> Result<()> {
        if !matches!(self.model.run.root, RootMotion::Facing(_)) {
            return Err(uncontrolled("steer"));
        }
        self.controls[i] = Some(control);
        let input = if self.started {
            &mut self.next
        } else {
            &mut self.fed
        };
        self.model.set_control(i, control, input);
        Ok(())
    }

    /// Where sequence `i` of a steerable model faces after its last model frame, in radians
    /// about the vertical (not wrapped; see [`crate::steering`]), and its body root's place on
    /// the floor. A paced pose lies up to a frame behind: steering reads the model's own state,
    /// and a controller fed the pose shown stopped less often (docs/experiments/2026-12-24-pace.md).
    pub fn facing(&self, i: usize) -> Option<(f64, glam::DVec3)> {
        self.tracks[i].facing().map(|f| (f.facing(), f.position()))
    }

    /// Turns sequence `i` of a steerable model by `radians` about the vertical from its next
    /// model frame on, as an engine warps a character's facing. Fails for other models.
    pub fn turn(&mut self, i: usize, radians: f64) -> Result<()> {
        let track = self.tracks[i]
            .facing_mut()
            .ok_or_else(|| uncontrolled("turn"))?;
        track.turn(radians);
        Ok(())
    }

    /// [`Self::steer`] the first sequence with `control`, then [`Self::step`].
    pub fn step_with(&mut self, control: Control) -> Result<Pose<'_>> {
        self.steer(0, control)?;
        Ok(self.step())
    }

    /// The current pose of sequence `i` (after at least one [`Self::advance`]).
    pub fn pose(&self, i: usize) -> Pose<'_> {
        let run = &self.model.run;
        let (dim, frame_dim) = (run.normalizer.feature_dim(), run.normalizer.frame_dim());
        let joints = run.skeleton.len();
        let channels = run.skeleton.num_channels();
        Pose {
            features: &self.next[i * dim..(i + 1) * dim],
            frame: &self.frames[i * frame_dim..][..channels],
            rotations: &self.rotations[i * joints..(i + 1) * joints],
            translations: &self.translations[i * joints..(i + 1) * joints],
            root: self.roots[i],
        }
    }

    /// The next pose of the first (for a predictor made by [`Self::new`], the only) sequence.
    pub fn step(&mut self) -> Pose<'_> {
        self.advance();
        self.pose(0)
    }

    /// The next `frames` full frames of every sequence, one array `[frames, channels]` each.
    pub fn rollout(&mut self, frames: usize) -> Vec<Array2<f64>> {
        let channels = self.model.run.skeleton.num_channels();
        let mut out: Vec<Array2<f64>> = (0..self.batch())
            .map(|_| Array2::zeros((frames, channels)))
            .collect();
        for t in 0..frames {
            self.advance();
            for (b, o) in out.iter_mut().enumerate() {
                o.row_mut(t)
                    .iter_mut()
                    .zip(self.pose(b).frame)
                    .for_each(|(o, &v)| *o = v);
            }
        }
        out
    }
}

/// The error of a steering call, `what`, on a model that reads no controls.
pub(super) fn uncontrolled(what: &str) -> Error {
    Error::invalid(
        what,
        "this model was trained without controls (train --control heading,speed)",
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{Normalizer, RootMotion, Scaling};
    use crate::fk;
    use crate::io::bvh::load_bvh;
    use crate::model::dae::DaeConfig;
    use crate::model::dae_lstm::DaeLstmConfig;
    use crate::model::lstm::Lstm3Config;
    use crate::model::next_pose::tests::seeded;
    use crate::run::ModelKind;
    use burn::prelude::Device;

    /// An untrained DAE-LSTM on the CMU walk that ships as a fixture: the frames it predicts are
    /// not motion, but every path must predict the same ones.
    fn walk_model() -> (Motion, Trained) {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/cmu/131_01.bvh"
        );
        let walk = load_bvh(path).unwrap();
        // As `daelstm train` prepares BVH takes: the root's x and z as steps.
        let encoded = RootMotion::Velocity.encode(&walk.skeleton, walk.frames.view());
        let normalizer = Normalizer::fit(Scaling::MinMax, &[encoded.view()]).unwrap();
        let dim = normalizer.feature_dim();
        let device = Device::flex();
        let config = DaeLstmConfig::new(
            Lstm3Config::new(dim).with_hidden(24),
            DaeConfig::new(dim).with_hidden(32),
        );
        // burn draws a parameter's weights when it is first read: the read must hold the lock
        // too, or another test's draws in between give each run another model.
        let rng = seeded(&device, 7);
        let model = config.init(&device);
        let config = serde_json::to_value(&config).unwrap();
        let skeleton = (*walk.skeleton).clone();
        let mut state = RunState::in_code(
            ModelKind::DaeLstm,
            config,
            skeleton,
            walk.fps,
            normalizer,
            path,
        );
        state.root = RootMotion::Velocity;
        let trained = Trained {
            state,
            model: crate::predict::SequenceModel::DaeLstm(model),
        };
        let _ = Model::from_trained(&trained);
        drop(rng);
        (walk, trained)
    }

    use crate::motion::Motion;

    /// Largest difference in normalised units, so that degrees and centimetres weigh alike.
    fn feature_diff(n: &crate::features::Normalizer, a: &Array2<f64>, b: &Array2<f64>) -> f32 {
        let (a, b) = (
            n.normalize(a.view()).unwrap(),
            n.normalize(b.view()).unwrap(),
        );
        (a - b).iter().fold(0.0f32, |m, d| m.max(d.abs()))
    }

    /// The rollout burn's forward pass and steps make, the reference the engine must equal.
    fn burn_rollout(trained: &Trained, seed: ArrayView2<f64>, frames: usize) -> Array2<f64> {
        use burn::tensor::{Tensor, TensorData};
        let (run, model) = (&trained.state, &trained.model);
        let mut track = crate::features::RootTrack::after(run.root, &run.skeleton, seed);
        let features = run.root.encode(&run.skeleton, seed);
        let features = run.normalizer.normalize(features.view()).unwrap();
        let (t, dim) = features.dim();
        let values = features.into_raw_vec_and_offset().0;
        let seed = Tensor::<3>::from_data(TensorData::new(values, [1, t, dim]), &Device::flex());
        let (outputs, mut state) = model.forward(seed, None);
        let mut pose = outputs
            .slice(burn::tensor::s![.., t - 1, ..])
            .reshape([1, dim]);
        let mut predicted = Vec::with_capacity(frames * dim);
        for _ in 0..frames {
            predicted.extend(pose.clone().into_data().iter::<f32>());
            let (next, after) = model.forward(pose.unsqueeze_dim(1), Some(state));
            (pose, state) = (next.squeeze_dim(1), after);
        }
        let predicted = Array2::from_shape_vec((frames, dim), predicted).unwrap();
        let mut frames = run.normalizer.denormalize(predicted.view()).unwrap();
        for mut frame in frames.outer_iter_mut() {
            track.decode(frame.as_slice_mut().unwrap());
        }
        frames
    }

    /// Two seeds of 50 frames from the walk: its start, and 100 frames on.
    fn two_seeds(walk: &Motion) -> (ArrayView2<'_, f64>, ArrayView2<'_, f64>) {
        (
            walk.frames.slice(ndarray::s![0..50, ..]),
            walk.frames.slice(ndarray::s![100..150, ..]),
        )
    }

    #[test]
    fn stepwise_batched_and_burn_rollouts_agree() {
        let (walk, trained) = walk_model();
        let normalizer = &trained.state.normalizer;
        let model = Model::from_trained(&trained);
        let (seed, other) = two_seeds(&walk);
        let burn = burn_rollout(&trained, seed, 30);
        let rolled = Predictor::new(&model, seed).unwrap().rollout(30).remove(0);
        let mut stepper = Predictor::new(&model, seed).unwrap();
        let stepped = Array2::from_shape_fn((30, walk.frames.ncols()), |_| 0.0);
        let mut stepped = stepped;
        for t in 0..30 {
            let pose = stepper.step();
            stepped
                .row_mut(t)
                .iter_mut()
                .zip(pose.frame)
                .for_each(|(o, &v)| *o = v);
        }
        let batched = Predictor::batched(&model, &[seed, other, seed])
            .unwrap()
            .rollout(30);
        let alone = Predictor::new(&model, other).unwrap().rollout(30).remove(0);
        let diffs = [
            feature_diff(normalizer, &burn, &rolled),
            feature_diff(normalizer, &rolled, &stepped),
            feature_diff(normalizer, &rolled, &batched[0]),
            feature_diff(normalizer, &rolled, &batched[2]),
            feature_diff(normalizer, &alone, &batched[1]),
        ];
        eprintln!("burn vs engine, rollout vs step, single vs batched: {diffs:?}");
        assert!(diffs.iter().all(|&d| d < 1e-4), "{diffs:?}");
        // The predictions move: a model that repeated one pose would make the test vacuous.
        assert!(
            feature_diff(
                normalizer,
                &rolled.slice(ndarray::s![0..1, ..]).to_owned(),
                &rolled.slice(ndarray::s![29..30, ..]).to_owned()
            ) > 1e-3
        );
    }

    #[test]
    fn bf16_rollout_stays_close_to_f32() {
        let (walk, trained) = walk_model();
        let normalizer = &trained.state.normalizer;
        let model = Model::from_trained(&trained);
        let f32_bytes = model.engine().weight_bytes();
        let seed = walk.frames.slice(ndarray::s![0..50, ..]);
        let exact = Predictor::new(&model, seed).unwrap().rollout(30).remove(0);
        let model = model.with_precision(Precision::Bf16);
        assert_eq!(model.engine().precision(), Precision::Bf16);
        assert!(model.engine().weight_bytes() < f32_bytes * 55 / 100);
        let rounded = Predictor::new(&model, seed).unwrap().rollout(30).remove(0);
        let diff = feature_diff(normalizer, &exact, &rounded);
        eprintln!("bf16 vs f32 rollout of 30 frames: {diff:e} (normalised units)");
        // 30 frames fed back on themselves, each within the engine test's bound (2e-3) of f32:
        // measured 7.3e-4, the error does not grow on this untrained model.
        assert!(diff < 2e-3 && diff > 0.0, "{diff}");
    }

    #[test]
    fn rotations_and_root_drive_the_skeleton_to_the_frames_pose() {
        let (walk, trained) = walk_model();
        let model = Model::from_trained(&trained);
        let mut predictor =
            Predictor::new(&model, walk.frames.slice(ndarray::s![0..50, ..])).unwrap();
        let skeleton = model.skeleton();
        for _ in 0..5 {
            let pose = predictor.step();
            // What an engine does: compose local translations and rotations down the hierarchy.
            assert_eq!(pose.translations[0], pose.root);
            let mut world: Vec<(Vec3, Quat)> = Vec::new();
            for (j, joint) in skeleton.joints().iter().enumerate() {
                let t = pose.translations[j];
                if j > 0 {
                    assert_eq!(
                        t,
                        joint.offset.as_vec3(),
                        "only the root has position channels"
                    );
                }
                let l = pose.rotations[j];
                world.push(match joint.parent {
                    None => (t, l),
                    Some(p) => (world[p].0 + world[p].1 * t, world[p].1 * l),
                });
            }
            let expected = fk::pose(skeleton, ArrayView1::from(pose.frame));
            for ((p, _), (q, _)) in world.iter().zip(&expected) {
                assert!((p.as_dvec3() - *q).length() < 1e-2, "{p} vs {q}");
            }
        }
    }

    /// A crowd at paces 1, 0.5 and 2 shows each character its own model frames, alone and
    /// unpaced, at those rates: halfway between two of them where the clock falls between.
    #[test]
    fn paced_sequences_show_their_own_frames_at_their_rate() {
        let (walk, trained) = walk_model();
        let normalizer = &trained.state.normalizer;
        let model = Model::from_trained(&trained);
        let (seed, other) = two_seeds(&walk);
        let own = |s| Predictor::new(&model, s).unwrap().rollout(40).remove(0);
        let (at_one, at_half, at_two) = (own(seed), own(other), own(other));
        let mut crowd = Predictor::batched(&model, &[seed, other, other]).unwrap();
        for (i, rate) in [(0, 1.0), (1, 0.5), (2, 2.0)] {
            crowd.pace(i, rate).unwrap();
        }
        assert!(crowd.pace(0, 3.0).is_err() && crowd.pace(3, 1.0).is_err());
        let channels = walk.frames.ncols();
        let row = |a: &Array2<f64>, t: usize| a.slice(ndarray::s![t..t + 1, ..]).to_owned();
        let mut worst = 0.0f32;
        for k in 0..20 {
            crowd.advance();
            let shown = |i| Array2::from_shape_vec((1, channels), crowd.pose(i).frame.to_vec());
            let (one, half, two) = (shown(0).unwrap(), shown(1).unwrap(), shown(2).unwrap());
            // The first advance steps every character once, then each clock runs at its rate.
            worst = worst.max(feature_diff(normalizer, &one, &row(&at_one, k)));
            worst = worst.max(feature_diff(normalizer, &two, &row(&at_two, 2 * k)));
            let between = match k % 2 {
                0 => row(&at_half, k / 2),
                _ => (row(&at_half, k / 2) + row(&at_half, k / 2 + 1)) / 2.0,
            };
            worst = worst.max(feature_diff(normalizer, &half, &between));
        }
        assert!(worst < 1e-4, "paced frames differ by {worst}");
    }

    #[test]
    fn seeds_of_unequal_length_are_refused() {
        let (walk, trained) = walk_model();
        let model = Model::from_trained(&trained);
        let err = Predictor::batched(
            &model,
            &[
                walk.frames.slice(ndarray::s![0..50, ..]),
                walk.frames.slice(ndarray::s![0..40, ..]),
            ],
        )
        .err()
        .unwrap();
        assert!(err.to_string().contains("same number"), "{err}");
    }
}
