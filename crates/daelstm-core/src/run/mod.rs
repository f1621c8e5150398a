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
//! [`RunDir::export`] writes the part that prediction needs (`run.json` and the weights, f16 if
//! asked) to a folder of its own: what ships with a game or with daelstm's demo.
//! Weights of epoch E are written before `run.json` names E, and older epochs are removed after,
//! so `run.json` always points at files that exist. `run.json` records the SHA-256 of each weights
//! file it names, and [`RunDir::read`] refuses a file whose bytes no longer match (a disk error, a
//! partial copy, an edit).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, DType};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::features::{Normalizer, RootMotion};
use crate::io::write_atomically;
use crate::skeleton::Skeleton;
use crate::train::TrainConfig;
use crate::train::schedule::Plateau;

mod kind;
pub use kind::ModelKind;

/// Version of the run-folder layout; bumped when it changes incompatibly (3: weight checksums).
pub const FORMAT_VERSION: u32 = 3;

/// The bounds of the training data's motion (`daelstm_metrics::plausibility::MotionRange` as
/// JSON), written beside a run by `daelstm train` and carried along by [`RunDir::export`], so that
/// a shipped model's rollouts can be checked against what it learnt from.
pub const RANGE_FILE: &str = "range.json";

/// The contents of `run.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunState {
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// Which model (`dae`, `lstm3lr`, `erd`, `dae-lstm`, `classifier` in the file).
    pub model: ModelKind,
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
    /// The only actions it was trained on (`train --actions`); empty for all.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub actions: Vec<String>,
    /// The actions whose one-hot the model reads beside each frame (`train --action-input`,
    /// [`crate::action`]); empty for a model without.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub action_input: Vec<String>,
    /// Skeleton of the training data.
    pub skeleton: Skeleton,
    /// Frame rate the model was trained at.
    pub fps: f64,
    /// How the root's horizontal position reaches the model (absent before: as recorded).
    #[serde(default)]
    pub root: RootMotion,
    /// Feature statistics.
    pub normalizer: Normalizer,
    /// Epochs completed.
    pub epoch: usize,
    /// Learning-rate schedule state.
    pub plateau: Plateau,
    /// SHA-256 (lower-case hex) of each file of the checkpoint, by file name (`model-E.bpk`,
    /// `optimizer-E.bpk`); filled in by [`RunDir::save`], checked by [`RunDir::read`].
    #[serde(default)]
    pub checksums: BTreeMap<String, String>,
    /// Set by [`RunDir::export`]: the run folder this one was exported from, and how. An export
    /// holds no optimizer state, so it predicts but does not resume.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exported_from: Option<String>,
}

impl RunState {
    /// The record of a model built in code rather than trained by [`crate::train::fit::fit`]
    /// (e.g. to drive a `Predictor` with fresh weights): `model` of `config` on frames of
    /// `skeleton` at `fps`, described by `data`, zero epochs done.
    pub fn in_code(
        model: ModelKind,
        config: serde_json::Value,
        skeleton: Skeleton,
        fps: f64,
        normalizer: Normalizer,
        data: &str,
    ) -> Self {
        RunState {
            format_version: FORMAT_VERSION,
            model,
            model_config: config,
            train: TrainConfig::sequence_paper(),
            command: std::env::args().collect(),
            data: data.into(),
            data_description: "built in code".into(),
            actions: Vec::new(),
            action_input: Vec::new(),
            skeleton,
            fps,
            root: RootMotion::Absolute,
            normalizer,
            epoch: 0,
            plateau: Plateau::new(0.0, 0.0, 1),
            checksums: BTreeMap::new(),
            exported_from: None,
        }
    }

