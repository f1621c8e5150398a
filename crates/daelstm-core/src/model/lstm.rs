//! The LSTM-3LR (section 3.2): three stacked LSTM layers and a linear read-out that predict the
//! next pose from the poses so far. The paper uses the deterministic parametrisation (no mixture
//! density output), trained with the Euclidean loss of equation 2; at inference its every
//! prediction is filtered by the D-AE before it is fed back (section 3.3).
//!
//! The stacked-LSTM plumbing ([`StackState`], [`stacked_lstm`], [`forward_stack`]) and the loss
//! ([`next_pose_loss`]) are shared with the ERD baseline in [`super::erd`], which puts the same
//! kind of stack between its encoder and decoder.

use burn::nn::{Dropout, Linear, LinearConfig, Lstm, LstmConfig, LstmState};
use burn::prelude::*;

use super::{LayerDropout, bptt, dropout};
use burn::optim::GradientsParams;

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

/// The linear map from `inputs` units to a pose of `features`. A residual model's starts at zero,
/// so that the untrained model is zero velocity exactly.
pub(crate) fn read_out_layer(
    inputs: usize,
    features: usize,
    residual: bool,
    device: &Device,
) -> Linear {
    let config = LinearConfig::new(inputs, features);
    if residual {
        config
            .with_initializer(burn::nn::Initializer::Zeros)
            .init(device)
    } else {
        config.init(device)
    }
}

/// The recurrent state of a stack of LSTM layers: one (cell, hidden) pair per layer, bottom layer
/// first, each tensor `[batch, hidden]`. Carry it from one call to the next to continue a sequence.
#[derive(Clone, Debug)]
pub struct StackState(pub Vec<LstmState<2>>);

/// The LSTM-3LR's recurrent state: that of its three layers.
pub type Lstm3State = StackState;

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

impl Lstm3 {
    /// Runs poses `[batch, time, features]` through the network, starting from `state` (zeros if
    /// `None`). Output `[batch, time, features]`: the prediction at `t` is for frame `t + 1`. Also
    /// returns the state after the last frame.
    pub fn forward(&self, poses: Tensor<3>, state: Option<Lstm3State>) -> (Tensor<3>, Lstm3State) {
        let (hidden, state) = forward_stack(&self.layers, &self.dropout, poses.clone(), state);
        (self.read_out(hidden, poses), state)
    }

    /// The predicted next poses from the top layer's hidden states and the poses that were fed in.
    pub(crate) fn read_out(&self, top: Tensor<3>, poses: Tensor<3>) -> Tensor<3> {
        let change = self.output.forward(top);
        if self.residual {
            change + poses
        } else {
            change
        }
    }

    /// Whether the model predicts changes of the input pose ([`Lstm3Config::residual`]).
    pub fn residual(&self) -> bool {
        self.residual
    }

    /// One frame `[batch, features]`: predicts the next one and returns the updated state. A
    /// sequence fed frame by frame gives the same predictions as one [`Self::forward`] over it.
    pub fn step(&self, pose: Tensor<2>, state: Option<Lstm3State>) -> (Tensor<2>, Lstm3State) {
        let (next, state) = self.forward(pose.unsqueeze_dim(1), state);
        (next.squeeze_dim(1), state)
    }

    /// Equation 2 over sequences `[batch, time, features]`, starting from a zero state; see
    /// [`next_pose_loss`].
    pub fn loss(&self, poses: Tensor<3>) -> Tensor<1> {
        next_pose_loss(poses, |seen| self.forward(seen, None).0)
    }

    /// One training batch: eq. 2 on `poses` `[batch, time, features]` (on an autodiff device) with
    /// Gaussian noise of standard deviation `input_noise` on the inputs ([`next_pose_loss`]), and
    /// the gradient of every parameter, by the hand-written back-propagation of [`bptt`]. Equal (within rounding) to the noisy
    /// [`Self::loss`] and burn's `backward` on it, several times faster on the CPU.
    pub fn loss_and_grads(
        &self,
        poses: Tensor<3>,
        input_noise: f64,
    ) -> (Tensor<1>, GradientsParams) {
        let (seen, target) = split_next_pose(poses);
        let seen = add_noise(seen, input_noise);
        let fed = seen.clone();
        bptt::train_step(self, &self.layers, self.dropout_rate(), seen, |top| {
            squared_error(self.read_out(top, fed), target)
        })
    }

