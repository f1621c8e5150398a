//! The layers: dense and LSTM, their weights laid out for the kernel, and their steps.

use burn::nn::{Linear, Lstm};
use rayon::prelude::*;

use std::sync::OnceLock;

use super::kernel::{Kernel, affine};
use super::weights::Weights;
use super::{PANEL_BATCH, TILE_ROWS, padded, values};
use crate::panels::Panels;

/// Multiply-adds below which a layer runs on the calling thread: splitting smaller layers costs
/// more in wake-ups than it saves.
const PARALLEL_WORK: usize = 1 << 16;

/// A dense layer `y = W x + b`, with ReLU if `relu`.
#[derive(Clone, Debug)]
pub(super) struct Dense {
    pub(super) inputs: usize,
    /// Row length of `weights` (`inputs` padded).
    pub(super) stride: usize,
    /// `[outputs, stride]`, row-major, zeros in the padding.
    pub(super) weights: Weights,
    /// `[outputs]`.
    pub(super) bias: Vec<f32>,
    relu: bool,
    /// `weights` packed for batches of [`PANEL_BATCH`] and more, made with the first such state.
    pub(super) panels: OnceLock<Option<Panels>>,
}

impl Dense {
    pub(super) fn from_linear(linear: &Linear, relu: bool) -> Dense {
        let weight = linear.weight.val();
        let [inputs, outputs] = weight.dims();
        // burn's Linear computes `x W + b` with W `[d_input, d_output]`.
        let w = values(weight);
        let stride = padded(inputs);
        let mut weights = vec![0.0; outputs * stride];
        for i in 0..inputs {
            for o in 0..outputs {
                weights[o * stride + i] = w[i * outputs + o];
            }
        }
        let bias = match &linear.bias {
            Some(b) => values(b.val()),
            None => vec![0.0; outputs],
        };
        Dense {
            inputs,
            stride,
            weights: Weights::F32(weights),
            bias,
            relu,
            panels: OnceLock::new(),
        }
    }

    pub(super) fn outputs(&self) -> usize {
        self.bias.len()
    }

    /// `out[o * batch + b]` = the layer's output `o` for input row `b` of `x` (`[batch, stride]`);
    /// `wide` is scratch of `[batch, outputs]` for the panel product.
    pub(super) fn forward(
        &self,
        kernel: Kernel,
        x: &[f32],
        batch: usize,
        out: &mut [f32],
        wide: &mut [f32],
    ) {
        let rows = self.outputs();
        let out = &mut out[..rows * batch];
        // (A state made before the panels existed has no `wide`: it keeps the row tile.)
        let panels = packed(&self.panels, kernel, batch).filter(|_| wide.len() >= batch * rows);
        if let Some(panels) = panels {
            let wide = &mut wide[..batch * rows];
            panels.mul(batch, &x[..batch * self.stride], wide, false);
            for (b, w) in wide.chunks_exact(rows).enumerate() {
                for (o, (&v, &bias)) in w.iter().zip(&self.bias).enumerate() {
                    let v = v + bias;
                    out[o * batch + b] = if self.relu { v.max(0.0) } else { v };
                }
            }
            return;
        }
        let block = block_rows(rows, TILE_ROWS);
        let run = |(k, out): (usize, &mut [f32])| {
            let first = k * block;
            let n = out.len() / batch;
            let w = self.weights.rows(first..first + n, self.stride);
            affine(
                kernel,
                w,
                &self.bias[first..first + n],
                x,
                self.stride,
                batch,
                out,
            );
            if self.relu {
                out.iter_mut().for_each(|v| *v = v.max(0.0));
            }
        };
        if rows * self.stride * batch < PARALLEL_WORK {
            out.chunks_mut(block * batch).enumerate().for_each(run);
        } else {
            out.par_chunks_mut(block * batch).enumerate().for_each(run);
        }
    }
}

/// A parallel block of LSTM units: its index and its slices of the gates, cells and new hidden
/// states.
type UnitBlock<'a> = (usize, ((&'a mut [f32], &'a mut [f32]), &'a mut [f32]));

/// One LSTM layer, input and hidden transforms fused (see the module docs for the layout).
#[derive(Clone, Debug)]
pub(super) struct LstmLayer {
    pub(super) inputs: usize,
    pub(super) hidden: usize,
    /// Row length of `weights` (`inputs + hidden` padded).
    pub(super) stride: usize,
    /// `[4 * hidden, stride]`: row `4j + q` is gate `q` (input, forget, output, cell) of unit `j`,
    /// columns `0..inputs` its input weights, `inputs..inputs + hidden` its recurrent weights.
    pub(super) weights: Weights,
    /// `[4 * hidden]`, same row order: the input and hidden transforms' biases added.
    pub(super) bias: Vec<f32>,
    /// `weights` packed for batches of [`PANEL_BATCH`] and more, made with the first such state.
    pub(super) panels: OnceLock<Option<Panels>>,
}

