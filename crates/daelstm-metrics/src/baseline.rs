//! Baselines that every model must beat.

use ndarray::{Array2, ArrayView2};

/// The zero-velocity baseline: the last seed frame, repeated `frames` times. Martinez et al. showed
/// it beats most published models at short horizons.
pub fn zero_velocity(seed: ArrayView2<f64>, frames: usize) -> Array2<f64> {
    let last = seed.row(seed.nrows() - 1);
    Array2::from_shape_fn((frames, seed.ncols()), |(_, c)| last[c])
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn repeats_the_last_seed_frame() {
        let seed = array![[1.0, 2.0], [3.0, 4.0]];
        assert_eq!(
            zero_velocity(seed.view(), 3),
            array![[3.0, 4.0], [3.0, 4.0], [3.0, 4.0]]
        );
    }
}
