//! Training the next-pose predictors (LSTM-3LR, ERD, S-RNN; section 3.2) on windows of consecutive frames
//! with eq. 2. Gaussian noise is added to the inputs, not the targets, rising over the epochs as in
//! the S-RNN code, so that the model learns to recover from its own errors at rollout time.

use burn::prelude::*;
use burn::tensor::TensorData;

use crate::dataset::numpy_random::RandomState;
use crate::error::{Error, Result};
use crate::model::LayerDropout;
use crate::model::next_pose::{NextPose, add_noise, next_pose_loss};
use crate::model::srnn::Srnn;
use crate::train::bptt;
use crate::train::fit::{BatchStep, ModelId, Settings, fit};

use crate::train::{Progress, TrainJob};

/// `[windows, frames, features]` from `clips` at the given `(clip, start)` positions.
fn windows(
    clips: &[ndarray::Array2<f32>],
    at: &[(usize, usize)],
    len: usize,
    device: &Device,
) -> Tensor<3> {
    let dim = clips.first().map_or(0, |c| c.ncols());
    let mut values = Vec::with_capacity(at.len() * len * dim);
    for &(c, start) in at {
        values.extend(
            clips[c]
                .slice(ndarray::s![start..start + len, ..])
                .iter()
                .copied(),
        );
    }
    Tensor::from_data(TensorData::new(values, [at.len(), len, dim]), device)
}

/// Trains (or resumes) a next-pose predictor. Its loss is eq. 2 on inputs with the epoch's noise
/// added. The stack back-propagates by hand where that pays ([`bptt::is_worthwhile`]); elsewhere
/// burn's graph of the whole forward pass does.
pub fn train_sequence<M: NextPose + Module + LayerDropout>(
    job: &TrainJob,
    id: ModelId,
    model: M,
    progress: &mut dyn Progress,
) -> Result<M> {
    let loss = |model: &M, clean: Tensor<3>, _: &mut RandomState, s: Settings| -> BatchStep {
        if bptt::is_worthwhile(&clean.device()) {
            return bptt::next_pose_step(model, clean, s.noise).into();
        }
        next_pose_loss(clean, |x| model.forward(add_noise(x, s.noise), None).0).into()
    };
    let predict = |model: &M, x| model.forward(x, None).0;
    train_watched(job, id, model, loss, &predict, M::residual, progress)
}

/// Trains (or resumes) an S-RNN as Jain et al. train it: eq. 2 on inputs with the epoch's noise
/// added, through burn's graph.
pub fn train_srnn(
    job: &TrainJob,
    id: ModelId,
    model: Srnn,
    progress: &mut dyn Progress,
) -> Result<Srnn> {
    let loss = |model: &Srnn, clean: Tensor<3>, _: &mut RandomState, s: Settings| {
        next_pose_loss(clean, |x| model.forward(add_noise(x, s.noise), None).0)
    };
    let predict = |model: &Srnn, x| model.forward(x, None).0;
    train_watched(job, id, model, loss, &predict, Srnn::residual, progress)
}

/// [`train_windows`], warning at the end when the model is far behind zero-velocity.
fn train_watched<M: Module + LayerDropout, L: Into<BatchStep>>(
    job: &TrainJob,
    id: ModelId,
    model: M,
    loss: impl Fn(&M, Tensor<3>, &mut RandomState, Settings) -> L,
    predict: &dyn Fn(&M, Tensor<3>) -> Tensor<3>,
    residual: impl Fn(&M) -> bool,
    progress: &mut dyn Progress,
) -> Result<M> {
    let mut watch = Watch {
        inner: progress,
        zero_velocity: None,
        last: None,
    };
    let model = train_windows(job, id, model, loss, predict, &mut watch)?;
    // A predictor far behind repeating the last frame jumps away from every seed at its first
    // frame; say so while the fix is one flag away.
    if let (Some(bar), Some(last)) = (watch.zero_velocity, watch.last)
        && last > 2.0 * bar
    {
        let residual = if !residual(&model) {
            ", or add --residual, which starts from zero-velocity"
        } else {
            ""
        };
        watch.inner.warn(&format!(
            "the validation loss {last:.4} is {:.0} times zero-velocity's {bar:.4}: the first \
             predicted frame will jump away from the seed. Train longer (--epochs, \
             --batches-per-epoch){residual}",
            last / bar
        ));
    }
    Ok(model)
}

