//! Pre-training the D-AE (section 3.1, supplementary 6.1): poses with whole joints dropped and
//! Gaussian noise added, reconstructed by eq. 1, under the dropout and noise curricula.

use crate::dataset::numpy_random::RandomState;
use crate::error::Result;
use crate::model::dae::{Dae, DaeConfig, corrupt};
use crate::model::joint_dropout::JointGroups;
use crate::run::ModelKind;
use crate::train::fit::{ModelId, Settings, fit, tensor2};
use crate::train::{Progress, TrainJob};

/// Validation poses are corrupted once with this seed, so every epoch is measured on one task.
const VALID_SEED: u32 = 0x5eed;

/// Trains (or resumes) a D-AE in `job.run`. Returns the model after the last epoch run.
pub fn train_dae(job: &TrainJob, config: &DaeConfig, progress: &mut dyn Progress) -> Result<Dae> {
    let (data, train, device) = (job.data, job.train, job.device);
    let groups = JointGroups::new(&data.skeleton, &data.normalizer);
    let dim = data.normalizer.feature_dim();
    let poses = data.train_poses();
    let rows = poses.nrows();
    let poses = poses.into_raw_vec_and_offset().0;
    let batches = train
        .batches_per_epoch
        .unwrap_or(rows.div_ceil(train.batch_size).max(1));

    // Validation: whole joints dropped at the curriculum's final rate, no noise.
    let valid = data.valid_poses();
    let rate = train.dropout.last().copied().unwrap_or(0.0);
    let mask = groups.mask(valid.nrows(), rate, &mut RandomState::new(VALID_SEED));
    let clean: Vec<f32> = valid.iter().copied().collect();
    let corrupted: Vec<f32> = clean.iter().zip(&mask).map(|(x, m)| x * m).collect();
    // Validation runs in inference mode on the training backend.
    let inference = device.clone().inner();
    let valid_loss = |model: &Dae| -> f64 {
        if clean.is_empty() {
            return f64::NAN;
        }
        let loss = model.loss(
            tensor2(clean.clone(), dim, &inference),
            tensor2(corrupted.clone(), dim, &inference),
        );
        loss.into_scalar::<f32>() as f64
    };

    device.seed(train.seed as u64);
    let model = config.init(device);
    let id = ModelId {
        kind: ModelKind::Dae,
        config: serde_json::to_value(config).expect("configs serialise"),
    };
    let batch_loss = |model: &Dae, rng: &mut RandomState, s: Settings| {
        let mut batch = Vec::with_capacity(train.batch_size * dim);
        for _ in 0..train.batch_size {
            let r = rng.randint(0, rows as i64) as usize;
            batch.extend_from_slice(&poses[r * dim..(r + 1) * dim]);
        }
        let mask = groups.mask(train.batch_size, s.dropout, rng);
        let batch = tensor2(batch, dim, device);
        let corrupted = corrupt(batch.clone(), tensor2(mask, dim, device), s.noise);
        model.loss(batch, corrupted)
    };
    fit(job, id, model, batches, batch_loss, valid_loss, progress)
}
