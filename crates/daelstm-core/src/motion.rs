//! `Motion`: a skeleton, a frame rate and a `[frames, channels]` matrix of values.

use std::ops::Range;
use std::sync::Arc;

use ndarray::{Array2, ArrayView2, Axis as NdAxis, s};

use crate::error::{Error, Result};
use crate::skeleton::Skeleton;

/// A motion clip: `frames[t, c]` is channel `c` (see [`Skeleton::channel_range`]) at frame `t`.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// The skeleton the channels belong to (shared between clips of one dataset).
    pub skeleton: Arc<Skeleton>,
    /// Frames per second.
    pub fps: f64,
    /// One row per frame, one column per channel.
    pub frames: Array2<f64>,
}

impl Motion {
    /// Wraps `frames`, checking its width against the skeleton and that every value is finite.
    pub fn new(skeleton: Arc<Skeleton>, fps: f64, frames: Array2<f64>) -> Result<Self> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::invalid(
                "motion",
                format!("frame rate {fps} is not positive"),
            ));
        }
        check_frames("motion", &skeleton, frames.view())?;
        Ok(Motion {
            skeleton,
            fps,
            frames,
        })
    }

    /// Number of frames.
    pub fn num_frames(&self) -> usize {
        self.frames.nrows()
    }

    /// Every `step`-th frame, starting with the first (Martinez's "even" frames for `step = 2`).
    pub fn every_nth(&self, step: usize) -> Motion {
        assert!(step > 0, "step must be positive");
        Motion {
            skeleton: self.skeleton.clone(),
            fps: self.fps / step as f64,
            frames: self.frames.slice(s![..;step, ..]).to_owned(),
        }
    }

    /// Resamples to `fps` by keeping every n-th frame; `fps` must divide the clip's rate (50 -> 25,
    /// 120 -> 30, 120 -> 60 ...), since interpolating rotations would change the data.
    pub fn resample(&self, fps: f64) -> Result<Motion> {
        let ratio = self.fps / fps;
        let step = ratio.round();
        if !(fps > 0.0 && step >= 1.0 && (ratio - step).abs() < 1e-6) {
            return Err(Error::invalid(
                "resample",
                format!(
                    "{fps} fps does not divide {} fps: choose a rate such as {}",
                    self.fps,
                    self.fps / 2.0
                ),
            ));
        }
        Ok(self.every_nth(step as usize))
    }

    /// The frames in `range`, as a new clip.
    pub fn slice(&self, range: Range<usize>) -> Result<Motion> {
        if range.start > range.end || range.end > self.num_frames() {
            return Err(Error::invalid(
                "slice",
                format!(
                    "frames {range:?} outside a clip of {} frames",
                    self.num_frames()
                ),
            ));
        }
        Ok(Motion {
            skeleton: self.skeleton.clone(),
            fps: self.fps,
            frames: self.frames.slice(s![range, ..]).to_owned(),
        })
    }

    /// Views of consecutive windows of `len` frames, starting every `stride` frames; a tail shorter
    /// than `len` is left out.
    pub fn windows(&self, len: usize, stride: usize) -> impl Iterator<Item = ArrayView2<'_, f64>> {
        assert!(
            len > 0 && stride > 0,
            "window length and stride must be positive"
        );
        let n = self.num_frames();
        (0..)
            .map(move |w| w * stride)
            .take_while(move |&t| t + len <= n)
            .map(move |t| self.frames.slice(s![t..t + len, ..]))
    }

    /// Appends `other`'s frames (same skeleton and rate).
    pub fn concat(&self, other: &Motion) -> Result<Motion> {
        if self.skeleton != other.skeleton || self.fps != other.fps {
            return Err(Error::invalid(
                "concat",
                "clips have different skeletons or frame rates",
            ));
        }
        let frames = ndarray::concatenate(NdAxis(0), &[self.frames.view(), other.frames.view()])
            .map_err(|e| Error::invalid("concat", e.to_string()))?;
        Ok(Motion {
            skeleton: self.skeleton.clone(),
            fps: self.fps,
            frames,
        })
    }
}

/// Checks that `frames` are full frames of `skeleton` (one column per channel) with finite
/// values; errors name `context`, and the frame and channel of a bad value.
pub fn check_frames(context: &str, skeleton: &Skeleton, frames: ArrayView2<f64>) -> Result<()> {
    if frames.ncols() != skeleton.num_channels() {
        return Err(Error::invalid(
            context,
            format!(
                "frames have {} columns but the skeleton has {} channels",
                frames.ncols(),
                skeleton.num_channels()
            ),
        ));
    }
    if let Some(((t, c), v)) = frames.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(Error::invalid(
            context,
            format!("frame {t}, channel {c} is {v}"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(frames: usize, fps: f64) -> Motion {
        let s = Arc::new(Skeleton::h36m());
        let data = Array2::from_shape_fn((frames, 99), |(t, c)| (t * 100 + c) as f64);
        Motion::new(s, fps, data).unwrap()
    }

    #[test]
    fn resample_keeps_every_nth_frame() {
        let m = ramp(7, 50.0).resample(25.0).unwrap();
        assert_eq!(m.num_frames(), 4);
        assert_eq!(m.fps, 25.0);
        assert_eq!(m.frames[[3, 5]], 605.0);
        let m = ramp(240, 120.0).resample(30.0).unwrap();
        assert_eq!(m.num_frames(), 60);
        assert_eq!(m.frames[[1, 0]], 400.0);
        assert!(ramp(10, 50.0).resample(30.0).is_err());
    }

    #[test]
    fn windows_and_slices() {
        let m = ramp(10, 25.0);
        let w: Vec<_> = m.windows(4, 3).collect();
        assert_eq!(w.len(), 3);
        assert_eq!(w[2][[0, 0]], 600.0);
        assert_eq!(m.slice(2..5).unwrap().frames[[0, 1]], 201.0);
        assert!(m.slice(8..11).is_err());
    }

    #[test]
    fn rejects_nan_and_wrong_width() {
        let s = Arc::new(Skeleton::h36m());
        let mut data = Array2::zeros((2, 99));
        data[[1, 7]] = f64::NAN;
        let err = Motion::new(s.clone(), 50.0, data).unwrap_err();
        assert!(err.to_string().contains("frame 1, channel 7"), "{err}");
        assert!(Motion::new(s, 50.0, Array2::zeros((2, 98))).is_err());
    }
}
