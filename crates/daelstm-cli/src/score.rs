//! `daelstm score`: baselines and trained models on the test windows of a dataset, by the
//! Martinez protocol's Euler-angle error and the long-horizon measures (position error, NPSS,
//! dependency F1, action-class probability, energy), as markdown tables and JSON.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use daelstm_core::dataset::numpy_random::RandomState;
use daelstm_core::dataset::{
    DataSpec, DatasetIndex, DatasetKind, SEED_FRAMES, TARGET_FRAMES, TEST_WINDOW_SEED, WindowCount,
};
use daelstm_core::io::write_atomically;
use daelstm_core::predict::predictor::{Model, Precision, Predictor};
use daelstm_core::predict::{SequenceModel, Trained};
use daelstm_core::run::RANGE_FILE;
use daelstm_core::train::data::bvh_validation;
use daelstm_core::{Motion, Skeleton};
use daelstm_metrics::baseline::zero_velocity;
use daelstm_metrics::classifier::{ActionClassifier, label_of};
use daelstm_metrics::euler::REPORT_FRAMES;
use daelstm_metrics::evaluation::{Evaluation, Metric, TestCase, WindowGroup};
use daelstm_metrics::h36m::Protocol;
use daelstm_metrics::plausibility::MotionRange;
use daelstm_metrics::report::{ClassifierInfo, GroupReport, ModelInfo, ScoreReport};
use daelstm_metrics::targets;
use ndarray::{ArrayView2, s};

