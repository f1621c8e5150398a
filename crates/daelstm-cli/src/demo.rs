//! `daelstm demo`: the main job, on the CMU clip embedded in the binary (no downloads).
//!
//! Today it runs the part of the pipeline that exists: load a real BVH seed, resample it, take a
//! seed window, predict with the zero-velocity baseline, measure the cm-per-joint error against the
//! true continuation, and write both as BVH. Learned models take the baseline's place as they land.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use daelstm_core::Motion;
use daelstm_core::io::bvh::{parse_bvh, save_bvh};
use daelstm_metrics::baseline::zero_velocity;
use daelstm_metrics::position::cm_per_joint;

/// CMU subject 131, trial 01 ("start walk stop"), 120 fps: see tests/fixtures/README.md.
const SEED_CLIP: &[u8] = include_bytes!("../../../tests/fixtures/cmu/131_01.bvh");
const SEED_NAME: &str = "tests/fixtures/cmu/131_01.bvh";

#[derive(Args)]
pub struct DemoArgs {
    /// Where to write the demo's files.
    #[arg(long, default_value = "runs/demo")]
    out: PathBuf,
    /// Frame rate to resample to (must divide 120).
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Seed frames.
    #[arg(long, default_value_t = 50)]
    seed_frames: usize,
    /// First seed frame, at the resampled rate.
    #[arg(long, default_value_t = 40)]
    start: usize,
}

pub fn run(args: DemoArgs) -> Result<()> {
    let clip = parse_bvh(SEED_CLIP, Path::new(SEED_NAME))?;
    println!(
        "seed clip: {SEED_NAME} (CMU, embedded): {} joints, {} frames at {} fps",
        clip.skeleton.len(),
        clip.num_frames(),
        clip.fps
    );
    let m = clip.resample(args.fps)?;
    let seed_end = args.start + args.seed_frames;
    let horizon = m
        .num_frames()
        .checked_sub(seed_end)
        .filter(|&h| h > 0)
        .with_context(|| {
            format!(
                "--start {} + --seed-frames {} leave no frames to predict in a clip of {}",
                args.start,
                args.seed_frames,
                m.num_frames()
            )
        })?;
    let seed = m.slice(args.start..seed_end)?;
    let truth = m.slice(seed_end..seed_end + horizon)?;
    let predicted = Motion::new(
        m.skeleton.clone(),
        m.fps,
        zero_velocity(seed.frames.view(), horizon),
    )?;
    let error = cm_per_joint(&truth, &predicted)?;
    println!(
        "seed: frames {}..{} at {} fps; predicting {horizon} frames ({:.1} s) with the zero-velocity baseline",
        args.start,
        seed_end,
        m.fps,
        horizon as f64 / m.fps
    );
    println!(
        "\n| horizon | cm per joint, root travel included (skeleton scaled to 1.7 m) |\n|---:|---:|"
    );
    for secs in [0.5, 1.0, 2.0, 4.0] {
        let f = (secs * m.fps).round() as usize;
        if f >= 1 && f <= horizon {
            println!("| {secs} s | {:.2} |", error[f - 1]);
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let pred_path = args.out.join("seed_then_zero_velocity.bvh");
    let truth_path = args.out.join("seed_then_ground_truth.bvh");
    save_bvh(&seed.concat(&predicted)?, &pred_path)?;
    save_bvh(&m.slice(args.start..seed_end + horizon)?, &truth_path)?;
    println!(
        "\nwrote {} and {} (open them in Blender: File > Import > BVH)",
        pred_path.display(),
        truth_path.display()
    );
    Ok(())
}
