//! The LSTM-3LR (section 3.2): three stacked LSTM layers and a linear read-out that predict the
//! next pose from the poses so far. The paper uses the deterministic parametrisation (no mixture
//! density output), trained with the Euclidean loss of equation 2; at inference its every
//! prediction is filtered by the D-AE before it is fed back (section 3.3).
//!
//! Its forward pass, step and loss are those of every [`NextPose`] predictor.

use burn::nn::{Dropout, Linear, Lstm};
use burn::prelude::*;

use super::next_pose::{Layers, NextPose, read_out_layer, stacked_lstm};
use super::{LayerDropout, dropout};

/// Hyperparameters of the LSTM-3LR.
#[derive(Config, Debug)]
pub struct Lstm3Config {
    /// Model features per pose (the normaliser's kept dimensions).
    pub features: usize,
    /// Units of each LSTM layer (the paper, after Fragkiadaki et al.: 1000).
    #[config(default = 1000)]
    pub hidden: usize,
    /// Stacked LSTM layers (the paper: 3).
    #[config(default = 3)]
    pub layers: usize,
    /// Predict the change from the input pose instead of the pose itself: Martinez et al.'s
    /// residual connection, with the read-out starting at zero, so that the untrained model
    /// repeats its input (zero velocity) and a short training starts from the baseline instead of
    /// far below it. Not in the paper. An `Option` so that configs saved before it existed load
    /// (as `None`: not residual).
    pub residual: Option<bool>,
}

impl Lstm3Config {
    /// An LSTM-3LR with fresh weights on `device`.
    pub fn init(&self, device: &Device) -> Lstm3 {
        let residual = self.residual == Some(true);
        Lstm3 {
            layers: stacked_lstm(self.features, self.hidden, self.layers, device),
            output: read_out_layer(self.hidden, self.features, residual, device),
            dropout: dropout(0.0),
            residual,
        }
    }
}

/// The LSTM-3LR: stacked LSTM layers, then a linear map from the top layer's hidden state to the
/// next pose. The read-out is linear because poses are regressed, not classified.
#[derive(Module, Debug)]
pub struct Lstm3 {
    layers: Vec<Lstm>,
    output: Linear,
    /// On every layer's output, in training only.
    dropout: Dropout,
    /// See [`Lstm3Config::residual`].
    residual: bool,
}

impl LayerDropout for Lstm3 {
    fn set_layer_dropout(&mut self, rate: f64) {
        self.dropout = dropout(rate);
    }
}

impl NextPose for Lstm3 {
    fn decode(&self, top: Tensor<3>, poses: Tensor<3>) -> Tensor<3> {
        let change = self.output.forward(top);
        if self.residual {
            change + poses
        } else {
            change
        }
    }

    fn layers(&self) -> Layers<'_> {
        Layers {
            encoder: Vec::new(),
            stack: &self.layers,
            decoder: vec![(&self.output, false)],
            adds_pose: self.residual.then_some(0),
            filter_skip: None,
        }
    }

    fn stack_dropout(&self) -> &Dropout {
        &self.dropout
    }
}

impl Lstm3 {
    /// The linear read-out, for the fine-tuning that runs it by hand.
    pub(crate) fn output(&self) -> &Linear {
        &self.output
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::next_pose::tests::*;
    use crate::model::next_pose::{add_noise, next_pose_loss};
    use crate::train::bptt;
    use burn::optim::{AdamConfig, GradientsParams};

    fn small(device: &Device) -> Lstm3 {
        Lstm3Config::new(6)
            .with_hidden(16)
            .with_layers(3)
            .init(device)
    }

    #[test]
    fn steps_like_its_forward() {
        let device = Device::flex();
        let _rng = seeded(&device, 1);
        check_predictor(&small(&device), 3, 16, "LSTM-3LR");
    }

    /// A few Adam steps by the hand-written training step and by burn's graph from the same
    /// weights give the same losses. (Without dropout: [`super::bptt`]'s tests check the gradients
    /// with shared masks. Adam divides each gradient by its own size, so gradient differences at the
    /// 1e-7 level of float rounding move the weights of near-zero gradients by up to `lr / eps`
    /// times as much: the tolerance is looser than the gradients'.)
    #[test]
    fn training_steps_match_the_autodiff_graph() {
        for residual in [false, true] {
            training_steps_match(residual);
        }
    }

    fn training_steps_match(residual: bool) {
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 17);
        let model = Lstm3Config::new(6)
            .with_hidden(24)
            .with_layers(3)
            .with_residual(Some(residual))
            .init(&device);
        let lr = 1e-3;
        let data = sinusoids(4, 20, 6, &device);
        let run = |hand: bool| -> Vec<f32> {
            device.seed(99);
            let mut optim = AdamConfig::new()
                .with_grad_clipping(Some(
                    burn::optim::grad_clipping::GradientClippingConfig::Norm(10.0),
                ))
                .init();
            let mut model = model.clone();
            let mut losses = vec![];
            for _ in 0..6 {
                let (loss, grads) = if hand {
                    bptt::next_pose_step(&model, data.clone(), 0.0)
                } else {
                    let loss =
                        next_pose_loss(data.clone(), |x| model.forward(add_noise(x, 0.0), None).0);
                    let grads = GradientsParams::from_grads(loss.backward(), &model);
                    (loss, grads)
                };
                losses.push(loss.into_scalar());
                model = optim.step(lr, model, grads);
            }
            losses
        };
        let (hand, graph) = (run(true), run(false));
        eprintln!("residual {residual}: hand-written {hand:?}\ngraph        {graph:?}");
        for (a, b) in hand.iter().zip(&graph) {
            // Measured: at most 1.2e-4 apart.
            assert!(((a - b) / b).abs() < 1e-3, "losses {hand:?} vs {graph:?}");
        }
        assert!(hand[5] < hand[0], "training lowers the loss: {hand:?}");
    }

    #[test]
    fn a_residual_model_starts_at_zero_velocity() {
        let device = Device::flex();
        let _rng = seeded(&device, 11);
        residual_starts_at_zero_velocity(|residual| {
            Lstm3Config::new(6)
                .with_hidden(32)
                .with_residual(Some(residual))
                .init(&device)
        });
    }

    #[test]
    fn learns_sinusoids_better_than_zero_velocity() {
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 11);
        // Measured: initial 2.111, trained 0.00022 (0.01%), zero-velocity 0.0885. The margin to
        // the zero-velocity loss is wide: the next frame is a fixed linear function of this one.
        let model = Lstm3Config::new(6).with_hidden(32).init(&device);
        learns_sinusoids(model, &device, "LSTM-3LR");
    }
}