    /// Parses the text of a `run.json`; `path` only names it in errors. The format version is read
    /// first, so that a run of another daelstm version is named as such rather than as a missing
    /// field, and the parts that must agree (skeleton, frame rate, normaliser) are checked, so that
    /// an edited or damaged file is refused here instead of failing later.
    pub fn from_json(text: &[u8], path: &Path) -> Result<Self> {
        let parse_error = |e: serde_json::Error| Error::Parse {
            path: path.to_path_buf(),
            line: e.line(),
            column: Some(e.column()),
            message: e.to_string(),
        };
        let value: serde_json::Value = serde_json::from_slice(text).map_err(parse_error)?;
        let invalid = |message: String| Error::invalid(path.display().to_string(), message);
        match value.get("format_version").map(serde_json::Value::as_u64) {
            Some(Some(v)) if v == u64::from(FORMAT_VERSION) => {}
            Some(Some(v)) => {
                let who = if v < u64::from(FORMAT_VERSION) {
                    "an older"
                } else {
                    "a newer"
                };
                return Err(invalid(format!(
                    "format_version: run format {v}, written by {who} daelstm; this one reads \
                     format {FORMAT_VERSION}: retrain into a new --out, or use the daelstm that \
                     wrote it"
                )));
            }
            _ => {
                return Err(invalid(
                    "format_version: missing or not a number: not a daelstm run.json".into(),
                ));
            }
        }
        let state: RunState = serde_json::from_slice(text).map_err(parse_error)?;
        state.check().map_err(invalid)?;
        Ok(state)
    }

    /// The consistency a loaded model relies on: the normaliser describes frames of the skeleton,
    /// keeps increasing in-range dimensions, and scales none of them by zero or a non-number.
    fn check(&self) -> std::result::Result<(), String> {
        let n = &self.normalizer;
        let controls = self.root.extra_columns() + self.action_input.len();
        let width = self.skeleton.num_channels() + controls;
        for (field, len) in [
            ("mean", n.mean.len()),
            ("std", n.std.len()),
            ("min", n.min.len()),
            ("max", n.max.len()),
        ] {
            if len != width {
                return Err(format!(
                    "normalizer.{field}: {len} values for a skeleton of {width} channels{}",
                    if controls > 0 {
                        " and its controls or action input"
                    } else {
                        ""
                    }
                ));
            }
        }
        if let RootMotion::Facing(_) = self.root {
            crate::steering::Steering::supports(&self.skeleton).map_err(|e| e.to_string())?;
        }
        if n.kept.is_empty()
            || n.kept.windows(2).any(|w| w[0] >= w[1])
            || n.kept[n.kept.len() - 1] >= width
        {
            return Err(format!(
                "normalizer.kept: expected increasing channel indices below {width}, at least one"
            ));
        }
        for v in &n.vector_joints {
            let q = glam::DVec4::from_array(v.mean);
            let distinct = v.columns[0] != v.columns[1]
                && v.columns[1] != v.columns[2]
                && v.columns[0] != v.columns[2];
            if !distinct || v.columns.iter().any(|&c| c >= width) {
                return Err(format!(
                    "normalizer.vector_joints: columns {:?} must be three distinct channels below {width}",
                    v.columns
                ));
            }
            if !q.is_finite() || (q.length() - 1.0).abs() > 1e-6 {
                return Err(format!(
                    "normalizer.vector_joints: mean {:?} is not a unit quaternion",
                    v.mean
                ));
            }
        }
        let stats = n.mean.iter().chain(&n.std).chain(&n.min).chain(&n.max);
        if stats.clone().any(|v| !v.is_finite()) {
            return Err("normalizer: a statistic is not a finite number".into());
        }
        if n.kept
            .iter()
            .any(|&d| n.std[d] <= 0.0 || n.max[d] <= n.min[d])
        {
            return Err(
                "normalizer: a kept dimension has no spread (std or max - min <= 0)".into(),
            );
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(format!("fps: {} is not a positive frame rate", self.fps));
        }
        Ok(())
    }
}

