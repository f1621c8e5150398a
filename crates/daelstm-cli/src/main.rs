//! `daelstm`: learn human motion models from motion capture and predict long motion from a seed.
//!
//! A thin layer over daelstm-core and daelstm-metrics: it parses arguments, calls the libraries and
//! prints. Errors are printed with their causes and give a non-zero exit status.

mod data;
mod demo;
mod drive;
mod export;
mod locomotion;
mod predict;
mod recipe;
mod render;
mod replay;
mod score;
mod train;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "daelstm", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect and convert motion files and datasets.
    #[command(subcommand)]
    Data(data::DataCommand),
    /// Score trained models and baselines on test windows of Human3.6M, CMU or a BVH folder.
    Score(score::ScoreArgs),
    /// Train a model into a run folder; `--resume` continues an interrupted run there.
    #[command(args_override_self = true)]
    Train(Box<train::TrainArgs>),
    /// Predict the motion that follows a seed, with one or more trained models.
    Predict(predict::PredictArgs),
    /// Draw pictures: pose strips, GIFs, an HTML viewer, loss, dropout and error curves, graphs.
    #[command(subcommand)]
    Render(render::RenderCommand),
    /// Write a trained run's weights (f16 by default) and config to a folder that only predicts.
    Export(export::ExportArgs),
    /// The main job, with nothing to download: predict 12 s from a real CMU seed with the shipped
    /// DAE-LSTM, score it against the truth and the zero-velocity baseline, write BVH and pictures.
    Demo(demo::DemoArgs),
    /// Steer a character of a steerable model by a script of timed headings and speeds.
    Drive(drive::DriveArgs),
}

fn main() -> std::process::ExitCode {
    // Rust ignores SIGPIPE, so printing into a closed pipe would panic; end quietly instead.
    #[cfg(unix)]
    // SAFETY: restoring a signal's default disposition, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let result = recipe::expand(std::env::args_os().collect()).and_then(|argv| {
        let cli = Cli::parse_from(&argv);
        let argv = argv
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        dispatch(cli.command, argv)
    });
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            std::process::ExitCode::FAILURE
        }
    }
}

/// Runs `command`; `argv` is the command line with any recipe spelled out, as runs record it.
fn dispatch(command: Command, argv: Vec<String>) -> anyhow::Result<()> {
    match command {
        Command::Data(cmd) => data::run(cmd),
        Command::Score(args) => score::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Drive(args) => drive::run(args),
        Command::Export(args) => export::run(args),
        Command::Train(args) => train::run(*args, argv),
        Command::Predict(args) => predict::run(args),
        Command::Render(cmd) => render::run(cmd),
    }
}
