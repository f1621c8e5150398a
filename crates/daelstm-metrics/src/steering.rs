//! How well a steered character follows its commands: the steering issue's measures, one
//! second after each command.

use daelstm_core::predict::drive::{Command, Drive, Script, drive};
use daelstm_core::predict::predictor::{Model, Predictor};
use daelstm_core::steering::{Steering, wrap};
use daelstm_core::{Result, Skeleton};
use glam::DVec3;
use ndarray::{ArrayView2, s};
use serde::Serialize;

use crate::locomotion::SPAN_S;
use crate::plausibility::{Checks, MotionRange};

/// When a command's result is read, in seconds after it starts.
pub const AFTER_S: f64 = 1.0;
/// Half the span the speed is averaged over around that time: about one step each side.
pub const SPEED_SPAN_S: f64 = 0.5;
/// Frames of a held-out take that seed its replay: Bandai-Namco's takes last 2 to 3 s.
pub const REPLAY_SEED: usize = 20;

/// One command, and what the character did a second later.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Followed {
    /// When the command started, in seconds.
    pub at: f64,
    /// The heading asked for, in degrees from the seed's facing.
    pub heading_deg: f64,
    /// The speed asked for, in m/s.
    pub speed: f64,
    /// The facing's distance from the heading asked for, in degrees.
    pub heading_error_deg: f64,
    /// The mean speed over the floor around that time, in m/s.
    pub walked_speed: f64,
    /// How far warps turned the character from the command to then, in degrees: the share of
    /// its turn that the model did not make.
    pub warped_deg: f64,
}

impl Followed {
    /// The speed's distance from the one asked for, in m/s.
    pub fn speed_error(&self) -> f64 {
        (self.walked_speed - self.speed).abs()
    }
}

/// The mean speed over the floor from frame `from` to `to` (later) of a track `at`, in m/s.
fn speed(at: &[DVec3], from: usize, to: usize, fps: f64, units_per_metre: f64) -> f64 {
    (at[to] - at[from]).length() / units_per_metre * fps / (to - from) as f64
}

/// Every command of `drive` (at `fps`, `units_per_metre`) that has a second to show its result.
pub fn followed(drive: &Drive, fps: f64, units_per_metre: f64) -> Vec<Followed> {
    let n = drive.at.len();
    let frame = |s: f64| (s * fps).round() as usize;
    let mut starts: Vec<usize> = Vec::new();
    for (t, c) in drive.commands.iter().enumerate() {
        if t == 0 || drive.commands[t - 1] != *c {
            starts.push(t);
        }
    }
    starts
        .into_iter()
        .filter_map(|t| {
            let c = drive.commands[t];
            let read = t + frame(AFTER_S);
            let (from, to) = (
                read.checked_sub(frame(SPEED_SPAN_S))?,
                read + frame(SPEED_SPAN_S),
            );
            if to >= n || to <= from {
                return None;
            }
            let facing = drive.facing[read];
            let before = t.checked_sub(1).map_or(0.0, |b| drive.warped[b]);
            let error = wrap(facing - c.heading_deg.to_radians());
            Some(Followed {
                at: c.at,
                heading_deg: c.heading_deg,
                speed: c.speed,
                heading_error_deg: error.abs().to_degrees(),
                walked_speed: speed(&drive.at, from, to, fps, units_per_metre),
                warped_deg: (drive.warped[read] - before).abs().to_degrees(),
            })
        })
        .collect()
}

/// A drive measured: how it followed its commands, and the long-term checks.
#[derive(Clone, Debug)]
pub struct Measured {
    /// Each command's result a second later.
    pub followed: Vec<Followed>,
    /// The checks of each [`SPAN_S`] span.
    pub spans: Vec<Checks>,
    /// The checks of the whole drive.
    pub whole: Checks,
    /// The checks of the take the seed came from, on its own floor: its own foot skating.
    pub take: Checks,
}

/// Measures `drive` of `skeleton` at `fps`, seeded from `seed` out of `take`, against the
/// training motion's `range`.
pub fn measure(
    range: &MotionRange,
    skeleton: &Skeleton,
    (take, seed): (ArrayView2<f64>, ArrayView2<f64>),
    drive: &Drive,
    fps: f64,
    units_per_metre: f64,
) -> Result<Measured> {
    // The drive walks on its seed's floor; the take on its own.
    let floor = range.floor(skeleton, seed);
    let frames = drive.frames.view();
    Ok(Measured {
        followed: followed(drive, fps, units_per_metre),
        spans: range.check_spans(skeleton, frames, fps, SPAN_S, floor)?,
        whole: range.check(skeleton, frames, fps, floor)?,
        take: range.check(skeleton, take, fps, range.floor(skeleton, take))?,
    })
}