impl LstmLayer {
    pub(super) fn from_lstm(lstm: &Lstm) -> LstmLayer {
        let gates = crate::model::next_pose::lstm_gates(lstm);
        let hidden = lstm.d_hidden;
        let [inputs, _] = lstm.input_gate.input_transform.weight.dims();
        let stride = padded(inputs + hidden);
        let mut weights = vec![0.0; 4 * hidden * stride];
        let mut bias = vec![0.0; 4 * hidden];
        for (q, gate) in gates.into_iter().enumerate() {
            // Both transforms are `[d_input, d_output]`: column j feeds unit j.
            let w_in = values(gate.input_transform.weight.val());
            let w_h = values(gate.hidden_transform.weight.val());
            let b_in = gate.input_transform.bias.as_ref().map(|b| values(b.val()));
            let b_h = gate.hidden_transform.bias.as_ref().map(|b| values(b.val()));
            for j in 0..hidden {
                let row = &mut weights[(4 * j + q) * stride..][..stride];
                for i in 0..inputs {
                    row[i] = w_in[i * hidden + j];
                }
                for i in 0..hidden {
                    row[inputs + i] = w_h[i * hidden + j];
                }
                bias[4 * j + q] =
                    b_in.as_ref().map_or(0.0, |b| b[j]) + b_h.as_ref().map_or(0.0, |b| b[j]);
            }
        }
        LstmLayer {
            inputs,
            hidden,
            stride,
            weights: Weights::F32(weights),
            bias,
            panels: OnceLock::new(),
        }
    }

    /// One step for every sequence: `xh` is `[batch, stride]` (input, previous hidden state,
    /// zeros), `cell` `[hidden, batch]` is updated in place, the new hidden state goes to `h_new`
    /// `[hidden, batch]`, `gates` is scratch of at least `4 * hidden * batch`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step(
        &self,
        kernel: Kernel,
        xh: &[f32],
        batch: usize,
        cell: &mut [f32],
        h_new: &mut [f32],
        gates: &mut [f32],
    ) {
        let units = block_rows(self.hidden, 1);
        let gates = &mut gates[..4 * self.hidden * batch];
        let h_new = &mut h_new[..self.hidden * batch];
        let work = 4 * self.hidden * self.stride * batch;
        let (gate_block, unit_block) = (4 * units * batch, units * batch);
        if let Some(panels) = packed(&self.panels, kernel, batch) {
            // gates[b * 4 hidden + 4j + q]: gate q of unit j for sequence b.
            panels.mul(batch, &xh[..batch * self.stride], gates, false);
            let gates = &*gates;
            let update = |(k, (cell, h_new)): (usize, (&mut [f32], &mut [f32]))| {
                let cells = cell
                    .chunks_exact_mut(batch)
                    .zip(h_new.chunks_exact_mut(batch));
                for (u, (cell, h)) in cells.enumerate() {
                    let j = k * units + u;
                    let bias = &self.bias[4 * j..4 * j + 4];
                    for b in 0..batch {
                        let g = &gates[(b * self.hidden + j) * 4..][..4];
                        let g = std::array::from_fn(|q| g[q] + bias[q]);
                        h[b] = cell_update(g, &mut cell[b]);
                    }
                }
            };
            if work < PARALLEL_WORK {
                cell.chunks_mut(unit_block)
                    .zip(h_new.chunks_mut(unit_block))
                    .enumerate()
                    .for_each(update);
            } else {
                cell.par_chunks_mut(unit_block)
                    .zip(h_new.par_chunks_mut(unit_block))
                    .enumerate()
                    .for_each(update);
            }
            return;
        }
        let run = |(k, ((gates, cell), h_new)): UnitBlock| {
            let first = 4 * k * units;
            let rows = gates.len() / batch;
            let w = self.weights.rows(first..first + rows, self.stride);
            affine(
                kernel,
                w,
                &self.bias[first..first + rows],
                xh,
                self.stride,
                batch,
                gates,
            );
            // gates[(4u + q) * batch + b]: gate q of the block's unit u for sequence b.
            for (u, (cell, h)) in cell
                .chunks_exact_mut(batch)
                .zip(h_new.chunks_exact_mut(batch))
                .enumerate()
            {
                let g = &gates[4 * u * batch..][..4 * batch];
                for b in 0..batch {
                    let g = std::array::from_fn(|q| g[q * batch + b]);
                    h[b] = cell_update(g, &mut cell[b]);
                }
            }
        };
        if work < PARALLEL_WORK {
            gates
                .chunks_mut(gate_block)
                .zip(cell.chunks_mut(unit_block))
                .zip(h_new.chunks_mut(unit_block))
                .enumerate()
                .for_each(run);
        } else {
            gates
                .par_chunks_mut(gate_block)
                .zip(cell.par_chunks_mut(unit_block))
                .zip(h_new.par_chunks_mut(unit_block))
                .enumerate()
                .for_each(run);
        }
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// A layer's panels where a step of `batch` sequences with `kernel` multiplies through them (the
/// portable kernel never does: it is the plain-Rust reference).
pub(super) fn packed(
    panels: &OnceLock<Option<Panels>>,
    kernel: Kernel,
    batch: usize,
) -> Option<&Panels> {
    if batch < PANEL_BATCH || kernel == Kernel::Portable {
        return None;
    }
    panels.get().and_then(Option::as_ref)
}

/// One unit's cell update from its gate pre-activations (input, forget, output, cell): the new
/// cell in place, the new hidden state returned.
#[inline(always)]
fn cell_update(g: [f32; 4], cell: &mut f32) -> f32 {
    let c = sigmoid(g[1]) * *cell + sigmoid(g[0]) * g[3].tanh();
    *cell = c;
    sigmoid(g[2]) * c.tanh()
}

/// Rows (or LSTM units) per parallel block: about eight blocks per thread, so that a thread slowed
/// by other work on its core is helped out, in whole tiles of `multiple` rows.
fn block_rows(rows: usize, multiple: usize) -> usize {
    let blocks = 8 * rayon::current_num_threads();
    let per_block = rows.div_ceil(blocks).max(16);
    per_block.div_ceil(multiple) * multiple
}
