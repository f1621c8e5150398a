//! The hand-written training step through fed-back frames: the DAE-LSTM's fine-tuning on its own
//! rollouts (`train --fed-back N`), where each of the window's last `N` inputs is the filtered
//! prediction of the frame before it.
//!
//! The seed runs up the stack layer by layer as in [`super::train_step`]. A fed-back frame is
//! known only after the frame before it went through every layer, the read-out and the D-AE, so
//! the rollout runs frame by frame: one single-frame pass per layer from the state the previous
//! frame left, then the read-out and the filter, all by hand. The backward pass walks the rollout
//! in reverse, carrying two gradients back a frame: that of every layer's state, and that of the
//! fed-back pose (through the filter, the read-out and the stack into the frame before). What
//! reaches the seed's last frame and final states goes into the seed's own backward pass.
//!
//! The loss stays burn's: it sees the seed's top-layer outputs and the rolled-out frames as two
//! leaf tensors, so its definition lives with the model and the gradients it hands back are the
//! only thing this module relies on.

use burn::nn::{Linear, Lstm};
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::TensorData;

use super::{LayerGrads, LayerTape, Packed, StackTape, State, layer_backward, layer_forward};
use super::{column_sums, matmul, register, swap01, values};
use crate::panels::Panels;

/// The parts of a DAE-LSTM a rollout passes through.
pub(crate) struct Rollout<'a> {
    /// The LSTM stack, bottom first.
    pub layers: &'a [Lstm],
    /// The read-out from the top layer to a pose.
    pub read_out: &'a Linear,
    /// Whether the read-out's output is added to the input pose.
    pub residual: bool,
    /// The D-AE's ReLU hidden layers.
    pub filter_hidden: &'a [Linear],
    /// The D-AE's output layer.
    pub filter_output: &'a Linear,
    /// Whether the D-AE's output is added to its input.
    pub residual_filter: bool,
    /// Features of a fed-back frame read from the data rather than the prediction.
    pub given: &'a [usize],
}

/// A burn `Linear` as plain values: `weight` `[inputs, outputs]`, row-major like burn's.
struct Dense {
    inputs: usize,
    outputs: usize,
    weight: Vec<f32>,
    bias: Option<Vec<f32>>,
    /// `weight` and its transpose packed for the frame-by-frame products (on AVX-512).
    panels: Option<(Panels, Panels)>,
}

impl Dense {
    fn new(linear: &Linear) -> Dense {
        let [inputs, outputs] = linear.weight.dims();
        let weight = values(linear.weight.val());
        let panels = Panels::new(&weight, inputs, outputs, false)
            .zip(Panels::new(&weight, outputs, inputs, true));
        Dense {
            inputs,
            outputs,
            weight,
            bias: linear.bias.as_ref().map(|b| values(b.val())),
            panels,
        }
    }

    /// `x W + b` for `x` `[rows, inputs]`.
    fn forward(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut y = vec![0.0; rows * self.outputs];
        let (n, k) = (self.outputs, self.inputs);
        match &self.panels {
            Some((w, _)) => w.mul(rows, x, &mut y, false),
            None => matmul(rows, n, k, x, false, &self.weight, false, &mut y, false),
        }
        if let Some(b) = &self.bias {
            for row in y.chunks_exact_mut(n) {
                row.iter_mut().zip(b).for_each(|(y, b)| *y += b);
            }
        }
        y
    }

    /// The input gradient for the output gradient `dy` `[rows, outputs]`.
    fn input_grad(&self, dy: &[f32], rows: usize) -> Vec<f32> {
        let (n, k) = (self.outputs, self.inputs);
        let mut dx = vec![0.0; rows * k];
        match &self.panels {
            Some((_, w_t)) => w_t.mul(rows, dy, &mut dx, false),
            None => matmul(rows, k, n, dy, false, &self.weight, true, &mut dx, false),
        }
        dx
    }

    /// The weight and bias gradients for inputs `x` and output gradients `dy` of `rows` rows (all
    /// frames' at once: one product instead of one a frame).
    fn weight_grads(&self, x: &[f32], dy: &[f32], rows: usize) -> (Vec<f32>, Vec<f32>) {
        let (n, k) = (self.outputs, self.inputs);
        let mut weight = vec![0.0; k * n];
        matmul(k, n, rows, x, true, dy, false, &mut weight, false);
        (weight, column_sums(dy, n))
    }
}

/// The read-out and the D-AE, by hand: what turns a frame's top-layer output into the filtered
/// prediction that is fed back.
struct Head {
    read_out: Dense,
    residual: bool,
    /// The D-AE's hidden layers, then its output layer.
    filter: Vec<Dense>,
    residual_filter: bool,
}