#[derive(Args)]
pub struct ScoreArgs {
    /// The dataset: `h36m:DIR` (the folder holding S1..S11, or one above `h3.6m/dataset`), `cmu:DIR`
    /// (its `test` split) or `bvh:DIR` (the files the models held out for validation).
    #[arg(long)]
    data: String,
    /// A trained run folder to score (lstm3lr, erd or dae-lstm); repeat for several.
    #[arg(long)]
    model: Vec<PathBuf>,
    /// Also score each DAE-LSTM with its D-AE filter off: the same LSTM, its predictions fed
    /// back unfiltered (the paper's Table 1).
    #[arg(long)]
    without_filter: bool,
    /// A baseline to score beside the models.
    #[arg(long, value_enum, default_value_t = Baseline::ZeroVelocity)]
    baseline: Baseline,
    /// Actions to score, comma-separated (Human3.6M default: the paper's four; otherwise every
    /// action of the test files).
    #[arg(long, value_delimiter = ',')]
    actions: Vec<String>,
    /// Test windows per action on Human3.6M, or per file on CMU and BVH. Human3.6M's 8 are
    /// Martinez et al.'s and the paper's, 256 LTD's and HRI's; any other count is drawn the same
    /// way, such as the long-term issue's 64.
    #[arg(long, default_value_t = 8)]
    windows: usize,
    /// What to measure, comma-separated: euler, joints (the Euler error joint by joint), mpjpe,
    /// f1, classifier, npss, energy, plausible (joint angles, upright root and foot skating
    /// against the training data's range). Default: euler,mpjpe; mpjpe alone on BVH, where
    /// euler reads the file's own rotation channels.
    #[arg(long, value_delimiter = ',')]
    metrics: Option<Vec<Metric>>,
    /// The long-term table: 12 s windows (unless --horizon says otherwise), every long-horizon
    /// metric, and each target of the long-term issue marked pass or FAIL. Needs --classifier.
    #[arg(long)]
    long: bool,
    /// How far to predict for the long-horizon measures: `12s`, `4000ms` or frames (`300`).
    /// Beyond the protocol's 4 s (and for f1, classifier, npss, energy), long windows of 50 seed
    /// frames plus this many are drawn as the protocol draws its own. Default: 4s; 12s with
    /// --long.
    #[arg(long)]
    horizon: Option<String>,
    /// The action classifier (`daelstm train --model classifier`) for `--metrics classifier`.
    #[arg(long)]
    classifier: Option<PathBuf>,
    /// Also write the report as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Also draw the tables as pictures (PNG) into this folder: error against horizon, energy
    /// ratio and class probability per second, dependency graphs.
    #[arg(long)]
    plots: Option<PathBuf>,
    /// Which BVH files to score: `validation`, the files the models held out (their seed's
    /// split), or `all`, every file of the models' skeleton: a folder of your own test clips.
    #[arg(long, value_enum, default_value_t = Split::Validation)]
    split: Split,
    /// Weights of the inference engine: `f32`, `bf16` (half the bytes read per frame; each
    /// weight rounded to 8 significant bits) or `int8` (a quarter; each weight row quantised to
    /// 255 levels): scores what a lower precision costs.
    #[arg(long, default_value_t = Precision::F32)]
    precision: Precision,
    /// Replays each held-out BVH take with a steerable model instead: seeded from the take's
    /// start and steered by its own controls. Prints the heading and speed errors 1 s on, and
    /// foot skating, energy and plausible frames beside the takes' own.
    #[arg(long)]
    control: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Split {
    /// The files the models held out for validation.
    Validation,
    /// Every file.
    All,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Baseline {
    /// Repeat the last seed frame.
    ZeroVelocity,
    /// Models only.
    None,
}

/// What `--long` measures: every long-horizon metric, and the protocol's Euler error for the
/// short-term target.
const LONG_METRICS: [Metric; 6] = [
    Metric::Euler,
    Metric::F1,
    Metric::Classifier,
    Metric::Npss,
    Metric::Energy,
    Metric::Plausible,
];

/// Frames of `horizon` (`12s`, `4000ms`, `300`) at `fps`.
fn horizon_frames(horizon: &str, fps: f64) -> Result<usize> {
    let h = horizon.trim();
    let frames = if let Some(ms) = h.strip_suffix("ms") {
        ms.parse::<f64>().map(|ms| ms * fps / 1000.0)
    } else if let Some(s) = h.strip_suffix('s') {
        s.parse::<f64>().map(|s| s * fps)
    } else {
        h.parse::<f64>()
    }
    .ok()
    .filter(|f| f.is_finite() && *f >= 1.0)
    .with_context(|| format!("--horizon {horizon}: give seconds (12s), milliseconds or frames"))?;
    Ok(frames.round() as usize)
}

/// The frames to predict of a group's longest window.
fn longest(group: &WindowGroup) -> usize {
    group
        .cases
        .iter()
        .map(|c| c.target.nrows())
        .max()
        .unwrap_or(0)
}

/// The windows and their provenance, for every action to score.
struct TestSet {
    skeleton: Arc<Skeleton>,
    fps: f64,
    /// `(protocol windows, long windows)` per action; protocol windows for Human3.6M only.
    groups: Vec<(Option<WindowGroup>, Option<WindowGroup>, String)>,
    data: String,
    windows: String,
    files_used: usize,
    files_missing: Vec<String>,
    /// Files too short for one window, with their lengths.
    files_short: Vec<String>,
    /// The training data's bounds, for `--metrics plausible`.
    range: Option<MotionRange>,
}

fn h36m_set(
    spec: &DataSpec,
    args: &ScoreArgs,
    metrics: &[Metric],
    long: Option<usize>,
) -> Result<TestSet> {
    let count = match args.windows {
        0 => bail!("--windows 0: score at least one window per action"),
        8 => WindowCount::Eight,
        256 => WindowCount::TwoFiftySix,
        n => WindowCount::Drawn(n),
    };
    let protocol = Protocol::new(spec.index()?, count)?;
    let actions = if args.actions.is_empty() {
        ["walking", "eating", "smoking", "discussion"]
            .map(String::from)
            .to_vec()
    } else {
        args.actions.clone()
    };
    let mut groups = Vec::new();
    for action in &actions {
        let subject = protocol.test_subject(action);
        let group = |target: usize| -> Result<WindowGroup> {
            let windows = protocol.windows_of(action, target)?;
            Ok(WindowGroup {
                label: action.clone(),
                source: subject.clone(),
                cases: windows
                    .into_iter()
                    .map(|w| TestCase {
                        id: format!(
                            "{subject}/{}_{}@{}",
                            action, w.window.subaction, w.window.start
                        ),
                        seed: w.seed,
                        target: w.target,
                    })
                    .collect(),
            })
        };
        let note = if subject == "S5" {
            String::new()
        } else {
            format!(" (on {subject}: S5 lacks it)")
        };
        groups.push((
            Some(group(TARGET_FRAMES)?),
            long.map(group).transpose()?,
            note,
        ));
    }
    Ok(TestSet {
        skeleton: Arc::new(Skeleton::h36m()),
        fps: 25.0,
        groups,
        data: format!(
            "Human3.6M exp-map at {} (25 fps; statistics from S1 S6 S7 S8 S9 S11, {} training files absent)",
            protocol.index.root.display(),
            protocol.missing_train.len()
        ),
        windows: format!(
            "{} per action, numpy RandomState({TEST_WINDOW_SEED}), {SEED_FRAMES} seed frames, \
             drawn as Martinez et al.'s find_indices_srnn",
            count.count()
        ),
        files_used: protocol.index.clips.len(),
        files_missing: protocol.index.missing.clone(),
        files_short: Vec::new(),
        range: metrics
            .contains(&Metric::Plausible)
            .then(|| protocol.motion_range())
            .transpose()?,
    })
}

/// CMU's `test` split, or the BVH files the models held out, `--windows` windows from each file.
/// `model` is the first model and its run folder; without one (the baseline alone), the first
/// file gives the skeleton and the rate.
fn file_set(
    spec: &DataSpec,
    args: &ScoreArgs,
    metrics: &[Metric],
    model: Option<(&Model, &std::path::Path)>,
    horizon: &str,
) -> Result<TestSet> {
    let mut like: Option<(Arc<Skeleton>, f64)> =
        model.map(|(m, _)| (Arc::new(m.skeleton().clone()), m.fps()));
    let split_seed = model.map_or(0, |(m, _)| m.run().train.seed);
    if model.is_none() && spec.kind == DatasetKind::Bvh && args.split == Split::Validation {
        bail!(
            "--data {}: the validation split is a model's; score the baseline alone on every \
             file with --split all",
            args.data
        );
    }
    let index: DatasetIndex = spec.index()?;
    let plausible = metrics.contains(&Metric::Plausible);
    let mut motions: Vec<(String, String, Motion)> = Vec::new();
    let mut train: Vec<Motion> = Vec::new();
    for clip in &index.clips {
        let cmu_train = spec.kind == DatasetKind::CmuExpmap && clip.subject != "test";
        if cmu_train && !plausible {
            continue;
        }
        let m = index.load(clip)?;
        let (model_skeleton, fps) = like
            .get_or_insert_with(|| (m.skeleton.clone(), m.fps))
            .clone();
        let difference = model_skeleton.layout_difference(&m.skeleton);
        if let (true, false, Some(difference)) = (motions.is_empty(), cmu_train, difference) {
            // Before resampling: the rate of another skeleton's files may not divide the models'.
            bail!(
                "{}: its first file {} has another skeleton than the models' ({difference}): \
                 score a model on the data it was trained on",
                spec.dir.display(),
                clip.path.display(),
            );
        }
        let m = m.resample(fps)?;
        if cmu_train {
            train.push(m);
            continue;
        }
        let label = label_of(spec.kind, clip).unwrap_or_else(|| "all".into());
        motions.push((label, clip.path.display().to_string(), m));
    }
    let (Some((_, _, first)), Some((_, fps))) = (motions.first(), like) else {
        bail!("{}: no test clips", spec.dir.display());
    };
    // Training kept the files of its first file's skeleton: so that the validation files are
    // the same ones, so does scoring.
    let skeleton = first.skeleton.clone();
    let before = motions.len();
    motions.retain(|(_, _, m)| m.skeleton.same_layout(&skeleton));
    let other_skeletons = before - motions.len();
    if spec.kind != DatasetKind::Bvh && args.split == Split::All {
        bail!("--split all: for BVH folders; CMU and Human3.6M score their test split");
    }
    if spec.kind == DatasetKind::Bvh && args.split == Split::Validation {
        let valid = bvh_validation(motions.len(), split_seed);
        let (test, rest): (Vec<_>, Vec<_>) = motions
            .into_iter()
            .enumerate()
            .partition(|(i, _)| valid.contains(i));
        if test.is_empty() {
            bail!(
                "{}: the models' validation split holds none of its {} files: score them all \
                 with --split all",
                spec.dir.display(),
                rest.len()
            );
        }
        motions = test.into_iter().map(|(_, m)| m).collect();
        if plausible {
            train = rest.into_iter().map(|(_, (_, _, m))| m).collect();
        }
    }
    let range = if plausible && args.split == Split::All {
        // Every file is a test file: the bounds are those the first model saved of its own
        // training data.
        let Some((_, run)) = model else {
            bail!(
                "--metrics plausible --split all: needs a --model, whose range.json it judges by"
            );
        };
        let path = run.join(RANGE_FILE);
        let bytes = std::fs::read(&path).with_context(|| {
            format!(
                "--metrics plausible --split all: the training range of the first model ({}), \
                 which `daelstm train` writes",
                path.display()
            )
        })?;
        Some(serde_json::from_slice(&bytes).with_context(|| path.display().to_string())?)
    } else if plausible {
        let views: Vec<_> = train.iter().map(|m| m.frames.view()).collect();
        Some(MotionRange::fit(&skeleton, &views, fps).with_context(|| {
            format!(
                "--metrics plausible: the training files of {}",
                spec.dir.display()
            )
        })?)
    } else {
        None
    };
    let target = horizon_frames(horizon, fps)?;
    let span = SEED_FRAMES + target;
    // A file shorter than the horizon is scored to its own end; one that cannot reach the
    // first reported horizon is too short.
    let least = horizon_frames("80ms", fps)?.min(target);
    let reach = |m: &Motion| m.num_frames().saturating_sub(SEED_FRAMES + 17).min(target);
    let (long_enough, short): (Vec<_>, Vec<_>) =
        motions.into_iter().partition(|(_, _, m)| reach(m) >= least);
    let mut labels: Vec<String> = long_enough.iter().map(|(l, _, _)| l.clone()).collect();
    labels.sort();
    labels.dedup();
    if !args.actions.is_empty() {
        labels.retain(|l| args.actions.contains(l));
    }
    if labels.is_empty() {
        let longest = short
            .iter()
            .map(|(_, _, m)| m.num_frames())
            .max()
            .unwrap_or(0);
        bail!(
            "{}: no test file has the {} frames at {fps} fps the shortest window needs (16 to \
             skip, {SEED_FRAMES} of seed, {least} to predict); the longest of its {} has \
             {longest}",
            spec.dir.display(),
            SEED_FRAMES + least + 17,
            short.len()
        );
    }
    let mut groups = Vec::new();
    for label in &labels {
        let files: Vec<_> = long_enough.iter().filter(|(l, _, _)| l == label).collect();
        let mut cases = Vec::new();
        for (_, path, m) in &files {
            let mut rng = RandomState::new(TEST_WINDOW_SEED);
            let span = SEED_FRAMES + reach(m);
            for _ in 0..args.windows {
                let start = rng.randint(16, (m.num_frames() - span) as i64) as usize;
                let seed_end = start + SEED_FRAMES;
                cases.push(TestCase {
                    id: format!("{path}@{start}"),
                    seed: m.frames.slice(s![start..seed_end, ..]).to_owned(),
                    target: m.frames.slice(s![seed_end..start + span, ..]).to_owned(),
                });
            }
        }
        let source = files
            .iter()
            .map(|(_, p, _)| p.rsplit('/').next().unwrap_or(p).to_string())
            .collect::<Vec<_>>()
            .join(", ");
        groups.push((
            None,
            Some(WindowGroup {
                label: label.clone(),
                source: source.clone(),
                cases,
            }),
            format!(" ({source})"),
        ));
    }
    // One number per horizon for the whole set, as the paper's Table 3 gives: every window of
    // every action. (Not for the classifier, whose groups are the classes it must name.)
    if labels.len() > 1 && !metrics.contains(&Metric::Classifier) {
        let cases: Vec<_> = groups
            .iter()
            .flat_map(|(_, g, _)| g.iter().flat_map(|g| g.cases.clone()))
            .collect();
        let files = long_enough
            .iter()
            .filter(|(l, _, _)| labels.contains(l))
            .count();
        groups.push((
            None,
            Some(WindowGroup {
                label: "all".into(),
                source: format!("{files} files"),
                cases,
            }),
            format!(" (every window above, {files} files)"),
        ));
    }
    Ok(TestSet {
        skeleton,
        fps,
        groups,
        data: format!(
            "{} ({:?}) at {fps} fps: {}",
            spec.dir.display(),
            spec.kind,
            match (spec.kind, args.split) {
                (DatasetKind::Bvh, Split::Validation) =>
                    format!("the validation files of the models' split (seed {split_seed})"),
                (DatasetKind::Bvh, Split::All) => "every file (--split all)".into(),
                _ => "the test split".into(),
            }
        ),
        windows: {
            let files = |n: usize| format!("{n} file{}", if n == 1 { "" } else { "s" });
            let mut windows = format!(
                "{} per file, numpy RandomState({TEST_WINDOW_SEED}) starts in [16, frames - {span})",
                args.windows
            );
            let shorter = long_enough.iter().filter(|(_, _, m)| reach(m) < target);
            let notes = [
                (
                    shorter.count(),
                    format!("shorter than {} frames scored to their own end", span + 17),
                ),
                (
                    short.len(),
                    format!("shorter than {} left out", SEED_FRAMES + least + 17),
                ),
                (other_skeletons, "of another skeleton left out".into()),
            ];
            for (n, what) in notes.into_iter().filter(|(n, _)| *n > 0) {
                windows.push_str(&format!("; {} {what}", files(n)));
            }
            windows
        },
        files_used: long_enough.len(),
        files_missing: Vec::new(),
        files_short: short
            .into_iter()
            .map(|(_, p, m)| format!("{p} ({} frames)", m.num_frames()))
            .collect(),
        range,
    })
}

/// The columns of the table: one per model, except that runs of one folder that each learnt
/// their own actions (`train --actions`, no action twice) share one, named after the folder.
/// Also each model's column name, in order.
fn columns(
    loaded: Vec<(String, &std::path::Path, Model)>,
) -> (Vec<(String, Vec<Model>)>, Vec<String>) {
    let mut columns: Vec<(String, Vec<Model>)> = Vec::new();
    let mut at = Vec::with_capacity(loaded.len());
    let mut own = Vec::with_capacity(loaded.len());
    for (name, path, model) in loaded {
        let actions = model.run().actions.clone();
        let shared = (!actions.is_empty()).then(|| {
            let kind = name.split(" (").next().unwrap_or(&name);
            let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
            let folder = parent.map_or_else(|| ".".into(), |p| p.display().to_string());
            format!("{kind}, one per action ({folder})")
        });
        let disjoint = |m: &Model| !m.run().actions.iter().any(|a| actions.contains(a));
        let column = shared.as_ref().and_then(|g| {
            columns
                .iter()
                .position(|(n, ms)| n == g && ms.iter().all(disjoint))
        });
        match column {
            Some(i) => columns[i].1.push(model),
            None => columns.push((shared.unwrap_or_else(|| name.clone()), vec![model])),
        }
        at.push(column.unwrap_or(columns.len() - 1));
        own.push(name);
    }
    // A folder's column of one run is that run's own.
    for (i, (name, members)) in columns.iter_mut().enumerate() {
        if members.len() == 1 {
            let k = at
                .iter()
                .position(|&c| c == i)
                .expect("each column has a run");
            *name = own[k].clone();
        }
    }
    let names = at.iter().map(|&c| columns[c].0.clone()).collect();
    (columns, names)
}

pub fn run(args: ScoreArgs) -> Result<()> {
    let spec: DataSpec = args.data.parse()?;
    if args.control {
        let all = args.split == Split::All;
        return crate::replay::run(&spec, &args.model, all, args.json.as_ref());
    }
    // Each column: one model, or the models of one folder that each learnt their own actions
    // (`train --actions`), every action scored by its own.
    let mut loaded = Vec::new();
    let mut infos = Vec::new();
    for path in &args.model {
        let trained = Trained::load(path)?;
        let mut variants = vec![(
            format!("{} ({})", trained.state.model, path.display()),
            Model::from_trained(&trained),
        )];
        if let (true, SequenceModel::DaeLstm(m)) = (args.without_filter, &trained.model) {
            // Table 1: the same LSTM, its predictions fed back without the D-AE.
            variants.push((
                format!("dae-lstm without filter ({})", path.display()),
                Model::new(trained.state.clone(), &m.lstm),
            ));
        }
        for (name, model) in variants {
            let model = model.with_precision(args.precision);
            let run = model.run();
            infos.push(ModelInfo {
                name: name.clone(),
                path: path.display().to_string(),
                kind: run.model,
                epochs: run.epoch,
                data: match run.actions.as_slice() {
                    [] => run.data.clone(),
                    a => format!("{}, {} only", run.data, a.join(", ")),
                },
                command: run.command.clone(),
                config: serde_json::json!({ "model": run.model_config, "train": run.train }),
            });
            loaded.push((name, path.as_path(), model));
        }
    }
    let (models, names) = columns(loaded);
    for (info, name) in infos.iter_mut().zip(names) {
        info.name = name;
    }
    let metrics: Vec<Metric> = match (&args.metrics, args.long, spec.kind) {
        (_, true, _) => LONG_METRICS.to_vec(),
        (Some(m), false, _) => m.clone(),
        (None, false, DatasetKind::Bvh) => vec![Metric::Mpjpe],
        (None, false, _) => vec![Metric::Euler, Metric::Mpjpe],
    };
    let horizon = args
        .horizon
        .clone()
        .unwrap_or_else(|| if args.long { "12s" } else { "4s" }.into());
    let long_metrics = metrics
        .iter()
        .any(|m| !matches!(m, Metric::Euler | Metric::Joints | Metric::Mpjpe));
    if args.long && args.classifier.is_none() {
        bail!(
            "--long judges the seed's action: give --classifier RUN, trained with `daelstm train \
             --model classifier --data {}`",
            args.data
        );
    }
    let classifier = match (&args.classifier, metrics.contains(&Metric::Classifier)) {
        (Some(p), _) => Some(ActionClassifier::load(p)?),
        (None, true) => bail!(
            "--metrics classifier needs --classifier RUN: train one with `daelstm train --model \
             classifier --data {}`",
            args.data
        ),
        (None, false) => None,
    };
    let set = if spec.kind == DatasetKind::H36m {
        for (name, m) in models
            .iter()
            .flat_map(|(n, ms)| ms.iter().map(move |m| (n, m)))
        {
            if !m.skeleton().same_layout(&Skeleton::h36m()) || m.fps() != 25.0 {
                bail!(
                    "{name}: trained on {} at {} fps, not on Human3.6M at 25 fps",
                    m.run().data,
                    m.fps()
                );
            }
        }
        let h = horizon_frames(&horizon, 25.0)?;
        let long = (h > TARGET_FRAMES || long_metrics).then_some(h);
        h36m_set(&spec, &args, &metrics, long)?
    } else {
        if models.iter().any(|(_, ms)| ms.len() > 1) {
            bail!("models of one action each are scored together on Human3.6M only");
        }
        let models: Vec<(&String, &Model)> = models.iter().map(|(n, ms)| (n, &ms[0])).collect();
        let first = models.first().map(|(_, m)| *m);
        if let Some(first) = first {
            let fps = first.fps();
            if let Some((name, _)) = models.iter().find(|(_, m)| m.fps() != fps) {
                bail!("{name}: trained at another frame rate than {fps} fps; score it on its own");
            }
            if let Some((name, _)) = models
                .iter()
                .find(|(_, m)| !m.skeleton().same_layout(first.skeleton()))
            {
                bail!(
                    "{name}: trained on another skeleton than the other models; score it on its own"
                );
            }
        } else if args.baseline == Baseline::None {
            bail!("--baseline none and no --model: nothing to score");
        }
        let first = first.map(|m| (m, args.model[0].as_path()));
        // The horizon in frames needs the rate: the models', else the first file's.
        file_set(&spec, &args, &metrics, first, &horizon)?
    };
    if let Some(c) = &classifier
        && c.fps() != set.fps
    {
        bail!(
            "the classifier was trained at {} fps, the test windows are at {} fps",
            c.fps(),
            set.fps
        );
    }
    let protocol_ms: Vec<u32> = REPORT_FRAMES.iter().map(|&(_, ms)| ms).collect();
    let short_metrics: Vec<Metric> = metrics
        .iter()
        .copied()
        .filter(|m| matches!(m, Metric::Euler | Metric::Joints | Metric::Mpjpe))
        .collect();
    // Long windows report at whole seconds (and, off Human3.6M, where no protocol table comes
    // first, at the protocol's horizons too), up to their last frame.
    let long_frames = set
        .groups
        .iter()
        .filter_map(|g| g.1.as_ref())
        .map(longest)
        .max()
        .unwrap_or(0);
    let mut long_ms: Vec<u32> = if spec.kind == DatasetKind::H36m {
        Vec::new()
    } else {
        protocol_ms.clone()
    };
    long_ms.extend([1000, 2000, 4000, 8000, 12000, 16000, 24000]);
    long_ms.push((long_frames as f64 * 1000.0 / set.fps).round() as u32);
    long_ms.sort();
    long_ms.dedup();
    let short = Evaluation {
        skeleton: set.skeleton.clone(),
        fps: set.fps,
        metrics: &short_metrics,
        horizons_ms: protocol_ms,
        classifier: None,
        range: None,
    };
    let long = Evaluation {
        metrics: &metrics,
        horizons_ms: long_ms,
        classifier: classifier.as_ref(),
        range: set.range.as_ref(),
        skeleton: set.skeleton.clone(),
        fps: set.fps,
    };
    let mut groups = Vec::new();
    for (protocol, long_group, note) in &set.groups {
        let score_all = |ev: &Evaluation, g: &WindowGroup| -> Result<Vec<_>> {
            let mut rows = Vec::new();
            if args.baseline == Baseline::ZeroVelocity {
                rows.push(
                    ev.score("zero-velocity", g, |seeds: &[ArrayView2<f64>], n| {
                        Ok(seeds.iter().map(|s| zero_velocity(*s, n)).collect())
                    })?,
                );
            }
            for (name, members) in &models {
                let learnt = |m: &&Model| {
                    let a = &m.run().actions;
                    a.is_empty() || a.contains(&g.label)
                };
                let Some(model) = members.iter().find(learnt) else {
                    continue;
                };
                rows.push(ev.score(name, g, |seeds, n| {
                    let mut p = match model.run().action_input.is_empty() {
                        true => Predictor::batched(model, seeds)?,
                        false => Predictor::acting(model, seeds, &vec![&*g.label; seeds.len()])?,
                    };
                    Ok(p.rollout(n))
                })?);
            }
            if ev.classifier.is_some() {
                // What the classifier makes of the real continuation: the bar for every model.
                let truth = Evaluation {
                    metrics: &[Metric::Classifier],
                    skeleton: ev.skeleton.clone(),
                    horizons_ms: Vec::new(),
                    ..*ev
                };
                let targets: Vec<_> = g.cases.iter().map(|c| c.target.clone()).collect();
                rows.push(truth.score("ground truth", g, |_, _| Ok(targets))?);
            }
            Ok(rows)
        };
        let any = protocol.as_ref().or(long_group.as_ref()).expect("a group");
        groups.push(GroupReport {
            label: any.label.clone(),
            source: any.source.clone(),
            note: note.clone(),
            protocol: match protocol {
                Some(g) if !short_metrics.is_empty() => score_all(&short, g)?,
                _ => Vec::new(),
            },
            long_frames: long_group.as_ref().map_or(0, longest),
            long: match long_group {
                Some(g) => score_all(&long, g)?,
                None => Vec::new(),
            },
        });
    }
    let report = ScoreReport {
        command: std::env::args().collect(),
        data: set.data,
        windows: set.windows,
        fps: set.fps,
        files_used: set.files_used,
        files_missing: set.files_missing,
        files_short: set.files_short,
        models: infos,
        classifier: classifier.as_ref().map(|c| ClassifierInfo {
            path: args
                .classifier
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            accuracy: c.accuracy.as_ref().map(|a| a.accuracy),
            chance: 1.0 / c.classes().len() as f64,
            windows: c.accuracy.as_ref().map_or(0, |a| a.windows),
        }),
        targets: if args.long {
            targets::judge(&groups)
        } else {
            Vec::new()
        },
        groups,
    };
    print!("{}", report.to_markdown());
    if let Some(path) = args.json {
        write_atomically(&path, report.to_json().as_bytes())?;
        println!("\nwrote {}", path.display());
    }
    if let Some(dir) = &args.plots {
        let files = report.plots(dir)?;
        println!("\nwrote {} pictures in {}", files.len(), dir.display());
    }
    Ok(())
}
