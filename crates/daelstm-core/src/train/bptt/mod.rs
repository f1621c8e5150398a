//! A hand-derived training step for a stack of burn `Lstm` layers: forward over the whole sequence
//! and back-propagation through time, in plain f32 with the `gemm` crate, instead of burn's
//! autodiff graph of small per-step ops (see `docs/performance.md`, "Training").
//!
//! Per layer the forward pass projects the inputs of all time steps onto the four gates in one
//! matrix product, then runs one recurrent product `[batch, hidden] x [hidden, 4 hidden]` per step
//! with the gate activations fused into one pass, and keeps the activations. The backward pass runs
//! the recurrence in reverse with one fused pass and one recurrent product per step, and computes
//! the weight gradients after the loop as one product over all time steps. Dropout between the
//! layers uses masks drawn beforehand (kept for the backward pass).
//!
//! The part above the stack (the read-out, the loss, a D-AE) stays burn's: [`train_step`] hands it
//! the stack's output as a leaf tensor, back-propagates burn's graph into that leaf and feeds the
//! leaf's gradient into the hand-written backward pass. All gradients end up in one burn
//! [`GradientsParams`], registered under the `Lstm` parameters' ids, so burn's optimiser, gradient
//! clipping and checkpoints are unchanged. The result is tested equal to burn's autodiff graph.

use burn::nn::{Linear, Lstm};
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::Distribution;

use crate::model::next_pose::{NextPose, add_noise, split_next_pose, squared_error};

mod fed_back;
mod layer;
mod matmul;
mod tape;
#[cfg(test)]
pub(crate) mod tests;

pub(crate) use fed_back::{Rollout, train_step_fed_back};
pub use tape::StackTape;
// The layer's parts and the product helpers, for `fed_back` (which takes them from here).
use layer::{LayerGrads, LayerTape, Packed, State, layer_backward, layer_forward, register};
use matmul::{column_sums, matmul, swap01};

/// Whether [`train_step`] should be used on `device`: on burn's CPU backend it is several times
/// faster than the autodiff graph; on a GPU the graph stays on the device and is used instead.
/// `DAELSTM_GRAPH_BACKWARD=1` forces the graph everywhere (to compare the two).
pub fn is_worthwhile(device: &Device) -> bool {
    device.clone().inner() == Device::flex()
        && std::env::var_os("DAELSTM_GRAPH_BACKWARD").is_none_or(|v| v.is_empty() || v == "0")
}

/// A tensor's values on the host, row-major.
pub(crate) fn values<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
    tensor
        .into_data()
        .try_into_vec::<f32>()
        .expect("f32 values")
}

/// Dropout masks for the outputs of `layers` layers of `hidden` units over `[batch, time]`, drawn
/// with burn's generator on `device` like burn's `Dropout` (kept values scaled by `1 / keep`);
/// `None` when `rate` is 0. Batch-first, `[batch, time, hidden]` each.
pub fn dropout_masks(
    rate: f64,
    layers: usize,
    [batch, time, hidden]: [usize; 3],
    device: &Device,
) -> Option<Vec<Tensor<3>>> {
    (rate > 0.0).then(|| {
        let keep = 1.0 - rate;
        (0..layers)
            .map(|_| {
                Tensor::<3>::random([batch, time, hidden], Distribution::Bernoulli(keep), device)
                    .mul_scalar(1.0 / keep)
            })
            .collect()
    })
}

/// One training step of a model whose lower part is the LSTM stack `layers`: the stack runs by
/// hand on `x` `[batch, time, inputs]` (the model's inputs, no gradient needed), with dropout of
/// `dropout` between layers and on its output, and `head` maps the stack's output (a leaf tensor
/// on `x`'s autodiff device) to the loss with burn's ops. Returns the loss and the gradients of
/// every parameter of `model` (the stack's and those `head` used).
pub fn train_step<M: Module>(
    model: &M,
    layers: &[Lstm],
    dropout: f64,
    x: Tensor<3>,
    head: impl FnOnce(Tensor<3>) -> Tensor<1>,
) -> (Tensor<1>, GradientsParams) {
    let device = x.device();
    let tape = forward_with_dropout(layers, dropout, x.inner());
    train_step_with(model, layers, tape, &device, head)
}

/// The stack's forward pass on `x` (inner device) with fresh dropout masks of `rate`.
fn forward_with_dropout(layers: &[Lstm], rate: f64, x: Tensor<3>) -> StackTape {
    let [batch, time, _] = x.dims();
    let hidden = layers.last().map_or(0, |l| l.d_hidden);
    let masks = dropout_masks(rate, layers.len(), [batch, time, hidden], &x.device());
    StackTape::forward(layers, x, masks.as_deref())
}

