//! The predictor's promise to engines: once primed, a step allocates nothing. A counting global
//! allocator sees every allocation of the process, so this file holds this one test alone.
//!
//! The loop runs inside a rayon pool, as an engine's frame loop should: from outside every pool,
//! rayon hands each parallel layer to its global pool through a queue that allocates a block every
//! 63 hand-overs (see `daelstm_core::predict::engine`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use burn::prelude::Device;
use daelstm_core::features::{Normalizer, RootMotion, Scaling, vector_joints};
use daelstm_core::io::bvh::load_bvh;
use daelstm_core::model::dae::DaeConfig;
use daelstm_core::model::dae_lstm::DaeLstmConfig;
use daelstm_core::model::lstm::Lstm3Config;
use daelstm_core::predict::drive::{Course, Script};
use daelstm_core::predict::predictor::{Model, Predictor};
use daelstm_core::run::{ModelKind, RunState};

mod common;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_allocate_nothing_once_primed() {
    let walk = load_bvh(common::fixture("cmu/131_01.bvh")).unwrap();
    // As `daelstm train` prepares BVH takes: horizontal positions as steps, so that every step
    // also runs the foot plant's forward kinematics, and joints near gimbal lock (a thumb, a
    // shoulder and a wrist here) as rotation vectors, turned back into angles every step.
    let encoded = RootMotion::Steps.encode(&walk.skeleton, walk.frames.view());
    let near = vector_joints(&walk.skeleton, &[encoded.view()]);
    assert!(near.len() >= 3, "{near:?}");
    let normalizer = Normalizer::fit_joints(
        Scaling::MinMax,
        &[encoded.view()],
        &walk.skeleton.euler_columns(),
        &near,
    )
    .unwrap();
    let dim = normalizer.feature_dim();
    let config = DaeLstmConfig::new(
        Lstm3Config::new(dim).with_hidden(256),
        DaeConfig::new(dim).with_hidden(512),
    );
    let mut run = RunState::in_code(
        ModelKind::DaeLstm,
        serde_json::to_value(&config).unwrap(),
        (*walk.skeleton).clone(),
        walk.fps,
        normalizer,
        "tests/fixtures/cmu/131_01.bvh",
    );
    run.root = RootMotion::Steps;
    let model = Model::new(run, &config.init(&Device::flex()));
    let seed = walk.frames.slice(ndarray::s![0..50, ..]);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    // A worker's first steal allocates once (crossbeam's epoch registration): make both steal
    // before counting; the second half of a join that waits for the first runs on the other one.
    pool.install(|| {
        let barrier = std::sync::Barrier::new(2);
        rayon::join(|| barrier.wait(), || barrier.wait());
    });
    for batch in [1, 16] {
        let seeds = vec![seed; batch];
        pool.install(|| {
            let mut predictor = Predictor::batched(&model, &seeds).unwrap();
            // Warm-up: the first steps may start the thread pool.
            for _ in 0..5 {
                predictor.advance();
            }
            let before = ALLOCATIONS.load(Ordering::Relaxed);
            let mut checksum = 0.0;
            for _ in 0..100 {
                predictor.advance();
                checksum += predictor.pose(batch - 1).rotations[1].x;
            }
            let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
            assert!(checksum.is_finite());
            assert_eq!(
                allocations, 0,
                "batch {batch}: {allocations} allocations in 100 steps"
            );
        });
    }
    // The shipped steering model, each character steered by a script before every step: the
    // facing track and the foot plant in its facing allocate nothing either.
    let steer = Model::load(common::root().join("models/bandai-steer-dae-lstm")).unwrap();
    let take = load_bvh(common::fixture("bandai2/dataset-2_walk_normal_008.bvh")).unwrap();
    let seeds = vec![take.frames.slice(ndarray::s![..50, ..]); 8];
    pool.install(|| {
        let mut predictor = Predictor::batched(&steer, &seeds).unwrap();
        let scripts = (0..8).map(|i| Script::in_turn(i, 10.0)).collect();
        let mut course = Course::new(&predictor, scripts).unwrap();
        for t in 0..5 {
            course.steer(&mut predictor, t as f64 / 30.0).unwrap();
            predictor.advance();
        }
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for t in 5..105 {
            course.steer(&mut predictor, t as f64 / 30.0).unwrap();
            predictor.advance();
        }
        let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert_eq!(
            allocations, 0,
            "steered: {allocations} allocations in 100 steps"
        );
    });
}
