//! Pace: a character's motion played faster or slower than its model's clock, as engines
//! speed up or slow down a walk cycle to match the speed asked.
//!
//! A paced character advances `rate` model frames per [`super::Predictor::advance`]: zero, one
//! or two network steps, and a pose in between the last two. Its stride stays tied to its
//! travel. The Bandai-Namco takes keep one pace each, so a steered model's walk barely answers
//! its speed control; the pace makes up the rest (docs/experiments/2026-12-24-pace.md).

use super::engine::EngineState;
use crate::features::wrap_degrees;
use crate::skeleton::Skeleton;

/// The slowest pace a predictor plays a character at, in model frames per advance.
pub const MIN_PACE: f64 = 0.25;
/// The fastest: at most two network steps per advance.
pub const MAX_PACE: f64 = 2.0;

/// Each paced character's clock and its last two model frames, where a pose is read between.
pub(super) struct Paced {
    /// Model frames per advance, each character.
    pub rate: Vec<f64>,
    /// The model time each character's pose is shown at, in frames since pacing began.
    pub clock: Vec<f64>,
    /// Model frames stepped since pacing began: the time of `net`.
    pub done: Vec<f64>,
    /// The full frames before the last step and after it, `[batch, frame]` each.
    pub prev: Vec<f64>,
    pub net: Vec<f64>,
    /// The characters stepped in a pass, and their poses packed.
    pub rows: Vec<usize>,
    pub input: Vec<f32>,
    pub output: Vec<f32>,
    /// Scratch for stepping some characters alone ([`super::engine::Engine::step_rows`]).
    pub spare: EngineState,
    /// Which frame columns are Euler angles in degrees, read the short way round.
    degrees: Vec<bool>,
}

impl Paced {
    /// Every character of a batch at pace 1, its two frames both `frames`.
    pub fn new(skeleton: &Skeleton, frames: &[f64], spare: EngineState, dim: usize) -> Paced {
        let batch = spare.batch();
        let mut degrees = vec![false; frames.len() / batch];
        skeleton
            .euler_columns()
            .into_iter()
            .for_each(|c| degrees[c] = true);
        Paced {
            rate: vec![1.0; batch],
            clock: vec![0.0; batch],
            done: vec![0.0; batch],
            prev: frames.to_vec(),
            net: frames.to_vec(),
            rows: Vec::with_capacity(batch),
            input: vec![0.0; batch * dim],
            output: vec![0.0; batch * dim],
            spare,
            degrees,
        }
    }

    /// Bytes held for the whole batch: the spare state, the two frames and the packed poses.
    pub fn bytes(&self) -> usize {
        self.spare.bytes()
            + (self.prev.len() + self.net.len() + 3 * self.rate.len()) * size_of::<f64>()
            + (self.input.len() + self.output.len()) * size_of::<f32>()
            + self.rows.capacity() * size_of::<usize>()
            + self.degrees.len()
    }

    /// Moves every character's clock on by its rate.
    pub fn tick(&mut self) {
        self.clock
            .iter_mut()
            .zip(&self.rate)
            .for_each(|(c, r)| *c += r);
    }

    /// Lists in `rows` the characters whose clock has passed their last model frame; false
    /// when there are none.
    pub fn behind(&mut self) -> bool {
        self.rows.clear();
        let late = (0..self.rate.len()).filter(|&b| self.done[b] < self.clock[b] - 1e-9);
        self.rows.extend(late);
        !self.rows.is_empty()
    }

    /// Keeps character `b`'s new model frame `frame`, and the last one before it.
    pub fn stepped(&mut self, b: usize, frame: &[f64]) {
        let n = frame.len();
        let (prev, net) = (&mut self.prev[b * n..][..n], &mut self.net[b * n..][..n]);
        prev.copy_from_slice(net);
        net.copy_from_slice(frame);
        self.done[b] += 1.0;
    }

    /// Writes into `frame` character `b`'s pose at its clock, between its last two model
    /// frames.
    pub fn show(&mut self, b: usize, frame: &mut [f64]) {
        let n = frame.len();
        // The share of the way from the frame before to the last one.
        let w = (1.0 - (self.done[b] - self.clock[b])).clamp(0.0, 1.0);
        let (prev, net) = (&self.prev[b * n..][..n], &self.net[b * n..][..n]);
        if w >= 1.0 {
            frame.copy_from_slice(net);
            return;
        }
        for (((out, &p), &q), &degrees) in frame.iter_mut().zip(prev).zip(net).zip(&self.degrees) {
            // An angle goes the short way round.
            let q = if degrees { wrap_degrees(q, p) } else { q };
            *out = p + w * (q - p);
        }
    }
}