/// [`train_step`] for a stack whose input `x` `[batch, time, inputs]` comes from burn layers of
/// `model` (the ERD's encoder, `below`) on `x`'s autodiff graph. The stack's input gradient is
/// pushed back through that graph, so `below` gets its gradients too.
pub fn train_step_above<M: Module>(
    model: &M,
    below: &[&Linear],
    layers: &[Lstm],
    dropout: f64,
    x: Tensor<3>,
    head: impl FnOnce(Tensor<3>) -> Tensor<1>,
) -> (Tensor<1>, GradientsParams) {
    let device = x.device();
    let tape = forward_with_dropout(layers, dropout, x.clone().inner());
    let (loss, mut grads, dx) = head_backward(model, layers, tape, &device, head, true);
    let dx = dx.expect("the stack's input gradient was asked for");
    // The gradient of sum(x * dx) with respect to the parameters below is J^T dx, what the
    // chain rule asks for.
    let surrogate = (x * dx.autodiff()).sum();
    let mut graph = surrogate.backward();
    let ids: Vec<_> = below
        .iter()
        .flat_map(|l| std::iter::once(l.weight.id).chain(l.bias.as_ref().map(|b| b.id)))
        .collect();
    let mut from_below = GradientsParams::from_params(&mut graph, model, &ids);
    for linear in below {
        if let Some(w) = from_below.remove::<2>(linear.weight.id) {
            grads.register(linear.weight.id, w);
        }
        if let Some(b) = linear.bias.as_ref()
            && let Some(g) = from_below.remove::<1>(b.id)
        {
            grads.register(b.id, g);
        }
    }
    (loss, grads)
}

/// One training batch of a next-pose predictor: eq. 2 on `poses` `[batch, time, features]` (on
/// an autodiff device) with Gaussian noise of standard deviation `input_noise` on the inputs, and
/// every parameter's gradient. The stack back-propagates by hand; the layers around it are
/// burn's graph. Equal (within rounding) to the noisy [`NextPose::next_pose_loss`] and burn's
/// `backward` on it, several times faster on the CPU.
pub fn next_pose_step<M: NextPose + Module>(
    model: &M,
    poses: Tensor<3>,
    input_noise: f64,
) -> (Tensor<1>, GradientsParams) {
    let (seen, target) = split_next_pose(poses);
    let seen = add_noise(seen, input_noise);
    let layers = model.layers();
    let rate = crate::model::active_rate(model.stack_dropout());
    let fed = seen.clone();
    let head = |top| squared_error(model.decode(top, fed), target);
    if layers.encoder.is_empty() {
        return train_step(model, layers.stack, rate, seen, head);
    }
    let below: Vec<&Linear> = layers.encoder.iter().map(|&(linear, _)| linear).collect();
    train_step_above(model, &below, layers.stack, rate, model.encode(seen), head)
}

/// [`train_step`] after the stack's forward pass.
pub(crate) fn train_step_with<M: Module>(
    model: &M,
    layers: &[Lstm],
    tape: StackTape,
    device: &Device,
    head: impl FnOnce(Tensor<3>) -> Tensor<1>,
) -> (Tensor<1>, GradientsParams) {
    let (loss, grads, _) = head_backward(model, layers, tape, device, head, false);
    (loss, grads)
}

/// Back-propagates `head` (burn's graph on the stack's output as a leaf), then the stack by hand;
/// the stack's input gradient too when `input_grad`.
fn head_backward<M: Module>(
    model: &M,
    layers: &[Lstm],
    tape: StackTape,
    device: &Device,
    head: impl FnOnce(Tensor<3>) -> Tensor<1>,
    input_grad: bool,
) -> (Tensor<1>, GradientsParams, Option<Tensor<3>>) {
    assert!(
        device.is_autodiff(),
        "a training step needs an autodiff device"
    );
    let inner = device.clone().inner();
    let top = tape.output(device).require_grad();
    let loss = head(top.clone());
    let mut graph = loss.backward();
    let d_top = top
        .grad_remove(&mut graph)
        .unwrap_or_else(|| Tensor::zeros(top.dims(), &inner));
    let mut grads = GradientsParams::from_grads(graph, model);
    let dx = tape.backward(layers, d_top, &mut grads, &inner, input_grad);
    (loss, grads, dx)
}
