//! The training loop every model shares: resume from the run folder, seed each epoch, step Adam
//! over the model's batches, validate, halve the learning rate on plateaus, log and checkpoint.
//! A model brings only its loss on a random batch and its validation loss.

use std::time::Instant;

use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, TensorData};

use crate::dataset::numpy_random::RandomState;
use crate::error::{Error, Result};
use crate::model::LayerDropout;
use crate::train::checkpoint::{FORMAT_VERSION, RunDir, RunState};
use crate::train::data::TrainData;
use crate::train::schedule::{Plateau, curriculum};
use crate::train::{EpochSummary, Progress, TrainJob};

/// The corruption settings of one epoch, from the config's curricula.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    /// Noise standard deviation (the D-AE's Gaussian noise, a sequence model's input noise).
    pub noise: f64,
    /// Joint-dropout rate (D-AE only).
    pub dropout: f64,
}

/// A `[rows, cols]` tensor of row-major values.
pub fn tensor2(values: Vec<f32>, cols: usize, device: &Device) -> Tensor<2> {
    let rows = values.len() / cols.max(1);
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

fn record_error(what: &str) -> impl Fn(burn::store::RecordError) -> Error + '_ {
    move |e| Error::invalid(what, e.to_string())
}

/// What a run folder records of the model it trains.
pub struct ModelId<'a> {
    /// `dae`, `lstm3lr`, `erd`, `dae-lstm`.
    pub kind: &'a str,
    /// Its hyperparameters (its burn `Config` as JSON).
    pub config: serde_json::Value,
}

/// The weights of the last finished epoch of the `kind` run in `run`, loaded into `model` (built
/// from the run's own `model_config`); refused unless it was trained on `data`'s layout.
pub fn load_trained<M: Module>(run: &RunDir, kind: &str, data: &TrainData, model: M) -> Result<M> {
    let state = run.state()?.ok_or_else(|| {
        Error::invalid(run.path.display().to_string(), "holds no run (no run.json)")
    })?;
    if !state.skeleton.same_layout(&data.skeleton) || state.normalizer.kept != data.normalizer.kept
    {
        return Err(Error::invalid(
            run.path.display().to_string(),
            "was trained on another skeleton or feature layout than this data",
        ));
    }
    if state.model != kind || state.epoch == 0 {
        return Err(Error::invalid(
            run.path.display().to_string(),
            format!(
                "holds a `{}` run after {} epochs, not a trained `{kind}`",
                state.model, state.epoch
            ),
        ));
    }
    load_weights(run, &state, model)
}

/// The weights `run` saved after its last finished epoch, loaded into `model`.
pub fn load_weights<M: Module>(run: &RunDir, state: &RunState, model: M) -> Result<M> {
    let weights = Bytes::from_bytes_vec(run.read("model", state.epoch)?);
    let record = ModuleRecord::from_bytes(weights).map_err(record_error("model weights"))?;
    model
        .try_load_record(record)
        .map_err(record_error("model weights"))
}

