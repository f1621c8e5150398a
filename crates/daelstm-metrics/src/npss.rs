//! NPSS, the normalised power spectrum similarity of Gopalakrishnan et al. 2019 ("A Neural Temporal
//! Model for Human Motion Prediction", CVPR): how far a prediction's frequency content is from the
//! truth's, indifferent to phase, so that a walk predicted half a step out of time is not punished
//! like a frozen pose.
//!
//! For every sequence and feature dimension (an Euler angle or exp-map component of a kept
//! dimension): the power spectrum over time of truth and prediction, each normalised to sum 1 over
//! frequency; their cumulative sums; the earth mover's distance between the two spectra, which for
//! distributions on a line is the sum of absolute differences of the cumulative sums. The score is
//! the mean of those distances weighted by each dimension's total ground-truth power, so that
//! dimensions that barely move count little. 0 is a perfect match; lower is better.

use daelstm_core::{Error, Result, Skeleton};
use ndarray::{Array2, ArrayView2, Axis};
use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

use crate::body::check_pair;
use crate::euler::{MIN_STD, to_euler};

/// Which spectrum is compared.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Spectrum {
    /// `|X_k|^2`, the power spectrum as the paper defines it.
    #[default]
    Power,
    /// `Re(X_k)^2`: what the authors' `metrics.py` (`compute_npss`) actually computes, and so what
    /// their published numbers and everyone who reuses that function report. It stores the FFT in an
    /// array allocated with `np.zeros` (float64), and numpy drops the imaginary part on assignment
    /// (with a `ComplexWarning`). Use this to compare with those numbers.
    ReferenceRealPart,
}

/// NPSS of one predicted sequence against its ground truth, both `[frames, dims]`, with the paper's
/// power spectrum ([`Spectrum::Power`]).
pub fn npss(gt: ArrayView2<f64>, pred: ArrayView2<f64>) -> Result<f64> {
    npss_batch(&[(gt, pred)], Spectrum::Power)
}

/// NPSS over several `(ground truth, prediction)` pairs, as the reference computes it for a test
/// set: one weighted mean over every (sequence, dimension), each weighted by its ground truth's
/// total power (not a mean of per-sequence scores). Pairs may differ in length but not in width.
pub fn npss_batch(pairs: &[(ArrayView2<f64>, ArrayView2<f64>)], spectrum: Spectrum) -> Result<f64> {
    let mut planner = FftPlanner::<f64>::new();
    let (mut weighted, mut total_weight) = (0.0, 0.0);
    for (i, (gt, pred)) in pairs.iter().enumerate() {
        check(i, gt, pred, pairs[0].0.ncols())?;
        let fft = planner.plan_fft_forward(gt.nrows());
        let mut buffer = vec![Complex::new(0.0, 0.0); gt.nrows()];
        let mut spectrum_of = |column: ndarray::ArrayView1<f64>| -> Vec<f64> {
            for (b, &v) in buffer.iter_mut().zip(column) {
                *b = Complex::new(v, 0.0);
            }
            fft.process(&mut buffer);
            buffer
                .iter()
                .map(|c| match spectrum {
                    Spectrum::Power => c.norm_sqr(),
                    Spectrum::ReferenceRealPart => c.re * c.re,
                })
                .collect()
        };
        for d in 0..gt.ncols() {
            let truth = spectrum_of(gt.column(d));
            let predicted = spectrum_of(pred.column(d));
            let weight: f64 = truth.iter().sum();
            weighted += weight * emd(&truth, &predicted);
            total_weight += weight;
        }
    }
    if pairs.is_empty() || total_weight <= 0.0 {
        // numpy's `np.average` raises ZeroDivisionError here: with no ground-truth power at all
        // there is nothing to weigh the distances by.
        return Err(Error::invalid(
            "npss",
            "the ground truth has no power in any dimension",
        ));
    }
    Ok(weighted / total_weight)
}

