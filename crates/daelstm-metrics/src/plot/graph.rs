//! Dependency graphs of the five main joints (the paper's Fig. 4): one panel per graph, the ground
//! truth's and each model's side by side, the joints on a circle laid out like a body seen from the
//! front, an arrow from A to B where A is predicted well from B (see [`crate::dependency`]).

use std::path::Path;

use daelstm_core::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::figure::Side;
use super::{DrawResult, Picture, save, text};
use crate::dependency::Graph;

/// One panel: a name (e.g. "ground truth", "DAE-LSTM 4 s") and its adjacency matrix,
/// `edges[i][j]` meaning joint `i` depends on joint `j` ([`Graph::edges`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GraphPanel {
    /// Shown above the panel.
    pub name: String,
    /// The adjacency matrix; the diagonal says whether a joint moves at all.
    pub edges: [[bool; 5]; 5],
}

impl GraphPanel {
    /// The panel of a graph from [`crate::dependency::dependency_f1`] (`score.truth`,
    /// `score.pred`); an error unless it has exactly five joints.
    pub fn from_graph(name: &str, graph: &Graph) -> Result<GraphPanel> {
        let mut edges = [[false; 5]; 5];
        if graph.edges.len() != 5 || graph.edges.iter().any(|r| r.len() != 5) {
            return Err(Error::invalid(
                name,
                format!(
                    "a dependency graph picture has 5 main joints, this graph {}",
                    graph.edges.len()
                ),
            ));
        }
        for (row, from) in edges.iter_mut().zip(&graph.edges) {
            row.copy_from_slice(from);
        }
        Ok(GraphPanel {
            name: name.into(),
            edges,
        })
    }
}

/// Side of a panel in pixels.
const PANEL: u32 = 320;
/// Height of the title above the panels and of the key below.
const TITLE: u32 = 40;
const KEY: u32 = 30;
/// Radius of the circle the joints sit on, and of a joint's disc.
const RING: f64 = 100.0;
const NODE: f64 = 19.0;

/// Where joint `k` of 5 sits (degrees, clockwise from the right, y down): the paper's order right
/// leg, left leg, spine, left arm, right arm laid out as a body seen from the front (its right on
/// the viewer's left), spine on top.
const ANGLES: [f64; 5] = [126.0, 54.0, -90.0, -18.0, -162.0];

/// Writes the dependency graphs `panels` side by side under `title` (PNG or SVG by `out`'s
/// extension). `joints` are the five main joints' names in the matrices' order (e.g.
/// [`crate::dependency::MAIN_JOINT_NAMES`] or a [`Graph`]'s `names`). A joint with no self-loop
/// does not move and is drawn hollow; a pair that depends both ways gets one double-headed arrow.
pub fn dependency_graphs<S: AsRef<str>>(
    title: &str,
    joints: &[S],
    panels: &[GraphPanel],
    out: &Path,
) -> Result<()> {
    if joints.len() != 5 || panels.is_empty() {
        return Err(Error::invalid(
            out.display().to_string(),
            format!(
                "dependency graphs need 5 joint names and at least one panel, got {} names and {} panels",
                joints.len(),
                panels.len()
            ),
        ));
    }
    let picture = Graphs {
        title: title.into(),
        joints: joints.iter().map(|j| j.as_ref().to_string()).collect(),
        panels: panels.to_vec(),
    };
    save(
        out,
        (PANEL * panels.len() as u32, TITLE + PANEL + KEY),
        &picture,
    )
}

struct Graphs {
    title: String,
    joints: Vec<String>,
    panels: Vec<GraphPanel>,
}

/// The colour of a main joint: the stick figures' left / right / centre colours by its name.
fn joint_color(name: &str) -> RGBColor {
    let lower = name.to_lowercase();
    if lower.starts_with("left") {
        Side::Left.color()
    } else if lower.starts_with("right") {
        Side::Right.color()
    } else {
        Side::Centre.color()
    }
}

