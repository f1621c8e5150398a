//! Report tables: the same results as markdown (for people) and JSON (for scripts).

use serde::Serialize;

use crate::h36m::ActionScore;

/// One method's score on one action.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The method (`zero-velocity`, a model's name ...).
    pub method: String,
    /// The score.
    pub score: ActionScore,
}

/// A table of Euler-angle errors with everything needed to trace it back to its data.
#[derive(Clone, Debug, Serialize)]
pub struct EulerReport {
    /// Where the data came from.
    pub data: String,
    /// How the windows were drawn.
    pub windows: String,
    /// Number of files in the dataset index.
    pub files_used: usize,
    /// Expected files that were absent.
    pub files_missing: Vec<String>,
    /// The rows, grouped by action in order of appearance.
    pub rows: Vec<Row>,
}

impl EulerReport {
    /// A markdown table per action in the layout of the paper's Table 2 (milliseconds across).
    pub fn to_markdown(&self) -> String {
        let mut out = format!(
            "Euler-angle error (Martinez et al. protocol)\n\n- data: {}\n- windows: {}\n- files: {} \
             used, {} missing{}\n",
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
        let mut actions: Vec<&str> = self.rows.iter().map(|r| r.score.action.as_str()).collect();
        actions.dedup();
        for action in actions {
            let rows: Vec<&Row> = self
                .rows
                .iter()
                .filter(|r| r.score.action == action)
                .collect();
            let subject = &rows[0].score.subject;
            let mark = if subject == "S5" {
                String::new()
            } else {
                format!(" (on {subject}: S5 lacks it)")
            };
            out.push_str(&format!("\n### {action}{mark}\n\n| method |"));
            let horizons = rows[0].score.at_report_frames();
            for (ms, _) in &horizons {
                out.push_str(&format!(" {ms} ms |"));
            }
            out.push_str("\n|---|");
            out.push_str(&"---:|".repeat(horizons.len()));
            for row in rows {
                out.push_str(&format!("\n| {} |", row.method));
                for (_, e) in row.score.at_report_frames() {
                    out.push_str(&format!(" {e:.2} |"));
                }
            }
            out.push('\n');
        }
        out
    }

    /// The report as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("reports serialise")
    }
}
