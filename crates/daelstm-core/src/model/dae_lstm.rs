//! The Dropout-Autoencoder LSTM (section 3.3): the LSTM-3LR predicts the next pose and the D-AE
//! filters it. During training both see the same windows; at rollout time the filtered pose is
//! what gets fed back, which is what keeps long predictions on the manifold of real poses.

use burn::optim::GradientsParams;
use burn::prelude::*;

use crate::model::dae::{Dae, DaeConfig, corrupt};
use crate::model::lstm::{
    Lstm3, Lstm3Config, Lstm3State, add_noise, next_pose_loss, split_next_pose, squared_error,
};
use crate::model::{LayerDropout, bptt};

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

    /// Filtered next-pose predictions for `seen` `[batch, time, features]` as a rollout makes
    /// them: the first `time - fed_back` frames are the seed, and each of the last `fed_back`
    /// inputs is the model's own previous prediction instead of the frame in `seen` (which is
    /// never read). With `fed_back = 0` this is [`Self::forward`] from a zero state.
    pub fn forward_fed_back(&self, seen: Tensor<3>, fed_back: usize) -> Tensor<3> {
        let [_, time, _] = seen.dims();
        assert!(
            fed_back < time,
            "{fed_back} fed-back frames leave no seed in {time}"
        );
        let seed = time - fed_back;
        let (seeded, mut state) = self.forward(seen.slice(s![.., 0..seed, ..]), None);
        let mut pose: Tensor<2> = seeded.clone().slice(s![.., seed - 1, ..]).squeeze_dim(1);
        let mut frames = vec![seeded];
        for _ in 0..fed_back {
            let (next, next_state) = self.step(pose, Some(state));
            frames.push(next.clone().unsqueeze_dim(1));
            (pose, state) = (next, next_state);
        }
        Tensor::cat(frames, 1)
    }

    /// The fine-tuning loss: eq. 2 on the filtered predictions of the (noisy) inputs, the last
    /// `fed_back` of them made from the model's own predictions ([`Self::forward_fed_back`]),
    /// plus eq. 1 on the window's poses with joints dropped by `mask` (`[batch * time, features]`).
    pub fn loss(
        &self,
        clean: Tensor<3>,
        input_noise: f64,
        fed_back: usize,
        mask: Tensor<2>,
    ) -> Tensor<1> {
        let prediction = next_pose_loss(clean.clone(), |x| {
            self.forward_fed_back(add_noise(x, input_noise), fed_back)
        });
        prediction + self.reconstruction_loss(clean, mask)
    }

    /// Eq. 1 on the window's poses with joints dropped by `mask`.
    pub(crate) fn reconstruction_loss(&self, clean: Tensor<3>, mask: Tensor<2>) -> Tensor<1> {
        let [batch, time, features] = clean.dims();
        let poses = clean.reshape([batch * time, features]);
        self.dae.loss(poses.clone(), corrupt(poses, mask, 0.0))
    }

    /// Whether [`Self::loss_and_grads`] covers fine-tuning windows of `time` frames (inputs and
    /// target) with `fed_back` of them fed back: always without fed-back frames; with them when
    /// no dropout between layers is on (fine-tuning turns it off) and at least two seed frames
    /// are left.
    pub fn hand_written_backward(&self, time: usize, fed_back: usize) -> bool {
        fed_back == 0
            || (self.lstm.dropout_rate() == 0.0
                && self.dae.dropout_rate() == 0.0
                && time >= fed_back + 3)
    }

    /// [`Self::loss`] and the gradient of every parameter: the LSTM stack back-propagated by hand
    /// ([`bptt`]), and with `fed_back` frames the read-out and the D-AE of the rollout too
    /// ([`bptt::train_step_fed_back`]); the rest and both losses by burn's graph. Equal (within
    /// rounding) to burn's `backward` on [`Self::loss`], several times faster on the CPU. See
    /// [`Self::hand_written_backward`] for what it covers.
    pub fn loss_and_grads(
        &self,
        clean: Tensor<3>,
        input_noise: f64,
        fed_back: usize,
        mask: Tensor<2>,
    ) -> (Tensor<1>, GradientsParams) {
        let (seen, target) = split_next_pose(clean.clone());
        let seen = add_noise(seen, input_noise);
        let layers = self.lstm.layers();
        let filter = |predicted: Tensor<3>| {
            let [batch, time, features] = predicted.dims();
            let flat = predicted.reshape([batch * time, features]);
            self.dae.forward(flat).reshape([batch, time, features])
        };
        if fed_back > 0 {
            let [_, time, _] = seen.dims();
            let fed = seen.clone().slice(s![.., 0..time - fed_back - 1, ..]);
            let parts = bptt::Rollout {
                layers,
                read_out: self.lstm.output(),
                residual: self.lstm.residual(),
                filter_hidden: self.dae.hidden(),
                filter_output: self.dae.output(),
                residual_filter: self.dae.residual(),
            };
            return bptt::train_step_fed_back(self, &parts, seen, fed_back, |top, rolled| {
                let seeded = filter(self.lstm.read_out(top, fed));
                squared_error(Tensor::cat(vec![seeded, rolled], 1), target)
                    + self.reconstruction_loss(clean, mask)
            });
        }
        let fed = seen.clone();
        bptt::train_step(self, layers, self.lstm.dropout_rate(), seen, |top| {
            let filtered = filter(self.lstm.read_out(top, fed));
            squared_error(filtered, target) + self.reconstruction_loss(clean, mask)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::bptt::tests::{assert_same_gradients, linears};
    use crate::model::bptt::{StackTape, dropout_masks, train_step_with};
    use burn::tensor::Distribution;

    /// The hand-written stack inside the fine-tuning loss (eq. 2 through the D-AE plus eq. 1)
    /// gives burn's autodiff gradients for every parameter, LSTM, read-out and D-AE, with the same
    /// dropout masks between the LSTM layers.
    #[test]
    fn finetuning_gradients_equal_burns_autodiff_graph() {
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 8);
        let (features, hidden) = (6, 10);
        let config = DaeLstmConfig::new(
            Lstm3Config::new(features).with_hidden(hidden),
            DaeConfig::new(features).with_hidden(14).with_layers(2),
        );
        let mut model = config.init(&device);
        model.lstm.set_layer_dropout(0.5);
        let clean = Tensor::<3>::random([4, 8, features], Distribution::Default, &device);
        let mask = Tensor::<2>::random([32, features], Distribution::Bernoulli(0.8), &device);
        let (seen, target) = split_next_pose(clean.clone());
        let masks = dropout_masks(0.5, 3, [4, 7, hidden], &device.clone().inner()).unwrap();
        let head = |top: Tensor<3>| {
            let predicted = model.lstm.output().forward(top);
            let filtered = model.dae.forward(predicted.reshape([28, features]));
            squared_error(filtered.reshape([4, 7, features]), target.clone())
                + model.reconstruction_loss(clean.clone(), mask.clone())
        };
        let mut x = seen.clone();
        for (layer, m) in model.lstm.layers().iter().zip(&masks) {
            x = layer.forward(x, None).0 * m.clone().autodiff();
        }
        let reference = head(x);
        let reference_value: f32 = reference.clone().into_scalar();
        let reference = GradientsParams::from_grads(reference.backward(), &model);
        let tape = StackTape::forward(model.lstm.layers(), seen.inner(), Some(&masks));
        let (loss, ours) = train_step_with(&model, model.lstm.layers(), tape, &device, head);
        let worst = assert_same_step(&model, (loss, ours), reference_value, &reference);
        eprintln!("DAE-LSTM fine-tuning: worst relative gradient difference {worst:e}");
    }

    /// Checks a hand-written step's loss and gradients against burn's graph for every `Linear`
    /// of `model`; returns the worst relative gradient difference.
    fn assert_same_step(
        model: &DaeLstm,
        (loss, ours): (Tensor<1>, GradientsParams),
        reference_value: f32,
        reference: &GradientsParams,
    ) -> f32 {
        let value: f32 = loss.into_scalar();
        assert!(
            ((value - reference_value) / reference_value).abs() < 1e-5,
            "loss {value} vs {reference_value}"
        );
        let mut extra = vec![("read-out", model.lstm.output())];
        extra.extend(model.dae.hidden().iter().map(|l| ("D-AE hidden", l)));
        extra.push(("D-AE output", model.dae.output()));
        assert_same_gradients(
            &linears(model.lstm.layers(), &extra),
            &ours,
            reference,
            1e-4,
        )
    }

    /// Through fed-back frames too: the hand-written rollout (every layer frame by frame, the
    /// read-out and the D-AE, with the gradient of each fed-back pose passed to the frame before)
    /// gives burn's autodiff gradients of [`DaeLstm::loss`], for residual and plain parts.
    #[test]
    fn fed_back_gradients_equal_burns_autodiff_graph() {
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 12);
        let (batch, time, features) = (3, 10, 6);
        for (residual, fed_back) in [(true, 4), (false, 6), (true, 1)] {
            let config = DaeLstmConfig::new(
                Lstm3Config::new(features)
                    .with_hidden(9)
                    .with_residual(Some(residual)),
                DaeConfig::new(features)
                    .with_hidden(11)
                    .with_layers(2)
                    .with_residual(Some(residual)),
            );
            let model = config.init(&device);
            assert!(model.hand_written_backward(time, fed_back));
            // Inputs in [-1.5, 1.5]: gates saturate and ReLUs switch off in places.
            let clean = Tensor::<3>::random(
                [batch, time, features],
                Distribution::Uniform(-1.5, 1.5),
                &device,
            );
            let mask = Tensor::<2>::random(
                [batch * time, features],
                Distribution::Bernoulli(0.8),
                &device,
            );
            let reference = model.loss(clean.clone(), 0.0, fed_back, mask.clone());
            let reference_value: f32 = reference.clone().into_scalar();
            let reference = GradientsParams::from_grads(reference.backward(), &model);
            let step = model.loss_and_grads(clean, 0.0, fed_back, mask);
            let worst = assert_same_step(&model, step, reference_value, &reference);
            eprintln!(
                "residual {residual}, {fed_back} fed back: worst relative gradient difference {worst:e}"
            );
        }
    }

    /// Fed-back predictions are the rollout the inference engine makes from the seed: an
    /// independent implementation, which never sees the frames the fed-back ones replace.
    #[test]
    fn fed_back_predictions_are_the_engines_rollout() {
        use crate::predict::{SequenceModel, engine::Engine};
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
            .forward_fed_back(seen.clone(), fed_back)
            .into_data()
            .try_into_vec()
            .unwrap();
        let seen: Vec<f32> = seen.into_data().try_into_vec().unwrap();
        let engine = Engine::from_model(&SequenceModel::DaeLstm(model));
        let mut state = engine.state(batch);
        let (mut input, mut output) = (vec![0.0; batch * features], vec![0.0; batch * features]);
        for t in 0..time {
            for b in 0..batch {
                let row = b * features..(b + 1) * features;
                if t < time - fed_back {
                    let at = (b * time + t) * features;
                    input[row].copy_from_slice(&seen[at..at + features]);
                } else {
                    input[row.clone()].copy_from_slice(&output[row]);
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
        let loss: f32 = model.loss(poses, 0.0, 0, mask).into_scalar();
        assert!(loss.is_finite() && loss > 0.0);
    }
}
