//! The Encoder-Recurrent-Decoder of Fragkiadaki et al. (2015), a baseline of the paper's tables,
//! as configured in the S-RNN code of Jain et al. for Human3.6M: a pose encoder (FC 500 ReLU, FC
//! 500 linear), two stacked LSTM layers of 1000 units, and a pose decoder (FC 500 ReLU, FC 100
//! ReLU, linear output). Unlike the LSTM-3LR it lets the recurrent layers work on a learnt pose
//! embedding instead of the raw features.
//!
//! Its forward pass, step and loss are those of every [`NextPose`] predictor.

use super::next_pose::{Layers, NextPose, read_out_layer, stacked_lstm};
use super::{LayerDropout, dropout};
use burn::nn::{Dropout, Linear, LinearConfig, Lstm};
use burn::prelude::*;
use burn::tensor::activation::relu;

/// Hyperparameters of the ERD.
#[derive(Config, Debug)]
pub struct ErdConfig {
    /// Model features per pose (the normaliser's kept dimensions).
    pub features: usize,
    /// Units of both encoder layers (S-RNN code: 500).
    #[config(default = 500)]
    pub encoder: usize,
    /// Units of each LSTM layer (S-RNN code: 1000).
    #[config(default = 1000)]
    pub lstm_hidden: usize,
    /// Stacked LSTM layers (S-RNN code: 2).
    #[config(default = 2)]
    pub lstm_layers: usize,
    /// Units of the decoder's ReLU layers, in order (S-RNN code: 500 then 100).
    #[config(default = "vec![500, 100]")]
    pub decoder: Vec<usize>,
    /// Predict the change from the input pose, as [`super::lstm::Lstm3Config::residual`] does
    /// (Martinez et al.; not in Fragkiadaki et al.'s ERD): the output layer starts at zero, so the
    /// untrained ERD is zero velocity instead of having to learn the pose through its encoder
    /// first. `None` (configs saved before it existed): not residual.
    pub residual: Option<bool>,
}

impl ErdConfig {
    /// An ERD with fresh weights on `device`.
    pub fn init(&self, device: &Device) -> Erd {
        let residual = self.residual == Some(true);
        let mut width = self.lstm_hidden;
        let decoder = self
            .decoder
            .iter()
            .map(|&units| {
                let layer = LinearConfig::new(width, units).init(device);
                width = units;
                layer
            })
            .collect();
        Erd {
            encoder_hidden: LinearConfig::new(self.features, self.encoder).init(device),
            encoder_output: LinearConfig::new(self.encoder, self.encoder).init(device),
            lstm: stacked_lstm(self.encoder, self.lstm_hidden, self.lstm_layers, device),
            decoder,
            output: read_out_layer(width, self.features, residual, device),
            dropout: dropout(0.0),
            residual,
        }
    }
}

/// The ERD: encoder, stacked LSTM, decoder.
#[derive(Module, Debug)]
pub struct Erd {
    /// First encoder layer (ReLU).
    encoder_hidden: Linear,
    /// Second encoder layer, linear: the pose embedding the LSTM reads.
    encoder_output: Linear,
    lstm: Vec<Lstm>,
    /// Decoder layers (ReLU).
    decoder: Vec<Linear>,
    /// Linear map to the next pose.
    output: Linear,
    /// On the embedding and every LSTM layer's output, in training only.
    dropout: Dropout,
    /// See [`ErdConfig::residual`].
    residual: bool,
}

impl LayerDropout for Erd {
    fn set_layer_dropout(&mut self, rate: f64) {
        self.dropout = dropout(rate);
    }
}

impl NextPose for Erd {
    fn encode(&self, poses: Tensor<3>) -> Tensor<3> {
        let embedded = self
            .encoder_output
            .forward(relu(self.encoder_hidden.forward(poses)));
        self.dropout.forward(embedded)
    }

    fn decode(&self, top: Tensor<3>, poses: Tensor<3>) -> Tensor<3> {
        let decoded = self
            .decoder
            .iter()
            .fold(top, |x, layer| relu(layer.forward(x)));
        let output = self.output.forward(decoded);
        if self.residual {
            output + poses
        } else {
            output
        }
    }

