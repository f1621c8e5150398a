//! Does a long locomotion rollout keep walking like a person? The targets of the long-term issue,
//! each measured by [`crate::plausibility`] and marked pass or fail.

use daelstm_core::{Result, Skeleton};
use ndarray::ArrayView2;
use serde::Serialize;

use crate::plausibility::{Checks, MotionRange};

/// Length of the spans energy and speed are judged over, in seconds.
pub const SPAN_S: f64 = 10.0;
/// Accepted energy against the training data's, in every span.
pub const ENERGY: (f64, f64) = (0.6, 1.6);
/// Accepted root speed against the seed's, in every span.
pub const ROOT_SPEED: (f64, f64) = (0.5, 2.0);
/// The least share of plausible frames.
pub const PLAUSIBLE: f64 = 0.99;
/// The most foot skating, against the ground truth's own.
pub const SKATING: f64 = 2.0;

/// One target, measured.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// What is measured.
    pub measure: String,
    /// The measured value, as printed.
    pub measured: String,
    /// The target, as printed.
    pub target: String,
    /// Whether the measured value meets the target.
    pub pass: bool,
}

/// Judges a `prediction` that follows `seed`, against the recorded `truth` (the take itself, for
/// its own foot skating). All are full frames of `skeleton` at `fps`.
pub fn judge(
    range: &MotionRange,
    skeleton: &Skeleton,
    seed: ArrayView2<f64>,
    prediction: ArrayView2<f64>,
    truth: ArrayView2<f64>,
    fps: f64,
) -> Result<Vec<Verdict>> {
    // The rollout walks on its seed's floor; the take on its own.
    let floor = range.floor(skeleton, seed);
    let spans = range.check_spans(skeleton, prediction, fps, SPAN_S, floor)?;
    let whole = range.check(skeleton, prediction, fps, floor)?;
    let seed_speed = range.check(skeleton, seed, fps, floor)?.root_speed_m_s;
    let truth = range.check(skeleton, truth, fps, range.floor(skeleton, truth))?;
    let span_range = |f: &dyn Fn(&Checks) -> f64| {
        let v: Vec<f64> = spans.iter().map(f).collect();
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let inside = |(lo, hi): (f64, f64), (a, b): (f64, f64)| lo >= a && hi <= b;
    let energy = span_range(&|c| c.energy);
    let speed = span_range(&|c| {
        if seed_speed > 0.0 {
            c.root_speed_m_s / seed_speed
        } else {
            f64::INFINITY
        }
    });
    let per_span = format!("each {SPAN_S:.0} s span");
    let skating = match (whole.skating_cm_s, truth.skating_cm_s) {
        (Some(p), Some(t)) => Verdict {
            measure: "foot skating (cm/s on the floor)".into(),
            measured: format!("{p:.1} (truth {t:.1})"),
            target: format!("<= {SKATING} x the truth's"),
            pass: p <= SKATING * t,
        },
        (p, _) => Verdict {
            measure: "foot skating (cm/s on the floor)".into(),
            measured: match p {
                Some(p) => format!("{p:.1} (the truth never touches the floor)"),
                None => "no foot touches the floor".into(),
            },
            target: format!("<= {SKATING} x the truth's"),
            pass: false,
        },
    };
    Ok(vec![
        Verdict {
            measure: "energy against the training data".into(),
            measured: format!(
                "{:.2} to {:.2} (take {:.2})",
                energy.0, energy.1, truth.energy
            ),
            target: format!("{} to {}, {per_span}", ENERGY.0, ENERGY.1),
            pass: inside(energy, ENERGY),
        },
        Verdict {
            measure: "root speed against the seed's".into(),
            measured: format!(
                "{:.2} to {:.2} (seed {seed_speed:.2} m/s)",
                speed.0, speed.1
            ),
            target: format!("{} to {}, {per_span}", ROOT_SPEED.0, ROOT_SPEED.1),
            pass: inside(speed, ROOT_SPEED),
        },
        Verdict {
            measure: "upright (root height and tilt in the training range)".into(),
            measured: format!(
                "{:.1}% of frames out of range, tilt up to {:.0} degrees (limit {:.0}, take {:.0})",
                100.0 * whole.height_outside.max(whole.tilted),
                whole.max_tilt_deg,
                range.tilt_limit_deg(),
                truth.max_tilt_deg
            ),
            target: "every frame".into(),
            pass: whole.upright(),
        },
        Verdict {
            measure: "plausible frames (every joint angle in the training range)".into(),
            measured: match &whole.worst_joint {
                Some((joint, share)) => format!(
                    "{:.1}% ({joint} out of range in {:.1}%)",
                    100.0 * whole.plausible,
                    100.0 * share
                ),
                None => format!("{:.1}%", 100.0 * whole.plausible),
            },
            target: format!(">= {:.0}%", 100.0 * PLAUSIBLE),
            pass: whole.plausible >= PLAUSIBLE,
        },
        skating,
    ])
}

/// Several motions' verdicts on the same measures as one markdown table, a column each.
pub fn to_markdown(columns: &[(&str, &[Verdict])]) -> String {
    let Some((_, first)) = columns.first() else {
        return String::new();
    };
    let names: String = columns.iter().map(|(n, _)| format!(" {n} |")).collect();
    let mut s = format!(
        "| measure | target |{names}\n|---|---|{}\n",
        "---|".repeat(columns.len())
    );
    for (k, v) in first.iter().enumerate() {
        s += &format!("| {} | {} |", v.measure, v.target);
        for (_, verdicts) in columns {
            let v = &verdicts[k];
            s += &format!(" {} {} |", if v.pass { "pass" } else { "FAIL" }, v.measured);
        }
        s += "\n";
    }
    s
}
