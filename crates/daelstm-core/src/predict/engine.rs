//! A hand-written inference engine for rollouts: the weights of a trained next-pose predictor as
//! plain `f32` (or `bf16`) arrays, stepped one frame at a time for a whole batch of sequences,
//! without burn and without allocating.
//!
//! burn's CPU backend allocates tensors on every step and its skinny matrix-vector path runs on one
//! thread (docs/architecture.md, the probe notes). A game engine wants a `step()` that allocates
//! nothing, so this module copies the weights out once ([`Engine::from_model`]) and keeps the
//! recurrent state and every scratch buffer in an [`EngineState`] made for one batch size.
//!
//! Layout, chosen for one streaming pass over the weights per step:
//! - **LSTM layer**: the input->4h and hidden->4h transforms fused into one row-major matrix
//!   `[4h, in + h]` (rows padded to a multiple of 8 with zeros) and one bias (the two burn biases
//!   added). Its rows are ordered unit by unit, the four gates of unit `j` (burn's order: input,
//!   forget, output, cell) in rows `4j..4j + 4`, so that a thread that owns a block of units reads
//!   those rows once against the concatenated `[x; h]` of every sequence of the batch and updates
//!   its units' cells at once. The state keeps each layer's `[x; h]` (the input part overwritten
//!   every step, the hidden part the layer's previous output) and its cell, `[h, batch]`.
//! - **Dense layer** (ERD encoder and decoder, read-outs, D-AE): a row-major `[out, in]` matrix,
//!   the transpose of burn's `[d_input, d_output]`, with ReLU fused where the model has one.
//!
//! Row blocks are spread over threads with rayon when a layer is large enough to pay for it; each
//! dot product is computed by one thread, in a fixed order, so results do not depend on the number
//! of threads. The kernel tile reads four weight rows against two sequences at a time (each load
//! feeds several multiply-adds), eight lanes wide. Two compilations of it (`Kernel`):
//! - **AVX2 + FMA**, chosen at run time on x86-64 CPUs that have them (no `target-cpu` flag
//!   needed), written with `std::arch` intrinsics behind one `unsafe` call whose safety is the
//!   feature detection. Measured on the 2-core dev VM: 1.5-1.8x the portable tile's rollout
//!   throughput at batch 16 (compute-bound); at batch 1 (bandwidth-bound) about the same.
//! - **Portable** Rust for every other CPU: eight independent accumulators per dot product, so
//!   that the compiler may vectorise without reordering a sum. (Auto-vectorising that code inside
//!   a `#[target_feature]` function gave 128-bit or scalar code depending on inlining, hence the
//!   intrinsics.) `DAELSTM_ENGINE_KERNEL=portable` forces it, for comparisons.
//!
//! From four sequences on (`PANEL_BATCH`), a step is bound by arithmetic rather than by streaming the
//! weights, and on CPUs with AVX-512, or AVX2 and FMA, every layer multiplies through
//! `crate::panels` instead: the same matrices packed into column panels (once, with the first
//! [`EngineState`] of such a batch; f32 values, the bf16 ones widened: a second copy of the
//! weights), a register tile of 8 sequences by 48 rows (AVX-512) that does 24 multiply-adds per
//! 11 loads where the row tile does 8 per 6, or of 6 sequences by 16 rows (AVX2), 12 per 8.
//!
//! **Precision** ([`Precision`], chosen with [`Engine::from_model_with`]): the weight matrices are
//! stored as `f32` (the default), as bfloat16 (the upper 16 bits of the f32 rounded to nearest
//! even: 8 significant bits, a relative error of at most 2^-8 per weight), or as int8 with one
//! f32 scale per row (an error of at most half the row's largest weight / 127). Both kernels are
//! generic over the stored element (`Weight`) and widen it to f32 as they load it (bf16: a shift
//! left by 16; int8: sign extension and conversion, the row's scale applied to its dot product),
//! accumulating in f32; biases, state and activations stay f32. At batch 1 a step streams the
//! weights once, so fewer bytes are more frames per second; bf16's outputs differ from f32's by
//! 1e-4 to 2e-4 on small random models, int8's by about 1e-3 (tested).
//!
//! **Allocation**: [`Engine::step`] allocates nothing itself, and called from a thread of a rayon
//! pool (e.g. inside `ThreadPool::install`) nothing under it allocates either (tested), once each
//! of the pool's threads has stolen work once (a thread's first steal allocates about 2.3 KB,
//! once per thread: the size of crossbeam-epoch's per-thread record). Called from a thread outside every
//! pool while a layer is large enough to be split, rayon hands each layer to the global pool
//! through its injector queue, which allocates a block every 63 hand-overs (measured: about one
//! allocation per ten steps of a small DAE-LSTM); run the rollout loop inside a pool to avoid it.

use burn::nn::activation::Activation;
use burn::nn::{Linear, Lstm};
use burn::prelude::*;
use rayon::prelude::*;

use std::sync::OnceLock;

use super::SequenceModel;
use crate::error::{Error, Result};
use crate::panels::Panels;

/// Lanes of the vector accumulators; rows are padded to a multiple of this.
const LANES: usize = 8;

/// Weight rows a kernel tile reads at once (the four gates of one LSTM unit).
const TILE_ROWS: usize = 4;

/// Weight rows the tile reads at once for a single sequence: with one input there are only `R`
/// accumulators, and eight independent multiply-add chains hide the instruction's latency where
/// four leave it waiting (still within AVX2's 16 registers).
const SINGLE_ROWS: usize = 8;

/// Sequences of the batch a kernel tile reads at once.
const TILE_BATCH: usize = 2;

/// Multiply-adds below which a layer runs on the calling thread: splitting smaller layers costs
/// more in wake-ups than it saves.
const PARALLEL_WORK: usize = 1 << 16;

/// Batches from which layers multiply through [`Panels`] (bound by arithmetic, where the panel
/// tile does 1.6 times the multiply-adds per load) rather than the row tile (bound by streaming
/// the weights, as at batch 1).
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

/// The element type the engine stores its weight matrices in (biases, state and activations are
/// always f32). Parsed from and written as `f32` and `bf16`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Precision {
    /// 32-bit floats: the trained weights exactly.
    #[default]
    F32,
    /// bfloat16, each weight rounded to 8 significant bits (relative error at most 2^-8): half the
    /// bytes read per step, so up to twice the frames per second where a step is bound by memory
    /// bandwidth (batch 1).
    Bf16,
    /// 8-bit integers, one scale per weight row (symmetric: `w = scale * q`, `q` in -127..=127,
    /// `scale` the row's largest `|w|` over 127): a quarter of f32's bytes per step. Each weight
    /// is off by at most half its row's scale, an error relative to the row's largest weight
    /// rather than to the weight itself, so larger than bf16's.
    Int8,
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::Bf16 => "bf16",
            Precision::Int8 => "int8",
        })
    }
}

impl std::str::FromStr for Precision {
    type Err = Error;

    fn from_str(s: &str) -> Result<Precision> {
        match s {
            "f32" => Ok(Precision::F32),
            "bf16" => Ok(Precision::Bf16),
            "int8" => Ok(Precision::Int8),
            _ => Err(Error::invalid(
                "precision",
                format!("{s:?}: expected f32, bf16 or int8"),
            )),
        }
    }
}

/// A bfloat16: the upper half of an f32's bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(transparent)]
struct Bf16(u16);

