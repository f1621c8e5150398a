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

use burn::nn::activation::Activation;
use burn::nn::{Linear, Lstm};
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::{Distribution, TensorData};

use crate::activation::{sigmoid, tanh};
use crate::panels::Panels;

mod fed_back;
pub(crate) use fed_back::{Rollout, train_step_fed_back};

/// Whether [`train_step`] should be used on `device`: on burn's CPU backend it is several times
/// faster than the autodiff graph; on a GPU the graph stays on the device and is used instead.
/// `DAELSTM_GRAPH_BACKWARD=1` forces the graph everywhere (to compare the two).
pub fn is_worthwhile(device: &Device) -> bool {
    device.clone().inner() == Device::flex()
        && std::env::var_os("DAELSTM_GRAPH_BACKWARD").is_none_or(|v| v.is_empty() || v == "0")
}

/// One LSTM layer's weights, packed for the products: the four gates side by side in the order
/// input, forget, output, cell (each `hidden` columns wide).
struct Packed {
    inputs: usize,
    hidden: usize,
    /// `[inputs, 4 hidden]`, row-major.
    wx: Vec<f32>,
    /// `[hidden, 4 hidden]`, row-major.
    wh: Vec<f32>,
    /// `[4 hidden]`: the input and the hidden transform's biases summed.
    bias: Vec<f32>,
    /// `wh` and its transpose packed for the per-step products (on CPUs with AVX-512).
    recurrent: Option<(Panels, Panels)>,
    /// `wx` and its transpose packed likewise, for layers run one frame at a time
    /// ([`Packed::pack_input`]).
    input: Option<(Panels, Panels)>,
}

/// A tensor's values on the host, row-major.
pub(crate) fn values<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
    tensor
        .into_data()
        .try_into_vec::<f32>()
        .expect("f32 values")
}

fn gates(lstm: &Lstm) -> [&burn::nn::GateController; 4] {
    assert!(
        !lstm.input_forget && lstm.clip.is_none() && !lstm.reverse && lstm.batch_first,
        "hand-written BPTT supports plain batch-first LSTM layers only"
    );
    assert!(
        matches!(lstm.gate_activation, Activation::Sigmoid(_))
            && matches!(lstm.cell_activation, Activation::Tanh(_))
            && matches!(lstm.hidden_activation, Activation::Tanh(_)),
        "hand-written BPTT expects sigmoid gates and tanh cell and hidden activations"
    );
    let forget = lstm.forget_gate.as_ref().expect("a forget gate");
    [&lstm.input_gate, forget, &lstm.output_gate, &lstm.cell_gate]
}

impl Packed {
    fn new(lstm: &Lstm) -> Packed {
        let hidden = lstm.d_hidden;
        let [inputs, _] = lstm.input_gate.input_transform.weight.dims();
        let g4 = 4 * hidden;
        let mut wx = vec![0.0; inputs * g4];
        let mut wh = vec![0.0; hidden * g4];
        let mut bias = vec![0.0; g4];
        for (q, gate) in gates(lstm).into_iter().enumerate() {
            // burn's Linear weights are `[d_input, d_output]`.
            let w = values(gate.input_transform.weight.val());
            for (row, src) in wx.chunks_exact_mut(g4).zip(w.chunks_exact(hidden)) {
                row[q * hidden..(q + 1) * hidden].copy_from_slice(src);
            }
            let w = values(gate.hidden_transform.weight.val());
            for (row, src) in wh.chunks_exact_mut(g4).zip(w.chunks_exact(hidden)) {
                row[q * hidden..(q + 1) * hidden].copy_from_slice(src);
            }
            let b = &mut bias[q * hidden..(q + 1) * hidden];
            for t in [&gate.input_transform, &gate.hidden_transform] {
                if let Some(bt) = &t.bias {
                    b.iter_mut()
                        .zip(values(bt.val()))
                        .for_each(|(b, v)| *b += v);
                }
            }
        }
        let recurrent = Panels::new(&wh, hidden, g4, false).zip(Panels::new(&wh, g4, hidden, true));
        Packed {
            inputs,
            hidden,
            wx,
            wh,
            bias,
            recurrent,
            input: None,
        }
    }