    fn layers(&self) -> Layers<'_> {
        let mut decoder: Vec<(&Linear, bool)> = self.decoder.iter().map(|l| (l, true)).collect();
        decoder.push((&self.output, false));
        Layers {
            encoder: vec![(&self.encoder_hidden, true), (&self.encoder_output, false)],
            stack: &self.lstm,
            adds_pose: self.residual.then_some(decoder.len() - 1),
            decoder,
            filter_skip: None,
        }
    }

    fn stack_dropout(&self) -> &Dropout {
        &self.dropout
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::next_pose::tests::*;
    use crate::train::bptt;
    use burn::optim::GradientsParams;
    use burn::tensor::Distribution;

    fn small_config(residual: bool) -> ErdConfig {
        ErdConfig::new(6)
            .with_encoder(24)
            .with_lstm_hidden(32)
            .with_lstm_layers(2)
            .with_decoder(vec![24, 12])
            .with_residual(Some(residual))
    }

    fn small(device: &Device) -> Erd {
        small_config(false).init(device)
    }

    /// A residual ERD with random weights everywhere (its output layer, which starts at zero,
    /// taken from a plain one), so that every gradient is exercised.
    pub(crate) fn random_residual(config: ErdConfig, device: &Device) -> Erd {
        let plain = config.clone().with_residual(Some(false)).init(device);
        let model = config.with_residual(Some(true)).init(device);
        let model = model.load_record(plain.into_record());
        assert!(model.residual());
        model
    }

    #[test]
    fn steps_like_its_forward() {
        let device = Device::flex();
        let _rng = seeded(&device, 1);
        check_predictor(&small(&device), 2, 32, "ERD");
    }

    #[test]
    fn default_sizes_are_the_s_rnn_codes() {
        let config = ErdConfig::new(54);
        assert_eq!(config.encoder, 500);
        assert_eq!(config.lstm_hidden, 1000);
        assert_eq!(config.lstm_layers, 2);
        assert_eq!(config.decoder, vec![500, 100]);
    }

    #[test]
    fn hand_gradients_equal_burns_graph() {
        for residual in [false, true] {
            hand_gradients_equal_graph(residual);
        }
    }

    fn hand_gradients_equal_graph(residual: bool) {
        use crate::train::bptt::tests::{assert_same_gradients, linears};
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 17);
        let mut model = if residual {
            random_residual(small_config(true), &device)
        } else {
            small(&device)
        };
        // Dropout off: the graph and the hand-written stack would draw different masks (the
        // stack's own masks are tested in `bptt`).
        model.set_layer_dropout(0.0);
        let poses = Tensor::<3>::random([3, 11, 6], Distribution::Uniform(-1.5, 1.5), &device);
        let reference = model.next_pose_loss(poses.clone());
        let reference_value: f32 = reference.clone().into_scalar();
        let reference = GradientsParams::from_grads(reference.backward(), &model);
        let (loss, ours) = bptt::next_pose_step(&model, poses, 0.0);
        let value: f32 = loss.into_scalar();
        assert!(
            ((value - reference_value) / reference_value).abs() < 1e-5,
            "loss {value} vs {reference_value}"
        );
        let mut extra = vec![
            ("encoder hidden", &model.encoder_hidden),
            ("encoder output", &model.encoder_output),
            ("output", &model.output),
        ];
        extra.extend(model.decoder.iter().map(|l| ("decoder", l)));
        let worst = assert_same_gradients(&linears(&model.lstm, &extra), &ours, &reference, 1e-4);
        eprintln!("ERD (residual {residual}): worst relative gradient difference {worst:e}");
    }

    /// Untrained, the residual ERD repeats its input (zero velocity) whatever its encoder does.
    #[test]
    fn a_residual_erd_starts_at_zero_velocity() {
        let device = Device::flex();
        let _rng = seeded(&device, 11);
        residual_starts_at_zero_velocity(|residual| small_config(residual).init(&device));
    }

    #[test]
    fn learns_sinusoids_better_than_zero_velocity() {
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 13);
        // Measured: initial 1.800, trained 0.00135 (0.08%), zero-velocity 0.0885.
        learns_sinusoids(small(&device), &device, "ERD");
    }
}
