//! `daelstm export`: the part of a run folder that prediction needs, compact, for shipping with a
//! game or a tool (daelstm's own demo model is one).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use daelstm_core::run::RunDir;

#[derive(Args)]
pub struct ExportArgs {
    /// The trained run folder.
    #[arg(long)]
    model: PathBuf,
    /// The folder to write (`run.json` and the weights).
    #[arg(long)]
    out: PathBuf,
    /// Keep the weights as f32 (default: f16, half the size).
    #[arg(long)]
    f32: bool,
}

pub fn run(args: ExportArgs) -> Result<()> {
    let state = RunDir::new(&args.model)
        .export(&RunDir::new(&args.out), !args.f32)
        .with_context(|| format!("exporting {}", args.model.display()))?;
    let name = format!("model-{}.bpk", state.epoch);
    let bytes = std::fs::metadata(args.out.join(&name)).map_or(0, |m| m.len());
    println!(
        "wrote {} (run.json, {name}: {:.1} MiB, {}); load it with --model {0}",
        args.out.display(),
        bytes as f64 / (1024.0 * 1024.0),
        if args.f32 { "f32" } else { "f16" },
    );
    Ok(())
}