    /// Packs `wx` too, for a layer that also runs frame by frame (skinny input products).
    fn pack_input(&mut self) {
        let (inputs, g4) = (self.inputs, 4 * self.hidden);
        self.input =
            Panels::new(&self.wx, inputs, g4, false).zip(Panels::new(&self.wx, g4, inputs, true));
    }

    /// The packed input products, for products of `rows` rows: only a frame's few rows gain
    /// from them, whole windows are faster through `gemm`.
    fn input_panels(&self, rows: usize) -> Option<&(Panels, Panels)> {
        self.input.as_ref().filter(|_| rows <= 64)
    }
}

/// `c = a * b` (or `c += a * b` when `accumulate`) for row-major `a` `[m, k]` (`a_t`: `a` is stored
/// as `[k, m]`) and `b` `[k, n]` (`b_t`: stored as `[n, k]`), `c` `[m, n]`.
#[allow(clippy::too_many_arguments)]
fn matmul(
    m: usize,
    n: usize,
    k: usize,
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    c: &mut [f32],
    accumulate: bool,
) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            c[..m * n].fill(0.0);
        }
        return;
    }
    // gemm's strides: (column stride, row stride) of each operand.
    let (a_cs, a_rs) = if a_t { (m, 1) } else { (1, k) };
    let (b_cs, b_rs) = if b_t { (k, 1) } else { (1, n) };
    let threads = rayon::current_num_threads();
    let parallelism = if threads > 1 && m * n * k >= 1 << 18 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: the asserts above keep every index the strides produce inside the slices.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.as_ptr(),
            a_cs as isize,
            a_rs as isize,
            b.as_ptr(),
            b_cs as isize,
            b_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// What one layer's forward pass keeps for the backward pass; all time-major.
struct LayerTape {
    /// The layer's input `[time, batch, inputs]`.
    x: Vec<f32>,
    /// Gate activations `[time, batch, 4 hidden]`; overwritten by the gate pre-activation
    /// gradients in the backward pass.
    gates: Vec<f32>,
    /// Cell states `[time, batch, hidden]`.
    c: Vec<f32>,
    /// `tanh` of the cell states.
    tc: Vec<f32>,
    /// Hidden states `[time, batch, hidden]` before dropout.
    h: Vec<f32>,
    /// The dropout mask on the layer's output (kept values scaled by `1 / keep`), if any.
    mask: Option<Vec<f32>>,
    /// The state the layer started from (zeros when `None`).
    init: Option<State>,
}

/// One layer's recurrent state, or its gradient: hidden and cell values, `[batch, hidden]` each.
#[derive(Clone)]
struct State {
    h: Vec<f32>,
    c: Vec<f32>,
}

