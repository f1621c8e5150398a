//! `daelstm predict`: roll a trained model out from a seed and write the predicted motion as BVH,
//! exp-map text or CSV.

use std::ops::Range;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use daelstm_core::Motion;
use daelstm_core::dataset::{DataSpec, DatasetKind, SEED_FRAMES};
use daelstm_core::io::save;
use daelstm_core::predict::predictor::{Model, Precision, Predictor};
use daelstm_core::predict::{SequenceModel, Trained};

use crate::data::{TextFormat, load};

#[derive(Args)]
pub struct PredictArgs {
    /// A trained run folder (lstm3lr, erd, dae-lstm or srnn); repeat to compare several on one seed.
    #[arg(long, required = true)]
    model: Vec<PathBuf>,
    /// The seed: a motion file (`.bvh`, or Human3.6M exp-map `.txt`), or a dataset window
    /// `h36m:DIR:S5/walking_1@1087` (the seed's first frame, counted at the model's rate).
    #[arg(long)]
    seed: String,
    /// Seed frames: the last ones of a file, or the window's (the paper: 50).
    #[arg(long, default_value_t = SEED_FRAMES)]
    seed_frames: usize,
    /// Take the seed from these frames of a file instead (`START..END`, at the model's rate).
    #[arg(long)]
    seed_range: Option<String>,
    /// Frames to predict (the paper: 300, 12 s at 25 fps).
    #[arg(long, default_value_t = 300)]
    frames: usize,
    /// Output file: `.bvh` (the seed's own skeleton and channels; exp-map data as ZXY Euler),
    /// `.txt` (exp-map text) or `.csv` (one column per channel). With several models each output
    /// is named after its run folder.
    #[arg(long)]
    out: PathBuf,
    /// Also write the true continuation of the seed (`NAME.truth.EXT`), as far as the data goes.
    #[arg(long)]
    with_ground_truth: bool,
    /// Put the seed in front of the prediction in the output, to watch the transition.
    #[arg(long)]
    include_seed: bool,
    /// The action a model of `train --action-input` plays (default: a dataset window's own).
    #[arg(long)]
    action: Option<String>,
    /// Weights of the inference engine: `f32`, `bf16` (half the bytes read per frame, so faster
    /// where memory bandwidth bounds a step; each weight rounded to 8 significant bits) or `int8`
    /// (a quarter of the bytes; each weight row quantised to 255 levels).
    #[arg(long, default_value_t = Precision::F32)]
    precision: Precision,
    /// Roll a BVH model out without the foot plant: its root as the model predicts it, as
    /// `score` scores it.
    #[arg(long)]
    without_foot_plant: bool,
    /// Also roll each DAE-LSTM out with its D-AE filter off, as `score --without-filter`: the
    /// same LSTM fed back its own unfiltered poses. Written as `NAME.without-filter.EXT`.
    #[arg(long)]
    without_filter: bool,
    /// Also draw the prediction(s), and the ground truth with `--with-ground-truth`, into this
    /// folder: a pose strip (`strip.png`), an animation (`motion.gif`) and a 3D viewer
    /// (`viewer.html`).
    #[arg(long)]
    plots: Option<PathBuf>,
}

pub fn run(args: PredictArgs) -> Result<()> {
    if args.frames == 0 || args.seed_frames == 0 {
        bail!("--frames and --seed-frames must be at least 1");
    }
    // Each rollout: its run folder, whether its filter is off, and its model.
    let mut models = Vec::new();
    for path in &args.model {
        let trained = Trained::load(path).with_context(|| format!("loading {}", path.display()))?;
        let model = |m: Model| m.with_precision(args.precision);
        models.push((path, false, model(Model::from_trained(&trained))));
        if let (true, SequenceModel::DaeLstm(m)) = (args.without_filter, &trained.model) {
            models.push((
                path,
                true,
                model(Model::new(trained.state.clone(), &m.lstm)),
            ));
        }
    }
    let fps = models[0].2.fps();
    if let Some((path, _, other)) = models.iter().find(|(_, _, m)| m.fps() != fps) {
        bail!(
            "{} was trained at {} fps, {} at {fps} fps: compare models of one frame rate",
            path.display(),
            other.fps(),
            args.model[0].display()
        );
    }
    let (raw, window) = load_seed(&args.seed)?;
    let window_start = window.as_ref().map(|(start, _)| *start);
    for (path, _, model) in &models {
        if let Some(difference) = model.skeleton().layout_difference(&raw.skeleton) {
            bail!(
                "{} was trained on another skeleton than the seed's ({difference}): seed it with \
                 motion of its training data",
                path.display(),
            );
        }
    }
    let clip = raw.resample(fps)?;
    let seed_frames = seed_frames(&args, &clip, window_start)?;
    let seed_start = seed_frames.start;
    let seed = clip.slice(seed_frames)?;
    println!(
        "seed: {} frames of {} at {fps} fps (from frame {seed_start})",
        seed.num_frames(),
        args.seed
    );
    let mut drawn = Vec::new();
    for (path, unfiltered, model) in &models {
        let mut predictor = match model.run().action_input.as_slice() {
            [] => Predictor::new(model, seed.frames.view())?,
            classes => {
                let action = args
                    .action
                    .clone()
                    .or_else(|| window.as_ref().map(|(_, action)| action.clone()))
                    .with_context(|| {
                        format!(
                            "{} reads the seed's action: give --action, one of {}",
                            path.display(),
                            classes.join(", ")
                        )
                    })?;
                Predictor::acting(model, &[seed.frames.view()], &[&action])?
            }
        };
        if args.without_foot_plant {
            predictor = predictor.without_foot_plant();
        }
        let frames = predictor.rollout(args.frames).remove(0);
        let mut predicted = Motion::new(seed.skeleton.clone(), fps, frames)?;
        if args.include_seed {
            predicted = seed.concat(&predicted)?;
        }
        let tag = unfiltered.then_some("without-filter");
        let out = output_path(&args.out, path, args.model.len() > 1, tag);
        save(&predicted, &out, None)?;
        let name = crate::render::run_name(path);
        let name = if *unfiltered {
            format!("{name} without filter")
        } else {
            name
        };
        println!(
            "{name} ({}): wrote {} ({} frames)",
            model.run().model,
            out.display(),
            predicted.num_frames()
        );
        drawn.push((name, predicted));
    }
    let mut drawn_truth = None;
    if args.with_ground_truth {
        let after = seed_start + seed.num_frames();
        let end = (after + args.frames).min(clip.num_frames());
        let mut truth = clip.slice(after..end)?;
        if truth.num_frames() < args.frames {
            println!(
                "the data holds {} frames after the seed, not {}",
                truth.num_frames(),
                args.frames
            );
        }
        if truth.num_frames() == 0 {
            // The seed alone is no ground truth, with --include-seed or without.
            println!("no ground truth written: the seed ends the clip");
        } else {
            if args.include_seed {
                truth = seed.concat(&truth)?;
            }
            let out = output_path(&args.out, &args.model[0], false, Some("truth"));
            save(&truth, &out, None)?;
            println!(
                "ground truth: wrote {} ({} frames)",
                out.display(),
                truth.num_frames()
            );
            drawn_truth = Some(truth);
        }
    }
    if let Some(dir) = &args.plots {
        let seed_name = Path::new(&args.seed)
            .file_name()
            .map_or_else(|| args.seed.clone(), |n| n.to_string_lossy().into_owned());
        let title = format!("prediction from {seed_name}");
        crate::render::prediction_plots(dir, &title, drawn_truth.as_ref(), &drawn)?;
    }
    Ok(())
}

