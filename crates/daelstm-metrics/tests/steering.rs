//! The shipped steering model (`models/bandai-steer-dae-lstm`) driven for 60 s by each built-in
//! script from a Bandai-Namco walk its training held out (`tests/fixtures/bandai2`). Each test
//! asserts the steering issue's targets that the model meets; the README's steering table
//! gives every number, the missed ones too.

use std::path::PathBuf;

use daelstm_core::features::RootMotion;
use daelstm_core::io::bvh::load_bvh;
use daelstm_core::predict::drive::{Script, drive};
use daelstm_core::predict::predictor::{Model, Predictor};
use daelstm_core::steering::{Control, Steering};
use daelstm_metrics::plausibility::{Checks, MotionRange};
use daelstm_metrics::steering::{Measured, REPLAY_SEED, measure, quantile, replay};

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// The shipped steering model driven by `script` for 60 s from the held-out walk's last 50 frames.
fn drive_for_a_minute(script: &str) -> Measured {
    let run = repo("models/bandai-steer-dae-lstm");
    let model = Model::load(&run).unwrap();
    let range: MotionRange =
        serde_json::from_slice(&std::fs::read(run.join("range.json")).unwrap()).unwrap();
    let RootMotion::Facing(Steering {
        units_per_metre, ..
    }) = model.run().root
    else {
        panic!("the shipped steering model reads no controls");
    };
    let take = load_bvh(repo("tests/fixtures/bandai2/dataset-2_walk_normal_008.bvh")).unwrap();
    let n = take.num_frames();
    let seed = take.frames.slice(ndarray::s![n - 50.., ..]);
    let mut predictor = Predictor::new(&model, seed).unwrap();
    let fps = model.fps();
    let script = Script::built_in(script, 60.0).unwrap();
    let walked = drive(&mut predictor, &script, (60.0 * fps) as usize).unwrap();
    let clips = (take.frames.view(), seed);
    measure(&range, &take.skeleton, clips, &walked, fps, units_per_metre).unwrap()
}

/// Never frozen (energy at least half the training data's in every 10 s) and never lying down.
fn keeps_walking(d: &Measured, script: &str) {
    for (k, c) in d.spans.iter().enumerate() {
        assert!(c.energy >= 0.5, "{script}, span {k}: energy {}", c.energy);
    }
    assert!(d.whole.upright(), "{script}: not upright");
}

/// Issue 28's skating target: the feet slide at most twice as fast as the take's own.
fn skates_at_most_twice(ours: &Checks, take: &Checks) {
    let (ours, own) = (ours.skating_cm_s.unwrap(), take.skating_cm_s.unwrap());
    assert!(
        ours <= 2.0 * own,
        "skating {ours} cm/s against the take's {own}"
    );
}

fn headings(d: &Measured) -> (f64, f64) {
    let h: Vec<f64> = d.followed.iter().map(|f| f.heading_error_deg).collect();
    (quantile(&h, 0.5).unwrap(), quantile(&h, 0.9).unwrap())
}

/// Issue 28's heading targets: median at most 10 degrees, 90th percentile at most 25.
fn follows_the_headings(d: &Measured, script: &str) {
    let (median, p90) = headings(d);
    assert!(
        median <= 10.0 && p90 <= 25.0,
        "{script}: heading error median {median}, p90 {p90}"
    );
}

/// Issue 28's speed target: the median speed error a second after a command is at most 0.2 m/s.
fn keeps_the_pace(d: &Measured, script: &str) {
    let e: Vec<f64> = d.followed.iter().map(|f| f.speed_error()).collect();
    let median = quantile(&e, 0.5).unwrap();
    assert!(median <= 0.2, "{script}: speed error median {median} m/s");
}

#[test]
fn a_straight_walk_holds_its_heading_for_a_minute_without_skating() {
    let d = drive_for_a_minute("straight");
    keeps_walking(&d, "straight");
    let (median, _) = headings(&d);
    assert!(median <= 10.0, "heading error {median}");
    keeps_the_pace(&d, "straight");
    skates_at_most_twice(&d.whole, &d.take);
}

#[test]
fn a_circle_follows_each_turn_within_the_targets() {
    let d = drive_for_a_minute("circle");
    keeps_walking(&d, "circle");
    assert!(d.followed.len() >= 50);
    follows_the_headings(&d, "circle");
    keeps_the_pace(&d, "circle");
    skates_at_most_twice(&d.whole, &d.take);
}

#[test]
fn a_speed_ramp_walks_into_a_run() {
    let d = drive_for_a_minute("ramp");
    keeps_walking(&d, "ramp");
    let (first, last) = (&d.spans[0], d.spans.last().unwrap());
    // A walk in the first 10 s, a run in the last: people break into a run near 2 m/s.
    assert!(
        first.root_speed_m_s < 1.6 && last.root_speed_m_s > 2.0,
        "{} m/s in the first 10 s, {} in the last",
        first.root_speed_m_s,
        last.root_speed_m_s
    );
    let end = d.followed.last().unwrap();
    assert!(
        end.walked_speed > 2.0,
        "runs at {} m/s when asked for 3",
        end.walked_speed
    );
    // The pace makes up what the walk does not answer, from 0.5 m/s to 3.
    follows_the_headings(&d, "ramp");
    keeps_the_pace(&d, "ramp");
}

