//! Training: configs, data, schedules and the training loops (run folders: [`crate::run`]).

pub mod bptt;
pub mod dae;
pub mod dae_lstm;
pub mod data;
pub mod finetune;
pub mod fit;
pub mod schedule;
pub mod sequence;

use crate::train::finetune::RelativeUnit;
use serde::{Deserialize, Serialize};

/// How a model is trained. Saved in every run folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Epochs in all.
    pub epochs: usize,
    /// Poses (D-AE) or windows (sequence models) per batch.
    pub batch_size: usize,
    /// Frames per training window of a sequence model (seed plus prediction length).
    pub window: usize,
    /// Batches per epoch; `None` for one pass over the training frames.
    pub batches_per_epoch: Option<usize>,
    /// Initial learning rate (the paper: 5e-4), halved when validation flattens.
    pub learning_rate: f64,
    /// Epochs without a validation gain of `min_gain` before the learning rate is halved.
    pub patience: usize,
    /// Relative validation gain an epoch needs to count as progress (the paper's plateaus: 1%).
    /// Runs saved before it existed read as 1%.
    #[serde(default = "paper_min_gain", skip_serializing_if = "is_paper_min_gain")]
    pub min_gain: f64,
    /// Clip each parameter's gradient to this norm.
    pub grad_clip: Option<f32>,
    /// Seed of every random choice (batches, masks, noise, initial weights).
    pub seed: u32,
    /// Noise curriculum: the D-AE's Gaussian noise (supplementary 6.1: 0.01, 0.05, 0.1), or the
    /// noise on a sequence model's inputs.
    pub noise: Vec<f64>,
    /// D-AE joint-dropout curriculum (supplementary 6.1: 0.01, 0.02, 0.04, 0.08, 0.1).
    pub dropout: Vec<f64>,
    /// Initial rate of the dropout between layers (section 4.2: 0.5), halved with the learning
    /// rate whenever validation flattens.
    #[serde(default)]
    pub layer_dropout: f64,
    /// DAE-LSTM fine-tuning: the last frames of each window whose input is the model's own
    /// previous prediction rather than the data, as at rollout time (Martinez et al.'s
    /// sampling-based loss; not in the paper, which feeds the data: 0).
    #[serde(default)]
    pub fed_back: usize,
    /// DAE-LSTM fine-tuning: weight of the speed term on the fed-back frames
    /// ([`crate::train::finetune::Objective::speed`]; not in the paper: 0). Runs saved before
    /// it existed read as 0, and keep reading back as they were written.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub speed: f64,
    /// DAE-LSTM fine-tuning: weight of the posture term on the fed-back frames
    /// ([`crate::train::finetune::Objective::posture`]; not in the paper: 0). Runs saved before
    /// it existed read as 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub posture: f64,
    /// DAE-LSTM fine-tuning: weight of the energy term on the fed-back frames
    /// ([`crate::train::finetune::Objective::energy`]; not in the paper: 0). Runs saved before
    /// it existed read as 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub energy: f64,
    /// DAE-LSTM fine-tuning: exponent of each predicted frame's (or feature's) weight against
    /// zero-velocity's error there ([`crate::train::finetune::Objective::relative`]; not in the
    /// paper: 0). Runs saved before it existed read as 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub relative: f64,
    /// DAE-LSTM fine-tuning: what each of those weights covers
    /// ([`crate::train::finetune::RelativeUnit`]). Runs saved before it existed read as one
    /// weight per frame.
    #[serde(default, skip_serializing_if = "RelativeUnit::is_frame")]
    pub relative_unit: RelativeUnit,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn paper_min_gain() -> f64 {
    schedule::PAPER_MIN_GAIN
}

fn is_paper_min_gain(x: &f64) -> bool {
    *x == schedule::PAPER_MIN_GAIN
}

