//! The stack's tape: its forward pass kept for the backward pass, and their glue to burn's tensors.

use burn::nn::Lstm;
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::TensorData;

use super::layer::{LayerGrads, LayerTape, Packed, State, layer_backward, layer_forward, register};
use super::matmul::swap01;
use super::values;

/// The stack's forward pass, kept for its backward pass.
pub struct StackTape {
    pub(super) packed: Vec<Packed>,
    pub(super) tapes: Vec<LayerTape>,
    batch: usize,
    time: usize,
}

impl StackTape {
    /// Runs `x` `[batch, time, inputs]` up `layers` from zero states; `masks` (batch-first, one per
    /// layer, from [`dropout_masks`](super::dropout_masks)) multiply every layer's output.
    pub fn forward(layers: &[Lstm], x: Tensor<3>, masks: Option<&[Tensor<3>]>) -> StackTape {
        let [batch, time, inputs] = x.dims();
        let mut input = swap01(&values(x), batch, time, inputs);
        let packed: Vec<Packed> = layers.iter().map(Packed::new).collect();
        let mut tapes: Vec<LayerTape> = Vec::with_capacity(layers.len());
        for (l, w) in packed.iter().enumerate() {
            let mut tape = layer_forward(w, input, time, batch, None);
            let mut out = tape.h.clone();
            if let Some(masks) = masks {
                let mask = swap01(&values(masks[l].clone()), batch, time, w.hidden);
                out.iter_mut().zip(&mask).for_each(|(o, m)| *o *= m);
                tape.mask = Some(mask);
            }
            tapes.push(tape);
            input = out;
        }
        // `input` is now the top layer's output; kept as the next layer's input would be.
        let mut tape = StackTape {
            packed,
            tapes,
            batch,
            time,
        };
        tape.tapes.push(LayerTape {
            x: input,
            gates: vec![],
            c: vec![],
            tc: vec![],
            h: vec![],
            mask: None,
            init: None,
        });
        tape
    }

    /// The top layer's output (after its dropout), `[batch, time, hidden]`.
    pub fn output(&self, device: &Device) -> Tensor<3> {
        let top = self.tapes.last().expect("the output");
        let hidden = self.packed.last().map_or(0, |p| p.hidden);
        let values = swap01(&top.x, self.time, self.batch, hidden);
        Tensor::from_data(
            TensorData::new(values, [self.batch, self.time, hidden]),
            device,
        )
    }

    /// Back-propagates `d_output` (the gradient with respect to [`Self::output`]) through the
    /// stack and registers every `layers` parameter's gradient in `grads` (on `device`). Returns
    /// the gradient with respect to the stack's input when `input_grad`.
    pub fn backward(
        mut self,
        layers: &[Lstm],
        d_output: Tensor<3>,
        grads: &mut GradientsParams,
        device: &Device,
        input_grad: bool,
    ) -> Option<Tensor<3>> {
        let (batch, time) = (self.batch, self.time);
        let hidden = self.packed.last().map_or(0, |p| p.hidden);
        let dy = swap01(&values(d_output), batch, time, hidden);
        let (layer_grads, dx) = self.backward_values(dy, None, input_grad);
        for ((layer, w), g) in layers.iter().zip(&self.packed).zip(layer_grads) {
            register(layer, w, g, grads, device);
        }
        let inputs = self.packed.first().map_or(0, |p| p.inputs);
        dx.map(|dx| {
            let values = swap01(&dx, time, batch, inputs);
            Tensor::from_data(TensorData::new(values, [batch, time, inputs]), device)
        })
    }

    /// The stack's backward pass on time-major values: `dy` is the gradient with respect to the
    /// top layer's output, `d_end` that with respect to every layer's final state (bottom first).
    /// Returns each layer's weight gradients (bottom first) and the input gradient if asked for.
    pub(super) fn backward_values(
        &mut self,
        mut dy: Vec<f32>,
        mut d_end: Option<Vec<State>>,
        input_grad: bool,
    ) -> (Vec<LayerGrads>, Option<Vec<f32>>) {
        let (batch, time) = (self.batch, self.time);
        self.tapes.pop();
        let mut layer_grads = Vec::with_capacity(self.packed.len());
        for (l, w) in self.packed.iter().enumerate().rev() {
            let want_dx = l > 0 || input_grad;
            let end = d_end
                .as_mut()
                .map(|d| d.pop().expect("a final state per layer"));
            let flags = (true, want_dx);
            let (g, dx, _) = layer_backward(w, &mut self.tapes[l], dy, (time, batch), flags, end);
            self.tapes.truncate(l);
            layer_grads.push(g.expect("weight gradients were asked for"));
            match dx {
                Some(dx) => dy = dx,
                None => {
                    layer_grads.reverse();
                    return (layer_grads, None);
                }
            }
        }
        layer_grads.reverse();
        (layer_grads, Some(dy))
    }

    /// Every layer's state after the last frame, bottom first.
    pub(super) fn final_states(&self) -> Vec<State> {
        let last = self.time - 1;
        self.tapes[..self.packed.len()]
            .iter()
            .map(|t| {
                let step = t.h.len() / self.time;
                State {
                    h: t.h[last * step..].to_vec(),
                    c: t.c[last * step..].to_vec(),
                }
            })
            .collect()
    }
}
