//! Joint-position error: the paper's cm-per-joint measure for BVH data (Table 3).

use daelstm_core::fk::positions;
use daelstm_core::{Motion, Result, error::Error};
use ndarray::{Array3, s};

/// Height the paper scales every skeleton to before measuring centimetres (section 4.4).
pub const REFERENCE_HEIGHT_M: f64 = 1.7;

/// Height of a pose `[joints, 3]` along y: highest joint minus lowest joint.
fn height(p: ndarray::ArrayView2<f64>) -> f64 {
    let y = p.column(1);
    let max = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = y.iter().copied().fold(f64::INFINITY, f64::min);
    max - min
}

/// Mean distance per joint, in cm, between ground truth and prediction at every frame, after
/// scaling the skeleton so that the ground truth's first frame stands [`REFERENCE_HEIGHT_M`] tall.
pub fn cm_per_joint(gt: &Motion, pred: &Motion) -> Result<Vec<f64>> {
    if gt.skeleton != pred.skeleton || gt.num_frames() != pred.num_frames() {
        return Err(Error::invalid(
            "cm per joint",
            "ground truth and prediction need one skeleton and the same number of frames",
        ));
    }
    let (g, p): (Array3<f64>, Array3<f64>) = (positions(gt), positions(pred));
    let h = height(g.slice(s![0, .., ..]));
    if h <= 0.0 {
        return Err(Error::invalid("cm per joint", "the skeleton has no height"));
    }
    let scale = REFERENCE_HEIGHT_M * 100.0 / h;
    Ok((0..gt.num_frames())
        .map(|t| {
            let d = &g.slice(s![t, .., ..]) - &p.slice(s![t, .., ..]);
            let per_joint = d.outer_iter().map(|v| v.dot(&v).sqrt());
            per_joint.sum::<f64>() / gt.skeleton.len() as f64 * scale
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use daelstm_core::Skeleton;
    use ndarray::Array2;
    use std::sync::Arc;

    #[test]
    fn shifting_the_root_moves_every_joint_by_that_much() {
        let s = Arc::new(Skeleton::h36m());
        let gt = Motion::new(s.clone(), 25.0, Array2::zeros((2, 99))).unwrap();
        let mut shifted = gt.frames.clone();
        shifted.column_mut(0).fill(10.0);
        let pred = Motion::new(s, 25.0, shifted).unwrap();
        let h = height(positions(&gt).slice(s![0, .., ..]));
        let err = cm_per_joint(&gt, &pred).unwrap();
        // Every joint is 10 mm off; scaled to a 1.7 m skeleton that is 10 * 170 / h cm.
        for e in err {
            assert!((e - 10.0 * 170.0 / h).abs() < 1e-9, "{e}");
        }
        assert_eq!(cm_per_joint(&gt, &gt).unwrap(), [0.0, 0.0]);
    }
}
