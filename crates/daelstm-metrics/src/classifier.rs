//! The action classifier of section 4.6: an LSTM trained on real labelled windows, then asked,
//! second by second along a generated sequence, how likely the seed's action still is. A model
//! that collapses to a mean pose or drifts into other motion loses the class; one that keeps
//! walking keeps it (the paper's Fig. 5 and 6).
//!
//! It reads [`motion_features`], not the predictors' features, so that one classifier judges every
//! model of a dataset, and so that no class hinges on where in the room a take was recorded or
//! which way the actor faced.

use std::path::Path;
use std::sync::Arc;

use burn::nn::loss::CrossEntropyLossConfig;
use burn::nn::{Dropout, DropoutConfig, Linear, LinearConfig, Lstm, LstmConfig};
use burn::prelude::*;
use burn::tensor::TensorData;
use burn::tensor::activation::softmax;
use daelstm_core::dataset::numpy_random::RandomState;
use daelstm_core::dataset::{DataSpec, DatasetKind, H36M_TEST_SUBJECT, H36M_TRAIN_SUBJECTS};
use daelstm_core::features::{Normalizer, RootMotion, Scaling};
use daelstm_core::fk::pose;
use daelstm_core::io::write_atomically;
use daelstm_core::model::LayerDropout;
use daelstm_core::train::checkpoint::RunDir;
use daelstm_core::train::data::{TrainData, VALIDATION_SHARE};
use daelstm_core::train::fit::{ModelId, fit, load_weights};
use daelstm_core::train::{Progress, TrainConfig, TrainJob};
use daelstm_core::{Error, Result, Skeleton};
use ndarray::{Array2, ArrayView2, s};
use serde::{Deserialize, Serialize};

use crate::body::{Relative, default_joints, relative_positions};

/// The run-folder kind of a classifier.
pub const KIND: &str = "classifier";

/// Seconds of motion the classifier sees at once.
pub const WINDOW_SECONDS: f64 = 2.0;

/// LSTM units unless `--hidden` says otherwise.
pub const HIDDEN: usize = 256;

/// How a classifier is trained: Adam at 1e-3 on balanced batches of 32 windows, 100 batches an
/// epoch for 30 epochs, dropout 0.3 before the read-out, halved with the rate on plateaus.
/// `docs/experiments/2026-12-17-action-classifier.md` has the recipes that lost.
pub fn recipe() -> TrainConfig {
    TrainConfig {
        epochs: 30,
        batch_size: 32,
        window: 1,
        batches_per_epoch: Some(100),
        learning_rate: 1e-3,
        patience: 2,
        min_gain: daelstm_core::train::schedule::PAPER_MIN_GAIN,
        grad_clip: Some(10.0),
        seed: 1,
        noise: vec![],
        dropout: vec![],
        layer_dropout: 0.3,
        fed_back: 0,
        speed: 0.0,
        relative: 0.0,
        relative_unit: Default::default(),
        loss_in: Default::default(),
    }
}

/// Where the held-out accuracy is written in the run folder.
const ACCURACY_FILE: &str = "accuracy.json";

/// Hyperparameters of the classifier.
#[derive(Config, Debug)]
pub struct ClassifierConfig {
    /// Features per frame (after the normaliser drops constant ones).
    pub features: usize,
    /// The class names, in output order.
    pub classes: Vec<String>,
    /// Frames per classified window.
    pub window: usize,
    /// Statistics of the training clips' [`motion_features`]. (The run's own normaliser, like
    /// every run's, is of the skeleton's full frames.)
    pub features_normalizer: Normalizer,
    /// LSTM units.
    #[config(default = 256)]
    pub hidden: usize,
}

impl ClassifierConfig {
    /// A classifier with fresh weights on `device`.
    pub fn init(&self, device: &Device) -> ClassifierNet {
        ClassifierNet {
            lstm: LstmConfig::new(self.features, self.hidden, true).init(device),
            output: LinearConfig::new(self.hidden, self.classes.len()).init(device),
            dropout: DropoutConfig::new(0.0).init(),
        }
    }
}

/// One LSTM layer over the window, then a linear map from its mean output to class scores.
#[derive(Module, Debug)]
pub struct ClassifierNet {
    lstm: Lstm,
    output: Linear,
    dropout: Dropout,
}

