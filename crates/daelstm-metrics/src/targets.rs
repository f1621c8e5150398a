//! The long-term issue's targets on Human3.6M, judged from a score report (`daelstm score
//! --long`): energy kept, the action recognised, the paper's dependency F1, NPSS below the
//! baselines, plausible upright frames, and the short term not given up for any of it.

use serde::Serialize;

use crate::evaluation::GroupScore;
use crate::report::GroupReport;

/// Energy ratio accepted in every second of the horizon.
pub const ENERGY: (f64, f64) = (0.5, 1.6);
/// Seconds at which the seed's class is checked.
pub const CLASS_SECONDS: [f64; 3] = [4.0, 8.0, 12.0];
/// P(walking) a walking rollout must keep.
pub const WALKING_CLASS: f64 = 0.5;
/// Other actions keep this share of the ground truth's own P(class).
pub const CLASS_SHARE: f64 = 0.7;
/// Share of frames whose every joint angle lies in the training range.
pub const PLAUSIBLE: f64 = 0.99;
/// The residual GRU's published mean over walking, eating and smoking at 80-400 ms.
pub const RESIDUAL_GRU_MEAN: f64 = 0.62;
/// Horizons of that mean, in ms.
const GRU_HORIZONS_MS: [u32; 4] = [80, 160, 320, 400];

/// The paper's DAE-LSTM dependency F1 at 2, 4, 8 and 12 s (its Table 4).
pub fn paper_f1(action: &str) -> Option<[f64; 4]> {
    Some(match action {
        "walking" => [0.87, 0.87, 0.99, 0.93],
        "eating" => [0.73, 0.80, 0.99, 0.87],
        "smoking" => [0.87, 0.87, 0.93, 0.73],
        "discussion" => [0.73, 0.87, 0.67, 0.87],
        _ => return None,
    })
}

/// One target for one method.
#[derive(Clone, Debug, Serialize)]
pub struct Verdict {
    /// The action, or the actions a mean is taken over.
    pub action: String,
    /// What is measured, and the bar.
    pub target: String,
    /// The method judged.
    pub method: String,
    /// What it scored.
    pub measured: String,
    /// Whether it meets the target.
    pub pass: bool,
}

fn numbers(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.2}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The rows of real motion that are bars, not judged: the continuation, and another take.
pub const BARS: [&str; 2] = ["ground truth", "another take"];