/// The forward pass of one layer over `x` `[time, batch, inputs]` from `init` (zeros if `None`).
fn layer_forward(
    w: &Packed,
    x: Vec<f32>,
    time: usize,
    batch: usize,
    init: Option<State>,
) -> LayerTape {
    let (hid, g4) = (w.hidden, 4 * w.hidden);
    let rows = time * batch;
    let mut gates = vec![0.0; rows * g4];
    match w.input_panels(rows) {
        Some((wx, _)) => wx.mul(rows, &x, &mut gates, false),
        None => matmul(
            rows, g4, w.inputs, &x, false, &w.wx, false, &mut gates, false,
        ),
    }
    for row in gates.chunks_exact_mut(g4) {
        row.iter_mut().zip(&w.bias).for_each(|(g, b)| *g += b);
    }
    let mut c = vec![0.0; rows * hid];
    let mut tc = vec![0.0; rows * hid];
    let mut h = vec![0.0; rows * hid];
    let step = batch * hid;
    for t in 0..time {
        let g = &mut gates[t * batch * g4..(t + 1) * batch * g4];
        let h_prev = match (t, &init) {
            (0, None) => None,
            (0, Some(s)) => Some(&s.h[..]),
            _ => Some(&h[(t - 1) * step..t * step]),
        };
        if let Some(h_prev) = h_prev {
            match &w.recurrent {
                Some((wh, _)) => wh.mul(batch, h_prev, g, true),
                None => matmul(batch, g4, hid, h_prev, false, &w.wh, false, g, true),
            }
        }
        let (c_done, c_now) = c.split_at_mut(t * step);
        let c_prev = match (t, &init) {
            (0, None) => None,
            (0, Some(s)) => Some(&s.c[..]),
            _ => Some(&c_done[(t - 1) * step..]),
        };
        let c_now = &mut c_now[..step];
        let tc_now = &mut tc[t * step..(t + 1) * step];
        let h_now = &mut h[t * step..(t + 1) * step];
        for b in 0..batch {
            let gr = &mut g[b * g4..(b + 1) * g4];
            let (sig, cand) = gr.split_at_mut(3 * hid);
            sig.iter_mut().for_each(|v| *v = sigmoid(*v));
            cand.iter_mut().for_each(|v| *v = tanh(*v));
            let (i, rest) = sig.split_at(hid);
            let (f, o) = rest.split_at(hid);
            let span = b * hid..(b + 1) * hid;
            let (cn, tn, hn) = (
                &mut c_now[span.clone()],
                &mut tc_now[span.clone()],
                &mut h_now[span.clone()],
            );
            match c_prev {
                Some(cp) => {
                    let cp = &cp[span];
                    for j in 0..hid {
                        cn[j] = f[j] * cp[j] + i[j] * cand[j];
                    }
                }
                None => {
                    for j in 0..hid {
                        cn[j] = i[j] * cand[j];
                    }
                }
            }
            for j in 0..hid {
                tn[j] = tanh(cn[j]);
                hn[j] = o[j] * tn[j];
            }
        }
    }
    LayerTape {
        x,
        gates,
        c,
        tc,
        h,
        mask: None,
        init,
    }
}

/// Gradients of one layer's packed weights.
struct LayerGrads {
    wx: Vec<f32>,
    wh: Vec<f32>,
    bias: Vec<f32>,
}

impl LayerGrads {
    fn add(&mut self, other: &LayerGrads) {
        for (a, b) in [
            (&mut self.wx, &other.wx),
            (&mut self.wh, &other.wh),
            (&mut self.bias, &other.bias),
        ] {
            a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
        }
    }
}

/// What one layer's backward pass returns: the weight gradients (if asked for), the gradient with
/// respect to the layer's input (if asked for) and that with respect to its initial state (if it
/// had one). Without weight gradients the tape's `gates` hold the gate pre-activation gradients,
/// for the caller to gather into one product with other frames'.
type LayerBackward = (Option<LayerGrads>, Option<Vec<f32>>, Option<State>);

