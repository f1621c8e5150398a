//! The training loop every model shares: resume from the run folder, seed each epoch, step Adam
//! over the model's batches, validate, halve the learning rate on plateaus, log and checkpoint.
//! A model brings only its loss on a random batch and its validation loss.

use std::time::Instant;

use burn::module::{ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsParams, OptimizerRecord};
use burn::prelude::*;
use burn::tensor::{Bytes, TensorData};

use crate::dataset::numpy_random::RandomState;
use crate::error::{Error, Result};
use crate::features::VectorJoint;
use crate::model::LayerDropout;
use crate::run::{FORMAT_VERSION, ModelKind, RunDir, RunState, load_weights};
use crate::train::data::TrainData;
use crate::train::schedule::{Plateau, curriculum};
use crate::train::{EpochSummary, Progress, TrainConfig, TrainJob};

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

/// One batch's loss and, where the model back-propagated by hand (see [`crate::train::bptt`]),
/// the gradients of its parameters; otherwise `fit` calls burn's `backward` on the loss.
pub struct BatchStep {
    /// The batch's loss.
    pub loss: Tensor<1>,
    /// Every parameter's gradient, if already computed.
    pub grads: Option<GradientsParams>,
}

impl From<Tensor<1>> for BatchStep {
    fn from(loss: Tensor<1>) -> Self {
        BatchStep { loss, grads: None }
    }
}

impl From<(Tensor<1>, GradientsParams)> for BatchStep {
    fn from((loss, grads): (Tensor<1>, GradientsParams)) -> Self {
        BatchStep {
            loss,
            grads: Some(grads),
        }
    }
}

/// What a run folder records of the model it trains.
pub struct ModelId {
    /// Which model.
    pub kind: ModelKind,
    /// Its hyperparameters (its burn `Config` as JSON).
    pub config: serde_json::Value,
}

/// Whether the model of `state` reads frames of `data` as its own: the same channel layout, the
/// same kept dimensions, root and angle encoding (a run from before Euler angles were centred,
/// say, does not read centred ones).
fn reads_like(state: &RunState, data: &TrainData) -> bool {
    state.skeleton.same_layout(&data.skeleton)
        && state.normalizer.kept == data.normalizer.kept
        && same_centres(
            &state.normalizer.angle_centre,
            &data.normalizer.angle_centre,
        )
        && state.root == data.root
        && same_vector_joints(
            &state.normalizer.vector_joints,
            &data.normalizer.vector_joints,
        )
}

/// Equal joints read as rotation vectors, their means up to run.json's last decimal.
fn same_vector_joints(a: &[VectorJoint], b: &[VectorJoint]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.columns == y.columns
                && x.order == y.order
                && x.mean
                    .iter()
                    .zip(&y.mean)
                    .all(|(p, q)| (p - q).abs() <= 1e-9)
        })
}

/// Equal angle centres, up to the last bit that run.json's decimal text may not bring back.
fn same_centres(a: &[Option<f64>], b: &[Option<f64>]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|pair| match pair {
            (Some(x), Some(y)) => (x - y).abs() <= 1e-9,
            (x, y) => x.is_none() && y.is_none(),
        })
}