/// What [`Head::forward`] keeps: the top-layer output, then the input of every D-AE layer.
struct HeadTape {
    top: Vec<f32>,
    filter_inputs: Vec<Vec<f32>>,
}

impl Head {
    fn new(parts: &Rollout) -> Head {
        let mut filter: Vec<Dense> = parts.filter_hidden.iter().map(Dense::new).collect();
        filter.push(Dense::new(parts.filter_output));
        Head {
            read_out: Dense::new(parts.read_out),
            residual: parts.residual,
            filter,
            residual_filter: parts.residual_filter,
        }
    }

    /// The filtered prediction from `top` `[rows, hidden]` and the frame's input `pose`.
    fn forward(&self, top: Vec<f32>, pose: &[f32], rows: usize) -> (Vec<f32>, HeadTape) {
        let mut x = self.read_out.forward(&top, rows);
        if self.residual {
            x.iter_mut().zip(pose).for_each(|(x, p)| *x += p);
        }
        let predicted = x.clone();
        let last = self.filter.len() - 1;
        let mut filter_inputs = Vec::with_capacity(self.filter.len());
        for (i, layer) in self.filter.iter().enumerate() {
            let mut y = layer.forward(&x, rows);
            if i < last {
                y.iter_mut().for_each(|v| *v = v.max(0.0));
            }
            filter_inputs.push(std::mem::replace(&mut x, y));
        }
        if self.residual_filter {
            x.iter_mut().zip(&predicted).for_each(|(x, p)| *x += p);
        }
        (x, HeadTape { top, filter_inputs })
    }

    /// Back from `d_out` (the gradient of the filtered prediction). Returns the gradients of
    /// `top` and of the input pose, and the output gradient of every layer (read-out first), for
    /// [`Self::weight_grads`].
    fn backward(&self, tape: &HeadTape, d_out: &[f32], rows: usize) -> HeadBackward {
        let mut outputs = vec![Vec::new(); self.filter.len() + 1];
        let mut d = d_out.to_vec();
        for (i, layer) in self.filter.iter().enumerate().rev() {
            if i + 1 < self.filter.len() {
                // ReLU: the layer's output is the next layer's input.
                let out = &tape.filter_inputs[i + 1];
                d.iter_mut().zip(out).for_each(|(d, y)| {
                    if *y <= 0.0 {
                        *d = 0.0
                    }
                });
            }
            let dx = layer.input_grad(&d, rows);
            outputs[i + 1] = std::mem::replace(&mut d, dx);
        }
        if self.residual_filter {
            d.iter_mut().zip(d_out).for_each(|(d, o)| *d += o);
        }
        let d_top = self.read_out.input_grad(&d, rows);
        let d_pose = if self.residual {
            d.clone()
        } else {
            vec![0.0; d.len()]
        };
        outputs[0] = d;
        (d_top, d_pose, outputs)
    }

    /// Every layer's weight and bias gradients (read-out first) over all `frames`.
    fn weight_grads(
        &self,
        frames: &[(&HeadTape, Vec<Vec<f32>>)],
        batch: usize,
    ) -> Vec<(Vec<f32>, Vec<f32>)> {
        let rows = frames.len() * batch;
        std::iter::once(&self.read_out)
            .chain(&self.filter)
            .enumerate()
            .map(|(i, layer)| {
                let x: Vec<f32> = frames
                    .iter()
                    .flat_map(|(t, _)| {
                        if i == 0 {
                            &t.top
                        } else {
                            &t.filter_inputs[i - 1]
                        }
                    })
                    .copied()
                    .collect();
                let dy: Vec<f32> = frames.iter().flat_map(|(_, d)| &d[i]).copied().collect();
                layer.weight_grads(&x, &dy, rows)
            })
            .collect()
    }
}

/// What [`Head::backward`] returns: the gradients of the top-layer output and of the input pose,
/// and every layer's output gradient.
type HeadBackward = (Vec<f32>, Vec<f32>, Vec<Vec<f32>>);

/// One rolled-out frame: every layer's single-frame tape, then the head's.
struct FrameTape {
    layers: Vec<LayerTape>,
    head: HeadTape,
}

