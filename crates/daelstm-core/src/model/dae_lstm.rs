//! The Dropout-Autoencoder LSTM (section 3.3): the LSTM-3LR predicts the next pose and the D-AE
//! filters it. During training both see the same windows; at rollout time the filtered pose is
//! what gets fed back, which is what keeps long predictions on the manifold of real poses.

use burn::prelude::*;

use crate::model::LayerDropout;
use crate::model::dae::{Dae, DaeConfig, corrupt};
use crate::model::lstm::{Lstm3, Lstm3Config, Lstm3State, next_pose_loss};

/// Hyperparameters of the joined model: those of its two parts.
#[derive(Config, Debug)]
pub struct DaeLstmConfig {
    /// The predictor.
    pub lstm: Lstm3Config,
    /// The filter.
    pub dae: DaeConfig,
}

impl DaeLstmConfig {
    /// A DAE-LSTM with fresh weights (usually replaced by pre-trained parts, see [`DaeLstm::new`]).
    pub fn init(&self, device: &Device) -> DaeLstm {
        DaeLstm::new(self.lstm.init(device), self.dae.init(device))
    }
}

/// An LSTM-3LR whose every prediction passes through a D-AE.
#[derive(Module, Debug)]
pub struct DaeLstm {
    /// The predictor.
    pub lstm: Lstm3,
    /// The filter.
    pub dae: Dae,
}

impl LayerDropout for DaeLstm {
    fn set_layer_dropout(&mut self, rate: f64) {
        self.lstm.set_layer_dropout(rate);
        self.dae.set_layer_dropout(rate);
    }
}

impl DaeLstm {
    /// Joins pre-trained parts.
    pub fn new(lstm: Lstm3, dae: Dae) -> Self {
        DaeLstm { lstm, dae }
    }

    /// Filtered next-pose predictions for poses `[batch, time, features]`.
    pub fn forward(&self, poses: Tensor<3>, state: Option<Lstm3State>) -> (Tensor<3>, Lstm3State) {
        let (predicted, state) = self.lstm.forward(poses, state);
        let [batch, time, features] = predicted.dims();
        let flat = predicted.reshape([batch * time, features]);
        (
            self.dae.forward(flat).reshape([batch, time, features]),
            state,
        )
    }

    /// One filtered step `[batch, features]`.
    pub fn step(&self, pose: Tensor<2>, state: Option<Lstm3State>) -> (Tensor<2>, Lstm3State) {
        let (predicted, state) = self.lstm.step(pose, state);
        (self.dae.forward(predicted), state)
    }

    /// The fine-tuning loss: eq. 2 on the filtered predictions of the (noisy) inputs, plus eq. 1 on
    /// the window's poses with joints dropped by `mask` (`[batch * time, features]`).
    pub fn loss(&self, clean: Tensor<3>, input_noise: f64, mask: Tensor<2>) -> Tensor<1> {
        let [batch, time, features] = clean.dims();
        let prediction = next_pose_loss(clean.clone(), |x| {
            let noisy = if input_noise > 0.0 {
                x.clone() + x.random_like(burn::tensor::Distribution::Normal(0.0, input_noise))
            } else {
                x
            };
            self.forward(noisy, None).0
        });
        let poses = clean.reshape([batch * time, features]);
        let reconstruction = self.dae.loss(poses.clone(), corrupt(poses, mask, 0.0));
        prediction + reconstruction
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::lstm::tests::seeded;
    use crate::model::lstm::tests::step_through;

    #[test]
    fn filters_every_prediction_and_steps_like_forward() {
        let device = Device::flex();
        let _rng = seeded(&device, 3);
        let config = DaeLstmConfig::new(
            Lstm3Config::new(5).with_hidden(8),
            DaeConfig::new(5).with_hidden(6).with_layers(2),
        );
        let model = config.init(&device);
        let poses = Tensor::<3>::random([2, 4, 5], burn::tensor::Distribution::Default, &device);
        let (out, _) = model.forward(poses.clone(), None);
        assert_eq!(out.dims(), [2, 4, 5]);
        // Equal to the D-AE applied to the LSTM's output...
        let (raw, _) = model.lstm.forward(poses.clone(), None);
        let by_hand = model.dae.forward(raw.reshape([8, 5])).reshape([2, 4, 5]);
        let diff: f32 = (out.clone() - by_hand).abs().max().into_scalar();
        assert!(diff < 1e-6, "{diff}");
        // ...and stepping frame by frame with the carried state gives the same frames.
        let (stepped, _) = step_through(poses.clone(), |x, st| model.step(x, st));
        let diff: f32 = (stepped - out).abs().max().into_scalar();
        assert!(diff < 1e-5, "stepping differs by {diff}");
        let mask = Tensor::<2>::ones([8, 5], &device);
        let loss: f32 = model.loss(poses, 0.0, mask).into_scalar();
        assert!(loss.is_finite() && loss > 0.0);
    }
}