impl LayerDropout for ClassifierNet {
    fn set_layer_dropout(&mut self, rate: f64) {
        self.dropout = DropoutConfig::new(rate.clamp(0.0, 0.95)).init();
    }
}

impl ClassifierNet {
    /// Class scores (logits) `[batch, classes]` of windows `[batch, frames, features]`.
    pub fn forward(&self, windows: Tensor<3>) -> Tensor<2> {
        // The mean over the window, not the last state: a class shows across the window, and
        // the mean generalises to unseen actors (held-out accuracy 0.49 to 0.53).
        let (out, _) = self.lstm.forward(windows, None);
        self.output
            .forward(self.dropout.forward(out.mean_dim(1).squeeze_dim(1)))
    }
}

/// Per frame: every scored joint's position in the body root's frame, the same positions'
/// velocities, and the root's velocity in its own frame (all per second). The positions are the
/// pose whatever the heading; the velocities tell motion from a held pose (a frozen mid-stride
/// pose is not walking) and walking from standing, without saying where the walk goes.
pub fn motion_features(
    skeleton: &Skeleton,
    frames: ArrayView2<f64>,
    fps: f64,
) -> Result<Array2<f64>> {
    let root = skeleton.body_root();
    let joints = default_joints(skeleton);
    let rel = relative_positions(skeleton, frames, root, Relative::RootFrame)?;
    let world: Vec<_> = frames
        .outer_iter()
        .map(|f| pose(skeleton, f)[root])
        .collect();
    let (n, k) = (frames.nrows(), joints.len() * 3);
    let mut out = Array2::zeros((n, 2 * k + 3));
    for t in 0..n {
        // Frame 0 has no predecessor: it takes the velocity into frame 1.
        let (a, b) = if t == 0 {
            (0, 1.min(n - 1))
        } else {
            (t - 1, t)
        };
        for (i, &j) in joints.iter().enumerate() {
            for d in 0..3 {
                out[[t, 3 * i + d]] = rel[[t, j, d]];
                out[[t, k + 3 * i + d]] = (rel[[b, j, d]] - rel[[a, j, d]]) * fps;
            }
        }
        let v = world[b].1.inverse() * (world[b].0 - world[a].0) * fps;
        for d in 0..3 {
            out[[t, 2 * k + d]] = v[d];
        }
    }
    Ok(out)
}

/// Left and right swapped in [`motion_features`]: the same action seen in a mirror, which
/// doubles the styles the classifier learns from (an actor who smokes with the left hand).
struct Mirror {
    /// The feature column each column takes its value from.
    source: Vec<usize>,
    /// Columns whose sign flips: the lateral axis of every position and velocity.
    flip: Vec<usize>,
}

impl Mirror {
    /// `None` when a joint's partner is missing or the body has no left and right.
    fn of(skeleton: &Skeleton) -> Option<Mirror> {
        let joints = default_joints(skeleton);
        let names: Vec<&str> = joints
            .iter()
            .map(|&j| skeleton.joints()[j].name.as_str())
            .collect();
        let swap = |n: &str| {
            for (a, b) in [
                ("Left", "Right"),
                ("left", "right"),
                ("Right", "Left"),
                ("right", "left"),
            ] {
                if n.contains(a) {
                    return n.replacen(a, b, 1);
                }
            }
            n.to_string()
        };
        let partner: Vec<usize> = names
            .iter()
            .map(|n| names.iter().position(|m| *m == swap(n)))
            .collect::<Option<_>>()?;
        // The lateral axis: where a left joint and its partner differ most in the rest pose.
        let pair = (0..joints.len()).find(|&i| partner[i] != i)?;
        let rest = |j: usize| skeleton.rest_position(j);
        let d = (rest(joints[pair]) - rest(joints[partner[pair]]))
            .abs()
            .to_array();
        let axis = (0..3).max_by(|&a, &b| d[a].total_cmp(&d[b]))?;
        let k = joints.len() * 3;
        let mut source: Vec<usize> = (0..2 * k + 3).collect();
        let mut flip = Vec::new();
        for block in [0, k] {
            for (i, &p) in partner.iter().enumerate() {
                for a in 0..3 {
                    source[block + 3 * i + a] = block + 3 * p + a;
                }
                flip.push(block + 3 * i + axis);
            }
        }
        flip.push(2 * k + axis);
        Some(Mirror { source, flip })
    }

