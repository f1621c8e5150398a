//! The DAE-LSTM recipe (sections 3.3 and 4.2): pre-train the D-AE and the LSTM-3LR separately,
//! then fine-tune them end to end with both losses at a lower learning rate while the joint dropout
//! anneals to zero. The pre-training runs live in `pretrain-dae/` and `pretrain-lstm/` inside the
//! run folder, which itself holds the fine-tuned model; each stage resumes on its own.

use std::path::PathBuf;

use burn::prelude::*;

use crate::dataset::numpy_random::RandomState;
use crate::error::Result;
use crate::model::dae::DaeConfig;
use crate::model::dae_lstm::{DaeLstm, DaeLstmConfig};
use crate::model::joint_dropout::JointGroups;
use crate::model::lstm::Lstm3Config;
use crate::run::{ModelKind, RunDir};
use crate::train::bptt;
use crate::train::dae::train_dae;
use crate::train::finetune::Objective;
use crate::train::fit::{BatchStep, ModelId, Settings, load_trained, tensor2};
use crate::train::sequence::{train_sequence, train_windows};
use crate::train::{Progress, TrainConfig, TrainJob};

/// The three stages' recipes, and where pre-trained parts come from.
#[derive(Clone, Debug)]
pub struct DaeLstmRecipe {
    /// D-AE pre-training.
    pub dae: TrainConfig,
    /// LSTM-3LR pre-training.
    pub lstm: TrainConfig,
    /// End-to-end fine-tuning: its dropout curriculum should end at zero.
    pub finetune: TrainConfig,
    /// Use this finished D-AE run instead of pre-training one.
    pub from_dae: Option<PathBuf>,
    /// Use this finished LSTM-3LR run instead of pre-training one.
    pub from_lstm: Option<PathBuf>,
}

impl DaeLstmRecipe {
    /// The paper's recipe: D-AE and LSTM as in their own recipes, then 2 epochs of fine-tuning at
    /// 1e-4 ("typically starts to converge after two epochs"), joint dropout 0.1 then 0 and no
    /// dropout between layers ("removing the dropouts during this fine-tuning ... improves").
    pub fn paper() -> Self {
        let lstm = TrainConfig::sequence_paper();
        let finetune = TrainConfig {
            epochs: 2,
            learning_rate: 1e-4,
            noise: lstm.noise.last().copied().into_iter().collect(),
            dropout: vec![0.1, 0.0],
            layer_dropout: 0.0,
            ..lstm.clone()
        };
        DaeLstmRecipe {
            dae: TrainConfig::dae_paper(),
            lstm,
            finetune,
            from_dae: None,
            from_lstm: None,
        }
    }
}

