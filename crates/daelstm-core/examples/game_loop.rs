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
//! of them advance in batched steps. A 60 Hz game steps a 30 fps model's crowd in two halves,
//! one each frame. A model without controls moves as it predicts itself.

use std::time::{Duration, Instant};

use daelstm_core::io::bvh::load_bvh;
use daelstm_core::io::expmap_text::load_h36m;
use daelstm_core::predict::drive::{Course, Script};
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
        // A 60 Hz game steps a 30 fps model's crowd in halves, one half each frame, so that
        // every frame pays for half the crowd rather than every other frame for all of it.
        let groups = ((RENDER_HZ / model.fps()).ceil() as usize).clamp(1, characters);
        let mut crowd = (0..groups)
            .map(|g| {
                let members: Vec<usize> = (g..characters).step_by(groups).collect();
                // Half a frame off the frame times, so no rounding puts two groups in one frame.
                let offset = (g as f64 + 0.5) / RENDER_HZ;
                Group::new(&model, seed, &members, seconds, offset)
            })
            .collect::<Result<Vec<_>>>()?;
        let mut costs = Vec::with_capacity((seconds * RENDER_HZ) as usize);
        let start = Instant::now();
        for frame in 0..(seconds * RENDER_HZ) as usize {
            // The game clock runs one model frame behind the model, so there is always a pose
            // on either side of the one shown.
            let game_time = frame as f64 / RENDER_HZ + 1.0 / model.fps();
            let began = Instant::now();
            for group in &mut crowd {
                group.show(game_time, model.fps())?;
            }
            let cost = began.elapsed();
            costs.push(cost);
            if frame % RENDER_HZ as usize == 0 {
                let r = crowd[0].shown[0].root;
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

/// Characters that step together: one batched predictor, their scripts, and each one's last
/// two predicted poses and the pose shown, allocated once.
struct Group<'m> {
    predictor: Predictor<'m>,
    course: Option<Course>,
    previous: Vec<Character>,
    current: Vec<Character>,
    shown: Vec<Character>,
    /// When the group's next model frame is due, in game seconds.
    model_time: f64,
}

impl<'m> Group<'m> {
    /// The characters `members` of the crowd, seeded alike; a steerable model's character `i`
    /// follows the `i`-th built-in script in turn. Its model frames fall `offset` seconds after
    /// the first group's.
    fn new(
        model: &'m Model,
        seed: ndarray::ArrayView2<'_, f64>,
        members: &[usize],
        seconds: f64,
        offset: f64,
    ) -> Result<Group<'m>> {
        let predictor = Predictor::batched(model, &vec![seed; members.len()])?;
        let course = match predictor.facing(0) {
            Some(_) => {
                let scripts = members
                    .iter()
                    .map(|&i| Script::in_turn(i, seconds + 1.0))
                    .collect();
                Some(Course::new(&predictor, scripts)?)
            }
            None => None,
        };
        let poses = vec![Character::new(model); members.len()];
        let mut group = Group {
            predictor,
            course,
            previous: poses.clone(),
            current: poses.clone(),
            shown: poses,
            model_time: offset,
        };
        let fps = model.fps();
        group.advance(fps)?;
        group.advance(fps)?;
        Ok(group)
    }

    /// Steers every character to its script's command, advances them all in one batched step
    /// and copies the poses out: the current ones become the previous ones.
    fn advance(&mut self, fps: f64) -> Result<()> {
        if let Some(course) = &mut self.course {
            course.steer(&mut self.predictor, self.model_time)?;
        }
        self.predictor.advance();
        std::mem::swap(&mut self.previous, &mut self.current);
        for (i, c) in self.current.iter_mut().enumerate() {
            c.set(self.predictor.pose(i));
        }
        self.model_time += 1.0 / fps;
        Ok(())
    }

    /// Catches the group up with the game clock, a model frame at a time, and blends the two
    /// poses either side of `game_time` into the ones shown.
    fn show(&mut self, game_time: f64, fps: f64) -> Result<()> {
        while self.model_time <= game_time {
            self.advance(fps)?;
        }
        let blend = ((1.0 - (self.model_time - game_time) * fps) as f32).clamp(0.0, 1.0);
        for ((shown, a), b) in self.shown.iter_mut().zip(&self.previous).zip(&self.current) {
            shown.blend(a, b, blend);
        }
        Ok(())
    }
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
