//! A hand-written inference engine for rollouts. It holds the weights of a trained next-pose
//! predictor as plain arrays (`f32`, bf16 or int8) and steps a whole batch of sequences one frame
//! at a time, without burn and without allocating.
//!
//! burn's CPU backend allocates tensors on every step, and its skinny matrix-vector path runs on
//! one thread (docs/architecture.md, the probe notes). A game engine wants a `step()` that
//! allocates nothing. So this module copies the weights out once ([`Engine::from_model`]). An
//! [`EngineState`], made for one batch size, keeps the recurrent state and every scratch buffer.
//!
//! The module's files, one job each:
//! - `weights`: how a matrix is stored ([`Precision`]: f32, bf16 or int8).
//! - `layers`: the dense and LSTM layers and their steps.
//! - `kernel`: the choice of kernel, the portable tile and the loops around the tiles.
//! - `x86`: the AVX2 + FMA tile and the AVX-512 int8 rows, in intrinsics.
//! - `stack`: the LSTM-3LR, ERD and DAE-LSTM: dense layers, an LSTM stack, dense layers.
//! - `graph`: the S-RNN's sixteen LSTMs, which share weights by kind.
//! - this file: [`Engine`], [`EngineState`] and the copies between layers.
//!
//! **Layout.** It is chosen for one streaming pass over the weights per step.
//! - **LSTM layer**: the input->4h and hidden->4h transforms are fused into one row-major matrix
//!   `[4h, in + h]` and one bias (the two burn biases added). Rows are padded with zeros to a
//!   multiple of 8. They are ordered unit by unit: the four gates of unit `j` are rows
//!   `4j..4j + 4`, in burn's order (input, forget, output, cell). So a thread that owns a block of
//!   units reads those rows once against the concatenated `[x; h]` of every sequence of the batch,
//!   and updates its units' cells at once. The state keeps each layer's `[x; h]` and its cell,
//!   `[h, batch]`. The input part of `[x; h]` is overwritten every step. The hidden part is the
//!   layer's previous output.
//! - **Dense layer** (ERD encoder and decoder, read-outs, D-AE): a row-major `[out, in]` matrix,
//!   the transpose of burn's `[d_input, d_output]`. ReLU is fused where the model has one.
//!
//! **Threads.** Row blocks are spread over threads with rayon when a layer is large enough to pay
//! for it. Each dot product is computed by one thread, in a fixed order. So results do not depend
//! on the number of threads.
//!
//! **Kernels.** The kernel tile reads four weight rows against two sequences at a time, eight
//! lanes wide, so each load feeds several multiply-adds. There are two compilations of it
//! (`Kernel`):
//! - **AVX2 + FMA**, chosen at run time on x86-64 CPUs that have them (no `target-cpu` flag
//!   needed). It is written with `std::arch` intrinsics behind one `unsafe` call. The call's
//!   safety is the feature detection.
//! - **Portable** Rust for every other CPU. It keeps eight independent accumulators per dot
//!   product, so that the compiler may vectorise without reordering a sum. Auto-vectorising that
//!   code inside a `#[target_feature]` function gave 128-bit or scalar code depending on inlining.
//!   Hence the intrinsics. `DAELSTM_ENGINE_KERNEL=portable` forces it, for comparisons.
//!
//! **Panels.** From four sequences on (`PANEL_BATCH`), a step is bound by arithmetic rather than
//! by streaming the weights. There, on CPUs with AVX-512, or AVX2 and FMA, every layer multiplies
//! through `crate::panels` instead. The panels are the same matrices packed into column panels,
//! as f32 values (rounded weights widened back): a second copy of the weights. They are made once,
//! with the first [`EngineState`] of such a batch. Their register tile is 8 sequences by 48 rows
//! on AVX-512: 24 multiply-adds per 11 loads, where the row tile does 8 per 6. On AVX2 it is 6
//! sequences by 16 rows: 12 per 8.
//!
//! **Precision** ([`Precision`], chosen with [`Engine::from_model_with`]). The weight matrices are
//! stored in one of three ways:
//! - `f32`, the default.
//! - bfloat16: the upper 16 bits of the f32, rounded to nearest even. That keeps 8 significant
//!   bits: a relative error of at most 2^-8 per weight.
//! - int8, with one f32 scale per row. The error is at most half the row's largest weight / 127.
//!
//! Both kernels are generic over the stored element (`Weight`). They widen it to f32 as they load
//! it and accumulate in f32. bf16 widens by a shift left by 16. int8 widens by sign extension and
//! conversion, and the row's scale is applied to its dot product. Biases, state and activations
//! stay f32. At batch 1 a step streams the weights once, so fewer bytes give more frames per
//! second. The tests check that bf16 and int8 outputs stay close to f32's.
//!
//! Speeds, and how far each precision's outputs are from f32's, are measured in
//! `docs/performance.md`.
//!
//! **Allocation.** [`Engine::step`] allocates nothing itself. Called from a thread of a rayon pool
//! (e.g. inside `ThreadPool::install`), nothing under it allocates either (tested). That holds once
//! each of the pool's threads has stolen work once: a thread's first steal allocates
//! crossbeam-epoch's per-thread record, once per thread. Called from a thread outside every pool,
//! while a layer is large enough to be split, rayon hands each layer to the global pool through its
//! injector queue. That queue allocates a block every 63 hand-overs. Run the rollout loop inside a
//! pool to avoid it.

