//! A crowd of steered characters: the shipped steering model (`models/bandai-steer-dae-lstm`,
//! LSTM 3 x 256, D-AE 3 x 256, 69 features) driving N characters in one batch, each along a
//! built-in script of `daelstm drive`. A step is what a game pays per model frame: every
//! character's control set, one batched engine step, the root decoded and every joint's rotation
//! read out. Run with `cargo bench --bench crowd`; `scripts/bench-crowd-vs-torch` runs it beside
//! PyTorch.
//!
//! - `steered step/N`: one step of N characters, in character-steps per second. A 60 Hz game
//!   has 16.7 ms a frame; the step's time says how many characters fit.
//! - `steered rollout/200`: priming on a 50-frame seed and 300 steered steps, the shape of
//!   `torch_reference.py rollout --batch 200`, which times a bare LSTM and D-AE.

use std::hint::black_box;
use std::time::Duration;

use criterion::{
    BenchmarkId, Criterion, SamplingMode, Throughput, criterion_group, criterion_main,
};
use daelstm_core::io::bvh::load_bvh;
use daelstm_core::predict::drive::{Course, Script};
use daelstm_core::predict::predictor::{Model, Predictor};
use ndarray::{Array2, s};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
/// Seed frames that prime each character.
const SEED: usize = 50;
/// Steps of the rollout case.
const FRAMES: usize = 300;

/// Character i follows the i-th built-in script, in turn.
fn course(predictor: &Predictor) -> Course {
    let scripts = (0..predictor.batch())
        .map(|i| Script::in_turn(i, 60.0))
        .collect();
    Course::new(predictor, scripts).expect("a steerable model")
}

fn crowd(c: &mut Criterion) {
    let model = Model::load(format!("{ROOT}/models/bandai-steer-dae-lstm")).expect("shipped");
    let walk = load_bvh(format!(
        "{ROOT}/tests/fixtures/bandai2/dataset-2_walk_normal_008.bvh"
    ))
    .expect("fixture");
    let n = walk.num_frames();
    let seed: Array2<f64> = walk.frames.slice(s![n - SEED.., ..]).to_owned();
    let fps = model.fps();

    let mut group = c.benchmark_group("crowd (LSTM 3x256, D-AE 3x256, 69 features)");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for characters in [1, 16, 200, 400] {
        let seeds = vec![seed.view(); characters];
        let mut predictor = Predictor::batched(&model, &seeds).expect("seeds fit");
        let mut course = course(&predictor);
        eprintln!(
            "{characters} characters: {} bytes of engine state each, {} of it the LSTM's h and c",
            predictor.state_bytes() / characters,
            predictor.recurrent_bytes() / characters
        );
        let mut t = 0;
        group.throughput(Throughput::Elements(characters as u64));
        group.bench_function(BenchmarkId::new("steered step", characters), |b| {
            b.iter(|| {
                // Scripts hold their last command past 60 s; the walk goes on.
                course
                    .steer(&mut predictor, t as f64 / fps)
                    .expect("steers");
                predictor.advance();
                t += 1;
                black_box(predictor.pose(characters - 1).root)
            })
        });
    }
    // The model alone, without the predictor's work per character: what the step costs the
    // engine's products.
    let engine = model.engine();
    let mut state = engine.state(200);
    let input = vec![0.5; 200 * engine.features()];
    let mut output = input.clone();
    group.throughput(Throughput::Elements(200));
    group.bench_function(BenchmarkId::new("engine step", 200), |b| {
        b.iter(|| engine.step(&mut state, black_box(&input), &mut output))
    });
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .measurement_time(Duration::from_secs(5));
    let characters = 200;
    let seeds = vec![seed.view(); characters];
    group.throughput(Throughput::Elements((characters * FRAMES) as u64));
    group.bench_function(BenchmarkId::new("steered rollout", characters), |b| {
        b.iter(|| {
            let mut predictor = Predictor::batched(&model, &seeds).expect("seeds fit");
            let mut course = course(&predictor);
            for t in 0..FRAMES {
                course
                    .steer(&mut predictor, t as f64 / fps)
                    .expect("steers");
                predictor.advance();
            }
            black_box(predictor.pose(0).root)
        })
    });
    group.finish();
}

criterion_group!(benches, crowd);
criterion_main!(benches);