    fn apply(&self, features: &Array2<f64>) -> Array2<f64> {
        let mut out = features.select(ndarray::Axis(1), &self.source);
        for &c in &self.flip {
            out.column_mut(c).mapv_inplace(|v| -v);
        }
        out
    }
}

/// The class of a clip: its action for Human3.6M and CMU; for BVH files, the content of a
/// Bandai-Namco name (`dataset-1_{content}_{style}_{take}`), else the folder the file is in.
pub fn label_of(kind: DatasetKind, clip: &daelstm_core::dataset::Clip) -> Option<String> {
    match kind {
        DatasetKind::H36m | DatasetKind::CmuExpmap => Some(clip.action.clone()),
        DatasetKind::Bvh => {
            let parts: Vec<&str> = clip.action.split('_').collect();
            if parts.len() == 4 && parts[0].starts_with("dataset-") {
                Some(parts[1].to_string())
            } else {
                (!clip.subject.is_empty()).then(|| clip.subject.clone())
            }
        }
    }
}

/// Labelled clips of a dataset, as [`motion_features`], split into training and held-out clips.
pub struct LabelledData {
    /// Class names, sorted.
    pub classes: Vec<String>,
    /// The skeleton of every clip.
    pub skeleton: Arc<Skeleton>,
    /// Frame rate after resampling.
    pub fps: f64,
    /// `(class, features)` of the training clips, each after its mirror image.
    pub train: Vec<(usize, Array2<f64>)>,
    /// `(class, features)` of the held-out clips: Human3.6M's test subject S5, CMU's `test` split,
    /// or every fifth file of each BVH class (at least one of a class with two or more).
    pub held_out: Vec<(usize, Array2<f64>)>,
    /// What was used.
    pub description: String,
    /// Statistics of the training clips' full frames.
    pub frame_normalizer: Normalizer,
    /// Statistics of the training clips' features.
    pub features_normalizer: Normalizer,
}

impl LabelledData {
    /// Loads and labels `spec` at `fps` (Human3.6M: 25 fps unless given; others: the files' own).
    pub fn load(spec: &DataSpec, fps: Option<f64>) -> Result<Self> {
        let index = spec.index()?;
        let rate = match spec.kind {
            DatasetKind::H36m => Some(fps.unwrap_or(25.0)),
            _ => fps,
        };
        let mut labelled = Vec::new();
        for clip in &index.clips {
            let Some(label) = label_of(spec.kind, clip) else {
                continue;
            };
            let held_out = match spec.kind {
                DatasetKind::H36m => {
                    if clip.subject == format!("S{H36M_TEST_SUBJECT}") {
                        true
                    } else if H36M_TRAIN_SUBJECTS
                        .iter()
                        .any(|s| clip.subject == format!("S{s}"))
                    {
                        false
                    } else {
                        continue;
                    }
                }
                DatasetKind::CmuExpmap => clip.subject == "test",
                DatasetKind::Bvh => false, // decided per class below
            };
            let m = index.load(clip)?;
            let m = match rate {
                Some(f) => m.resample(f)?,
                None => m,
            };
            labelled.push((label, held_out, m));
        }
        let Some((_, _, first)) = labelled.first() else {
            return Err(Error::invalid(
                spec.dir.display().to_string(),
                "no labelled clips: BVH files need Bandai-Namco names or one folder per class",
            ));
        };
        let (skeleton, fps) = (first.skeleton.clone(), first.fps);
        labelled.retain(|(_, _, m)| m.skeleton.same_layout(&skeleton) && m.fps == fps);
        let mut classes: Vec<String> = labelled.iter().map(|(l, _, _)| l.clone()).collect();
        classes.sort();
        classes.dedup();
        if spec.kind == DatasetKind::Bvh {
            for class in &classes {
                let members: Vec<usize> = (0..labelled.len())
                    .filter(|&i| &labelled[i].0 == class)
                    .collect();
                let mut any = false;
                for (k, &i) in members.iter().enumerate() {
                    if k % 5 == 4 {
                        labelled[i].1 = true;
                        any = true;
                    }
                }
                if !any && members.len() >= 2 {
                    labelled[*members.last().expect("two members")].1 = true;
                }
            }
        }
        let (mut train, mut held_out) = (Vec::new(), Vec::new());
        let frames: Vec<_> = labelled
            .iter()
            .filter(|(_, held, _)| !held)
            .map(|(_, _, m)| m.frames.view())
            .collect();
        let frame_normalizer = Normalizer::fit(Scaling::MeanStd, &frames)?;
        let mirror = Mirror::of(&skeleton);
        for (label, held, m) in &labelled {
            let class = classes.binary_search(label).expect("a listed class");
            let features = motion_features(&skeleton, m.frames.view(), fps)?;
            if *held {
                held_out.push((class, features));
            } else {
                if let Some(mirror) = &mirror {
                    train.push((class, mirror.apply(&features)));
                }
                train.push((class, features));
            }
        }
        let description = format!(
            "{} ({:?}), {} classes, {} training and {} held-out clips at {fps} fps",
            spec.dir.display(),
            spec.kind,
            classes.len(),
            train.len(),
            held_out.len()
        );
        let views: Vec<_> = train
            .iter()
            .map(|(_, f): &(usize, Array2<f64>)| f.view())
            .collect();
        let features_normalizer = Normalizer::fit(Scaling::MeanStd, &views)?;
        Ok(LabelledData {
            frame_normalizer,
            features_normalizer,
            classes,
            skeleton,
            fps,
            train,
            held_out,
            description,
        })
    }
}

