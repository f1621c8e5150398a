//! One LSTM layer by hand: its packed weights, its forward and backward passes through time.

use burn::nn::{Linear, Lstm};
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::TensorData;

use super::matmul::{column_sums, matmul};
use super::values;
use crate::activation::{sigmoid, tanh};
use crate::panels::Panels;

/// One LSTM layer's weights, packed for the products: the four gates side by side in the order
/// input, forget, output, cell (each `hidden` columns wide).
pub(super) struct Packed {
    pub(super) inputs: usize,
    pub(super) hidden: usize,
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

pub(super) fn gates(lstm: &Lstm) -> [&burn::nn::GateController; 4] {
    assert!(
        lstm.batch_first,
        "hand-written BPTT runs batch-first LSTM layers"
    );
    crate::model::next_pose::lstm_gates(lstm)
}

impl Packed {
    pub(super) fn new(lstm: &Lstm) -> Packed {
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
    pub(super) fn pack_input(&mut self) {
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

/// What one layer's forward pass keeps for the backward pass; all time-major.
pub(super) struct LayerTape {
    /// The layer's input `[time, batch, inputs]`.
    pub(super) x: Vec<f32>,
    /// Gate activations `[time, batch, 4 hidden]`; overwritten by the gate pre-activation
    /// gradients in the backward pass.
    pub(super) gates: Vec<f32>,
    /// Cell states `[time, batch, hidden]`.
    pub(super) c: Vec<f32>,
    /// `tanh` of the cell states.
    pub(super) tc: Vec<f32>,
    /// Hidden states `[time, batch, hidden]` before dropout.
    pub(super) h: Vec<f32>,
    /// The dropout mask on the layer's output (kept values scaled by `1 / keep`), if any.
    pub(super) mask: Option<Vec<f32>>,
    /// The state the layer started from (zeros when `None`).
    pub(super) init: Option<State>,
}

/// One layer's recurrent state, or its gradient: hidden and cell values, `[batch, hidden]` each.
#[derive(Clone)]
pub(super) struct State {
    pub(super) h: Vec<f32>,
    pub(super) c: Vec<f32>,
}

/// The forward pass of one layer over `x` `[time, batch, inputs]` from `init` (zeros if `None`).
pub(super) fn layer_forward(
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
pub(super) struct LayerGrads {
    pub(super) wx: Vec<f32>,
    pub(super) wh: Vec<f32>,
    pub(super) bias: Vec<f32>,
}

impl LayerGrads {
    pub(super) fn add(&mut self, other: &LayerGrads) {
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
pub(super) fn layer_backward(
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

/// Splits packed gradients back into the layer's eight `Linear`s and registers them.
pub(super) fn register(
    layer: &Lstm,
    w: &Packed,
    g: LayerGrads,
    grads: &mut GradientsParams,
    device: &Device,
) {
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