impl Bf16 {
    /// `v` rounded to the nearest bfloat16, ties to even (NaN stays a NaN).
    fn from_f32(v: f32) -> Bf16 {
        let bits = v.to_bits();
        if v.is_nan() {
            // Truncating could clear every mantissa bit (an infinity): keep it a quiet NaN.
            return Bf16((bits >> 16) as u16 | 0x40);
        }
        // Adding just under half the dropped part's unit (plus one when the kept part is odd)
        // carries into the kept bits exactly when rounding up is nearest (or the tie's even
        // choice); a carry out of the mantissa bumps the exponent, which is also right (up to
        // infinity). Cannot overflow: the largest finite f32 pattern is 0xff7f_ffff.
        let round = 0x7fff + ((bits >> 16) & 1);
        Bf16((bits.wrapping_add(round) >> 16) as u16)
    }
}

/// An element of the weight matrices: stored as `Self`, widened to f32 by the kernels as they
/// read it.
trait Weight: Copy + Send + Sync {
    /// The weight as an f32 (exact).
    fn widen(self) -> f32;

    /// Eight weights widened into the lanes of an AVX register.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA (call it only where an [`x86::Avx2Fma`] exists).
    #[cfg(target_arch = "x86_64")]
    unsafe fn load_avx2(w: &[Self; LANES]) -> std::arch::x86_64::__m256;
}

