//! Report tables: the same results as markdown (for people) and JSON (for scripts), each stating
//! its data, windows, files and models so that a number can be traced to what produced it.

use std::path::{Path, PathBuf};

use daelstm_core::run::ModelKind;
use daelstm_core::{Error, Result};
use serde::Serialize;

use crate::plot::{GraphPanel, Series, bars, curves, dependency_graphs};

use crate::evaluation::{AtHorizons, CheckSecond, ClassAt, GroupScore, JointScore};
use crate::targets::{self, Verdict};

/// What a report says of one scored model.
#[derive(Clone, Debug, Serialize)]
pub struct ModelInfo {
    /// The name its rows carry.
    pub name: String,
    /// Its run folder.
    pub path: String,
    /// `lstm3lr`, `erd`, `dae-lstm`.
    pub kind: ModelKind,
    /// Epochs trained.
    pub epochs: usize,
    /// The data it was trained on, as named on its command line.
    pub data: String,
    /// The command that trained it.
    pub command: Vec<String>,
    /// Its hyperparameters and training recipe, as its run folder records them.
    pub config: serde_json::Value,
}

/// What a report says of the action classifier.
#[derive(Clone, Debug, Serialize)]
pub struct ClassifierInfo {
    /// Its run folder.
    pub path: String,
    /// Held-out accuracy, if recorded.
    pub accuracy: Option<f64>,
    /// What guessing would score.
    pub chance: f64,
    /// Held-out windows behind the accuracy.
    pub windows: usize,
}

/// The scores of one group (an action).
#[derive(Clone, Debug, Serialize)]
pub struct GroupReport {
    /// The action.
    pub label: String,
    /// Where its windows come from (`S5`, or `S11` when S5 lacks the action; files for BVH).
    pub source: String,
    /// Appended to the group's heading, e.g. ` (on S11: S5 lacks it)`.
    pub note: String,
    /// Rows on the Martinez protocol's windows (50 + 100 frames), Human3.6M only.
    pub protocol: Vec<GroupScore>,
    /// Rows on the long-horizon windows.
    pub long: Vec<GroupScore>,
    /// Predicted frames of each long window.
    pub long_frames: usize,
}

/// A whole `daelstm score` run.
#[derive(Clone, Debug, Serialize)]
pub struct ScoreReport {
    /// The command line.
    pub command: Vec<String>,
    /// Where the data came from.
    pub data: String,
    /// How the windows were drawn.
    pub windows: String,
    /// Frames per second of the windows.
    pub fps: f64,
    /// Number of files in the dataset index.
    pub files_used: usize,
    /// Expected files that were absent.
    pub files_missing: Vec<String>,
    /// Files too short for one window of the horizon, with their lengths: not scored.
    pub files_short: Vec<String>,
    /// Which training files of the scored actions copy a test file, if any.
    pub copies: Option<String>,
    /// The models scored.
    pub models: Vec<ModelInfo>,
    /// The classifier behind the class-probability rows.
    pub classifier: Option<ClassifierInfo>,
    /// One entry per group, in order.
    pub groups: Vec<GroupReport>,
    /// The long-term targets, judged (`daelstm score --long`); empty otherwise.
    pub targets: Vec<Verdict>,
}

/// A markdown table: `title`, then a header row and one row per method.
fn table(title: &str, columns: &[String], rows: &[(String, Vec<String>)]) -> String {
    labelled_table(title, "method", columns, rows)
}

/// [`table`] with rows of `what` instead of methods.
fn labelled_table(
    title: &str,
    what: &str,
    columns: &[String],
    rows: &[(String, Vec<String>)],
) -> String {
    let mut out = format!("\n{title}\n\n| {what} |");
    for c in columns {
        out.push_str(&format!(" {c} |"));
    }
    out.push_str("\n|---|");
    out.push_str(&"---:|".repeat(columns.len()));
    for (method, cells) in rows {
        out.push_str(&format!("\n| {method} |"));
        for c in cells {
            out.push_str(&format!(" {c} |"));
        }
    }
    out.push('\n');
    out
}

/// One per-frame measure of a score.
type Part = fn(&GroupScore) -> Option<&AtHorizons>;

fn euler(s: &GroupScore) -> Option<&AtHorizons> {
    s.euler.as_ref()
}

