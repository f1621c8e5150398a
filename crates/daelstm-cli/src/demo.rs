//! `daelstm demo`: the main job, with nothing to download. The DAE-LSTM that ships in
//! `models/cmu-walk-dae-lstm` (trained by `daelstm demo --train` on CMU's walks in the shared
//! locomotion archive) predicts 12 s from a 50-frame seed of a walk its training held out. The
//! prediction is scored against the true continuation and the zero-velocity baseline, checked
//! for what a viewer would see (does it keep walking, upright, without sliding feet?), and
//! written as BVH and pictures.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burn::prelude::Device;
use clap::{Args, Parser};
use daelstm_core::Motion;
use daelstm_core::io::bvh::{load_bvh, parse_bvh, save_bvh};
use daelstm_core::predict::Trained;
use daelstm_core::predict::predictor::{Model, Predictor};
use daelstm_core::run::{RANGE_FILE, RunState};
use daelstm_metrics::baseline::zero_velocity;
use daelstm_metrics::energy::energy;
use daelstm_metrics::locomotion::{self, Verdict};
use daelstm_metrics::plausibility::MotionRange;
use daelstm_metrics::plot::curves::{Chart, Series};
use daelstm_metrics::position::cm_per_joint;

/// The walk the demo seeds from: a CMU take that the shipped model's training held out (120 fps;
/// see tests/fixtures/README.md).
const SEED_CLIP: (&str, &[u8]) = (
    "35_33.bvh",
    include_bytes!("../../../tests/fixtures/cmu-walk/35_33.bvh"),
);

/// The shipped model: `daelstm export` of the run `daelstm demo --train` writes (f16 weights).
const MODEL: &str = "models/cmu-walk-dae-lstm";
const MODEL_RUN: &[u8] = include_bytes!("../../../models/cmu-walk-dae-lstm/run.json");
const MODEL_WEIGHTS: &[u8] = include_bytes!("../../../models/cmu-walk-dae-lstm/model-12.bpk");
const MODEL_RANGE: &[u8] = include_bytes!("../../../models/cmu-walk-dae-lstm/range.json");

/// Seed frames, as in the paper.
pub const SEED_FRAMES: usize = 50;

#[derive(Args)]
pub struct DemoArgs {
    /// Where to write the demo's files.
    #[arg(long, default_value = "runs/demo")]
    out: PathBuf,
    /// Retrain the model on the CMU walks first (into OUT/model; minutes on two cores; an
    /// interrupted training resumes), and predict with it instead of the shipped one.
    #[arg(long)]
    train: bool,
    /// Predict with this run folder, a walk model of any skeleton, instead of the shipped one.
    #[arg(long, conflicts_with = "train")]
    model: Option<PathBuf>,
    /// Seed from this BVH walk of the model's skeleton instead of the embedded one (35_33).
    #[arg(long)]
    seed: Option<PathBuf>,
    /// Seconds to predict.
    #[arg(long, default_value_t = 12.0)]
    seconds: f64,
    /// First seed frame, at the model's frame rate.
    #[arg(long, default_value_t = 0)]
    start: usize,
}

/// `daelstm train`'s arguments, parsed from the recipe; `--data` and `--out` override its own.
#[derive(Parser)]
#[command(args_override_self = true)]
struct Train {
    #[command(flatten)]
    args: crate::train::TrainArgs,
}