use burn::prelude::*;

use std::sync::OnceLock;

use crate::model::next_pose::NextPose;
use crate::model::srnn::Srnn;

mod graph;
mod kernel;
mod layers;
mod stack;
#[cfg(test)]
mod tests;
mod weights;
#[cfg(target_arch = "x86_64")]
mod x86;

pub use weights::Precision;

use kernel::Kernel;
use weights::Weights;

/// Lanes of the vector accumulators; rows are padded to a multiple of this.
const LANES: usize = 8;

/// Weight rows a kernel tile reads at once (the four gates of one LSTM unit).
const TILE_ROWS: usize = 4;

/// Batches from which layers multiply through [`Panels`](crate::panels::Panels) (bound by
/// arithmetic, where the panel tile does 1.6 times the multiply-adds per load) rather than the row
/// tile (bound by streaming the weights, as at batch 1).
const PANEL_BATCH: usize = 4;

/// `n` rounded up to a whole number of lanes.
fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// A tensor's values, row-major in its logical shape.
fn values<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
    tensor
        .into_data()
        .try_into_vec::<f32>()
        .expect("model weights are f32")
}

/// Copies `src` `[rows, batch]` into columns `offset..offset + rows` of `dst` `[batch, stride]`.
fn scatter(src: &[f32], rows: usize, batch: usize, dst: &mut [f32], stride: usize, offset: usize) {
    for (b, dst) in dst.chunks_exact_mut(stride).take(batch).enumerate() {
        for (r, d) in dst[offset..offset + rows].iter_mut().enumerate() {
            *d = src[r * batch + b];
        }
    }
}

/// Adds the first `rows` columns of `src` `[batch, stride]` to `dst` `[rows, batch]`: the
/// transpose of [`scatter`], for the residual connections.
fn add_rows(src: &[f32], rows: usize, stride: usize, dst: &mut [f32], batch: usize) {
    for (b, src) in src.chunks_exact(stride).take(batch).enumerate() {
        for (r, &x) in src[..rows].iter().enumerate() {
            dst[r * batch + b] += x;
        }
    }
}

/// Copies `src` `[batch, width]` into columns `offset..offset + width` of `dst` `[batch, stride]`.
fn copy_rows(src: &[f32], width: usize, dst: &mut [f32], stride: usize, offset: usize) {
    for (s, d) in src.chunks_exact(width).zip(dst.chunks_exact_mut(stride)) {
        d[offset..offset + width].copy_from_slice(s);
    }
}

/// The weights of a trained predictor as plain f32, bf16 or int8 arrays laid out for stepping.
#[derive(Clone, Debug)]
pub struct Engine {
    net: Net,
    kernel: Kernel,
    precision: Precision,
}

/// How the layers connect.
#[derive(Clone, Debug)]
enum Net {
    /// A stack of LSTM layers between dense layers.
    Stack(stack::Stack),
    /// The S-RNN's graph.
    Graph(Box<graph::Graph>),
}

impl Engine {
    /// Copies the weights out of a burn model (an LSTM-3LR, an ERD, or a DAE-LSTM, whose D-AE
    /// filters each prediction), as f32. Dropout layers are inactive at inference and have no
    /// counterpart here.
    pub fn from_model(model: &dyn NextPose) -> Engine {
        Engine::from_model_with(model, Precision::F32)
    }