impl Weight for f32 {
    #[inline(always)]
    fn widen(self) -> f32 {
        self
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn load_avx2(w: &[f32; LANES]) -> std::arch::x86_64::__m256 {
        x86::load(w)
    }
}

impl Weight for Bf16 {
    #[inline(always)]
    fn widen(self) -> f32 {
        f32::from_bits(u32::from(self.0) << 16)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn load_avx2(w: &[Bf16; LANES]) -> std::arch::x86_64::__m256 {
        x86::load_bf16(w)
    }
}

impl Weight for i8 {
    #[inline(always)]
    fn widen(self) -> f32 {
        f32::from(self)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn load_avx2(w: &[i8; LANES]) -> std::arch::x86_64::__m256 {
        x86::load_i8(w)
    }
}

/// A weight matrix's values, in the engine's precision.
#[derive(Clone, Debug)]
enum Weights {
    F32(Vec<f32>),
    Bf16(Vec<Bf16>),
    /// `[rows, stride]` integers and one scale per row ([`Precision::Int8`]).
    Int8(Vec<i8>, Vec<f32>),
}

/// Rows of a [`Weights`] matrix (int8: with their scales).
#[derive(Clone, Copy)]
enum Rows<'a> {
    F32(&'a [f32]),
    Bf16(&'a [Bf16]),
    Int8(&'a [i8], &'a [f32]),
}

/// Rows of `stride` weights quantised to int8 with one scale each (see [`Precision::Int8`]).
fn quantise(w: &[f32], stride: usize) -> (Vec<i8>, Vec<f32>) {
    let scales: Vec<f32> = w
        .chunks_exact(stride)
        .map(|row| row.iter().fold(0.0f32, |m, v| m.max(v.abs())) / 127.0)
        .collect();
    let q = w
        .chunks_exact(stride)
        .zip(&scales)
        .flat_map(|(row, &scale)| {
            // An all-zero row (a residual read-out before training) stays zero.
            row.iter().map(move |&v| {
                if scale > 0.0 {
                    (v / scale).round().clamp(-127.0, 127.0) as i8
                } else {
                    0
                }
            })
        })
        .collect();
    (q, scales)
}

impl Weights {
    /// The same matrix (rows of `stride` values) stored in `precision`: rounded to bf16 or
    /// quantised to int8 from the values it holds now (a rounded matrix converts as its rounded
    /// values; back to f32 they are kept, widened).
    fn convert(&mut self, precision: Precision, stride: usize) {
        let current = match self {
            Weights::F32(_) => Precision::F32,
            Weights::Bf16(_) => Precision::Bf16,
            Weights::Int8(..) => Precision::Int8,
        };
        if current == precision {
            return;
        }
        let w = self.to_f32();
        *self = match precision {
            Precision::F32 => Weights::F32(w),
            Precision::Bf16 => Weights::Bf16(w.into_iter().map(Bf16::from_f32).collect()),
            Precision::Int8 => {
                let (q, scales) = quantise(&w, stride);
                Weights::Int8(q, scales)
            }
        };
    }

    /// The matrix as f32 (bf16 widened, int8 scaled back).
    fn to_f32(&self) -> Vec<f32> {
        match self {
            Weights::F32(w) => w.clone(),
            Weights::Bf16(w) => w.iter().map(|v| v.widen()).collect(),
            Weights::Int8(q, scales) => {
                let stride = q.len() / scales.len().max(1);
                q.chunks_exact(stride.max(1))
                    .zip(scales)
                    .flat_map(|(row, &scale)| row.iter().map(move |&v| f32::from(v) * scale))
                    .collect()
            }
        }
    }

    /// Packed into column panels as the transposed matrix, `[stride, rows]` (`None` without
    /// AVX-512).
    fn panels(&self, rows: usize, stride: usize) -> Option<Panels> {
        Panels::new(&self.to_f32(), stride, rows, true)
    }

    /// Bytes of storage.
    fn bytes(&self) -> usize {
        match self {
            Weights::F32(w) => size_of_val(w.as_slice()),
            Weights::Bf16(w) => size_of_val(w.as_slice()),
            Weights::Int8(q, scales) => size_of_val(q.as_slice()) + size_of_val(scales.as_slice()),
        }
    }

    /// Rows `rows` of the matrix, `stride` values each.
    fn rows(&self, rows: std::ops::Range<usize>, stride: usize) -> Rows<'_> {
        let range = rows.start * stride..rows.end * stride;
        match self {
            Weights::F32(w) => Rows::F32(&w[range]),
            Weights::Bf16(w) => Rows::Bf16(&w[range]),
            Weights::Int8(q, scales) => Rows::Int8(&q[range], &scales[rows]),
        }
    }
}

/// Which compilation of the kernel tiles runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kernel {
    /// Plain Rust for the target's baseline instructions (SSE2 on x86-64).
    Portable,
    /// x86-64 with AVX2 and FMA, detected at run time: 8-wide fused multiply-adds.
    #[cfg(target_arch = "x86_64")]
    Avx2Fma(x86::Avx2Fma),
}

impl Kernel {
    /// The best kernel this CPU runs, unless the environment variable `DAELSTM_ENGINE_KERNEL` is
    /// `portable` (for comparisons).
    fn detect() -> Kernel {
        if std::env::var_os("DAELSTM_ENGINE_KERNEL").is_some_and(|k| k == "portable") {
            return Kernel::Portable;
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(token) = x86::Avx2Fma::detect() {
            return Kernel::Avx2Fma(token);
        }
        Kernel::Portable
    }
}

/// A dense layer `y = W x + b`, with ReLU if `relu`.
#[derive(Clone, Debug)]
struct Dense {
    inputs: usize,
    /// Row length of `weights` (`inputs` padded).
    stride: usize,
    /// `[outputs, stride]`, row-major, zeros in the padding.
    weights: Weights,
    /// `[outputs]`.
    bias: Vec<f32>,
    relu: bool,
    /// `weights` packed for batches of [`PANEL_BATCH`] and more, made with the first such state.
    panels: OnceLock<Option<Panels>>,
}

impl Dense {
    fn from_linear(linear: &Linear, relu: bool) -> Dense {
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

    fn outputs(&self) -> usize {
        self.bias.len()
    }

    /// `out[o * batch + b]` = the layer's output `o` for input row `b` of `x` (`[batch, stride]`);
    /// `wide` is scratch of `[batch, outputs]` for the panel product.
    fn forward(&self, kernel: Kernel, x: &[f32], batch: usize, out: &mut [f32], wide: &mut [f32]) {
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
struct LstmLayer {
    inputs: usize,
    hidden: usize,
    /// Row length of `weights` (`inputs + hidden` padded).
    stride: usize,
    /// `[4 * hidden, stride]`: row `4j + q` is gate `q` (input, forget, output, cell) of unit `j`,
    /// columns `0..inputs` its input weights, `inputs..inputs + hidden` its recurrent weights.
    weights: Weights,
    /// `[4 * hidden]`, same row order: the input and hidden transforms' biases added.
    bias: Vec<f32>,
    /// `weights` packed for batches of [`PANEL_BATCH`] and more, made with the first such state.
    panels: OnceLock<Option<Panels>>,
}

impl LstmLayer {
    fn from_lstm(lstm: &Lstm) -> LstmLayer {
        assert!(
            !lstm.input_forget && lstm.clip.is_none() && !lstm.reverse,
            "the engine steps plain LSTM layers (no coupled forget gate, cell clipping or reversal)"
        );
        assert!(
            matches!(lstm.gate_activation, Activation::Sigmoid(_))
                && matches!(lstm.cell_activation, Activation::Tanh(_))
                && matches!(lstm.hidden_activation, Activation::Tanh(_)),
            "the engine expects sigmoid gates and tanh cell and hidden activations"
        );
        let forget = lstm.forget_gate.as_ref().expect("a forget gate");
        let gates = [&lstm.input_gate, forget, &lstm.output_gate, &lstm.cell_gate];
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
    fn step(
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
fn packed(panels: &OnceLock<Option<Panels>>, kernel: Kernel, batch: usize) -> Option<&Panels> {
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

/// `out[r * batch + b] = bias[r] + w[r] · x[b]` for the rows of `w` (`[rows, stride]`) and the
/// inputs `x` (`[batch, stride]`), both zero-padded to `stride`, a multiple of [`LANES`].
fn affine(
    kernel: Kernel,
    w: Rows<'_>,
    bias: &[f32],
    x: &[f32],
    stride: usize,
    batch: usize,
    out: &mut [f32],
) {
    match w {
        Rows::F32(w) => affine_of(kernel, w, None, bias, x, stride, batch, out),
        Rows::Bf16(w) => affine_of(kernel, w, None, bias, x, stride, batch, out),
        #[cfg(target_arch = "x86_64")]
        Rows::Int8(w, scales) if batch == 1 && matches!(kernel, Kernel::Avx2Fma(_)) => {
            match x86::Avx512::detect() {
                Some(token) => token.affine_i8_single(w, scales, bias, &x[..stride], stride, out),
                None => affine_of(kernel, w, Some(scales), bias, x, stride, batch, out),
            }
        }
        Rows::Int8(w, scales) => affine_of(kernel, w, Some(scales), bias, x, stride, batch, out),
    }
}

/// [`affine`] for weights stored as `W`, each row's dot products multiplied by its `scales` where
/// there are some.
#[allow(clippy::too_many_arguments)]
fn affine_of<W: Weight>(
    kernel: Kernel,
    w: &[W],
    scales: Option<&[f32]>,
    bias: &[f32],
    x: &[f32],
    stride: usize,
    batch: usize,
    out: &mut [f32],
) {
    match kernel {
        Kernel::Portable => affine_with(Portable, w, scales, bias, x, stride, batch, out),
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2Fma(token) => affine_with(token, w, scales, bias, x, stride, batch, out),
    }
}

/// A compilation of the kernel tile: `R x C` dot products of `R` weight rows (stored as `W`) with
/// `C` inputs, all of the same whole number of lanes.
trait Tiles: Copy {
    fn tile<W: Weight, const R: usize, const C: usize>(
        self,
        w: [&[[W; LANES]]; R],
        x: [&[[f32; LANES]]; C],
    ) -> [[f32; C]; R];
}

/// Plain Rust, for any target: eight independent accumulators per dot product, so that the
/// compiler may vectorise without reordering a sum.
#[derive(Clone, Copy)]
struct Portable;

impl Tiles for Portable {
    #[inline(always)]
    fn tile<W: Weight, const R: usize, const C: usize>(
        self,
        w: [&[[W; LANES]]; R],
        x: [&[[f32; LANES]]; C],
    ) -> [[f32; C]; R] {
        let n = w[0].len();
        let mut acc = [[[0.0f32; LANES]; C]; R];
        for k in 0..n {
            for i in 0..R {
                let wk = w[i][k].map(W::widen);
                for c in 0..C {
                    let xk = &x[c][k];
                    for l in 0..LANES {
                        acc[i][c][l] += wk[l] * xk[l];
                    }
                }
            }
        }
        acc.map(|row| {
            row.map(|a| ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7])))
        })
    }
}

/// The AVX2 + FMA tile, written with `std::arch` intrinsics: the compiler's auto-vectorisation of
/// the portable tile inside a `#[target_feature]` function was measured to fall back to 128-bit or
/// scalar code depending on how it was inlined.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Bf16, LANES, Tiles, Weight};
    use std::arch::x86_64::*;

    /// Proof that the CPU has AVX2 and FMA: made only by [`Avx2Fma::detect`].
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub(super) struct Avx2Fma(());

    impl Avx2Fma {
        pub(super) fn detect() -> Option<Avx2Fma> {
            (is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"))
                .then_some(Avx2Fma(()))
        }
    }

    impl Tiles for Avx2Fma {
        #[inline(always)]
        fn tile<W: Weight, const R: usize, const C: usize>(
            self,
            w: [&[[W; LANES]]; R],
            x: [&[[f32; LANES]]; C],
        ) -> [[f32; C]; R] {
            // SAFETY: calling a `#[target_feature]` function needs the CPU to have its features;
            // an `Avx2Fma` (private field) exists only where `detect` found AVX2 and FMA.
            unsafe { tile(w, x) }
        }
    }

    /// Proof that the CPU has AVX-512F: made only by [`Avx512::detect`].
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub(super) struct Avx512(());

    impl Avx512 {
        pub(super) fn detect() -> Option<Avx512> {
            is_x86_feature_detected!("avx512f").then_some(Avx512(()))
        }

        /// `out[r] = bias[r] + scales[r] * (w[r] · x)` for int8 rows `w` (`[rows, stride]`) and
        /// one input `x` (`[stride]`). At batch 1 int8 is bound by widening the bytes, not by
        /// reading them (docs/performance.md), so this runs 16 lanes an instruction where the
        /// AVX2 tile runs 8, eight rows at once.
        pub(super) fn affine_i8_single(
            self,
            w: &[i8],
            scales: &[f32],
            bias: &[f32],
            x: &[f32],
            stride: usize,
            out: &mut [f32],
        ) {
            let rows = bias.len();
            assert!(stride.is_multiple_of(LANES) && x.len() == stride);
            assert!(w.len() == rows * stride && scales.len() == rows && out.len() == rows);
            let mut write = |r: usize, dots: &[f32]| {
                for (i, d) in dots.iter().enumerate() {
                    out[r + i] = bias[r + i] + scales[r + i] * d;
                }
            };
            let mut r = 0;
            // SAFETY (both calls): an `Avx512` exists only where `detect` found AVX-512F; the
            // slices hold the rows of `stride` bytes the dot products read, and `x` `stride`.
            while r + 8 <= rows {
                write(r, &unsafe { dots_i8::<8>(&w[r * stride..], x, stride) });
                r += 8;
            }
            for r in r..rows {
                write(r, &unsafe { dots_i8::<1>(&w[r * stride..], x, stride) });
            }
        }
    }

    /// The dot products of `R` int8 rows of `stride` bytes (`w`, at least `R * stride`) with `x`
    /// (at least `stride`), 16 lanes at a time and the last 8 (`stride` is a multiple of 8)
    /// masked.
    ///
    /// # Safety
    /// The CPU must have AVX-512F, and `w` and `x` be as long as above.
    #[target_feature(enable = "avx512f")]
    unsafe fn dots_i8<const R: usize>(w: &[i8], x: &[f32], stride: usize) -> [f32; R] {
        debug_assert!(w.len() >= R * stride && x.len() >= stride);
        let (w, x) = (w.as_ptr(), x.as_ptr());
        let mut acc = [_mm512_setzero_ps(); R];
        let mut k = 0;
        // SAFETY (every load): `k + 16 <= stride`, or `k + 8 == stride` for the tail, so each
        // reads within row `i` of `w` and within `x`.
        while k + 16 <= stride {
            let xk = unsafe { _mm512_loadu_ps(x.add(k)) };
            for (i, acc) in acc.iter_mut().enumerate() {
                let bytes = unsafe { _mm_loadu_si128(w.add(i * stride + k).cast()) };
                let wk = _mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(bytes));
                *acc = _mm512_fmadd_ps(wk, xk, *acc);
            }
            k += 16;
        }
        if k < stride {
            let xk = unsafe { _mm512_maskz_loadu_ps(0x00ff, x.add(k)) };
            for (i, acc) in acc.iter_mut().enumerate() {
                // Eight bytes, the upper eight lanes zero.
                let bytes = unsafe { _mm_loadl_epi64(w.add(i * stride + k).cast()) };
                let wk = _mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(bytes));
                *acc = _mm512_fmadd_ps(wk, xk, *acc);
            }
        }
        acc.map(|a| _mm512_reduce_add_ps(a))
    }

    /// Eight lanes, loaded without a raw pointer (the compiler fuses the lanes into one load).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn load(a: &[f32; LANES]) -> __m256 {
        _mm256_setr_ps(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7])
    }