/// The weights of the last finished epoch of the `kind` run in `run`, loaded into `model` (built
/// from the run's own `model_config`); refused unless it was trained on `data`'s layout.
pub fn load_trained<M: Module>(
    run: &RunDir,
    kind: ModelKind,
    data: &TrainData,
    model: M,
) -> Result<M> {
    let state = run.state()?.ok_or_else(|| {
        Error::invalid(run.path.display().to_string(), "holds no run (no run.json)")
    })?;
    if !reads_like(&state, data) {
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

/// Numbers the parameters 0, 1, 2, ... in module order. burn draws parameter ids at random and
/// saves them with the weights (Adam's moments are keyed by them), so without this two runs of one
/// seed would write different checkpoint bytes; it also keeps the ids of a model assembled from
/// separately trained parts (the DAE-LSTM) distinct.
struct SequentialIds(u64);

impl ModuleMapper for SequentialIds {
    fn map_float<const D: usize>(&mut self, mut param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        param.id = ParamId::from(self.0);
        self.0 += 1;
        param
    }
}

/// Finds whether any parameter holds a NaN or an infinity.
struct NonFinite(bool);

impl ModuleVisitor for NonFinite {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if !self.0 {
            self.0 = !param.val().is_finite().all().into_scalar::<bool>();
        }
    }
}

/// A squared error this large on features scaled to [0, 1] means the weights have diverged.
const DIVERGED: f64 = 1e6;

/// The error that stops a run whose loss is not finite or has exploded; the last checkpoint stays.
fn diverged(run: &RunDir, what: &str, value: f64, epochs_done: usize, lr: f64) -> Error {
    let kept = match epochs_done {
        0 => "no epoch was saved".to_string(),
        n => format!("the run folder keeps epoch {n}, the last good one"),
    };
    Error::invalid(
        run.path.display().to_string(),
        format!(
            "training diverged: {what} is {value:e}; {kept}. Train into a new --out with a lower \
             --lr than {lr:e}"
        ),
    )
}

/// Trains `model` (identified by `id`) for `job`, or resumes the run in `job.run`. `batch_loss` draws one batch with the generator it is given and returns its loss;
/// `valid_loss` scores the model (in inference mode) on fixed validation data.
pub fn fit<M: Module + LayerDropout, L: Into<BatchStep>>(
    job: &TrainJob,
    id: ModelId,
    mut model: M,
    batches: usize,
    mut batch_loss: impl FnMut(&M, &mut RandomState, Settings) -> L,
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
            if !reads_like(&s, data) {
                let layout = |joints: usize, features: usize| {
                    format!("{joints} joints, {features} features")
                };
                let (was, is) = (
                    layout(s.skeleton.len(), s.normalizer.feature_dim()),
                    layout(data.skeleton.len(), data.normalizer.feature_dim()),
                );
                let why = if was == is {
                    // Same shapes, other statistics: other files, or another --seed's BVH split.
                    format!(
                        "was trained on other data ({was}, but Euler angles centred otherwise): \
                         the same files and --seed as the run's resume it"
                    )
                } else {
                    format!(
                        "was trained on another skeleton or feature layout ({was}) than this data ({is})"
                    )
                };
                return Err(Error::invalid(run.path.display().to_string(), why));
            }
            // More epochs than the run was started with continue it: the curriculum's shares
            // stretch over the new count from the next epoch on.
            let mut s = s;
            s.train.epochs = s.train.epochs.max(train.epochs);
            if s.model != kind || s.model_config != model_config || s.train != *train {
                let differs = config_difference(&s, kind, &model_config, train);
                return Err(Error::invalid(
                    run.path.display().to_string(),
                    format!(
                        "holds a run with another {differs}: give the run's own options to \
                         resume it, or choose another --out to start anew"
                    ),
                ));
            }

            if let Some(from) = &s.exported_from {
                return Err(Error::invalid(
                    run.path.display().to_string(),
                    format!(
                        "is an export of {from} for prediction, without optimizer state: resume \
                         the run it was exported from, or choose another --out"
                    ),
                ));
            }
            model = load_weights(run, &s, model)?;
            let moments = Bytes::from_bytes_vec(run.read(&s, "optimizer")?);
            optim = optim
                .from_bytes(moments)
                .map_err(record_error("optimizer state"))?;
            s
        }
        None => RunState {
            format_version: FORMAT_VERSION,
            model: kind,
            model_config,
            train: train.clone(),
            command: command.to_vec(),
            data: data_spec.to_string(),
            data_description: data.description.clone(),
            actions: data.actions.clone(),
            action_input: data.action_input.clone(),
            skeleton: (*data.skeleton).clone(),
            fps: data.fps,
            root: data.root,
            normalizer: data.normalizer.clone(),
            epoch: 0,
            plateau: Plateau::new(train.learning_rate, train.layer_dropout, train.patience)
                .with_min_gain(train.min_gain),
            checksums: Default::default(),
            exported_from: None,
        },
    };
    if state.epoch == 0 {
        model = model.map(&mut SequentialIds(0));
    }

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
        for b in 0..batches {
            let BatchStep { loss, grads } = batch_loss(&model, &mut rng, settings).into();
            let value = loss.clone().into_scalar::<f32>() as f64;
            if !value.is_finite() || value > DIVERGED {
                let what = format!("the loss of batch {} of epoch {}", b + 1, epoch + 1);
                return Err(diverged(run, &what, value, state.epoch, lr));
            }
            let grads =
                grads.unwrap_or_else(|| GradientsParams::from_grads(loss.backward(), &model));
            model = optim.step(lr, model, grads);
            total += value;
            progress.batch(value);
        }
        let valid = valid_loss(&model.valid());
        // The last step can break the weights after the last finite batch loss: never save them.
        // (A NaN validation loss alone means there is no validation data.)
        let mut broken = NonFinite(false);
        model.visit(&mut broken);
        if broken.0 || valid.is_infinite() || valid > DIVERGED {
            let what = format!("the validation loss after epoch {}", epoch + 1);
            return Err(diverged(run, &what, valid, state.epoch, lr));
        }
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
        // burn lays Adam's per-parameter states out in hash-map order, which is random per
        // process; read back, they come sorted by name, so the bytes saved depend on the state only.
        let moments = optim
            .into_bytes()
            .and_then(OptimizerRecord::from_bytes)
            .and_then(OptimizerRecord::into_bytes)
            .map_err(record_error("optimizer state"))?;
        run.save(&state, &weights, &moments)?;
        progress.end_epoch(&summary);
    }
    Ok(model)
}

