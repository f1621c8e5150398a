//! The S-RNN's graph run by hand: sixteen LSTMs that share weights by kind, three node encoders
//! and three read-outs ([`crate::model::srnn`]). Each LSTM keeps its own state; nodes and edges of
//! one kind read the same weights.

use super::kernel::Kernel;
use super::layers::{Dense, LstmLayer};
use super::scatter;
use crate::model::srnn::{EDGES, NODE_KIND, Srnn, TOUCHING};

/// Index of node `n`'s temporal edge LSTM state; the spatial edges' follow, then the nodes'.
const TEMPORAL: usize = 0;
const SPATIAL: usize = 5;
const NODE: usize = 11;

/// The S-RNN's weights, laid out for stepping.
#[derive(Clone, Debug)]
pub(super) struct Graph {
    pub(super) features: usize,
    /// Per node, the pose features it holds.
    nodes: Vec<Vec<usize>>,
    /// Per node kind, the padded width of its nodes.
    widths: Vec<usize>,
    /// Per kind: temporal edge, spatial edge, node encoder, node LSTM and read-out.
    pub(super) temporal: Vec<LstmLayer>,
    pub(super) spatial: Vec<LstmLayer>,
    pub(super) encoder: Vec<Dense>,
    pub(super) node: Vec<LstmLayer>,
    pub(super) output: Vec<Dense>,
    residual: bool,
}

/// One batch's recurrent state and scratch space for a [`Graph`].
#[derive(Clone, Debug)]
pub(super) struct Buffers {
    /// Per LSTM (temporal, spatial, node), `[batch, stride]`: this step's input, the previous
    /// hidden state, zeros.
    pub(super) xh: Vec<Vec<f32>>,
    /// Per LSTM, the cell state `[hidden, batch]`.
    pub(super) cell: Vec<Vec<f32>>,
    /// Per node, the encoder's input `[batch, stride]`: the node's features, its temporal
    /// edge's output, the sums of its two spatial edge kinds' outputs.
    encoder_in: Vec<Vec<f32>>,
    /// Per node, the read-out's input `[batch, stride]`.
    output_in: Vec<Vec<f32>>,
    scratch: Vec<f32>,
    wide: Vec<f32>,
    h_new: Vec<f32>,
}

impl Graph {
    pub(super) fn from_srnn(model: &Srnn) -> Graph {
        let g = model.graph();
        let lstms = |l: &[burn::nn::Lstm]| l.iter().map(LstmLayer::from_lstm).collect();
        let dense =
            |l: &[burn::nn::Linear], relu| l.iter().map(|d| Dense::from_linear(d, relu)).collect();
        Graph {
            features: g.nodes.iter().map(Vec::len).sum(),
            nodes: g.nodes.to_vec(),
            widths: g.widths.to_vec(),
            temporal: lstms(g.temporal),
            spatial: lstms(g.spatial),
            encoder: dense(g.encoder, true),
            node: lstms(g.node),
            output: dense(g.output, false),
            residual: g.residual,
        }
    }

    /// Every dense layer and every LSTM, for conversions and byte counts.
    pub(super) fn layers_mut(&mut self) -> (Vec<&mut Dense>, Vec<&mut LstmLayer>) {
        let dense = self.encoder.iter_mut().chain(&mut self.output).collect();
        let lstm = (self.temporal.iter_mut().chain(&mut self.spatial))
            .chain(&mut self.node)
            .collect();
        (dense, lstm)
    }

    /// Every dense layer and every LSTM.
    pub(super) fn layers(&self) -> (Vec<&Dense>, Vec<&LstmLayer>) {
        let dense = self.encoder.iter().chain(&self.output).collect();
        let lstm = (self.temporal.iter().chain(&self.spatial))
            .chain(&self.node)
            .collect();
        (dense, lstm)
    }

    /// The LSTM whose weights state `i` runs through.
    fn lstm(&self, i: usize) -> &LstmLayer {
        match i {
            TEMPORAL..SPATIAL => &self.temporal[NODE_KIND[i]],
            SPATIAL..NODE => &self.spatial[EDGES[i - SPATIAL].2],
            _ => &self.node[NODE_KIND[i - NODE]],
        }
    }

    pub(super) fn buffers(&self, batch: usize) -> Buffers {
        let (dense, lstm) = self.layers();
        let rows = (dense.iter().map(|d| d.outputs()))
            .chain(lstm.iter().map(|l| 4 * l.hidden))
            .max()
            .unwrap_or(0);
        let hidden = lstm.iter().map(|l| l.hidden).max().unwrap_or(0);
        let per_node = |layers: &[Dense]| -> Vec<Vec<f32>> {
            (0..5)
                .map(|n| vec![0.0; batch * layers[NODE_KIND[n]].stride])
                .collect()
        };
        let any_panels = dense.iter().any(|d| d.panels.get().is_some());
        Buffers {
            xh: (0..16)
                .map(|i| vec![0.0; batch * self.lstm(i).stride])
                .collect(),
            cell: (0..16)
                .map(|i| vec![0.0; batch * self.lstm(i).hidden])
                .collect(),
            encoder_in: per_node(&self.encoder),
            output_in: per_node(&self.output),
            scratch: vec![0.0; rows * batch],
            wide: if any_panels {
                vec![0.0; rows * batch]
            } else {
                vec![]
            },
            h_new: vec![0.0; hidden * batch],
        }
    }

