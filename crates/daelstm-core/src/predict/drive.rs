//! Driving a steerable model by a script of timed commands: what `daelstm drive` and an engine's
//! game loop do. A command gives a heading in the room, relative to where the seed ends facing,
//! and a speed; every frame, the character is asked to turn by what it still lacks, less the
//! turn it is already making. A warp turns a character that lags far behind its heading, and
//! its pace makes up the speed its model's walk does not answer ([`super::pace`]).

use std::collections::VecDeque;
use std::path::Path;

use glam::DVec3;
use ndarray::Array2;

use super::predictor::{Predictor, uncontrolled};
use crate::error::{Error, Result};
use crate::features::RootMotion;
use crate::steering::{Control, HORIZON_S, STOP_SPEED, wrap};

/// How much more than the heading it lacks a character is asked to turn.
///
/// A body answers a control late, so asking for just the lack leaves a 90 degree corner
/// 20 degrees short a second later (docs/experiments/2026-12-18-steering.md).
pub const TURN_GAIN: f64 = 1.4;
/// The share of its own turn that a character is asked to give up: a body already turning
/// carries on for a while, and asking on top of that swings it past the heading.
pub const TURN_DAMPING: f64 = 0.5;
/// The span a character's turning rate is measured over, in seconds.
pub const TURN_RATE_SPAN_S: f64 = 0.25;
/// A character lacking more than this of its heading, in degrees, is warped toward it: turned
/// by its lack a second, as engines turn a character whose animation turns too slowly. The
/// shipped model answers a 90 degree corner late, and more so to the left
/// (docs/experiments/2026-12-24-warp.md).
pub const WARP_FROM: f64 = 10.0;
/// The fastest a warp turns a character, in degrees a second: faster, its planted feet skid.
pub const WARP_MAX: f64 = 25.0;
/// A character walking within this of the speed asked, in m/s, keeps its model's own pace.
pub const PACE_BAND: f64 = 0.15;
/// The slowest and the fastest a [`Course`] plays a character, as engines bound a walk's play
/// rate: far from its own pace, a stride's length and rhythm no longer match.
pub const PACE_RANGE: (f64, f64) = (0.7, 1.4);
/// The span a character's speed is measured over, in seconds: about a step.
pub const PACE_SPAN_S: f64 = 0.5;
/// How fast a pace moves to the one wanted: the time constant, in seconds.
pub const PACE_EASE_S: f64 = 0.3;
/// A character still this far from its heading, in degrees, or turning this fast, in degrees
/// a second, keeps its model's own pace: people slow in sharp turns, and a turn played faster
/// swings past its heading.
pub const PACE_TURN: (f64, f64) = (20.0, 40.0);

/// One timed command of a [`Script`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// When it starts, in seconds after the seed.
    pub at: f64,
    /// The heading wanted in the room, in degrees from the seed's last facing; positive is left.
    pub heading_deg: f64,
    /// The speed wanted, in m/s.
    pub speed: f64,
}

/// Timed commands, in order; each holds until the next.
#[derive(Clone, Debug, PartialEq)]
pub struct Script {
    /// The commands, by start time.
    pub commands: Vec<Command>,
}

/// The scripts built in, by name: what the steering issue's tests drive.
pub const BUILT_IN: [&str; 5] = ["straight", "circle", "zigzag", "ramp", "stop-and-go"];

impl Script {
    /// A built-in script of `seconds`: `straight` (walk ahead at 1.4 m/s), `circle` (turn 30
    /// degrees left every second), `zigzag` (45 degrees left and right every 4 s), `ramp`
    /// (0.5 m/s up to 3 m/s in steps of 0.25 every 3 s) or `stop-and-go` (walk 8 s, stand 4 s).
    pub fn built_in(name: &str, seconds: f64) -> Option<Script> {
        let every = |step: f64, f: &dyn Fn(usize) -> (f64, f64)| {
            let n = (seconds / step).ceil().max(1.0) as usize;
            (0..n)
                .map(|k| {
                    let (heading_deg, speed) = f(k);
                    Command {
                        at: k as f64 * step,
                        heading_deg,
                        speed,
                    }
                })
                .collect()
        };
        let commands = match name {
            "straight" => every(seconds.max(1.0), &|_| (0.0, 1.4)),
            "circle" => every(1.0, &|k| (30.0 * k as f64, 1.4)),
            "zigzag" => every(4.0, &|k| (if k % 2 == 0 { 45.0 } else { -45.0 }, 1.4)),
            "ramp" => every(3.0, &|k| (0.0, (0.5 + 0.25 * k as f64).min(3.0))),
            "stop-and-go" => every(4.0, &|k| (0.0, if k % 3 == 2 { 0.0 } else { 1.4 })),
            _ => return None,
        };
        Some(Script { commands })
    }