/// What differs between a saved run and the one asked for, in words: the model, or the names
/// of the config fields that differ.
fn config_difference(
    saved: &RunState,
    kind: ModelKind,
    model_config: &serde_json::Value,
    train: &TrainConfig,
) -> String {
    if saved.model != kind {
        return format!("model ({}, not {kind})", saved.model);
    }
    let fields = |a: &serde_json::Value, b: &serde_json::Value| -> Vec<String> {
        match (a.as_object(), b.as_object()) {
            (Some(a), Some(b)) => {
                let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
                keys.sort();
                keys.dedup();
                keys.into_iter()
                    .filter(|k| a.get(*k) != b.get(*k))
                    .cloned()
                    .collect()
            }
            _ => Vec::new(),
        }
    };
    let mut differ = fields(&saved.model_config, model_config);
    let as_value = |t: &TrainConfig| serde_json::to_value(t).expect("configs serialise");
    differ.extend(fields(&as_value(&saved.train), &as_value(train)));
    if differ.is_empty() {
        "config".into()
    } else {
        format!("config ({} differ)", differ.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{Normalizer, RootMotion, Scaling};
    use crate::model::dae::{Dae, DaeConfig};
    use crate::model::next_pose::tests::seeded;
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
            actions: Vec::new(),
            action_input: Vec::new(),
            root: RootMotion::Absolute,
            normalizer: normalizer.clone(),
        };
        let dim = normalizer.feature_dim();
        let device = Device::flex();
        let _rng = seeded(&device, 9);
        let config = DaeConfig::new(dim).with_hidden(16);
        let model = config.init(&device);
        let state = RunState {
            format_version: FORMAT_VERSION,
            model: ModelKind::Dae,
            model_config: serde_json::to_value(&config).unwrap(),
            train: TrainConfig::dae_paper(),
            command: vec![],
            data: "constructed".into(),
            data_description: String::new(),
            actions: Vec::new(),
            action_input: Vec::new(),
            skeleton: Skeleton::h36m(),
            fps: 25.0,
            root: RootMotion::Absolute,
            normalizer,
            epoch: 1,
            plateau: Plateau::new(1e-3, 0.0, 2),
            checksums: Default::default(),
            exported_from: None,
        };
        let dir = std::env::temp_dir().join(format!("daelstm-fit-{}", std::process::id()));
        let run = RunDir::new(&dir);
        let weights = model.clone().into_record().into_bytes().unwrap();
        run.save(&state, &weights, &[]).unwrap();
        let loaded = load_trained(&run, ModelKind::Dae, &data, config.init(&device)).unwrap();
        let x = Tensor::<2>::ones([3, dim], &device).mul_scalar(0.25);
        let (a, b) = (model.forward(x.clone()), loaded.forward(x));
        let diff: f32 = (a - b).abs().max().into_scalar();
        assert_eq!(diff, 0.0);
        // A run of another kind is refused by name.
        let err = load_trained(&run, ModelKind::Lstm3lr, &data, config.init(&device)).unwrap_err();
        assert!(err.to_string().contains("not a trained `lstm3lr`"), "{err}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// A loss that turns NaN in the second epoch stops training with an error naming the batch
    /// and epoch; the run folder still holds epoch 1, loadable, and its log only epoch 1.
    #[test]
    fn a_nan_loss_stops_training_and_keeps_the_last_good_epoch() {
        let frames = ndarray::Array2::from_shape_fn((8, 99), |(t, c)| ((t * 3 + c) % 7) as f64);
        let normalizer = Normalizer::fit(Scaling::MinMax, &[frames.view()]).unwrap();
        let features = normalizer.normalize(frames.view()).unwrap();
        let data = TrainData {
            skeleton: Arc::new(Skeleton::h36m()),
            fps: 25.0,
            train: vec![features.clone()],
            valid: vec![features],
            description: "constructed".into(),
            actions: Vec::new(),
            action_input: Vec::new(),
            root: RootMotion::Absolute,
            normalizer: normalizer.clone(),
        };
        let dim = normalizer.feature_dim();
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 4);
        let config = DaeConfig::new(dim).with_hidden(8);
        let dir = std::env::temp_dir().join(format!("daelstm-fit-nan-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let run = RunDir::new(&dir);
        let train = TrainConfig {
            epochs: 3,
            ..TrainConfig::dae_paper()
        };
        let job = TrainJob {
            run: &run,
            data: &data,
            train: &train,
            command: &[],
            data_spec: "constructed",
            device: &device,
            stop_after: None,
        };
        let id = ModelId {
            kind: ModelKind::Dae,
            config: serde_json::to_value(&config).unwrap(),
        };
        let x = Tensor::<2>::ones([2, dim], &device).mul_scalar(0.5);
        let mut calls = 0;
        let batch_loss = |model: &Dae, _: &mut RandomState, _: Settings| {
            calls += 1;
            let loss = model.loss(x.clone(), x.clone());
            // Batch 2 of epoch 2 (3 batches an epoch) goes wrong.
            if calls == 5 {
                loss.mul_scalar(f32::NAN)
            } else {
                loss
            }
        };
        let err = fit(
            &job,
            id,
            config.init(&device),
            3,
            batch_loss,
            |_| 0.1,
            &mut crate::train::Silent,
        )
        .map(|_| ())
        .unwrap_err()
        .to_string();
        assert_eq!(
            err,
            format!(
                "{}: training diverged: the loss of batch 2 of epoch 2 is NaN; the run folder \
                 keeps epoch 1, the last good one. Train into a new --out with a lower --lr than 5e-4",
                dir.display()
            )
        );
        let state = run.state().unwrap().unwrap();
        assert_eq!(state.epoch, 1);
        load_weights(&run, &state, config.init(&device)).unwrap();
        let log = std::fs::read_to_string(dir.join("log.jsonl")).unwrap();
        assert_eq!(log.lines().count(), 1);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
