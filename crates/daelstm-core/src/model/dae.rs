//! The Dropout Autoencoder (section 3.1): dense layers that map a corrupted pose back to a clean
//! one. Trained on poses with whole joints dropped and Gaussian noise added, it learns how joints
//! co-vary, and at prediction time filters every pose the LSTM produces.

use burn::nn::{Dropout, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::Distribution;
use burn::tensor::activation::relu;

use super::{LayerDropout, dropout};

/// Hyperparameters of the D-AE.
#[derive(Config, Debug)]
pub struct DaeConfig {
    /// Model features per pose (the normaliser's kept dimensions).
    pub features: usize,
    /// Units of each hidden layer (the paper: 3000).
    #[config(default = 3000)]
    pub hidden: usize,
    /// Hidden layers (the paper: 3).
    #[config(default = 3)]
    pub layers: usize,
    /// Filter as a correction of the input pose: the output layer's result is added to the input
    /// and starts at zero, so the untrained filter passes poses through unchanged. A D-AE that
    /// reconstructs the whole pose instead returns a clean pose with an error of several frames
    /// of motion (`docs/results.md`, "the filter's own error"), which a rollout pays at every
    /// fed-back frame. Not in the paper. An `Option` so that configs saved before it existed
    /// load (as `None`: not residual).
    pub residual: Option<bool>,
}

impl DaeConfig {
    /// A D-AE with fresh weights on `device`.
    pub fn init(&self, device: &Device) -> Dae {
        let mut width = self.features;
        let hidden = (0..self.layers)
            .map(|_| {
                let layer = LinearConfig::new(width, self.hidden).init(device);
                width = self.hidden;
                layer
            })
            .collect();
        let residual = self.residual == Some(true);
        let output = LinearConfig::new(width, self.features);
        Dae {
            hidden,
            output: if residual {
                output
                    .with_initializer(burn::nn::Initializer::Zeros)
                    .init(device)
            } else {
                output.init(device)
            },
            dropout: dropout(0.0),
            residual,
        }
    }
}

/// The D-AE: ReLU hidden layers, then a linear map back to a pose.
#[derive(Module, Debug)]
pub struct Dae {
    hidden: Vec<Linear>,
    output: Linear,
    /// After every hidden layer, in training only.
    dropout: Dropout,
    /// See [`DaeConfig::residual`].
    residual: bool,
}

impl LayerDropout for Dae {
    fn set_layer_dropout(&mut self, rate: f64) {
        self.dropout = dropout(rate);
    }
}

impl Dae {
    /// Filters poses `[batch, features]`.
    pub fn forward(&self, poses: Tensor<2>) -> Tensor<2> {
        let x = self.hidden.iter().fold(poses.clone(), |x, layer| {
            self.dropout.forward(relu(layer.forward(x)))
        });
        let out = self.output.forward(x);
        if self.residual { out + poses } else { out }
    }

    /// Whether the filter outputs a correction of its input ([`DaeConfig::residual`]).
    pub fn residual(&self) -> bool {
        self.residual
    }

    /// Equation 1: squared Euclidean distance between clean and reconstructed poses, summed over
    /// features and averaged over the batch.
    pub fn loss(&self, clean: Tensor<2>, corrupted: Tensor<2>) -> Tensor<1> {
        let diff = self.forward(corrupted) - clean;
        diff.powi_scalar(2).sum_dim(1).mean()
    }
}

/// Read access for the hand-written inference engine ([`crate::predict::engine`]).
impl Dae {
    /// The ReLU hidden layers, in order.
    pub(crate) fn hidden(&self) -> &[Linear] {
        &self.hidden
    }

    /// The linear map back to a pose.
    pub(crate) fn output(&self) -> &Linear {
        &self.output
    }

    /// The rate of the dropout after the hidden layers (0 when it is off).
    pub(crate) fn dropout_rate(&self) -> f64 {
        super::active_rate(&self.dropout)
    }
}

/// The corruption process: zero the joints `mask` drops (see [`super::joint_dropout`]), then add
/// Gaussian noise of standard deviation `sigma` to every feature.
pub fn corrupt(poses: Tensor<2>, mask: Tensor<2>, sigma: f64) -> Tensor<2> {
    let dropped = poses * mask;
    if sigma > 0.0 {
        let noise = dropped.random_like(Distribution::Normal(0.0, sigma));
        dropped + noise
    } else {
        dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Untrained, a residual D-AE passes poses through exactly; a plain one does not.
    #[test]
    fn an_untrained_residual_dae_is_the_identity() {
        let device = Device::flex();
        // burn's generator is global: unlocked draws would change other tests' seeded weights.
        let _rng = crate::model::next_pose::tests::seeded(&device, 5);
        let poses = Tensor::<2>::random([5, 9], Distribution::Default, &device);
        let gap = |residual| -> f32 {
            let dae = DaeConfig::new(9)
                .with_hidden(16)
                .with_residual(Some(residual))
                .init(&device);
            assert_eq!(dae.residual(), residual);
            (dae.forward(poses.clone()) - poses.clone())
                .abs()
                .max()
                .into_scalar()
        };
        assert_eq!(gap(true), 0.0);
        assert!(gap(false) > 1e-3);
    }
}