/// SHA-256 of `bytes` as lower-case hex, as [`RunState::checksums`] records it.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .fold(String::with_capacity(64), |mut hex, b| {
            let _ = write!(hex, "{b:02x}");
            hex
        })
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
        let text = match std::fs::read(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::io(path, e)),
        };
        RunState::from_json(&text, &path).map(Some)
    }

    /// Saves an epoch: weights and optimizer state first, then `run.json` (with their checksums),
    /// then drops the previous epoch's files.
    pub fn save(&self, state: &RunState, model: &[u8], optimizer: &[u8]) -> Result<()> {
        self.create()?;
        let mut state = state.clone();
        state.checksums.clear();
        for (kind, bytes) in [("model", model), ("optimizer", optimizer)] {
            let path = self.weights(kind, state.epoch);
            write_atomically(&path, bytes)?;
            state.checksums.insert(file_name(&path), sha256_hex(bytes));
        }
        let json = serde_json::to_string_pretty(&state)
            .map_err(|e| Error::invalid("run.json", e.to_string()))?;
        write_atomically(&self.file("run.json"), json.as_bytes())?;
        for old in 0..state.epoch {
            for kind in ["model", "optimizer"] {
                let _ = std::fs::remove_file(self.weights(kind, old));
            }
        }
        self.remove_stale_temporaries();
        Ok(())
    }

    /// Removes the temporary files (`.NAME.tmpPID-N`, see [`write_atomically`]) that a killed run
    /// left behind; those of this process are complete by now.
    fn remove_stale_temporaries(&self) {
        let Ok(entries) = std::fs::read_dir(&self.path) else {
            return;
        };
        for entry in entries.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            if name.starts_with('.') && name.contains(".tmp") {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }

    /// Bytes of the weights (`model`) or optimizer state (`optimizer`) of the epoch `state` names,
    /// checked against the SHA-256 that `state` records for them.
    pub fn read(&self, state: &RunState, kind: &str) -> Result<Vec<u8>> {
        let path = self.weights(kind, state.epoch);
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        let name = file_name(&path);
        let Some(expected) = state.checksums.get(&name) else {
            return Err(Error::invalid(
                path.display().to_string(),
                format!(
                    "run.json records no checksum for {name}: the run folder is damaged; retrain into a new --out"
                ),
            ));
        };
        let actual = sha256_hex(&bytes);
        if &actual != expected {
            return Err(Error::invalid(
                path.display().to_string(),
                format!(
                    "corrupted: its SHA-256 is {actual}, run.json recorded {expected} when it was \
                     written; restore the run folder from a copy or retrain into a new --out"
                ),
            ));
        }
        Ok(bytes)
    }

    /// Writes the last epoch of this run to `to` as a folder that only predicts: `run.json` and
    /// the weights, stored as f16 when `half` (half the bytes; each weight keeps 11 significant
    /// bits, which moves a rollout far less than the model's own error), and no optimizer state.
    pub fn export(&self, to: &RunDir, half: bool) -> Result<RunState> {
        let context = || self.path.display().to_string();
        let state = self
            .state()?
            .ok_or_else(|| Error::invalid(context(), "holds no run (no run.json)"))?;
        if state.epoch == 0 {
            return Err(Error::invalid(context(), "has no finished epoch yet"));
        }
        let mut weights = self.read(&state, "model")?;
        if half {
            weights = weights_to_f16(weights)?;
        }
        to.create()?;
        let mut out = state;
        out.checksums.clear();
        out.exported_from = Some(format!(
            "{} ({})",
            self.path.display(),
            if half {
                "weights as f16"
            } else {
                "weights as saved"
            }
        ));
        let path = to.weights("model", out.epoch);
        write_atomically(&path, &weights)?;
        out.checksums.insert(file_name(&path), sha256_hex(&weights));
        let range = self.file(RANGE_FILE);
        if range.exists() {
            let bytes = std::fs::read(&range).map_err(|e| Error::io(&range, e))?;
            write_atomically(&to.file(RANGE_FILE), &bytes)?;
        }
        let json = serde_json::to_string_pretty(&out)
            .map_err(|e| Error::invalid("run.json", e.to_string()))?;
        write_atomically(&to.file("run.json"), json.as_bytes())?;
        Ok(out)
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

/// The weights `run` saved after its last finished epoch (checksum verified), loaded into `model`.
pub fn load_weights<M: Module>(run: &RunDir, state: &RunState, model: M) -> Result<M> {
    let bytes = run.read(state, "model")?;
    weights_from_bytes(
        bytes,
        &run.path.join("run.json").display().to_string(),
        model,
    )
}

/// Loads burnpack weights `bytes`, f32 or f16 ([`RunDir::export`]), into `model`; `context` names
/// their `run.json` in errors.
pub fn weights_from_bytes<M: Module>(bytes: Vec<u8>, context: &str, model: M) -> Result<M> {
    // A model's parameters are still lazy here: refuse a config that claims more of them than the
    // file can hold, even at two bytes each, before anything of that size is allocated.
    let params = model.num_params();
    if params.saturating_mul(2) > bytes.len() {
        return Err(Error::invalid(
            context,
            format!(
                "model_config describes {params} parameters but the weights file holds {} bytes: \
                 run.json does not belong to these weights",
                bytes.len()
            ),
        ));
    }
    let bad_weights = |e: burn::store::RecordError| Error::invalid("model weights", e.to_string());
    // Cast to the module's float type: f16 weights of an exported run load as f32, and a tensor
    // stored as another type (an edited or foreign file) would otherwise make burn panic while
    // loading it (found by fuzz/model_file).
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(bad_weights)?
        .cast_to_module_dtype();
    model.try_load_record(record).map_err(bad_weights)
}

/// Burnpack weights with every f32 tensor stored as f16 (loading casts them back, see
/// [`weights_from_bytes`]).
fn weights_to_f16(bytes: Vec<u8>) -> Result<Vec<u8>> {
    let bad = |e: burn_pack::Error| Error::invalid("model weights", e.to_string());
    let tensors = burn_pack::Reader::from_bytes(Bytes::from_bytes_vec(bytes))
        .and_then(burn_pack::Reader::into_tensors)
        .map_err(bad)?;
    let mut halved = Vec::with_capacity(tensors.len());
    for tensor in tensors {
        let (name, dtype, shape, id, data) = tensor.into_parts().map_err(bad)?;
        let tensor = if dtype == DType::F32 {
            let half: Vec<u8> = data
                .chunks_exact(4)
                .flat_map(|b| {
                    half::f16::from_f32(f32::from_le_bytes([b[0], b[1], b[2], b[3]])).to_le_bytes()
                })
                .collect();
            burn_pack::Tensor::new(name, DType::F16, shape, id, Bytes::from_bytes_vec(half))
        } else {
            burn_pack::Tensor::new(name, dtype, shape, id, data)
        };
        halved.push(tensor);
    }
    let bytes = burn_pack::Writer::new(halved).into_bytes().map_err(bad)?;
    Ok(bytes.to_vec())
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

/// Every input the fuzz targets (`fuzz/`) crashed on, replayed the way its target feeds it, from
/// `tests/fixtures/fuzz-regressions/TARGET/`: each must now load or fail with an error.
#[cfg(test)]
mod fuzz_regressions {
    use super::*;

    fn inputs(target: &str) -> Vec<Vec<u8>> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/fixtures/fuzz-regressions")
            .join(target);
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .map(|d| d.map(|e| e.unwrap().path()).collect())
            .unwrap_or_default();
        files.sort();
        files.iter().map(|f| std::fs::read(f).unwrap()).collect()
    }

    /// `fuzz/fuzz_targets/model_file.rs`: run.json, NUL, weights; the checksum set to the weights'.
    #[test]
    fn model_file_inputs_load_or_fail_with_an_error() {
        let found = inputs("model_file");
        assert!(
            !found.is_empty(),
            "the int-dtype-weights regression is missing"
        );
        let dir = std::env::temp_dir().join(format!("daelstm-fuzz-regr-{}", std::process::id()));
        for data in found {
            let split = data.iter().position(|&b| b == 0).unwrap_or(data.len());
            let (json, weights) = (&data[..split], data.get(split + 1..).unwrap_or_default());
            let mut v: serde_json::Value = serde_json::from_slice(json).unwrap();
            let epoch = v["epoch"].as_u64().unwrap_or(1);
            v["checksums"] =
                serde_json::json!({ format!("model-{epoch}.bpk"): sha256_hex(weights) });
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(dir.join("run.json"), serde_json::to_vec(&v).unwrap()).unwrap();
            std::fs::write(dir.join(format!("model-{epoch}.bpk")), weights).unwrap();
            if let Ok(model) = crate::predict::predictor::Model::load(&dir) {
                let seed = ndarray::Array2::<f64>::zeros((3, model.skeleton().num_channels()));
                if let Ok(mut p) = crate::predict::predictor::Predictor::new(&model, seed.view()) {
                    p.rollout(2);
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
