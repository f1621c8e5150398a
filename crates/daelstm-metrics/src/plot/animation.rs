//! An animated GIF of sequences side by side (ground truth first by convention): what a reader
//! of a pose strip cannot see is the motion between its figures, foot sliding or jitter.

use std::path::Path;

use daelstm_core::io::write_atomically;
use daelstm_core::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::figure::{BODY_HEIGHT, Scene};
use super::{DrawResult, Picture, Sequence, create_parent, failed, rgb, text};

/// What an animation shows.
#[derive(Clone, Debug, PartialEq)]
pub struct AnimationOptions {
    /// GIF frames per second (GIF delays are whole hundredths of a second: 12.5 or 25 play true).
    pub fps: f64,
    /// Seconds shown; the longest sequence's length if shorter. Sequences that end early hold
    /// their last pose.
    pub seconds: f64,
    /// Side of each square panel in pixels.
    pub panel: u32,
}

impl Default for AnimationOptions {
    fn default() -> Self {
        AnimationOptions {
            fps: 12.5,
            seconds: 12.0,
            panel: 240,
        }
    }
}

/// Writes an animated GIF (looping) of `sequences` side by side to `out` (`.gif`). Each panel
/// follows its body root, seen from the side as in the pose strips, on a floor line with marks
/// that slide past as the body travels.
pub fn animation(sequences: &[Sequence], options: &AnimationOptions, out: &Path) -> Result<()> {
    let is_gif = out
        .extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("gif"));
    if !is_gif {
        return Err(Error::invalid(
            out.display().to_string(),
            "an animation is written as .gif",
        ));
    }
    if !(options.fps > 0.0 && options.seconds > 0.0) || options.panel < 64 {
        return Err(Error::invalid(
            out.display().to_string(),
            "an animation needs a positive rate and duration and panels of 64 pixels or more",
        ));
    }
    let scene = Scene::new(sequences)?;
    let longest = scene.tracks.iter().map(|t| t.seconds()).fold(0.0, f64::max);
    let frames = ((options.seconds.min(longest) * options.fps).round() as usize).max(1);
    let size = (options.panel * scene.tracks.len() as u32, options.panel);
    let (w, h) = (
        u16::try_from(size.0).map_err(|_| failed(out, "too wide for a GIF"))?,
        u16::try_from(size.1).map_err(|_| failed(out, "too tall for a GIF"))?,
    );
    let mut bytes = Vec::new();
    {
        let mut encoder = gif::Encoder::new(&mut bytes, w, h, &[]).map_err(|e| failed(out, e))?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(|e| failed(out, e))?;
        let delay = (100.0 / options.fps).round().max(1.0) as u16;
        for i in 0..frames {
            let frame = Still {
                scene: &scene,
                seconds: i as f64 / options.fps,
                panel: options.panel,
            };
            let pixels = rgb(out, size, &frame)?;
            // Speed 10 of 30: good colours for the anti-aliased lines at a fraction of speed 1's cost.
            let mut gif_frame = gif::Frame::from_rgb_speed(w, h, &pixels, 10);
            gif_frame.delay = delay;
            encoder
                .write_frame(&gif_frame)
                .map_err(|e| failed(out, e))?;
        }
    }
    create_parent(out)?;
    write_atomically(out, &bytes)
}

/// One frame of the animation.
struct Still<'a> {
    scene: &'a Scene,
    seconds: f64,
    panel: u32,
}

impl Picture for Still<'_> {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let panel = self.panel as i32;
        let scale = 0.72 * panel as f64 / BODY_HEIGHT;
        let floor = (0.88 * panel as f64) as i32;
        let grey = RGBColor(200, 200, 200);
        for (r, track) in self.scene.tracks.iter().enumerate() {
            let left = r as i32 * panel;
            let centre = left + panel / 2;
            if r > 0 {
                area.draw(&PathElement::new(
                    vec![(left, 0), (left, panel)],
                    RGBColor(225, 225, 225),
                ))?;
            }
            let t = track.frame_at(self.seconds);
            let pose = self.scene.side_view(r, t, false);
            let root = pose[self.scene.root].0;
            area.draw(&PathElement::new(
                vec![(left + 6, floor), (left + panel - 6, floor)],
                grey,
            ))?;
            // Floor marks every half unit, fixed in the world: they slide as the body travels.
            let first = ((root - 1.0) * 2.0).floor() as i64;
            for m in first..first + 5 {
                let x = centre + ((m as f64 / 2.0 - root) * scale).round() as i32;
                if x > left + 4 && x < left + panel - 4 {
                    area.draw(&PathElement::new(vec![(x, floor), (x, floor + 6)], grey))?;
                }
            }
            let shifted: Vec<(f64, f64)> = pose.iter().map(|&(x, y)| (x - root, y)).collect();
            let line = (self.panel / 110).max(1);
            self.scene
                .draw_pose(area, &shifted, (centre, floor), scale, line)?;
            area.draw(&Text::new(
                track.name.clone(),
                (centre, 6),
                text(14.0, BLACK).pos(Pos::new(HPos::Center, VPos::Top)),
            ))?;
        }
        area.draw(&Text::new(
            format!("{:.1} s", self.seconds),
            (6, panel - 6),
            text(12.0, RGBColor(90, 90, 90)).pos(Pos::new(HPos::Left, VPos::Bottom)),
        ))?;
        Ok(())
    }
}
