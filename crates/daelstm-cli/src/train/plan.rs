//! `daelstm train`'s flags, checked once and turned into what runs: each stage's schedule, the
//! model's sizes, and the windows the data must hold.

use anyhow::{Result, bail};
use daelstm_core::dataset::DataSpec;
use daelstm_core::model::dae::DaeConfig;
use daelstm_core::model::dae_lstm::DaeLstmConfig;
use daelstm_core::model::erd::ErdConfig;
use daelstm_core::model::lstm::Lstm3Config;
use daelstm_core::run::ModelKind;
use daelstm_core::train::TrainConfig;
use daelstm_core::train::dae_lstm::DaeLstmRecipe;
use daelstm_metrics::classifier;

use super::{Preset, RelativeUnit, TrainArgs};

/// What a `daelstm train` command will do, every flag checked against the model and its range.
pub(crate) struct TrainPlan {
    /// The model to train.
    pub kind: ModelKind,
    /// The data, with the actions kept and whether the model reads them.
    pub spec: DataSpec,
    /// The schedule of the model's one stage; for a DAE-LSTM, what its stages share.
    pub train: TrainConfig,
    /// A DAE-LSTM's three stages.
    pub recipe: Option<DaeLstmRecipe>,
    /// The frames of every window a stage cuts: each must fit a training and a validation clip.
    pub windows: Vec<usize>,
    /// Width of the recurrent layers, or of a D-AE's or the classifier's dense ones.
    hidden: usize,
    /// Width of a DAE-LSTM's D-AE.
    dae_hidden: usize,
    residual: bool,
    dae_residual: bool,
}

/// A model's hyperparameters, ready to build once the data's width is known.
pub(crate) enum ModelConfig {
    /// `--model dae`.
    Dae(DaeConfig),
    /// `--model lstm3lr`.
    Lstm3(Lstm3Config),
    /// `--model erd`.
    Erd(ErdConfig),
    /// `--model dae-lstm`.
    DaeLstm(DaeLstmConfig),
    /// `--model classifier`, of this hidden width.
    Classifier(usize),
    /// `--model srnn`: node RNNs and encoders of this width, edge RNNs twice as wide (Jain et
    /// al.: 256 and 512); the nodes come from the skeleton.
    Srnn {
        /// Units of a node RNN.
        hidden: usize,
        /// See [`daelstm_core::model::srnn::SrnnConfig::residual`].
        residual: Option<bool>,
    },
}

impl TrainPlan {
    /// Checks `args` and plans the run; an error names the flag at fault.
    pub fn new(args: &TrainArgs) -> Result<Self> {
        let kind = ModelKind::from(args.model);
        refuse_unread_flags(kind, args)?;
        check_ranges(args)?;
        let mut spec: DataSpec = args.data.parse()?;
        spec.actions = args.actions.clone();
        spec.action_input = args.action_input;
        spec.without_test_copies = args.without_test_copies;
        let apply = |t, epochs| overrides(args, t, epochs);
        // A D-AE's curricula, a DAE-LSTM's pre-trained D-AE's too, or an LSTM-3LR / ERD's
        // input noise.
        let curricula = |mut t: TrainConfig| {
            t.noise = args.noise.clone().unwrap_or(t.noise);
            t.dropout = args.joint_dropout.clone().unwrap_or(t.dropout);
            t
        };
        let train = match kind {
            ModelKind::Dae => curricula(apply(TrainConfig::dae_paper(), args.epochs)),
            ModelKind::Classifier => apply(classifier::recipe(), args.epochs),
            ModelKind::Lstm3lr | ModelKind::Erd | ModelKind::Srnn => {
                curricula(apply(TrainConfig::sequence_paper(), args.epochs))
            }
            ModelKind::DaeLstm => apply(TrainConfig::sequence_paper(), args.epochs),
        };
        let recipe = (kind == ModelKind::DaeLstm).then(|| {
            let paper = DaeLstmRecipe::paper();
            let finetune = apply(paper.finetune.clone(), Some(args.finetune_epochs));
            DaeLstmRecipe {
                dae: curricula(apply(paper.dae, args.epochs)),
                lstm: apply(paper.lstm, args.epochs),
                // Fine-tuning keeps no layer dropout and its own rate (the paper's unless
                // --finetune-lr).
                finetune: TrainConfig {
                    learning_rate: args.finetune_lr.unwrap_or(paper.finetune.learning_rate),
                    layer_dropout: paper.finetune.layer_dropout,
                    noise: args
                        .finetune_noise
                        .map_or(paper.finetune.noise.clone(), |n| vec![n]),
                    fed_back: args.fed_back,
                    speed: args.finetune_speed,
                    posture: args.finetune_posture,
                    energy: args.finetune_energy,
                    relative: args.finetune_relative,
                    relative_unit: args.finetune_relative_unit.into(),
                    window: args.finetune_window.unwrap_or(finetune.window),
                    ..finetune
                },
                from_dae: args.from_dae.clone(),
                from_lstm: args.from_lstm.clone(),
            }
        });
        let windows = match (kind, &recipe) {
            (_, Some(r)) => vec![r.lstm.window, r.finetune.window],
            (ModelKind::Lstm3lr | ModelKind::Erd | ModelKind::Srnn, None) => vec![train.window],
            _ => Vec::new(),
        };
        // Widths of the D-AE's dense layers, of the recurrent layers and of the S-RNN's nodes.
        let (dae_width, rnn_width, node_width) = match args.preset {
            Preset::Paper => (3000, 1000, 256),
            Preset::Cpu => (1024, 512, 128),
        };
        let hidden = args.hidden.unwrap_or(match kind {
            ModelKind::Dae => dae_width,
            ModelKind::Classifier => classifier::HIDDEN,
            ModelKind::Lstm3lr | ModelKind::Erd | ModelKind::DaeLstm => rnn_width,
            ModelKind::Srnn => node_width,
        });
        Ok(TrainPlan {
            kind,
            spec,
            train,
            recipe,
            windows,
            hidden,
            dae_hidden: args.dae_hidden.unwrap_or(dae_width),
            residual: args.residual,
            dae_residual: args.dae_residual,
        })
    }