    /// The rate of the dropout between layers (0 when it is off).
    pub(crate) fn dropout_rate(&self) -> f64 {
        super::active_rate(&self.dropout)
    }
}

/// The frames a next-pose predictor sees (`0..T-1`) and those it must predict (`1..T`).
pub(crate) fn split_next_pose(poses: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
    let [_, time, _] = poses.dims();
    assert!(time >= 2, "the next-pose loss needs two frames, got {time}");
    let seen = poses.clone().slice(s![.., 0..time - 1, ..]);
    (seen, poses.slice(s![.., 1..time, ..]))
}

/// `x` plus Gaussian noise of standard deviation `sigma` (none when it is 0).
pub(crate) fn add_noise(x: Tensor<3>, sigma: f64) -> Tensor<3> {
    if sigma > 0.0 {
        x.clone() + x.random_like(burn::tensor::Distribution::Normal(0.0, sigma))
    } else {
        x
    }
}

/// Eq. 2's reduction: the squared error summed over features, averaged over batch and time.
pub(crate) fn squared_error(predicted: Tensor<3>, target: Tensor<3>) -> Tensor<1> {
    (predicted - target).powi_scalar(2).sum_dim(2).mean()
}

/// Read access for the hand-written inference engine ([`crate::predict::engine`]).
impl Lstm3 {
    /// The stacked LSTM layers, bottom first.
    pub(crate) fn layers(&self) -> &[Lstm] {
        &self.layers
    }

    /// The linear read-out.
    pub(crate) fn output(&self) -> &Linear {
        &self.output
    }
}

/// `layers` LSTM layers of `hidden` units, the first reading `input` features, the others the
/// layer below. Batch-first, like the rest of the crate's tensors.
pub fn stacked_lstm(input: usize, hidden: usize, layers: usize, device: &Device) -> Vec<Lstm> {
    (0..layers)
        .map(|i| {
            let width = if i == 0 { input } else { hidden };
            LstmConfig::new(width, hidden, true).init(device)
        })
        .collect()
}

/// Runs `x` `[batch, time, input]` up a stack of LSTM layers, each starting from its part of
/// `state` (zeros if `None`), with `dropout` on every layer's output. Returns the top layer's
/// hidden states `[batch, time, hidden]` and every layer's final state.
///
/// The whole sequence goes through one layer before the next starts: burn's `Lstm` is a single
/// layer, and this order gives the same numbers as interleaving the layers frame by frame.
pub fn forward_stack(
    layers: &[Lstm],
    dropout: &Dropout,
    x: Tensor<3>,
    state: Option<StackState>,
) -> (Tensor<3>, StackState) {
    let initial = match state {
        Some(StackState(states)) => {
            assert_eq!(
                states.len(),
                layers.len(),
                "state has {} layers, the stack {}",
                states.len(),
                layers.len()
            );
            states.into_iter().map(Some).collect()
        }
        None => vec![None; layers.len()],
    };
    let mut finals = Vec::with_capacity(layers.len());
    let top = layers.iter().zip(initial).fold(x, |x, (layer, state)| {
        let (hidden, last) = layer.forward(x, state);
        finals.push(last);
        dropout.forward(hidden)
    });
    (top, StackState(finals))
}

/// Equation 2 for a next-pose predictor: `predict` sees frames `0..T-1` of `poses`
/// `[batch, T, features]` and its output is compared with frames `1..T`. The squared Euclidean
/// error is summed over features and averaged over batch and time, so the value does not grow
/// with the window length or batch size. Needs `T >= 2`.
pub fn next_pose_loss(poses: Tensor<3>, predict: impl FnOnce(Tensor<3>) -> Tensor<3>) -> Tensor<1> {
    let (seen, target) = split_next_pose(poses);
    squared_error(predict(seen), target)
}

/// Helpers shared by this module's tests and [`super::erd`]'s.
#[cfg(test)]
pub(crate) mod tests {
    use super::*;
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
            |x| model.loss(x),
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
                    model.loss_and_grads(data.clone(), 0.0)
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
            model.loss(data.clone()).into_scalar()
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
        let (_, initial, last) = train(model, |m, x| m.loss(x), data, 300, 1e-2);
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
