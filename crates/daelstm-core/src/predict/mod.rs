//! Prediction: load a trained run folder and roll a seed out into the future. The seed primes the
//! recurrent state; then every predicted pose (filtered by the D-AE for a DAE-LSTM) is fed back as
//! the next input. Runs in inference mode, no autodiff, on any backend.

pub mod drive;
pub mod engine;
pub mod foot_plant;
pub mod predictor;

use std::path::Path;

use burn::prelude::*;
use burn::tensor::TensorData;
use ndarray::{Array2, ArrayView2};

use crate::error::{Error, Result};
use crate::features::RootTrack;
use crate::model::dae_lstm::{DaeLstm, DaeLstmConfig};
use crate::model::erd::{Erd, ErdConfig};
use crate::model::lstm::{Lstm3, Lstm3Config, StackState};
use crate::run::{ModelKind, RunDir, RunState, sha256_hex, weights_from_bytes};

/// A trained next-pose predictor.
#[derive(Debug)]
pub enum SequenceModel {
    /// LSTM-3LR.
    Lstm3(Lstm3),
    /// ERD.
    Erd(Erd),
    /// DAE-LSTM: LSTM-3LR predictions filtered by the D-AE.
    DaeLstm(DaeLstm),
}

impl SequenceModel {
    fn forward(&self, poses: Tensor<3>) -> (Tensor<3>, StackState) {
        match self {
            SequenceModel::Lstm3(m) => m.forward(poses, None),
            SequenceModel::Erd(m) => m.forward(poses, None),
            SequenceModel::DaeLstm(m) => m.forward(poses, None),
        }
    }

    fn step(&self, pose: Tensor<2>, state: StackState) -> (Tensor<2>, StackState) {
        match self {
            SequenceModel::Lstm3(m) => m.step(pose, Some(state)),
            SequenceModel::Erd(m) => m.step(pose, Some(state)),
            SequenceModel::DaeLstm(m) => m.step(pose, Some(state)),
        }
    }
}

/// A run folder's model with everything needed to use it on full frames.
#[derive(Debug)]
pub struct Trained {
    /// What `run.json` says: config, skeleton, normaliser, data, command.
    pub state: RunState,
    /// The model.
    pub model: SequenceModel,
    device: Device,
}

impl Trained {
    /// Loads the run folder at `path` (an `lstm3lr`, `erd` or `dae-lstm` run) onto the CPU.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        Self::load_on(path, &Device::flex())
    }

    /// Loads the run folder at `path` onto `device`.
    pub fn load_on(path: impl AsRef<Path>, device: &Device) -> Result<Self> {
        let run = RunDir::new(path.as_ref());
        let context = path.as_ref().display().to_string();
        let state = run.state()?.ok_or_else(|| {
            Error::invalid(&context, "holds no run (no run.json): train one first")
        })?;
        if state.epoch == 0 {
            return Err(Error::invalid(&context, "has no finished epoch yet"));
        }
        let weights = run.read(&state, "model")?;
        Self::from_parts(state, weights, &context, device)
    }

    /// The model of `state` (a parsed `run.json`) with the burnpack `weights` it names, for a
    /// run folder embedded in a program rather than read from disk; `context` names it in errors.
    /// The weights must have the SHA-256 that `state` records for them.
    pub fn from_parts(
        state: RunState,
        weights: Vec<u8>,
        context: &str,
        device: &Device,
    ) -> Result<Self> {
        let name = format!("model-{}.bpk", state.epoch);
        if state.checksums.get(&name) != Some(&sha256_hex(&weights)) {
            return Err(Error::invalid(
                context,
                format!("the weights are not the {name} that run.json records the SHA-256 of"),
            ));
        }
        let device = device.clone();
        let config = |e: serde_json::Error| Error::invalid(context, format!("model_config: {e}"));
        let model = match state.model {
            ModelKind::Lstm3lr => {
                let c: Lstm3Config =
                    serde_json::from_value(state.model_config.clone()).map_err(config)?;
                SequenceModel::Lstm3(weights_from_bytes(weights, context, c.init(&device))?)
            }
            ModelKind::Erd => {
                let c: ErdConfig =
                    serde_json::from_value(state.model_config.clone()).map_err(config)?;
                SequenceModel::Erd(weights_from_bytes(weights, context, c.init(&device))?)
            }
            ModelKind::DaeLstm => {
                let c: DaeLstmConfig =
                    serde_json::from_value(state.model_config.clone()).map_err(config)?;
                SequenceModel::DaeLstm(weights_from_bytes(weights, context, c.init(&device))?)
            }
            other @ (ModelKind::Dae | ModelKind::Classifier) => {
                return Err(Error::invalid(
                    context,
                    format!(
                        "holds a `{other}` model, which does not predict motion (use an lstm3lr, erd or dae-lstm run)"
                    ),
                ));
            }
        };
        Ok(Trained {
            state,
            model,
            device,
        })
    }

    /// The `frames` full frames that follow the full-frame `seed` (at the model's frame rate, with
    /// its skeleton's channels).
    pub fn rollout(&self, seed: ArrayView2<f64>, frames: usize) -> Result<Array2<f64>> {
        let (normalizer, root) = (&self.state.normalizer, self.state.root);
        let mut track = RootTrack::after(root, &self.state.skeleton, seed);
        let features = normalizer.normalize(root.encode(&self.state.skeleton, seed).view())?;
        let (t, dim) = features.dim();
        if t == 0 {
            return Err(Error::invalid("seed", "has no frames"));
        }
        let values = features.into_raw_vec_and_offset().0;
        let seed = Tensor::<3>::from_data(TensorData::new(values, [1, t, dim]), &self.device);
        let (outputs, mut state) = self.model.forward(seed);
        let mut pose = outputs
            .slice(burn::tensor::s![.., t - 1, ..])
            .reshape([1, dim]);
        let mut predicted = Vec::with_capacity(frames * dim);
        for k in 0..frames {
            predicted.extend(pose.clone().into_data().iter::<f32>());
            if k + 1 < frames {
                let (next, s) = self.model.step(pose, state);
                pose = next;
                state = s;
            }
        }
        let predicted = Array2::from_shape_vec((frames, dim), predicted)
            .map_err(|e| Error::invalid("rollout", e.to_string()))?;
        let mut frames = normalizer.denormalize(predicted.view())?;
        for mut frame in frames.outer_iter_mut() {
            track.decode(frame.as_slice_mut().expect("a fresh array is contiguous"));
        }
        // A steerable model's controls are its own, not the skeleton's.
        let channels = self.state.skeleton.num_channels();
        Ok(frames.slice(ndarray::s![.., ..channels]).to_owned())
    }
}
