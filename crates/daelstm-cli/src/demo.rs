//! `daelstm demo`: the main job, with nothing to download. The DAE-LSTM that ships in
//! `models/cmu131-dae-lstm` (trained by `daelstm demo --train` on the three CMU clips embedded
//! below) predicts 12 s from a 50-frame seed of the clip its training held out; the prediction is
//! scored against the true continuation and the zero-velocity baseline, and written as BVH and
//! pictures.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burn::prelude::Device;
use clap::{Args, Parser};
use daelstm_core::Motion;
use daelstm_core::io::bvh::{parse_bvh, save_bvh};
use daelstm_core::predict::Trained;
use daelstm_core::predict::predictor::{Model, Predictor};
use daelstm_core::train::checkpoint::RunState;
use daelstm_core::train::data::bvh_validation;
use daelstm_metrics::baseline::zero_velocity;
use daelstm_metrics::energy::energy;
use daelstm_metrics::plot::curves::{Chart, Series};
use daelstm_metrics::position::cm_per_joint;

/// CMU subject 131 (cgspeed's 31-joint BVH, 120 fps): two "start walk stop" takes and one "start
/// hop stop"; see tests/fixtures/README.md. Listed in path order, the order training sorts them in.
const CLIPS: [(&str, &[u8]); 3] = [
    (
        "131_01.bvh",
        include_bytes!("../../../tests/fixtures/cmu/131_01.bvh"),
    ),
    (
        "131_02.bvh",
        include_bytes!("../../../tests/fixtures/cmu/131_02.bvh"),
    ),
    (
        "131_03.bvh",
        include_bytes!("../../../tests/fixtures/cmu/131_03.bvh"),
    ),
];

/// The shipped model: `daelstm export` of the run `daelstm demo --train` writes (f16 weights).
const MODEL: &str = "models/cmu131-dae-lstm";
const MODEL_RUN: &[u8] = include_bytes!("../../../models/cmu131-dae-lstm/run.json");
const MODEL_WEIGHTS: &[u8] = include_bytes!("../../../models/cmu131-dae-lstm/model-2.bpk");

/// What `--train` passes to `daelstm train`, after `--data` and `--out`: the small DAE-LSTM
/// (D-AE 3 x 256, LSTM 3 x 256) at 30 fps, 10 pre-training epochs of 60 batches per part.
const RECIPE: &[&str] = &[
    "--model",
    "dae-lstm",
    "--fps",
    "30",
    "--hidden",
    "256",
    "--dae-hidden",
    "256",
    "--epochs",
    "10",
    "--batches-per-epoch",
    "60",
    "--seed",
    "1",
];

/// Seed frames, as in the paper.
const SEED_FRAMES: usize = 50;

#[derive(Args)]
pub struct DemoArgs {
    /// Where to write the demo's files.
    #[arg(long, default_value = "runs/demo")]
    out: PathBuf,
    /// Retrain the small model on the embedded clips first (into OUT/model; a few minutes on two
    /// cores; an interrupted training resumes), and predict with it instead of the shipped one.
    #[arg(long)]
    train: bool,
    /// Seconds to predict.
    #[arg(long, default_value_t = 12.0)]
    seconds: f64,
    /// First seed frame, at the model's frame rate (the default starts mid-stride).
    #[arg(long, default_value_t = 40)]
    start: usize,
}

/// `daelstm train`'s arguments, parsed from the recipe.
#[derive(Parser)]
struct Train {
    #[command(flatten)]
    args: crate::train::TrainArgs,
}

