//! `daelstm train`: train a model into a run folder, with a progress bar per epoch. The same
//! command with `--resume` on the same `--out` continues after the last finished epoch.

use std::path::PathBuf;

use anyhow::{Result, bail};
use burn::prelude::{Device, Module};
use clap::{Args, ValueEnum};
use daelstm_core::backend::Backend;
use daelstm_core::features::{RootMotion, Scaling};
use daelstm_core::model::LayerDropout;
use daelstm_core::model::next_pose::NextPose;
use daelstm_core::model::srnn::SrnnConfig;
use daelstm_core::run::{ModelKind, RANGE_FILE, RunDir};
use daelstm_core::train::dae::train_dae;
use daelstm_core::train::dae_lstm::train_dae_lstm;
use daelstm_core::train::data::TrainData;
use daelstm_core::train::fit::ModelId;
use daelstm_core::train::sequence::{train_sequence, train_srnn};
use daelstm_core::train::{EpochSummary, Progress, TrainJob};
use daelstm_metrics::classifier::{self, LabelledData};
use daelstm_metrics::plausibility::MotionRange;
use indicatif::{ProgressBar, ProgressStyle};

mod plan;

use plan::{ModelConfig, TrainPlan};

/// `daelstm train`'s flags. Each doc's first line is its `-h` line; the rest is for `--help`.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Take these flags from a recipe file; flags given here override it.
    ///
    /// A recipe is TOML: each key a flag without its dashes, e.g. `fed-back = 50` or
    /// `residual = true`. `recipes/` holds the paper's and the project's own.
    #[arg(long, value_name = "FILE")]
    recipe: Option<PathBuf>,
    /// The model to train.
    ///
    /// `--model dae-lstm --data h36m:DIR --out RUN` with no other flag trains by the default
    /// recipe, recipes/h36m-four-actions-dae-lstm.toml: the most long-term targets met. With
    /// `--data bvh:DIR` it trains by the walk model's, recipes/cmu-walk-dae-lstm.toml.
    #[arg(long, value_enum)]
    model: ModelArg,
    /// The data: `h36m:DIR`, `cmu:DIR` or `bvh:DIR`.
    #[arg(long)]
    data: String,
    /// Train on these actions only, comma-separated (e.g. `walking`).
    ///
    /// Human3.6M and CMU exp-map data name each clip's action. A model of one action keeps
    /// that action alive over a long rollout; `score` scores it on its own actions only.
    #[arg(long, value_delimiter = ',', action = clap::ArgAction::Set)]
    actions: Vec<String>,
    /// Give the model each clip's action as a one-hot input.
    ///
    /// Human3.6M and CMU exp-map data, as in Martinez et al.'s multi-action models. Rollouts
    /// then name their seed's action: `predict --action`, and `score` gives each window's.
    #[arg(long)]
    action_input: bool,
    /// Leave out the training files that are copies of test files.
    ///
    /// The shared Human3.6M release has five: S8's smoking, S6's posing and S11's sittingdown_2
    /// are S5's. The standard protocol trains on them; `train` names them either way.
    #[arg(long)]
    without_test_copies: bool,
    /// The run folder: weights, configs, log.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Continue the run already in --out.
    ///
    /// Without it, an existing run there is an error.
    #[arg(long)]
    resume: bool,
    /// Stop after this many epochs; the same command later carries on.
    #[arg(long, value_name = "EPOCHS")]
    stop_after: Option<usize>,
    /// Model sizes: `paper` or `cpu`.
    ///
    /// `paper`: D-AE 3 x 3000, LSTM 3 x 1000, ERD LSTM 2 x 1000, S-RNN nodes 256 and edges
    /// 512. `cpu`: D-AE 3 x 1024, LSTM 3 x 512, ERD LSTM 2 x 512, S-RNN 128 and 256, for 2
    /// cores.
    #[arg(long, value_enum, default_value_t = Preset::Cpu)]
    preset: Preset,
    /// Width of the hidden layers, over the preset.
    ///
    /// The D-AE's dense layers, the LSTM's and the ERD's recurrent ones, the S-RNN's node RNNs
    /// and encoders (its edge RNNs are twice as wide).
    #[arg(long, value_name = "WIDTH")]
    hidden: Option<usize>,
    /// DAE-LSTM: width of the D-AE's layers.
    ///
    /// The LSTM's is --hidden.
    #[arg(long, value_name = "WIDTH")]
    dae_hidden: Option<usize>,
    /// A steerable model: it reads the facing wanted and the speed.
    ///
    /// The one layout is `heading,speed`, of BVH takes only. The facing is the one 0.5 s ahead, relative to the current one.
    #[arg(long, value_name = "LAYOUT", value_parser = ["heading,speed"], hide_possible_values = true)]
    control: Option<String>,
    /// Epochs (default: the paper's 20).
    #[arg(long, value_name = "N")]
    epochs: Option<usize>,
    /// Batches per epoch (default: one pass over the frames).
    #[arg(long, value_name = "N")]
    batches_per_epoch: Option<usize>,
    /// Batch size.
    #[arg(long, value_name = "N")]
    batch_size: Option<usize>,
    /// Initial learning rate.
    #[arg(long)]
    lr: Option<f64>,
    /// Epochs without gain before the rate is halved (the paper: 2).
    ///
    /// The learning rate and the layer dropout halve after this many epochs without a
    /// validation gain of --min-gain, in every stage a model trains.
    #[arg(long, value_name = "EPOCHS")]
    patience: Option<usize>,
    /// Relative validation gain an epoch needs (the paper: 0.01).
    #[arg(long, value_name = "GAIN")]
    min_gain: Option<f64>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 1)]
    seed: u32,
    /// Resample the data to this frame rate.
    ///
    /// Default: 25 fps for Human3.6M, the file's own else.
    #[arg(long)]
    fps: Option<f64>,
    /// Frames per training window.
    ///
    /// Every stage that cuts windows: LSTM-3LR, ERD, a DAE-LSTM's LSTM and its fine-tuning.
    #[arg(long, value_name = "FRAMES")]
    window: Option<usize>,
    /// Noise curriculum: standard deviations, comma-separated.
    ///
    /// In equal shares of the epochs. The D-AE's (default 0.01,0.05,0.1; a DAE-LSTM's
    /// pre-trained D-AE too), or an LSTM-3LR or ERD's input noise (default
    /// 0,0.005,0.01,0.02,0.03). `0` for none. Fig. 2 compares D-AEs trained without noise,
    /// with noise only, and with noise and joint dropout.
    #[arg(long, value_name = "SIGMAS", value_delimiter = ',', action = clap::ArgAction::Set)]
    noise: Option<Vec<f64>>,
    /// D-AE joint-dropout curriculum: rates, comma-separated.
    ///
    /// Default: 0.01,0.02,0.04,0.08,0.1. `0` for none.
    #[arg(long, value_name = "RATES", value_delimiter = ',', action = clap::ArgAction::Set)]
    joint_dropout: Option<Vec<f64>>,
    /// Initial dropout between layers (the paper: 0.5).
    ///
    /// Halved on plateaus.
    #[arg(long, value_name = "RATE")]
    layer_dropout: Option<f64>,
    /// Predict each pose as a change of the one before.
    ///
    /// LSTM-3LR, ERD, DAE-LSTM, S-RNN: Martinez et al.'s residual connection, not in the paper. The
    /// untrained model is then zero velocity, which short trainings on a CPU would not reach.
    #[arg(long)]
    residual: bool,
    /// D-AE: output a correction of the input pose.
    ///
    /// D-AE and DAE-LSTM, not in the paper. It returns a clean pose nearly unchanged
    /// (docs/results.md).
    #[arg(long)]
    dae_residual: bool,
    /// DAE-LSTM: take the D-AE from this finished `--model dae` run.
    #[arg(long, value_name = "RUN")]
    from_dae: Option<PathBuf>,
    /// DAE-LSTM: take the LSTM from this finished `--model lstm3lr` run.
    #[arg(long, value_name = "RUN")]
    from_lstm: Option<PathBuf>,
    /// DAE-LSTM: epochs of fine-tuning (the paper: about two).
    #[arg(long, value_name = "N", default_value_t = 2)]
    finetune_epochs: usize,
    /// DAE-LSTM: frames per fine-tuning window (default: --window's).
    ///
    /// Longer windows give `--fed-back` longer rollouts to learn from, while the LSTM
    /// pre-trains on short ones.
    #[arg(long, value_name = "FRAMES")]
    finetune_window: Option<usize>,
    /// DAE-LSTM: learning rate of the fine-tuning (the paper: 1e-4).
    ///
    /// A pre-trained LSTM whose rate was halved far below that on plateaus is knocked off its
    /// minimum by the paper's.
    #[arg(long, value_name = "LR")]
    finetune_lr: Option<f64>,
    /// DAE-LSTM: input noise of the fine-tuning (default 0.03).
    ///
    /// The standard deviation; the default is the last of the LSTM's curriculum. On rollouts
    /// (`--fed-back`) the model meets its own errors and may need none: `0`.
    #[arg(long, value_name = "SIGMA")]
    finetune_noise: Option<f64>,
    /// DAE-LSTM: fine-tune on rollouts of FRAMES own predictions.
    ///
    /// The last FRAMES inputs of each window are the model's own filtered predictions, as when
    /// it predicts: Martinez et al.'s sampling-based loss, not in the paper. Validation then
    /// scores the same rollouts.
    #[arg(long, value_name = "FRAMES", default_value_t = 0)]
    fed_back: usize,
    /// DAE-LSTM on rollouts: weight of the speed term.
    ///
    /// Adds to eq. 2 WEIGHT times the squared difference between each fed-back frame's step
    /// length and the truth's. Eq. 2 alone pays a rollout to slow down where it is unsure of
    /// the direction; this charges the lost speed. Not in the paper.
    #[arg(long, value_name = "WEIGHT", default_value_t = 0.0)]
    finetune_speed: f64,
    /// DAE-LSTM on rollouts: weight of the posture term.
    ///
    /// Adds to eq. 2 WEIGHT times the squared amount by which each joint's mean over the
    /// fed-back frames leaves the truth's by more than three of the truth's standard deviations.
    /// Every joint's rotation counts, the root's too. It charges a slow drift of a held
    /// posture, such as a seated eater straightening its legs or a leaning body, and not a
    /// moving joint's motion. Not in the paper.
    #[arg(long, value_name = "WEIGHT", default_value_t = 0.0)]
    finetune_posture: f64,
    /// DAE-LSTM on rollouts: weight of the energy term.
    ///
    /// Adds to eq. 2 WEIGHT times the squared distance from 1 of each window's energy ratio:
    /// its mean step length over the fed-back frames against the truth's. The speed term
    /// charges step lengths in absolute terms, so slow actions such as discussion pay little
    /// for fading; this charges every action's lost share alike. Not in the paper.
    #[arg(long, value_name = "WEIGHT", default_value_t = 0.0)]
    finetune_energy: f64,
    /// DAE-LSTM on rollouts: weigh errors against zero-velocity's.
    ///
    /// Each predicted frame's squared error is weighed by zero-velocity's there, to the power
    /// -EXPONENT. 0 weighs every frame alike (eq. 2, the paper); 1 counts every frame by its
    /// ratio to zero-velocity's, as Table 2 reads each horizon. Not in the paper.
    #[arg(long, value_name = "EXPONENT", default_value_t = 0.0)]
    finetune_relative: f64,
    /// What each weight of --finetune-relative covers: frame or feature.
    ///
    /// `frame`: one per frame, zero-velocity's error pooled over the batch. `feature`: one per
    /// feature of each window's frame, so that a joint held still pays for drifting.
    #[arg(long, value_name = "UNIT", value_enum, default_value_t = RelativeUnit::Frame, hide_possible_values = true)]
    finetune_relative_unit: RelativeUnit,
    /// Where to train: flex (CPU), or wgpu / cuda.
    ///
    /// wgpu and cuda need a build with that cargo feature.
    #[arg(long, default_value = "flex")]
    backend: Backend,
}