/// One fine-tuning step of a DAE-LSTM on `seen` `[batch, time, features]` (its noisy inputs, on
/// an autodiff device), the last `fed_back` of them replaced by the model's own filtered
/// predictions, as [`crate::model::dae_lstm::DaeLstm::forward_fed_back`] makes them. `loss` maps
/// the seed's top-layer outputs for frames `0..seed - 1` and the filtered predictions of frames
/// `seed - 1..time` (computed here; `seed = time - fed_back`) to the loss with burn's ops.
/// Returns the loss and the gradients of every parameter of `model`: those of `parts` and those
/// `loss` used besides. No dropout between layers (fine-tuning turns it off); needs `seed >= 2`.
pub(crate) fn train_step_fed_back<M: Module>(
    model: &M,
    parts: &Rollout,
    seen: Tensor<3>,
    fed_back: usize,
    loss: impl FnOnce(Tensor<3>, Tensor<3>) -> Tensor<1>,
) -> (Tensor<1>, GradientsParams) {
    let device = seen.device();
    assert!(
        device.is_autodiff(),
        "a training step needs an autodiff device"
    );
    let inner = device.clone().inner();
    let [batch, time, features] = seen.dims();
    assert!(
        fed_back > 0 && time >= fed_back + 2,
        "{fed_back} fed-back frames in {time}"
    );
    let seed = time - fed_back;
    // The data's own values of the features a fed-back frame takes from it.
    let data = if parts.given.is_empty() {
        Vec::new()
    } else {
        swap01(&values(seen.clone().inner()), batch, time, features)
    };
    let seed_frames = seen.slice(s![.., 0..seed, ..]).inner();
    let poses = swap01(&values(seed_frames.clone()), batch, seed, features);
    let mut stack = StackTape::forward(parts.layers, seed_frames, None);
    stack.packed.iter_mut().for_each(Packed::pack_input);
    let hidden = stack.packed.last().map_or(0, |p| p.hidden);
    let head = Head::new(parts);
    let pose_rows = batch * features;

    // The seed's last frame, then the rollout, frame by frame.
    let top = stack.tapes.last().expect("the output").x[(seed - 1) * batch * hidden..].to_vec();
    let (mut pose, first) = head.forward(top, &poses[(seed - 1) * pose_rows..], batch);
    let mut rolled = pose.clone();
    let mut states = stack.final_states();
    let mut frames = Vec::with_capacity(fed_back);
    for k in 0..fed_back {
        for (b, row) in pose.chunks_mut(features).enumerate() {
            for &c in parts.given {
                row[c] = data[(seed + k) * pose_rows + b * features + c];
            }
        }
        let mut x = pose.clone();
        let mut layers = Vec::with_capacity(stack.packed.len());
        for (w, state) in stack.packed.iter().zip(&mut states) {
            let tape = layer_forward(w, x, 1, batch, Some(state.clone()));
            *state = State {
                h: tape.h.clone(),
                c: tape.c.clone(),
            };
            x = tape.h.clone();
            layers.push(tape);
        }
        let (next, head_tape) = head.forward(x, &pose, batch);
        rolled.extend_from_slice(&next);
        frames.push(FrameTape {
            layers,
            head: head_tape,
        });
        pose = next;
    }

    // burn's loss on the two leaves.
    let seed_top = swap01(
        &stack.tapes.last().expect("the output").x,
        seed,
        batch,
        hidden,
    );
    let seed_top: Vec<f32> = (0..batch)
        .flat_map(|b| &seed_top[b * seed * hidden..][..(seed - 1) * hidden])
        .copied()
        .collect();
    let leaf = |values: Vec<f32>, shape: [usize; 3]| {
        Tensor::<3>::from_data(TensorData::new(values, shape), &device).require_grad()
    };
    let seed_top = leaf(seed_top, [batch, seed - 1, hidden]);
    let rolled_len = fed_back + 1;
    let rolled = leaf(
        swap01(&rolled, rolled_len, batch, features),
        [batch, rolled_len, features],
    );
    let value = loss(seed_top.clone(), rolled.clone());
    let mut graph = value.backward();
    let d_seed_top = seed_top.grad_remove(&mut graph);
    let d_rolled = rolled.grad_remove(&mut graph);
    let mut grads = GradientsParams::from_grads(graph, model);
    let d_rolled = match d_rolled {
        Some(d) => swap01(&values(d), batch, rolled_len, features),
        None => vec![0.0; rolled_len * pose_rows],
    };

    // Back through the rollout, gathering the weight gradients' operands for one product each.
    let mut d_states: Option<Vec<State>> = None;
    let mut d_pose = vec![0.0; pose_rows];
    let mut head_outputs = Vec::with_capacity(fed_back + 1);
    for (k, frame) in frames.iter_mut().enumerate().rev() {
        let mut d_out = d_rolled[(k + 1) * pose_rows..][..pose_rows].to_vec();
        d_out.iter_mut().zip(&d_pose).for_each(|(d, p)| *d += p);
        let (mut dy, d_input, outputs) = head.backward(&frame.head, &d_out, batch);
        head_outputs.push(outputs);
        let mut d_start = Vec::with_capacity(frame.layers.len());
        for (l, (w, tape)) in stack.packed.iter().zip(&mut frame.layers).enumerate().rev() {
            let end = d_states.as_ref().map(|d| d[l].clone());
            let (_, dx, start) = layer_backward(w, tape, dy, (1, batch), (false, true), end);
            d_start.push(start.expect("a rolled-out frame starts from a state"));
            dy = dx.expect("asked for the input gradient");
        }
        d_start.reverse();
        d_states = Some(d_start);
        // The pose fed in reaches the frame before through the stack and the residual read-out.
        d_pose = dy;
        d_pose.iter_mut().zip(&d_input).for_each(|(d, p)| *d += p);
        // The features the data gave did not come from the frame before.
        for row in d_pose.chunks_mut(features) {
            parts.given.iter().for_each(|&c| row[c] = 0.0);
        }
    }
    let mut d_out = d_rolled[..pose_rows].to_vec();
    d_out.iter_mut().zip(&d_pose).for_each(|(d, p)| *d += p);
    let (d_last_top, _, outputs) = head.backward(&first, &d_out, batch);
    head_outputs.push(outputs);
    head_outputs.reverse();

    // Then the seed, with what reached its last frame and its final states.
    let mut dy = match d_seed_top {
        Some(d) => swap01(&values(d), batch, seed - 1, hidden),
        None => vec![0.0; (seed - 1) * batch * hidden],
    };
    dy.extend_from_slice(&d_last_top);
    let (seed_grads, _) = stack.backward_values(dy, d_states, false);
    for (l, (layer, mut g)) in parts.layers.iter().zip(seed_grads).enumerate() {
        g.add(&rolled_grads(&frames, l, batch));
        register(layer, &stack.packed[l], g, &mut grads, &inner);
    }
    let tapes: Vec<_> = std::iter::once(&first)
        .chain(frames.iter().map(|f| &f.head))
        .zip(head_outputs)
        .collect();
    let linears = std::iter::once(parts.read_out)
        .chain(parts.filter_hidden)
        .chain(std::iter::once(parts.filter_output));
    let dense = std::iter::once(&head.read_out).chain(&head.filter);
    for ((linear, dense), g) in linears.zip(dense).zip(head.weight_grads(&tapes, batch)) {
        add_grads(&mut grads, linear, dense, g, &inner);
    }
    (value, grads)
}