/// Trains `model` (identified by `id`) for `job`, or resumes the run in `job.run`. `batch_loss` draws one batch with the generator it is given and returns its loss;
/// `valid_loss` scores the model (in inference mode) on fixed validation data.
pub fn fit<M: Module + LayerDropout>(
    job: &TrainJob,
    id: ModelId,
    mut model: M,
    batches: usize,
    mut batch_loss: impl FnMut(&M, &mut RandomState, Settings) -> Tensor<1>,
    valid_loss: impl Fn(&M) -> f64,
    progress: &mut dyn Progress,
) -> Result<M> {
    let TrainJob {
        run,
        data,
        train,
        command,
        data_spec,
        device,
        stop_after,
    } = *job;
    let ModelId {
        kind,
        config: model_config,
    } = id;
    let mut optim = AdamConfig::new()
        .with_grad_clipping(train.grad_clip.map(GradientClippingConfig::Norm))
        .init();
    let mut state = match run.state()? {
        Some(s) => {
            // A model only understands frames laid out like those it was trained on.
            if !s.skeleton.same_layout(&data.skeleton) || s.normalizer.kept != data.normalizer.kept
            {
                return Err(Error::invalid(
                    run.path.display().to_string(),
                    format!(
                        "was trained on another skeleton or feature layout ({} joints, {} features) \
                         than this data ({} joints, {} features)",
                        s.skeleton.len(),
                        s.normalizer.feature_dim(),
                        data.skeleton.len(),
                        data.normalizer.feature_dim()
                    ),
                ));
            }
            if s.model != kind || s.model_config != model_config || s.train != *train {
                return Err(Error::invalid(
                    run.path.display().to_string(),
                    "holds a run with another model or config: choose another --out to start anew",
                ));
            }
            let weights = Bytes::from_bytes_vec(run.read("model", s.epoch)?);
            let record =
                ModuleRecord::from_bytes(weights).map_err(record_error("model weights"))?;
            model = model
                .try_load_record(record)
                .map_err(record_error("model weights"))?;
            let moments = Bytes::from_bytes_vec(run.read("optimizer", s.epoch)?);
            optim = optim
                .from_bytes(moments)
                .map_err(record_error("optimizer state"))?;
            s
        }
        None => RunState {
            format_version: FORMAT_VERSION,
            model: kind.into(),
            model_config,
            train: train.clone(),
            command: command.to_vec(),
            data: data_spec.to_string(),
            data_description: data.description.clone(),
            skeleton: (*data.skeleton).clone(),
            fps: data.fps,
            normalizer: data.normalizer.clone(),
            epoch: 0,
            plateau: Plateau::new(train.learning_rate, train.layer_dropout, train.patience),
        },
    };

    progress.model(kind, model.num_params());
    let last = stop_after.map_or(train.epochs, |n| (state.epoch + n).min(train.epochs));
    while state.epoch < last {
        let started = Instant::now();
        let epoch = state.epoch;
        // Seeding per epoch makes a resumed run draw exactly what an uninterrupted one would.
        let mut rng = RandomState::new(train.seed.wrapping_add(epoch as u32 + 1));
        device.seed(((train.seed as u64) << 32) + epoch as u64 + 1);
        let settings = Settings {
            noise: curriculum(&train.noise, epoch, train.epochs),
            dropout: curriculum(&train.dropout, epoch, train.epochs),
        };
        let (lr, layer_dropout) = (state.plateau.lr, state.plateau.layer_dropout);
        model.set_layer_dropout(layer_dropout);
        progress.start_epoch(epoch + 1, train.epochs, batches);
        let mut total = 0.0;
        for _ in 0..batches {
            let loss = batch_loss(&model, &mut rng, settings);
            let value = loss.clone().into_scalar::<f32>() as f64;
            if !value.is_finite() {
                return Err(Error::invalid(
                    "training",
                    format!("loss became {value} in epoch {}: lower --lr", epoch + 1),
                ));
            }
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(lr, model, grads);
            total += value;
            progress.batch(value);
        }
        let valid = valid_loss(&model.valid());
        state.plateau.observe(valid);
        state.epoch += 1;
        let summary = EpochSummary {
            epoch: state.epoch,
            train_loss: total / batches as f64,
            valid_loss: valid,
            lr,
            noise: settings.noise,
            dropout: settings.dropout,
            layer_dropout,
            seconds: started.elapsed().as_secs_f64(),
        };
        run.log(
            epoch,
            &serde_json::to_value(&summary).expect("summaries serialise"),
        )?;
        let weights = model
            .clone()
            .into_record()
            .into_bytes()
            .map_err(record_error("model weights"))?;
        let moments = optim
            .into_bytes()
            .map_err(record_error("optimizer state"))?;
        run.save(&state, &weights, &moments)?;
        progress.end_epoch(&summary);
    }
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{Normalizer, Scaling};
    use crate::model::dae::DaeConfig;
    use crate::model::lstm::tests::seeded;
    use crate::skeleton::Skeleton;
    use crate::train::TrainConfig;
    use crate::train::data::TrainData;
    use std::sync::Arc;

    #[test]
    fn saved_weights_load_back_to_identical_outputs() {
        let frames = ndarray::Array2::from_shape_fn((6, 99), |(t, c)| ((t * 7 + c) % 5) as f64);
        let normalizer = Normalizer::fit(Scaling::MinMax, &[frames.view()]).unwrap();
        let data = TrainData {
            skeleton: Arc::new(Skeleton::h36m()),
            fps: 25.0,
            train: vec![],
            valid: vec![],
            description: "constructed".into(),
            normalizer: normalizer.clone(),
        };
        let dim = normalizer.feature_dim();
        let device = Device::flex();
        let _rng = seeded(&device, 9);
        let config = DaeConfig::new(dim).with_hidden(16);
        let model = config.init(&device);
        let state = RunState {
            format_version: FORMAT_VERSION,
            model: "dae".into(),
            model_config: serde_json::to_value(&config).unwrap(),
            train: TrainConfig::dae_paper(),
            command: vec![],
            data: "constructed".into(),
            data_description: String::new(),
            skeleton: Skeleton::h36m(),
            fps: 25.0,
            normalizer,
            epoch: 1,
            plateau: Plateau::new(1e-3, 0.0, 2),
        };
        let dir = std::env::temp_dir().join(format!("daelstm-fit-{}", std::process::id()));
        let run = RunDir::new(&dir);
        let weights = model.clone().into_record().into_bytes().unwrap();
        run.save(&state, &weights, &[]).unwrap();
        let loaded = load_trained(&run, "dae", &data, config.init(&device)).unwrap();
        let x = Tensor::<2>::ones([3, dim], &device).mul_scalar(0.25);
        let (a, b) = (model.forward(x.clone()), loaded.forward(x));
        let diff: f32 = (a - b).abs().max().into_scalar();
        assert_eq!(diff, 0.0);
        // A run of another kind is refused by name.
        let err = load_trained(&run, "lstm3lr", &data, config.init(&device)).unwrap_err();
        assert!(err.to_string().contains("not a trained `lstm3lr`"), "{err}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
