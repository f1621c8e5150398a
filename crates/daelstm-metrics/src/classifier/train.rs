//! Training the classifier: its recipe, the call into the shared training loop, and the held-out
//! accuracy saved beside the run.

use burn::nn::loss::CrossEntropyLossConfig;
use burn::prelude::*;
use burn::tensor::TensorData;
use daelstm_core::dataset::numpy_random::RandomState;
use daelstm_core::io::write_atomically;
use daelstm_core::run::ModelKind;
use daelstm_core::train::fit::{ModelId, fit};
use daelstm_core::train::{Progress, TrainConfig, TrainJob};
use daelstm_core::{Error, Result};
use ndarray::{Array2, s};

use super::data::{LabelledData, WINDOW_SECONDS};
use super::infer::ActionClassifier;
use super::model::{ClassifierConfig, ClassifierNet, tensor3};

/// The run-folder kind of a classifier.
pub const KIND: ModelKind = ModelKind::Classifier;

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
        posture: 0.0,
        energy: 0.0,
        relative: 0.0,
        relative_unit: Default::default(),
    }
}

/// Where the held-out accuracy is written in the run folder.
pub(super) const ACCURACY_FILE: &str = "accuracy.json";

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
