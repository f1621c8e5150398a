//! `daelstm data info | convert`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Subcommand, ValueEnum};
use daelstm_core::convert::{RotationFormat, convert_rotations};
use daelstm_core::dataset::{DataSpec, DatasetKind};
use daelstm_core::features::{FLIP_SPREAD_DEG, Normalizer, Scaling, root_channels_that_flip};
use daelstm_core::io::bvh::load_bvh;
use daelstm_core::io::expmap_text::load_expmap_text;
use daelstm_core::io::{TextLayout, save};
use daelstm_core::steering::Steering;
use daelstm_core::{Axis, Motion, RotationOrder, Skeleton};
use ndarray::ArrayView2;

#[derive(Subcommand)]
pub enum DataCommand {
    /// Skeleton, joints, frame rate, frames and the dimensions a model keeps, of a file
    /// (`.bvh`, or exp-map `.txt` with --format) or a dataset (`h36m:DIR`, `cmu:DIR`, `bvh:DIR`).
    Info {
        /// A file or FORMAT:DIR.
        path: String,
        /// Format of a `.txt` file.
        #[arg(long, value_enum, default_value_t = TextFormat::H36m)]
        format: TextFormat,
    },
    /// Convert exp-map text to BVH (to open a clip in Blender), or BVH to exp-map text.
    Convert {
        /// Input: `.bvh` or exp-map `.txt`.
        input: PathBuf,
        /// Output: `.bvh` or `.txt`.
        output: PathBuf,
        /// Format of a `.txt` input.
        #[arg(long, value_enum, default_value_t = TextFormat::H36m)]
        format: TextFormat,
        /// Euler order of the BVH rotation channels written.
        #[arg(long, default_value = "ZXY")]
        order: String,
        /// The skeleton and rate of a `.txt` input written from a BVH file: that BVH file.
        /// Exp-map text holds no skeleton; without it a `.txt` is read as --format says.
        #[arg(long)]
        skeleton: Option<PathBuf>,
    },
}

/// Which exp-map text layout a `.txt` file has.
#[derive(Clone, Copy, ValueEnum)]
pub enum TextFormat {
    /// Human3.6M, 99 values a frame, 50 fps.
    H36m,
    /// CMU of Li et al., 117 values a frame, 120 fps.
    Cmu,
}

pub fn run(cmd: DataCommand) -> Result<()> {
    match cmd {
        DataCommand::Info { path, format } => info(&path, format),
        DataCommand::Convert {
            input,
            output,
            format,
            order,
            skeleton,
        } => convert(&input, &output, format, &order, skeleton.as_deref()),
    }
}

/// Reads a motion file by its extension.
pub fn load(path: &Path, format: TextFormat) -> Result<Motion> {
    let layout = match format {
        TextFormat::H36m => TextLayout::H36m,
        TextFormat::Cmu => TextLayout::Cmu,
    };
    Ok(daelstm_core::io::load(path, layout)?)
}

fn info(path: &str, format: TextFormat) -> Result<()> {
    if let Ok(spec) = path.parse::<DataSpec>()
        && !Path::new(path).exists()
    {
        return dataset_info(&spec);
    }
    let m = load(Path::new(path), format)?;
    print_motion(path, &[&m]);
    Ok(())
}