    /// Eight bfloat16s widened to f32: zero-extended to 32 bits and shifted into the upper half.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn load_bf16(a: &[Bf16; LANES]) -> __m256 {
        // SAFETY: `Bf16` is a `repr(transparent)` u16, so `a` is 16 readable bytes, and the
        // unaligned load has no alignment requirement.
        let halves = unsafe { _mm_loadu_si128(a.as_ptr().cast()) };
        _mm256_castsi256_ps(_mm256_slli_epi32::<16>(_mm256_cvtepu16_epi32(halves)))
    }

    /// Eight int8s widened to f32 (sign-extended to 32 bits, then converted: exact).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn load_i8(a: &[i8; LANES]) -> __m256 {
        // SAFETY: `a` is 8 readable bytes, and the unaligned 64-bit load reads exactly those.
        let bytes = unsafe { _mm_loadl_epi64(a.as_ptr().cast()) };
        _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(bytes))
    }

    /// The sum of the eight lanes.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn sum(v: __m256) -> f32 {
        let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps::<1>(s, s)))
    }

    #[target_feature(enable = "avx2,fma")]
    fn tile<W: Weight, const R: usize, const C: usize>(
        w: [&[[W; LANES]]; R],
        x: [&[[f32; LANES]]; C],
    ) -> [[f32; C]; R] {
        let n = w[0].len();
        let mut acc = [[_mm256_setzero_ps(); C]; R];
        for k in 0..n {
            let mut xk = [_mm256_setzero_ps(); C];
            for c in 0..C {
                xk[c] = load(&x[c][k]);
            }
            for i in 0..R {
                // SAFETY: this function runs only where the CPU has AVX2 and FMA (its features).
                let wk = unsafe { W::load_avx2(&w[i][k]) };
                for c in 0..C {
                    acc[i][c] = _mm256_fmadd_ps(wk, xk[c], acc[i][c]);
                }
            }
        }
        let mut out = [[0.0; C]; R];
        for i in 0..R {
            for c in 0..C {
                out[i][c] = sum(acc[i][c]);
            }
        }
        out
    }
}

/// [`affine`]'s loops around the tiles of `tiles`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn affine_with<T: Tiles, W: Weight>(
    tiles: T,
    w: &[W],
    scales: Option<&[f32]>,
    bias: &[f32],
    x: &[f32],
    stride: usize,
    batch: usize,
    out: &mut [f32],
) {
    let rows = bias.len();
    assert!(stride.is_multiple_of(LANES) && w.len() == rows * stride && x.len() >= batch * stride);
    assert_eq!(out.len(), rows * batch);
    let mut r = 0;
    while batch == 1 && r + SINGLE_ROWS <= rows {
        row_tile::<T, W, SINGLE_ROWS>(
            tiles,
            &w[r * stride..(r + SINGLE_ROWS) * stride],
            scales.map(|s| &s[r..r + SINGLE_ROWS]),
            &bias[r..r + SINGLE_ROWS],
            x,
            stride,
            batch,
            &mut out[r..r + SINGLE_ROWS],
        );
        r += SINGLE_ROWS;
    }
    while r + TILE_ROWS <= rows {
        row_tile::<T, W, TILE_ROWS>(
            tiles,
            &w[r * stride..(r + TILE_ROWS) * stride],
            scales.map(|s| &s[r..r + TILE_ROWS]),
            &bias[r..r + TILE_ROWS],
            x,
            stride,
            batch,
            &mut out[r * batch..(r + TILE_ROWS) * batch],
        );
        r += TILE_ROWS;
    }
    for r in r..rows {
        row_tile::<T, W, 1>(
            tiles,
            &w[r * stride..(r + 1) * stride],
            scales.map(|s| &s[r..r + 1]),
            &bias[r..r + 1],
            x,
            stride,
            batch,
            &mut out[r * batch..(r + 1) * batch],
        );
    }
}

/// `R` consecutive weight rows (with their `scales`, if any) against every input row.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn row_tile<T: Tiles, W: Weight, const R: usize>(
    tiles: T,
    w: &[W],
    scales: Option<&[f32]>,
    bias: &[f32],
    x: &[f32],
    stride: usize,
    batch: usize,
    out: &mut [f32],
) {
    let rows: [&[[W; LANES]]; R] = std::array::from_fn(|i| lanes(&w[i * stride..][..stride]));
    let input = |b: usize| lanes(&x[b * stride..][..stride]);
    let value = |i: usize, dot: f32| match scales {
        Some(s) => bias[i] + s[i] * dot,
        None => bias[i] + dot,
    };
    let mut b = 0;
    while b + TILE_BATCH <= batch {
        let dots = tiles.tile::<W, R, TILE_BATCH>(rows, std::array::from_fn(|c| input(b + c)));
        for (i, d) in dots.iter().enumerate() {
            for (c, &v) in d.iter().enumerate() {
                out[i * batch + b + c] = value(i, v);
            }
        }
        b += TILE_BATCH;
    }
    for b in b..batch {
        let dots = tiles.tile::<W, R, 1>(rows, [input(b)]);
        for (i, d) in dots.iter().enumerate() {
            out[i * batch + b] = value(i, d[0]);
        }
    }
}

