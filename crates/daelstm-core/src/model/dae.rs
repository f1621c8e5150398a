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
        Dae {
            hidden,
            output: LinearConfig::new(width, self.features).init(device),
            dropout: dropout(0.0),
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
}

impl LayerDropout for Dae {
    fn set_layer_dropout(&mut self, rate: f64) {
        self.dropout = dropout(rate);
    }
}

impl Dae {
    /// Filters poses `[batch, features]`.
    pub fn forward(&self, poses: Tensor<2>) -> Tensor<2> {
        let x = self.hidden.iter().fold(poses, |x, layer| {
            self.dropout.forward(relu(layer.forward(x)))
        });
        self.output.forward(x)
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
