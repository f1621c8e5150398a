//! The LSTM-3LR, the ERD and the DAE-LSTM run by hand: dense layers before a stack of LSTM
//! layers (the ERD's encoder), the stack, and dense layers after it (the read-out; the ERD's
//! decoder; the D-AE of a DAE-LSTM).

use burn::nn::Linear;

use super::kernel::Kernel;
use super::layers::{Dense, LstmLayer, packed};
use super::{add_rows, copy_rows, scatter};
use crate::model::next_pose::NextPose;

/// A next-pose predictor's layers, laid out for stepping.
#[derive(Clone, Debug)]
pub(super) struct Stack {
    pub(super) features: usize,
    pub(super) pre: Vec<Dense>,
    pub(super) lstm: Vec<LstmLayer>,
    pub(super) post: Vec<Dense>,
    /// The `post` layer whose output is added to the input pose: the read-out of a residual
    /// model (`Lstm3Config::residual`, `ErdConfig::residual`).
    residual: Option<usize>,
    /// The last layer's output is added to the input of this `post` layer: a residual D-AE's
    /// correction of the prediction it filters (`DaeConfig::residual`).
    filter_skip: Option<usize>,
}

/// One batch's recurrent state (h, c per LSTM layer) and scratch space for a [`Stack`].
#[derive(Clone, Debug)]
pub(super) struct Buffers {
    /// Inputs of the encoder layers, `[batch, stride]` each.
    pre: Vec<Vec<f32>>,
    /// Per LSTM layer `[batch, stride]`: this step's input, then the layer's hidden state (its
    /// output of the previous step), then zero padding.
    xh: Vec<Vec<f32>>,
    /// Per LSTM layer, the cell state `[hidden, batch]`.
    cell: Vec<Vec<f32>>,
    /// Inputs of the read-out layers, `[batch, stride]` each.
    post: Vec<Vec<f32>>,
    /// Layer outputs `[rows, batch]` before they are copied where they are read.
    scratch: Vec<f32>,
    /// Dense layers' panel products `[batch, rows]` (empty without panels).
    wide: Vec<f32>,
    /// A new hidden state `[hidden, batch]`.
    h_new: Vec<f32>,
}

impl Stack {
    /// Copies the weights out of a burn model. Dropout layers are inactive at inference and
    /// have no counterpart here.
    pub(super) fn from_model(model: &dyn NextPose) -> Stack {
        let layers = model.layers();
        let dense = |layers: &[(&Linear, bool)]| -> Vec<Dense> {
            layers
                .iter()
                .map(|&(linear, relu)| Dense::from_linear(linear, relu))
                .collect()
        };
        let (pre, post) = (dense(&layers.encoder), dense(&layers.decoder));
        let lstm: Vec<LstmLayer> = layers.stack.iter().map(LstmLayer::from_lstm).collect();
        assert!(!lstm.is_empty(), "a sequence model has LSTM layers");
        let features = pre.first().map_or(lstm[0].inputs, |d| d.inputs);
        // Each layer must read what the one below writes.
        let mut width = features;
        for d in &pre {
            assert_eq!(d.inputs, width, "encoder widths");
            width = d.outputs();
        }
        for l in &lstm {
            assert_eq!(l.inputs, width, "LSTM input widths");
            width = l.hidden;
        }
        for d in &post {
            assert_eq!(d.inputs, width, "read-out widths");
            width = d.outputs();
        }
        assert_eq!(
            width, features,
            "the model predicts a pose of its input's width"
        );
        Stack {
            features,
            pre,
            lstm,
            post,
            residual: layers.adds_pose,
            filter_skip: layers.filter_skip,
        }
    }

    /// Every dense layer and every LSTM layer.
    pub(super) fn layers_mut(&mut self) -> (Vec<&mut Dense>, Vec<&mut LstmLayer>) {
        let dense = self.pre.iter_mut().chain(&mut self.post).collect();
        (dense, self.lstm.iter_mut().collect())
    }

    /// Every dense layer and every LSTM layer.
    pub(super) fn layers(&self) -> (Vec<&Dense>, Vec<&LstmLayer>) {
        let dense = self.pre.iter().chain(&self.post).collect();
        (dense, self.lstm.iter().collect())
    }

    /// Zeroed buffers for `batch` sequences.
    pub(super) fn buffers(&self, batch: usize, kernel: Kernel) -> Buffers {
        let rows = (self.pre.iter().chain(&self.post))
            .map(Dense::outputs)
            .chain(self.lstm.iter().map(|l| 4 * l.hidden))
            .max()
            .unwrap_or(0);
        let hidden = self.lstm.iter().map(|l| l.hidden).max().unwrap_or(0);
        let panels = packed(&self.lstm[0].panels, kernel, batch).is_some();
        let each = |layers: &[Dense]| layers.iter().map(|d| vec![0.0; batch * d.stride]).collect();
        Buffers {
            pre: each(&self.pre),
            xh: self
                .lstm
                .iter()
                .map(|l| vec![0.0; batch * l.stride])
                .collect(),
            cell: self
                .lstm
                .iter()
                .map(|l| vec![0.0; l.hidden * batch])
                .collect(),
            post: each(&self.post),
            scratch: vec![0.0; rows * batch],
            wide: if panels {
                vec![0.0; rows * batch]
            } else {
                vec![]
            },
            h_new: vec![0.0; hidden * batch],
        }
    }