/// Adds the weight and bias gradients to those `grads` holds for `linear` (from burn's graph).
fn add_grads(
    grads: &mut GradientsParams,
    linear: &Linear,
    dense: &Dense,
    (weight, bias): (Vec<f32>, Vec<f32>),
    device: &Device,
) {
    let shape = [dense.inputs, dense.outputs];
    let weight = Tensor::<2>::from_data(TensorData::new(weight, shape), device);
    let weight = match grads.remove::<2>(linear.weight.id) {
        Some(w) => w + weight,
        None => weight,
    };
    grads.register(linear.weight.id, weight);
    if let Some(b) = &linear.bias {
        let bias = Tensor::<1>::from_data(TensorData::new(bias, [dense.outputs]), device);
        let bias = match grads.remove::<1>(b.id) {
            Some(old) => old + bias,
            None => bias,
        };
        grads.register(b.id, bias);
    }
}

/// Layer `l`'s weight gradients over all rolled-out frames, from what their backward passes left
/// in the tapes: every frame's input, gate pre-activation gradient and initial hidden state.
fn rolled_grads(frames: &[FrameTape], l: usize, batch: usize) -> LayerGrads {
    let gather = |part: fn(&LayerTape) -> &[f32]| -> Vec<f32> {
        frames
            .iter()
            .flat_map(|f| part(&f.layers[l]))
            .copied()
            .collect()
    };
    let dz = gather(|t| &t.gates);
    let x = gather(|t| &t.x);
    let h0 = gather(|t| &t.init.as_ref().expect("a rolled-out frame's state").h);
    let rows = frames.len() * batch;
    let g4 = dz.len() / rows.max(1);
    let (inputs, hidden) = (x.len() / rows.max(1), h0.len() / rows.max(1));
    let mut wx = vec![0.0; inputs * g4];
    matmul(inputs, g4, rows, &x, true, &dz, false, &mut wx, false);
    let mut wh = vec![0.0; hidden * g4];
    matmul(hidden, g4, rows, &h0, true, &dz, false, &mut wh, false);
    LayerGrads {
        wx,
        wh,
        bias: column_sums(&dz, g4),
    }
}