/// Runs (or resumes) the whole recipe into `job.run`; `job.train` is ignored for the recipe's own.
pub fn train_dae_lstm(
    job: &TrainJob,
    recipe: &DaeLstmRecipe,
    config: &DaeLstmConfig,
    progress: &mut dyn Progress,
) -> Result<DaeLstm> {
    let device = job.device;
    // Checked before the pre-training stages, which take long.
    let fed_back = recipe.finetune.fed_back;
    if recipe.finetune.speed != 0.0 && fed_back == 0 {
        return Err(crate::Error::invalid(
            "--finetune-speed",
            "weighs the speed of fed-back frames: add --fed-back",
        ));
    }
    if recipe.finetune.posture != 0.0 && fed_back == 0 {
        return Err(crate::Error::invalid(
            "--finetune-posture",
            "weighs the poses of fed-back frames: add --fed-back",
        ));
    }
    if recipe.finetune.energy != 0.0 && fed_back == 0 {
        return Err(crate::Error::invalid(
            "--finetune-energy",
            "weighs the motion of fed-back frames: add --fed-back",
        ));
    }
    if recipe.finetune.relative != 0.0 && fed_back == 0 {
        return Err(crate::Error::invalid(
            "--finetune-relative",
            "weighs a rollout's frames against zero-velocity's: add --fed-back",
        ));
    }
    if !recipe.finetune.relative_unit.is_frame() && recipe.finetune.relative == 0.0 {
        return Err(crate::Error::invalid(
            "--finetune-relative-unit",
            "chooses what each weight of --finetune-relative covers: add --finetune-relative",
        ));
    }
    if fed_back + 2 > recipe.finetune.window {
        return Err(crate::Error::invalid(
            "--fed-back",
            format!(
                "{fed_back} fed-back frames leave no seed in windows of {} frames",
                recipe.finetune.window
            ),
        ));
    }
    let stage = |dir: &str| RunDir::new(job.run.path.join(dir));
    // A part taken from another run brings its own config, which then replaces the given one.
    let (dae, dae_config) = match &recipe.from_dae {
        Some(path) => {
            let run = RunDir::new(path);
            let dae_config: DaeConfig = stage_config(&run)?;
            (
                load_trained(&run, ModelKind::Dae, job.data, dae_config.init(device))?,
                dae_config,
            )
        }
        None => {
            progress.stage("1/3 pre-training the D-AE (pretrain-dae/)");
            let run = stage("pretrain-dae");
            let stage_job = TrainJob {
                run: &run,
                train: &recipe.dae,
                ..*job
            };
            (
                train_dae(&stage_job, &config.dae, progress)?,
                config.dae.clone(),
            )
        }
    };
    let (lstm, lstm_config) = match &recipe.from_lstm {
        Some(path) => {
            let run = RunDir::new(path);
            let lstm_config: Lstm3Config = stage_config(&run)?;
            (
                load_trained(&run, ModelKind::Lstm3lr, job.data, lstm_config.init(device))?,
                lstm_config,
            )
        }
        None => {
            progress.stage("2/3 pre-training the LSTM-3LR (pretrain-lstm/)");
            let run = stage("pretrain-lstm");
            let stage_job = TrainJob {
                run: &run,
                train: &recipe.lstm,
                ..*job
            };
            device.seed(recipe.lstm.seed as u64);
            let id = ModelId {
                kind: ModelKind::Lstm3lr,
                config: serde_json::to_value(&config.lstm).expect("configs serialise"),
            };
            let lstm = train_sequence(&stage_job, id, config.lstm.init(device), progress)?;
            (lstm, config.lstm.clone())
        }
    };
    let config = DaeLstmConfig::new(lstm_config, dae_config);

    let groups = JointGroups::new(&job.data.skeleton, &job.data.normalizer);
    let dim = job.data.normalizer.feature_dim();
    let finetune = TrainJob {
        train: &recipe.finetune,
        ..*job
    };
    let given = job.data.control_features();
    let pose = job.data.posture_features();
    let loss = |model: &DaeLstm, clean: Tensor<3>, rng: &mut RandomState, s: Settings| {
        let [batch, time, _] = clean.dims();
        let mask = tensor2(groups.mask(batch * time, s.dropout, rng), dim, device);
        let objective = Objective {
            input_noise: s.noise,
            fed_back,
            speed: recipe.finetune.speed,
            posture: recipe.finetune.posture,
            energy: recipe.finetune.energy,
            relative: recipe.finetune.relative,
            relative_unit: recipe.finetune.relative_unit,
            given: given.clone(),
            pose: pose.clone(),
        };
        if bptt::is_worthwhile(device) && model.hand_written_backward(time, fed_back) {
            model.loss_and_grads(clean, objective, mask).into()
        } else {
            BatchStep::from(model.loss(clean, objective, mask))
        }
    };
    // Validated as trained: with fed-back frames the validation loss includes rollout error.
    let predict = |m: &DaeLstm, x: Tensor<3>| m.forward_fed_back(x, fed_back, &given);
    let id = ModelId {
        kind: ModelKind::DaeLstm,
        config: serde_json::to_value(&config).expect("configs serialise"),
    };
    progress.stage("3/3 fine-tuning end to end");
    train_windows(
        &finetune,
        id,
        DaeLstm::new(lstm, dae),
        loss,
        &predict,
        progress,
    )
}

/// The model config saved in a run folder.
fn stage_config<C: serde::de::DeserializeOwned>(run: &RunDir) -> Result<C> {
    let state = run.state()?.ok_or_else(|| {
        crate::Error::invalid(run.path.display().to_string(), "holds no run (no run.json)")
    })?;
    serde_json::from_value(state.model_config).map_err(|e| {
        crate::Error::invalid(
            run.path.join("run.json").display().to_string(),
            format!("model_config: {e}"),
        )
    })
}