/// Held-out accuracy, as the run folder records it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Accuracy {
    /// Share of held-out windows whose most likely class is their own.
    pub accuracy: f64,
    /// `1 / classes`: what guessing would score.
    pub chance: f64,
    /// Windows scored: every `window`-frame window of every held-out clip, half a window apart.
    pub windows: usize,
    /// Per class: `(class, windows, accuracy)`.
    pub per_class: Vec<(String, usize, f64)>,
    /// `confusion[true][predicted]`: held-out windows, by class, in the order of the classes.
    #[serde(default)]
    pub confusion: Vec<Vec<usize>>,
}

impl Accuracy {
    /// The confusion matrix as markdown, a row per true class; `classes` names them. Columns
    /// are numbered like the rows, since class names share their first letters.
    pub fn confusion_markdown(&self, classes: &[String]) -> String {
        let mut out = String::from("| true \\ predicted |");
        for k in 1..=classes.len() {
            out.push_str(&format!(" {k} |"));
        }
        out.push_str("\n|---|");
        out.push_str(&"---:|".repeat(classes.len()));
        for (k, (c, row)) in classes.iter().zip(&self.confusion).enumerate() {
            out.push_str(&format!("\n| {} {c} |", k + 1));
            for n in row {
                out.push_str(&format!(" {n} |"));
            }
        }
        out.push('\n');
        out
    }
}

/// A trained classifier, ready to score frames of its dataset's skeleton.
pub struct ActionClassifier {
    net: ClassifierNet,
    config: ClassifierConfig,
    normalizer: Normalizer,
    skeleton: Skeleton,
    fps: f64,
    device: Device,
    /// The held-out accuracy measured after training, if the run recorded it.
    pub accuracy: Option<Accuracy>,
}

/// Windows `[n, frames, features]` of normalised features.
fn tensor3(windows: &[Array2<f32>], device: &Device) -> Tensor<3> {
    let (frames, dim) = windows[0].dim();
    let values: Vec<f32> = windows.iter().flat_map(|w| w.iter().copied()).collect();
    Tensor::from_data(
        TensorData::new(values, [windows.len(), frames, dim]),
        device,
    )
}