/// Every target for every method of `groups` (the [`BARS`] rows are not judged).
pub fn judge(groups: &[GroupReport]) -> Vec<Verdict> {
    let mut out = Vec::new();
    for g in groups {
        let truth = g.long.iter().find(|s| s.method == "ground truth");
        let zero = g.long.iter().find(|s| s.method == "zero-velocity");
        let lstm = g.long.iter().find(|s| s.method.starts_with("lstm3lr"));
        for s in g.long.iter().filter(|s| !BARS.contains(&s.method.as_str())) {
            let mut push = |target: String, measured: String, pass: bool| {
                out.push(Verdict {
                    action: g.label.clone(),
                    target,
                    method: s.method.clone(),
                    measured,
                    pass,
                })
            };
            if let Some(e) = &s.energy {
                let r: Vec<f64> = e.iter().map(|b| b.ratio.unwrap_or(f64::NAN)).collect();
                let (lo, hi) = r
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                        (a.min(x), b.max(x))
                    });
                let pass = r.iter().all(|x| (ENERGY.0..=ENERGY.1).contains(x));
                push(
                    format!("energy ratio in {}-{}, every second", ENERGY.0, ENERGY.1),
                    format!("{lo:.2}-{hi:.2}"),
                    pass,
                );
            }
            if let Some(c) = &s.classifier {
                let at = |row: &[(f64, f64)], t: f64| {
                    row.iter().find(|(s, _)| (s - t).abs() < 1e-9).map(|p| p.1)
                };
                let p: Vec<f64> = CLASS_SECONDS.iter().filter_map(|&t| at(c, t)).collect();
                let bars: Vec<f64> = if g.label == "walking" {
                    vec![WALKING_CLASS; p.len()]
                } else {
                    let t = truth.and_then(|t| t.classifier.as_deref()).unwrap_or(&[]);
                    CLASS_SECONDS
                        .iter()
                        .filter_map(|&s| at(t, s).map(|x| CLASS_SHARE * x))
                        .collect()
                };
                if p.len() == CLASS_SECONDS.len() && bars.len() == p.len() {
                    push(
                        format!("P({}) at 4 / 8 / 12 s >= {}", g.label, numbers(&bars)),
                        numbers(&p),
                        p.iter().zip(&bars).all(|(p, b)| p >= b),
                    );
                }
            }
            if let (Some(f1), Some(paper)) = (&s.f1, paper_f1(&g.label))
                && f1.len() == paper.len()
            {
                let v: Vec<f64> = f1.iter().map(|f| f.1).collect();
                push(
                    format!("dependency F1 at 2 / 4 / 8 / 12 s >= {}", numbers(&paper)),
                    numbers(&v),
                    v.iter().zip(paper).all(|(v, p)| *v >= p),
                );
            }
            if let Some(npss) = s.npss {
                let bars: Vec<(&str, f64)> = [("zero-velocity", zero), ("LSTM-3LR", lstm)]
                    .into_iter()
                    .filter_map(|(name, b)| {
                        let b = b.filter(|b| b.method != s.method)?;
                        Some((name, b.npss?))
                    })
                    .collect();
                if !bars.is_empty() {
                    let against: Vec<String> =
                        bars.iter().map(|(n, v)| format!("{n} {v:.2}")).collect();
                    push(
                        "NPSS below zero-velocity's and LSTM-3LR's".into(),
                        format!("{npss:.2} against {}", against.join(", ")),
                        bars.iter().all(|(_, b)| npss < *b),
                    );
                }
            }
            if let Some(checks) = &s.checks
                && !checks.is_empty()
            {
                let plausible =
                    checks.iter().map(|c| c.plausible).sum::<f64>() / checks.len() as f64;
                let outside = checks.iter().any(|c| c.height_outside > 0.0);
                let tilted = checks.iter().any(|c| c.tilted > 0.0);
                let mut measured = format!("{:.1}%", 100.0 * plausible);
                if outside {
                    measured.push_str(", root height out of range");
                }
                if tilted {
                    measured.push_str(", root tilted");
                }
                push(
                    format!(
                        ">= {}% plausible frames, root upright in range",
                        100.0 * PLAUSIBLE
                    ),
                    measured,
                    plausible >= PLAUSIBLE && !outside && !tilted,
                );
            }
        }
        // The short term: below zero-velocity at every protocol horizon on walking and eating.
        if ["walking", "eating"].contains(&g.label.as_str()) {
            let base = g.protocol.iter().find(|s| s.method == "zero-velocity");
            for s in g.protocol.iter().filter(|s| s.method != "zero-velocity") {
                let (Some(e), Some(b)) = (s.euler.as_ref(), base.and_then(|b| b.euler.as_ref()))
                else {
                    continue;
                };
                let worse: Vec<String> = e
                    .values
                    .iter()
                    .zip(&b.values)
                    .filter(|(v, b)| v.1 >= b.1)
                    .map(|(v, b)| format!("{} ms {:.2} >= {:.2}", v.0, v.1, b.1))
                    .collect();
                out.push(Verdict {
                    action: g.label.clone(),
                    target: "Euler error below zero-velocity at every horizon".into(),
                    method: s.method.clone(),
                    measured: if worse.is_empty() {
                        "below at all".into()
                    } else {
                        worse.join(", ")
                    },
                    pass: worse.is_empty(),
                });
            }
        }
    }
    out.extend(residual_gru_mean(groups));
    out
}

/// The mean Euler error over walking, eating and smoking at 80-400 ms, against the residual
/// GRU's published 0.62, for every method scored on all three.
fn residual_gru_mean(groups: &[GroupReport]) -> Vec<Verdict> {
    let actions = ["walking", "eating", "smoking"];
    let rows: Vec<&[GroupScore]> = actions
        .iter()
        .filter_map(|a| groups.iter().find(|g| g.label == *a))
        .map(|g| g.protocol.as_slice())
        .collect();
    if rows.len() != actions.len() {
        return Vec::new();
    }
    let methods: Vec<&str> = rows[0]
        .iter()
        .filter(|s| s.euler.is_some())
        .map(|s| s.method.as_str())
        .collect();
    methods
        .into_iter()
        .filter_map(|m| {
            let mut values = Vec::new();
            for row in &rows {
                let e = row.iter().find(|s| s.method == m)?.euler.as_ref()?;
                for ms in GRU_HORIZONS_MS {
                    values.push(e.values.iter().find(|v| v.0 == ms)?.1);
                }
            }
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            Some(Verdict {
                action: actions.join(", "),
                target: format!("mean Euler error at 80-400 ms <= {RESIDUAL_GRU_MEAN}"),
                method: m.to_string(),
                measured: format!("{mean:.3}"),
                pass: mean <= RESIDUAL_GRU_MEAN,
            })
        })
        .collect()
}