pub fn run(args: DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let (model, model_name, range) = if args.train {
        // Where scripts/fetch-data.sh unpacks the archives, as the tests find them.
        let data = std::env::var_os("DAELSTM_DATA")
            .map_or_else(|| PathBuf::from("data"), PathBuf::from)
            .join("locomotion/cmu");
        if !data.is_dir() {
            bail!(
                "--train needs CMU's walks in {}: run scripts/fetch-data.sh (it unpacks \
                 ../shared/data/locomotion-bvh.tar.gz), or set DAELSTM_DATA to the folder it \
                 unpacked into",
                data.display()
            );
        }
        let run = args.out.join("model");
        let mut argv = vec!["daelstm".to_string(), "train".into()];
        // The shipped model's recipe, which is also any BVH folder's default.
        argv.extend(crate::recipe::flags(
            crate::recipe::BVH_DEFAULT,
            "recipes/cmu-walk-dae-lstm.toml",
        )?);
        argv.extend(["--data".into(), format!("bvh:{}", data.display())]);
        argv.extend(["--out".to_string(), run.display().to_string()]);
        if run.join("run.json").exists() {
            argv.push("--resume".into());
        }
        println!("training: {}", argv.join(" "));
        crate::train::run(Train::try_parse_from(&argv[1..])?.args, argv)?;
        load_run(&run)?
    } else if let Some(run) = &args.model {
        load_run(run)?
    } else {
        let state = RunState::from_json(MODEL_RUN, Path::new(MODEL))?;
        let trained = Trained::from_parts(state, MODEL_WEIGHTS.to_vec(), MODEL, &Device::flex())?;
        let range: MotionRange = serde_json::from_slice(MODEL_RANGE)
            .with_context(|| format!("reading {MODEL}/{RANGE_FILE}"))?;
        let model = Model::from_trained(&trained);
        (model, format!("{MODEL} (shipped)"), range)
    };
    let run = model.run();
    println!(
        "model: {model_name}: {}, trained on {}, {} epochs",
        run.model, run.data_description, run.epoch
    );
    let (clip_name, clip) = match &args.seed {
        Some(path) => (
            path.file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
            load_bvh(path)?,
        ),
        None => (
            SEED_CLIP.0.to_string(),
            parse_bvh(SEED_CLIP.1, Path::new(SEED_CLIP.0))?,
        ),
    };
    let clip = clip.resample(model.fps())?;
    if let Some(difference) = model.skeleton().layout_difference(&clip.skeleton) {
        bail!(
            "{model_name} was trained on another skeleton than {clip_name}'s ({difference}): seed \
             it with a walk of the skeleton it learnt"
        );
    }
    let fps = clip.fps;
    let frames = (args.seconds * fps).round() as usize;
    let seed_end = args.start + SEED_FRAMES;
    if frames < 2 || seed_end > clip.num_frames() {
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
        "seed: {clip_name}{}, frames {}..{seed_end} at {fps} fps; \
         predicting {frames} frames ({:.1} s); the take goes on for {:.1} s after the seed",
        if args.seed.is_none() {
            " (CMU, held out of the shipped model's training)"
        } else {
            ""
        },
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
    if truth.num_frames() > 0 {
        report(&args.out, &truth, &scored)?;
    }
    checks(&args.out, &range, &clip, &seed, &scored)?;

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
        &format!(
            "{clip_name}: {:.0} s after a {:.1} s seed",
            args.seconds,
            SEED_FRAMES as f64 / fps
        ),
        Some(&clip.slice(seed_end..clip.num_frames())?).filter(|t| t.num_frames() > 0),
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

/// A run folder's model and the range of its training motion.
pub fn load_run(run: &Path) -> Result<(Model, String, MotionRange)> {
    let name = run.display().to_string();
    let model = Model::load(run).with_context(|| format!("loading {name}"))?;
    let path = run.join(RANGE_FILE);
    let text = std::fs::read(&path).with_context(|| {
        format!(
            "reading {}: runs trained before the long-term checks lack it; retrain",
            path.display()
        )
    })?;
    let range =
        serde_json::from_slice(&text).with_context(|| format!("reading {}", path.display()))?;
    Ok((model, name, range))
}

/// Prints the long-term checks of each motion and writes them to `checks.json`.
fn checks(
    out: &Path,
    range: &MotionRange,
    clip: &Motion,
    seed: &Motion,
    scored: &[(&str, &Motion)],
) -> Result<()> {
    // On the seed subject's own bones, as the files are written: the range's bounds are angles
    // and heights, which hold across the training subjects.
    let skeleton = &clip.skeleton;
    let verdicts: Vec<(&str, Vec<Verdict>)> = scored
        .iter()
        .map(|(name, m)| {
            let v = locomotion::judge(
                range,
                skeleton,
                seed.frames.view(),
                m.frames.view(),
                clip.frames.view(),
                m.fps,
            )?;
            Ok((*name, v))
        })
        .collect::<Result<_>>()?;
    let columns: Vec<(&str, &[Verdict])> =
        verdicts.iter().map(|(n, v)| (*n, v.as_slice())).collect();
    println!(
        "\nlong-term checks against the training walks and the seed (target pass / FAIL)\n\n{}",
        locomotion::to_markdown(&columns)
    );
    let path = out.join("checks.json");
    let json: serde_json::Map<String, serde_json::Value> = verdicts
        .iter()
        .map(|(n, v)| Ok((n.to_string(), serde_json::to_value(v)?)))
        .collect::<Result<_>>()?;
    daelstm_core::io::write_atomically(&path, serde_json::to_string_pretty(&json)?.as_bytes())?;
    println!("wrote {}", path.display());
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