/// What a weight of --finetune-relative covers (mirrors the library's
/// [`daelstm_core::train::finetune::RelativeUnit`]).
#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum RelativeUnit {
    /// One per frame, over the batch.
    Frame,
    /// One per feature of each window's frame.
    Feature,
}

impl From<RelativeUnit> for daelstm_core::train::finetune::RelativeUnit {
    fn from(u: RelativeUnit) -> Self {
        match u {
            RelativeUnit::Frame => Self::Frame,
            RelativeUnit::Feature => Self::Feature,
        }
    }
}

/// `--model`: the library's [`ModelKind`] with the help `daelstm train --help` gives each (core
/// does not depend on clap); the names are [`ModelKind`]'s.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum ModelArg {
    /// The Dropout Autoencoder (section 3.1).
    Dae,
    /// Three stacked LSTM layers (section 3.2).
    Lstm3lr,
    /// Fragkiadaki et al.'s encoder-recurrent-decoder.
    Erd,
    /// The Dropout-Autoencoder LSTM (section 3.3): pre-trains both parts, then fine-tunes.
    DaeLstm,
    /// Jain et al.'s Structural-RNN: five body parts, edge and node RNNs.
    Srnn,
    /// The action classifier that `daelstm score --metrics classifier` judges rollouts with
    /// (section 4.6); reports its accuracy on held-out clips.
    Classifier,
}

