//! Rollout benchmarks: a DAE-LSTM rolled out 300 frames after a 50-frame seed, by the hand-written
//! inference engine (`predict::engine`) and by burn's own stepping (`DaeLstm::step` on
//! `Device::flex()`), at the `cpu` and `paper` presets' sizes with random weights, 54 features as
//! in Human3.6M; plus the latency of one engine step at batch 1. The engine with bf16 and int8
//! weights (`Precision::Bf16`, `Precision::Int8`) runs beside the f32 one at batch 1, where a step
//! streams the weights once ("engine-bf16", "PRESET-int8", ...). Throughput is in predicted frames
//! (batch x 300), for the step latency in weight bytes read. Run with `cargo bench --bench
//! rollout`; the batch-1 engine cases alone with
//! `cargo bench --bench rollout -- 'engine step|/engine(-bf16|-int8)?/1$'`.
//!
//! Each rollout primes the state on the seed the fastest way its implementation offers: burn runs
//! one `forward` over the seed (the D-AE filters all 50 frames in one product), the engine
//! `observe`s the first 49 frames (no read-out, no D-AE) and `step`s the last one.

use std::hint::black_box;
use std::time::Duration;

use burn::prelude::*;
use burn::tensor::{Distribution, TensorData};
use criterion::{
    BenchmarkId, Criterion, SamplingMode, Throughput, criterion_group, criterion_main,
};
use daelstm_core::model::dae::DaeConfig;
use daelstm_core::model::dae_lstm::{DaeLstm, DaeLstmConfig};
use daelstm_core::model::lstm::Lstm3Config;
use daelstm_core::model::next_pose::NextPose;
use daelstm_core::predict::engine::{Engine, EngineState, Precision};

/// Pose features (Human3.6M's kept dimensions).
const FEATURES: usize = 54;
/// Seed frames that prime the state.
const SEED: usize = 50;
/// Predicted frames.
const FRAMES: usize = 300;

/// The presets of `daelstm train`: (name, LSTM units of each of 3 layers, D-AE units of each of 3
/// hidden layers).
const PRESETS: [(&str, usize, usize); 2] = [("cpu", 512, 1024), ("paper", 1000, 3000)];

fn model(lstm: usize, dae: usize, device: &Device) -> DaeLstm {
    device.seed(7);
    DaeLstmConfig::new(
        Lstm3Config::new(FEATURES).with_hidden(lstm),
        DaeConfig::new(FEATURES).with_hidden(dae),
    )
    .init(device)
}

/// Seed poses `[batch, SEED, FEATURES]`, uniform in [0, 1) like min-max normalised features.
fn seed_values(batch: usize, device: &Device) -> Vec<f32> {
    Tensor::<3>::random([batch, SEED, FEATURES], Distribution::Default, device)
        .into_data()
        .iter::<f32>()
        .collect()
}

/// The engine's rollout: returns the last predicted poses `[batch * FEATURES]` (in `pose`).
fn engine_rollout(
    engine: &Engine,
    state: &mut EngineState,
    seed: &[Vec<f32>],
    pose: &mut Vec<f32>,
    next: &mut Vec<f32>,
) {
    state.reset();
    let (last, primed) = seed.split_last().expect("a seed");
    for frame in primed {
        engine.observe(state, frame);
    }
    engine.step(state, last, pose);
    for _ in 1..FRAMES {
        engine.step(state, pose, next);
        std::mem::swap(pose, next);
    }
}

/// burn's rollout, the way `predict::Trained::rollout` does it.
fn burn_rollout(model: &DaeLstm, seed: &Tensor<3>) -> Vec<f32> {
    let [batch, time, features] = seed.dims();
    let (outputs, mut state) = model.forward(seed.clone(), None);
    let mut pose = outputs
        .slice(burn::tensor::s![.., time - 1, ..])
        .reshape([batch, features]);
    for _ in 1..FRAMES {
        let (next, s) = model.step(pose, Some(state));
        pose = next;
        state = s;
    }
    pose.into_data().iter::<f32>().collect()
}

fn rollout(c: &mut Criterion) {
    let device = Device::flex();
    for (name, lstm, dae) in PRESETS {
        let model = model(lstm, dae, &device);
        let engine = Engine::from_model(&model);
        let rounded =
            [Precision::Bf16, Precision::Int8].map(|p| Engine::from_model_with(&model, p));
        let mut group = c.benchmark_group(format!("rollout {name} (LSTM 3x{lstm}, D-AE 3x{dae})"));
        // An iteration is a whole rollout, up to ~20 s for burn at the paper's sizes: criterion's
        // least, ten flat samples of one rollout each after a one-rollout warm-up.
        group
            .sample_size(10)
            .sampling_mode(SamplingMode::Flat)
            .warm_up_time(Duration::from_millis(1))
            .measurement_time(Duration::from_secs(1));
        for batch in [1, 16] {
            group.throughput(Throughput::Elements((batch * FRAMES) as u64));
            let values = seed_values(batch, &device);
            // The seed frame by frame, `[batch * FEATURES]` each, for the engine.
            let frames: Vec<Vec<f32>> = (0..SEED)
                .map(|t| {
                    (0..batch)
                        .flat_map(|b| &values[(b * SEED + t) * FEATURES..][..FEATURES])
                        .copied()
                        .collect()
                })
                .collect();
            let mut state = engine.state(batch);
            let (mut pose, mut next) = (vec![0.0; batch * FEATURES], vec![0.0; batch * FEATURES]);
            group.bench_function(BenchmarkId::new("engine", batch), |b| {
                b.iter(|| {
                    engine_rollout(&engine, &mut state, &frames, &mut pose, &mut next);
                    black_box(&pose);
                })
            });
            for rounded in rounded.iter().filter(|_| batch == 1) {
                let mut state = rounded.state(batch);
                let id = format!("engine-{}", rounded.precision());
                group.bench_function(BenchmarkId::new(id, batch), |b| {
                    b.iter(|| {
                        engine_rollout(rounded, &mut state, &frames, &mut pose, &mut next);
                        black_box(&pose);
                    })
                });
            }
            let seed =
                Tensor::<3>::from_data(TensorData::new(values, [batch, SEED, FEATURES]), &device);
            group.bench_function(BenchmarkId::new("burn", batch), |b| {
                b.iter(|| black_box(burn_rollout(&model, &seed)))
            });
        }
        group.finish();
    }
}

fn step_latency(c: &mut Criterion) {
    let device = Device::flex();
    let mut group = c.benchmark_group("engine step, batch 1");
    group
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for (name, lstm, dae) in PRESETS {
        let model = model(lstm, dae, &device);
        for precision in [Precision::F32, Precision::Bf16, Precision::Int8] {
            let engine = Engine::from_model_with(&model, precision);
            let id = match precision {
                Precision::F32 => name.to_string(),
                _ => format!("{name}-{precision}"),
            };
            eprintln!(
                "{id}: {:.1} MB of weights read per step",
                engine.weight_bytes() as f64 / 1e6
            );
            let mut state = engine.state(1);
            let input = vec![0.5; FEATURES];
            let mut output = vec![0.0; FEATURES];
            group.throughput(Throughput::Bytes(engine.weight_bytes() as u64));
            group.bench_function(id, |b| {
                b.iter(|| engine.step(&mut state, black_box(&input), &mut output))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, step_latency, rollout);
criterion_main!(benches);