fn position(s: &GroupScore) -> Option<&AtHorizons> {
    s.position.as_ref()
}

fn seconds(s: f64) -> String {
    format!("{s} s")
}

/// The rows of `scores` that have `part`, as `(method, (column, value))`.
fn rows_of<'a>(
    scores: &'a [GroupScore],
    part: impl Fn(&'a GroupScore) -> Option<Vec<(String, f64)>>,
) -> (Vec<String>, Vec<(String, Vec<String>)>) {
    let mut columns = Vec::new();
    let mut rows = Vec::new();
    for s in scores {
        if let Some(cells) = part(s) {
            if columns.is_empty() {
                columns = cells.iter().map(|(c, _)| c.clone()).collect();
            }
            rows.push((
                s.method.clone(),
                cells.iter().map(|(_, v)| format!("{v:.2}")).collect(),
            ));
        }
    }
    (columns, rows)
}

/// The methods scored by joint, with their joint errors, and every joint that moves in any of
/// their windows, in skeleton order.
fn by_joint(scores: &[GroupScore]) -> (Vec<(&str, &[JointScore])>, Vec<String>) {
    let by_joint: Vec<(&str, &[JointScore])> = scores
        .iter()
        .filter_map(|s| s.joints.as_deref().map(|j| (s.method.as_str(), j)))
        .collect();
    let mut names: Vec<String> = Vec::new();
    for j in by_joint.iter().flat_map(|(_, joints)| joints.iter()) {
        if !names.contains(&j.joint) {
            names.push(j.joint.clone());
        }
    }
    (by_joint, names)
}

/// The Euler-angle error of each joint (rows) for each method (columns), all horizons in a cell,
/// as in the paper's Table 2; `None` when no method was scored by joint.
fn joint_table(scores: &[GroupScore], about: &str) -> Option<String> {
    let (by_joint, names) = by_joint(scores);
    let horizons: Vec<String> = by_joint
        .iter()
        .find_map(|(_, joints)| joints.first())?
        .values
        .iter()
        .map(|(ms, _)| ms.to_string())
        .collect();
    let rows: Vec<(String, Vec<String>)> = names
        .iter()
        .map(|name| {
            let cells = by_joint
                .iter()
                .map(
                    |(_, joints)| match joints.iter().find(|j| &j.joint == name) {
                        Some(j) => j
                            .values
                            .iter()
                            .map(|(_, v)| format!("{v:.2}"))
                            .collect::<Vec<_>>()
                            .join(" "),
                        None => "-".into(),
                    },
                )
                .collect();
            (name.clone(), cells)
        })
        .collect();
    let columns: Vec<String> = by_joint.iter().map(|(m, _)| m.to_string()).collect();
    Some(labelled_table(
        &format!(
            "Euler-angle error by joint (rad) at {} ms, {about}",
            horizons.join(" / ")
        ),
        "joint",
        &columns,
        &rows,
    ))
}

/// Bars of each joint's Euler-angle error for every method scored by joint, at the first and the
/// last horizon, into `dir/{label}-joints-{kind}-{ms}ms.png`. Returns the files written.
fn joint_bars(scores: &[GroupScore], label: &str, kind: &str, dir: &Path) -> Result<Vec<PathBuf>> {
    let (by_joint, names) = by_joint(scores);
    let Some(first) = by_joint.iter().find_map(|(_, j)| j.first()) else {
        return Ok(Vec::new());
    };
    let horizons: Vec<usize> = match first.values.len() {
        0 => Vec::new(),
        1 => vec![0],
        n => vec![0, n - 1],
    };
    let mut written = Vec::new();
    for h in horizons {
        let ms = first.values[h].0;
        let series: Vec<(String, Vec<f64>)> = by_joint
            .iter()
            .map(|(method, joints)| {
                let value = |name: &String| {
                    joints
                        .iter()
                        .find(|j| &j.joint == name)
                        .map_or(f64::NAN, |j| j.values[h].1)
                };
                (method.to_string(), names.iter().map(value).collect())
            })
            .collect();
        let out = dir.join(format!("{label}-joints-{kind}-{ms}ms.png"));
        bars(
            &format!("{label}: Euler-angle error by joint at {ms} ms, {kind} windows"),
            "rad",
            &names,
            &series,
            &out,
        )?;
        written.push(out);
    }
    Ok(written)
}

