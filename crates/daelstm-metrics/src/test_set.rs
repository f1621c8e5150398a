//! The test windows of the benchmark protocols: Human3.6M's Martinez windows, CMU's test split
//! and a BVH folder's validation files, each drawn as `daelstm score` scores them.

use std::path::Path;
use std::sync::Arc;

use daelstm_core::dataset::numpy_random::RandomState;
use daelstm_core::dataset::{
    DataSpec, DatasetIndex, DatasetKind, SEED_FRAMES, TARGET_FRAMES, TEST_WINDOW_SEED, WindowCount,
};
use daelstm_core::error::{Error, Result};
use daelstm_core::predict::predictor::Model;
use daelstm_core::run::RANGE_FILE;
use daelstm_core::train::data::bvh_validation;
use daelstm_core::{Motion, Skeleton};
use ndarray::s;

use crate::classifier::label_of;
use crate::evaluation::{Metric, TestCase, WindowGroup};
use crate::h36m::Protocol;
use crate::plausibility::MotionRange;

/// Which files of a BVH folder are scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    /// The files the models held out for validation, by their seed's split.
    Validation,
    /// Every file of the models' skeleton, such as a folder of one's own test clips.
    All,
}

/// What a test set is drawn by: the choices of the `daelstm score` command line.
#[derive(Clone, Debug)]
pub struct TestSetOptions {
    /// Test windows per action on Human3.6M, or per file on CMU and BVH.
    pub windows: usize,
    /// The actions to score; empty for the paper's four on Human3.6M, else every action.
    pub actions: Vec<String>,
    /// Which files of a BVH folder to score; CMU and Human3.6M take their test split.
    pub split: Split,
    /// The metrics asked: plausible needs the training bounds, classifier skips the pooled group.
    pub metrics: Vec<Metric>,
    /// How far the long windows of CMU and BVH predict: `12s`, `4000ms` or frames.
    pub horizon: String,
}

/// The windows of one group to score, usually one action.
#[derive(Clone, Debug)]
pub struct TestGroup {
    /// The protocol's windows of 4 s, on Human3.6M only.
    pub protocol: Option<WindowGroup>,
    /// The long windows up to the horizon, where long windows are scored.
    pub long: Option<WindowGroup>,
    /// Text after the group's heading: its files, or the subject that stands in for S5.
    pub note: String,
}

/// The windows and their provenance, for every action to score.
#[derive(Clone, Debug)]
pub struct TestSet {
    /// The skeleton of every window's frames.
    pub skeleton: Arc<Skeleton>,
    /// The frame rate of every window.
    pub fps: f64,
    /// The groups to score, in the order of the report.
    pub groups: Vec<TestGroup>,
    /// What the data is and where it is, for the report's header.
    pub data: String,
    /// How the windows were drawn, and which files were left out.
    pub windows: String,
    /// How many of the dataset's files were used.
    pub files_used: usize,
    /// Files the dataset index expected but did not find.
    pub files_missing: Vec<String>,
    /// Files too short for one window, each with its length in frames.
    pub files_short: Vec<String>,
    /// Which training files of the scored actions copy a test file, if any.
    pub copies: Option<String>,
    /// The training data's bounds, when the plausible metric is asked.
    pub range: Option<MotionRange>,
}

/// Frames of `horizon`, given as `12s`, `4000ms` or `300` frames, at `fps`.
pub fn horizon_frames(horizon: &str, fps: f64) -> Result<usize> {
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
    .ok_or_else(|| {
        Error::invalid(
            format!("--horizon {horizon}"),
            "give seconds (12s), milliseconds or frames",
        )
    })?;
    Ok(frames.round() as usize)
}

/// The frames to predict of a group's longest window.
pub fn longest(group: &WindowGroup) -> usize {
    group
        .cases
        .iter()
        .map(|c| c.target.nrows())
        .max()
        .unwrap_or(0)
}

/// Martinez et al.'s windows of each Human3.6M action, and long ones of `long` frames if given.
pub fn h36m(spec: &DataSpec, options: &TestSetOptions, long: Option<usize>) -> Result<TestSet> {
    let count = match options.windows {
        0 => {
            return Err(Error::invalid(
                "--windows 0",
                "score at least one window per action",
            ));
        }
        8 => WindowCount::Eight,
        256 => WindowCount::TwoFiftySix,
        n => WindowCount::Drawn(n),
    };
    let protocol = Protocol::new(spec.index()?, count)?;
    let actions = if options.actions.is_empty() {
        ["walking", "eating", "smoking", "discussion"]
            .map(String::from)
            .to_vec()
    } else {
        options.actions.clone()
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
        groups.push(TestGroup {
            protocol: Some(group(TARGET_FRAMES)?),
            long: long.map(group).transpose()?,
            note,
        });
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
        copies: protocol.index.copies_note(&actions),
        range: options
            .metrics
            .contains(&Metric::Plausible)
            .then(|| protocol.motion_range())
            .transpose()?,
    })
}

