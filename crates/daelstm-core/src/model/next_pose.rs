//! What the next-pose predictors share: the LSTM-3LR, the ERD and the DAE-LSTM each encode a
//! pose with dense layers (none for the LSTM-3LR), run it up a stack of LSTM layers, and read the
//! next pose out of the top layer with dense layers. [`NextPose`] gives them one forward pass,
//! one step and one loss; [`Layers`] lists their weights in the order a pose meets them, for the
//! engine that runs them by hand.

use burn::nn::{Dropout, Linear, LinearConfig, Lstm, LstmConfig, LstmState};
use burn::prelude::*;

/// A model that predicts the next pose from the poses so far through a stack of LSTM layers.
/// Only [`Self::decode`], [`Self::layers`] and [`Self::stack_dropout`] are the model's own;
/// [`Self::encode`] too where dense layers come before the stack.
pub trait NextPose {
    /// What the stack reads for poses `[batch, time, features]`: the poses themselves unless the
    /// model embeds them first.
    fn encode(&self, poses: Tensor<3>) -> Tensor<3> {
        poses
    }

    /// The predicted next poses from the top LSTM layer's hidden states `top` and the `poses`
    /// that were fed in (a residual read-out adds its output to them).
    fn decode(&self, top: Tensor<3>, poses: Tensor<3>) -> Tensor<3>;

    /// The weights in the order a pose meets them.
    fn layers(&self) -> Layers<'_>;

    /// The dropout on every LSTM layer's output, active in training only.
    fn stack_dropout(&self) -> &Dropout;

    /// Runs poses `[batch, time, features]` through the model, starting from `state` (zeros if
    /// `None`). Output `[batch, time, features]`: the prediction at `t` is for frame `t + 1`.
    /// Also returns the state after the last frame.
    fn forward(&self, poses: Tensor<3>, state: Option<StackState>) -> (Tensor<3>, StackState) {
        let x = self.encode(poses.clone());
        let (top, state) = forward_stack(self.layers().stack, self.stack_dropout(), x, state);
        (self.decode(top, poses), state)
    }

    /// One frame `[batch, features]`: predicts the next one and returns the updated state. A
    /// sequence fed frame by frame gives the same predictions as one [`Self::forward`] over it.
    fn step(&self, pose: Tensor<2>, state: Option<StackState>) -> (Tensor<2>, StackState) {
        let (next, state) = self.forward(pose.unsqueeze_dim(1), state);
        (next.squeeze_dim(1), state)
    }

    /// Equation 2 over sequences `[batch, time, features]` from a zero state; see
    /// [`next_pose_loss`].
    fn next_pose_loss(&self, poses: Tensor<3>) -> Tensor<1> {
        next_pose_loss(poses, |seen| self.forward(seen, None).0)
    }

    /// Whether the read-out adds its output to the input pose, so that the untrained model is
    /// zero velocity.
    fn residual(&self) -> bool {
        self.layers().adds_pose.is_some()
    }
}