    /// The model's hyperparameters for poses of `features` model features.
    pub fn model(&self, features: usize) -> ModelConfig {
        let residual = self.residual.then_some(true);
        let lstm = Lstm3Config::new(features)
            .with_hidden(self.hidden)
            .with_residual(residual);
        let dae = |hidden| {
            DaeConfig::new(features)
                .with_hidden(hidden)
                .with_residual(self.dae_residual.then_some(true))
        };
        match self.kind {
            ModelKind::Dae => ModelConfig::Dae(dae(self.hidden)),
            ModelKind::Lstm3lr => ModelConfig::Lstm3(lstm),
            ModelKind::Erd => ModelConfig::Erd(
                ErdConfig::new(features)
                    .with_lstm_hidden(self.hidden)
                    .with_residual(residual),
            ),
            ModelKind::DaeLstm => {
                ModelConfig::DaeLstm(DaeLstmConfig::new(lstm, dae(self.dae_hidden)))
            }
            ModelKind::Classifier => ModelConfig::Classifier(self.hidden),
            ModelKind::Srnn => ModelConfig::Srnn {
                hidden: self.hidden,
                residual,
            },
        }
    }
}

/// The command line's overrides of a stage's schedule, with `epochs` if given.
fn overrides(args: &TrainArgs, mut t: TrainConfig, epochs: Option<usize>) -> TrainConfig {
    t.seed = args.seed;
    t.epochs = epochs.unwrap_or(t.epochs);
    t.batch_size = args.batch_size.unwrap_or(t.batch_size);
    if t.window > 1 {
        t.window = args.window.unwrap_or(t.window);
    }
    t.batches_per_epoch = args.batches_per_epoch.or(t.batches_per_epoch);
    t.learning_rate = args.lr.unwrap_or(t.learning_rate);
    t.layer_dropout = args.layer_dropout.unwrap_or(t.layer_dropout);
    t.patience = args.patience.unwrap_or(t.patience);
    t.min_gain = args.min_gain.unwrap_or(t.min_gain);
    t
}

/// The flags only some models read, whether `args` sets each, and the models that read it.
fn model_flags(args: &TrainArgs) -> [(&'static str, bool, &'static [ModelKind]); 16] {
    use ModelKind::{Dae, DaeLstm, Erd, Lstm3lr, Srnn};
    const SEQUENCES: &[ModelKind] = &[Lstm3lr, Erd, DaeLstm, Srnn];
    const WITH_DAE: &[ModelKind] = &[Dae, DaeLstm];
    const MOTION: &[ModelKind] = &[Dae, Lstm3lr, Erd, DaeLstm, Srnn];
    [
        ("--residual", args.residual, SEQUENCES),
        ("--dae-residual", args.dae_residual, WITH_DAE),
        ("--joint-dropout", args.joint_dropout.is_some(), WITH_DAE),
        ("--actions", !args.actions.is_empty(), MOTION),
        ("--action-input", args.action_input, MOTION),
        ("--dae-hidden", args.dae_hidden.is_some(), &[DaeLstm]),
        ("--from-dae", args.from_dae.is_some(), &[DaeLstm]),
        ("--from-lstm", args.from_lstm.is_some(), &[DaeLstm]),
        ("--fed-back", args.fed_back > 0, &[DaeLstm]),
        ("--finetune-lr", args.finetune_lr.is_some(), &[DaeLstm]),
        (
            "--finetune-window",
            args.finetune_window.is_some(),
            &[DaeLstm],
        ),
        (
            "--finetune-noise",
            args.finetune_noise.is_some(),
            &[DaeLstm],
        ),
        ("--finetune-speed", args.finetune_speed != 0.0, &[DaeLstm]),
        (
            "--finetune-posture",
            args.finetune_posture != 0.0,
            &[DaeLstm],
        ),
        ("--finetune-energy", args.finetune_energy != 0.0, &[DaeLstm]),
        (
            "--finetune-relative[-unit]",
            args.finetune_relative != 0.0 || args.finetune_relative_unit != RelativeUnit::Frame,
            &[DaeLstm],
        ),
    ]
}