/// CMU's test split, or a BVH folder's files, with `options.windows` windows from each file.
///
/// `model` is the first model and its run folder; without one, for the baseline alone, the
/// first file gives the skeleton and the rate.
pub fn files(
    spec: &DataSpec,
    options: &TestSetOptions,
    model: Option<(&Model, &Path)>,
) -> Result<TestSet> {
    let mut like: Option<(Arc<Skeleton>, f64)> =
        model.map(|(m, _)| (Arc::new(m.skeleton().clone()), m.fps()));
    let split_seed = model.map_or(0, |(m, _)| m.run().train.seed);
    if model.is_none() && spec.kind == DatasetKind::Bvh && options.split == Split::Validation {
        return Err(Error::invalid(
            format!("--data bvh:{}", spec.dir.display()),
            "the validation split is a model's; score the baseline alone on every file with \
             --split all",
        ));
    }
    let index: DatasetIndex = spec.index()?;
    let plausible = options.metrics.contains(&Metric::Plausible);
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
            return Err(Error::invalid(
                spec.dir.display().to_string(),
                format!(
                    "its first file {} has another skeleton than the models' ({difference}): \
                     score a model on the data it was trained on",
                    clip.path.display(),
                ),
            ));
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
        return Err(Error::invalid(
            spec.dir.display().to_string(),
            "no test clips",
        ));
    };
    // Training kept the files of its first file's skeleton: so that the validation files are
    // the same ones, so does scoring.
    let skeleton = first.skeleton.clone();
    let before = motions.len();
    motions.retain(|(_, _, m)| m.skeleton.same_layout(&skeleton));
    let other_skeletons = before - motions.len();
    if spec.kind != DatasetKind::Bvh && options.split == Split::All {
        return Err(Error::invalid(
            "--split all",
            "for BVH folders; CMU and Human3.6M score their test split",
        ));
    }
    if spec.kind == DatasetKind::Bvh && options.split == Split::Validation {
        let valid = bvh_validation(motions.len(), split_seed);
        let (test, rest): (Vec<_>, Vec<_>) = motions
            .into_iter()
            .enumerate()
            .partition(|(i, _)| valid.contains(i));
        if test.is_empty() {
            return Err(Error::invalid(
                spec.dir.display().to_string(),
                format!(
                    "the models' validation split holds none of its {} files: score them all \
                     with --split all",
                    rest.len()
                ),
            ));
        }
        motions = test.into_iter().map(|(_, m)| m).collect();
        if plausible {
            train = rest.into_iter().map(|(_, (_, _, m))| m).collect();
        }
    }
    let range = if plausible && options.split == Split::All {
        // Every file is a test file: the bounds are those the first model saved of its own
        // training data.
        let Some((_, run)) = model else {
            return Err(Error::invalid(
                "--metrics plausible --split all",
                "needs a --model, whose range.json it judges by",
            ));
        };
        let path = run.join(RANGE_FILE);
        let bytes = std::fs::read(&path).map_err(|e| {
            Error::invalid(
                "--metrics plausible --split all",
                format!(
                    "the training range of the first model ({}), which `daelstm train` writes: {e}",
                    path.display()
                ),
            )
        })?;
        Some(
            serde_json::from_slice(&bytes)
                .map_err(|e| Error::invalid(path.display().to_string(), e.to_string()))?,
        )
    } else if plausible {
        let views: Vec<_> = train.iter().map(|m| m.frames.view()).collect();
        Some(MotionRange::fit(&skeleton, &views, fps).map_err(|e| {
            Error::invalid(
                "--metrics plausible",
                format!("the training files of {}: {e}", spec.dir.display()),
            )
        })?)
    } else {
        None
    };
    let target = horizon_frames(&options.horizon, fps)?;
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
    if !options.actions.is_empty() {
        labels.retain(|l| options.actions.contains(l));
    }
    if labels.is_empty() {
        let longest = short
            .iter()
            .map(|(_, _, m)| m.num_frames())
            .max()
            .unwrap_or(0);
        return Err(Error::invalid(
            spec.dir.display().to_string(),
            format!(
                "no test file has the {} frames at {fps} fps the shortest window needs (16 to \
                 skip, {SEED_FRAMES} of seed, {least} to predict); the longest of its {} has \
                 {longest}",
                SEED_FRAMES + least + 17,
                short.len()
            ),
        ));
    }
    let mut groups = Vec::new();
    for label in &labels {
        let files: Vec<_> = long_enough.iter().filter(|(l, _, _)| l == label).collect();
        let mut cases = Vec::new();
        for (_, path, m) in &files {
            let mut rng = RandomState::new(TEST_WINDOW_SEED);
            let span = SEED_FRAMES + reach(m);
            for _ in 0..options.windows {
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
        groups.push(TestGroup {
            protocol: None,
            long: Some(WindowGroup {
                label: label.clone(),
                source: source.clone(),
                cases,
            }),
            note: format!(" ({source})"),
        });
    }
    // One number per horizon for the whole set, as the paper's Table 3 gives: every window of
    // every action. (Not for the classifier, whose groups are the classes it must name.)
    if labels.len() > 1 && !options.metrics.contains(&Metric::Classifier) {
        let cases: Vec<_> = groups
            .iter()
            .flat_map(|g| g.long.iter().flat_map(|g| g.cases.clone()))
            .collect();
        let files = long_enough
            .iter()
            .filter(|(l, _, _)| labels.contains(l))
            .count();
        groups.push(TestGroup {
            protocol: None,
            long: Some(WindowGroup {
                label: "all".into(),
                source: format!("{files} files"),
                cases,
            }),
            note: format!(" (every window above, {files} files)"),
        });
    }
    Ok(TestSet {
        skeleton,
        fps,
        groups,
        data: format!(
            "{} ({:?}) at {fps} fps: {}",
            spec.dir.display(),
            spec.kind,
            match (spec.kind, options.split) {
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
                options.windows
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
        copies: None,
        range,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizons_in_seconds_milliseconds_and_frames() {
        assert_eq!(horizon_frames("12s", 25.0).unwrap(), 300);
        assert_eq!(horizon_frames("4000ms", 25.0).unwrap(), 100);
        assert_eq!(horizon_frames("80ms", 30.0).unwrap(), 2);
        assert_eq!(horizon_frames(" 300 ", 120.0).unwrap(), 300);
        assert_eq!(horizon_frames("0.5s", 60.0).unwrap(), 30);
    }

    #[test]
    fn a_bad_horizon_names_the_flag() {
        for bad in ["twelve", "0", "10ms", "-3s", "inf", ""] {
            let err = horizon_frames(bad, 25.0).unwrap_err().to_string();
            assert_eq!(
                err,
                format!("--horizon {bad}: give seconds (12s), milliseconds or frames")
            );
        }
    }

    #[test]
    fn the_longest_window_counts() {
        let case = |n: usize| TestCase {
            id: String::new(),
            seed: ndarray::Array2::zeros((SEED_FRAMES, 3)),
            target: ndarray::Array2::zeros((n, 3)),
        };
        let group = WindowGroup {
            label: "walking".into(),
            source: "S5".into(),
            cases: vec![case(40), case(100), case(7)],
        };
        assert_eq!(longest(&group), 100);
        let empty = WindowGroup {
            cases: Vec::new(),
            ..group
        };
        assert_eq!(longest(&empty), 0);
    }

    #[test]
    fn no_windows_is_refused_before_any_file_is_read() {
        let spec: DataSpec = "h36m:/nonexistent/daelstm".parse().unwrap();
        let options = TestSetOptions {
            windows: 0,
            actions: Vec::new(),
            split: Split::Validation,
            metrics: vec![Metric::Euler],
            horizon: "4s".into(),
        };
        let err = h36m(&spec, &options, None).unwrap_err().to_string();
        assert_eq!(err, "--windows 0: score at least one window per action");
    }

    #[test]
    fn the_validation_split_needs_a_model() {
        let spec: DataSpec = "bvh:/nonexistent/daelstm".parse().unwrap();
        let options = TestSetOptions {
            windows: 8,
            actions: Vec::new(),
            split: Split::Validation,
            metrics: vec![Metric::Mpjpe],
            horizon: "4s".into(),
        };
        let err = files(&spec, &options, None).unwrap_err().to_string();
        assert!(
            err.starts_with("--data bvh:/nonexistent/daelstm: the validation split is a model's"),
            "{err}"
        );
    }
}
