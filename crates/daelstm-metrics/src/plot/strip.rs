//! Pose strips (the paper's Fig. 3 and 7): one row per sequence, ground truth first by
//! convention, a stick figure every few frames, so that a reader sees at a glance whether a
//! prediction keeps walking, freezes or drifts over a long horizon.

use std::path::Path;

use daelstm_core::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::figure::{BODY_HEIGHT, Scene};
use super::{DrawResult, Picture, Sequence, save, text};

/// What a strip shows.
#[derive(Clone, Debug, PartialEq)]
pub struct StripOptions {
    /// How many seconds of each sequence (the paper: 12).
    pub seconds: f64,
    /// Frames between figures; `None` for one figure per second of the first sequence.
    pub every_frames: Option<usize>,
    /// Height of a row in pixels; a cell is half as wide.
    pub row_height: u32,
}

impl Default for StripOptions {
    fn default() -> Self {
        StripOptions {
            seconds: 12.0,
            every_frames: None,
            row_height: 150,
        }
    }
}

/// Width of the label column on the left.
const LABELS: u32 = 140;
/// Height of the title and the time labels above the rows.
const HEADER: u32 = 56;

/// Writes the pose strip of `sequences` (PNG or SVG by `out`'s extension): a row per sequence
/// under `title`, a figure every `options.every_frames` frames up to `options.seconds`, each
/// centred on its body root (the travel is removed, the height kept). All sequences must share one
/// skeleton; the first one's first pose sets the scale of all.
pub fn pose_strip(
    title: &str,
    sequences: &[Sequence],
    options: &StripOptions,
    out: &Path,
) -> Result<()> {
    let scene = Scene::new(sequences)?;
    let fps = scene.tracks[0].fps;
    let every = options
        .every_frames
        .unwrap_or_else(|| fps.round().max(1.0) as usize);
    if every == 0 || options.seconds <= 0.0 || options.row_height < 40 {
        return Err(Error::invalid(
            out.display().to_string(),
            "a strip needs at least one frame between figures, a positive duration and rows of 40 pixels or more",
        ));
    }
    let limit = (options.seconds * fps).round() as usize;
    let longest = scene.tracks.iter().map(|t| t.frames()).max().unwrap_or(0);
    let frames: Vec<usize> = (0..limit.min(longest)).step_by(every).collect();
    let strip = Strip {
        scene,
        frames,
        title: title.to_string(),
        row: options.row_height,
    };
    save(out, strip.size(), &strip)
}

struct Strip {
    scene: Scene,
    /// The frames (of the first track's rate) that get a figure.
    frames: Vec<usize>,
    title: String,
    row: u32,
}

impl Strip {
    fn cell(&self) -> u32 {
        self.row / 2
    }

    fn size(&self) -> (u32, u32) {
        (
            LABELS + self.cell() * self.frames.len() as u32 + 10,
            HEADER + self.row * self.scene.tracks.len() as u32 + 10,
        )
    }

    /// The lowest and highest joint of every drawn pose, in display units above the floor.
    fn heights(&self) -> (f64, f64) {
        let fps = self.scene.tracks[0].fps;
        let mut range = (0.0, BODY_HEIGHT);
        for (r, track) in self.scene.tracks.iter().enumerate() {
            for &f in self
                .frames
                .iter()
                .filter(|&&f| (f as f64 / fps) < track.seconds())
            {
                for (_, y) in self
                    .scene
                    .side_view(r, track.frame_at(f as f64 / fps), true)
                {
                    range = (f64::min(range.0, y), f64::max(range.1, y));
                }
            }
        }
        range
    }
}

impl Picture for Strip {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let (width, _) = self.size();
        let (row, cell) = (self.row as i32, self.cell() as i32);
        let fps = self.scene.tracks[0].fps;
        area.draw(&Text::new(self.title.clone(), (10, 8), text(18.0, BLACK)))?;
        let centred = Pos::new(HPos::Center, VPos::Top);
        for (k, &f) in self.frames.iter().enumerate() {
            let x = LABELS as i32 + k as i32 * cell + cell / 2;
            let label = format!("{:.1} s", f as f64 / fps);
            area.draw(&Text::new(
                label,
                (x, 34),
                text(12.0, RGBColor(90, 90, 90)).pos(centred),
            ))?;
        }
        // The figure fills most of the row; the same scale for every row keeps sizes comparable.
        // A pose that rises or sinks beyond the row shrinks every row, so that each figure stays
        // inside its own.
        let (low, high) = self.heights();
        let scale = (0.8 * row as f64 / BODY_HEIGHT)
            .min(0.88 * row as f64 / high.max(1e-9))
            .min(0.09 * row as f64 / (-low).max(1e-9));
        let line = (self.row / 75).max(1);
        for (r, track) in self.scene.tracks.iter().enumerate() {
            let top = HEADER as i32 + r as i32 * row;
            let floor = top + (0.9 * row as f64) as i32;
            let grey = RGBColor(215, 215, 215);
            area.draw(&PathElement::new(vec![(0, top), (width as i32, top)], grey))?;
            area.draw(&PathElement::new(
                vec![(LABELS as i32, floor), (width as i32 - 10, floor)],
                RGBColor(235, 235, 235),
            ))?;
            area.draw(&Text::new(
                track.name.clone(),
                (10, top + row / 2),
                text(14.0, BLACK).pos(Pos::new(HPos::Left, VPos::Center)),
            ))?;
            for (k, &f) in self.frames.iter().enumerate() {
                // Frames are counted at the first track's rate; another rate shows the same time.
                let t = track.frame_at(f as f64 / fps);
                if f as f64 / fps >= track.seconds() {
                    continue;
                }
                let pose = self.scene.side_view(r, t, true);
                let x = LABELS as i32 + k as i32 * cell + cell / 2;
                self.scene.draw_pose(area, &pose, (x, floor), scale, line)?;
            }
        }
        Ok(())
    }
}