impl From<ModelArg> for ModelKind {
    fn from(m: ModelArg) -> Self {
        match m {
            ModelArg::Dae => Self::Dae,
            ModelArg::Lstm3lr => Self::Lstm3lr,
            ModelArg::Erd => Self::Erd,
            ModelArg::DaeLstm => Self::DaeLstm,
            ModelArg::Classifier => Self::Classifier,
            ModelArg::Srnn => Self::Srnn,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Preset {
    /// The paper's sizes.
    Paper,
    /// Smaller sizes for a 2-core CPU.
    Cpu,
}

/// Progress bars: one per epoch, with the running loss and an ETA.
struct Bars {
    bar: Option<ProgressBar>,
}

impl Progress for Bars {
    fn start_epoch(&mut self, epoch: usize, epochs: usize, batches: usize) {
        let bar = ProgressBar::new(batches as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "epoch {prefix} [{bar:30}] {pos}/{len} batches, loss {msg} ({elapsed} < {eta})",
            )
            .expect("the template is valid")
            .progress_chars("=> "),
        );
        bar.set_prefix(format!("{epoch}/{epochs}"));
        self.bar = Some(bar);
    }

    fn batch(&mut self, loss: f64) {
        if let Some(bar) = &self.bar {
            bar.set_message(format!("{loss:.4}"));
            bar.inc(1);
        }
    }

    fn model(&mut self, kind: ModelKind, params: usize) {
        println!("model: {kind}, {params} parameters");
    }

    fn reference(&mut self, what: &str, loss: f64) {
        println!("validation loss of {what}: {loss:.4}");
    }

    fn stage(&mut self, name: &str) {
        println!("stage {name}");
    }

    fn warn(&mut self, message: &str) {
        println!("warning: {message}");
    }

    fn end_epoch(&mut self, s: &EpochSummary) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
        println!(
            "epoch {:>3}: train {:.4}, validation {:.4}, lr {:.1e}, noise {}, joint dropout {}, \
             layer dropout {} ({:.1} s)",
            s.epoch,
            s.train_loss,
            s.valid_loss,
            s.lr,
            s.noise,
            s.dropout,
            s.layer_dropout,
            s.seconds
        );
    }
}

/// Refuses windows longer than every training clip, or than every validation clip.
fn check_windows(data: &TrainData, windows: &[usize]) -> Result<()> {
    let Some(&window) = windows.iter().max() else {
        return Ok(());
    };
    let longest = |clips: &[ndarray::Array2<f32>]| clips.iter().map(|c| c.nrows()).max();
    let train = longest(&data.train).unwrap_or(0);
    if train < window {
        bail!(
            "no training clip has the {window} frames of a training window (the longest has \
             {train} at {} fps): lower --window, or keep a higher rate with --fps",
            data.fps
        );
    }
    let valid = longest(&data.valid).unwrap_or(0);
    if valid < window {
        bail!(
            "no validation clip has the {window} frames of a training window (the longest has \
             {valid}; a folder of one file validates on its last tenth): lower --window, or add \
             files"
        );
    }
    Ok(())
}

/// Trains as `args` say; `command` is the command line that runs record.
pub fn run(args: TrainArgs, command: Vec<String>) -> Result<()> {
    let plan = TrainPlan::new(&args)?;
    let run = RunDir::new(&args.out);
    let existing = ["", "pretrain-dae", "pretrain-lstm"]
        .iter()
        .any(|sub| args.out.join(sub).join("run.json").exists());
    match (existing, args.resume) {
        (true, false) => bail!(
            "{} already holds a run: add --resume to continue it, or choose another --out",
            args.out.display()
        ),
        (false, true) => bail!("--resume: {} holds no run to continue", args.out.display()),
        _ => {}
    }
    if let Some(state) = run.state()? {
        println!(
            "resuming {} after epoch {}",
            args.out.display(),
            state.epoch
        );
    }
    let labelled = match plan.kind {
        ModelKind::Classifier => Some(LabelledData::load(&plan.spec, args.fps)?),
        _ => None,
    };
    let data = match &labelled {
        Some(l) => l.train_data()?,
        None => TrainData::load(
            &plan.spec,
            args.fps,
            Scaling::MinMax,
            args.seed,
            args.control.is_some(),
        )?,
    };
    println!("data: {}", data.description);
    // Checked before the first stage, so that a D-AE stage does not finish before the LSTM's fails.
    check_windows(&data, &plan.windows)?;
    let device = args.backend.device()?.autodiff();
    // Every run keeps the bounds of its training motion for the long-term checks; written once
    // training has run, so that a refused command leaves no folder behind.
    let range = match &labelled {
        Some(_) => None,
        None => {
            let frames = data.train_frames()?;
            let views: Vec<_> = frames.iter().map(|f| f.view()).collect();
            if data.root == RootMotion::Steps
                && let Some(advice) = crate::data::flip_advice(&data.skeleton, &views)
            {
                println!("warning: {advice}");
            }
            Some(MotionRange::fit(&data.skeleton, &views, data.fps)?)
        }
    };
    let job = TrainJob {
        run: &run,
        data: &data,
        train: &plan.train,
        command: &command,
        data_spec: &args.data,
        device: &device,
        stop_after: args.stop_after,
    };
    let bars = &mut Bars { bar: None };
    match plan.model(data.normalizer.feature_dim()) {
        ModelConfig::Dae(config) => {
            train_dae(&job, &config, bars)?;
        }
        ModelConfig::Lstm3(c) => {
            let json = serde_json::to_value(&c)?;
            next_pose(&job, ModelKind::Lstm3lr, json, bars, |d| c.init(d))?
        }
        ModelConfig::Erd(c) => {
            let json = serde_json::to_value(&c)?;
            next_pose(&job, ModelKind::Erd, json, bars, |d| c.init(d))?
        }
        ModelConfig::Srnn { hidden, residual } => {
            let c = SrnnConfig::for_skeleton(&data.skeleton, &data.normalizer)?
                .with_node_hidden(hidden)
                .with_encoder(hidden)
                .with_edge_hidden(2 * hidden)
                .with_residual(residual);
            device.seed(plan.train.seed as u64);
            let config = serde_json::to_value(&c)?;
            let id = ModelId {
                kind: ModelKind::Srnn,
                config,
            };
            train_srnn(&job, id, c.init(&device), bars)?;
        }
        ModelConfig::DaeLstm(config) => {
            let recipe = plan.recipe.as_ref().expect("planned for a dae-lstm");
            train_dae_lstm(&job, recipe, &config, bars)?;
        }
        ModelConfig::Classifier(hidden) => {
            let labelled = labelled.as_ref().expect("loaded above");
            device.seed(plan.train.seed as u64);
            let c = classifier::train_classifier(&job, labelled, hidden, bars)?;
            let a = c.accuracy.as_ref().expect("measured after training");
            println!(
                "held-out accuracy: {:.3} on {} windows of {} clips (chance {:.3})",
                a.accuracy,
                a.windows,
                labelled.held_out.len(),
                a.chance
            );
            for (class, windows, accuracy) in &a.per_class {
                println!("  {class}: {accuracy:.3} on {windows} windows");
            }
            println!("\n{}", a.confusion_markdown(&labelled.classes));
        }
    }
    if let Some(range) = range {
        daelstm_core::io::write_atomically(
            &args.out.join(RANGE_FILE),
            serde_json::to_string(&range)?.as_bytes(),
        )?;
    }
    println!(
        "run saved in {} (run.json, model-*.bpk, log.jsonl, {RANGE_FILE})",
        args.out.display()
    );
    Ok(())
}

/// Trains an LSTM-3LR or ERD that `init` builds on the device once the run's seed is set.
fn next_pose<M: NextPose + Module + LayerDropout>(
    job: &TrainJob,
    kind: ModelKind,
    config: serde_json::Value,
    bars: &mut Bars,
    init: impl FnOnce(&Device) -> M,
) -> Result<()> {
    job.device.seed(job.train.seed as u64);
    let id = ModelId { kind, config };
    train_sequence(job, id, init(job.device), bars)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kind a run folder can hold is a `--model` value of the same name, and back.
    #[test]
    fn model_values_are_the_library_kinds() {
        for kind in ModelKind::ALL {
            let arg = ModelArg::from_str(kind.as_str(), false).expect("a --model value");
            assert_eq!(ModelKind::from(arg), kind);
        }
        assert_eq!(ModelArg::value_variants().len(), ModelKind::ALL.len());
    }
}
