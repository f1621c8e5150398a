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