/// Per second: the share of plausible frames, whether the root stays upright, and foot skating
/// where the data has a floor; each with the ground truth's row.
fn checks_tables(scores: &[GroupScore], about: &str) -> String {
    let with: Vec<(&str, &[CheckSecond])> = scores
        .iter()
        .filter_map(|s| Some((s.method.as_str(), s.checks.as_deref()?)))
        .collect();
    let Some((_, first)) = with.first() else {
        return String::new();
    };
    let columns: Vec<String> = first
        .iter()
        .map(|c| seconds(c.second as f64 + 1.0))
        .collect();
    // A row per method, and the ground truth's row where `truth` reads it.
    let rows = |pred: &dyn Fn(&CheckSecond) -> String,
                truth: Option<&dyn Fn(&CheckSecond) -> String>| {
        let mut rows: Vec<(String, Vec<String>)> = with
            .iter()
            .map(|(m, c)| (m.to_string(), c.iter().map(pred).collect()))
            .collect();
        if let Some(truth) = truth {
            rows.push(("ground truth".into(), first.iter().map(truth).collect()));
        }
        rows
    };
    let percent = |v: f64| format!("{:.1}", 100.0 * v);
    let mut out = table(
        &format!(
            "Plausible frames per second (%: every joint angle in the training range), {about}"
        ),
        &columns,
        &rows(
            &|c| percent(c.plausible),
            Some(&|c| percent(c.truth_plausible)),
        ),
    );
    let upright = |c: &CheckSecond| {
        let tilt = format!("{:.0}°", c.max_tilt_deg);
        if c.upright() {
            tilt
        } else {
            format!("**{tilt} no**")
        }
    };
    out.push_str(&table(
        &format!("Upright per second (largest root tilt; no: root height or tilt out of the training range), {about}"),
        &columns,
        &rows(&upright, None),
    ));
    let cm = |v: f64| format!("{v:.0}");
    out.push_str(&table(
        &format!("Root above the lower foot per second (cm, figure at 1.7 m: lower seated, higher standing), {about}"),
        &columns,
        &rows(&|c| cm(c.stance_cm), Some(&|c| cm(c.truth_stance_cm))),
    ));
    if first.iter().any(|c| c.truth_skating_cm_s.is_some()) {
        let cm = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1}"));
        out.push_str(&table(
            &format!(
                "Foot skating per second (cm/s of a foot on the floor, figure at 1.7 m), {about}"
            ),
            &columns,
            &rows(&|c| cm(c.skating_cm_s), Some(&|c| cm(c.truth_skating_cm_s))),
        ));
    }
    out
}

