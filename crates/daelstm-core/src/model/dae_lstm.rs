//! The Dropout-Autoencoder LSTM (section 3.3): the LSTM-3LR predicts the next pose and the D-AE
//! filters it. During training both see the same windows; at rollout time the filtered pose is
//! what gets fed back, which is what keeps long predictions on the manifold of real poses.

use burn::nn::Dropout;
use burn::prelude::*;

use crate::model::LayerDropout;
use crate::model::dae::{Dae, DaeConfig};
use crate::model::lstm::{Lstm3, Lstm3Config};
use crate::model::next_pose::{Layers, NextPose};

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

/// The LSTM-3LR's forward pass with every prediction filtered.
impl NextPose for DaeLstm {
    fn encode(&self, poses: Tensor<3>) -> Tensor<3> {
        self.lstm.encode(poses)
    }

    fn decode(&self, top: Tensor<3>, poses: Tensor<3>) -> Tensor<3> {
        let predicted = self.lstm.decode(top, poses);
        let [batch, time, features] = predicted.dims();
        let flat = predicted.reshape([batch * time, features]);
        self.dae.forward(flat).reshape([batch, time, features])
    }

    fn layers(&self) -> Layers<'_> {
        let mut layers = self.lstm.layers();
        // The D-AE reads the read-out's output.
        let filter_input = layers.decoder.len();
        layers
            .decoder
            .extend(self.dae.hidden().iter().map(|l| (l, true)));
        layers.decoder.push((self.dae.output(), false));
        layers.filter_skip = self.dae.residual().then_some(filter_input);
        layers
    }

    fn stack_dropout(&self) -> &Dropout {
        self.lstm.stack_dropout()
    }
}

impl DaeLstm {
    /// Joins pre-trained parts.
    pub fn new(lstm: Lstm3, dae: Dae) -> Self {
        DaeLstm { lstm, dae }
    }

    /// Filtered next-pose predictions for `seen` `[batch, time, features]` as a rollout makes
    /// them: the first `time - fed_back` frames are the seed, and each of the last `fed_back`
    /// inputs is the model's own previous prediction instead of the frame in `seen`. Only the
    /// features `given` (a steerable model's controls) are read from `seen` there. With
    /// `fed_back = 0` this is [`Self::forward`] from a zero state.
    pub fn forward_fed_back(&self, seen: Tensor<3>, fed_back: usize, given: &[usize]) -> Tensor<3> {
        let [batch, time, features] = seen.dims();
        assert!(
            fed_back < time,
            "{fed_back} fed-back frames in {time} leave no seed"
        );
        let seed = time - fed_back;
        let (seeded, mut state) = self.forward(seen.clone().slice(s![.., 0..seed, ..]), None);
        let mut pose: Tensor<2> = seeded.clone().slice(s![.., seed - 1, ..]).squeeze_dim(1);
        let mut mask = vec![0.0f32; features];
        given.iter().for_each(|&k| mask[k] = 1.0);
        let mask = Tensor::<1>::from_floats(mask.as_slice(), &seen.device()).unsqueeze::<2>();
        let predicted = mask.clone().neg().add_scalar(1.0);
        let mut frames = vec![seeded];
        for k in 0..fed_back {
            if !given.is_empty() {
                let data: Tensor<2> = seen
                    .clone()
                    .slice(s![.., seed + k, ..])
                    .reshape([batch, features]);
                pose = pose * predicted.clone() + data * mask.clone();
            }
            let (next, next_state) = self.step(pose, Some(state));
            frames.push(next.clone().unsqueeze_dim(1));
            (pose, state) = (next, next_state);
        }
        Tensor::cat(frames, 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn fed_back_predictions_are_the_engines_rollout() {
        use crate::predict::engine::Engine;
        let device = Device::flex();
        let _rng = seeded(&device, 5);
        let config = DaeLstmConfig::new(
            Lstm3Config::new(5).with_hidden(8),
            DaeConfig::new(5).with_hidden(6).with_layers(2),
        );
        let model = config.init(&device);
        let (batch, time, fed_back, features) = (2, 9, 4, 5);
        let seen = Tensor::<3>::random([batch, time, features], Distribution::Default, &device);
        let ours: Vec<f32> = model
            .forward_fed_back(seen.clone(), fed_back, &[2])
            .into_data()
            .try_into_vec()
            .unwrap();
        let seen: Vec<f32> = seen.into_data().try_into_vec().unwrap();
        let engine = Engine::from_model(&model);
        let mut state = engine.state(batch);
        let (mut input, mut output) = (vec![0.0; batch * features], vec![0.0; batch * features]);
        for t in 0..time {
            for b in 0..batch {
                let row = b * features..(b + 1) * features;
                if t < time - fed_back {
                    let at = (b * time + t) * features;
                    input[row].copy_from_slice(&seen[at..at + features]);
                } else {
                    input[row.clone()].copy_from_slice(&output[row.clone()]);
                    input[row.start + 2] = seen[(b * time + t) * features + 2];
                }
            }
            engine.step(&mut state, &input, &mut output);
            for b in 0..batch {
                let at = (b * time + t) * features;
                for f in 0..features {
                    let diff = (ours[at + f] - output[b * features + f]).abs();
                    assert!(diff < 1e-5, "frame {t}, sequence {b}: {diff}");
                }
            }
        }
    }

    use crate::model::next_pose::tests::seeded;
    use crate::model::next_pose::tests::step_through;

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
    }
}