/// The backward pass of one layer: `dy` is the gradient of the loss with respect to the layer's
/// output (after dropout), `[time, batch, hidden]`, and `d_end` that with respect to its final
/// state (from frames after `time`), if any.
fn layer_backward(
    w: &Packed,
    tape: &mut LayerTape,
    mut dy: Vec<f32>,
    (time, batch): (usize, usize),
    (weight_grads, input_grad): (bool, bool),
    d_end: Option<State>,
) -> LayerBackward {
    let (hid, g4) = (w.hidden, 4 * w.hidden);
    let step = batch * hid;
    if let Some(mask) = &tape.mask {
        dy.iter_mut().zip(mask).for_each(|(d, m)| *d *= m);
    }
    let (mut dh_next, mut dc_next) = match d_end {
        Some(State { h, c }) => (h, c),
        None => (vec![0.0; step], vec![0.0; step]),
    };
    for t in (0..time).rev() {
        let dz = &mut tape.gates[t * batch * g4..(t + 1) * batch * g4];
        let dy_t = &dy[t * step..(t + 1) * step];
        let tc_t = &tape.tc[t * step..(t + 1) * step];
        let c_prev = match (t, &tape.init) {
            (0, None) => None,
            (0, Some(s)) => Some(&s.c[..]),
            _ => Some(&tape.c[(t - 1) * step..t * step]),
        };
        for b in 0..batch {
            let span = b * hid..(b + 1) * hid;
            let gr = &mut dz[b * g4..(b + 1) * g4];
            let (gi, rest) = gr.split_at_mut(hid);
            let (gf, rest) = rest.split_at_mut(hid);
            let (go, gg) = rest.split_at_mut(hid);
            let (dyb, tcb) = (&dy_t[span.clone()], &tc_t[span.clone()]);
            let dhn = &dh_next[span.clone()];
            let dcn = &mut dc_next[span.clone()];
            let zero = [0.0f32; 0];
            let cp: &[f32] = c_prev.map_or(&zero, |c| &c[span.clone()]);
            for j in 0..hid {
                let (i, f, o, g) = (gi[j], gf[j], go[j], gg[j]);
                let dh = dyb[j] + dhn[j];
                let tcj = tcb[j];
                let dc = dh * o * (1.0 - tcj * tcj) + dcn[j];
                let cpj = if cp.is_empty() { 0.0 } else { cp[j] };
                gi[j] = dc * g * i * (1.0 - i);
                gf[j] = dc * cpj * f * (1.0 - f);
                go[j] = dh * tcj * o * (1.0 - o);
                gg[j] = dc * i * (1.0 - g * g);
                dcn[j] = dc * f;
            }
        }
        if t > 0 || tape.init.is_some() {
            // dh_{t-1} = dz_t W_h^T
            match &w.recurrent {
                Some((_, wh_t)) => wh_t.mul(batch, dz, &mut dh_next, false),
                None => matmul(batch, hid, g4, dz, false, &w.wh, true, &mut dh_next, false),
            }
        }
    }
    let rows = time * batch;
    let grads = weight_grads.then(|| {
        let dz = &tape.gates;
        let mut wh = vec![0.0; hid * g4];
        if time > 1 {
            let k = (time - 1) * batch;
            let (h, dz) = (&tape.h[..k * hid], &dz[batch * g4..]);
            matmul(hid, g4, k, h, true, dz, false, &mut wh, false);
        }
        if let Some(init) = &tape.init {
            let dz = &dz[..batch * g4];
            matmul(hid, g4, batch, &init.h, true, dz, false, &mut wh, true);
        }
        let mut wx = vec![0.0; w.inputs * g4];
        matmul(w.inputs, g4, rows, &tape.x, true, dz, false, &mut wx, false);
        let bias = column_sums(dz, g4);
        LayerGrads { wx, wh, bias }
    });
    let dz = &tape.gates;
    let dx = input_grad.then(|| {
        let mut dx = vec![0.0; rows * w.inputs];
        match w.input_panels(rows) {
            Some((_, wx_t)) => wx_t.mul(rows, dz, &mut dx, false),
            None => matmul(rows, w.inputs, g4, dz, false, &w.wx, true, &mut dx, false),
        }
        dx
    });
    let d_init = tape.init.is_some().then_some(State {
        h: dh_next,
        c: dc_next,
    });
    (grads, dx, d_init)
}

/// The sums of the columns of `m` `[rows, n]`: a bias gradient from its output gradients.
fn column_sums(m: &[f32], n: usize) -> Vec<f32> {
    let mut sums = vec![0.0; n];
    for row in m.chunks_exact(n) {
        sums.iter_mut().zip(row).for_each(|(s, v)| *s += v);
    }
    sums
}