    /// The built-in scripts in turn: `straight` for character 0, `circle` for 1, and so on,
    /// `straight` again for 5. What a crowd of examples and benchmarks walks.
    pub fn in_turn(character: usize, seconds: f64) -> Script {
        Script::built_in(BUILT_IN[character % BUILT_IN.len()], seconds).expect("a built-in name")
    }

    /// Parses a script file: one command a line, `SECONDS HEADING_DEGREES SPEED_M_S`, in
    /// increasing time; `#` starts a comment. `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Script> {
        let mut commands: Vec<Command> = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let error = |message: String| Error::Parse {
                path: path.to_path_buf(),
                line: i + 1,
                column: None,
                message,
            };
            let values: Vec<f64> = line
                .split_whitespace()
                .map(|v| {
                    v.parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| error(format!("`{v}` is not a number")))
                })
                .collect::<Result<_>>()?;
            let [at, heading_deg, speed] = values[..] else {
                return Err(error(format!(
                    "expected `SECONDS HEADING_DEGREES SPEED_M_S`, found {} values",
                    values.len()
                )));
            };
            if at < 0.0 || speed < 0.0 {
                return Err(error("time and speed cannot be negative".into()));
            }
            if commands.last().is_some_and(|c| c.at >= at) {
                return Err(error(format!(
                    "{at} s does not come after the command before"
                )));
            }
            commands.push(Command {
                at,
                heading_deg,
                speed,
            });
        }
        if commands.is_empty() {
            return Err(Error::invalid(
                path.display().to_string(),
                "holds no command (lines of `SECONDS HEADING_DEGREES SPEED_M_S`)",
            ));
        }
        Ok(Script { commands })
    }

    /// The command in force `seconds` after the seed (the first one before it starts).
    pub fn at(&self, seconds: f64) -> Command {
        let k = self.commands.partition_point(|c| c.at <= seconds);
        self.commands[k.saturating_sub(1)]
    }
}

/// What a drive did, frame by frame.
#[derive(Clone, Debug)]
pub struct Drive {
    /// The predicted full frames `[frames, channels]`.
    pub frames: Array2<f64>,
    /// The body root's facing after each frame, in radians from the seed's last facing.
    pub facing: Vec<f64>,
    /// The body root's place on the floor after each frame, in the room's units.
    pub at: Vec<DVec3>,
    /// The command in force at each frame.
    pub commands: Vec<Command>,
    /// The turn warps have given the character by each frame, in radians.
    pub warped: Vec<f64>,
}

/// Scripts for every character of a batched predictor, each read relative to where its
/// character faced when the course was made: what a game loop steers a crowd with.
#[derive(Clone, Debug)]
pub struct Course {
    scripts: Vec<Script>,
    start: Vec<f64>,
    /// Each character's facings over the last [`TURN_RATE_SPAN_S`], oldest first.
    past: Vec<VecDeque<f64>>,
    /// Frames in that span.
    span: usize,
    /// Each character's places and paces over the last [`PACE_SPAN_S`], oldest first.
    walked: Vec<VecDeque<(DVec3, f64)>>,
    /// Frames in that span.
    pace_span: usize,
    /// Skeleton units in a metre.
    units_per_metre: f64,
    /// The turn warps have given each character so far, in radians.
    warped: Vec<f64>,
    /// Whether each character follows its script, or was let go to its own controls.
    following: Vec<bool>,
}