/// A slice of whole lanes as lane arrays.
#[inline(always)]
fn lanes<T>(v: &[T]) -> &[[T; LANES]] {
    v.as_chunks::<LANES>().0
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

/// The weights of a trained next-pose predictor as plain f32 (or bf16) arrays laid out for
/// stepping.
///
/// A model is dense layers before the recurrence (the ERD's encoder), the LSTM stack, and dense
/// layers after it (the read-out; the ERD's decoder; the D-AE of a DAE-LSTM).
#[derive(Clone, Debug)]
pub struct Engine {
    features: usize,
    pre: Vec<Dense>,
    lstm: Vec<LstmLayer>,
    post: Vec<Dense>,
    /// The `post` layer whose output is added to the input pose: the read-out of a residual
    /// model (`Lstm3Config::residual`, `ErdConfig::residual`).
    residual: Option<usize>,
    /// The last layer's output is added to the input of this `post` layer: a residual D-AE's
    /// correction of the prediction it filters (`DaeConfig::residual`).
    filter_skip: Option<usize>,
    kernel: Kernel,
    precision: Precision,
}

impl Engine {
    /// Copies the weights out of a burn model (any of the three variants of
    /// [`SequenceModel`]: Lstm3, Erd, DaeLstm = Lstm3 followed by a Dae filter applied to each
    /// prediction), as f32. Dropout layers are inactive at inference and have no counterpart here.
    pub fn from_model(model: &SequenceModel) -> Engine {
        Engine::from_model_with(model, Precision::F32)
    }

    /// [`Self::from_model`] with the weight matrices stored in `precision`.
    pub fn from_model_with(model: &SequenceModel, precision: Precision) -> Engine {
        let residual = match model {
            SequenceModel::Lstm3(m) => m.residual().then_some(0),
            SequenceModel::DaeLstm(m) => m.lstm.residual().then_some(0),
            SequenceModel::Erd(m) => m.residual().then_some(m.decoder().len()),
        };
        // The D-AE's input is the read-out's output, `post[1]`.
        let filter_skip = match model {
            SequenceModel::DaeLstm(m) if m.dae.residual() => Some(1),
            _ => None,
        };
        let (pre, lstm, post) = match model {
            SequenceModel::Lstm3(m) => (
                vec![],
                m.layers(),
                vec![Dense::from_linear(m.output(), false)],
            ),
            SequenceModel::Erd(m) => {
                let [hidden, output] = m.encoder();
                let pre = vec![
                    Dense::from_linear(hidden, true),
                    Dense::from_linear(output, false),
                ];
                let mut post: Vec<Dense> = m
                    .decoder()
                    .iter()
                    .map(|l| Dense::from_linear(l, true))
                    .collect();
                post.push(Dense::from_linear(m.output(), false));
                (pre, m.lstm(), post)
            }
            SequenceModel::DaeLstm(m) => {
                let mut post = vec![Dense::from_linear(m.lstm.output(), false)];
                post.extend(m.dae.hidden().iter().map(|l| Dense::from_linear(l, true)));
                post.push(Dense::from_linear(m.dae.output(), false));
                (vec![], m.lstm.layers(), post)
            }
        };
        let lstm: Vec<LstmLayer> = lstm.iter().map(LstmLayer::from_lstm).collect();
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
        Engine {
            features,
            pre,
            lstm,
            post,
            residual,
            filter_skip,
            kernel: Kernel::detect(),
            precision: Precision::F32,
        }
        .with_precision(precision)
    }

    /// The same engine with its weight matrices stored in `precision`. From f32 to bf16 each
    /// weight is rounded to nearest even, to int8 each row is quantised (as
    /// [`Self::from_model_with`] does); back to f32 the rounded weights are kept, widened.
    pub fn with_precision(mut self, precision: Precision) -> Engine {
        let dense = self
            .pre
            .iter_mut()
            .chain(&mut self.post)
            .map(|d| (&mut d.weights, d.stride));
        for (weights, stride) in
            dense.chain(self.lstm.iter_mut().map(|l| (&mut l.weights, l.stride)))
        {
            weights.convert(precision, stride);
        }
        for d in self.pre.iter_mut().chain(&mut self.post) {
            d.panels = OnceLock::new();
        }
        for l in &mut self.lstm {
            l.panels = OnceLock::new();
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
        self.features
    }

    /// Bytes of weights read per step (for bandwidth figures): every matrix, with its row
    /// padding, in the engine's [`Precision`], and every bias (f32).
    pub fn weight_bytes(&self) -> usize {
        let layer = |weights: &Weights, bias: &[f32]| weights.bytes() + size_of_val(bias);
        let dense = |d: &Dense| layer(&d.weights, &d.bias);
        self.pre.iter().chain(&self.post).map(dense).sum::<usize>()
            + self
                .lstm
                .iter()
                .map(|l| layer(&l.weights, &l.bias))
                .sum::<usize>()
    }

    /// Fresh zeroed recurrent state and scratch buffers for `batch` sequences.
    pub fn state(&self, batch: usize) -> EngineState {
        assert!(batch > 0, "a batch of at least one sequence");
        let rows = self
            .pre
            .iter()
            .chain(&self.post)
            .map(Dense::outputs)
            .chain(self.lstm.iter().map(|l| 4 * l.hidden))
            .max()
            .unwrap_or(0);
        let hidden = self.lstm.iter().map(|l| l.hidden).max().unwrap_or(0);
        if batch >= PANEL_BATCH && self.kernel != Kernel::Portable {
            for d in self.pre.iter().chain(&self.post) {
                d.panels
                    .get_or_init(|| d.weights.panels(d.outputs(), d.stride));
            }
            for l in &self.lstm {
                l.panels
                    .get_or_init(|| l.weights.panels(4 * l.hidden, l.stride));
            }
        }
        let panels = packed(&self.lstm[0].panels, self.kernel, batch).is_some();
        EngineState {
            batch,
            pre: self
                .pre
                .iter()
                .map(|d| vec![0.0; batch * d.stride])
                .collect(),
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
            post: self
                .post
                .iter()
                .map(|d| vec![0.0; batch * d.stride])
                .collect(),
            scratch: vec![0.0; rows * batch],
            wide: if panels {
                vec![0.0; rows * batch]
            } else {
                vec![]
            },
            h_new: vec![0.0; hidden * batch],
        }
    }

    /// Advances every sequence of the batch by one frame: `input` is `[batch * features]`
    /// (row-major, one pose per sequence), `output` receives the predicted next poses (filtered by
    /// the D-AE for a DAE-LSTM). Allocates nothing (see the module docs for rayon's part).
    pub fn step(&self, state: &mut EngineState, input: &[f32], output: &mut [f32]) {
        let batch = state.batch;
        assert_eq!(
            output.len(),
            batch * self.features,
            "output is [batch * features]"
        );
        self.observe(state, input);
        let EngineState {
            post,
            scratch,
            wide,
            ..
        } = state;
        let last = self.post.len() - 1;
        for (k, dense) in self.post.iter().enumerate() {
            dense.forward(self.kernel, &post[k], batch, scratch, wide);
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

    /// Advances every sequence by one frame like [`Self::step`], without computing the prediction
    /// (no read-out, no D-AE): the cheap way to prime the state on seed frames whose predictions
    /// are not needed. Allocates nothing.
    pub fn observe(&self, state: &mut EngineState, input: &[f32]) {
        let batch = state.batch;
        assert_eq!(
            input.len(),
            batch * self.features,
            "input is [batch * features]"
        );
        let EngineState {
            pre,
            xh,
            cell,
            post,
            scratch,
            wide,
            h_new,
            ..
        } = state;
        let kernel = self.kernel;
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

/// Recurrent state (h, c per LSTM layer) plus preallocated scratch for one batch size.
#[derive(Clone, Debug)]
pub struct EngineState {
    batch: usize,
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
    /// Dense layers' panel products `[batch, rows]` (empty below [`PANEL_BATCH`]).
    wide: Vec<f32>,
    /// A new hidden state `[hidden, batch]`.
    h_new: Vec<f32>,
}

impl EngineState {
    /// Sequences in the batch.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// Bytes of every buffer: the recurrent state and a step's scratch space.
    pub fn bytes(&self) -> usize {
        let floats: usize = (self.pre.iter().chain(&self.xh).chain(&self.cell))
            .chain(&self.post)
            .map(Vec::len)
            .sum::<usize>()
            + self.scratch.len()
            + self.wide.len()
            + self.h_new.len();
        floats * size_of::<f32>()
    }

    /// Bytes of the recurrent state alone: each LSTM layer's hidden and cell state.
    pub fn recurrent_bytes(&self) -> usize {
        self.cell
            .iter()
            .map(|c| 2 * c.len() * size_of::<f32>())
            .sum()
    }

    /// Zeroes the recurrent state (and every buffer): the next step starts fresh sequences.
    pub fn reset(&mut self) {
        let buffers = self
            .pre
            .iter_mut()
            .chain(&mut self.xh)
            .chain(&mut self.cell)
            .chain(&mut self.post);
        for buffer in buffers {
            buffer.fill(0.0);
        }
        self.scratch.fill(0.0);
        self.wide.fill(0.0);
        self.h_new.fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::dae::DaeConfig;
    use crate::model::dae_lstm::DaeLstmConfig;
    use crate::model::erd::ErdConfig;
    use crate::model::lstm::Lstm3Config;
    use burn::tensor::Distribution;

    // Sizes chosen so that rows need padding (7, 37 and 100 are no multiples of 8), tiles have
    // remainders (7 rows, batch 3) and the larger layers take the parallel path at batch 3.
    const FEATURES: usize = 7;

    fn models(device: &Device) -> Vec<(&'static str, SequenceModel)> {
        device.seed(21);
        vec![
            (
                "LSTM-3LR",
                SequenceModel::Lstm3(Lstm3Config::new(FEATURES).with_hidden(100).init(device)),
            ),
            (
                "ERD",
                SequenceModel::Erd(
                    ErdConfig::new(FEATURES)
                        .with_encoder(24)
                        .with_lstm_hidden(37)
                        .with_decoder(vec![30, 13])
                        .init(device),
                ),
            ),
            (
                "residual ERD",
                SequenceModel::Erd(crate::model::erd::tests::random_residual(
                    ErdConfig::new(FEATURES)
                        .with_encoder(24)
                        .with_lstm_hidden(37)
                        .with_decoder(vec![30, 13]),
                    device,
                )),
            ),
            (
                "DAE-LSTM",
                SequenceModel::DaeLstm(
                    DaeLstmConfig::new(
                        Lstm3Config::new(FEATURES).with_hidden(100),
                        DaeConfig::new(FEATURES).with_hidden(150),
                    )
                    .init(device),
                ),
            ),
            (
                "residual DAE-LSTM",
                SequenceModel::DaeLstm(residual_dae_lstm(device)),
            ),
        ]
    }

    /// A DAE-LSTM with both residual connections and random weights everywhere: its read-out
    /// and D-AE output, which start at zero (`Lstm3Config::residual`, `DaeConfig::residual`),
    /// taken from a plain one.
    fn residual_dae_lstm(device: &Device) -> crate::model::dae_lstm::DaeLstm {
        let config = |residual| {
            DaeLstmConfig::new(
                Lstm3Config::new(FEATURES)
                    .with_hidden(100)
                    .with_residual(Some(residual)),
                DaeConfig::new(FEATURES)
                    .with_hidden(150)
                    .with_residual(Some(residual)),
            )
        };
        let model = config(true)
            .init(device)
            .load_record(config(false).init(device).into_record());
        assert!(model.lstm.residual() && model.dae.residual());
        model
    }

    /// The engine stepped over `poses` (`[batch, time, features]` values): the predictions in the
    /// same layout.
    fn run(engine: &Engine, state: &mut EngineState, poses: &[f32], time: usize) -> Vec<f32> {
        let (batch, f) = (state.batch(), engine.features());
        let mut out = vec![0.0; poses.len()];
        let (mut input, mut output) = (vec![0.0; batch * f], vec![0.0; batch * f]);
        for t in 0..time {
            for b in 0..batch {
                let at = (b * time + t) * f;
                input[b * f..(b + 1) * f].copy_from_slice(&poses[at..at + f]);
            }
            engine.step(state, &input, &mut output);
            for b in 0..batch {
                let at = (b * time + t) * f;
                out[at..at + f].copy_from_slice(&output[b * f..(b + 1) * f]);
            }
        }
        out
    }

    fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
        assert_eq!(a.len(), b.len());
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max)
    }

    #[test]
    fn steps_like_burn_forward() {
        let device = Device::flex();
        for (name, model) in models(&device) {
            let engine = Engine::from_model(&model);
            assert_eq!(engine.features(), FEATURES);
            // The CPU's best kernel and, where that is another, the portable one.
            for engine in &kernels(&engine) {
                // 40: a small crowd, many tile pairs per row block.
                for batch in [1, 3, 9, 40] {
                    let time = 10;
                    let poses = Tensor::<3>::random(
                        [batch, time, FEATURES],
                        Distribution::Default,
                        &device,
                    );
                    let expected = values(model.forward(poses.clone()).0);
                    let mut state = engine.state(batch);
                    let got = run(engine, &mut state, &values(poses), time);
                    let diff = max_abs_diff(&got, &expected);
                    let kernel = engine.kernel;
                    eprintln!(
                        "{name} batch {batch} ({kernel:?}): engine vs burn forward, \
                         largest difference {diff:e}"
                    );
                    assert!(
                        diff < 1e-5,
                        "{name} batch {batch} ({kernel:?}): outputs differ by {diff}"
                    );
                }
            }
        }
    }

    /// The engine's kernels: the CPU's best and, where that is another, the portable one.
    fn kernels(engine: &Engine) -> Vec<Engine> {
        let mut kernels = vec![engine.clone()];
        if engine.kernel != Kernel::Portable {
            kernels.push(Engine {
                kernel: Kernel::Portable,
                ..engine.clone()
            });
        }
        kernels
    }

    /// bf16 weights have 8 significant bits: each is off by at most 2^-8 of itself (round to
    /// nearest), so a pre-activation `sum w_i x_i` is off by at most 2^-8 * sum |w_i x_i|, and
    /// typically (independent rounding errors of either sign, about uniform over half an ulp) by
    /// 2^-8 / sqrt(3) * sqrt(sum (w_i x_i)^2). With these models' initial weights (uniform in
    /// +-1/sqrt(fan-in), so sum w_i^2 is about 1/3) and inputs in [0, 1) that is at most about
    /// 7e-4 for a layer fed the poses, less for layers fed hidden states (well inside +-1), and
    /// damped on the way out (gate slopes at most 1/4, weight matrices of norm about 1): 1e-4 to
    /// 2e-4 measured on the outputs over ten steps. The bound, 2e-3, is ten times that, and 100
    /// times the f32 engine's 1e-5; a kernel that read a weight wrongly (the wrong half of the
    /// bits, a row off) is off by 0.1 or more.
    const BF16_TOLERANCE: f32 = 2e-3;

    /// int8 weights are off by up to half their row's scale (the row's largest |w| / 254), an
    /// error about uniform, so sqrt(n) * max|w| / (254 sqrt(3)) on a dot product of n inputs of
    /// size 1: with these models' weights (max|w| = 1/sqrt(fan-in)) about 2.3e-3 for the layer
    /// fed the poses, less on the way out: 2e-4 to 9e-4 measured on the outputs over ten steps.
    /// The bound is five times bf16's; a kernel that read a byte wrongly (a row off, no
    /// sign extension, the scale forgotten) is off by 0.1 or more.
    const INT8_TOLERANCE: f32 = 1e-2;

    #[test]
    fn bf16_steps_close_to_burn_forward() {
        rounded_steps_close_to_burn_forward(Precision::Bf16, BF16_TOLERANCE);
    }

    #[test]
    fn int8_steps_close_to_burn_forward() {
        rounded_steps_close_to_burn_forward(Precision::Int8, INT8_TOLERANCE);
    }

    fn rounded_steps_close_to_burn_forward(precision: Precision, tolerance: f32) {
        let device = Device::flex();
        for (name, model) in models(&device) {
            let f32_engine = Engine::from_model(&model);
            let engine = Engine::from_model_with(&model, precision);
            assert_eq!(engine.precision(), precision);
            for engine in &kernels(&engine) {
                for batch in [1, 3, 9] {
                    let time = 10;
                    let poses = Tensor::<3>::random(
                        [batch, time, FEATURES],
                        Distribution::Default,
                        &device,
                    );
                    let expected = values(model.forward(poses.clone()).0);
                    let poses = values(poses);
                    let got = run(engine, &mut engine.state(batch), &poses, time);
                    let exact = run(&f32_engine, &mut f32_engine.state(batch), &poses, time);
                    let (diff, from_f32) =
                        (max_abs_diff(&got, &expected), max_abs_diff(&got, &exact));
                    let kernel = engine.kernel;
                    eprintln!(
                        "{name} batch {batch} ({kernel:?}, {precision}): vs burn forward \
                         {diff:e}, vs the f32 engine {from_f32:e}"
                    );
                    assert!(
                        diff < tolerance,
                        "{name} batch {batch} ({kernel:?}, {precision}): outputs differ by {diff}"
                    );
                    // The weights were rounded: an engine that still read f32 would pass above.
                    assert!(
                        from_f32 > 1e-5,
                        "{name}: {precision} equals f32 ({from_f32})"
                    );
                }
            }
        }
    }

    #[test]
    fn bf16_rounds_to_nearest_even() {
        let bf16 = |v: f32| Bf16::from_f32(v).0;
        // 1 + 2^-8 is halfway between 1 and 1 + 2^-7: to the even 1; 1 + 3 * 2^-8 to 1 + 2^-6.
        assert_eq!(bf16(1.0), 0x3f80);
        assert_eq!(bf16(f32::from_bits(0x3f80_8000)), 0x3f80);
        assert_eq!(bf16(f32::from_bits(0x3f81_8000)), 0x3f82);
        assert_eq!(bf16(f32::from_bits(0x3f80_8001)), 0x3f81);
        assert_eq!(bf16(f32::from_bits(0xbf80_7fff)), 0xbf80);
        assert_eq!(bf16(-0.0), 0x8000);
        assert_eq!(bf16(f32::MAX), 0x7f80, "rounds up to infinity");
        assert_eq!(bf16(f32::NEG_INFINITY), 0xff80);
        assert!(Bf16::from_f32(f32::NAN).widen().is_nan());
        assert!(Bf16::from_f32(f32::from_bits(0x7f80_0001)).widen().is_nan());
        // Relative error at most 2^-8 (half of the 2^-7 unit of 8 significant bits), over normal
        // values of every exponent short of overflow.
        let mut bits = 12345u32;
        let mut worst = 0.0f64;
        for _ in 0..100_000 {
            bits = bits.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let v = f32::from_bits(bits);
            if !v.is_normal() || v.abs() > 1e38 {
                continue;
            }
            let rounded = Bf16::from_f32(v).widen();
            worst = worst.max(((rounded as f64 - v as f64) / v as f64).abs());
        }
        assert!(worst <= 2f64.powi(-8), "relative error {worst}");
        assert!(
            worst > 2f64.powi(-9),
            "relative error {worst}: rounding that never rounds?"
        );
    }

    /// A state made where no panels were built (the portable kernel's) still steps an engine that
    /// has them, like burn: the dense layers fall back to the row tile.
    #[test]
    fn a_state_without_panel_scratch_steps_an_engine_with_panels() {
        let device = Device::flex();
        for (name, model) in models(&device) {
            let engine = Engine::from_model(&model);
            let (batch, time) = (5, 4);
            let _ = engine.state(batch);
            let portable = Engine {
                kernel: Kernel::Portable,
                ..Engine::from_model(&model)
            };
            let poses =
                Tensor::<3>::random([batch, time, FEATURES], Distribution::Default, &device);
            let expected = values(model.forward(poses.clone()).0);
            let got = run(&engine, &mut portable.state(batch), &values(poses), time);
            let diff = max_abs_diff(&got, &expected);
            assert!(diff < 1e-5, "{name}: outputs differ by {diff}");
        }
    }

    #[test]
    fn state_carries_across_calls_and_reset_restarts() {
        let device = Device::flex();
        for (name, model) in models(&device) {
            let engine = Engine::from_model(&model);
            let (batch, time) = (3, 12);
            let poses = values(Tensor::<3>::random(
                [batch, time, FEATURES],
                Distribution::Default,
                &device,
            ));
            let mut state = engine.state(batch);
            let whole = run(&engine, &mut state, &poses, time);
            // Frames t = 6..12 of every sequence, in the same [batch, time, features] layout.
            let half = |v: &[f32], second: bool| -> Vec<f32> {
                v.chunks_exact(time * FEATURES)
                    .flat_map(|s| {
                        let (a, b) = s.split_at(time / 2 * FEATURES);
                        if second { b } else { a }.to_vec()
                    })
                    .collect()
            };
            state.reset();
            let first = run(&engine, &mut state, &half(&poses, false), time / 2);
            let second = run(&engine, &mut state, &half(&poses, true), time / 2);
            assert_eq!(
                first,
                half(&whole, false),
                "{name}: after reset() the sequence starts afresh"
            );
            assert_eq!(
                second,
                half(&whole, true),
                "{name}: the state carries from one call to the next"
            );
            let fresh = run(
                &engine,
                &mut engine.state(batch),
                &half(&poses, true),
                time / 2,
            );
            let diff = max_abs_diff(&fresh, &second);
            assert!(
                diff > 1e-4,
                "{name}: the carried state must matter (differs by {diff})"
            );
        }
    }

    /// A two-layer LSTM-3LR of 10 units, the model of the weight-byte tests.
    fn two_layer_lstm() -> SequenceModel {
        let device = Device::flex();
        device.seed(1);
        SequenceModel::Lstm3(
            Lstm3Config::new(FEATURES)
                .with_hidden(10)
                .with_layers(2)
                .init(&device),
        )
    }

    #[test]
    fn weight_bytes_count_padded_rows() {
        let model = two_layer_lstm();
        let engine = Engine::from_model(&model);
        // Layer 1: 40 rows of 7 + 10 -> 24, layer 2: 40 rows of 20 -> 24, read-out 7 rows of 16.
        let floats = 40 * 24 + 40 + 40 * 24 + 40 + 7 * 16 + 7;
        assert_eq!(engine.weight_bytes(), 4 * floats);
    }

    #[test]
    fn bf16_weight_bytes_halve_the_matrices_only() {
        let model = two_layer_lstm();
        let engine = Engine::from_model_with(&model, Precision::Bf16);
        // The matrices of `weight_bytes_count_padded_rows` at 2 bytes, the biases at 4.
        let (weights, biases) = (40 * 24 + 40 * 24 + 7 * 16, 40 + 40 + 7);
        assert_eq!(engine.weight_bytes(), 2 * weights + 4 * biases);
        // Back to f32: the f32 size again, and the rounded weights unchanged by the round trip.
        let widened = engine.clone().with_precision(Precision::F32);
        assert_eq!(widened.weight_bytes(), 4 * (weights + biases));
        let again = widened.with_precision(Precision::Bf16);
        let (poses, batch) = (vec![0.25; 3 * 5 * FEATURES], 3);
        assert_eq!(
            run(&engine, &mut engine.state(batch), &poses, 5),
            run(&again, &mut again.state(batch), &poses, 5)
        );
        assert_eq!("bf16".parse::<Precision>().unwrap(), Precision::Bf16);
        assert_eq!("int8".parse::<Precision>().unwrap(), Precision::Int8);
        assert_eq!(Precision::default().to_string(), "f32");
        assert!("f16".parse::<Precision>().is_err());
    }

    #[test]
    fn int8_weight_bytes_quarter_the_matrices_plus_a_scale_a_row() {
        let model = two_layer_lstm();
        let engine = Engine::from_model_with(&model, Precision::Int8);
        // The matrices of `weight_bytes_count_padded_rows` at 1 byte, a scale (f32) for each of
        // their 87 rows and each bias at 4.
        let (weights, rows) = (40 * 24 + 40 * 24 + 7 * 16, 40 + 40 + 7);
        assert_eq!(engine.weight_bytes(), weights + 4 * rows + 4 * rows);
        // Quantising the quantised weights again changes nothing.
        let again = engine
            .clone()
            .with_precision(Precision::F32)
            .with_precision(Precision::Int8);
        let (poses, batch) = (vec![0.25; 3 * 5 * FEATURES], 3);
        assert_eq!(
            run(&engine, &mut engine.state(batch), &poses, 5),
            run(&again, &mut again.state(batch), &poses, 5)
        );
    }

    /// The AVX-512 int8 dot products (16 lanes, the last 8 masked) against plain sums, on rows
    /// whose length leaves that tail and a count of rows that leaves single ones.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx512_int8_rows_equal_plain_sums() {
        let Some(token) = x86::Avx512::detect() else {
            eprintln!("SKIPPED: this CPU has no AVX-512F");
            return;
        };
        let (rows, stride) = (11, 40);
        let w: Vec<i8> = (0..rows * stride)
            .map(|i| ((i * 53 % 255) as i32 - 127) as i8)
            .collect();
        let x: Vec<f32> = (0..stride).map(|i| (i as f32 * 0.37).sin()).collect();
        let scales: Vec<f32> = (0..rows).map(|r| 0.01 * (r + 1) as f32).collect();
        let bias: Vec<f32> = (0..rows).map(|r| r as f32 - 5.0).collect();
        let mut out = vec![0.0; rows];
        token.affine_i8_single(&w, &scales, &bias, &x, stride, &mut out);
        for r in 0..rows {
            let dot: f64 = (0..stride)
                .map(|k| f64::from(w[r * stride + k]) * f64::from(x[k]))
                .sum();
            let expected = f64::from(bias[r]) + f64::from(scales[r]) * dot;
            assert!(
                (f64::from(out[r]) - expected).abs() < 1e-4,
                "row {r}: {} vs {expected}",
                out[r]
            );
        }
    }

    /// Each row's largest weight maps to +-127, every weight is within half a step of its
    /// scaled integer, and a zero row (a residual read-out before training) stays zero.
    #[test]
    fn int8_quantises_each_row_within_half_a_step() {
        let stride = 16;
        let mut w: Vec<f32> = (0..3 * stride)
            .map(|i| ((i * 37 % 23) as f32 - 11.0) * 0.013)
            .collect();
        w[stride..2 * stride].fill(0.0);
        w[2 * stride + 5] = -2.5;
        let (q, scales) = quantise(&w, stride);
        assert_eq!(scales[1], 0.0);
        assert!(q[stride..2 * stride].iter().all(|&v| v == 0));
        assert_eq!(q[2 * stride + 5], -127);
        assert!((scales[2] - 2.5 / 127.0).abs() < 1e-9);
        for (r, row) in w.chunks_exact(stride).enumerate() {
            assert!(q[r * stride..][..stride].iter().any(|v| v.abs() == 127) || scales[r] == 0.0);
            for (i, &v) in row.iter().enumerate() {
                let back = f32::from(q[r * stride + i]) * scales[r];
                assert!(
                    (back - v).abs() <= 0.5 * scales[r] * (1.0 + 1e-6),
                    "row {r} col {i}: {v} -> {back}"
                );
            }
        }
    }

    mod allocations {
        use std::alloc::{GlobalAlloc, Layout, System};
        use std::cell::Cell;
        use std::sync::atomic::{AtomicUsize, Ordering};

        thread_local! {
            /// Whether this thread's allocations are counted.
            pub static COUNTED: Cell<bool> = const { Cell::new(false) };
        }
        pub static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
        pub static LAST: AtomicUsize = AtomicUsize::new(0);

        /// The system allocator, counting the allocations of the threads that ask for it.
        pub struct Counting;

        // SAFETY: every call is forwarded unchanged to `System`; the counting touches only an
        // atomic and a const-initialised thread-local without destructor (no allocation).
        unsafe impl GlobalAlloc for Counting {
            unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
                if COUNTED.try_with(Cell::get).unwrap_or(false) {
                    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
                    LAST.store(layout.size(), Ordering::Relaxed);
                }
                // SAFETY: forwarded with the caller's guarantees.
                unsafe { System.alloc(layout) }
            }

            unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
                // SAFETY: forwarded with the caller's guarantees.
                unsafe { System.dealloc(ptr, layout) }
            }

            unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
                if COUNTED.try_with(Cell::get).unwrap_or(false) {
                    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
                }
                // SAFETY: forwarded with the caller's guarantees.
                unsafe { System.realloc(ptr, layout, new_size) }
            }
        }

        #[global_allocator]
        static ALLOCATOR: Counting = Counting;
    }

    #[test]
    fn step_allocates_nothing() {
        use allocations::{ALLOCATIONS, COUNTED};
        use std::sync::atomic::Ordering;
        let device = Device::flex();
        let (_, model) = models(&device).pop().expect("the DAE-LSTM");
        let engine = Engine::from_model(&model);
        let bf16 = Engine::from_model_with(&model, Precision::Bf16);
        let int8 = Engine::from_model_with(&model, Precision::Int8);
        // Every thread of this pool is counted; no other test uses it.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .start_handler(|_| COUNTED.set(true))
            .build()
            .expect("a thread pool");
        // A rayon worker's first steal registers it with crossbeam's epoch collector: one
        // allocation (about 2 KB) per thread, once. Make both workers steal before counting (the
        // second half of a join that waits for the first can only run on the other thread).
        pool.install(|| {
            let barrier = std::sync::Barrier::new(2);
            rayon::join(|| barrier.wait(), || barrier.wait());
        });
        for (engine, batch) in [&engine, &bf16, &int8]
            .into_iter()
            .flat_map(|e| [(e, 1), (e, 3), (e, 16)])
        {
            let allocations = pool.install(|| {
                let mut state = engine.state(batch);
                let input = vec![0.5; batch * FEATURES];
                let mut output = vec![0.0; batch * FEATURES];
                for _ in 0..3 {
                    engine.step(&mut state, &input, &mut output);
                }
                let before = ALLOCATIONS.load(Ordering::SeqCst);
                for _ in 0..50 {
                    engine.step(&mut state, &input, &mut output);
                    engine.observe(&mut state, &input);
                }
                ALLOCATIONS.load(Ordering::SeqCst) - before
            });
            let precision = engine.precision();
            eprintln!(
                "{precision} batch {batch}: {allocations} allocations in 100 steps inside a \
                 rayon pool"
            );
            let last = allocations::LAST.load(Ordering::SeqCst);
            assert_eq!(
                allocations, 0,
                "{precision} batch {batch} (the last of {last} bytes)"
            );
        }
        // From a thread outside every pool, the work goes through rayon's global injector queue
        // (only this thread's allocations are counted: the hand-over's blocks are made here).
        let mut state = engine.state(3);
        let (input, mut output) = (vec![0.5; 3 * FEATURES], vec![0.0; 3 * FEATURES]);
        for _ in 0..3 {
            engine.step(&mut state, &input, &mut output);
        }
        COUNTED.set(true);
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for _ in 0..100 {
            engine.step(&mut state, &input, &mut output);
        }
        let outside = ALLOCATIONS.load(Ordering::SeqCst) - before;
        COUNTED.set(false);
        eprintln!("batch 3: {outside} allocations in 100 steps from outside every rayon pool");
    }
}
