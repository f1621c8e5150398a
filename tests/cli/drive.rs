//! `daelstm drive`: the shipped steering model steered by a script, and the scripts and models
//! it refuses.

use std::path::Path;

use daelstm_core::io::bvh::load_bvh;

use crate::common::{self, arg, daelstm, scratch, stderr, stdout};
use crate::helpers::{check_bvh, table_rows};

/// `drive` steers the shipped steering model by a script file: a table row per command, the
/// 10 s spans, BVH of seed and drive, measures and pictures. A model without controls, a
/// script line that is not a command and a built-in name it does not know are named (the tests
/// below).
#[test]
fn drive_steers_the_shipped_model_by_a_script() {
    let tmp = scratch("drive");
    let script = tmp.join("turn.txt");
    std::fs::write(&script, "# walk, then turn left\n0 0 1.2\n3 90 1.2\n").unwrap();
    let seed = common::fixture("bandai2/dataset-2_walk_normal_008.bvh");
    let out = tmp.join("out");
    let steer = common::root().join("models/bandai-steer-dae-lstm");
    let model = arg(&steer);
    let run = daelstm(&[
        "drive",
        "--model",
        model,
        "--seed",
        arg(&seed),
        "--script",
        arg(&script),
        "--seconds",
        "6",
        "--out",
        arg(&out),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let text = stdout(&run);
    let rows = table_rows(&text, "| 3.0 |");
    assert_eq!(rows.len(), 1, "{text}");
    // Asked for 90 degrees at 3 s, it faces within 25 of it a second later.
    let (asked, error) = (rows[0][1], rows[0][3]);
    assert_eq!(asked, 90.0);
    assert!(error < 25.0, "{text}");
    assert!(text.contains("| 0-10 s |"), "{text}");
    let take = load_bvh(&seed).unwrap();
    check_bvh(&out.join("drive.bvh"), 50 + 180, &take.skeleton);
    let measures: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("measures.json")).unwrap()).unwrap();
    assert_eq!(measures["followed"].as_array().unwrap().len(), 2);
    for picture in ["path.png", "strip.png", "viewer.html"] {
        assert!(out.join("pictures").join(picture).exists(), "{picture}");
    }
}

/// The tired walk of Bandai-Namco's dataset 2 shuffles: the model's swinging foot stays within
/// the floor's 5 cm. Held as a standing foot, it dragged the body back each step, and the figure
/// rocked on the spot at 0.03 m/s. Let go once it moves faster than the body, the figure walks
/// near the speed asked, upright, for the whole minute.
#[test]
fn a_shuffling_walk_travels_when_steered_straight() {
    let Some(bandai) = common::data("locomotion/bandai2") else {
        return;
    };
    let out = scratch("drive-tired");
    let seed = bandai.join("dataset-2_walk_exhausted_004.bvh");
    let steer = common::root().join("models/bandai-steer-dae-lstm");
    let run = daelstm(&[
        "drive",
        "--model",
        arg(&steer),
        "--seed",
        arg(&seed),
        "--script",
        "straight",
        "--seconds",
        "60",
        "--out",
        arg(&out),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let measures: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("measures.json")).unwrap()).unwrap();
    let walked = measures["followed"][0]["walked_speed"].as_f64().unwrap();
    assert!(walked > 1.0, "asked 1.4 m/s, walked {walked}");
    assert_eq!(measures["upright"], true, "{measures}");
}

/// `drive --out OUT` plus `args` fails and says `says`.
fn drive_is_refused(out: &Path, args: &[&str], says: &str) {
    let mut full = vec!["drive", "--out", arg(out)];
    full.extend(args);
    let run = daelstm(&full);
    assert!(!run.status.success());
    assert!(stderr(&run).contains(says), "{}", stderr(&run));
}

/// A script line that is not a command is named by its file and line.
#[test]
fn drive_names_the_script_line_that_is_not_a_command() {
    let tmp = scratch("drive-bad-line");
    let bad = tmp.join("bad.txt");
    std::fs::write(&bad, "0 0 1.2\n2 left 1.2\n").unwrap();
    let seed = common::fixture("bandai2/dataset-2_walk_normal_008.bvh");
    let steer = common::root().join("models/bandai-steer-dae-lstm");
    drive_is_refused(
        &tmp.join("out"),
        &[
            "--model",
            arg(&steer),
            "--seed",
            arg(&seed),
            "--script",
            arg(&bad),
        ],
        &format!("{}:2: `left` is not a number", bad.display()),
    );
}

/// A script that is neither a file nor a built-in name is named as such.
#[test]
fn drive_names_a_script_that_is_neither_a_file_nor_a_built_in() {
    let tmp = scratch("drive-unknown-script");
    let seed = common::fixture("bandai2/dataset-2_walk_normal_008.bvh");
    let steer = common::root().join("models/bandai-steer-dae-lstm");
    drive_is_refused(
        &tmp.join("out"),
        &[
            "--model",
            arg(&steer),
            "--seed",
            arg(&seed),
            "--script",
            "spiral",
        ],
        "neither a file nor a built-in",
    );
}

/// A model trained without controls cannot be driven, and says so.
#[test]
fn drive_refuses_a_model_trained_without_controls() {
    let tmp = scratch("drive-no-controls");
    let walker = common::fixture("plain-walk-model");
    let cmu = common::fixture("cmu/131_01.bvh");
    drive_is_refused(
        &tmp.join("out"),
        &["--model", arg(&walker), "--seed", arg(&cmu)],
        "trained without controls",
    );
}