/// Passes every report on, keeping the zero-velocity bar and the last epoch's validation loss.
struct Watch<'a> {
    inner: &'a mut dyn Progress,
    zero_velocity: Option<f64>,
    last: Option<f64>,
}

impl Progress for Watch<'_> {
    fn start_epoch(&mut self, epoch: usize, epochs: usize, batches: usize) {
        self.inner.start_epoch(epoch, epochs, batches)
    }
    fn batch(&mut self, loss: f64) {
        self.inner.batch(loss)
    }
    fn end_epoch(&mut self, summary: &crate::train::EpochSummary) {
        self.last = Some(summary.valid_loss);
        self.inner.end_epoch(summary)
    }
    fn model(&mut self, kind: crate::run::ModelKind, params: usize) {
        self.inner.model(kind, params)
    }
    fn reference(&mut self, what: &str, loss: f64) {
        self.zero_velocity = Some(loss);
        self.inner.reference(what, loss)
    }
    fn stage(&mut self, name: &str) {
        self.inner.stage(name)
    }
    fn warn(&mut self, message: &str) {
        self.inner.warn(message)
    }
}

/// Trains (or resumes) a model on random training windows with `loss`, validating eq. 2 of
/// `predict` on fixed validation windows.
pub fn train_windows<M: Module + LayerDropout, L: Into<BatchStep>>(
    job: &TrainJob,
    id: ModelId,
    model: M,
    loss: impl Fn(&M, Tensor<3>, &mut RandomState, Settings) -> L,
    predict: &dyn Fn(&M, Tensor<3>) -> Tensor<3>,
    progress: &mut dyn Progress,
) -> Result<M> {
    let (data, train, device) = (job.data, job.train, job.device);
    let len = train.window;
    // Every start that leaves a whole window; drawn uniformly, so long clips weigh more.
    let starts: Vec<(usize, usize)> = data
        .train
        .iter()
        .enumerate()
        .flat_map(|(c, clip)| (0..(clip.nrows() + 1).saturating_sub(len)).map(move |t| (c, t)))
        .collect();
    if starts.is_empty() {
        return Err(Error::invalid(
            "training data",
            format!("no clip has {len} frames: lower --window"),
        ));
    }
    let batches = train
        .batches_per_epoch
        .unwrap_or((starts.len() / len).div_ceil(train.batch_size).max(1));
    // Validation: consecutive non-overlapping windows of every validation clip.
    let valid_at: Vec<(usize, usize)> = data
        .valid
        .iter()
        .enumerate()
        .flat_map(|(c, clip)| (0..clip.nrows() / len).map(move |w| (c, w * len)))
        .collect();
    // Validation runs in inference mode on the training backend.
    let inference = device.clone().inner();
    let valid = (!valid_at.is_empty()).then(|| windows(&data.valid, &valid_at, len, &inference));
    let valid_loss = |model: &M| -> f64 {
        valid.as_ref().map_or(f64::NAN, |v| {
            next_pose_loss(v.clone(), |x| predict(model, x)).into_scalar::<f32>() as f64
        })
    };
    let batch_loss = |model: &M, rng: &mut RandomState, s: Settings| {
        let at: Vec<(usize, usize)> = (0..train.batch_size)
            .map(|_| starts[rng.randint(0, starts.len() as i64) as usize])
            .collect();
        loss(model, windows(&data.train, &at, len, device), rng, s)
    };
    if let Some(v) = &valid {
        // Repeating the last frame is the bar a next-pose predictor has to clear.
        let zero_velocity = next_pose_loss(v.clone(), |x| x).into_scalar::<f32>() as f64;
        progress.reference("zero-velocity (repeat the last frame)", zero_velocity);
    }
    fit(job, id, model, batches, batch_loss, valid_loss, progress)
}