/// The verdicts as one markdown table: a row per action and target, a column per method.
pub fn to_markdown(verdicts: &[Verdict]) -> String {
    let mut methods: Vec<&str> = Vec::new();
    let mut rows: Vec<(&str, &str)> = Vec::new();
    for v in verdicts {
        if !methods.contains(&v.method.as_str()) {
            methods.push(&v.method);
        }
        if !rows.contains(&(v.action.as_str(), v.target.as_str())) {
            rows.push((&v.action, &v.target));
        }
    }
    let mut out = String::from("\n| action | target |");
    for m in &methods {
        out.push_str(&format!(" {m} |"));
    }
    out.push_str("\n|---|---|");
    out.push_str(&"---|".repeat(methods.len()));
    for (action, target) in rows {
        out.push_str(&format!("\n| {action} | {target} |"));
        for m in &methods {
            let cell = verdicts
                .iter()
                .find(|v| v.action == action && v.target == target && v.method == *m)
                .map_or("-".to_string(), |v| {
                    format!(
                        "{} {}",
                        v.measured,
                        if v.pass { "pass" } else { "**FAIL**" }
                    )
                });
            out.push_str(&format!(" {cell} |"));
        }
    }
    let passed = |m: &str| {
        let mine: Vec<_> = verdicts.iter().filter(|v| v.method == m).collect();
        (mine.iter().filter(|v| v.pass).count(), mine.len())
    };
    out.push_str("\n| all | targets met |");
    for m in &methods {
        let (p, n) = passed(m);
        out.push_str(&format!(" {p} of {n} |"));
    }
    out.push('\n');
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::zero_velocity;
    use crate::evaluation::{Evaluation, Metric, TestCase, WindowGroup};
    use crate::plausibility::MotionRange;
    use ndarray::{Array2, s};
    use std::sync::Arc;

    /// The CMU 131 walk as a "walking" group: four windows of 50 seed + 100 frames at 30 fps,
    /// scored as the truth itself, zero-velocity and the walk at twice its speed.
    fn report() -> GroupReport {
        let m = crate::fixture("cmu/131_01.bvh").resample(30.0).unwrap();
        let range = MotionRange::fit(&m.skeleton, &[m.frames.view()], 30.0).unwrap();
        let cases: Vec<TestCase> = (0..4)
            .map(|i| {
                let start = 20 + 10 * i;
                TestCase {
                    id: format!("131_01@{start}"),
                    seed: m.frames.slice(s![start..start + 50, ..]).to_owned(),
                    target: m.frames.slice(s![start + 50..start + 150, ..]).to_owned(),
                }
            })
            .collect();
        let racing: Vec<Array2<f64>> = (0..4)
            .map(|i| {
                let start = 5 * i;
                m.frames.slice(s![start..start + 200;2, ..]).to_owned()
            })
            .collect();
        let group = WindowGroup {
            label: "walking".into(),
            source: "131_01".into(),
            cases,
        };
        let ev = Evaluation {
            skeleton: Arc::clone(&m.skeleton),
            fps: 30.0,
            metrics: &[Metric::Energy, Metric::Npss, Metric::Plausible],
            horizons_ms: vec![],
            classifier: None,
            range: Some(&range),
        };
        let truth: Vec<Array2<f64>> = group.cases.iter().map(|c| c.target.clone()).collect();
        let long = vec![
            ev.score("zero-velocity", &group, |seeds, n| {
                Ok(seeds.iter().map(|s| zero_velocity(*s, n)).collect())
            })
            .unwrap(),
            ev.score("truth", &group, |_, _| Ok(truth)).unwrap(),
            ev.score("racing", &group, |_, _| Ok(racing)).unwrap(),
        ];
        GroupReport {
            label: group.label.clone(),
            source: group.source.clone(),
            note: String::new(),
            protocol: Vec::new(),
            long,
            long_frames: 100,
        }
    }

    fn verdict<'a>(v: &'a [Verdict], method: &str, target: &str) -> &'a Verdict {
        v.iter()
            .find(|v| v.method == method && v.target.starts_with(target))
            .unwrap_or_else(|| panic!("no `{target}` verdict for {method}: {v:?}"))
    }

    #[test]
    fn the_truth_meets_the_targets_that_a_frozen_and_a_racing_rollout_miss() {
        let verdicts = judge(&[report()]);
        assert!(verdict(&verdicts, "truth", "energy").pass);
        assert!(verdict(&verdicts, "truth", "NPSS").pass);
        assert!(!verdict(&verdicts, "zero-velocity", "energy").pass);
        let racing = verdict(&verdicts, "racing", "energy");
        assert!(!racing.pass, "{racing:?}");
        let table = to_markdown(&verdicts);
        assert!(
            table.contains("**FAIL**") && table.contains("pass"),
            "{table}"
        );
    }
}
