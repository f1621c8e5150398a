//! `daelstm predict`: the frames that continue a seed.

use daelstm_core::io::bvh::load_bvh;
use daelstm_metrics::plausibility::MotionRange;
use ndarray::s;

use crate::common::{self, arg, daelstm, scratch, stderr, stdout};
use crate::helpers::{check_bvh, predict, train};

/// A model trained on CMU BVH predicts from a CMU seed at the file's own 120 fps.
#[test]
fn predict_continues_a_cmu_bvh_seed() {
    let Some(dir) = common::data("bvh11-cmu131") else {
        return;
    };
    let tmp = scratch("predict-cmu");
    let out = tmp.join("lstm");
    let data = format!("bvh:{}", dir.display());
    let o = train(
        "lstm3lr",
        &data,
        &out,
        "--epochs 1 --batches-per-epoch 3 --hidden 16 --window 30",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let seed = common::fixture("cmu/131_01.bvh");
    let pred = tmp.join("pred.bvh");
    let o = predict(&[&out], arg(&seed), &pred, "--frames 300 --include-seed");
    assert!(o.status.success(), "{}", stderr(&o));
    check_bvh(&pred, 350, &load_bvh(&seed).unwrap().skeleton);
    // The seed is the file's last 50 frames, and comes first in the output.
    let (written, original) = (load_bvh(&pred).unwrap(), load_bvh(&seed).unwrap());
    let n = original.num_frames();
    let worst = (&written.frames.slice(s![..50, ..]) - &original.frames.slice(s![n - 50.., ..]))
        .iter()
        .fold(0.0f64, |m, d| m.max(d.abs()));
    assert!(worst < 1e-4, "{worst}");
    // Nothing follows the file's last frames: no ground truth is written, seed or not.
    let o = predict(
        &[&out],
        arg(&seed),
        &tmp.join("end.bvh"),
        "--frames 30 --include-seed --with-ground-truth",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("no ground truth written"),
        "{}",
        stdout(&o)
    );
    assert!(!tmp.join("end.truth.bvh").exists());
    // A Bandai seed does not fit a CMU model.
    let bandai = common::fixture("bandai/dataset-1_walk_normal_002.bvh");
    let o = predict(&[&out], arg(&bandai), &tmp.join("x.bvh"), "");
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("another skeleton"), "{}", stderr(&o));
    // Nor does a folder of Bandai files: score names the skeleton, not the horizon.
    let bandai = format!("bvh:{}", common::fixture("bandai").display());
    let o = daelstm(&["score", "--data", &bandai, "--model", arg(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("another skeleton"), "{}", stderr(&o));
}

/// The first predicted frame continues the seed: no joint turns further from the seed's last
/// frame to it than in the seed's own largest step (issue 30: a rig's hips jumped by 47 degrees).
#[test]
fn the_first_predicted_frame_continues_the_seed() {
    let tmp = scratch("first-frame");
    let out = tmp.join("walk.bvh");
    let model = common::root().join("models/cmu-walk-dae-lstm");
    let seed = common::fixture("cmu-walk/35_33.bvh");
    let o = predict(&[&model], arg(&seed), &out, "--frames 30 --include-seed");
    assert!(o.status.success(), "{}", stderr(&o));
    let m = load_bvh(&out).unwrap();
    let angles = m.skeleton.euler_columns();
    // The largest turn of any Euler channel between frames t and t + 1, the short way round.
    let step = |t: usize| {
        angles
            .iter()
            .map(|&c| {
                let d = (m.frames[[t + 1, c]] - m.frames[[t, c]]).rem_euclid(360.0);
                d.min(360.0 - d)
            })
            .fold(0.0f64, f64::max)
    };
    let seed_largest = (0..49).map(step).fold(0.0f64, f64::max);
    let first = step(49);
    assert!(
        first <= seed_largest,
        "{first} degrees against the seed's {seed_largest}"
    );
}

/// `--without-foot-plant` leaves the root where the model puts it: the first predicted pose is
/// the same, and from then on the root travels otherwise than the planted one.
#[test]
fn without_the_foot_plant_the_root_is_the_models_own() {
    let tmp = scratch("no-plant");
    let model = common::root().join("models/cmu-walk-dae-lstm");
    let seed = common::fixture("cmu-walk/35_33.bvh");
    let rollout = |name: &str, options: &str| {
        let out = tmp.join(name);
        let o = predict(&[&model], arg(&seed), &out, options);
        assert!(o.status.success(), "{}", stderr(&o));
        load_bvh(&out).unwrap()
    };
    let planted = rollout("planted.bvh", "--frames 60");
    let own = rollout("own.bvh", "--frames 60 --without-foot-plant");
    let angles = planted.skeleton.euler_columns();
    for &c in &angles {
        assert_eq!(planted.frames[[0, c]], own.frames[[0, c]], "channel {c}");
    }
    let root = planted.skeleton.position_columns(0);
    let moved = (0..60).any(|t| {
        root.iter()
            .flatten()
            .any(|&c| (planted.frames[[t, c]] - own.frames[[t, c]]).abs() > 0.1)
    });
    assert!(moved, "the plant moved the root somewhere in 2 s");
    // What the plant is for: the standing feet skate less.
    let take = load_bvh(&seed).unwrap();
    let range = MotionRange::fit(&take.skeleton, &[take.frames.view()], take.fps).unwrap();
    let floor = range.floor(&take.skeleton, take.frames.view());
    let skating = |m: &daelstm_core::Motion| {
        let checks = range
            .check(&m.skeleton, m.frames.view(), m.fps, floor)
            .unwrap();
        checks.skating_cm_s.expect("a foot on the floor")
    };
    let (planted, own) = (skating(&planted), skating(&own));
    assert!(
        planted < own * 0.9,
        "{planted} cm/s planted, {own} on its own"
    );
}

/// `--without-filter` also rolls the DAE-LSTM's own LSTM out unfiltered, into a second file:
/// the same seed, other frames.
#[test]
fn without_the_filter_a_second_rollout_is_written() {
    let tmp = scratch("no-filter");
    let model = common::root().join("models/cmu-walk-dae-lstm");
    let seed = common::fixture("cmu-walk/35_33.bvh");
    let out = tmp.join("walk.bvh");
    let o = predict(&[&model], arg(&seed), &out, "--frames 60 --without-filter");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("without filter"), "{}", stdout(&o));
    let skeleton = load_bvh(&seed).unwrap().skeleton;
    check_bvh(&out, 60, &skeleton);
    let unfiltered = tmp.join("walk.without-filter.bvh");
    check_bvh(&unfiltered, 60, &skeleton);
    let (a, b) = (load_bvh(&out).unwrap(), load_bvh(&unfiltered).unwrap());
    let largest = (&a.frames - &b.frames)
        .iter()
        .fold(0.0f64, |m, d| m.max(d.abs()));
    assert!(largest > 1e-3, "the filter changed nothing: {largest}");
}

/// A model of `train --action-input` reads its seed's action: a dataset window names it, a file
/// needs `--action`, and an action it never learnt is refused. Held at the seed's, the one-hot
/// steers the rollout: the same seed told another action moves otherwise.
#[test]
fn an_action_input_model_is_told_its_seeds_action() {
    let Some(dir) = common::data("h3.6m/dataset") else {
        return;
    };
    let tmp = scratch("action-input");
    let data = format!("h36m:{}", dir.display());
    let run = tmp.join("run");
    let o = train(
        "lstm3lr",
        &data,
        &run,
        "--action-input --epochs 1 --batches-per-epoch 3 --hidden 16 --residual",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("the action's one-hot"),
        "{}",
        stdout(&o)
    );
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(state["action_input"].as_array().unwrap().len(), 15);

    let window = format!("{data}:S5/walking_1@1087");
    let out = tmp.join("window.txt");
    let o = predict(&[&run], &window, &out, "--frames 20");
    assert!(o.status.success(), "{}", stderr(&o));
    let file = dir.join("S5/walking_1.txt");
    let o = predict(&[&run], arg(&file), &tmp.join("f.txt"), "--frames 20");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("give --action"), "{}", stderr(&o));
    let o = predict(
        &[&run],
        arg(&file),
        &tmp.join("f.txt"),
        "--frames 20 --action dancing",
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("`dancing` is not one of"),
        "{}",
        stderr(&o)
    );

    let as_action = |action: &str| {
        let out = tmp.join(format!("{action}.txt"));
        let options = format!("--frames 20 --action {action} --seed-range 1000..1050");
        let o = predict(&[&run], arg(&file), &out, &options);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read_to_string(out).unwrap()
    };
    assert_ne!(as_action("walking"), as_action("eating"));
    // score gives every window its own action.
    let o = daelstm(&[
        "score",
        "--data",
        &data,
        "--model",
        arg(&run),
        "--actions",
        "walking",
        "--metrics",
        "euler",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}