pub fn run(args: DemoArgs) -> Result<()> {
    let data = args.out.join("data");
    std::fs::create_dir_all(&data).with_context(|| format!("creating {}", data.display()))?;
    for (name, bytes) in CLIPS {
        daelstm_core::io::write_atomically(&data.join(name), bytes)?;
    }
    let (model, model_name) = if args.train {
        let run = args.out.join("model");
        let mut argv = vec!["train".to_string(), "--data".into()];
        argv.push(format!("bvh:{}", data.display()));
        argv.extend(["--out".to_string(), run.display().to_string()]);
        argv.extend(RECIPE.iter().map(|s| s.to_string()));
        if run.join("run.json").exists() {
            argv.push("--resume".into());
        }
        println!("training: daelstm {}", argv.join(" "));
        crate::train::run(Train::try_parse_from(&argv)?.args)?;
        let name = run.display().to_string();
        (
            Model::load(&run).with_context(|| format!("loading {name}"))?,
            name,
        )
    } else {
        let state = RunState::from_json(MODEL_RUN, Path::new(MODEL))?;
        let trained = Trained::from_parts(state, MODEL_WEIGHTS.to_vec(), MODEL, &Device::flex())?;
        (Model::from_trained(&trained), format!("{MODEL} (shipped)"))
    };
    let run = model.run();
    let held_out = bvh_validation(CLIPS.len(), run.train.seed);
    let (clip_name, clip_bytes) = CLIPS[held_out[0]];
    println!(
        "model: {model_name}: {}, trained on {}, {} epochs",
        run.model, run.data_description, run.epoch
    );
    let clip = parse_bvh(clip_bytes, &data.join(clip_name))?.resample(model.fps())?;
    let fps = clip.fps;
    let frames = (args.seconds * fps).round() as usize;
    let seed_end = args.start + SEED_FRAMES;
    if frames == 0 || seed_end >= clip.num_frames() {
        bail!(
            "--start {} and --seconds {} leave nothing to predict: {clip_name} has {} frames at \
             {fps} fps, the seed takes {SEED_FRAMES}",
            args.start,
            args.seconds,
            clip.num_frames()
        );
    }
    let seed = clip.slice(args.start..seed_end)?;
    let truth = clip.slice(seed_end..clip.num_frames().min(seed_end + frames))?;
    println!(
        "seed: {clip_name} (CMU, held out of training), frames {}..{seed_end} at {fps} fps; \
         predicting {frames} frames ({:.1} s); the take goes on for {:.1} s after the seed",
        args.start,
        frames as f64 / fps,
        truth.num_frames() as f64 / fps
    );
    let mut predictor = Predictor::new(&model, seed.frames.view())?;
    let predicted = Motion::new(
        clip.skeleton.clone(),
        fps,
        predictor.rollout(frames).remove(0),
    )?;
    let frozen = Motion::new(
        clip.skeleton.clone(),
        fps,
        zero_velocity(seed.frames.view(), frames),
    )?;
    let scored = [("DAE-LSTM", &predicted), ("zero-velocity", &frozen)];
    report(&args.out, &truth, &scored)?;

    let bvh = [
        ("prediction.bvh", &predicted),
        ("zero_velocity.bvh", &frozen),
        ("ground_truth.bvh", &truth),
    ];
    println!();
    for (name, motion) in bvh {
        let path = args.out.join(name);
        save_bvh(&seed.concat(motion)?, &path)?;
        println!(
            "wrote {} (seed, then {} frames)",
            path.display(),
            motion.num_frames()
        );
    }
    let pictures = args.out.join("pictures");
    crate::render::prediction_plots(
        &pictures,
        &format!("{clip_name}: 12 s after a 2 s seed"),
        Some(&truth),
        &[
            ("DAE-LSTM".into(), predicted.clone()),
            ("zero-velocity".into(), frozen.clone()),
        ],
    )?;
    println!(
        "open {} in a browser to watch them side by side; import the BVH files in Blender \
         (File > Import > BVH)",
        pictures.join("viewer.html").display()
    );
    Ok(())
}

/// Prints and plots the error (cm per joint at 1.7 m) and the energy ratio per second, over the
/// part of the horizon the take still covers.
fn report(out: &Path, truth: &Motion, scored: &[(&str, &Motion)]) -> Result<()> {
    let n = truth.num_frames();
    let fps = truth.fps;
    let horizons: Vec<f64> = [0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        .into_iter()
        .filter(|s| (s * fps).round() as usize <= n)
        .collect();
    let mut header = String::from("| model |");
    let mut rule = String::from("|---|");
    for s in &horizons {
        header += &format!(" {s} s |");
        rule += "---:|";
    }
    println!("\ncm per joint (skeleton scaled to 1.7 m, root travel included)\n\n{header}\n{rule}");
    let mut error_series = Vec::new();
    let mut energy_rows = Vec::new();
    for (name, motion) in scored {
        let head = motion.slice(0..n)?;
        let error = cm_per_joint(truth, &head)?;
        let mut row = format!("| {name} |");
        for s in &horizons {
            row += &format!(" {:.1} |", error[(s * fps).round() as usize - 1]);
        }
        println!("{row}");
        error_series.push(Series::new(
            *name,
            error
                .iter()
                .enumerate()
                .map(|(t, e)| ((t + 1) as f64 / fps, *e))
                .collect(),
        ));
        let bins = energy(
            &truth.skeleton,
            truth.frames.view(),
            head.frames.view(),
            fps,
        )?;
        energy_rows.push((*name, bins));
    }
    println!(
        "\nenergy ratio per second (mean joint speed of the prediction / the truth's; a frozen \
         pose gives 0)\n"
    );
    let seconds = energy_rows[0].1.len();
    println!(
        "| model |{}\n|---|{}",
        (0..seconds)
            .map(|s| format!(" {}-{} s |", s, s + 1))
            .collect::<String>(),
        "---:|".repeat(seconds)
    );
    let mut energy_series = Vec::new();
    for (name, bins) in &energy_rows {
        let cells: String = bins
            .iter()
            .map(|b| b.ratio.map_or(" - |".into(), |r| format!(" {r:.2} |")))
            .collect();
        println!("| {name} |{cells}");
        energy_series.push(Series::new(
            *name,
            bins.iter()
                .filter_map(|b| Some((b.second as f64 + 0.5, b.ratio?)))
                .collect(),
        ));
    }
    let pictures = out.join("pictures");
    std::fs::create_dir_all(&pictures)
        .with_context(|| format!("creating {}", pictures.display()))?;
    let error_png = pictures.join("error.png");
    Chart::new(
        "error against horizon",
        "horizon (s)",
        "cm per joint (1.7 m skeleton)",
    )
    .draw(&error_series, &error_png)?;
    let energy_png = pictures.join("energy.png");
    Chart::new(
        "energy ratio per second (collapse detector)",
        "horizon (s)",
        "prediction / truth mean joint speed",
    )
    .draw(&energy_series, &energy_png)?;
    println!();
    for path in [error_png, energy_png] {
        println!("wrote {}", path.display());
    }
    Ok(())
}
