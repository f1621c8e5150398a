//! `daelstm score --long` on a BVH folder: a minute from the seed of each take a model held out,
//! judged by the long-term issue's locomotion checks, as `demo --seed TAKE` judges one take.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use daelstm_core::Motion;
use daelstm_core::dataset::DataSpec;
use daelstm_core::predict::predictor::Predictor;
use daelstm_metrics::locomotion::{self, Verdict};
use daelstm_metrics::plot::Sequence;
use daelstm_metrics::test_set::horizon_frames;
use indicatif::{ProgressBar, ProgressStyle};

use crate::demo::{SEED_FRAMES, load_run};
use crate::render::rollout_strip;
use crate::replay::held_out_takes;

/// How far `--long` predicts on BVH takes unless `--horizon` says otherwise: the minute.
pub const HORIZON: &str = "60s";

/// Where `score --long` writes on BVH takes, each optional.
pub struct Outputs<'a> {
    /// The verdicts as JSON.
    pub json: Option<&'a PathBuf>,
    /// A folder for a pose strip of each rollout, under a folder named after its run.
    pub plots: Option<&'a PathBuf>,
}

/// Rolls each model out as far as `horizon` from the first frames of each held-out take of
/// `spec` (every take with `all`), prints a table of the checks by take, and writes `out`.
pub fn run(
    spec: &DataSpec,
    models: &[PathBuf],
    all: bool,
    horizon: &str,
    out: Outputs,
) -> Result<()> {
    if models.is_empty() {
        bail!("--long on BVH takes needs a --model: a run folder of that skeleton");
    }
    let index = spec.index()?;
    let mut report = Vec::new();
    for path in models {
        let (model, name, range) = load_run(path)?;
        let takes: Vec<(String, Motion)> = held_out_takes(&index, &model, all)?
            .into_iter()
            .filter(|(_, m)| m.num_frames() > SEED_FRAMES)
            .collect();
        if takes.is_empty() {
            bail!(
                "{}: no take of {name}'s skeleton is longer than the {SEED_FRAMES} seed frames",
                spec.dir.display()
            );
        }
        let fps = model.fps();
        let frames = horizon_frames(horizon, fps)?;
        let seconds = frames as f64 / fps;
        let seeds: Vec<Motion> = takes
            .iter()
            .map(|(_, m)| m.slice(0..SEED_FRAMES))
            .collect::<daelstm_core::Result<_>>()?;
        let views: Vec<_> = seeds.iter().map(|s| s.frames.view()).collect();
        let mut predictor = Predictor::batched(&model, &views)?;
        let predicted = rollout(&mut predictor, frames, &name)?;
        let mut judged = Vec::with_capacity(takes.len());
        for (((file, take), seed), frames) in takes.iter().zip(&seeds).zip(predicted) {
            let prediction = Motion::new(take.skeleton.clone(), fps, frames)?;
            // On the take's own bones, as `demo` judges it: the range holds across subjects.
            let verdicts = locomotion::judge(
                &range,
                &take.skeleton,
                seed.frames.view(),
                prediction.frames.view(),
                take.frames.view(),
                fps,
            )
            .with_context(|| format!("judging the rollout from {file}"))?;
            if let Some(dir) = out.plots {
                let run = path
                    .file_name()
                    .map_or_else(|| name.clone().into(), PathBuf::from);
                strip(&dir.join(run), file, take, &prediction, &verdicts, seconds)?;
            }
            judged.push((file.clone(), verdicts));
        }
        print_table(&name, seconds, &judged);
        let takes: Vec<_> = judged
            .iter()
            .map(|(file, v)| serde_json::json!({ "take": file, "checks": v }))
            .collect();
        report.push(serde_json::json!({ "model": name, "seconds": seconds, "takes": takes }));
    }
    if let Some(path) = out.json {
        let text = serde_json::to_string_pretty(&report)?;
        daelstm_core::io::write_atomically(path, text.as_bytes())?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// The pose strip of the rollout from `take` (file `file`) in `dir`, under the take's truth
/// after the seed; its title says which checks fail.
fn strip(
    dir: &Path,
    file: &str,
    take: &Motion,
    prediction: &Motion,
    verdicts: &[Verdict],
    seconds: f64,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let stem = take_name(file);
    let truth = take.slice(SEED_FRAMES..take.num_frames())?;
    let failed: Vec<&str> = verdicts
        .iter()
        .filter(|v| !v.pass)
        .map(|v| v.measure.split(" (").next().unwrap_or(&v.measure))
        .collect();
    let verdict = if failed.is_empty() {
        "every check passes".to_string()
    } else {
        format!("FAIL: {}", failed.join(", "))
    };
    let title = format!("{stem}: {seconds:.0} s after the seed; {verdict}");
    let rows = [
        Sequence {
            name: "ground truth",
            motion: &truth,
        },
        Sequence {
            name: "prediction",
            motion: prediction,
        },
    ];
    rollout_strip(&title, &rows, seconds, &dir.join(format!("{stem}.png")))
}

/// A take's name in tables and pictures: its file name without `.bvh`.
fn take_name(file: &str) -> String {
    Path::new(file)
        .file_stem()
        .map_or_else(|| file.to_string(), |s| s.to_string_lossy().into_owned())
}

/// The next `frames` frames of every sequence of `predictor`, with a progress bar.
fn rollout(
    predictor: &mut Predictor,
    frames: usize,
    name: &str,
) -> Result<Vec<ndarray::Array2<f64>>> {
    let bar = ProgressBar::new(frames as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} frames ({elapsed} < {eta})")
            .context("the progress template")?
            .progress_chars("=> "),
    );
    bar.set_prefix(format!("{name}, {} takes", predictor.batch()));
    // A second of frames at a time, so the bar moves while the rollout stays batched.
    let step = (predictor.model().fps().round() as usize).max(1);
    let mut parts: Vec<Vec<ndarray::Array2<f64>>> = Vec::new();
    for start in (0..frames).step_by(step) {
        let n = step.min(frames - start);
        parts.push(predictor.rollout(n));
        bar.inc(n as u64);
    }
    let out = (0..predictor.batch())
        .map(|b| {
            let views: Vec<_> = parts.iter().map(|p| p[b].view()).collect();
            ndarray::concatenate(ndarray::Axis(0), &views)
        })
        .collect::<std::result::Result<Vec<_>, _>>()
        .context("joining the rollout's seconds")?;
    bar.finish_and_clear();
    Ok(out)
}

/// One row a take, a column a check, then how many takes pass each and all of them.
fn print_table(name: &str, seconds: f64, judged: &[(String, Vec<Verdict>)]) {
    let Some((_, first)) = judged.first() else {
        return;
    };
    println!(
        "{name}: {seconds:.0} s from the first {SEED_FRAMES} frames of {} held-out takes \
         (target pass / FAIL)\n",
        judged.len()
    );
    let measures: String = first.iter().map(|v| format!(" {} |", v.measure)).collect();
    println!(
        "| take |{measures} all |\n|---|{}---|",
        "---|".repeat(first.len())
    );
    for (file, verdicts) in judged {
        let take = take_name(file);
        let cells: String = verdicts
            .iter()
            .map(|v| format!(" {} {} |", if v.pass { "pass" } else { "FAIL" }, v.measured))
            .collect();
        let all = if verdicts.iter().all(|v| v.pass) {
            "pass"
        } else {
            "FAIL"
        };
        println!("| {take} |{cells} {all} |");
    }
    let passing = |k: usize| judged.iter().filter(|(_, v)| v[k].pass).count();
    let targets: String = first.iter().map(|v| format!(" {} |", v.target)).collect();
    let counts: String = (0..first.len())
        .map(|k| format!(" {} |", passing(k)))
        .collect();
    let every = judged
        .iter()
        .filter(|(_, v)| v.iter().all(|v| v.pass))
        .count();
    println!("| target |{targets} every check |");
    println!("| takes that pass |{counts} {every} |");
    println!(
        "\n{every} of {} takes pass every check over {seconds:.0} s\n",
        judged.len()
    );
}
