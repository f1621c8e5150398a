//! `daelstm demo`: the main job on data that ships in the repository.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

#[derive(Args)]
pub struct DemoArgs {
    /// Where to write the demo's files.
    #[arg(long, default_value = "runs/demo")]
    out: PathBuf,
}

pub fn run(_args: DemoArgs) -> Result<()> {
    anyhow::bail!("not yet")
}
