//! Features: the normalised vector a model sees for each frame.
//!
//! Per-dimension statistics come from the training clips. Dimensions whose standard deviation is
//! below [`CONSTANT_STD`] carry no motion (end sites, fixed finger joints, the root's unused
//! rotation ...) and are dropped from the model's input, then restored to their training mean.

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Standard deviation below which a dimension counts as constant (Martinez et al.).
pub const CONSTANT_STD: f64 = 1e-4;

/// How kept dimensions are scaled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scaling {
    /// `(x - min) / (max - min)`, into `[0, 1]`: the paper's choice (section 4.2).
    MinMax,
    /// `(x - mean) / std`: Martinez et al.'s choice.
    MeanStd,
}

/// Statistics of the training frames, and the map between full frames and model features.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// How kept dimensions are scaled.
    pub scaling: Scaling,
    /// Per-dimension mean of the training frames.
    pub mean: Vec<f64>,
    /// Per-dimension population standard deviation (numpy's default).
    pub std: Vec<f64>,
    /// Per-dimension minimum.
    pub min: Vec<f64>,
    /// Per-dimension maximum.
    pub max: Vec<f64>,
    /// Indices of the dimensions that are not constant: the model's features, in order.
    pub kept: Vec<usize>,
}

impl Normalizer {
    /// Statistics over every frame of `clips` (all of the same width).
    pub fn fit<'a>(scaling: Scaling, clips: &[ArrayView2<'a, f64>]) -> Result<Self> {
        let dim = clips.first().map_or(0, |c| c.ncols());
        let frames: usize = clips.iter().map(|c| c.nrows()).sum();
        if frames == 0 || clips.iter().any(|c| c.ncols() != dim) {
            return Err(Error::invalid(
                "normalisation",
                "needs at least one frame, and clips of one width",
            ));
        }
        let mut mean = vec![0.0; dim];
        let mut min = vec![f64::INFINITY; dim];
        let mut max = vec![f64::NEG_INFINITY; dim];
        for row in clips.iter().flat_map(|c| c.outer_iter()) {
            for (d, &v) in row.iter().enumerate() {
                mean[d] += v;
                min[d] = min[d].min(v);
                max[d] = max[d].max(v);
            }
        }
        mean.iter_mut().for_each(|m| *m /= frames as f64);
        // Two passes: the sum of squared deviations is exact where sum-of-squares would cancel.
        let mut var = vec![0.0; dim];
        for row in clips.iter().flat_map(|c| c.outer_iter()) {
            for (d, &v) in row.iter().enumerate() {
                var[d] += (v - mean[d]).powi(2);
            }
        }
        let std: Vec<f64> = var.iter().map(|v| (v / frames as f64).sqrt()).collect();
        let kept = (0..dim).filter(|&d| std[d] >= CONSTANT_STD).collect();
        Ok(Normalizer {
            scaling,
            mean,
            std,
            min,
            max,
            kept,
        })
    }

    /// Width of a full frame.
    pub fn frame_dim(&self) -> usize {
        self.mean.len()
    }

    /// Width of a model feature vector (the kept dimensions).
    pub fn feature_dim(&self) -> usize {
        self.kept.len()
    }

    fn scale(&self, d: usize) -> (f64, f64) {
        match self.scaling {
            Scaling::MinMax => (self.min[d], self.max[d] - self.min[d]),
            Scaling::MeanStd => (self.mean[d], self.std[d]),
        }
    }

    /// Model features of full frames `[frames, frame_dim]` -> `[frames, feature_dim]`.
    pub fn normalize(&self, frames: ArrayView2<f64>) -> Result<Array2<f32>> {
        self.check_width(frames.ncols(), self.frame_dim(), "frames")?;
        Ok(Array2::from_shape_fn(
            (frames.nrows(), self.feature_dim()),
            |(t, k)| {
                let d = self.kept[k];
                let (offset, scale) = self.scale(d);
                ((frames[[t, d]] - offset) / scale) as f32
            },
        ))
    }

    /// Full frames of model features, constant dimensions restored to their training mean.
    pub fn denormalize(&self, features: ArrayView2<f32>) -> Result<Array2<f64>> {
        self.check_width(features.ncols(), self.feature_dim(), "features")?;
        let mut out = Array2::zeros((features.nrows(), self.frame_dim()));
        for (f, mut o) in features.outer_iter().zip(out.outer_iter_mut()) {
            let o = o.as_slice_mut().expect("a fresh array is contiguous");
            match f.as_slice() {
                Some(f) => self.denormalize_into(f, o),
                None => self.denormalize_into(&f.to_vec(), o),
            }
        }
        Ok(out)
    }

    /// One full frame of one feature vector, written into `frame` without allocating (the
    /// predictor's per-step path). Panics unless the widths are `feature_dim` and `frame_dim`.
    pub fn denormalize_into(&self, features: &[f32], frame: &mut [f64]) {
        assert_eq!(features.len(), self.feature_dim(), "feature width");
        assert_eq!(frame.len(), self.frame_dim(), "frame width");
        frame.copy_from_slice(&self.mean);
        for (&d, &x) in self.kept.iter().zip(features) {
            let (offset, scale) = self.scale(d);
            frame[d] = x as f64 * scale + offset;
        }
    }

    /// One feature vector of one full frame, written into `features` without allocating.
    /// Panics unless the widths are `frame_dim` and `feature_dim`.
    pub fn normalize_into(&self, frame: &[f64], features: &mut [f32]) {
        assert_eq!(frame.len(), self.frame_dim(), "frame width");
        assert_eq!(features.len(), self.feature_dim(), "feature width");
        for (&d, x) in self.kept.iter().zip(features) {
            let (offset, scale) = self.scale(d);
            *x = ((frame[d] - offset) / scale) as f32;
        }
    }

    /// `denormalize(normalize(frames))`: what a model's view of the data looks like in full frames.
    pub fn round_trip(&self, frames: ArrayView2<f64>) -> Result<Array2<f64>> {
        self.denormalize(self.normalize(frames)?.view())
    }

    fn check_width(&self, got: usize, want: usize, what: &str) -> Result<()> {
        if got == want {
            Ok(())
        } else {
            Err(Error::invalid(
                "normalisation",
                format!("{what} have {got} dimensions, the statistics {want}"),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn drops_constant_dims_and_restores_them() {
        let a = array![[1.0, 5.0, 0.0], [3.0, 5.0, 2.0]];
        let b = array![[2.0, 5.0, 4.0]];
        for scaling in [Scaling::MinMax, Scaling::MeanStd] {
            let n = Normalizer::fit(scaling, &[a.view(), b.view()]).unwrap();
            assert_eq!(n.kept, [0, 2]);
            assert_eq!(n.mean, [2.0, 5.0, 2.0]);
            assert!((n.std[0] - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
            let f = n.normalize(a.view()).unwrap();
            assert_eq!(f.dim(), (2, 2));
            if scaling == Scaling::MinMax {
                assert_eq!(f, array![[0.0f32, 0.0], [1.0, 0.5]]);
            } else {
                assert!((f[[0, 0]] + 1.224_744_9).abs() < 1e-6);
            }
            let back = n.denormalize(f.view()).unwrap();
            assert!(back.iter().zip(&a).all(|(x, y)| (x - y).abs() < 1e-6));
            let json = serde_json::to_string(&n).unwrap();
            assert_eq!(serde_json::from_str::<Normalizer>(&json).unwrap(), n);
        }
    }

    #[test]
    fn wrong_width_is_an_error() {
        let n =
            Normalizer::fit(Scaling::MeanStd, &[array![[1.0, 2.0], [2.0, 3.0]].view()]).unwrap();
        let err = n.normalize(array![[1.0, 2.0, 3.0]].view()).unwrap_err();
        assert!(
            err.to_string().contains("3 dimensions, the statistics 2"),
            "{err}"
        );
        assert!(Normalizer::fit(Scaling::MeanStd, &[]).is_err());
    }
}
