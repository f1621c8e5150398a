//! Pre-training the D-AE (section 3.1, supplementary 6.1): poses with whole joints dropped and
//! Gaussian noise added, reconstructed by eq. 1, under the dropout and noise curricula.

use std::time::Instant;

use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, TensorData};
use ndarray::Array2;

use crate::dataset::numpy_random::RandomState;
use crate::error::{Error, Result};
use crate::model::dae::{Dae, DaeConfig, corrupt};
use crate::model::joint_dropout::JointGroups;
use crate::train::checkpoint::{FORMAT_VERSION, RunState};
use crate::train::schedule::{Plateau, curriculum};
use crate::train::{EpochSummary, Progress, TrainConfig, TrainJob};

/// Poses of the validation set corrupted once with a fixed seed, so that every epoch is measured
/// on the same task.
const VALID_SEED: u32 = 0x5eed;

fn tensor(rows: &[f32], cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(
        TensorData::new(rows.to_vec(), [rows.len() / cols, cols]),
        device,
    )
}

fn record_error(what: &str) -> impl Fn(burn::store::RecordError) -> Error + '_ {
    move |e| Error::invalid(what, e.to_string())
}

/// Trains (or resumes) a D-AE in `job.run`. Returns the model after the last epoch run.
pub fn train_dae(job: &TrainJob, config: &DaeConfig, progress: &mut dyn Progress) -> Result<Dae> {
    let TrainJob {
        run,
        data,
        train,
        command,
        data_spec,
        device,
        stop_after,
    } = *job;
    let model_config = serde_json::to_value(config).expect("configs serialise");
    let mut optim = AdamConfig::new()
        .with_grad_clipping(train.grad_clip.map(GradientClippingConfig::Norm))
        .init();
    device.seed(train.seed as u64);
    let mut model = config.init(device);
    let mut state = match run.state()? {
        Some(s) => {
            if s.model != "dae" || s.model_config != model_config || s.train != *train {
                return Err(Error::invalid(
                    run.path.display().to_string(),
                    "holds a run with another model or config: choose another --out to start anew",
                ));
            }
            let weights =
                ModuleRecord::from_bytes(Bytes::from_bytes_vec(run.read("model", s.epoch)?))
                    .map_err(record_error("model weights"))?;
            model = model
                .try_load_record(weights)
                .map_err(record_error("model weights"))?;
            optim = optim
                .from_bytes(Bytes::from_bytes_vec(run.read("optimizer", s.epoch)?))
                .map_err(record_error("optimizer state"))?;
            s
        }
        None => RunState {
            format_version: FORMAT_VERSION,
            model: "dae".into(),
            model_config,
            train: train.clone(),
            command: command.to_vec(),
            data: data_spec.to_string(),
            data_description: data.description.clone(),
            skeleton: (*data.skeleton).clone(),
            fps: data.fps,
            normalizer: data.normalizer.clone(),
            epoch: 0,
            plateau: Plateau::new(train.learning_rate, train.patience),
        },
    };

    let groups = JointGroups::new(&data.skeleton, &data.normalizer);
    let dim = data.normalizer.feature_dim();
    let poses = data.train_poses();
    let rows = poses.nrows();
    let poses = poses.into_raw_vec_and_offset().0;
    let valid = validation_task(&data.valid_poses(), &groups, train);
    let batches = train
        .batches_per_epoch
        .unwrap_or(rows.div_ceil(train.batch_size).max(1));

    let last = stop_after.map_or(train.epochs, |n| (state.epoch + n).min(train.epochs));
    while state.epoch < last {
        let started = Instant::now();
        let epoch = state.epoch;
        // Seeding per epoch makes a resumed run draw exactly what an uninterrupted one would.
        let mut rng = RandomState::new(train.seed.wrapping_add(epoch as u32 + 1));
        device.seed(((train.seed as u64) << 32) + epoch as u64 + 1);
        let (noise, rate) = (
            curriculum(&train.noise, epoch, train.epochs),
            curriculum(&train.dropout, epoch, train.epochs),
        );
        let lr = state.plateau.lr;
        progress.start_epoch(epoch + 1, train.epochs, batches);
        let mut total = 0.0;
        for _ in 0..batches {
            let mut clean = Vec::with_capacity(train.batch_size * dim);
            for _ in 0..train.batch_size {
                let r = rng.randint(0, rows as i64) as usize;
                clean.extend_from_slice(&poses[r * dim..(r + 1) * dim]);
            }
            let mask = groups.mask(train.batch_size, rate, &mut rng);
            let clean = tensor(&clean, dim, device);
            let corrupted = corrupt(clean.clone(), tensor(&mask, dim, device), noise);
            let loss = model.loss(clean, corrupted);
            let value = loss.clone().into_scalar::<f32>() as f64;
            if !value.is_finite() {
                return Err(Error::invalid(
                    "training",
                    format!(
                        "loss became {value} in epoch {}: lower the learning rate",
                        epoch + 1
                    ),
                ));
            }
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(lr, model, grads);
            total += value;
            progress.batch(value);
        }
        let valid_loss = valid_loss(&model, &valid, dim);
        state.plateau.observe(valid_loss);
        state.epoch += 1;
        let summary = EpochSummary {
            epoch: state.epoch,
            train_loss: total / batches as f64,
            valid_loss,
            lr,
            noise,
            dropout: rate,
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

/// Clean and corrupted validation poses (whole joints dropped at the final curriculum rate).
fn validation_task(
    poses: &Array2<f32>,
    groups: &JointGroups,
    train: &TrainConfig,
) -> (Vec<f32>, Vec<f32>) {
    let rate = train.dropout.last().copied().unwrap_or(0.0);
    let mask = groups.mask(poses.nrows(), rate, &mut RandomState::new(VALID_SEED));
    let clean: Vec<f32> = poses.iter().copied().collect();
    let corrupted = clean.iter().zip(&mask).map(|(x, m)| x * m).collect();
    (clean, corrupted)
}

/// Eq. 1 on the validation task, without autodiff.
fn valid_loss(model: &Dae, (clean, corrupted): &(Vec<f32>, Vec<f32>), dim: usize) -> f64 {
    if clean.is_empty() {
        return f64::NAN;
    }
    let model = model.valid();
    let device = Device::flex();
    let loss = model.loss(tensor(clean, dim, &device), tensor(corrupted, dim, &device));
    loss.into_scalar::<f32>() as f64
}
