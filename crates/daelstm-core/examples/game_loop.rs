//! How a game engine drives characters with a trained predictor: a fixed 60 Hz loop that
//! advances the model whenever the game clock passes its next frame (30 fps for the shipped
//! steering model), blends the last two predicted poses for the frames in between, and prints
//! what each frame cost.
//!
//! ```text
//! cargo run --release -p daelstm-core --example game_loop -- [--model DIR] [--seed FILE]
//!     [--seconds S] [--characters N]
//! ```
//!
//! The defaults are the shipped steering model and its held-out Bandai-Namco walk. A steerable
//! model's characters follow the built-in scripts of `daelstm drive` in turn: character 0 walks
//! straight, 1 in circles, 2 a zigzag, 3 a speed ramp, 4 stops and goes, 5 straight again. All
//! of them advance in one batched step. A model without controls moves as it predicts itself.

use std::time::{Duration, Instant};

use daelstm_core::io::bvh::load_bvh;
use daelstm_core::io::expmap_text::load_h36m;
use daelstm_core::predict::drive::{BUILT_IN, Course, Script};
use daelstm_core::predict::predictor::{Model, Pose, Predictor};
use daelstm_core::{Error, Result};
use glam::{Quat, Vec3};

const RENDER_HZ: f64 = 60.0;
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn main() -> Result<()> {
    let args = Args::parse()?;
    let model = Model::load(&args.model)?;
    let seed = if args.seed.ends_with(".txt") {
        load_h36m(&args.seed)?
    } else {
        load_bvh(&args.seed)?
    }
    .resample(model.fps())?;
    let n = seed.num_frames();
    let seed = seed.frames.slice(ndarray::s![n.saturating_sub(50).., ..]);
    let joints = model.skeleton().len();
    let (seconds, characters) = (args.seconds, args.characters);
    println!(
        "{} model at {} fps: {characters} characters of {joints} joints at {RENDER_HZ} Hz for {seconds} s",
        model.run().model,
        model.fps()
    );

    // The whole loop runs inside one rayon pool: from there the predictor allocates nothing.
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .expect("a thread pool");
    pool.install(|| -> Result<()> {
        let mut predictor = Predictor::batched(&model, &vec![seed; characters])?;
        let course = match predictor.facing(0) {
            Some(_) => {
                let scripts = (0..characters)
                    .map(|i| Script::built_in(BUILT_IN[i % BUILT_IN.len()], seconds + 1.0))
                    .collect::<Option<Vec<_>>>()
                    .expect("built-in scripts");
                Some(Course::new(&predictor, scripts)?)
            }
            None => None,
        };
        let mut model_time = 0.0;
        // Steers every character to its script's command, advances them all in one batched
        // step and copies the poses out.
        let advance = |predictor: &mut Predictor, crowd: &mut [Character], time: &mut f64| {
            if let Some(course) = &course {
                course.steer(predictor, *time)?;
            }
            predictor.advance();
            for (i, c) in crowd.iter_mut().enumerate() {
                c.set(predictor.pose(i));
            }
            *time += 1.0 / model.fps();
            Result::Ok(())
        };
        // Each character's last two predicted poses and the one shown, allocated once.
        let mut previous = vec![Character::new(&model); characters];
        let mut current = previous.clone();
        let mut shown = previous.clone();
        advance(&mut predictor, &mut previous, &mut model_time)?;
        advance(&mut predictor, &mut current, &mut model_time)?;
        let mut costs = Vec::with_capacity((seconds * RENDER_HZ) as usize);
        let start = Instant::now();
        for frame in 0..(seconds * RENDER_HZ) as usize {
            // The game clock runs one model frame behind the model, so there is always a pose
            // on either side of the one shown.
            let game_time = frame as f64 / RENDER_HZ + 1.0 / model.fps();
            let began = Instant::now();
            while model_time <= game_time {
                std::mem::swap(&mut previous, &mut current);
                advance(&mut predictor, &mut current, &mut model_time)?;
            }
            let blend = (1.0 - (model_time - game_time) * model.fps()) as f32;
            for ((shown, a), b) in shown.iter_mut().zip(&previous).zip(&current) {
                shown.blend(a, b, blend.clamp(0.0, 1.0));
            }
            let cost = began.elapsed();
            costs.push(cost);
            if frame % RENDER_HZ as usize == 0 {
                let r = shown[0].root;
                println!(
                    "t = {:4.1} s: character 0's hips at ({:6.1}, {:6.1}, {:6.1}), frame cost {:6.0} us",
                    frame as f64 / RENDER_HZ,
                    r.x,
                    r.y,
                    r.z,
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
        Ok(())
    })
}

/// The command line: flags with the shipped steering model as the default.
struct Args {
    model: String,
    seed: String,
    seconds: f64,
    characters: usize,
}

impl Args {
    fn parse() -> Result<Args> {
        let mut args = Args {
            model: format!("{ROOT}/models/bandai-steer-dae-lstm"),
            seed: format!("{ROOT}/tests/fixtures/bandai2/dataset-2_walk_normal_008.bvh"),
            seconds: 10.0,
            characters: 1,
        };
        let mut it = std::env::args().skip(1);
        while let Some(flag) = it.next() {
            let value = it
                .next()
                .ok_or_else(|| Error::invalid(&flag, "needs a value"))?;
            let number = |what: &str| {
                value
                    .parse::<f64>()
                    .ok()
                    .filter(|v| *v > 0.0)
                    .ok_or_else(|| {
                        Error::invalid(&flag, format!("`{value}` is not a positive {what}"))
                    })
            };
            match flag.as_str() {
                "--model" => args.model = value.clone(),
                "--seed" => args.seed = value.clone(),
                "--seconds" => args.seconds = number("number of seconds")?,
                "--characters" => args.characters = number("count")? as usize,
                _ => {
                    return Err(Error::invalid(
                        &flag,
                        "unknown: use --model, --seed, --seconds or --characters",
                    ));
                }
            }
        }
        Ok(args)
    }
}

/// What the renderer needs of a pose: each joint's local rotation and the body root's place.
#[derive(Clone)]
struct Character {
    rotations: Vec<Quat>,
    root: Vec3,
    /// The joint that carries the body through the room (see `Skeleton::body_root`).
    body: usize,
}

impl Character {
    fn new(model: &Model) -> Self {
        Character {
            rotations: vec![Quat::IDENTITY; model.skeleton().len()],
            root: Vec3::ZERO,
            body: model.skeleton().body_root(),
        }
    }

    /// Copies a predicted pose in (the predictor's own buffers change at its next step). The
    /// joints above the body root of a steerable model stay at the origin.
    fn set(&mut self, pose: Pose<'_>) {
        self.rotations.copy_from_slice(pose.rotations);
        self.root = pose.translations[self.body];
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