/// The held-out take replayed from its first frames, steered by its own controls: the figure
/// turns and paces as the take did, upright, its feet sliding at most twice the take's own.
#[test]
fn a_held_out_take_replayed_by_its_own_controls_goes_where_the_take_went() {
    let run = repo("models/bandai-steer-dae-lstm");
    let model = Model::load(&run).unwrap();
    let range: MotionRange =
        serde_json::from_slice(&std::fs::read(run.join("range.json")).unwrap()).unwrap();
    let RootMotion::Facing(steering) = model.run().root else {
        panic!("the shipped steering model reads no controls");
    };
    let take = load_bvh(repo("tests/fixtures/bandai2/dataset-2_walk_normal_008.bvh")).unwrap();
    let r = replay(&model, &steering, &range, take.frames.view(), REPLAY_SEED)
        .unwrap()
        .expect("the take lasts long enough");
    assert!(r.heading_error_deg <= 10.0, "{}", r.heading_error_deg);
    let speed = (r.walked_speed - r.take_speed).abs();
    assert!(
        speed <= 0.2,
        "{} m/s against {}",
        r.walked_speed,
        r.take_speed
    );
    skates_at_most_twice(&r.predicted, &r.take);
    assert!(r.predicted.upright());
    // A take too short to read a second after its seed is left out, not an error.
    let short = take.frames.slice(ndarray::s![..REPLAY_SEED + 10, ..]);
    assert!(
        replay(&model, &steering, &range, short, REPLAY_SEED)
            .unwrap()
            .is_none()
    );
}

/// Each zigzag corner turns 90 degrees, which the damped controller and the warp of `Course`
/// meet in a second; each stop of stop-and-go asks 0 m/s for 4 s. No corner stalls: a foot
/// the model swings while it turns is let go, not held as the standing one.
#[test]
fn zigzags_and_stops_meet_the_heading_and_speed_targets() {
    for script in ["zigzag", "stop-and-go"] {
        let d = drive_for_a_minute(script);
        keeps_walking(&d, script);
        follows_the_headings(&d, script);
        keeps_the_pace(&d, script);
        for c in &d.followed {
            assert!(
                c.speed < 1.0 || c.walked_speed > 0.6,
                "{script} at {} s: stalled at {} m/s",
                c.at,
                c.walked_speed
            );
            // The model turns most of each corner itself; warps add at most a third.
            assert!(
                c.warped_deg < 30.0,
                "{script} at {} s: warped {}",
                c.at,
                c.warped_deg
            );
        }
    }
}

/// A warp turns what comes after it about where the character stands: from one seed and one
/// control, a character turned 30 degrees walks the other's path turned by 30 degrees.
#[test]
fn a_turned_character_walks_the_same_path_turned() {
    let model = Model::load(repo("models/bandai-steer-dae-lstm")).unwrap();
    let take = load_bvh(repo("tests/fixtures/bandai2/dataset-2_walk_normal_008.bvh")).unwrap();
    let seed = take.frames.slice(ndarray::s![..50, ..]);
    // The foot plant anchors a foot where it stood before the turn, which no rotation keeps.
    let start = || Predictor::new(&model, seed).unwrap().without_foot_plant();
    let (mut ahead, mut turned) = (start(), start());
    let control = Control {
        heading: 0.3,
        speed: 1.4,
    };
    let by = 30f64.to_radians();
    let mut pivot = None;
    let mut worst = 0.0f64;
    for t in 0..90 {
        for p in [&mut ahead, &mut turned] {
            p.steer(0, control).unwrap();
            p.advance();
        }
        let ((a, at_a), (b, at_b)) = (ahead.facing(0).unwrap(), turned.facing(0).unwrap());
        match pivot {
            None if t == 29 => {
                turned.turn(0, by).unwrap();
                pivot = Some(at_b);
            }
            None => assert_eq!((a, at_a), (b, at_b)),
            Some(p) => {
                assert!((b - a - by).abs() < 1e-9, "frame {t}: turned {}", b - a);
                let rotated = p + glam::DQuat::from_rotation_y(by) * (at_a - p);
                worst = worst.max((at_b - rotated).length());
            }
        }
    }
    let walked = (ahead.facing(0).unwrap().1 - pivot.unwrap()).length();
    assert!(walked > 50.0 * worst.max(1e-9), "{worst} off in {walked}");
    let plain = Model::load(repo("tests/fixtures/plain-walk-model")).unwrap();
    let seed = load_bvh(repo("tests/fixtures/cmu/131_01.bvh")).unwrap();
    let mut walker = Predictor::new(&plain, seed.frames.slice(ndarray::s![..50, ..])).unwrap();
    let err = walker.turn(0, by).unwrap_err().to_string();
    assert!(err.contains("without controls"), "{err}");
}
