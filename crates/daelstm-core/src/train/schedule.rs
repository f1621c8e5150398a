//! Schedules from the paper: curricula that step through settings in equal shares of the epochs
//! (supplementary 6.1), and a learning rate and dropout rate halved whenever validation loss
//! flattens (section 4.2).

use serde::{Deserialize, Serialize};

/// The setting of epoch `epoch` of `epochs` when `stages` share the epochs equally.
pub fn curriculum(stages: &[f64], epoch: usize, epochs: usize) -> f64 {
    match stages {
        [] => 0.0,
        _ => stages[(epoch * stages.len() / epochs.max(1)).min(stages.len() - 1)],
    }
}

/// The relative validation gain below which an epoch counts as flat (section 4.2's plateaus).
pub const PAPER_MIN_GAIN: f64 = 0.01;

/// Halves the learning rate and the layer-dropout rate when the validation loss has not improved
/// by `min_gain` (relative) for `patience` epochs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plateau {
    /// Current learning rate.
    pub lr: f64,
    /// Current rate of the dropout between layers.
    #[serde(default)]
    pub layer_dropout: f64,
    /// Best validation loss so far (`None` before the first finite one; JSON has no infinity).
    pub best: Option<f64>,
    /// Epochs since `best` improved.
    pub stale: usize,
    /// Epochs without improvement before halving.
    pub patience: usize,
    /// Relative improvement that counts.
    pub min_gain: f64,
}

impl Plateau {
    /// Starts at learning rate `lr` and layer dropout `layer_dropout`.
    pub fn new(lr: f64, layer_dropout: f64, patience: usize) -> Self {
        Plateau {
            lr,
            layer_dropout,
            best: None,
            stale: 0,
            patience,
            min_gain: PAPER_MIN_GAIN,
        }
    }

    /// Counts an epoch as progress only when it improves the best loss by `min_gain` (relative).
    pub fn with_min_gain(self, min_gain: f64) -> Self {
        Plateau { min_gain, ..self }
    }

    /// Records an epoch's validation loss; returns the learning rate for the next epoch.
    pub fn observe(&mut self, valid_loss: f64) -> f64 {
        match self.best {
            // Without a (finite) validation loss there is nothing to judge a plateau by.
            _ if !valid_loss.is_finite() => {}
            Some(best) if valid_loss >= best * (1.0 - self.min_gain) => {
                self.best = Some(best.min(valid_loss));
                self.stale += 1;
                if self.stale >= self.patience {
                    self.lr /= 2.0;
                    self.layer_dropout /= 2.0;
                    self.stale = 0;
                }
            }
            _ => {
                self.best = Some(valid_loss);
                self.stale = 0;
            }
        }
        self.lr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curriculum_gives_each_stage_an_equal_share() {
        let sigma = [0.01, 0.05, 0.1];
        let got: Vec<f64> = (0..9).map(|e| curriculum(&sigma, e, 9)).collect();
        assert_eq!(got, [0.01, 0.01, 0.01, 0.05, 0.05, 0.05, 0.1, 0.1, 0.1]);
        // Fewer epochs than stages: later stages still come, earlier ones are skipped.
        assert_eq!(curriculum(&sigma, 1, 2), 0.05);
        assert_eq!(curriculum(&[], 3, 4), 0.0);
    }

    #[test]
    fn plateau_halves_after_patience_flat_epochs() {
        let mut p = Plateau::new(4e-4, 0.5, 2);
        assert_eq!(p.observe(1.0), 4e-4);
        assert_eq!(p.observe(0.5), 4e-4);
        assert_eq!(p.observe(0.499), 4e-4); // under 1% better: stale 1
        assert_eq!(p.layer_dropout, 0.5);
        assert_eq!(p.observe(0.6), 2e-4); // stale 2: halve, dropout too
        assert_eq!(p.layer_dropout, 0.25);
        assert_eq!(p.observe(0.3), 2e-4);
        assert_eq!(p.observe(f64::NAN), 2e-4);
        assert_eq!(p.best, Some(0.3));
        // With no gain required, any improvement is progress.
        let mut p = Plateau::new(4e-4, 0.5, 1).with_min_gain(0.0);
        p.observe(1.0);
        assert_eq!(p.observe(0.999), 4e-4);
        assert_eq!(p.observe(0.999), 2e-4);
    }
}