/// Trains (or resumes) a classifier on `labelled` into `job.run` (whose `job.data` must be
/// [`LabelledData::train_data`]'s), then measures and records its held-out accuracy.
pub fn train_classifier(
    job: &TrainJob,
    labelled: &LabelledData,
    hidden: usize,
    progress: &mut dyn Progress,
) -> Result<ActionClassifier> {
    let data = job.data;
    let window = (WINDOW_SECONDS * labelled.fps).round() as usize;
    let config = ClassifierConfig::new(
        labelled.features_normalizer.feature_dim(),
        labelled.classes.clone(),
        window,
        labelled.features_normalizer.clone(),
    )
    .with_hidden(hidden);
    let device = job.device;
    let classes = labelled.classes.len();
    // Every window start of every training clip, by class: batches draw a class first, so that
    // rare actions weigh as much as common ones.
    let starts: Vec<Vec<(usize, usize)>> = (0..classes)
        .map(|c| {
            labelled
                .train
                .iter()
                .enumerate()
                .filter(|(_, (class, _))| *class == c)
                .flat_map(|(i, _)| {
                    let n = data.train[i].nrows();
                    (0..(n + 1).saturating_sub(window)).map(move |t| (i, t))
                })
                .collect()
        })
        .collect();
    if let Some(c) = starts.iter().position(|s| s.is_empty()) {
        return Err(Error::invalid(
            &labelled.classes[c],
            format!("no training clip of this class has {window} frames"),
        ));
    }
    let cut = |clips: &[Array2<f32>], at: &[(usize, usize)]| -> Vec<Array2<f32>> {
        at.iter()
            .map(|&(i, t)| clips[i].slice(s![t..t + window, ..]).to_owned())
            .collect()
    };
    let labels = |ids: Vec<i64>, device: &Device| {
        let n = ids.len();
        Tensor::<1, Int>::from_data(TensorData::new(ids, [n]), device)
    };
    // Validation: consecutive windows of the validation tails, cross-entropy.
    let valid_at: Vec<(usize, usize)> = data
        .valid
        .iter()
        .enumerate()
        .flat_map(|(i, clip)| (0..clip.nrows() / window).map(move |w| (i, w * window)))
        .collect();
    let inference = device.clone().inner();
    let valid = (!valid_at.is_empty()).then(|| {
        (
            tensor3(&cut(&data.valid, &valid_at), &inference),
            labels(
                valid_at
                    .iter()
                    .map(|&(i, _)| labelled.train[i].0 as i64)
                    .collect(),
                &inference,
            ),
        )
    });
    let loss = CrossEntropyLossConfig::new();
    let valid_loss = |net: &ClassifierNet| -> f64 {
        valid.as_ref().map_or(f64::NAN, |(x, y)| {
            loss.init(&inference)
                .forward(net.forward(x.clone()), y.clone())
                .into_scalar::<f32>() as f64
        })
    };
    let batch_loss = |net: &ClassifierNet, rng: &mut RandomState, _| {
        let mut at = Vec::with_capacity(job.train.batch_size);
        let mut ids = Vec::with_capacity(job.train.batch_size);
        for _ in 0..job.train.batch_size {
            let c = rng.randint(0, classes as i64) as usize;
            at.push(starts[c][rng.randint(0, starts[c].len() as i64) as usize]);
            ids.push(c as i64);
        }
        let x = tensor3(&cut(&data.train, &at), device);
        loss.init(device)
            .forward(net.forward(x), labels(ids, device))
    };
    let batches = job.train.batches_per_epoch.unwrap_or(100);
    let id = ModelId {
        kind: KIND,
        config: serde_json::to_value(&config).expect("configs serialise"),
    };
    let net = fit(
        job,
        id,
        config.init(device),
        batches,
        batch_loss,
        valid_loss,
        progress,
    )?;
    let mut classifier = ActionClassifier {
        net: net.valid(),
        config,
        normalizer: labelled.features_normalizer.clone(),
        skeleton: (*labelled.skeleton).clone(),
        fps: labelled.fps,
        device: inference,
        accuracy: None,
    };
    let accuracy = classifier.held_out_accuracy(labelled)?;
    let json = serde_json::to_vec_pretty(&accuracy).expect("accuracy serialises");
    write_atomically(&job.run.path.join(ACCURACY_FILE), &json)?;
    classifier.accuracy = Some(accuracy);
    Ok(classifier)
}