/// `[a, b, c]` row-major values to `[b, a, c]`.
fn swap01(v: &[f32], a: usize, b: usize, c: usize) -> Vec<f32> {
    let mut out = vec![0.0; v.len()];
    for i in 0..a {
        for j in 0..b {
            out[(j * a + i) * c..][..c].copy_from_slice(&v[(i * b + j) * c..][..c]);
        }
    }
    out
}

/// The stack's forward pass, kept for its backward pass.
pub struct StackTape {
    packed: Vec<Packed>,
    tapes: Vec<LayerTape>,
    batch: usize,
    time: usize,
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

impl StackTape {
    /// Runs `x` `[batch, time, inputs]` up `layers` from zero states; `masks` (batch-first, one per
    /// layer, from [`dropout_masks`]) multiply every layer's output.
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
    fn backward_values(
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
    fn final_states(&self) -> Vec<State> {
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

/// Splits packed gradients back into the layer's eight `Linear`s and registers them.
fn register(layer: &Lstm, w: &Packed, g: LayerGrads, grads: &mut GradientsParams, device: &Device) {
    let (inputs, hid, g4) = (w.inputs, w.hidden, 4 * w.hidden);
    let columns = |m: &[f32], rows: usize, q: usize| -> Tensor<2> {
        let mut out = Vec::with_capacity(rows * hid);
        for row in m.chunks_exact(g4) {
            out.extend_from_slice(&row[q * hid..(q + 1) * hid]);
        }
        Tensor::from_data(TensorData::new(out, [rows, hid]), device)
    };
    let put = |grads: &mut GradientsParams, linear: &Linear, weight: Tensor<2>, bias: &[f32]| {
        grads.register(linear.weight.id, weight);
        if let Some(b) = &linear.bias {
            let bias = Tensor::<1>::from_data(TensorData::new(bias.to_vec(), [hid]), device);
            grads.register(b.id, bias);
        }
    };
    for (q, gate) in gates(layer).into_iter().enumerate() {
        let bias = &g.bias[q * hid..(q + 1) * hid];
        put(
            grads,
            &gate.input_transform,
            columns(&g.wx, inputs, q),
            bias,
        );
        put(grads, &gate.hidden_transform, columns(&g.wh, hid, q), bias);
    }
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::LayerDropout;
    use crate::model::lstm::tests::seeded;
    use crate::model::lstm::{Lstm3, Lstm3Config, split_next_pose, squared_error};
    use burn::module::ParamId;

    /// Every `Linear` of `layers` (then `extra`), named: `(name, weight id, bias id)`.
    pub(crate) fn linears<'a>(
        layers: &'a [Lstm],
        extra: &[(&str, &'a Linear)],
    ) -> Vec<(String, &'a Linear)> {
        let mut all = Vec::new();
        for (l, layer) in layers.iter().enumerate() {
            for (q, gate) in gates(layer).into_iter().enumerate() {
                let name = ["input", "forget", "output", "cell"][q];
                all.push((
                    format!("layer {l} {name} gate input"),
                    &gate.input_transform,
                ));
                all.push((
                    format!("layer {l} {name} gate hidden"),
                    &gate.hidden_transform,
                ));
            }
        }
        all.extend(extra.iter().map(|(n, l)| (n.to_string(), *l)));
        all
    }

    /// The largest difference between two gradients relative to the largest reference entry.
    fn relative<const D: usize>(a: &GradientsParams, b: &GradientsParams, id: ParamId) -> f32 {
        let (a, b) = (
            a.get::<D>(id).expect("gradient"),
            b.get::<D>(id).expect("reference gradient"),
        );
        let scale: f32 = b.clone().abs().max().into_scalar();
        let diff: f32 = (a - b).abs().max().into_scalar();
        diff / scale.max(1e-12)
    }

    /// Checks that `ours` holds the same gradient as `reference` for every `Linear`, within
    /// `tolerance` relative to the reference's largest entry; returns the worst ratio.
    pub(crate) fn assert_same_gradients(
        linears: &[(String, &Linear)],
        ours: &GradientsParams,
        reference: &GradientsParams,
        tolerance: f32,
    ) -> f32 {
        let mut worst = 0.0f32;
        for (name, linear) in linears {
            let w = relative::<2>(ours, reference, linear.weight.id);
            assert!(w < tolerance, "{name} weight: relative difference {w:e}");
            worst = worst.max(w);
            if let Some(bias) = &linear.bias {
                let b = relative::<1>(ours, reference, bias.id);
                assert!(b < tolerance, "{name} bias: relative difference {b:e}");
                worst = worst.max(b);
            }
        }
        assert_eq!(
            ours.len(),
            reference.len(),
            "the same parameters have gradients"
        );
        worst
    }

    /// burn's autodiff graph for `model`'s eq. 2 with the given dropout masks on every layer.
    fn graph_loss(
        model: &Lstm3,
        seen: Tensor<3>,
        target: Tensor<3>,
        masks: &Option<Vec<Tensor<3>>>,
    ) -> Tensor<1> {
        let mut x = seen;
        for (l, layer) in model.layers().iter().enumerate() {
            x = layer.forward(x, None).0;
            if let Some(m) = masks {
                x = x * m[l].clone().autodiff();
            }
        }
        squared_error(model.output().forward(x), target, None)
    }

    #[test]
    fn gradients_equal_burns_autodiff_graph() {
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 21);
        for (hidden, layers, rate, inputs) in [(12, 3, 0.5, 5), (7, 2, 0.0, 9), (33, 1, 0.25, 4)] {
            let mut model = Lstm3Config::new(inputs)
                .with_hidden(hidden)
                .with_layers(layers)
                .init(&device);
            model.set_layer_dropout(rate);
            // Inputs in [-1.5, 1.5]: gates saturate in places, as in training.
            let poses =
                Tensor::<3>::random([3, 11, inputs], Distribution::Uniform(-1.5, 1.5), &device);
            let (seen, target) = split_next_pose(poses);
            let masks = dropout_masks(rate, layers, [3, 10, hidden], &device.clone().inner());
            let reference = graph_loss(&model, seen.clone(), target.clone(), &masks);
            let reference_value: f32 = reference.clone().into_scalar();
            let reference = GradientsParams::from_grads(reference.backward(), &model);
            let tape = StackTape::forward(model.layers(), seen.inner(), masks.as_deref());
            let (loss, ours) = train_step_with(&model, model.layers(), tape, &device, |top| {
                squared_error(model.output().forward(top), target, None)
            });
            let value: f32 = loss.into_scalar();
            assert!(
                ((value - reference_value) / reference_value).abs() < 1e-5,
                "loss {value} vs {reference_value}"
            );
            let linears = linears(model.layers(), &[("read-out", model.output())]);
            let worst = assert_same_gradients(&linears, &ours, &reference, 1e-4);
            eprintln!(
                "hidden {hidden}, {layers} layers, dropout {rate}: worst relative gradient difference {worst:e}"
            );
        }
    }

    #[test]
    fn matmul_transposes() {
        // a [2,3], b [3,2]
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let b = [1.0, 0.5, -1.0, 2.0, 0.0, 1.0];
        let mut c = [0.0; 4];
        matmul(2, 2, 3, &a, false, &b, false, &mut c, false);
        assert_eq!(c, [-1.0, 7.5, -1.0, 18.0]);
        let at = [1.0, 4.0, 2.0, 5.0, 3.0, 6.0];
        let bt = [1.0, -1.0, 0.0, 0.5, 2.0, 1.0];
        let mut d = [1.0; 4];
        matmul(2, 2, 3, &at, true, &bt, true, &mut d, true);
        assert_eq!(d, [0.0, 8.5, 0.0, 19.0]);
    }
}