fn print_motion(name: &str, motions: &[&Motion]) {
    let m = motions[0];
    let s = &m.skeleton;
    let frames: usize = motions.iter().map(|m| m.num_frames()).sum();
    println!("{name}");
    println!(
        "  skeleton: {} joints, {} channels; root `{}`",
        s.len(),
        s.num_channels(),
        s.joints()[0].name
    );
    println!(
        "  joints: {}",
        s.joints()
            .iter()
            .map(|j| j.name.as_str())
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!(
        "  rate: {} fps; frames: {frames} ({:.1} s)",
        m.fps,
        frames as f64 / m.fps
    );
    let views: Vec<_> = motions.iter().map(|m| m.frames.view()).collect();
    if let Ok(n) = Normalizer::fit(Scaling::MeanStd, &views) {
        println!(
            "  dimensions kept (std >= 1e-4): {} of {}",
            n.feature_dim(),
            n.frame_dim()
        );
    }
    if let Some(advice) = flip_advice(s, &views) {
        println!("  warning: {advice}");
    }
}

/// What to do when the root's Euler angles flip with the way the takes walk
/// ([`root_channels_that_flip`]); `None` when they do not.
pub(crate) fn flip_advice(skeleton: &Skeleton, clips: &[ArrayView2<f64>]) -> Option<String> {
    let flips = root_channels_that_flip(skeleton, clips);
    let fix = match Steering::supports(skeleton) {
        Ok(()) => "train with --control heading,speed, which reads the root in its facing".into(),
        Err(e) => format!("--control heading,speed would read the root in its facing, but {e}"),
    };
    (!flips.is_empty()).then(|| {
        format!(
            "{} spread over more than {FLIP_SPREAD_DEG} degrees across the takes: the root's \
             rotation flips with the way a take walks, and rollouts of a model that reads it so \
             lay the figure down; {fix}",
            flips.join(", ")
        )
    })
}

fn dataset_info(spec: &DataSpec) -> Result<()> {
    let index = spec.index()?;
    let subjects = index.subjects();
    let subjects: Vec<&str> = subjects
        .iter()
        .map(String::as_str)
        .filter(|s| !s.is_empty())
        .collect();
    println!(
        "{} dataset at {}: {} clips, {}",
        match spec.kind {
            DatasetKind::H36m => "Human3.6M",
            DatasetKind::CmuExpmap => "CMU exp-map",
            DatasetKind::Bvh => "BVH",
        },
        index.root.display(),
        index.clips.len(),
        if subjects.is_empty() {
            "in one folder".to_string()
        } else {
            format!("subjects {}", subjects.join(" "))
        }
    );
    if !index.missing.is_empty() {
        println!(
            "  missing {} files: {}",
            index.missing.len(),
            index.missing.join(" ")
        );
    }
    if let Some(note) = index.copies_note(&[]) {
        println!("  {note}");
    }
    // One skeleton per dataset for exp-map data; BVH folders may mix skeletons, so summarise the
    // clips that share the first one's.
    let motions = index
        .clips
        .iter()
        .map(|c| index.load(c))
        .collect::<Result<Vec<_>, _>>()?;
    // Joints, channels and rate make a layout a model can train on; actors' bone lengths differ
    // within one (Bandai-Namco's three actors).
    let same: Vec<&Motion> = motions
        .iter()
        .filter(|m| m.skeleton.same_layout(&motions[0].skeleton) && m.fps == motions[0].fps)
        .collect();
    if same.len() < motions.len() {
        let first = &motions[0];
        let (i, other) = motions
            .iter()
            .enumerate()
            .find(|(_, m)| !(m.skeleton.same_layout(&first.skeleton) && m.fps == first.fps))
            .expect("a clip unlike the first");
        let why = first
            .skeleton
            .layout_difference(&other.skeleton)
            .unwrap_or_else(|| format!("{} fps against {}", other.fps, first.fps));
        let n = motions.len() - same.len();
        println!(
            "  {n} clip{} of another skeleton or rate than the first ({}: {why}); the summary covers the {} like the first",
            if n == 1 { "" } else { "s" },
            index.clips[i].path.display(),
            same.len()
        );
    }
    let mut offsets: Vec<&daelstm_core::Skeleton> = Vec::new();
    for m in &same {
        if !offsets.iter().any(|s| **s == *m.skeleton) {
            offsets.push(&m.skeleton);
        }
    }
    if offsets.len() > 1 {
        println!(
            "  {} sets of bone offsets (actors) share these joints and channels",
            offsets.len()
        );
    }
    print_motion("  all clips", &same);
    Ok(())
}

fn parse_order(order: &str) -> Result<RotationOrder> {
    let axes: Vec<Axis> = order
        .chars()
        .map(|c| match c.to_ascii_uppercase() {
            'X' => Ok(Axis::X),
            'Y' => Ok(Axis::Y),
            'Z' => Ok(Axis::Z),
            _ => bail!("--order {order}: use three of X, Y, Z such as ZXY"),
        })
        .collect::<Result<_>>()?;
    RotationOrder::ALL
        .into_iter()
        .find(|o| o.0.as_slice() == axes)
        .with_context(|| format!("--order {order}: use three distinct axes such as ZXY"))
}

fn convert(
    input: &Path,
    output: &Path,
    format: TextFormat,
    order: &str,
    skeleton: Option<&Path>,
) -> Result<()> {
    let m = match skeleton {
        Some(bvh) => {
            if input.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")) {
                bail!("--skeleton: {} is a BVH file, which names its own", input.display());
            }
            // The exp-map layout `convert X.bvh X.txt` wrote: the BVH's joints, an exp-map each.
            let like = convert_rotations(&load_bvh(bvh)?, RotationFormat::ExpMap)?;
            load_expmap_text(input, like.skeleton.clone(), like.fps).with_context(|| {
                format!(
                    "{}: read with the skeleton of {} ({} values a frame)",
                    input.display(),
                    bvh.display(),
                    like.skeleton.num_channels()
                )
            })?
        }
        None => load(input, format).with_context(|| {
            "exp-map text holds no skeleton: read one written from a BVH file with --skeleton FILE.bvh"
        })?,
    };
    save(&m, output, Some(parse_order(order)?))?;
    println!(
        "wrote {} ({} frames at {} fps)",
        output.display(),
        m.num_frames(),
        m.fps
    );
    Ok(())
}