impl TrainConfig {
    /// The paper's D-AE recipe: dropout and noise curricula, Adam at 5e-4, 20 epochs.
    pub fn dae_paper() -> Self {
        TrainConfig {
            epochs: 20,
            batch_size: 64,
            window: 1,
            batches_per_epoch: None,
            learning_rate: 5e-4,
            patience: 2,
            min_gain: schedule::PAPER_MIN_GAIN,
            grad_clip: Some(10.0),
            seed: 1,
            noise: vec![0.01, 0.05, 0.1],
            dropout: vec![0.01, 0.02, 0.04, 0.08, 0.1],
            layer_dropout: 0.5,
            fed_back: 0,
            speed: 0.0,
            posture: 0.0,
            energy: 0.0,
            relative: 0.0,
            relative_unit: RelativeUnit::Frame,
        }
    }

    /// LSTM-3LR / ERD: windows of 75 frames (a 50-frame seed and 25 predicted, at 25 fps), Adam
    /// at 5e-4, input noise rising over the epochs. The noise levels are ours (features lie in
    /// [0, 1]); the S-RNN code's schedule rises in iterations to a std of 1 on its own scaling.
    pub fn sequence_paper() -> Self {
        TrainConfig {
            epochs: 20,
            batch_size: 16,
            window: 75,
            batches_per_epoch: None,
            learning_rate: 5e-4,
            patience: 2,
            min_gain: schedule::PAPER_MIN_GAIN,
            grad_clip: Some(10.0),
            seed: 1,
            noise: vec![0.0, 0.005, 0.01, 0.02, 0.03],
            dropout: vec![],
            layer_dropout: 0.5,
            fed_back: 0,
            speed: 0.0,
            posture: 0.0,
            energy: 0.0,
            relative: 0.0,
            relative_unit: RelativeUnit::Frame,
        }
    }
}

/// Everything a training loop needs besides the model's own config.
#[derive(Clone, Copy)]
pub struct TrainJob<'a> {
    /// Where checkpoints go (and where an interrupted run is resumed from).
    pub run: &'a crate::run::RunDir,
    /// The data.
    pub data: &'a data::TrainData,
    /// The recipe.
    pub train: &'a TrainConfig,
    /// The command line, saved with the run.
    pub command: &'a [String],
    /// The data as named on the command line.
    pub data_spec: &'a str,
    /// Device to train on (an autodiff device).
    pub device: &'a burn::prelude::Device,
    /// Stop after this many epochs in this call (the same call later carries on).
    pub stop_after: Option<usize>,
}

/// One finished epoch, as logged.
#[derive(Clone, Debug, Serialize)]
pub struct EpochSummary {
    /// 1-based epoch number.
    pub epoch: usize,
    /// Mean training loss over the epoch's batches.
    pub train_loss: f64,
    /// Validation loss.
    pub valid_loss: f64,
    /// Learning rate used.
    pub lr: f64,
    /// Noise sigma used.
    pub noise: f64,
    /// Joint-dropout rate used.
    pub dropout: f64,
    /// Rate of the dropout between layers used.
    pub layer_dropout: f64,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Where a training loop reports what it is doing (the CLI draws progress bars).
pub trait Progress {
    /// An epoch of `batches` batches begins.
    fn start_epoch(&mut self, epoch: usize, epochs: usize, batches: usize);
    /// A batch finished with this loss.
    fn batch(&mut self, loss: f64);
    /// The epoch finished.
    fn end_epoch(&mut self, summary: &EpochSummary);
    /// Training of a `kind` model with `params` parameters begins.
    fn model(&mut self, kind: crate::run::ModelKind, params: usize) {
        let _ = (kind, params);
    }
    /// A reference validation loss to read the model's against (e.g. the zero-velocity predictor's).
    fn reference(&mut self, what: &str, loss: f64) {
        let _ = (what, loss);
    }
    /// A recipe of several stages (DAE-LSTM) enters the stage called `name`.
    fn stage(&mut self, name: &str) {
        let _ = name;
    }
    /// Something the user should act on, though training went through.
    fn warn(&mut self, message: &str) {
        let _ = message;
    }
}

/// Reports nothing.
pub struct Silent;

impl Progress for Silent {
    fn start_epoch(&mut self, _: usize, _: usize, _: usize) {}
    fn batch(&mut self, _: f64) {}
    fn end_epoch(&mut self, _: &EpochSummary) {}
}
