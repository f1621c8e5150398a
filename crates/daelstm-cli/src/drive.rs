//! `daelstm drive`: steer a character of a steerable model (paper section 6.5) by a script of
//! timed commands; print how well it followed them and whether it kept walking, write BVH and
//! pictures.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use daelstm_core::Motion;
use daelstm_core::features::RootMotion;
use daelstm_core::io::bvh::{load_bvh, save_bvh};
use daelstm_core::predict::drive::{BUILT_IN, Script, drive};
use daelstm_core::predict::predictor::Predictor;
use daelstm_core::steering::Steering;
use daelstm_metrics::locomotion::SPAN_S;
use daelstm_metrics::plot::curves::{Chart, Series};
use daelstm_metrics::steering::{Followed, measure, quantile};
use glam::DQuat;

#[derive(Args)]
pub struct DriveArgs {
    /// A steerable run folder (`train --control heading,speed`).
    #[arg(long)]
    model: PathBuf,
    /// A BVH take of the model's skeleton; its last --seed-frames frames seed the character.
    #[arg(long)]
    seed: PathBuf,
    /// Seed frames, taken from the end of --seed.
    #[arg(long, default_value_t = 50)]
    seed_frames: usize,
    /// Timed commands: a file of `SECONDS HEADING_DEGREES SPEED_M_S` lines, or a built-in
    /// script: straight, circle, zigzag, ramp, stop-and-go.
    #[arg(long, default_value = "straight")]
    script: String,
    /// Seconds to drive.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Where to write drive.bvh, measures.json and pictures/.
    #[arg(long, default_value = "runs/drive")]
    out: PathBuf,
}

pub fn run(args: DriveArgs) -> Result<()> {
    let (model, name, range) = crate::demo::load_run(&args.model)?;
    let RootMotion::Facing(steering) = model.run().root else {
        bail!("{name} was trained without controls: train it with --control heading,speed");
    };
    let take = load_bvh(&args.seed)?.resample(model.fps())?;
    let take_name = args.seed.display().to_string();
    if let Some(difference) = model.skeleton().layout_difference(&take.skeleton) {
        bail!("{name} was trained on another skeleton than {take_name}'s ({difference})");
    }
    let n = take.num_frames();
    if n < args.seed_frames || args.seed_frames == 0 {
        bail!(
            "{take_name} has {n} frames; the seed takes --seed-frames {}",
            args.seed_frames
        );
    }
    let seed = take.slice(n - args.seed_frames..n)?;
    let script = match Script::built_in(&args.script, args.seconds) {
        Some(s) => s,
        None => {
            let path = PathBuf::from(&args.script);
            let text = std::fs::read_to_string(&path).with_context(|| {
                format!(
                    "reading the script {}: neither a file nor a built-in ({})",
                    path.display(),
                    BUILT_IN.join(", ")
                )
            })?;
            Script::parse(&text, &path)?
        }
    };
    let fps = model.fps();
    let frames = (args.seconds * fps).round() as usize;
    if frames < 2 {
        bail!(
            "--seconds {} is less than two frames at {fps} fps",
            args.seconds
        );
    }
    println!(
        "driving {name} from the last {} frames of {take_name} for {:.0} s ({frames} frames), \
         script `{}` of {} commands",
        args.seed_frames,
        args.seconds,
        args.script,
        script.commands.len()
    );
    let mut predictor = Predictor::new(&model, seed.frames.view())?;
    let walked = drive(&mut predictor, &script, frames)?;
    let motion = Motion::new(take.skeleton.clone(), fps, walked.frames.clone())?;

    let clips = (take.frames.view(), seed.frames.view());
    let m = measure(
        &range,
        &take.skeleton,
        clips,
        &walked,
        fps,
        steering.units_per_metre,
    )?;
    print_followed(&m.followed);
    println!(
        "\n| span | energy | root speed (m/s) | plausible frames | upright |\n|---|---:|---:|---:|---|"
    );
    for (k, c) in m.spans.iter().enumerate() {
        println!(
            "| {}-{} s | {:.2} | {:.2} | {:.1}% | {} |",
            k as f64 * SPAN_S,
            (k + 1) as f64 * SPAN_S,
            c.energy,
            c.root_speed_m_s,
            100.0 * c.plausible,
            if c.upright() { "yes" } else { "no" }
        );
    }
    let skating = |c: &daelstm_metrics::plausibility::Checks| {
        c.skating_cm_s
            .map_or("no contact".into(), |s| format!("{s:.1} cm/s"))
    };
    println!(
        "\nfoot skating: {} (the seed take's own: {}); largest tilt {:.0} degrees",
        skating(&m.whole),
        skating(&m.take),
        m.whole.max_tilt_deg
    );
    if let Some((joint, share)) = &m.whole.worst_joint {
        println!(
            "plausible frames: {:.1}%; the joint most often outside the training range: {joint}, \
             {:.1}% of frames",
            100.0 * m.whole.plausible,
            100.0 * share
        );
    }

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let bvh = args.out.join("drive.bvh");
    save_bvh(&seed.concat(&motion)?, &bvh)?;
    let json = serde_json::json!({
        "model": name,
        "seed": take_name,
        "script": args.script,
        "seconds": args.seconds,
        "followed": m.followed,
        "energy_per_10_s": m.spans.iter().map(|c| c.energy).collect::<Vec<_>>(),
        "plausible": m.whole.plausible,
        "upright": m.whole.upright(),
        "skating_cm_s": m.whole.skating_cm_s,
        "seed_take_skating_cm_s": m.take.skating_cm_s,
    });
    let measures = args.out.join("measures.json");
    daelstm_core::io::write_atomically(&measures, serde_json::to_string_pretty(&json)?.as_bytes())?;
    let pictures = args.out.join("pictures");
    crate::render::prediction_plots(
        &pictures,
        &format!("{name}: `{}` for {:.0} s", args.script, args.seconds),
        None,
        &[("drive".into(), motion)],
    )?;
    let path = pictures.join("path.png");
    path_plot(&walked, &seed, &steering, &script, &path)?;
    println!(
        "\nwrote {}, {} and {}",
        bvh.display(),
        measures.display(),
        pictures.display()
    );
    Ok(())
}

