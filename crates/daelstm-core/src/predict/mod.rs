//! Prediction: load a trained run folder and roll a seed out into the future. The seed primes the
//! recurrent state; then every predicted pose (filtered by the D-AE for a DAE-LSTM) is fed back as
//! the next input. The [`predictor::Predictor`] does this on the hand-written [`engine`].

pub mod drive;
pub mod engine;
pub mod foot_plant;
pub mod pace;
pub mod predictor;

use std::path::Path;

use burn::prelude::*;

use crate::error::{Error, Result};
use crate::model::dae_lstm::{DaeLstm, DaeLstmConfig};
use crate::model::erd::{Erd, ErdConfig};
use crate::model::lstm::{Lstm3, Lstm3Config};
use crate::model::next_pose::{NextPose, StackState};
use crate::model::srnn::{Srnn, SrnnConfig};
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
    /// S-RNN.
    Srnn(Srnn),
}

impl SequenceModel {
    /// The weights laid out for the hand-written engine.
    pub fn engine(&self) -> engine::Engine {
        match self {
            SequenceModel::Lstm3(m) => engine::Engine::from_model(m),
            SequenceModel::Erd(m) => engine::Engine::from_model(m),
            SequenceModel::DaeLstm(m) => engine::Engine::from_model(m),
            SequenceModel::Srnn(m) => engine::Engine::from_srnn(m),
        }
    }

    /// burn's forward pass over poses `[batch, time, features]` from `state` (zeros if `None`).
    pub fn forward(&self, poses: Tensor<3>, state: Option<StackState>) -> (Tensor<3>, StackState) {
        match self {
            SequenceModel::Lstm3(m) => m.forward(poses, state),
            SequenceModel::Erd(m) => m.forward(poses, state),
            SequenceModel::DaeLstm(m) => m.forward(poses, state),
            SequenceModel::Srnn(m) => m.forward(poses, state),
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
}

impl Trained {
    /// Loads the run folder at `path` (an `lstm3lr`, `erd`, `dae-lstm` or `srnn` run) onto the CPU.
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
        let config = |e: serde_json::Error| Error::invalid(context, format!("model_config: {e}"));
        let c = state.model_config.clone();
        let model = match state.model {
            ModelKind::Lstm3lr => {
                let c: Lstm3Config = serde_json::from_value(c).map_err(config)?;
                SequenceModel::Lstm3(weights_from_bytes(weights, context, c.init(device))?)
            }
            ModelKind::Erd => {
                let c: ErdConfig = serde_json::from_value(c).map_err(config)?;
                SequenceModel::Erd(weights_from_bytes(weights, context, c.init(device))?)
            }
            ModelKind::DaeLstm => {
                let c: DaeLstmConfig = serde_json::from_value(c).map_err(config)?;
                SequenceModel::DaeLstm(weights_from_bytes(weights, context, c.init(device))?)
            }
            ModelKind::Srnn => {
                let c: SrnnConfig = serde_json::from_value(c).map_err(config)?;
                SequenceModel::Srnn(weights_from_bytes(weights, context, c.init(device))?)
            }
            other @ (ModelKind::Dae | ModelKind::Classifier) => {
                return Err(Error::invalid(
                    context,
                    format!(
                        "holds a `{other}` model, which does not predict motion (use an lstm3lr, erd, dae-lstm or srnn run)"
                    ),
                ));
            }
        };
        Ok(Trained { state, model })
    }
}
