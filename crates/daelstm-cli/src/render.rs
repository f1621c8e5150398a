//! `daelstm render`: pictures of motion files and run folders (see `daelstm_metrics::plot`), and
//! the pictures `daelstm predict --plots DIR` writes beside its outputs.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burn::prelude::Device;
use clap::{Args, Subcommand};
use daelstm_core::Motion;
use daelstm_core::dataset::DataSpec;
use daelstm_core::dataset::numpy_random::RandomState;
use daelstm_core::model::dae::DaeConfig;
use daelstm_core::model::joint_dropout::JointGroups;
use daelstm_core::run::{ModelKind, RunDir};
use daelstm_core::train::data::TrainData;
use daelstm_core::train::fit::{load_trained, tensor2};
use daelstm_metrics::dependency::{MIN_FRAMES, MainJoints, dependency_f1};
use daelstm_metrics::mpjpe::mpjpe;
use daelstm_metrics::plot::animation::{AnimationOptions, animation};
use daelstm_metrics::plot::strip::{StripOptions, pose_strip};
use daelstm_metrics::plot::viewer::viewer;
use daelstm_metrics::plot::{Chart, GraphPanel, Sequence, Series, dependency_graphs};
use ndarray::s;

use crate::data::{TextFormat, load};

#[derive(Subcommand)]
pub enum RenderCommand {
    /// Pose strip (the paper's Fig. 3 / 7): a row per motion file, the first one the ground
    /// truth, a stick figure every second (or `--every` frames) over 12 s. PNG or SVG.
    Strip(StripArgs),
    /// Animated GIF of the motion files side by side.
    Gif(GifArgs),
    /// One self-contained HTML file that plays the motion files side by side in 3D.
    Html(HtmlArgs),
    /// Training and validation loss per epoch of one or more run folders. PNG or SVG.
    Losses(LossArgs),
    /// D-AE reconstruction error against the joint-dropout rate (the paper's Fig. 2) of one or
    /// more D-AE runs, on their validation poses. PNG or SVG.
    Dropout(DropoutArgs),
    /// Dependency graphs of the five main joints (the paper's Fig. 4): the first motion file's
    /// and each other's, with the F1 against the first. PNG or SVG.
    Graphs(GraphArgs),
    /// Position error (MPJPE, root-relative) against the horizon of each motion file after the
    /// first, measured against the first. PNG or SVG.
    Errors(ErrorArgs),
}

/// The motion files a picture shows.
#[derive(Args)]
pub struct Motions {
    /// A motion file (`.bvh`, or exp-map `.txt` as `daelstm predict` writes); repeat for rows or
    /// panels. The first is the ground truth where a picture compares.
    #[arg(long = "bvh", alias = "motion", required = true)]
    files: Vec<PathBuf>,
    /// Labels of the files, in order (default: each file's name without its extension).
    #[arg(long = "name")]
    names: Vec<String>,
    /// Layout of `.txt` files.
    #[arg(long, value_enum, default_value_t = TextFormat::H36m)]
    format: TextFormat,
    /// Frame rate of `.txt` files. Exp-map text holds no rate: the format's own (Human3.6M 50,
    /// CMU 120) is assumed, but `daelstm predict` writes at the model's (Human3.6M: 25).
    #[arg(long)]
    fps: Option<f64>,
    /// Picture title (default: the first file's name).
    #[arg(long)]
    title: Option<String>,
}

impl Motions {
    fn load(&self) -> Result<Vec<(String, Motion)>> {
        if self.names.len() > self.files.len() {
            bail!(
                "{} --name labels for {} files",
                self.names.len(),
                self.files.len()
            );
        }
        self.files
            .iter()
            .enumerate()
            .map(|(i, path)| {
                let mut motion = load(path, self.format)?;
                let is_text = path
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("txt"));
                if let (Some(fps), true) = (self.fps, is_text) {
                    motion.fps = fps;
                }
                let name = self.names.get(i).cloned().unwrap_or_else(|| stem(path));
                Ok((name, motion))
            })
            .collect()
    }

    fn title(&self) -> String {
        self.title.clone().unwrap_or_else(|| stem(&self.files[0]))
    }
}

fn stem(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into(),
    )
}

fn sequences(motions: &[(String, Motion)]) -> Vec<Sequence<'_>> {
    motions
        .iter()
        .map(|(name, motion)| Sequence { name, motion })
        .collect()
}