    /// The read-out after [`Self::observe`]: the predicted next poses into `output`.
    pub(super) fn read_out(
        &self,
        kernel: Kernel,
        state: &mut Buffers,
        batch: usize,
        input: &[f32],
        output: &mut [f32],
    ) {
        let Buffers {
            post,
            scratch,
            wide,
            ..
        } = state;
        let last = self.post.len() - 1;
        for (k, dense) in self.post.iter().enumerate() {
            dense.forward(kernel, &post[k], batch, scratch, wide);
            let rows = dense.outputs();
            if self.residual == Some(k) {
                add_rows(input, rows, self.features, scratch, batch);
            }
            if k == last {
                if let Some(i) = self.filter_skip {
                    add_rows(&post[i], rows, self.post[i].stride, scratch, batch);
                }
                scatter(scratch, rows, batch, output, rows, 0);
            } else {
                scatter(
                    scratch,
                    rows,
                    batch,
                    &mut post[k + 1],
                    self.post[k + 1].stride,
                    0,
                );
            }
        }
    }

    /// One frame up the encoder and the stack, to the read-out's input.
    pub(super) fn observe(&self, kernel: Kernel, state: &mut Buffers, batch: usize, input: &[f32]) {
        let Buffers {
            pre,
            xh,
            cell,
            post,
            scratch,
            wide,
            h_new,
        } = state;
        // The encoder (ERD), its last layer writing the first LSTM layer's input.
        if self.pre.is_empty() {
            copy_rows(input, self.features, &mut xh[0], self.lstm[0].stride, 0);
        } else {
            copy_rows(input, self.features, &mut pre[0], self.pre[0].stride, 0);
            for (k, dense) in self.pre.iter().enumerate() {
                dense.forward(kernel, &pre[k], batch, scratch, wide);
                let rows = dense.outputs();
                if k + 1 < self.pre.len() {
                    scatter(
                        scratch,
                        rows,
                        batch,
                        &mut pre[k + 1],
                        self.pre[k + 1].stride,
                        0,
                    );
                } else {
                    scatter(scratch, rows, batch, &mut xh[0], self.lstm[0].stride, 0);
                }
            }
        }
        // The stack: each layer's new hidden state is its own recurrent input next step and the
        // next layer's input now (the read-out's for the top layer).
        for (l, layer) in self.lstm.iter().enumerate() {
            let (this, above) = xh.split_at_mut(l + 1);
            let this = &mut this[l];
            layer.step(kernel, this, batch, &mut cell[l], h_new, scratch);
            let h = layer.hidden;
            scatter(h_new, h, batch, this, layer.stride, layer.inputs);
            match above.first_mut() {
                Some(next) => scatter(h_new, h, batch, next, self.lstm[l + 1].stride, 0),
                None => scatter(h_new, h, batch, &mut post[0], self.post[0].stride, 0),
            }
        }
    }
}

impl Buffers {
    /// Copies the recurrent state of sequences `rows` of a `batch` into `to`, packed as a batch
    /// of `rows.len()`: the hidden state rides in each layer's input row, the cell in a column.
    pub(super) fn gather(&self, batch: usize, rows: &[usize], to: &mut Buffers) {
        let k = rows.len();
        for (from, into) in self.xh.iter().zip(&mut to.xh) {
            let stride = from.len() / batch;
            for (q, &b) in rows.iter().enumerate() {
                into[q * stride..(q + 1) * stride]
                    .copy_from_slice(&from[b * stride..(b + 1) * stride]);
            }
        }
        for (from, into) in self.cell.iter().zip(&mut to.cell) {
            let hidden = from.len() / batch;
            for j in 0..hidden {
                for (q, &b) in rows.iter().enumerate() {
                    into[j * k + q] = from[j * batch + b];
                }
            }
        }
    }

    /// The inverse of [`Self::gather`]: `from`'s packed state back to sequences `rows`.
    pub(super) fn scatter_back(&mut self, batch: usize, rows: &[usize], from: &Buffers) {
        let k = rows.len();
        for (into, from) in self.xh.iter_mut().zip(&from.xh) {
            let stride = into.len() / batch;
            for (q, &b) in rows.iter().enumerate() {
                into[b * stride..(b + 1) * stride]
                    .copy_from_slice(&from[q * stride..(q + 1) * stride]);
            }
        }
        for (into, from) in self.cell.iter_mut().zip(&from.cell) {
            let hidden = into.len() / batch;
            for j in 0..hidden {
                for (q, &b) in rows.iter().enumerate() {
                    into[j * batch + b] = from[j * k + q];
                }
            }
        }
    }

    pub(super) fn all_mut(&mut self) -> impl Iterator<Item = &mut Vec<f32>> {
        (self.pre.iter_mut().chain(&mut self.xh))
            .chain(&mut self.cell)
            .chain(&mut self.post)
            .chain([&mut self.scratch, &mut self.wide, &mut self.h_new])
    }

    pub(super) fn floats(&self) -> usize {
        (self.pre.iter().chain(&self.xh))
            .chain(&self.cell)
            .chain(&self.post)
            .chain([&self.scratch, &self.wide, &self.h_new])
            .map(Vec::len)
            .sum()
    }

    pub(super) fn recurrent_floats(&self) -> usize {
        self.cell.iter().map(|c| 2 * c.len()).sum()
    }
}
