//! How a game engine drives a skeleton with a trained predictor: a fixed 60 Hz loop that advances
//! the model whenever the game clock passes its next frame (25 fps for a Human3.6M model), blends
//! the last two predicted poses for the frames in between, and prints what each frame cost.
//!
//! ```text
//! cargo run --release -p daelstm-core --example game_loop -- runs/NAME [SEED.bvh] [SECONDS]
//! ```
//!
//! Without a run folder it builds an untrained DAE-LSTM of the `cpu` preset on the CMU walk that
//! ships with daelstm: the motion is then meaningless, but the timing is real.

use std::time::{Duration, Instant};

use burn::prelude::Device;
use daelstm_core::features::{Normalizer, Scaling};
use daelstm_core::io::bvh::load_bvh;
use daelstm_core::io::expmap_text::load_h36m;
use daelstm_core::model::dae::DaeConfig;
use daelstm_core::model::dae_lstm::DaeLstmConfig;
use daelstm_core::model::lstm::Lstm3Config;
use daelstm_core::predict::SequenceModel;
use daelstm_core::predict::predictor::{Model, Pose, Predictor};
use daelstm_core::train::checkpoint::RunState;
use daelstm_core::{Motion, Result};
use glam::{Quat, Vec3};

const RENDER_HZ: f64 = 60.0;
const WALK: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/fixtures/cmu/131_01.bvh"
);

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (model, walk) = match args.first() {
        Some(run) => (Model::load(run)?, None),
        None => {
            let walk = load_bvh(WALK)?;
            (untrained(&walk), Some(walk))
        }
    };
    let seconds: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5.0);
    let seed = match (args.get(1), walk) {
        (Some(path), _) if path.ends_with(".txt") => load_h36m(path)?,
        (Some(path), _) => load_bvh(path)?,
        (None, Some(walk)) => walk,
        (None, None) => {
            eprintln!("give a seed file (BVH or Human3.6M .txt) of the model's skeleton");
            std::process::exit(2);
        }
    }
    .resample(model.fps())?;
    let n = seed.num_frames();
    let seed = seed.frames.slice(ndarray::s![n.saturating_sub(50).., ..]);
    let joints = model.skeleton().len();
    println!(
        "{} model at {} fps driving {joints} joints at {RENDER_HZ} Hz for {seconds} s",
        model.run().model,
        model.fps()
    );

    // The whole loop runs inside one rayon pool: from there the predictor allocates nothing.
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .expect("a thread pool");
    pool.install(|| {
        let mut predictor = Predictor::new(&model, seed).expect("the seed fits the model");
        // Three poses, allocated once: the last two predicted and the one shown.
        let mut previous = Character::new(joints);
        let mut current = Character::new(joints);
        let mut shown = Character::new(joints);
        previous.set(predictor.step());
        current.set(predictor.step());
        let mut model_time = 1.0 / model.fps();
        let mut costs = Vec::with_capacity((seconds * RENDER_HZ) as usize);
        let start = Instant::now();
        for frame in 0..(seconds * RENDER_HZ) as usize {
            let game_time = frame as f64 / RENDER_HZ;
            let began = Instant::now();
            // Catch the model up with the game clock, one model frame at a time.
            while model_time <= game_time {
                std::mem::swap(&mut previous, &mut current);
                current.set(predictor.step());
                model_time += 1.0 / model.fps();
            }
            let blend = (1.0 - (model_time - game_time) * model.fps()) as f32;
            shown.blend(&previous, &current, blend.clamp(0.0, 1.0));
            let cost = began.elapsed();
            costs.push(cost);
            if frame % RENDER_HZ as usize == 0 {
                println!(
                    "t = {game_time:4.1} s: root at ({:6.1}, {:6.1}, {:6.1}), frame cost {:6.0} us",
                    shown.root.x,
                    shown.root.y,
                    shown.root.z,
                    cost.as_secs_f64() * 1e6
                );
            }
            // Sleep to the next frame's deadline, like a vsync'd game loop.
            let deadline = start + Duration::from_secs_f64((frame + 1) as f64 / RENDER_HZ);
            if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        costs.sort();
        let budget = Duration::from_secs_f64(1.0 / RENDER_HZ);
        let at = |q: f64| costs[((costs.len() - 1) as f64 * q) as usize];
        println!(
            "{} frames: median {:?}, 99th percentile {:?}, worst {:?} of a {budget:?} budget",
            costs.len(),
            at(0.5),
            at(0.99),
            at(1.0)
        );
    });
    Ok(())
}

/// What the renderer needs of a pose: each joint's local rotation and the root's position.
struct Character {
    rotations: Vec<Quat>,
    root: Vec3,
}

impl Character {
    fn new(joints: usize) -> Self {
        Character {
            rotations: vec![Quat::IDENTITY; joints],
            root: Vec3::ZERO,
        }
    }

    /// Copies a predicted pose in (the predictor's own buffers change at its next step).
    fn set(&mut self, pose: Pose<'_>) {
        self.rotations.copy_from_slice(pose.rotations);
        self.root = pose.root;
    }

    /// The pose between `a` (`t` = 0) and `b` (1): rotations slerped, the root lerped.
    fn blend(&mut self, a: &Character, b: &Character, t: f32) {
        for ((out, a), b) in self
            .rotations
            .iter_mut()
            .zip(&a.rotations)
            .zip(&b.rotations)
        {
            *out = a.slerp(*b, t);
        }
        self.root = a.root.lerp(b.root, t);
    }
}

/// A DAE-LSTM of the `cpu` preset with fresh weights, for the frames of `walk`.
fn untrained(walk: &Motion) -> Model {
    let normalizer = Normalizer::fit(Scaling::MinMax, &[walk.frames.view()]).expect("frames");
    let dim = normalizer.feature_dim();
    let config = DaeLstmConfig::new(
        Lstm3Config::new(dim).with_hidden(512),
        DaeConfig::new(dim).with_hidden(1024),
    );
    println!("no run folder given: an untrained cpu-preset DAE-LSTM on the CMU walk");
    let run = RunState::in_code(
        "dae-lstm",
        serde_json::to_value(&config).expect("configs serialise"),
        (*walk.skeleton).clone(),
        walk.fps,
        normalizer,
        WALK,
    );
    Model::new(run, &SequenceModel::DaeLstm(config.init(&Device::flex())))
}