#[derive(Args)]
pub struct StripArgs {
    #[command(flatten)]
    motions: Motions,
    /// Output picture, `.png` or `.svg`.
    #[arg(long)]
    out: PathBuf,
    /// Seconds shown (the paper: 12).
    #[arg(long, default_value_t = 12.0)]
    seconds: f64,
    /// Frames between figures (default: one figure per second).
    #[arg(long)]
    every: Option<usize>,
    /// Height of a row in pixels.
    #[arg(long, default_value_t = 150)]
    row_height: u32,
}

#[derive(Args)]
pub struct GifArgs {
    #[command(flatten)]
    motions: Motions,
    /// Output `.gif`.
    #[arg(long)]
    out: PathBuf,
    /// Seconds shown.
    #[arg(long, default_value_t = 12.0)]
    seconds: f64,
    /// GIF frames per second.
    #[arg(long, default_value_t = 12.5)]
    gif_fps: f64,
    /// Side of each panel in pixels.
    #[arg(long, default_value_t = 240)]
    panel: u32,
}

#[derive(Args)]
pub struct HtmlArgs {
    #[command(flatten)]
    motions: Motions,
    /// Output `.html`.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
pub struct LossArgs {
    /// A run folder (its `log.jsonl`); repeat to compare runs.
    #[arg(long, required = true)]
    run: Vec<PathBuf>,
    /// Output picture, `.png` or `.svg`.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
pub struct DropoutArgs {
    /// A D-AE run folder; repeat to compare training schemes.
    #[arg(long, required = true)]
    run: Vec<PathBuf>,
    /// The data whose validation poses are corrupted (default: each run's own, from `run.json`).
    #[arg(long)]
    data: Option<String>,
    /// Output picture, `.png` or `.svg`.
    #[arg(long)]
    out: PathBuf,
    /// At most this many validation poses, evenly spaced (all of them: slower, same curve).
    #[arg(long, default_value_t = 2000)]
    poses: usize,
    /// Highest dropout rate; the curve has points every 0.05 from 0.
    #[arg(long, default_value_t = 0.5)]
    max_rate: f64,
}

#[derive(Args)]
pub struct GraphArgs {
    #[command(flatten)]
    motions: Motions,
    /// Output picture, `.png` or `.svg`.
    #[arg(long)]
    out: PathBuf,
    /// Horizon in seconds the graphs are fitted on (the paper: 2, 4, 8, 12); cut to the shortest
    /// file.
    #[arg(long, default_value_t = 4.0)]
    seconds: f64,
}

#[derive(Args)]
pub struct ErrorArgs {
    #[command(flatten)]
    motions: Motions,
    /// Output picture, `.png` or `.svg`.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(cmd: RenderCommand) -> Result<()> {
    match cmd {
        RenderCommand::Strip(a) => {
            let motions = a.motions.load()?;
            let options = StripOptions {
                seconds: a.seconds,
                every_frames: a.every,
                row_height: a.row_height,
            };
            pose_strip(&a.motions.title(), &sequences(&motions), &options, &a.out)?;
            wrote(&a.out)
        }
        RenderCommand::Gif(a) => {
            let motions = a.motions.load()?;
            let options = AnimationOptions {
                fps: a.gif_fps,
                seconds: a.seconds,
                panel: a.panel,
            };
            animation(&sequences(&motions), &options, &a.out)?;
            wrote(&a.out)
        }
        RenderCommand::Html(a) => {
            let motions = a.motions.load()?;
            viewer(&a.motions.title(), &sequences(&motions), &a.out)?;
            wrote(&a.out)
        }
        RenderCommand::Losses(a) => losses(&a),
        RenderCommand::Dropout(a) => dropout(&a),
        RenderCommand::Graphs(a) => graphs(&a),
        RenderCommand::Errors(a) => errors(&a),
    }
}

fn wrote(path: &Path) -> Result<()> {
    println!("wrote {}", path.display());
    Ok(())
}

/// The run folder's name, for legends.
pub fn run_name(run: &Path) -> String {
    run.file_name()
        .map_or_else(|| run.display().to_string(), |n| n.to_string_lossy().into())
}

fn losses(args: &LossArgs) -> Result<()> {
    let mut series = Vec::new();
    for run in &args.run {
        let path = run.join("log.jsonl");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let (mut train, mut valid) = (Vec::new(), Vec::new());
        for (i, line) in text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
        {
            let v: serde_json::Value = serde_json::from_str(line)
                .with_context(|| format!("{}:{}: not a JSON line", path.display(), i + 1))?;
            let epoch = v["epoch"].as_f64().unwrap_or((i + 1) as f64);
            // A missing loss is JSON null: NaN, which the chart leaves out.
            let loss = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
            train.push((epoch, loss("train_loss")));
            valid.push((epoch, loss("valid_loss")));
        }
        if train.is_empty() {
            bail!("{}: no epoch logged yet", path.display());
        }
        let name = run_name(run);
        series.push(Series::new(format!("{name} train"), train));
        series.push(Series::new(format!("{name} validation"), valid));
    }
    let title = format!(
        "loss per epoch: {}",
        args.run
            .iter()
            .map(|r| run_name(r))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Chart::new(&title, "epoch", "loss").draw(&series, &args.out)?;
    wrote(&args.out)
}

/// Fixed masks: every run is measured on the same corruption of the same poses.
const MASK_SEED: u32 = 2017;

fn dropout(args: &DropoutArgs) -> Result<()> {
    if !(0.0..=1.0).contains(&args.max_rate) || args.poses == 0 {
        bail!("--max-rate must lie in 0..1 and --poses be at least 1");
    }
    let steps = (args.max_rate / 0.05).round() as usize;
    let rates: Vec<f64> = (0..=steps).map(|k| k as f64 * 0.05).collect();
    let device = Device::flex();
    let mut series = Vec::new();
    let mut dropped_only: Option<Series> = None;
    for run in &args.run {
        let dir = RunDir::new(run);
        let state = dir
            .state()?
            .with_context(|| format!("{}: holds no run (no run.json)", run.display()))?;
        if state.model != ModelKind::Dae {
            bail!(
                "{}: a `{}` run; Fig. 2 is of D-AE runs (train --model dae)",
                run.display(),
                state.model
            );
        }
        let spec: DataSpec = args.data.as_deref().unwrap_or(&state.data).parse()?;
        let data = TrainData::load(
            &spec,
            Some(state.fps),
            state.normalizer.scaling,
            state.train.seed,
            matches!(state.root, daelstm_core::features::RootMotion::Facing(_)),
        )?;
        let config: DaeConfig = serde_json::from_value(state.model_config.clone())
            .with_context(|| format!("{}: model_config", run.display()))?;
        let dae = load_trained(&dir, ModelKind::Dae, &data, config.init(&device))?;
        let all = data.valid_poses();
        let dim = all.ncols();
        let step = all.nrows().div_ceil(args.poses).max(1);
        let poses = all.slice(s![..;step, ..]);
        if poses.nrows() == 0 {
            bail!("{}: the data has no validation poses", run.display());
        }
        let clean: Vec<f32> = poses.iter().copied().collect();
        let groups = JointGroups::new(&data.skeleton, &data.normalizer);
        let name = run_name(run);
        let (mut filtered, mut unfiltered) = (Vec::new(), Vec::new());
        println!(
            "{name}: {} validation poses of {}",
            poses.nrows(),
            data.description
        );
        for &rate in &rates {
            let mask = groups.mask(poses.nrows(), rate, &mut RandomState::new(MASK_SEED));
            let corrupted: Vec<f32> = clean.iter().zip(&mask).map(|(x, m)| x * m).collect();
            // Eq. 1: squared distance summed over features, averaged over poses.
            let loss = dae
                .loss(
                    tensor2(clean.clone(), dim, &device),
                    tensor2(corrupted.clone(), dim, &device),
                )
                .into_scalar::<f32>() as f64;
            let raw: f64 = clean
                .iter()
                .zip(&corrupted)
                .map(|(a, b)| ((a - b) as f64).powi(2))
                .sum::<f64>()
                / poses.nrows() as f64;
            println!("  dropout {rate:.2}: D-AE {loss:.4}, dropped input {raw:.4}");
            filtered.push((rate, loss));
            unfiltered.push((rate, raw));
        }
        series.push(Series::new(name, filtered));
        dropped_only.get_or_insert(Series::new("no D-AE (joints dropped)", unfiltered));
    }
    series.extend(dropped_only);
    Chart::new(
        "D-AE reconstruction error against joint dropout (validation poses)",
        "joint dropout rate",
        "squared error per pose (eq. 1)",
    )
    .draw(&series, &args.out)?;
    wrote(&args.out)
}

fn graphs(args: &GraphArgs) -> Result<()> {
    let motions = args.motions.load()?;
    let (truth_name, truth) = &motions[0];
    if motions.len() < 2 {
        bail!("pass the ground truth and at least one prediction (--bvh twice or more)");
    }
    let joints = MainJoints::for_skeleton(&truth.skeleton)?;
    let shortest = motions
        .iter()
        .map(|(_, m)| m.num_frames())
        .min()
        .unwrap_or(0);
    let frames = ((args.seconds * truth.fps).round() as usize).min(shortest);
    if frames < MIN_FRAMES {
        bail!(
            "dependency graphs need at least {MIN_FRAMES} frames, the shortest file has {shortest} \
             (or --seconds {} is too short at {} fps)",
            args.seconds,
            truth.fps
        );
    }
    let gt = truth.frames.slice(s![..frames, ..]);
    let mut panels = Vec::new();
    for (name, pred) in &motions[1..] {
        let score = dependency_f1(
            &truth.skeleton,
            &joints,
            gt,
            pred.frames.slice(s![..frames, ..]),
            &[frames],
        )?
        .remove(0);
        if panels.is_empty() {
            panels.push(GraphPanel::from_graph(truth_name, &score.truth)?);
        }
        println!("{name}: F1 {:.3} against {truth_name}", score.f1);
        panels.push(GraphPanel::from_graph(
            &format!("{name} (F1 {:.2})", score.f1),
            &score.pred,
        )?);
    }
    let title = format!(
        "{}: dependencies over {:.1} s ({frames} frames)",
        args.motions.title(),
        frames as f64 / truth.fps
    );
    dependency_graphs(&title, &joints.names(), &panels, &args.out)?;
    wrote(&args.out)
}

fn errors(args: &ErrorArgs) -> Result<()> {
    let motions = args.motions.load()?;
    let (truth_name, truth) = &motions[0];
    if motions.len() < 2 {
        bail!("pass the ground truth and at least one prediction (--bvh twice or more)");
    }
    let mut series = Vec::new();
    for (name, pred) in &motions[1..] {
        let n = truth.num_frames().min(pred.num_frames());
        let per_frame = mpjpe(
            &truth.skeleton,
            truth.frames.slice(s![..n, ..]),
            pred.frames.slice(s![..n, ..]),
        )?;
        let points = per_frame
            .iter()
            .enumerate()
            .map(|(t, &e)| ((t + 1) as f64 * 1000.0 / truth.fps, e))
            .collect();
        series.push(Series::new(name.clone(), points));
    }
    Chart::new(
        &format!("position error against {truth_name}"),
        "horizon (ms)",
        "MPJPE (skeleton units; mm for Human3.6M)",
    )
    .draw(&series, &args.out)?;
    wrote(&args.out)
}

/// A pose strip of `rows` over `seconds`, 12 at least: a figure a second up to 24 s, about two
/// dozen figures beyond.
pub fn rollout_strip(title: &str, rows: &[Sequence], seconds: f64, path: &Path) -> Result<()> {
    let seconds = seconds.max(StripOptions::default().seconds);
    let fps = rows.first().map_or(30.0, |r| r.motion.fps);
    let options = StripOptions {
        seconds,
        every_frames: Some((fps * (seconds / 24.0).max(1.0)).round() as usize),
        ..StripOptions::default()
    };
    pose_strip(title, rows, &options, path)?;
    Ok(())
}

/// What `daelstm predict --plots DIR` writes: `strip.png`, `motion.gif` and `viewer.html` of the
/// ground truth (when given, first) and every prediction.
pub fn prediction_plots(
    dir: &Path,
    title: &str,
    truth: Option<&Motion>,
    predictions: &[(String, Motion)],
) -> Result<()> {
    let mut rows: Vec<Sequence> = Vec::new();
    if let Some(motion) = truth {
        rows.push(Sequence {
            name: "ground truth",
            motion,
        });
    }
    rows.extend(sequences(predictions));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let strip = dir.join("strip.png");
    let seconds = predictions
        .iter()
        .map(|(_, m)| m.num_frames() as f64 / m.fps)
        .fold(0.0, f64::max);
    rollout_strip(title, &rows, seconds, &strip)?;
    let gif = dir.join("motion.gif");
    animation(&rows, &AnimationOptions::default(), &gif)?;
    let html = dir.join("viewer.html");
    viewer(title, &rows, &html)?;
    for path in [strip, gif, html] {
        wrote(&path)?;
    }
    Ok(())
}