    /// [`Self::from_model`] with the weight matrices stored in `precision`.
    pub fn from_model_with(model: &dyn NextPose, precision: Precision) -> Engine {
        Engine::new(Net::Stack(stack::Stack::from_model(model))).with_precision(precision)
    }

    /// Copies the weights out of an S-RNN, as f32.
    pub fn from_srnn(model: &Srnn) -> Engine {
        Engine::new(Net::Graph(Box::new(graph::Graph::from_srnn(model))))
    }

    fn new(net: Net) -> Engine {
        Engine {
            net,
            kernel: Kernel::detect(),
            precision: Precision::F32,
        }
    }

    /// Every dense and LSTM layer's weights with their row length, and its panels.
    fn weights_mut(
        &mut self,
    ) -> Vec<(
        &mut Weights,
        usize,
        &mut OnceLock<Option<crate::panels::Panels>>,
    )> {
        let (dense, lstm) = match &mut self.net {
            Net::Stack(s) => s.layers_mut(),
            Net::Graph(g) => g.layers_mut(),
        };
        let dense = dense
            .into_iter()
            .map(|d| (&mut d.weights, d.stride, &mut d.panels));
        let lstm = lstm
            .into_iter()
            .map(|l| (&mut l.weights, l.stride, &mut l.panels));
        dense.chain(lstm).collect()
    }

    /// The same engine with its weight matrices stored in `precision`. From f32 to bf16 each
    /// weight is rounded to nearest even, to int8 each row is quantised (as
    /// [`Self::from_model_with`] does); back to f32 the rounded weights are kept, widened.
    pub fn with_precision(mut self, precision: Precision) -> Engine {
        for (weights, stride, panels) in self.weights_mut() {
            weights.convert(precision, stride);
            *panels = OnceLock::new();
        }
        self.precision = precision;
        self
    }

    /// The element type of the weight matrices.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Features per pose (input and output width).
    pub fn features(&self) -> usize {
        match &self.net {
            Net::Stack(s) => s.features,
            Net::Graph(g) => g.features,
        }
    }

    /// Bytes of weights read per step (for bandwidth figures): every matrix, with its row
    /// padding, in the engine's [`Precision`], and every bias (f32).
    pub fn weight_bytes(&self) -> usize {
        let (dense, lstm) = match &self.net {
            Net::Stack(s) => s.layers(),
            Net::Graph(g) => g.layers(),
        };
        let layer = |weights: &Weights, bias: &[f32]| weights.bytes() + size_of_val(bias);
        dense
            .iter()
            .map(|d| layer(&d.weights, &d.bias))
            .sum::<usize>()
            + lstm
                .iter()
                .map(|l| layer(&l.weights, &l.bias))
                .sum::<usize>()
    }

    /// Fresh zeroed recurrent state and scratch buffers for `batch` sequences.
    pub fn state(&self, batch: usize) -> EngineState {
        assert!(batch > 0, "a batch of at least one sequence");
        if batch >= PANEL_BATCH && self.kernel != Kernel::Portable {
            let (dense, lstm) = match &self.net {
                Net::Stack(s) => s.layers(),
                Net::Graph(g) => g.layers(),
            };
            for d in dense {
                d.panels
                    .get_or_init(|| d.weights.panels(d.outputs(), d.stride));
            }
            for l in lstm {
                l.panels
                    .get_or_init(|| l.weights.panels(4 * l.hidden, l.stride));
            }
        }
        let buffers = match &self.net {
            Net::Stack(s) => Buffers::Stack(s.buffers(batch, self.kernel)),
            Net::Graph(g) => Buffers::Graph(g.buffers(batch)),
        };
        EngineState { batch, buffers }
    }

    /// Advances every sequence of the batch by one frame: `input` is `[batch * features]`
    /// (row-major, one pose per sequence), `output` receives the predicted next poses (filtered by
    /// the D-AE for a DAE-LSTM). Allocates nothing (see the module docs for rayon's part).
    pub fn step(&self, state: &mut EngineState, input: &[f32], output: &mut [f32]) {
        let batch = state.batch;
        assert_eq!(
            output.len(),
            batch * self.features(),
            "output is [batch * features]"
        );
        self.check_input(state, input);
        match (&self.net, &mut state.buffers) {
            (Net::Stack(s), Buffers::Stack(b)) => {
                s.observe(self.kernel, b, batch, input);
                s.read_out(self.kernel, b, batch, input, output);
            }
            (Net::Graph(g), Buffers::Graph(b)) => {
                g.step(self.kernel, b, batch, input, Some(output))
            }
            _ => panic!("a state made by another engine"),
        }
    }