/// A next-pose predictor's weights in the order a pose meets them. Each dense layer comes with
/// whether a ReLU follows it.
pub struct Layers<'a> {
    /// Dense layers before the stack: the ERD's encoder.
    pub encoder: Vec<(&'a Linear, bool)>,
    /// The LSTM layers, bottom first.
    pub stack: &'a [Lstm],
    /// Dense layers after the stack: the read-out, the ERD's decoder before it, the D-AE after it.
    pub decoder: Vec<(&'a Linear, bool)>,
    /// The decoder layer whose output is added to the input pose: a residual read-out.
    pub adds_pose: Option<usize>,
    /// The decoder layer whose input is added to the last layer's output: a residual D-AE, which
    /// corrects the pose it filters.
    pub filter_skip: Option<usize>,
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

/// A plain LSTM layer's four gates in burn's order, input, forget, output and cell: the layout
/// the hand-written training step and the engine both unpack. Panics for a layer they cannot
/// run: a coupled forget gate, cell clipping, reversal, or activations other than sigmoid gates
/// and tanh cell and hidden.
pub(crate) fn lstm_gates(lstm: &Lstm) -> [&burn::nn::GateController; 4] {
    use burn::nn::activation::Activation;
    assert!(
        !lstm.input_forget && lstm.clip.is_none() && !lstm.reverse,
        "plain LSTM layers only (no coupled forget gate, cell clipping or reversal)"
    );
    assert!(
        matches!(lstm.gate_activation, Activation::Sigmoid(_))
            && matches!(lstm.cell_activation, Activation::Tanh(_))
            && matches!(lstm.hidden_activation, Activation::Tanh(_)),
        "sigmoid gates and tanh cell and hidden activations only"
    );
    let forget = lstm.forget_gate.as_ref().expect("a forget gate");
    [&lstm.input_gate, forget, &lstm.output_gate, &lstm.cell_gate]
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

/// Helpers shared by the predictors' tests: data, the shared contract, training.
#[cfg(test)]
pub(crate) mod tests {
    use super::*;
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

    /// Every predictor's contract, on poses of 6 features: the shapes of forward, step, state
    /// and loss, and stepping frame by frame gives one forward's outputs and final state.
    pub(crate) fn check_predictor(model: &impl NextPose, layers: usize, hidden: usize, name: &str) {
        check_shapes(
            layers,
            hidden,
            |x| model.forward(x, None),
            |x, st| model.step(x, Some(st)),
            |x| model.next_pose_loss(x),
        );
        let poses = Tensor::random([3, 12, 6], Distribution::Default, &Device::flex());
        let (whole, whole_state) = model.forward(poses.clone(), None);
        let (stepped, state) = step_through(poses, |x, st| model.step(x, st));
        let diff = max_abs_diff(whole, stepped);
        let state_diff = (whole_state.0.iter().zip(&state.0))
            .map(|(a, b)| {
                max_abs_diff(a.cell.clone(), b.cell.clone())
                    .max(max_abs_diff(a.hidden.clone(), b.hidden.clone()))
            })
            .fold(0.0f32, f32::max);
        eprintln!("{name} step vs forward: outputs {diff:e}, final state {state_diff:e}");
        assert!(diff < 1e-5, "outputs differ by {diff}");
        assert!(state_diff < 1e-5, "states differ by {state_diff}");
    }

    /// Untrained, the residual model that `init(true)` builds repeats its input (zero velocity)
    /// on sinusoids; the plain one, `init(false)`, does not.
    pub(crate) fn residual_starts_at_zero_velocity<M: NextPose>(init: impl Fn(bool) -> M) {
        let data = sinusoids(8, 30, 6, &Device::flex());
        let zero_velocity = zero_velocity_loss(data.clone());
        let loss = |residual| -> f32 { init(residual).next_pose_loss(data.clone()).into_scalar() };
        let (plain, residual) = (loss(false), loss(true));
        eprintln!(
            "untrained: plain {plain:.4}, residual {residual:.4}, zero-velocity {zero_velocity:.4}"
        );
        assert!((residual - zero_velocity).abs() < 1e-6 * zero_velocity.max(1.0));
        assert!(plain > 2.0 * zero_velocity, "{plain} vs {zero_velocity}");
    }

    /// 300 Adam steps on sinusoids take `model` (on an autodiff device) far below its initial
    /// loss and below a quarter of zero-velocity's.
    pub(crate) fn learns_sinusoids<M: NextPose + Module>(model: M, device: &Device, name: &str) {
        let data = sinusoids(8, 30, 6, device);
        let zero_velocity = zero_velocity_loss(data.clone());
        let (_, initial, last) = train(model, |m, x| m.next_pose_loss(x), data, 300, 1e-2);
        eprintln!(
            "{name} loss: initial {initial:.4}, after training {last:.5} ({:.2}% of initial), \
             zero-velocity {zero_velocity:.5}",
            100.0 * last / initial
        );
        assert!(last < 0.2 * initial, "loss {last} vs initial {initial}");
        assert!(
            last < 0.25 * zero_velocity,
            "loss {last} vs zero-velocity {zero_velocity}"
        );
    }
}
