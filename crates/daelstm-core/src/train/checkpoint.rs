//! A run folder: everything needed to use or resume a model, written so that a crash at any moment
//! leaves the last complete epoch loadable.
//!
//! ```text
//! runs/NAME/run.json            RunState: format, model and training configs, data, command,
//!                               skeleton, normaliser, epochs done, learning-rate schedule
//! runs/NAME/model-E.bpk         weights after epoch E (burnpack)
//! runs/NAME/optimizer-E.bpk     Adam's moments after epoch E, for an exact resume
//! runs/NAME/log.jsonl           one line per epoch
//! ```
//! Weights of epoch E are written before `run.json` names E, and older epochs are removed after,
//! so `run.json` always points at files that exist.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::features::Normalizer;
use crate::io::write_atomically;
use crate::skeleton::Skeleton;
use crate::train::TrainConfig;
use crate::train::schedule::Plateau;

/// Version of the run-folder layout; bumped when it changes incompatibly.
pub const FORMAT_VERSION: u32 = 2;

/// The contents of `run.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunState {
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// Which model: `dae`, `lstm3lr`, `erd`, `dae-lstm`.
    pub model: String,
    /// The model's hyperparameters (its burn `Config` as JSON).
    pub model_config: serde_json::Value,
    /// How it is trained.
    pub train: TrainConfig,
    /// The command line that started the run.
    pub command: Vec<String>,
    /// The data, as given (`h36m:DIR` ...), and what was loaded from it.
    pub data: String,
    /// Description of the loaded data.
    pub data_description: String,
    /// Skeleton of the training data.
    pub skeleton: Skeleton,
    /// Frame rate the model was trained at.
    pub fps: f64,
    /// Feature statistics.
    pub normalizer: Normalizer,
    /// Epochs completed.
    pub epoch: usize,
    /// Learning-rate schedule state.
    pub plateau: Plateau,
}

impl RunState {
    /// The record of a model built in code rather than trained by [`super::fit::fit`] (e.g. to
    /// drive a `Predictor` with fresh weights): `model` of `config` on frames of `skeleton` at
    /// `fps`, described by `data`, zero epochs done.
    pub fn in_code(
        model: &str,
        config: serde_json::Value,
        skeleton: Skeleton,
        fps: f64,
        normalizer: Normalizer,
        data: &str,
    ) -> Self {
        RunState {
            format_version: FORMAT_VERSION,
            model: model.into(),
            model_config: config,
            train: TrainConfig::sequence_paper(),
            command: std::env::args().collect(),
            data: data.into(),
            data_description: "built in code".into(),
            skeleton,
            fps,
            normalizer,
            epoch: 0,
            plateau: Plateau::new(0.0, 0.0, 1),
        }
    }
}

/// A run folder.
pub struct RunDir {
    /// The folder.
    pub path: PathBuf,
}

impl RunDir {
    /// The run folder at `path` (created on first save).
    pub fn new(path: impl Into<PathBuf>) -> Self {
        RunDir { path: path.into() }
    }

    fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Creates the folder; every writer calls it first.
    fn create(&self) -> Result<()> {
        std::fs::create_dir_all(&self.path).map_err(|e| Error::io(&self.path, e))
    }

    fn weights(&self, kind: &str, epoch: usize) -> PathBuf {
        self.file(&format!("{kind}-{epoch}.bpk"))
    }

    /// The saved state, or `None` if the folder holds no run.
    pub fn state(&self) -> Result<Option<RunState>> {
        let path = self.file("run.json");
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::io(path, e)),
        };
        let state: RunState = serde_json::from_str(&text).map_err(|e| Error::Parse {
            path: path.clone(),
            line: e.line(),
            column: Some(e.column()),
            message: e.to_string(),
        })?;
        if state.format_version != FORMAT_VERSION {
            return Err(Error::invalid(
                path.display().to_string(),
                format!(
                    "run format {} but this daelstm reads {FORMAT_VERSION}: retrain or use a matching version",
                    state.format_version
                ),
            ));
        }
        Ok(Some(state))
    }

    /// Saves an epoch: weights and optimizer state first, then `run.json`, then drops the previous
    /// epoch's files.
    pub fn save(&self, state: &RunState, model: &[u8], optimizer: &[u8]) -> Result<()> {
        self.create()?;
        write_atomically(&self.weights("model", state.epoch), model)?;
        write_atomically(&self.weights("optimizer", state.epoch), optimizer)?;
        let json = serde_json::to_string_pretty(state).expect("run state serialises");
        write_atomically(&self.file("run.json"), json.as_bytes())?;
        for old in 0..state.epoch {
            for kind in ["model", "optimizer"] {
                let _ = std::fs::remove_file(self.weights(kind, old));
            }
        }
        Ok(())
    }

    /// Bytes of the weights (`model`) or optimizer state (`optimizer`) saved after `epoch`.
    pub fn read(&self, kind: &str, epoch: usize) -> Result<Vec<u8>> {
        let path = self.weights(kind, epoch);
        std::fs::read(&path).map_err(|e| Error::io(path, e))
    }

    /// The epoch log, cut back to the first `epochs` lines (lines of an epoch that crashed before
    /// its checkpoint are dropped on resume), then `line` appended.
    pub fn log(&self, epochs: usize, line: &serde_json::Value) -> Result<()> {
        self.create()?;
        let path = self.file("log.jsonl");
        let kept: Vec<String> = std::fs::read_to_string(&path)
            .unwrap_or_default()
            .lines()
            .take(epochs)
            .map(str::to_string)
            .collect();
        let mut text = kept.join("\n");
        if !text.is_empty() {
            text.push('\n');
        }
        text.push_str(&line.to_string());
        text.push('\n');
        write_atomically(&path, text.as_bytes())
    }
}
