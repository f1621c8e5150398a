//! `daelstm score`: baselines and trained models on the test windows of a dataset, by the
//! Martinez protocol's Euler-angle error and the long-horizon measures (position error, NPSS,
//! dependency F1, action-class probability, energy), as markdown tables and JSON.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use daelstm_core::Skeleton;
use daelstm_core::dataset::{DataSpec, DatasetKind, TARGET_FRAMES};
use daelstm_core::io::write_atomically;
use daelstm_core::predict::predictor::{Model, Precision, Predictor};
use daelstm_core::predict::{SequenceModel, Trained};
use daelstm_metrics::baseline::zero_velocity;
use daelstm_metrics::classifier::ActionClassifier;
use daelstm_metrics::euler::REPORT_FRAMES;
use daelstm_metrics::evaluation::{Evaluation, Metric, WindowGroup};
use daelstm_metrics::report::{ClassifierInfo, GroupReport, ModelInfo, ScoreReport};
use daelstm_metrics::targets;
use daelstm_metrics::test_set::{self, TestGroup, TestSetOptions, horizon_frames, longest};
use ndarray::ArrayView2;

#[derive(Args)]
pub struct ScoreArgs {
    /// The dataset: `h36m:DIR` (the folder holding S1..S11, or one above `h3.6m/dataset`), `cmu:DIR`
    /// (its `test` split) or `bvh:DIR` (the files the models held out for validation).
    #[arg(long)]
    data: String,
    /// A trained run folder to score (lstm3lr, erd, dae-lstm or srnn); repeat for several.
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
    /// On BVH takes: 60 s from the seed of each held-out take, the locomotion checks.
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
    /// ratio and class probability per second, dependency graphs. With --long on BVH takes, a
    /// pose strip of each rollout.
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

impl From<Split> for test_set::Split {
    fn from(split: Split) -> Self {
        match split {
            Split::Validation => test_set::Split::Validation,
            Split::All => test_set::Split::All,
        }
    }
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

/// For each window, the target of the next window of another file or take: `None` unless every
/// window has one, and all are as long.
fn other_takes(group: &WindowGroup) -> Option<Vec<ndarray::Array2<f64>>> {
    let take = |c: &daelstm_metrics::evaluation::TestCase| c.id.split('@').next().map(String::from);
    let n = group.cases.len();
    let frames = group.cases.first()?.target.nrows();
    (0..n)
        .map(|i| {
            let other = (1..n)
                .map(|k| &group.cases[(i + k) % n])
                .find(|c| take(c) != take(&group.cases[i]))?;
            (other.target.nrows() == frames).then(|| other.target.clone())
        })
        .collect()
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
    if args.long && spec.kind == DatasetKind::Bvh {
        let horizon = args
            .horizon
            .as_deref()
            .unwrap_or(crate::locomotion::HORIZON);
        let all = args.split == Split::All;
        let out = crate::locomotion::Outputs {
            json: args.json.as_ref(),
            plots: args.plots.as_ref(),
        };
        return crate::locomotion::run(&spec, &args.model, all, horizon, out);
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
    let options = TestSetOptions {
        windows: args.windows,
        actions: args.actions.clone(),
        split: args.split.into(),
        metrics: metrics.clone(),
        horizon,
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
        let h = horizon_frames(&options.horizon, 25.0)?;
        let long = (h > TARGET_FRAMES || long_metrics).then_some(h);
        test_set::h36m(&spec, &options, long)?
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
        test_set::files(&spec, &options, first)?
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
        .filter_map(|g| g.long.as_ref())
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
    for TestGroup {
        protocol,
        long: long_group,
        note,
    } in &set.groups
    {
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
                    let p = match model.run().action_input.is_empty() {
                        true => Predictor::batched(model, seeds)?,
                        false => Predictor::acting(model, seeds, &vec![&*g.label; seeds.len()])?,
                    };
                    // The model's own root, as the paper scores it: `predict` plants the feet.
                    Ok(p.without_foot_plant().rollout(n))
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
            if ev.classifier.is_some()
                && let Some(others) = other_takes(g)
            {
                // Real motion of the seed's action that does not continue it: the F1 and NPSS
                // of natural but unrelated motion. Pooled measures (energy, plausibility) would
                // only repeat the truth's, as the takes are the truth's, permuted.
                let pairwise = Evaluation {
                    metrics: &[Metric::F1, Metric::Npss],
                    skeleton: ev.skeleton.clone(),
                    horizons_ms: Vec::new(),
                    ..*ev
                };
                rows.push(pairwise.score("another take", g, |_, _| Ok(others))?);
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
        copies: set.copies,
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

#[cfg(test)]
mod tests {
    use super::*;
    use daelstm_metrics::evaluation::TestCase;

    /// A window `id` whose target frames all hold `value`.
    fn case(id: &str, value: f64, frames: usize) -> TestCase {
        TestCase {
            id: id.into(),
            seed: ndarray::Array2::zeros((2, 3)),
            target: ndarray::Array2::from_elem((frames, 3), value),
        }
    }

    fn group(cases: Vec<TestCase>) -> WindowGroup {
        WindowGroup {
            label: "walking".into(),
            source: "S5".into(),
            cases,
        }
    }

    /// Each window gets the next window of another take, never its own take's.
    #[test]
    fn another_take_is_the_next_window_of_another_take() {
        let takes = group(vec![
            case("S5/walking_1@10", 1.0, 4),
            case("S5/walking_1@90", 2.0, 4),
            case("S5/walking_2@30", 3.0, 4),
        ]);
        let others = other_takes(&takes).unwrap();
        let firsts: Vec<f64> = others.iter().map(|o| o[(0, 0)]).collect();
        assert_eq!(firsts, [3.0, 3.0, 1.0]);
        let one_take = group(vec![case("a@1", 1.0, 4), case("a@9", 2.0, 4)]);
        assert!(
            other_takes(&one_take).is_none(),
            "no other take to draw from"
        );
        let uneven = group(vec![case("a@1", 1.0, 4), case("b@9", 2.0, 3)]);
        assert!(other_takes(&uneven).is_none(), "takes of unequal length");
    }
}