/// The Euler protocol's features of one window, ready for [`npss`] / [`npss_batch`]: both
/// `[frames, channels]` full frames of `skeleton` through [`to_euler`] (exp-maps to Martinez's
/// Euler angles, root translation and exp-map rotation zeroed), keeping the dimensions whose
/// ground-truth standard deviation exceeds [`MIN_STD`], as the protocol's error does.
pub fn euler_features(
    skeleton: &Skeleton,
    gt: ArrayView2<f64>,
    pred: ArrayView2<f64>,
) -> Result<(Array2<f64>, Array2<f64>)> {
    check_pair("npss", skeleton, gt, pred)?;
    let (g, p) = (to_euler(skeleton, gt), to_euler(skeleton, pred));
    let kept: Vec<usize> = (0..g.ncols())
        .filter(|&d| g.column(d).std(0.0) > MIN_STD)
        .collect();
    Ok((g.select(Axis(1), &kept), p.select(Axis(1), &kept)))
}

/// Earth mover's distance between two spectra, each normalised to sum 1 first. A spectrum with no
/// power stays all zeros, as in the reference (its cumulative sum is then 0 everywhere).
fn emd(truth: &[f64], predicted: &[f64]) -> f64 {
    let normalise = |p: &[f64]| -> Vec<f64> {
        let total: f64 = p.iter().sum();
        if total != 0.0 {
            p.iter().map(|v| v / total).collect()
        } else {
            vec![0.0; p.len()]
        }
    };
    let (t, p) = (normalise(truth), normalise(predicted));
    // Cumulative sums accumulated separately and then differenced, in numpy's order of operations,
    // so that results agree with the reference to the last few bits.
    let (mut ct, mut cp, mut distance) = (0.0, 0.0, 0.0);
    for (a, b) in t.iter().zip(&p) {
        ct += a;
        cp += b;
        distance += (cp - ct).abs();
    }
    distance
}

