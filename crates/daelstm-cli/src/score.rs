//! `daelstm score`: the Euler-angle error of the Martinez et al. protocol.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use daelstm_core::Skeleton;
use daelstm_core::dataset::{DataSpec, DatasetKind, WindowCount};
use daelstm_core::io::write_atomically;
use daelstm_core::predict::predictor::{Model, Precision, Predictor};
use daelstm_metrics::baseline::zero_velocity;
use daelstm_metrics::h36m::Protocol;
use daelstm_metrics::report::{EulerReport, Row};

#[derive(Args)]
pub struct ScoreArgs {
    /// The dataset: `h36m:DIR` (the folder holding S1..S11, or one above `h3.6m/dataset`).
    #[arg(long)]
    data: String,
    /// A trained run folder to score (lstm3lr, erd or dae-lstm); repeat for several.
    #[arg(long)]
    model: Vec<PathBuf>,
    /// A baseline to score.
    #[arg(long, value_enum, default_value_t = Baseline::ZeroVelocity)]
    baseline: Baseline,
    /// Actions to score, comma-separated (default: the paper's four).
    #[arg(long, value_delimiter = ',', default_values_t = ["walking".to_string(), "eating".into(), "smoking".into(), "discussion".into()])]
    actions: Vec<String>,
    /// Test windows per action: 8 (Martinez et al., the paper) or 256 (LTD / HRI).
    #[arg(long, default_value_t = 8)]
    windows: usize,
    /// Also write the report as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Weights of the inference engine: `f32`, or `bf16` (half the bytes read per frame; each
    /// weight rounded to 8 significant bits).
    #[arg(long, default_value_t = Precision::F32)]
    precision: Precision,
}

#[derive(Clone, Copy, ValueEnum)]
enum Baseline {
    /// Repeat the last seed frame.
    ZeroVelocity,
}

pub fn run(args: ScoreArgs) -> Result<()> {
    let spec: DataSpec = args.data.parse()?;
    if spec.kind != DatasetKind::H36m {
        bail!("--data {}: scoring supports h36m:DIR so far", args.data);
    }
    let count = match args.windows {
        8 => WindowCount::Eight,
        256 => WindowCount::TwoFiftySix,
        n => bail!("--windows {n}: the protocols have 8 or 256 windows"),
    };
    let protocol = Protocol::new(spec.index()?, count)?;
    let mut models = Vec::new();
    for path in &args.model {
        let model = Model::load(path)?.with_precision(args.precision);
        let run = model.run();
        if !run.skeleton.same_layout(&Skeleton::h36m()) || run.fps != 25.0 {
            bail!(
                "{}: trained on {} at {} fps, not on Human3.6M at 25 fps",
                path.display(),
                run.data,
                run.fps
            );
        }
        models.push((format!("{} ({})", run.model, path.display()), model));
    }
    let mut rows = Vec::new();
    for action in &args.actions {
        let score = protocol.score(action, |seed, n| Ok(zero_velocity(seed, n)))?;
        rows.push(Row {
            method: match args.baseline {
                Baseline::ZeroVelocity => "zero-velocity".into(),
            },
            score,
        });
        for (name, model) in &models {
            let score = protocol.score(action, |seed, n| {
                Ok(Predictor::new(model, seed)?.rollout(n).remove(0))
            })?;
            rows.push(Row {
                method: name.clone(),
                score,
            });
        }
    }
    let report = EulerReport {
        data: format!(
            "Human3.6M exp-map at {} (25 fps; statistics from S1 S6 S7 S8 S9 S11, {} training files absent)",
            protocol.index.root.display(),
            protocol.missing_train.len()
        ),
        windows: format!(
            "{} per action, numpy RandomState(1234567890), 50 seed + 100 target frames",
            count.count()
        ),
        files_used: protocol.index.clips.len(),
        files_missing: protocol.index.missing.clone(),
        rows,
    };
    print!("{}", report.to_markdown());
    if let Some(path) = args.json {
        write_atomically(&path, report.to_json().as_bytes())?;
        println!("\nwrote {}", path.display());
    }
    Ok(())
}