/// The seed's motion at its file's rate, and a dataset window's first frame and action.
fn load_seed(seed: &str) -> Result<(Motion, Option<(usize, String)>)> {
    if Path::new(seed).exists() {
        Ok((load(Path::new(seed), TextFormat::H36m)?, None))
    } else {
        let (clip, start, action) = dataset_window(seed)?;
        Ok((clip, Some((start, action))))
    }
}

/// The seed's frames in `clip` (at the model's rate): `--seed-range`, the window's, or the last.
fn seed_frames(
    args: &PredictArgs,
    clip: &Motion,
    window_start: Option<usize>,
) -> Result<Range<usize>> {
    let (n, fps) = (clip.num_frames(), clip.fps);
    let start = match (&args.seed_range, window_start) {
        (Some(range), _) => {
            let (a, b) = range
                .split_once("..")
                .and_then(|(a, b)| Some((a.parse::<usize>().ok()?, b.parse::<usize>().ok()?)))
                .with_context(|| format!("--seed-range {range}: expected START..END"))?;
            if a >= b || b > n {
                bail!("--seed-range {range}: the clip has frames 0..{n} at {fps} fps");
            }
            return Ok(a..b);
        }
        (None, Some(start)) => start,
        (None, None) => n.saturating_sub(args.seed_frames),
    };
    if start + args.seed_frames > n {
        bail!(
            "{}: a {}-frame seed from frame {start} needs {} frames, the clip has {n} at {fps} fps",
            args.seed,
            args.seed_frames,
            start + args.seed_frames
        );
    }
    Ok(start..start + args.seed_frames)
}

/// `h36m:DIR:S5/walking_1@1087`: the clip at its file's rate, the seed's first frame, its action.
fn dataset_window(seed: &str) -> Result<(Motion, usize, String)> {
    let usage = || {
        format!(
            "--seed {seed}: not a file, nor a window like h36m:DIR:S5/walking_1@1087 \
             (for BVH data pass the file itself)"
        )
    };
    let (spec, window) = seed.rsplit_once(':').with_context(usage)?;
    let (clip, start) = window.split_once('@').with_context(usage)?;
    let start: usize = start.parse().ok().with_context(usage)?;
    let spec: DataSpec = spec.parse()?;
    if spec.kind != DatasetKind::H36m {
        bail!(usage());
    }
    let (subject, take) = clip.split_once('/').with_context(usage)?;
    let (action, sub) = take.rsplit_once('_').with_context(usage)?;
    let sub: u32 = sub.parse().ok().with_context(usage)?;
    let index = spec.index()?;
    let clip = index.clip(subject, action, sub)?;
    Ok((index.load(clip)?, start, action.to_string()))
}

/// `out` itself, or with the run folder's name (several models) and a tag before its extension.
fn output_path(out: &Path, model: &Path, by_model: bool, tag: Option<&str>) -> PathBuf {
    if !by_model && tag.is_none() {
        return out.to_path_buf();
    }
    let stem = out
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let ext = out
        .extension()
        .map_or_else(String::new, |e| e.to_string_lossy().into_owned());
    let mut name = stem;
    if by_model {
        let run = model
            .file_name()
            .map_or_else(|| "model".into(), |n| n.to_string_lossy());
        name = format!("{name}.{run}");
    }
    if let Some(tag) = tag {
        name = format!("{name}.{tag}");
    }
    out.with_file_name(format!("{name}.{ext}"))
}