    /// One frame for every sequence, up to the node LSTMs; `output`, when given, receives the
    /// predicted poses.
    pub(super) fn step(
        &self,
        kernel: Kernel,
        b: &mut Buffers,
        batch: usize,
        input: &[f32],
        output: Option<&mut [f32]>,
    ) {
        let f = self.features;
        // Node n's features, zero-padded to its kind's width, at column `offset` of `dst`.
        let gather = |n: usize, dst: &mut [f32], stride: usize, offset: usize| {
            for (x, d) in input.chunks_exact(f).zip(dst.chunks_exact_mut(stride)) {
                for (slot, &k) in d[offset..].iter_mut().zip(&self.nodes[n]) {
                    *slot = x[k];
                }
            }
        };
        // Where the temporal edge's output starts in node n's encoder input.
        let edge = |n: usize| self.widths[NODE_KIND[n]];
        let hidden = self.temporal[0].hidden;
        // One LSTM state's step: its new hidden state is left in `h_new`, and copied back as its
        // own recurrent input.
        let run = |i: usize, b: &mut Buffers| {
            let layer = self.lstm(i);
            layer.step(
                kernel,
                &b.xh[i],
                batch,
                &mut b.cell[i],
                &mut b.h_new,
                &mut b.scratch,
            );
            let (h, stride, inputs) = (layer.hidden, layer.stride, layer.inputs);
            scatter(&b.h_new, h, batch, &mut b.xh[i], stride, inputs);
        };
        for (n, &kind) in NODE_KIND.iter().enumerate() {
            let stride = self.encoder[kind].stride;
            gather(n, &mut b.encoder_in[n], stride, 0);
            // The edge sums are accumulated below.
            let sums = edge(n) + hidden..edge(n) + 3 * hidden;
            for row in b.encoder_in[n].chunks_exact_mut(stride) {
                row[sums.clone()].fill(0.0);
            }
            let lstm_stride = self.lstm(TEMPORAL + n).stride;
            gather(n, &mut b.xh[TEMPORAL + n], lstm_stride, 0);
            run(TEMPORAL + n, b);
            scatter(
                &b.h_new,
                hidden,
                batch,
                &mut b.encoder_in[n],
                stride,
                edge(n),
            );
        }
        for (e, &(a, c, kind)) in EDGES.iter().enumerate() {
            let i = SPATIAL + e;
            let stride = self.lstm(i).stride;
            gather(a, &mut b.xh[i], stride, 0);
            gather(c, &mut b.xh[i], stride, edge(a));
            run(i, b);
            for n in [a, c] {
                let slot = TOUCHING[NODE_KIND[n]]
                    .iter()
                    .position(|&k| k == kind)
                    .expect("an edge touches its nodes' kinds");
                let offset = edge(n) + hidden * (1 + slot);
                let stride = self.encoder[NODE_KIND[n]].stride;
                add_scatter(
                    &b.h_new,
                    hidden,
                    batch,
                    &mut b.encoder_in[n],
                    stride,
                    offset,
                );
            }
        }
        for (n, &kind) in NODE_KIND.iter().enumerate() {
            let i = NODE + n;
            let encoder = &self.encoder[kind];
            encoder.forward(kernel, &b.encoder_in[n], batch, &mut b.scratch, &mut b.wide);
            let stride = self.lstm(i).stride;
            scatter(
                &b.scratch,
                encoder.outputs(),
                batch,
                &mut b.xh[i],
                stride,
                0,
            );
            run(i, b);
            let node_hidden = self.node[kind].hidden;
            let stride = self.output[kind].stride;
            scatter(&b.h_new, node_hidden, batch, &mut b.output_in[n], stride, 0);
        }
        let Some(output) = output else { return };
        for (n, &kind) in NODE_KIND.iter().enumerate() {
            let out = &self.output[kind];
            out.forward(kernel, &b.output_in[n], batch, &mut b.scratch, &mut b.wide);
            for (r, &k) in self.nodes[n].iter().enumerate() {
                for s in 0..batch {
                    let base = if self.residual { input[s * f + k] } else { 0.0 };
                    output[s * f + k] = base + b.scratch[r * batch + s];
                }
            }
        }
    }
}

impl Buffers {
    pub(super) fn all_mut(&mut self) -> impl Iterator<Item = &mut Vec<f32>> {
        (self.xh.iter_mut().chain(&mut self.cell))
            .chain(&mut self.encoder_in)
            .chain(&mut self.output_in)
            .chain([&mut self.scratch, &mut self.wide, &mut self.h_new])
    }

    pub(super) fn floats(&self) -> usize {
        (self.xh.iter().chain(&self.cell))
            .chain(&self.encoder_in)
            .chain(&self.output_in)
            .chain([&self.scratch, &self.wide, &self.h_new])
            .map(Vec::len)
            .sum()
    }

    pub(super) fn recurrent_floats(&self) -> usize {
        self.cell.iter().map(|c| 2 * c.len()).sum()
    }
}

/// Adds `src` `[rows, batch]` into columns `offset..offset + rows` of `dst` `[batch, stride]`.
fn add_scatter(
    src: &[f32],
    rows: usize,
    batch: usize,
    dst: &mut [f32],
    stride: usize,
    offset: usize,
) {
    for (s, dst) in dst.chunks_exact_mut(stride).take(batch).enumerate() {
        for (r, d) in dst[offset..offset + rows].iter_mut().enumerate() {
            *d += src[r * batch + s];
        }
    }
}