impl ScoreReport {
    /// A markdown section per group in the layout of the paper's tables (horizons across).
    pub fn to_markdown(&self) -> String {
        let mut out = format!(
            "Scores (`{}`)\n\n- data: {}\n- windows: {}\n- files: {} used, {} missing{}\n",
            self.command.join(" "),
            self.data,
            self.windows,
            self.files_used,
            self.files_missing.len(),
            if self.files_missing.is_empty() {
                String::new()
            } else {
                format!(" ({})", self.files_missing.join(", "))
            }
        );
        if !self.files_short.is_empty() {
            out.push_str(&format!(
                "- too short for a window, not scored: {}\n",
                self.files_short.join(", ")
            ));
        }
        if let Some(copies) = &self.copies {
            out.push_str(&format!("- {copies}\n"));
        }
        for m in &self.models {
            let plural = if m.epochs == 1 { "" } else { "s" };
            // A DAE-LSTM run counts its fine-tuning; its parts' epochs are in their folders.
            let stage = if m.kind == ModelKind::DaeLstm {
                " of fine-tuning"
            } else {
                ""
            };
            out.push_str(&format!(
                "- model `{}`: {} run `{}`, {} epoch{plural}{stage} on `{}`\n",
                m.name, m.kind, m.path, m.epochs, m.data
            ));
        }
        if let Some(c) = &self.classifier {
            out.push_str(&format!(
                "- classifier `{}`: held-out accuracy {} on {} windows (chance {:.3})\n",
                c.path,
                c.accuracy
                    .map_or("not recorded".into(), |a| format!("{a:.3}")),
                c.windows,
                c.chance
            ));
        }
        for g in &self.groups {
            out.push_str(&format!("\n### {}{}\n", g.label, g.note));
            let ms = |part: Part| {
                move |s: &GroupScore| {
                    part(s).map(|a| {
                        a.values
                            .iter()
                            .map(|&(ms, v)| (format!("{ms} ms"), v))
                            .collect()
                    })
                }
            };
            let unit = |scores: &[GroupScore], part: Part| {
                scores
                    .iter()
                    .find_map(part)
                    .map(|a| a.unit.clone())
                    .unwrap_or_default()
            };
            let windows = |scores: &[GroupScore]| scores.first().map_or(0, |s| s.windows);
            for (scores, kind) in [(&g.protocol, "protocol"), (&g.long, "long")] {
                if scores.is_empty() {
                    continue;
                }
                let n = windows(scores);
                let whole = scores.first().map_or(0, |s| s.windows_whole);
                let about = if kind == "protocol" {
                    format!("{n} protocol windows, 50 seed + 100 frames")
                } else if whole < n {
                    format!(
                        "{n} windows, 50 seed + up to {} frames, each to its own end",
                        g.long_frames
                    )
                } else {
                    format!("{n} windows, 50 seed + {} frames", g.long_frames)
                };
                for (name, part) in [
                    ("Euler-angle error", euler as Part),
                    ("Joint-position error", position),
                ] {
                    let (columns, mut rows) = rows_of(scores, ms(part));
                    // Shorter windows leave the later horizons: say how many each averages.
                    if let Some(a) = scores.iter().find_map(part)
                        && a.windows.iter().any(|&w| w != n)
                    {
                        let counts = a.windows.iter().map(|w| w.to_string()).collect();
                        rows.push(("windows".into(), counts));
                    }
                    if !rows.is_empty() {
                        out.push_str(&table(
                            &format!("{name} ({}), {about}", unit(scores, part)),
                            &columns,
                            &rows,
                        ));
                    }
                }
                if let Some(t) = joint_table(scores, &about) {
                    out.push_str(&t);
                }
                if kind == "protocol" {
                    continue;
                }
                // The measures over the whole horizon take the windows that reach its end.
                let about = if whole < n {
                    format!("{whole} windows of 50 seed + {} frames", g.long_frames)
                } else {
                    about
                };
                let (columns, rows) =
                    rows_of(scores, |s| s.npss.map(|v| vec![("NPSS".to_string(), v)]));
                if !rows.is_empty() {
                    out.push_str(&table(
                        &format!("NPSS (lower is better), {about}"),
                        &columns,
                        &rows,
                    ));
                }
                let (columns, rows) = rows_of(scores, |s| {
                    s.f1.as_ref()
                        .map(|f| f.iter().map(|&(t, v)| (seconds(t), v)).collect())
                });
                if !rows.is_empty() {
                    out.push_str(&table(
                        &format!("Dependency-graph F1 (1 = the truth's graph), {about}"),
                        &columns,
                        &rows,
                    ));
                }
                let (columns, rows) = rows_of(scores, |s| {
                    s.energy.as_ref().map(|e| {
                        e.iter()
                            .filter_map(|b| b.ratio.map(|r| (seconds(b.second as f64 + 1.0), r)))
                            .collect()
                    })
                });
                if !rows.is_empty() {
                    out.push_str(&table(
                        &format!(
                            "Energy ratio per second of horizon (predicted / true joint speed; 0 = frozen), {about}"
                        ),
                        &columns,
                        &rows,
                    ));
                }
                let (columns, rows) = rows_of(scores, |s| {
                    s.classifier
                        .as_ref()
                        .map(|c| c.iter().map(|&(t, p)| (seconds(t), p)).collect())
                });
                if !rows.is_empty() {
                    out.push_str(&table(
                        &format!(
                            "Classifier probability of `{}` after the seed, {about}",
                            g.label
                        ),
                        &columns,
                        &rows,
                    ));
                }
                let rivals: Vec<(&str, &[ClassAt])> = scores
                    .iter()
                    .filter_map(|s| Some((s.method.as_str(), s.rival.as_deref()?)))
                    .collect();
                if let Some((_, first)) = rivals.first() {
                    let columns: Vec<String> = first.iter().map(|(t, ..)| seconds(*t)).collect();
                    let rows: Vec<(String, Vec<String>)> = rivals
                        .iter()
                        .map(|(m, r)| {
                            let cells = r.iter().map(|(_, c, p)| format!("{c} {p:.2}"));
                            (m.to_string(), cells.collect())
                        })
                        .collect();
                    out.push_str(&table(
                        &format!(
                            "The likeliest class besides `{}` after the seed, {about}",
                            g.label
                        ),
                        &columns,
                        &rows,
                    ));
                }
                out.push_str(&checks_tables(scores, &about));
            }
        }
        if !self.targets.is_empty() {
            out.push_str(
                "
### The long-term targets
",
            );
            out.push_str(&targets::to_markdown(&self.targets));
        }
        out
    }