/// Prints each command's result and the medians the steering issue sets targets on.
fn print_followed(results: &[Followed]) {
    println!(
        "\n| command at (s) | heading asked (deg) | speed asked (m/s) | heading error 1 s later (deg) \
         | speed 1 s later (m/s) | turned by warps (deg) |\n|---:|---:|---:|---:|---:|---:|"
    );
    for f in results {
        println!(
            "| {:.1} | {:.0} | {:.2} | {:.1} | {:.2} | {:.1} |",
            f.at, f.heading_deg, f.speed, f.heading_error_deg, f.walked_speed, f.warped_deg
        );
    }
    let headings: Vec<f64> = results.iter().map(|f| f.heading_error_deg).collect();
    let speeds: Vec<f64> = results.iter().map(Followed::speed_error).collect();
    let show = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.2}"));
    println!(
        "\nheading error: median {} deg, 90th percentile {}; speed error: median {} m/s",
        show(quantile(&headings, 0.5)),
        show(quantile(&headings, 0.9)),
        show(quantile(&speeds, 0.5)),
    );
}

/// The walked path seen from above beside the commanded one, in metres.
fn path_plot(
    walked: &daelstm_core::predict::drive::Drive,
    seed: &Motion,
    steering: &Steering,
    script: &Script,
    out: &std::path::Path,
) -> Result<()> {
    let (m, fps) = (steering.units_per_metre, seed.fps);
    let origin = walked.at[0];
    let points: Vec<(f64, f64)> = walked
        .at
        .iter()
        .map(|p| ((p.x - origin.x) / m, (p.z - origin.z) / m))
        .collect();
    // Where the commands lead: the seed's direction over its last second, turned by each
    // heading. (The walk's own first second already turns to the first command.)
    let body = seed.skeleton.body_root();
    let at = |t: usize| daelstm_core::fk::pose(&seed.skeleton, seed.frames.row(t))[body].0;
    let last = seed.num_frames() - 1;
    let start = (at(last) - at(last.saturating_sub(fps.round() as usize))).with_y(0.0);
    let ahead = if start.length() > 0.0 {
        start.normalize()
    } else {
        glam::DVec3::Z
    };
    let mut at = glam::DVec3::ZERO;
    let mut asked = vec![(0.0, 0.0)];
    for t in 0..walked.at.len() {
        let c = script.at(t as f64 / fps);
        at += DQuat::from_rotation_y(c.heading_deg.to_radians()) * ahead * (c.speed / fps);
        asked.push((at.x, at.z));
    }
    let mut chart = Chart::new("path seen from above", "x (m)", "z (m)");
    chart.from_zero = false;
    chart.equal_axes = true;
    chart.size = (800, 800);
    chart.draw(
        &[
            Series::new("walked", points),
            Series::new("commanded", asked),
        ],
        out,
    )?;
    Ok(())
}