impl Course {
    /// One script per character of `predictor`, which must be steerable. Headings count from
    /// where each character faces now.
    pub fn new(predictor: &Predictor, scripts: Vec<Script>) -> Result<Course> {
        if scripts.len() != predictor.batch() {
            return Err(Error::invalid(
                "course",
                format!(
                    "{} scripts for {} characters",
                    scripts.len(),
                    predictor.batch()
                ),
            ));
        }
        let start = (0..predictor.batch())
            .map(|i| predictor.facing(i).map(|(f, _)| f))
            .collect::<Option<Vec<f64>>>()
            .ok_or_else(|| uncontrolled("drive"))?;
        let fps = predictor.model().fps();
        let span = ((TURN_RATE_SPAN_S * fps).round() as usize).max(1);
        let pace_span = ((PACE_SPAN_S * fps).round() as usize).max(1);
        let units_per_metre = match predictor.model().run().root {
            RootMotion::Facing(s) => s.units_per_metre,
            _ => unreachable!("a model with a facing is steerable"),
        };
        // Built one by one: a cloned VecDeque keeps no spare capacity, and would allocate.
        let n = scripts.len();
        Ok(Course {
            past: (0..n).map(|_| VecDeque::with_capacity(span + 1)).collect(),
            walked: (0..n)
                .map(|_| VecDeque::with_capacity(pace_span + 1))
                .collect(),
            warped: vec![0.0; n],
            following: vec![true; n],
            scripts,
            start,
            span,
            pace_span,
            units_per_metre,
        })
    }

    /// Asks every character for its command at `seconds` after the seed: [`TURN_GAIN`] times
    /// the heading it still lacks, less [`TURN_DAMPING`] of the turn it makes by itself over
    /// the control's horizon. A character lacking more than [`WARP_FROM`] is warped toward its
    /// heading, at most [`WARP_MAX`]. A character off the speed asked by more than [`PACE_BAND`] is
    /// paced to come within it, unless it turns or stops ([`PACE_TURN`], [`STOP_SPEED`]): a
    /// stop played slower ends later. Call it before each [`Predictor::advance`].
    pub fn steer(&mut self, predictor: &mut Predictor, seconds: f64) -> Result<()> {
        let fps = predictor.model().fps();
        let ease = 1.0 - (-1.0 / (PACE_EASE_S * fps)).exp();
        let scripts = self.scripts.iter().zip(&self.start).zip(&mut self.past);
        for (i, ((script, start), past)) in scripts.enumerate() {
            if !self.following[i] {
                continue;
            }
            let command = script.at(seconds);
            let (now, at) = predictor.facing(i).expect("checked by Course::new");
            if past.len() > self.span {
                past.pop_front();
            }
            past.push_back(now);
            // Radians a second; facings are not wrapped, so a turn never jumps.
            let turn = (now - past[0]) * fps / (past.len() - 1).max(1) as f64;
            let lack = wrap(start + command.heading_deg.to_radians() - now);
            if lack.abs() > WARP_FROM.to_radians() {
                // Its lack a second, so the warp fades as the turn closes.
                let rate = lack.abs().min(WARP_MAX.to_radians());
                let by = lack.signum() * rate / fps;
                predictor.turn(i, by)?;
                self.warped[i] += by;
            }
            let ask = TURN_GAIN * lack - TURN_DAMPING * turn * HORIZON_S;
            let control = Control {
                heading: ask.clamp(-std::f64::consts::PI, std::f64::consts::PI),
                speed: command.speed,
            };
            predictor.steer(i, control)?;
            let walked = &mut self.walked[i];
            if walked.len() > self.pace_span {
                walked.pop_front();
            }
            let rate = predictor.pace_rate(i);
            walked.push_back((at, rate));
            let turning =
                lack.abs() > PACE_TURN.0.to_radians() || turn.abs() > PACE_TURN.1.to_radians();
            let wanted = match pace(walked, command.speed, fps, self.units_per_metre) {
                Some(_) if turning || command.speed < STOP_SPEED => 1.0,
                Some(wanted) => wanted,
                None => continue,
            };
            predictor.pace(i, rate + ease * (wanted - rate))?;
        }
        Ok(())
    }

    /// Asks character `i` to face `heading` and walk `speed` m/s until the next call, as an
    /// engine steers by a stick each frame. `heading` is in radians about the vertical, as
    /// [`Predictor::facing`] reads it. Allocates only when the script held other commands.
    pub fn follow(&mut self, i: usize, heading: f64, speed: f64) {
        let command = Command {
            at: 0.0,
            heading_deg: (heading - self.start[i]).to_degrees(),
            speed,
        };
        match self.scripts[i].commands.as_mut_slice() {
            [only] => *only = command,
            _ => self.scripts[i].commands = vec![command],
        }
        self.following[i] = true;
    }