    /// Pictures of every group into `dir` (PNG): error against horizon for each per-frame
    /// measure, energy ratio and class probability per second, and the dependency graphs of the
    /// truth and each method (the paper's Fig. 4-6). Returns the files written.
    pub fn plots(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let mut written = Vec::new();
        for g in &self.groups {
            let name = |what: &str| dir.join(format!("{}-{what}.png", g.label));
            for (scores, kind) in [(&g.protocol, "protocol"), (&g.long, "long")] {
                for (what, part) in [("euler", euler as Part), ("position", position)] {
                    let series: Vec<Series> = scores
                        .iter()
                        .filter_map(|s| {
                            let a = part(s)?;
                            // Predicted frame k is k + 1 frames after the seed.
                            let at = |(k, &e): (usize, &f64)| ((k + 1) as f64 / self.fps, e);
                            Some(Series::new(
                                &s.method,
                                a.per_frame.iter().enumerate().map(at).collect(),
                            ))
                        })
                        .collect();
                    if series.is_empty() {
                        continue;
                    }
                    let unit = scores
                        .iter()
                        .find_map(part)
                        .map(|a| a.unit.clone())
                        .unwrap_or_default();
                    let out = name(&format!("{what}-{kind}"));
                    curves(
                        &format!("{}: {what} error, {kind} windows", g.label),
                        "seconds after the seed",
                        &unit,
                        &series,
                        &out,
                    )?;
                    written.push(out);
                }
            }
            for (scores, kind) in [(&g.protocol, "protocol"), (&g.long, "long")] {
                written.extend(joint_bars(scores, &g.label, kind, dir)?);
            }
            let energy: Vec<Series> = g
                .long
                .iter()
                .filter_map(|s| {
                    let e = s.energy.as_ref()?;
                    let ratios = e
                        .iter()
                        .filter_map(|b| Some((b.second as f64 + 1.0, b.ratio?)));
                    Some(Series::new(&s.method, ratios.collect()))
                })
                .collect();
            let class: Vec<Series> = g
                .long
                .iter()
                .filter_map(|s| Some(Series::new(&s.method, s.classifier.clone()?)))
                .collect();
            for (series, what, title, y) in [
                (energy, "energy", "energy ratio (predicted / true)", "ratio"),
                (
                    class,
                    "classifier",
                    "classifier probability of the seed's action",
                    "probability",
                ),
            ] {
                if series.is_empty() {
                    continue;
                }
                let out = name(what);
                curves(
                    &format!("{}: {title}", g.label),
                    "seconds after the seed",
                    y,
                    &series,
                    &out,
                )?;
                written.push(out);
            }
            let mut panels = Vec::new();
            for s in &g.long {
                if let Some((truth, pred)) = &s.graphs {
                    if panels.is_empty() {
                        panels.push(GraphPanel::from_graph("ground truth", truth)?);
                    }
                    panels.push(GraphPanel::from_graph(&s.method, pred)?);
                }
            }
            if let Some(names) = g
                .long
                .iter()
                .find_map(|s| s.graphs.as_ref().map(|(t, _)| t.names.clone()))
            {
                let out = name("dependency");
                dependency_graphs(
                    &format!("{}: dependency graphs of the first window", g.label),
                    &names,
                    &panels,
                    &out,
                )?;
                written.push(out);
            }
        }
        Ok(written)
    }

    /// The report as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("reports serialise")
    }
}
