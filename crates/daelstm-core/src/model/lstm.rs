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

/// Helpers shared by this module's tests and [`super::erd`]'s.
#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::next_pose::{StackState, add_noise, next_pose_loss};
    use crate::train::bptt;
    use burn::module::Module;
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::tensor::{Distribution, TensorData};
    use std::time::Instant;

    /// burn's random generator is global to the backend, so tests that seed it and then draw from
    /// it hold this lock: parallel tests would otherwise draw from one another's sequence.
    pub(crate) fn seeded(device: &Device, seed: u64) -> std::sync::MutexGuard<'static, ()> {
        static RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let guard = RNG.lock().unwrap_or_else(|e| e.into_inner());
        device.seed(seed);
        guard
    }

    /// Sinusoids of different phases and frequencies, one start phase per sequence:
    /// `[batch, time, features]`, values in about `[0.1, 0.9]` like min-max normalised poses.
    pub(crate) fn sinusoids(
        batch: usize,
        time: usize,
        features: usize,
        device: &Device,
    ) -> Tensor<3> {
        let mut values = Vec::with_capacity(batch * time * features);
        for b in 0..batch {
            let start = b as f32 * 0.7;
            for t in 0..time {
                for k in 0..features {
                    // A period of 12-20 frames: the zero-velocity predictor, which is right for
                    // slow motion, is far from perfect here.
                    let omega = std::f32::consts::TAU / (12.0 + 2.0 * (k % 5) as f32);
                    let phase = k as f32 * 0.9;
                    values.push(0.5 + 0.4 * (omega * t as f32 + phase + start).sin());
                }
            }
        }
        Tensor::from_data(TensorData::new(values, [batch, time, features]), device)
    }

    /// Equation 2 for the zero-velocity predictor (frame `t + 1` = frame `t`).
    pub(crate) fn zero_velocity_loss(poses: Tensor<3>) -> f32 {
        next_pose_loss(poses, |seen| seen).into_scalar()
    }

    /// Checks a next-pose predictor with `layers` recurrent layers of `hidden` units on poses of
    /// 6 features: output, state, step and loss shapes.
    pub(crate) fn check_shapes(
        layers: usize,
        hidden: usize,
        forward: impl Fn(Tensor<3>) -> (Tensor<3>, StackState),
        step: impl Fn(Tensor<2>, StackState) -> (Tensor<2>, StackState),
        loss: impl Fn(Tensor<3>) -> Tensor<1>,
    ) {
        let device = Device::flex();
        let poses = Tensor::random([4, 7, 6], Distribution::Default, &device);
        let (out, state) = forward(poses.clone());
        assert_eq!(out.dims(), [4, 7, 6]);
        assert_eq!(state.0.len(), layers);
        for layer in &state.0 {
            assert_eq!(layer.cell.dims(), [4, hidden]);
            assert_eq!(layer.hidden.dims(), [4, hidden]);
        }
        let (next, state) = step(poses.slice(s![.., 0, ..]).squeeze_dim(1), state);
        assert_eq!(next.dims(), [4, 6]);
        assert_eq!(state.0.len(), layers);
        assert_eq!(loss(Tensor::zeros([4, 7, 6], &device)).dims(), [1]);
    }

    /// `step` over every frame of `poses` `[batch, time, features]`, carrying the state from one
    /// frame to the next: the stepped outputs, stacked over time, and the final state.
    pub(crate) fn step_through(
        poses: Tensor<3>,
        step: impl Fn(Tensor<2>, Option<StackState>) -> (Tensor<2>, StackState),
    ) -> (Tensor<3>, StackState) {
        let [_, time, _] = poses.dims();
        let mut state = None;
        let mut outputs = Vec::with_capacity(time);
        for t in 0..time {
            let (next, s) = step(poses.clone().slice(s![.., t, ..]).squeeze_dim(1), state);
            outputs.push(next);
            state = Some(s);
        }
        (
            Tensor::stack::<3>(outputs, 1),
            state.expect("at least one frame"),
        )
    }

    /// Largest absolute difference between two tensors of the same shape.
    pub(crate) fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        (a - b).abs().max().into_scalar()
    }

    /// `steps` full-batch Adam steps at learning rate `lr` on `data`. Returns the trained model and
    /// the loss before the first and after the last step.
    pub(crate) fn train<M: Module>(
        mut model: M,
        loss: impl Fn(&M, Tensor<3>) -> Tensor<1>,
        data: Tensor<3>,
        steps: usize,
        lr: f64,
    ) -> (M, f32, f32) {
        let mut optim = AdamConfig::new().init();
        let started = Instant::now();
        let initial: f32 = loss(&model, data.clone()).into_scalar();
        for _ in 0..steps {
            let l = loss(&model, data.clone());
            let grads = GradientsParams::from_grads(l.backward(), &model);
            model = optim.step(lr, model, grads);
        }
        let last: f32 = loss(&model, data).into_scalar();
        eprintln!("{steps} Adam steps in {:.1?}", started.elapsed());
        (model, initial, last)
    }

    fn small(device: &Device) -> Lstm3 {
        Lstm3Config::new(6)
            .with_hidden(16)
            .with_layers(3)
            .init(device)
    }

    #[test]
    fn shapes() {
        let device = Device::flex();
        let _rng = seeded(&device, 1);
        let model = small(&device);
        check_shapes(
            3,
            16,
            |x| model.forward(x, None),
            |x, st| model.step(x, Some(st)),
            |x| model.next_pose_loss(x),
        );
    }

    #[test]
    fn stepping_matches_forward() {
        let device = Device::flex();
        let _rng = seeded(&device, 3);
        let model = small(&device);
        let poses = Tensor::random([3, 12, 6], Distribution::Default, &device);
        let (whole, whole_state) = model.forward(poses.clone(), None);
        let (stepped, state) = step_through(poses, |x, st| model.step(x, st));
        let diff = max_abs_diff(whole, stepped);
        let state_diff = (0..3)
            .map(|l| {
                let (a, b) = (&whole_state.0[l], &state.0[l]);
                max_abs_diff(a.cell.clone(), b.cell.clone())
                    .max(max_abs_diff(a.hidden.clone(), b.hidden.clone()))
            })
            .fold(0.0f32, f32::max);
        eprintln!("LSTM-3LR step vs forward: outputs {diff:e}, final state {state_diff:e}");
        assert!(diff < 1e-5, "outputs differ by {diff}");
        assert!(state_diff < 1e-5, "states differ by {state_diff}");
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

    /// Untrained, the residual model repeats its input (zero velocity); the plain one does not.
    #[test]
    fn a_residual_model_starts_near_zero_velocity() {
        let device = Device::flex();
        let _rng = seeded(&device, 11);
        let data = sinusoids(8, 30, 6, &device);
        let zero_velocity = zero_velocity_loss(data.clone());
        let loss = |residual: bool| -> f32 {
            let model = Lstm3Config::new(6)
                .with_hidden(32)
                .with_residual(Some(residual))
                .init(&device);
            model.next_pose_loss(data.clone()).into_scalar()
        };
        let (plain, residual) = (loss(false), loss(true));
        eprintln!(
            "untrained: plain {plain:.4}, residual {residual:.4}, zero-velocity {zero_velocity:.4}"
        );
        assert!((residual - zero_velocity).abs() < 1e-6 * zero_velocity.max(1.0));
        assert!(plain > 2.0 * zero_velocity, "{plain} vs {zero_velocity}");
    }

    #[test]
    fn learns_sinusoids_better_than_zero_velocity() {
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 11);
        let model = Lstm3Config::new(6)
            .with_hidden(32)
            .with_layers(3)
            .init(&device);
        let data = sinusoids(8, 30, 6, &device);
        let zero_velocity = zero_velocity_loss(data.clone());
        let (_, initial, last) = train(model, |m, x| m.next_pose_loss(x), data, 300, 1e-2);
        eprintln!(
            "LSTM-3LR loss: initial {initial:.4}, after training {last:.5} ({:.2}% of initial), \
             zero-velocity {zero_velocity:.5}",
            100.0 * last / initial
        );
        // Measured: initial 2.111, trained 0.00022 (0.01%), zero-velocity 0.0885. The margin to the
        // zero-velocity loss is wide: the next frame is a fixed linear function of the current one.
        assert!(last < 0.2 * initial, "loss {last} vs initial {initial}");
        assert!(
            last < 0.25 * zero_velocity,
            "loss {last} vs zero-velocity {zero_velocity}"
        );
    }
}
