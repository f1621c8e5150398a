//! `daelstm score --control`: each held-out take replayed by a steerable model, steered by the
//! take's own controls, and measured as `drive` measures a script.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use daelstm_core::Motion;
use daelstm_core::dataset::{DataSpec, DatasetIndex, DatasetKind};
use daelstm_core::features::RootMotion;
use daelstm_core::predict::predictor::Model;
use daelstm_core::train::data::bvh_validation;
use daelstm_metrics::plausibility::Checks;
use daelstm_metrics::steering::{AFTER_S, REPLAY_SEED, Replayed, quantile, replay};

/// Replays the BVH takes of `spec` (the models' held-out files, or all of them) with each model.
pub fn run(spec: &DataSpec, models: &[PathBuf], all: bool, json: Option<&PathBuf>) -> Result<()> {
    if spec.kind != DatasetKind::Bvh {
        bail!("--control replays BVH takes (bvh:DIR), the data steerable models train on");
    }
    if models.is_empty() {
        bail!("--control needs a steerable --model (train --control heading,speed)");
    }
    let index = spec.index()?;
    let mut report = Vec::new();
    for path in models {
        let (model, name, range) = crate::demo::load_run(path)?;
        let RootMotion::Facing(steering) = model.run().root else {
            bail!("{name} was trained without controls: train it with --control heading,speed");
        };
        let takes = held_out_takes(&index, &model, all)?;
        let mut replayed: Vec<(String, Replayed)> = Vec::new();
        for (file, take) in &takes {
            let r = replay(&model, &steering, &range, take.frames.view(), REPLAY_SEED)
                .with_context(|| format!("replaying {file}"))?;
            replayed.extend(r.map(|r| (file.clone(), r)));
        }
        if replayed.is_empty() {
            bail!(
                "{}: none of the {} takes lasts the {REPLAY_SEED} seed frames and {AFTER_S} s \
                 more that a replay reads",
                spec.dir.display(),
                takes.len()
            );
        }
        let which = if all { "takes" } else { "held-out takes" };
        print_table(&name, &format!("{} {which}", takes.len()), &replayed);
        report.push(serde_json::json!({ "model": name, "takes": replayed }));
    }
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&report)?;
        daelstm_core::io::write_atomically(path, text.as_bytes())?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// The BVH takes of `index` that `model`'s training held out (or all of them), each with its
/// path, resampled to the model's rate: those of its skeleton, in the order training saw them,
/// so that its validation split picks the same.
pub fn held_out_takes(
    index: &DatasetIndex,
    model: &Model,
    all: bool,
) -> Result<Vec<(String, Motion)>> {
    let mut takes: Vec<(String, Motion)> = Vec::new();
    for clip in &index.clips {
        let m = index.load(clip)?.resample(model.fps())?;
        if m.skeleton.same_layout(model.skeleton()) {
            takes.push((clip.path.display().to_string(), m));
        }
    }
    if !all {
        let valid = bvh_validation(takes.len(), model.run().train.seed);
        takes = takes
            .into_iter()
            .enumerate()
            .filter_map(|(i, t)| valid.contains(&i).then_some(t))
            .collect();
    }
    Ok(takes)
}

/// The medians the steering issue sets targets on, and the checks beside the takes' own.
fn print_table(name: &str, takes: &str, replayed: &[(String, Replayed)]) {
    let of =
        |f: &dyn Fn(&Replayed) -> f64| -> Vec<f64> { replayed.iter().map(|(_, r)| f(r)).collect() };
    let q = |v: &[f64], p: f64| quantile(v, p).map_or("-".into(), |x| format!("{x:.2}"));
    let headings = of(&|r| r.heading_error_deg);
    let speeds = of(&|r| (r.walked_speed - r.take_speed).abs());
    let predicted: Vec<&Checks> = replayed.iter().map(|(_, r)| &r.predicted).collect();
    let take: Vec<&Checks> = replayed.iter().map(|(_, r)| &r.take).collect();
    let mean = |of: &dyn Fn(&Checks) -> Option<f64>, checks: &[&Checks]| {
        let v: Vec<f64> = checks.iter().filter_map(|c| of(c)).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let show = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.2}"));
    println!(
        "{name}: {} of {takes} replayed, each from its first {REPLAY_SEED} frames, \
         steered by its own controls\n",
        replayed.len()
    );
    println!("| measure | median | 90th percentile |\n|---|---:|---:|");
    println!(
        "| heading error {AFTER_S} s after the seed (deg) | {} | {} |",
        q(&headings, 0.5),
        q(&headings, 0.9)
    );
    println!(
        "| speed error then (m/s) | {} | {} |\n",
        q(&speeds, 0.5),
        q(&speeds, 0.9)
    );
    println!("| mean over takes | predicted | the takes' own |\n|---|---:|---:|");
    for (label, c) in [
        (
            "foot skating (cm/s)",
            &(|c: &Checks| c.skating_cm_s) as &dyn Fn(&Checks) -> Option<f64>,
        ),
        ("root speed (m/s)", &|c: &Checks| Some(c.root_speed_m_s)),
        ("energy", &|c: &Checks| Some(c.energy)),
        ("plausible frames (%)", &|c: &Checks| {
            Some(100.0 * c.plausible)
        }),
    ] {
        let (ours, theirs) = (mean(c, &predicted), mean(c, &take));
        println!("| {label} | {} | {} |", show(ours), show(theirs));
    }
    let upright = replayed
        .iter()
        .filter(|(_, r)| r.predicted.upright())
        .count();
    println!("\nupright: {upright} of {} replays\n", replayed.len());
}
