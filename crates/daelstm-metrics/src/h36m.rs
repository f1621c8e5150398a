//! The standard Human3.6M evaluation (Martinez et al. 2017): statistics from the training subjects,
//! test windows on S5 at 25 fps, and the Euler-angle error of a predictor on each of them.

use daelstm_core::dataset::{
    DatasetIndex, H36M_TEST_SUBJECT, H36M_TRAIN_SUBJECTS, SEED_FRAMES, TARGET_FRAMES, TestWindow,
    WindowCount, window_starts,
};
use daelstm_core::features::{Normalizer, Scaling};
use daelstm_core::{Motion, Result, Skeleton};
use ndarray::{Array2, ArrayView2, s};
use serde::Serialize;

use crate::euler::{REPORT_FRAMES, frame_errors, to_euler};
use crate::plausibility::MotionRange;

/// Subject used for an action when S5 lacks it: S11, the only training subject with every action
/// (S5 discussion is missing from the shared data). Scores on it are marked as such.
pub const FALLBACK_SUBJECT: u32 = 11;

/// One test window with its data, both passed through the normalisation round trip so that
/// constant dimensions hold their training mean, as in Martinez et al.'s evaluation.
#[derive(Clone, Debug)]
pub struct Window {
    /// Where the window is.
    pub window: TestWindow,
    /// `SEED_FRAMES` full frames.
    pub seed: Array2<f64>,
    /// The frames that follow (`TARGET_FRAMES` for the protocol's windows).
    pub target: Array2<f64>,
}

/// The evaluation set-up: the dataset, its training statistics and the window count.
pub struct Protocol {
    /// The Human3.6M index.
    pub index: DatasetIndex,
    /// Mean / std of the training subjects' frames (all actions, 50 fps).
    pub normalizer: Normalizer,
    /// 8 or 256 windows per action.
    pub count: WindowCount,
    /// Training files that were absent, so statistics were computed without them.
    pub missing_train: Vec<String>,
}

/// The error of one predictor on one action.
#[derive(Clone, Debug, Serialize)]
pub struct ActionScore {
    /// The action.
    pub action: String,
    /// The subject the windows came from (`S5`, or `S11` when S5 lacks the action).
    pub subject: String,
    /// Window starts as `(subaction, first seed frame at 25 fps)`.
    pub windows: Vec<(u32, usize)>,
    /// Mean Euler-angle error over the windows at each of the `TARGET_FRAMES` predicted frames.
    pub per_frame: Vec<f64>,
}

impl ActionScore {
    /// The errors at the protocol's horizons, `(milliseconds, error)`.
    pub fn at_report_frames(&self) -> Vec<(u32, f64)> {
        REPORT_FRAMES
            .iter()
            .map(|&(f, ms)| (ms, self.per_frame[f]))
            .collect()
    }
}

/// The clips of the training subjects, as recorded.
fn train_motions(index: &DatasetIndex) -> Result<Vec<Motion>> {
    index
        .clips
        .iter()
        .filter(|c| {
            H36M_TRAIN_SUBJECTS
                .iter()
                .any(|s| c.subject == format!("S{s}"))
        })
        .map(|c| index.load(c))
        .collect()
}

impl Protocol {
    /// Loads the training subjects' clips of `index` to compute the statistics.
    pub fn new(index: DatasetIndex, count: WindowCount) -> Result<Self> {
        let motions = train_motions(&index)?;
        let views: Vec<_> = motions.iter().map(|m| m.frames.view()).collect();
        let normalizer = Normalizer::fit(Scaling::MeanStd, &views)?;
        let missing_train = index
            .missing
            .iter()
            .filter(|m| {
                H36M_TRAIN_SUBJECTS
                    .iter()
                    .any(|s| m.starts_with(&format!("S{s}/")))
            })
            .cloned()
            .collect();
        Ok(Protocol {
            index,
            normalizer,
            count,
            missing_train,
        })
    }

    /// The bounds of the training subjects' motion at 25 fps, for the long-term checks. One set
    /// of bounds judges every row of a score, baselines included.
    pub fn motion_range(&self) -> Result<MotionRange> {
        let motions = train_motions(&self.index)?
            .into_iter()
            .map(|m| m.resample(25.0))
            .collect::<Result<Vec<_>>>()?;
        let views: Vec<_> = motions.iter().map(|m| m.frames.view()).collect();
        MotionRange::fit(&Skeleton::h36m(), &views, 25.0)
    }

    /// The subject whose windows score `action`: S5 when both its subactions exist, else S11.
    pub fn test_subject(&self, action: &str) -> String {
        let has =
            |s: u32| (1..=2).all(|sub| self.index.clip(&format!("S{s}"), action, sub).is_ok());
        let subject = if has(H36M_TEST_SUBJECT) {
            H36M_TEST_SUBJECT
        } else {
            FALLBACK_SUBJECT
        };
        format!("S{subject}")
    }

    /// The protocol's test windows of `action`, with their seed and `TARGET_FRAMES` ground-truth
    /// frames.
    pub fn windows(&self, action: &str) -> Result<Vec<Window>> {
        self.windows_of(action, TARGET_FRAMES)
    }

    /// Windows of `SEED_FRAMES` plus `target` frames, drawn as the protocol draws its own
    /// ([`window_starts`]): for long horizons, e.g. 12 s (300 frames).
    pub fn windows_of(&self, action: &str, target: usize) -> Result<Vec<Window>> {
        let subject = self.test_subject(action);
        let load = |sub| -> Result<Array2<f64>> {
            let clip = self.index.clip(&subject, action, sub)?;
            let at_25fps = self.index.load(clip)?.resample(25.0)?;
            self.normalizer.round_trip(at_25fps.frames.view())
        };
        let (one, two) = (load(1)?, load(2)?);
        let starts = window_starts(one.nrows(), two.nrows(), self.count.count(), target)?;
        Ok(starts
            .into_iter()
            .map(|(sub, start)| {
                let frames = if sub == 1 { &one } else { &two };
                let seed_end = start + SEED_FRAMES;
                Window {
                    window: TestWindow {
                        action: action.to_string(),
                        subaction: sub,
                        start,
                    },
                    seed: frames.slice(s![start..seed_end, ..]).to_owned(),
                    target: frames.slice(s![seed_end..seed_end + target, ..]).to_owned(),
                }
            })
            .collect())
    }

    /// Scores `predict` (seed frames, number of frames to predict -> predicted full frames) on the
    /// test windows of `action`.
    pub fn score(
        &self,
        action: &str,
        mut predict: impl FnMut(ArrayView2<f64>, usize) -> Result<Array2<f64>>,
    ) -> Result<ActionScore> {
        let skeleton = Skeleton::h36m();
        let windows = self.windows(action)?;
        let mut sum = vec![0.0; TARGET_FRAMES];
        for w in &windows {
            let pred = predict(w.seed.view(), TARGET_FRAMES)?;
            let errors = frame_errors(
                to_euler(&skeleton, w.target.view()).view(),
                to_euler(&skeleton, pred.view()).view(),
            );
            sum.iter_mut().zip(errors).for_each(|(s, e)| *s += e);
        }
        Ok(ActionScore {
            action: action.to_string(),
            subject: self.test_subject(action),
            windows: windows
                .iter()
                .map(|w| (w.window.subaction, w.window.start))
                .collect(),
            per_frame: sum.into_iter().map(|s| s / windows.len() as f64).collect(),
        })
    }
}
