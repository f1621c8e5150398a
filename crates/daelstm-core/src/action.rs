//! Action input: the seed's action as a one-hot beside every frame, as in Martinez et al.'s
//! multi-action models. A model of every action that is told which one it plays need not guess
//! it from the seed, and need not average the actions' futures.
//!
//! The columns come after the skeleton's channels and any control. Training reads them from
//! each clip's action; a [`crate::predict::predictor::Predictor`] holds the seed's at every step.

use ndarray::{Array2, ArrayView2, s};

use crate::error::{Error, Result};

/// The one-hot of `action` among `classes`.
pub fn one_hot(classes: &[String], action: &str) -> Result<Vec<f64>> {
    let at = classes.iter().position(|c| c == action).ok_or_else(|| {
        Error::invalid(
            "action",
            format!(
                "`{action}` is not one of the model's actions: {}",
                classes.join(", ")
            ),
        )
    })?;
    Ok((0..classes.len())
        .map(|i| f64::from(u8::from(i == at)))
        .collect())
}

/// `frames` with `one_hot` appended to every row.
pub fn append(frames: ArrayView2<f64>, one_hot: &[f64]) -> Array2<f64> {
    let (n, width) = frames.dim();
    let mut out = Array2::zeros((n, width + one_hot.len()));
    out.slice_mut(s![.., ..width]).assign(&frames);
    for mut row in out.rows_mut() {
        row.slice_mut(s![width..])
            .iter_mut()
            .zip(one_hot)
            .for_each(|(o, &v)| *o = v);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn the_one_hot_names_the_action_and_refuses_others() {
        let classes = ["eating", "walking"].map(String::from);
        assert_eq!(one_hot(&classes, "walking").unwrap(), vec![0.0, 1.0]);
        let err = one_hot(&classes, "dancing").unwrap_err().to_string();
        assert!(err.contains("eating, walking"), "{err}");
        let frames = array![[1.0, 2.0], [3.0, 4.0]];
        assert_eq!(
            append(frames.view(), &[0.0, 1.0]),
            array![[1.0, 2.0, 0.0, 1.0], [3.0, 4.0, 0.0, 1.0]]
        );
    }
}
