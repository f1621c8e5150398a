//! The engine's tests: against burn's forward pass, for each precision, and for allocation.

use super::weights::{Bf16, Weight, quantise};
use super::*;
use crate::model::dae::DaeConfig;
use crate::model::dae_lstm::DaeLstmConfig;
use crate::model::erd::ErdConfig;
use crate::model::lstm::{Lstm3, Lstm3Config};
use crate::model::next_pose::tests::seeded;
use burn::tensor::Distribution;

// Sizes chosen so that rows need padding (7, 37 and 100 are no multiples of 8), tiles have
// remainders (7 rows, batch 3) and the larger layers take the parallel path at batch 3.
const FEATURES: usize = 7;

/// A model and its name in the tests' messages.
type Named = (&'static str, Box<dyn NextPose>);

/// The engine's models with random weights, and the RNG's lock: hold it while drawing poses,
/// since another test's draw in between would change what a seeded test sees.
fn models(device: &Device) -> (std::sync::MutexGuard<'static, ()>, Vec<Named>) {
    let rng = seeded(device, 21);
    let models: Vec<Named> = vec![
        (
            "LSTM-3LR",
            Box::new(Lstm3Config::new(FEATURES).with_hidden(100).init(device)),
        ),
        (
            "ERD",
            Box::new(
                ErdConfig::new(FEATURES)
                    .with_encoder(24)
                    .with_lstm_hidden(37)
                    .with_decoder(vec![30, 13])
                    .init(device),
            ),
        ),
        (
            "residual ERD",
            Box::new(crate::model::erd::tests::random_residual(
                ErdConfig::new(FEATURES)
                    .with_encoder(24)
                    .with_lstm_hidden(37)
                    .with_decoder(vec![30, 13]),
                device,
            )),
        ),
        (
            "DAE-LSTM",
            Box::new(
                DaeLstmConfig::new(
                    Lstm3Config::new(FEATURES).with_hidden(100),
                    DaeConfig::new(FEATURES).with_hidden(150),
                )
                .init(device),
            ),
        ),
        ("residual DAE-LSTM", Box::new(residual_dae_lstm(device))),
    ];
    (rng, models)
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
    let (_rng, models) = models(&device);
    for (name, model) in models {
        let model = &*model;
        let forward = |poses| model.forward(poses, None).0;
        // 40: a small crowd, many tile pairs per row block.
        steps_like(name, &Engine::from_model(model), forward, &[1, 3, 9, 40]);
    }
}

/// Steps `engine` over random poses at each batch size, with the CPU's best kernel and, where
/// that is another, the portable one, and checks it against burn's `forward`.
fn steps_like(
    name: &str,
    engine: &Engine,
    forward: impl Fn(Tensor<3>) -> Tensor<3>,
    batches: &[usize],
) {
    let device = Device::flex();
    assert_eq!(engine.features(), FEATURES);
    for engine in &kernels(engine) {
        for &batch in batches {
            let time = 10;
            let poses =
                Tensor::<3>::random([batch, time, FEATURES], Distribution::Default, &device);
            let expected = values(forward(poses.clone()));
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

/// The S-RNN's graph, plain and residual: sixteen LSTM states over shared weights, padded
/// nodes and the scatter back into the pose give burn's forward pass, for every kernel and from
/// the batch where panels take over.
#[test]
fn steps_an_srnn_like_burn_forward() {
    use crate::model::srnn::SrnnConfig;
    let device = Device::flex();
    let _rng = seeded(&device, 22);
    // Seven features; the left arm holds two, the right one: the arm kind pads a node.
    let nodes = vec![vec![6], vec![0], vec![1, 4], vec![2, 5], vec![3]];
    assert_eq!(nodes.iter().map(Vec::len).sum::<usize>(), FEATURES);
    for residual in [false, true] {
        let config = SrnnConfig::new(FEATURES, nodes.clone())
            .with_edge_hidden(37)
            .with_node_hidden(20)
            .with_encoder(13)
            .with_residual(Some(residual));
        // A residual read-out starts at zero: take a plain one's random weights.
        let model = config.init(&device).load_record(
            config
                .clone()
                .with_residual(Some(false))
                .init(&device)
                .into_record(),
        );
        let name = format!("S-RNN, residual {residual}");
        let forward = |poses| model.forward(poses, None).0;
        steps_like(&name, &Engine::from_srnn(&model), forward, &[1, 3, 9]);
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
    let (_rng, models) = models(&device);
    for (name, model) in models {
        let model = &*model;
        let f32_engine = Engine::from_model(model);
        let engine = Engine::from_model_with(model, precision);
        assert_eq!(engine.precision(), precision);
        for engine in &kernels(&engine) {
            for batch in [1, 3, 9] {
                let time = 10;
                let poses =
                    Tensor::<3>::random([batch, time, FEATURES], Distribution::Default, &device);
                let expected = values(model.forward(poses.clone(), None).0);
                let poses = values(poses);
                let got = run(engine, &mut engine.state(batch), &poses, time);
                let exact = run(&f32_engine, &mut f32_engine.state(batch), &poses, time);
                let (diff, from_f32) = (max_abs_diff(&got, &expected), max_abs_diff(&got, &exact));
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
    let (_rng, models) = models(&device);
    for (name, model) in models {
        let model = &*model;
        let engine = Engine::from_model(model);
        let (batch, time) = (5, 4);
        let _ = engine.state(batch);
        let portable = Engine {
            kernel: Kernel::Portable,
            ..Engine::from_model(model)
        };
        let poses = Tensor::<3>::random([batch, time, FEATURES], Distribution::Default, &device);
        let expected = values(model.forward(poses.clone(), None).0);
        let got = run(&engine, &mut portable.state(batch), &values(poses), time);
        let diff = max_abs_diff(&got, &expected);
        assert!(diff < 1e-5, "{name}: outputs differ by {diff}");
    }
}

#[test]
fn state_carries_across_calls_and_reset_restarts() {
    let device = Device::flex();
    let (_rng, models) = models(&device);
    for (name, model) in models {
        let model = &*model;
        let engine = Engine::from_model(model);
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
fn two_layer_lstm() -> Lstm3 {
    let device = Device::flex();
    let _rng = seeded(&device, 1);
    Lstm3Config::new(FEATURES)
        .with_hidden(10)
        .with_layers(2)
        .init(&device)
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
    let (_rng, mut models) = models(&device);
    let (_, model) = models.pop().expect("the DAE-LSTM");
    let model = &*model;
    let engine = Engine::from_model(model);
    let bf16 = Engine::from_model_with(model, Precision::Bf16);
    let int8 = Engine::from_model_with(model, Precision::Int8);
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

/// Stepping some rows of a crowd gives each sequence what stepping it alone gives, however
/// often it was left out; sizes either side of the panel batch take both tiles.
#[test]
fn stepping_some_rows_leaves_the_others_as_they_were() {
    let device = Device::flex();
    let (_rng, models) = models(&device);
    for (name, model) in models {
        let model = &*model;
        let engine = Engine::from_model(model);
        let (batch, time, f) = (40, 6, FEATURES);
        let poses = values(Tensor::<3>::random(
            [batch, time, f],
            Distribution::Default,
            &device,
        ));
        let (mut state, mut spare) = (engine.state(batch), engine.state(batch));
        // Sequence b steps on the frames t where (b + t) % 3 != 0, and every one on the last.
        let steps = |b: usize, t: usize| !(b + t).is_multiple_of(3) || t == time - 1;
        let mut done = vec![0usize; batch];
        let mut got = vec![Vec::new(); batch];
        for t in 0..time {
            let rows: Vec<usize> = (0..batch).filter(|&b| steps(b, t)).collect();
            let input: Vec<f32> = rows
                .iter()
                .flat_map(|&b| poses[(b * time + done[b]) * f..][..f].to_vec())
                .collect();
            let mut output = vec![0.0; input.len()];
            assert!(engine.step_rows(&mut state, &mut spare, &rows, &input, &mut output));
            for (q, &b) in rows.iter().enumerate() {
                got[b].extend_from_slice(&output[q * f..(q + 1) * f]);
                done[b] += 1;
            }
        }
        for b in 0..batch {
            let alone = run(
                &engine,
                &mut engine.state(1),
                &poses[b * time * f..][..done[b] * f],
                done[b],
            );
            let diff = max_abs_diff(&got[b], &alone);
            assert!(diff < 1e-5, "{name}, sequence {b}: differs by {diff}");
        }
        assert!(done.iter().any(|&d| d < time), "some steps were left out");
    }
}