fn check(i: usize, gt: &ArrayView2<f64>, pred: &ArrayView2<f64>, width: usize) -> Result<()> {
    let context = || format!("npss pair {i}");
    if gt.dim() != pred.dim() {
        return Err(Error::invalid(
            context(),
            format!(
                "ground truth is {:?} but the prediction {:?}",
                gt.dim(),
                pred.dim()
            ),
        ));
    }
    if gt.nrows() == 0 || gt.ncols() == 0 || gt.ncols() != width {
        return Err(Error::invalid(
            context(),
            format!("{:?} frames x dims: need frames and {width} dims", gt.dim()),
        ));
    }
    if gt.iter().chain(pred.iter()).any(|v| !v.is_finite()) {
        return Err(Error::invalid(context(), "a value is not finite"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::zero_velocity;
    use ndarray::{Array2, array, s};

    #[test]
    fn identical_sequences_score_zero() {
        let gt = Array2::from_shape_fn((50, 4), |(t, d)| (0.3 * t as f64 + d as f64).sin());
        assert_eq!(npss(gt.view(), gt.view()).unwrap(), 0.0);
        assert!(npss(Array2::zeros((5, 2)).view(), gt.slice(s![..5, ..2])).is_err());
    }

    #[test]
    fn euler_features_keep_the_moving_dimensions() {
        // One H3.6M joint (exp-map column 9) bends over time: after the Euler conversion that is
        // one moving dimension; the root's translation and rotation are zeroed and dropped.
        let s = Skeleton::h36m();
        let gt = Array2::from_shape_fn((20, 99), |(t, c)| match c {
            0..=5 => 3.0 * t as f64,
            9 => 0.05 * t as f64,
            _ => 0.0,
        });
        let (g, p) = euler_features(&s, gt.view(), Array2::zeros((20, 99)).view()).unwrap();
        assert_eq!((g.ncols(), p.ncols()), (1, 1));
        assert!(p.iter().all(|&v| v == 0.0));
        assert!(euler_features(&s, gt.view(), Array2::zeros((19, 99)).view()).is_err());
    }

    #[test]
    fn four_frames_two_dims_by_hand() {
        // dim 0: truth [1, 0, 0, 0] has X = [1, 1, 1, 1]: power [1, 1, 1, 1], total 4, normalised
        //   cumulative [.25, .5, .75, 1]. Prediction [1, 1, 0, 0]: X_k = 1 + e^(-i pi k / 2) =
        //   [2, 1 - i, 0, 1 + i], power [4, 2, 0, 2] / 8, cumulative [.5, .75, .75, 1].
        //   EMD = .25 + .25 + 0 + 0 = 0.5.
        // dim 1: truth [1, -1, 1, -1] has X = [0, 0, 4, 0]: power all at k = 2, total 16,
        //   cumulative [0, 0, 1, 1]. Prediction [2, 0, 0, 0]: flat, cumulative [.25, .5, .75, 1].
        //   EMD = .25 + .5 + .25 + 0 = 1.
        // NPSS = (4 * 0.5 + 16 * 1) / (4 + 16) = 0.9.
        // With the reference's real part, dim 0's prediction keeps Re X = [2, 1, 0, 1]: power
        //   [4, 1, 0, 1] / 6, cumulative [2/3, 5/6, 5/6, 1], EMD = 5/12 + 4/12 + 1/12 = 5/6; dim 1
        //   is real already. NPSS = (4 * 5/6 + 16) / 20 = 29/30. (numpy: 0.9 and 0.9666666666666666.)
        let gt = array![[1.0, 1.0], [0.0, -1.0], [0.0, 1.0], [0.0, -1.0]];
        let pred = array![[1.0, 2.0], [1.0, 0.0], [0.0, 0.0], [0.0, 0.0]];
        assert!((npss(gt.view(), pred.view()).unwrap() - 0.9).abs() < 1e-9);
        let real = npss_batch(&[(gt.view(), pred.view())], Spectrum::ReferenceRealPart).unwrap();
        assert!((real - 29.0 / 30.0).abs() < 1e-9);
    }

    #[test]
    fn agrees_with_numpy_on_odd_lengths_and_batches() {
        // Values from numpy.fft on the same arrays (gt = sin(0.9 t (d + 1)) + 0.3 d,
        // pred = cos(0.7 t + d) (1 + 0.1 t), 7 frames x 3 dims; the batch adds the truth reversed
        // and doubled against the prediction squared).
        let gt = Array2::from_shape_fn((7, 3), |(t, d)| {
            (0.9 * t as f64 * (d as f64 + 1.0)).sin() + 0.3 * d as f64
        });
        let pred = Array2::from_shape_fn((7, 3), |(t, d)| {
            (0.7 * t as f64 + d as f64).cos() * (1.0 + 0.1 * t as f64)
        });
        let gt2 = Array2::from_shape_fn((7, 3), |(t, d)| 2.0 * gt[[6 - t, d]]);
        let pred2 = pred.mapv(|v| v * v);
        let one = [(gt.view(), pred.view())];
        let two = [(gt.view(), pred.view()), (gt2.view(), pred2.view())];
        let cases = [
            (&one[..], Spectrum::Power, 1.095963642939852),
            (&one[..], Spectrum::ReferenceRealPart, 3.140555533455556),
            (&two[..], Spectrum::Power, 1.497619102120149),
            (&two[..], Spectrum::ReferenceRealPart, 1.843314132632935),
        ];
        for (pairs, spectrum, expected) in cases {
            let got = npss_batch(pairs, spectrum).unwrap();
            assert!(
                (got - expected).abs() < 1e-12,
                "{spectrum:?}: {got} vs {expected}"
            );
        }
    }

    #[test]
    fn cmu_a_walk_out_of_phase_scores_better_than_a_frozen_pose() {
        let m = crate::fixture("cmu/131_01.bvh");
        // The protocol's features: for BVH data the Euler channels (degrees) that move. NPSS is
        // indifferent to the unit: each spectrum is normalised, and the weights all scale alike.
        let (start, len) = (300, 360);
        let window = |from: usize| m.frames.slice(s![from..from + len, ..]);
        let frozen = zero_velocity(m.frames.slice(s![..start, ..]), len);
        let (gt, still) = euler_features(&m.skeleton, window(start), frozen.view()).unwrap();
        assert_eq!(gt.ncols(), 69);
        assert_eq!(npss(gt.view(), gt.view()).unwrap(), 0.0);
        let zero = npss(gt.view(), still.view()).unwrap();
        for lag in [6, 30, 60] {
            let (g, late) =
                euler_features(&m.skeleton, window(start), window(start - lag)).unwrap();
            let e = npss(g.view(), late.view()).unwrap();
            println!("CMU 131_01 3 s window: NPSS {lag}-frame lag {e:.4}, zero-velocity {zero:.4}");
            assert!(e > 0.0 && e < zero, "lag {lag}: {e}");
        }
    }
}