/// A held-out take replayed: the model seeded from the take's start and steered by the take's
/// own controls, beside what the take itself did.
#[derive(Clone, Debug, Serialize)]
pub struct Replayed {
    /// The facing's distance from the take's, [`AFTER_S`] after the seed, in degrees.
    pub heading_error_deg: f64,
    /// The mean speed over the floor then (over [`SPEED_SPAN_S`] each side), in m/s.
    pub walked_speed: f64,
    /// The take's own speed over the same frames, in m/s.
    pub take_speed: f64,
    /// The checks of the frames predicted.
    pub predicted: Checks,
    /// The checks of the take's own frames after the seed.
    pub take: Checks,
}

/// Replays `take` (full frames of `predictor`'s model, at its rate): the first `seed` frames
/// prime the predictor, which is then steered for the rest by the take's own controls, read
/// [`Steering::horizon`] frames ahead as training reads them. `None` when the take is too short
/// to read a result [`AFTER_S`] after its seed.
pub fn replay(
    model: &Model,
    steering: &Steering,
    range: &MotionRange,
    take: ArrayView2<f64>,
    seed: usize,
) -> Result<Option<Replayed>> {
    let (fps, skeleton) = (steering.fps, model.skeleton());
    let n = take.nrows();
    let (after, span) = (
        (AFTER_S * fps).round() as usize,
        (SPEED_SPAN_S * fps).round() as usize,
    );
    if seed == 0 || n < seed + after + span + 1 {
        return Ok(None);
    }
    // The take's own facing and place after each frame, as a track that ends there reads them.
    let (facing, at): (Vec<f64>, Vec<DVec3>) = (0..n)
        .map(|t| {
            let track = steering.track(skeleton, take.slice(s![..=t, ..]));
            (track.facing(), track.position())
        })
        .unzip();
    let start = facing[seed - 1];
    let upm = steering.units_per_metre;
    let commands = (seed..n)
        .map(|t| {
            let ahead = (t + steering.horizon).min(n - 1);
            Command {
                at: (t - seed) as f64 / fps,
                heading_deg: wrap(facing[ahead] - start).to_degrees(),
                speed: if ahead > t {
                    speed(&at, t, ahead, fps, upm)
                } else {
                    0.0
                },
            }
        })
        .collect();
    let mut predictor = Predictor::new(model, take.slice(s![..seed, ..]))?;
    let driven = drive(&mut predictor, &Script { commands }, n - seed)?;
    // Frame `k` of the drive is frame `seed + k` of the take.
    let k = after;
    let truth = take.slice(s![seed.., ..]);
    let floor = range.floor(skeleton, take.slice(s![..seed, ..]));
    Ok(Some(Replayed {
        heading_error_deg: wrap(driven.facing[k] - (facing[seed + k] - start))
            .abs()
            .to_degrees(),
        walked_speed: speed(&driven.at, k - span, k + span, fps, upm),
        take_speed: speed(&at, seed + k - span, seed + k + span, fps, upm),
        predicted: range.check(skeleton, driven.frames.view(), fps, floor)?,
        take: range.check(skeleton, truth, fps, range.floor(skeleton, truth))?,
    }))
}

/// The `q` quantile (0 to 1) of `values`, nearest rank; `None` when there are none.
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    Some(v[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A character that walks 1 m/s ahead and turns to 90 degrees within half a second of the
    /// command at 2 s: read a second later, it has no heading error and walks 1 m/s.
    #[test]
    fn a_command_is_read_a_second_after_it_starts() {
        let fps = 10.0;
        let n = 60;
        let ahead = Command {
            at: 0.0,
            heading_deg: 0.0,
            speed: 1.0,
        };
        let left = Command {
            heading_deg: 90.0,
            at: 2.0,
            ..ahead
        };
        let commands: Vec<Command> = (0..n).map(|t| if t < 20 { ahead } else { left }).collect();
        let facing = (0..n)
            .map(|t: usize| (t.saturating_sub(20).min(5) as f64 / 5.0) * 90f64.to_radians())
            .collect();
        let at = (0..n)
            .map(|t| DVec3::new(0.0, 0.0, t as f64 * 10.0))
            .collect();
        // Warps turn it 2 degrees a frame from the command on.
        let warped = (0..n)
            .map(|t: usize| t.saturating_sub(19) as f64 * 2f64.to_radians())
            .collect();
        let drive = Drive {
            frames: ndarray::Array2::zeros((n, 1)),
            facing,
            at,
            commands,
            warped,
        };
        let f = followed(&drive, fps, 100.0);
        assert_eq!(f.len(), 2);
        assert!(f[1].heading_error_deg < 1e-9);
        assert!((f[1].walked_speed - 1.0).abs() < 1e-9);
        assert!((f[0].heading_error_deg).abs() < 1e-9);
        assert!(
            (f[1].warped_deg - 2.0 * 11.0).abs() < 1e-9,
            "{}",
            f[1].warped_deg
        );
        assert!(f[0].warped_deg < 1e-9);
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5), Some(2.0));
        assert_eq!(quantile(&[], 0.5), None);
    }
}