/// Refuses a flag that `kind` would not read, naming the models that do.
fn refuse_unread_flags(kind: ModelKind, args: &TrainArgs) -> Result<()> {
    for (flag, set, readers) in model_flags(args) {
        if set && !readers.contains(&kind) {
            let names: Vec<&str> = readers.iter().map(|k| k.as_str()).collect();
            bail!("{flag} applies to --model {}, not {kind}", names.join(", "));
        }
    }
    Ok(())
}

/// Refuses numbers outside what their flag means.
fn check_ranges(args: &TrainArgs) -> Result<()> {
    if !(0.0..=2.0).contains(&args.finetune_relative) {
        bail!(
            "--finetune-relative: {} is not an exponent from 0 (eq. 2) to 2",
            args.finetune_relative
        );
    }
    for (flag, weight) in [
        ("--finetune-speed", args.finetune_speed),
        ("--finetune-posture", args.finetune_posture),
        ("--finetune-energy", args.finetune_energy),
    ] {
        if !(weight >= 0.0 && weight.is_finite()) {
            bail!("{flag}: {weight} is not a weight (use 0 or more)");
        }
    }
    let noises = args.noise.iter().flatten().chain(&args.finetune_noise);
    if let Some(bad) = noises.into_iter().find(|n| !(**n >= 0.0 && n.is_finite())) {
        bail!("--noise / --finetune-noise: {bad} is not a standard deviation (use 0 or more)");
    }
    if args.patience == Some(0) {
        bail!("--patience: 0 would halve the learning rate after every epoch (use 1 or more)");
    }
    if let Some(bad) = args.min_gain.filter(|g| !(0.0..1.0).contains(g)) {
        bail!("--min-gain: {bad} is not a relative gain (use 0 or more, below 1)");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// `daelstm train`'s flags alone.
    #[derive(Parser)]
    struct Train {
        #[command(flatten)]
        args: TrainArgs,
    }

    /// The plan of `train --model MODEL --data h36m:data --out runs/x` plus `extra`.
    fn plan(model: &str, extra: &[&str]) -> Result<TrainPlan> {
        let mut argv = vec![
            "train",
            "--model",
            model,
            "--data",
            "h36m:data",
            "--out",
            "x",
        ];
        argv.extend_from_slice(extra);
        TrainPlan::new(&Train::try_parse_from(argv)?.args)
    }

    /// Each model-only flag, as one command line sets it.
    const SET: [&[&str]; 16] = [
        &["--residual"],
        &["--dae-residual"],
        &["--joint-dropout", "0.1"],
        &["--actions", "walking"],
        &["--action-input"],
        &["--dae-hidden", "64"],
        &["--from-dae", "runs/dae"],
        &["--from-lstm", "runs/lstm"],
        &["--fed-back", "10"],
        &["--finetune-lr", "1e-4"],
        &["--finetune-window", "100"],
        &["--finetune-noise", "0"],
        &["--finetune-speed", "1"],
        &["--finetune-posture", "1"],
        &["--finetune-energy", "1"],
        &["--finetune-relative", "1"],
    ];

    /// Every model-only flag passes for a model that reads it and is refused, by name, for
    /// every other.
    #[test]
    fn a_flag_is_refused_for_a_model_that_would_not_read_it() {
        let train = Train::try_parse_from(["train", "--model", "dae", "--data", "x", "--out", "x"]);
        let flags = model_flags(&train.unwrap().args);
        for (set, (flag, _, readers)) in SET.iter().zip(flags) {
            for kind in ModelKind::ALL {
                let planned = plan(kind.as_str(), set);
                if readers.contains(&kind) {
                    assert!(planned.is_ok(), "{flag} for {kind}: {:?}", planned.err());
                } else {
                    let error = planned.err().expect("refused").to_string();
                    assert!(
                        error.starts_with(flag) && error.contains(kind.as_str()),
                        "{error}"
                    );
                }
            }
        }
    }

    /// The plan keeps each stage's windows, the fine-tuning's own if given, and the command
    /// line's sizes.
    #[test]
    fn a_dae_lstm_plans_both_windows_and_both_widths() {
        let planned = plan("dae-lstm", &["--window", "40", "--hidden", "64"]).unwrap();
        assert_eq!(planned.windows, vec![40, 40]);
        let longer = plan("dae-lstm", &["--window", "40", "--finetune-window", "100"]).unwrap();
        assert_eq!(longer.windows, vec![40, 100]);
        let ModelConfig::DaeLstm(config) = planned.model(54) else {
            panic!("a dae-lstm config")
        };
        assert_eq!((config.lstm.hidden, config.dae.hidden), (64, 1024));
        assert_eq!((config.lstm.features, config.dae.features), (54, 54));
        assert!(plan("dae", &["--window", "40"]).unwrap().windows.is_empty());
    }
}