    /// Leaves character `i` to the controls set on its predictor: [`Self::steer`] passes it
    /// by until [`Self::follow`] asks it again.
    pub fn let_go(&mut self, i: usize) {
        self.following[i] = false;
        // Its turn and speed are measured afresh when it follows again.
        self.past[i].clear();
        self.walked[i].clear();
    }

    /// Where character `i` faces, in radians from its seed's last facing.
    pub fn facing(&self, predictor: &Predictor, i: usize) -> f64 {
        predictor.facing(i).expect("checked by Course::new").0 - self.start[i]
    }

    /// The turn warps have given character `i` so far, in radians: the share of its facing
    /// that its model did not turn.
    pub fn warped(&self, i: usize) -> f64 {
        self.warped[i]
    }
}

/// The pace that brings a character within [`PACE_BAND`] of `speed` m/s, from its places and
/// paces `walked` at `fps`; `None` before it has walked a frame. Its model's own speed is the
/// distance over the model frames those paces stepped.
fn pace(
    walked: &VecDeque<(DVec3, f64)>,
    speed: f64,
    fps: f64,
    units_per_metre: f64,
) -> Option<f64> {
    let (first, last) = (walked.front()?.0, walked.back()?.0);
    let model_seconds: f64 = walked.iter().skip(1).map(|(_, r)| r).sum::<f64>() / fps;
    if model_seconds <= 0.0 {
        return None;
    }
    let own = (last - first).length() / units_per_metre / model_seconds;
    let (lo, hi) = PACE_RANGE;
    let want = if own < speed - PACE_BAND {
        if own > 1e-3 {
            (speed - PACE_BAND) / own
        } else {
            hi
        }
    } else if own > speed + PACE_BAND {
        (speed + PACE_BAND) / own
    } else {
        1.0
    };
    Some(want.clamp(lo, hi))
}

/// Drives the first character of `predictor` by `script` for `frames` frames, at its model's rate.
pub fn drive(predictor: &mut Predictor, script: &Script, frames: usize) -> Result<Drive> {
    let fps = predictor.model().fps();
    let channels = predictor.model().skeleton().num_channels();
    let mut course = Course::new(predictor, vec![script.clone()])?;
    let mut out = Array2::zeros((frames, channels));
    let (mut facing, mut at, mut commands) = (Vec::new(), Vec::new(), Vec::new());
    let mut warped = Vec::new();
    for t in 0..frames {
        let seconds = t as f64 / fps;
        course.steer(predictor, seconds)?;
        let pose = predictor.step();
        out.row_mut(t)
            .assign(&ndarray::ArrayView1::from(pose.frame));
        facing.push(course.facing(predictor, 0));
        at.push(predictor.facing(0).expect("checked by Course::new").1);
        commands.push(script.at(seconds));
        warped.push(course.warped(0));
    }
    Ok(Drive {
        frames: out,
        facing,
        at,
        commands,
        warped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripts_parse_and_bad_lines_are_named() {
        let path = Path::new("walk.txt");
        let s = Script::parse(
            "# a walk\n0 0 1.4\n5 90 1.4  # turn left\n\n10 90 3\n",
            path,
        )
        .unwrap();
        assert_eq!(s.commands.len(), 3);
        assert_eq!(s.at(0.0).speed, 1.4);
        assert_eq!(s.at(7.0).heading_deg, 90.0);
        assert_eq!(s.at(12.0).speed, 3.0);
        for (text, line, says) in [
            ("0 0 1.4\n2 x 1\n", 2, "`x` is not a number"),
            ("0 0\n", 1, "found 2 values"),
            ("0 0 1\n0 5 1\n", 2, "does not come after"),
            ("0 0 -1\n", 1, "cannot be negative"),
        ] {
            let err = Script::parse(text, path).unwrap_err();
            let msg = err.to_string();
            assert!(msg.contains(says), "{msg}");
            assert!(
                matches!(err, Error::Parse { line: l, .. } if l == line),
                "{msg}"
            );
        }
        assert!(Script::parse("# nothing\n", path).is_err());
        for name in BUILT_IN {
            let s = Script::built_in(name, 60.0).unwrap();
            assert!(
                s.commands.iter().all(|c| c.at < 60.0 && c.speed <= 3.0),
                "{name}"
            );
        }
    }
}