impl Picture for Graphs {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        area.draw(&Text::new(self.title.clone(), (10, 10), text(18.0, BLACK)))?;
        let centre_top = Pos::new(HPos::Center, VPos::Top);
        let centred = Pos::new(HPos::Center, VPos::Center);
        let edge = RGBColor(70, 70, 70);
        for (p, panel) in self.panels.iter().enumerate() {
            let cx = p as f64 * PANEL as f64 + PANEL as f64 / 2.0;
            let cy = TITLE as f64 + PANEL as f64 / 2.0 + 10.0;
            area.draw(&Text::new(
                panel.name.clone(),
                (cx as i32, TITLE as i32),
                text(15.0, BLACK).pos(centre_top),
            ))?;
            if p > 0 {
                let x = (p as u32 * PANEL) as i32;
                let top = TITLE as i32;
                area.draw(&PathElement::new(
                    vec![(x, top), (x, (TITLE + PANEL) as i32)],
                    RGBColor(220, 220, 220),
                ))?;
            }
            let at = |k: usize| {
                let a = ANGLES[k].to_radians();
                (cx + RING * a.cos(), cy + RING * a.sin())
            };
            for i in 0..5 {
                for j in (i + 1)..5 {
                    let (ij, ji) = (panel.edges[i][j], panel.edges[j][i]);
                    if !(ij || ji) {
                        continue;
                    }
                    arrow(area, at(i), at(j), ij, ji, edge)?;
                }
            }
            for (k, name) in self.joints.iter().enumerate() {
                let (x, y) = at(k);
                let color = joint_color(name);
                let centre = (x.round() as i32, y.round() as i32);
                let moving = panel.edges[k][k];
                let fill = if moving {
                    color.filled()
                } else {
                    WHITE.filled()
                };
                area.draw(&Circle::new(centre, NODE as i32, fill))?;
                area.draw(&Circle::new(centre, NODE as i32, color.stroke_width(2)))?;
                let a = ANGLES[k].to_radians();
                let label = (
                    (x + NODE * a.cos() * 2.1) as i32,
                    (y + NODE * a.sin() * 2.1) as i32,
                );
                area.draw(&Text::new(
                    name.clone(),
                    label,
                    text(13.0, BLACK).pos(centred),
                ))?;
            }
        }
        area.draw(&Text::new(
            "arrow A -> B: A is predicted well from B; hollow: the joint does not move",
            (10, (TITLE + PANEL + 6) as i32),
            text(12.0, RGBColor(90, 90, 90)),
        ))?;
        Ok(())
    }
}

/// A line between the discs at `a` and `b`, with an arrowhead at `b` if `to_b` (a depends on b)
/// and one at `a` if `to_a`.
fn arrow<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: (f64, f64),
    b: (f64, f64),
    to_b: bool,
    to_a: bool,
    color: RGBColor,
) -> DrawResult<DB> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len = dx.hypot(dy).max(1e-9);
    let (ux, uy) = (dx / len, dy / len);
    let gap = NODE + 3.0;
    let start = (a.0 + ux * gap, a.1 + uy * gap);
    let end = (b.0 - ux * gap, b.1 - uy * gap);
    let px = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    area.draw(&PathElement::new(
        vec![px(start), px(end)],
        color.stroke_width(2),
    ))?;
    let head = |tip: (f64, f64), (ux, uy): (f64, f64)| {
        let back = (tip.0 - ux * 11.0, tip.1 - uy * 11.0);
        let side = (-uy * 5.0, ux * 5.0);
        Polygon::new(
            vec![
                px(tip),
                px((back.0 + side.0, back.1 + side.1)),
                px((back.0 - side.0, back.1 - side.1)),
            ],
            color.filled(),
        )
    };
    if to_b {
        area.draw(&head(end, (ux, uy)))?;
    }
    if to_a {
        area.draw(&head(start, (-ux, -uy)))?;
    }
    Ok(())
}