impl LabelledData {
    /// The training clips as the training loop takes them: features normalised by the statistics
    /// of the training clips, the last tenth of each clip for validation.
    pub fn train_data(&self) -> Result<TrainData> {
        let normalizer = &self.features_normalizer;
        let (mut train, mut valid) = (Vec::new(), Vec::new());
        for (_, f) in &self.train {
            let cut = f.nrows() - (f.nrows() as f64 * VALIDATION_SHARE) as usize;
            train.push(normalizer.normalize(f.slice(s![..cut, ..]))?);
            valid.push(normalizer.normalize(f.slice(s![cut.., ..]))?);
        }
        Ok(TrainData {
            skeleton: self.skeleton.clone(),
            fps: self.fps,
            // The classifier's own features place the body in its root's frame already.
            root: RootMotion::Absolute,
            normalizer: self.frame_normalizer.clone(),
            train,
            valid,
            description: self.description.clone(),
        })
    }
}

impl ActionClassifier {
    /// Loads the classifier trained in `path`.
    pub fn load(path: &Path) -> Result<Self> {
        let run = RunDir::new(path);
        let state = run.state()?.ok_or_else(|| {
            Error::invalid(path.display().to_string(), "holds no run (no run.json)")
        })?;
        if state.model != KIND || state.epoch == 0 {
            return Err(Error::invalid(
                path.display().to_string(),
                format!(
                    "holds a `{}` run after {} epochs, not a trained classifier: train one with \
                     `daelstm train --model classifier`",
                    state.model, state.epoch
                ),
            ));
        }
        let config: ClassifierConfig = serde_json::from_value(state.model_config.clone())
            .map_err(|e| Error::invalid(path.display().to_string(), e.to_string()))?;
        let device = Device::flex();
        let net = load_weights(&run, &state, config.init(&device))?;
        let accuracy = std::fs::read(path.join(ACCURACY_FILE))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok());
        Ok(ActionClassifier {
            net,
            normalizer: config.features_normalizer.clone(),
            config,
            skeleton: state.skeleton,
            fps: state.fps,
            device,
            accuracy,
        })
    }

    /// Frames per classified window.
    pub fn window(&self) -> usize {
        self.config.window
    }

    /// The class names.
    pub fn classes(&self) -> &[String] {
        &self.config.classes
    }

    /// Frame rate it was trained at.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The output index of `label`, or an error naming the classes there are.
    pub fn class_index(&self, label: &str) -> Result<usize> {
        self.config
            .classes
            .iter()
            .position(|c| c == label)
            .ok_or_else(|| {
                Error::invalid(
                    format!("class `{label}`"),
                    format!("the classifier knows {}", self.config.classes.join(", ")),
                )
            })
    }

    /// Class probabilities of each of `windows` (full frames of the classifier's skeleton, at its
    /// frame rate; each at least [`Self::window`] frames, of which the last window is read).
    pub fn probabilities(&self, windows: &[ArrayView2<f64>]) -> Result<Vec<Vec<f64>>> {
        let w = self.window();
        let mut features = Vec::with_capacity(windows.len());
        for frames in windows {
            if frames.nrows() < w {
                return Err(Error::invalid(
                    "classifier",
                    format!("needs {w} frames, got {}", frames.nrows()),
                ));
            }
            let f = motion_features(
                &self.skeleton,
                frames.slice(s![frames.nrows() - w.., ..]),
                self.fps,
            )?;
            features.push(self.normalizer.normalize(f.view())?);
        }
        self.classify(&features)
    }

    fn classify(&self, features: &[Array2<f32>]) -> Result<Vec<Vec<f64>>> {
        let mut out = Vec::with_capacity(features.len());
        // Chunks keep the batch tensor small on long evaluations.
        for chunk in features.chunks(256) {
            let p = softmax(self.net.forward(tensor3(chunk, &self.device)), 1);
            let values = p
                .into_data()
                .try_to_vec::<f32>()
                .map_err(|e| Error::invalid("classifier", format!("{e:?}")))?;
            let k = self.config.classes.len();
            out.extend(
                values
                    .chunks(k)
                    .map(|c| c.iter().map(|&v| v as f64).collect()),
            );
        }
        Ok(out)
    }

    /// Accuracy on every window of `labelled`'s held-out clips, half a window apart.
    pub fn held_out_accuracy(&self, labelled: &LabelledData) -> Result<Accuracy> {
        let w = self.window();
        let (mut features, mut truth) = (Vec::new(), Vec::new());
        for (class, f) in &labelled.held_out {
            let normalised = self.normalizer.normalize(f.view())?;
            for t in (0..(f.nrows() + 1).saturating_sub(w)).step_by((w / 2).max(1)) {
                features.push(normalised.slice(s![t..t + w, ..]).to_owned());
                truth.push(*class);
            }
        }
        if features.is_empty() {
            return Err(Error::invalid(
                "classifier",
                format!("no held-out clip has {w} frames"),
            ));
        }
        let probabilities = self.classify(&features)?;
        let k = labelled.classes.len();
        let (mut right, mut seen) = (vec![0usize; k], vec![0usize; k]);
        let mut confusion = vec![vec![0usize; k]; k];
        for (p, &c) in probabilities.iter().zip(&truth) {
            let best = (0..k)
                .max_by(|&a, &b| p[a].total_cmp(&p[b]))
                .expect("classes");
            seen[c] += 1;
            right[c] += usize::from(best == c);
            confusion[c][best] += 1;
        }
        Ok(Accuracy {
            accuracy: right.iter().sum::<usize>() as f64 / truth.len() as f64,
            chance: 1.0 / k as f64,
            windows: truth.len(),
            per_class: (0..k)
                .filter(|&c| seen[c] > 0)
                .map(|c| {
                    (
                        labelled.classes[c].clone(),
                        seen[c],
                        right[c] as f64 / seen[c] as f64,
                    )
                })
                .collect(),
            confusion,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use daelstm_core::dataset::Clip;
    use std::path::PathBuf;

    #[test]
    fn the_confusion_matrix_reads_by_true_class() {
        let a = Accuracy {
            accuracy: 5.0 / 6.0,
            chance: 0.5,
            windows: 6,
            per_class: vec![],
            confusion: vec![vec![2, 1], vec![0, 3]],
        };
        let table = a.confusion_markdown(&["sitting".into(), "sittingdown".into()]);
        assert!(table.contains("| true \\ predicted | 1 | 2 |"), "{table}");
        assert!(table.contains("| 1 sitting | 2 | 1 |"), "{table}");
        assert!(table.contains("| 2 sittingdown | 0 | 3 |"), "{table}");
    }

    #[test]
    fn features_ignore_where_the_take_was_recorded() {
        let m = crate::fixture("cmu/131_01.bvh");
        let frames = m.frames.slice(s![..60, ..]);
        let f = motion_features(&m.skeleton, frames, m.fps).unwrap();
        assert_eq!(f.ncols(), default_joints(&m.skeleton).len() * 6 + 3);
        // The root's position channels shifted by a constant: the same features.
        let mut moved = frames.to_owned();
        let root = m.skeleton.channel_range(0).start;
        moved
            .slice_mut(s![.., root..root + 3])
            .mapv_inplace(|v| v + 250.0);
        let g = motion_features(&m.skeleton, moved.view(), m.fps).unwrap();
        assert!((&f - &g).iter().all(|d| d.abs() < 1e-6));
        // The walk travels; a frozen frame does not.
        let speed = |f: &Array2<f64>, t: usize| {
            let n = f.ncols();
            f.slice(s![t, n - 3..])
                .iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
        };
        assert!(speed(&f, 30) > 1.0, "{}", speed(&f, 30));
        let still = Array2::from_shape_fn((5, frames.ncols()), |(_, c)| frames[[0, c]]);
        let s = motion_features(&m.skeleton, still.view(), m.fps).unwrap();
        assert!(
            s.slice(s![.., 3 * default_joints(&m.skeleton).len()..])
                .iter()
                .all(|&v| v == 0.0)
        );
    }

    #[test]
    fn bandai_files_are_labelled_by_content() {
        let clip = |subject: &str, stem: &str| Clip {
            subject: subject.into(),
            action: stem.into(),
            subaction: 1,
            path: PathBuf::from(format!("{stem}.bvh")),
        };
        let label = |c| label_of(DatasetKind::Bvh, &c);
        assert_eq!(
            label(clip("data", "dataset-1_walk-left_tired_001")),
            Some("walk-left".into())
        );
        assert_eq!(label(clip("jumps", "take7")), Some("jumps".into()));
        assert_eq!(label(clip("", "take7")), None);
        assert_eq!(
            label_of(DatasetKind::H36m, &clip("S5", "walking")),
            Some("walking".into())
        );
    }
}