    /// Whether [`Self::step_rows`] can step some sequences alone: all but the S-RNN.
    pub fn steps_rows(&self) -> bool {
        matches!(self.net, Net::Stack(_))
    }

    /// Advances only sequences `rows` of `state` (distinct, each below its batch) by one frame,
    /// as [`Self::step`] would; the others keep their state. `input` and `output` hold one pose
    /// per listed sequence, in order. `spare` is any state of this engine for at least
    /// `rows.len()` sequences; its contents are overwritten. Returns false, stepping nothing, for
    /// the S-RNN, whose graph keeps its state in other buffers. Allocates nothing.
    pub fn step_rows(
        &self,
        state: &mut EngineState,
        spare: &mut EngineState,
        rows: &[usize],
        input: &[f32],
        output: &mut [f32],
    ) -> bool {
        let (k, f) = (rows.len(), self.features());
        assert!(
            k <= spare.batch,
            "the spare state holds {} sequences",
            spare.batch
        );
        assert!(
            rows.iter().all(|&b| b < state.batch),
            "a row past the batch"
        );
        assert_eq!(
            (input.len(), output.len()),
            (k * f, k * f),
            "one pose per row"
        );
        let (Net::Stack(s), Buffers::Stack(all), Buffers::Stack(packed)) =
            (&self.net, &mut state.buffers, &mut spare.buffers)
        else {
            return false;
        };
        // The layers read `k` packed sequences from the front of `spare`'s buffers.
        all.gather(state.batch, rows, packed);
        s.observe(self.kernel, packed, k, input);
        s.read_out(self.kernel, packed, k, input, output);
        all.scatter_back(state.batch, rows, packed);
        true
    }

    /// Advances every sequence by one frame like [`Self::step`], without computing the prediction
    /// (no read-out, no D-AE): the cheap way to prime the state on seed frames whose predictions
    /// are not needed. Allocates nothing.
    pub fn observe(&self, state: &mut EngineState, input: &[f32]) {
        let batch = state.batch;
        self.check_input(state, input);
        match (&self.net, &mut state.buffers) {
            (Net::Stack(s), Buffers::Stack(b)) => s.observe(self.kernel, b, batch, input),
            (Net::Graph(g), Buffers::Graph(b)) => g.step(self.kernel, b, batch, input, None),
            _ => panic!("a state made by another engine"),
        }
    }

    fn check_input(&self, state: &EngineState, input: &[f32]) {
        assert_eq!(
            input.len(),
            state.batch * self.features(),
            "input is [batch * features]"
        );
    }
}

/// Recurrent state plus preallocated scratch for one batch size, made by [`Engine::state`].
#[derive(Clone, Debug)]
pub struct EngineState {
    batch: usize,
    buffers: Buffers,
}

/// A state's buffers, as its engine's layers need them.
#[derive(Clone, Debug)]
enum Buffers {
    Stack(stack::Buffers),
    Graph(graph::Buffers),
}

impl EngineState {
    /// Sequences in the batch.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// Bytes of every buffer: the recurrent state and a step's scratch space.
    pub fn bytes(&self) -> usize {
        let floats = match &self.buffers {
            Buffers::Stack(b) => b.floats(),
            Buffers::Graph(b) => b.floats(),
        };
        floats * size_of::<f32>()
    }

    /// Bytes of the recurrent state alone: each LSTM's hidden and cell state.
    pub fn recurrent_bytes(&self) -> usize {
        let floats = match &self.buffers {
            Buffers::Stack(b) => b.recurrent_floats(),
            Buffers::Graph(b) => b.recurrent_floats(),
        };
        floats * size_of::<f32>()
    }

    /// Zeroes the recurrent state (and every buffer): the next step starts fresh sequences.
    pub fn reset(&mut self) {
        match &mut self.buffers {
            Buffers::Stack(b) => b.all_mut().for_each(|v| v.fill(0.0)),
            Buffers::Graph(b) => b.all_mut().for_each(|v| v.fill(0.0)),
        }
    }
}
