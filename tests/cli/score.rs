//! `daelstm score`: the published protocol, the long-horizon measures, the user's own clips,
//! replays by controls, and the data it refuses.

use std::path::Path;

use daelstm_core::fk::positions;
use daelstm_core::io::bvh::load_bvh;
use daelstm_core::io::expmap_text::load_h36m;
use ndarray::s;

use crate::common::{self, arg, daelstm, scratch, stderr, stdout};
use crate::helpers::{predict, refused, table_rows, train};

#[test]
fn score_prints_the_published_zero_velocity_table_and_json() {
    let Some(dir) = common::data("h3.6m/dataset") else {
        return;
    };
    let tmp = scratch("score");
    let json = tmp.join("score.json");
    let o = daelstm(&[
        "score",
        "--baseline",
        "zero-velocity",
        "--data",
        &format!("h36m:{}", dir.display()),
        "--json",
        arg(&json),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    for row in [
        "| zero-velocity | 0.39 | 0.68 | 0.99 | 1.15 | 1.35 | 1.32 |",
        "| zero-velocity | 0.27 | 0.48 | 0.73 | 0.86 | 1.04 | 1.38 |",
        "| zero-velocity | 0.26 | 0.48 | 0.97 | 0.95 | 1.02 | 1.69 |",
    ] {
        assert!(out.contains(row), "missing {row} in\n{out}");
    }
    assert!(
        out.contains("### discussion (on S11: S5 lacks it)"),
        "{out}"
    );
    // The shared release's S8 smoking files are S5's: the report says so beside the files.
    assert!(out.contains("S8/smoking_1.txt = S5/smoking_1.txt"), "{out}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let groups = report["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 4);
    assert_eq!(
        groups[0]["protocol"][0]["euler"]["values"][0][1]
            .as_f64()
            .map(|e| (e * 100.0).round()),
        Some(39.0)
    );
    assert_eq!(report["files_missing"].as_array().unwrap().len(), 21);
}

/// The long-horizon measures over 12 s with a classifier trained on real windows: a frozen pose
/// has no energy and no dependency graph, and the classifier knows held-out actions well above
/// chance.
#[test]
fn score_measures_12_seconds_with_a_trained_classifier() {
    let Some(dir) = common::data("h3.6m/dataset") else {
        return;
    };
    let tmp = scratch("score-long");
    let data = format!("h36m:{}", dir.display());
    let classifier = tmp.join("classifier");
    let o = train(
        "classifier",
        &data,
        &classifier,
        "--epochs 4 --batches-per-epoch 50 --hidden 64",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let line = stdout(&o)
        .lines()
        .find(|l| l.starts_with("held-out accuracy: "))
        .map(str::to_string)
        .unwrap_or_else(|| panic!("no accuracy in\n{}", stdout(&o)));
    let accuracy: f64 = line["held-out accuracy: ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    // 15 actions: chance is 0.067.
    assert!(accuracy > 0.2, "{line}");
    let json = tmp.join("long.json");
    let o = daelstm(&[
        "score",
        "--data",
        &data,
        "--actions",
        "walking",
        "--metrics",
        "euler,mpjpe,f1,classifier,npss,energy",
        "--horizon",
        "12s",
        "--classifier",
        arg(&classifier),
        "--json",
        arg(&json),
        "--plots",
        arg(&tmp.join("plots")),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("| zero-velocity | 0.39 | 0.68 |"), "{text}");
    for picture in [
        "euler-protocol",
        "position-protocol",
        "euler-long",
        "position-long",
        "energy",
        "classifier",
        "dependency",
    ] {
        let png = std::fs::read(tmp.join(format!("plots/walking-{picture}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG") && png.len() > 5000, "{picture}");
    }
    assert!(text.contains("held-out accuracy"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let group = &report["groups"][0];
    assert_eq!(group["long_frames"], 300);
    let (frozen, truth, other) = (&group["long"][0], &group["long"][1], &group["long"][2]);
    assert_eq!(frozen["method"], "zero-velocity");
    assert_eq!(truth["method"], "ground truth");
    // Real walking of another take: natural motion, with dependencies, that does not
    // continue the seed.
    assert_eq!(other["method"], "another take");
    let links: Vec<f64> = other["f1"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h[1].as_f64().unwrap())
        .collect();
    assert!(
        links.len() == 4 && links.iter().all(|&f| f > 0.3),
        "{links:?}"
    );
    assert!(other["npss"].as_f64().unwrap() > 0.0);
    let energy = frozen["energy"].as_array().unwrap();
    assert_eq!(energy.len(), 12);
    assert!(energy.iter().all(|s| s["ratio"] == 0.0));
    let f1: Vec<f64> = frozen["f1"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h[1].as_f64().unwrap())
        .collect();
    assert_eq!(f1, [0.0; 4], "a frozen pose has no dependencies");
    let seconds: Vec<u64> = frozen["euler"]["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h[0].as_u64().unwrap())
        .collect();
    assert_eq!(seconds, [1000, 2000, 4000, 8000, 12000]);
    assert!(frozen["npss"].as_f64().unwrap() > 0.0);
    let p = |row: &serde_json::Value| -> Vec<f64> {
        row["classifier"]
            .as_array()
            .unwrap()
            .iter()
            .map(|h| h[1].as_f64().unwrap())
            .collect()
    };
    assert_eq!(p(frozen).len(), 12);
    assert!(
        p(frozen)
            .iter()
            .chain(&p(truth))
            .all(|v| (0.0..=1.0).contains(v))
    );
    // Real walking looks more like walking than a frozen pose does.
    let mean = |v: Vec<f64>| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        mean(p(truth)) > mean(p(frozen)),
        "{:?} vs {:?}",
        p(truth),
        p(frozen)
    );
    // Each second also names the likeliest other class, which shares the rest of the mass.
    assert!(
        text.contains("The likeliest class besides `walking`"),
        "{text}"
    );
    for row in [frozen, truth] {
        let rival = row["rival"].as_array().unwrap();
        assert_eq!(rival.len(), 12);
        for (r, seed) in rival.iter().zip(p(row)) {
            assert_ne!(r[1], "walking");
            let q = r[2].as_f64().unwrap();
            assert!(q >= 0.0 && q + seed <= 1.0 + 1e-6, "{r} beside {seed}");
        }
    }

    // The long-term table: a frozen pose keeps every joint in range and stays upright, but has
    // no energy and no dependency graph.
    let json = tmp.join("targets.json");
    let o = daelstm(&[
        "score",
        "--data",
        &data,
        "--actions",
        "walking,eating",
        "--long",
        "--classifier",
        arg(&classifier),
        "--json",
        arg(&json),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("### The long-term targets"), "{text}");
    assert!(text.contains("Plausible frames per second"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let verdict = |action: &str, target: &str| -> bool {
        report["targets"]
            .as_array()
            .unwrap()
            .iter()
            .find(|v| v["action"] == action && v["target"].as_str().unwrap().starts_with(target))
            .unwrap_or_else(|| panic!("no {action} {target} verdict in {text}"))["pass"]
            .as_bool()
            .unwrap()
    };
    assert!(!verdict("walking", "energy ratio"), "{text}");
    assert!(!verdict("eating", "dependency F1"), "{text}");
    assert!(verdict("walking", ">= 99% plausible"), "{text}");
    let checks = report["groups"][0]["long"][0]["checks"].as_array().unwrap();
    assert_eq!(checks.len(), 12);
    // The truth of S5's walking has frames outside the training subjects' range, which is
    // why the bar is the ground truth's row and not 100%.
    assert!(
        checks
            .iter()
            .all(|c| (0.5..=1.0).contains(&c["truth_plausible"].as_f64().unwrap()))
    );
}

/// A model trained on Human3.6M is scored beside the zero-velocity baseline by the same protocol.
#[test]
fn score_rolls_out_a_trained_model() {
    let Some(dir) = common::data("h3.6m/dataset") else {
        return;
    };
    let tmp = scratch("score-model");
    let data = format!("h36m:{}", dir.display());
    let out = tmp.join("lstm");
    let o = train(
        "lstm3lr",
        &data,
        &out,
        "--epochs 2 --batches-per-epoch 5 --hidden 16 --window 30",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = daelstm(&[
        "score",
        "--data",
        &data,
        "--model",
        arg(&out),
        "--actions",
        "walking",
        "--metrics",
        "euler,joints",
        "--json",
        arg(&tmp.join("score.json")),
        "--plots",
        arg(&tmp.join("plots")),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("Euler-angle error by joint"), "{text}");
    for ms in [80, 1000] {
        let png = std::fs::read(tmp.join(format!("plots/walking-joints-protocol-{ms}ms.png")));
        assert!(
            png.unwrap().starts_with(b"\x89PNG"),
            "no joint bars at {ms} ms"
        );
    }
    // No joint's error exceeds the whole pose's (its dimensions are some of the pose's), and the
    // root, whose rotation and position the protocol ignores, has none.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.join("score.json")).unwrap()).unwrap();
    for method in report["groups"][0]["protocol"].as_array().unwrap() {
        let first = |v: &serde_json::Value| v["values"][0][1].as_f64().unwrap();
        let pose = first(&method["euler"]);
        let joints = method["joints"].as_array().unwrap();
        assert!(joints.len() > 10, "{joints:?}");
        assert!(joints.iter().all(|j| j["joint"] != "Hips"));
        assert!(
            joints.iter().all(|j| first(j) <= pose + 1e-12),
            "{joints:?}"
        );
        let squares: f64 = joints.iter().map(|j| first(j).powi(2)).sum();
        assert!(squares > 0.1 * pose * pose, "{squares} against {pose}");
    }
    let rows = table_rows(&text, "| lstm3lr (");
    let numbers = rows
        .first()
        .unwrap_or_else(|| panic!("no model row in\n{text}"));
    assert_eq!(numbers.len(), 6, "{numbers:?}");
    assert!(
        numbers.iter().all(|v| v.is_finite() && *v > 0.0),
        "{numbers:?}"
    );
    assert!(text.contains("| zero-velocity | 0.39 | 0.68 |"), "{text}");

    // A Human3.6M test window, predicted into BVH (Euler, for Blender), exp-map text and CSV.
    let window = format!("{data}:S5/walking_1@1087");
    for ext in ["bvh", "txt", "csv"] {
        let pred = tmp.join(format!("walking.{ext}"));
        let o = predict(&[&out], &window, &pred, "--with-ground-truth");
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stdout(&o).contains("from frame 1087"), "{}", stdout(&o));
        assert!(tmp.join(format!("walking.truth.{ext}")).exists());
    }
    let h36m = daelstm_core::Skeleton::h36m();
    let bvh = load_bvh(tmp.join("walking.bvh")).unwrap();
    assert_eq!(bvh.num_frames(), 300);
    assert_eq!(bvh.skeleton.len(), h36m.len());
    let text = load_h36m(tmp.join("walking.txt")).unwrap();
    assert_eq!((text.num_frames(), text.frames.ncols()), (300, 99));
    // The BVH holds the same poses as the exp-map text: same joint positions.
    let (a, b) = (positions(&bvh), positions(&text.every_nth(1)));
    let worst = (&a - &b).iter().fold(0.0f64, |m, d| m.max(d.abs()));
    assert!(worst < 1e-3, "BVH and exp-map outputs differ by {worst} mm");
    let csv = std::fs::read_to_string(tmp.join("walking.csv")).unwrap();
    assert_eq!(csv.lines().count(), 301);
    assert!(csv.starts_with("time,Hips.Xposition"), "{}", &csv[..80]);
    // The truth is the data itself: frames 1137.. of S5 walking 1 at 25 fps.
    let truth = load_h36m(tmp.join("walking.truth.txt")).unwrap();
    let clip = load_h36m(dir.join("S5/walking_1.txt"))
        .unwrap()
        .every_nth(2);
    let worst = (&truth.frames - &clip.frames.slice(s![1137..1437, ..]))
        .iter()
        .fold(0.0f64, |m, d| m.max(d.abs()));
    assert!(worst < 1e-6, "{worst}");
    // A seed past the end of the clip is refused with the numbers.
    let o = predict(
        &[&out],
        &format!("{data}:S5/walking_1@99999"),
        &tmp.join("x.bvh"),
        "",
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("needs 100049 frames"), "{}", stderr(&o));
}

/// A folder of the user's own test clips: `--split all` scores every file, against the
/// training range the shipped model carries; the default split names why it has nothing.
#[test]
fn score_takes_a_folder_of_your_own_test_clips() {
    let folder = format!("bvh:{}", common::fixture("cmu-walk").display());
    let model = common::root().join("models/cmu-walk-dae-lstm");
    let score = |extra: &[&str]| {
        let mut args = vec!["score", "--data", &folder, "--model", arg(&model)];
        args.extend(["--horizon", "1s", "--metrics", "mpjpe,energy,plausible"]);
        args.extend(extra);
        daelstm(&args)
    };
    let o = score(&[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--split all"), "{}", stderr(&o));
    let o = score(&["--split", "all"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("every file (--split all)"), "{text}");
    // The truth of a walk the model never saw is inside the model's training range.
    let truth = table_rows(&text, "| ground truth |");
    assert_eq!(truth[0], [100.0], "plausible: {text}");
    let skating = &truth[1];
    assert!(skating[0] > 0.0, "the truth's feet skate a little: {text}");
    // cm per joint, then energy: the model moves as a walk does.
    let energy = table_rows(&text, "| dae-lstm")[1][0];
    assert!((0.5..2.0).contains(&energy), "{text}");
    // The baseline alone, at the files' own rate: every file, or it says why not.
    let baseline = |extra: &[&str]| {
        let mut args = vec!["score", "--data", &folder, "--horizon", "1s"];
        args.extend(extra);
        daelstm(&args)
    };
    let o = baseline(&[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--split all"), "{}", stderr(&o));
    let o = baseline(&["--split", "all"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let zero = table_rows(&stdout(&o), "| zero-velocity |");
    assert_eq!(
        zero[0].len(),
        6,
        "cm per joint at the six horizons: {}",
        stdout(&o)
    );
    assert!(zero[0].windows(2).all(|w| w[0] < w[1]), "{zero:?}");
    // The Euler-angle error, read on the file's own channels.
    let o = baseline(&["--split", "all", "--metrics", "euler,joints"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("Euler-angle error (rad, BVH channels)"),
        "{}",
        stdout(&o)
    );
    // And by joint, the root left out as in the total.
    let text = stdout(&o);
    let knee: Vec<f64> = text
        .lines()
        .find(|l| l.starts_with("| LeftLeg |"))
        .unwrap_or_else(|| panic!("no knee row: {text}"))
        .split(['|', ' '])
        .filter_map(|c| c.parse().ok())
        .collect();
    assert_eq!(knee.len(), 6, "zero-velocity's at six horizons: {text}");
    assert!(knee.iter().all(|&e| e > 0.0), "the knee moves: {text}");
    assert!(!text.contains("| Hips |"), "{text}");
    // A clip too short for one window is named with its length, not dropped in silence.
    let tmp = scratch("own-clips");
    let take = std::fs::read_to_string(common::fixture("cmu-walk/35_33.bvh")).unwrap();
    let (hierarchy, motion) = take.split_once("MOTION").unwrap();
    let frames: Vec<&str> = motion.lines().skip(3).take(200).collect();
    let short = format!(
        "{hierarchy}MOTION\nFrames: 200\nFrame Time: 0.0083333\n{}\n",
        frames.join("\n")
    );
    std::fs::write(tmp.join("short.bvh"), short).unwrap();
    std::fs::write(tmp.join("whole.bvh"), &take).unwrap();
    let folder = format!("bvh:{}", tmp.display());
    let o = daelstm(&[
        "score",
        "--data",
        &folder,
        "--model",
        arg(&model),
        "--split",
        "all",
        "--horizon",
        "1s",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("too short for a window, not scored:")
            && stdout(&o).contains("short.bvh (50 frames)"),
        "{}",
        stdout(&o)
    );
    // Clips shorter than the horizon are scored to their own end, and each horizon says how
    // many windows reach it.
    let part: Vec<&str> = motion.lines().skip(3).take(300).collect();
    let part = format!(
        "{hierarchy}MOTION\nFrames: 300\nFrame Time: 0.0083333\n{}\n",
        part.join("\n")
    );
    std::fs::write(tmp.join("part.bvh"), part).unwrap();
    let o = daelstm(&[
        "score",
        "--data",
        &folder,
        "--model",
        arg(&model),
        "--split",
        "all",
        "--horizon",
        "4s",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("short.bvh (50 frames)"), "{text}");
    assert!(text.contains("each to its own end"), "{text}");
    let windows = &table_rows(&text, "| windows |")[0];
    let first = windows[0];
    assert!(first > *windows.last().unwrap(), "{text}");
    assert!(windows.windows(2).all(|w| w[0] >= w[1]), "{text}");
    let model_rows = table_rows(&text, "| dae-lstm");
    assert_eq!(model_rows[0].len(), windows.len(), "{text}");
    assert!(model_rows[0].iter().all(|e| e.is_finite()), "{text}");
}

/// `score --control` replays the held-out fixture by its own controls and writes the report;
/// a model without controls, or data that is not BVH, is refused by name (the tests below).
#[test]
fn score_control_replays_takes_by_their_own_controls() {
    let tmp = scratch("score-control");
    let steer = common::root().join("models/bandai-steer-dae-lstm");
    let takes = format!("bvh:{}", common::fixture("bandai2").display());
    let json = tmp.join("replay.json");
    let run = daelstm(&[
        "score",
        "--control",
        "--data",
        &takes,
        "--model",
        arg(&steer),
        "--split",
        "all",
        "--json",
        arg(&json),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let text = stdout(&run);
    assert!(text.contains("1 of 1 takes replayed"), "{text}");
    let heading = table_rows(&text, "| heading error");
    assert!(heading[0][0] <= 10.0, "{text}");
    let skating = table_rows(&text, "| foot skating");
    assert!(skating[0][0] <= 2.0 * skating[0][1], "{text}");
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(report[0]["takes"].as_array().unwrap().len(), 1);
}

/// `score --control --data DATA --model MODEL` fails and says `says`.
fn score_control_is_refused(data: &str, model: &Path, says: &str) {
    let run = daelstm(&["score", "--control", "--data", data, "--model", arg(model)]);
    assert!(!run.status.success());
    assert!(stderr(&run).contains(says), "{}", stderr(&run));
}

/// `score --control` refuses by name a model without controls.
#[test]
fn score_control_refuses_a_model_trained_without_controls() {
    let walker = common::fixture("plain-walk-model");
    let cmu = format!("bvh:{}", common::fixture("cmu").display());
    score_control_is_refused(cmu.as_str(), &walker, "trained without controls");
}

/// `score --control` refuses by name data that is not BVH.
#[test]
fn score_control_refuses_data_that_is_not_bvh() {
    let steer = common::root().join("models/bandai-steer-dae-lstm");
    score_control_is_refused("cmu:nowhere", &steer, "--control replays BVH takes");
}

/// `train --actions` keeps one action's clips, the run records it, and `score` scores each
/// action with the run of its folder that learnt it.
#[test]
fn models_of_one_action_each_score_as_one_column() {
    let Some(dir) = common::data("h3.6m/dataset") else {
        return;
    };
    let tmp = scratch("actions");
    let data = format!("h36m:{}", dir.display());
    for action in ["walking", "eating"] {
        let out = tmp.join("per-action").join(action);
        let o = train(
            "lstm3lr",
            &data,
            &out,
            &format!("--actions {action} --epochs 1 --batches-per-epoch 2 --hidden 16 --residual"),
        );
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(
            stdout(&o).contains(&format!("H36m: {action})")),
            "{}",
            stdout(&o)
        );
        let state: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
        assert_eq!(state["actions"], serde_json::json!([action]));
    }
    let walking = tmp.join("per-action/walking");
    let eating = tmp.join("per-action/eating");
    let o = daelstm(&[
        "score",
        "--data",
        &data,
        "--model",
        arg(&walking),
        "--model",
        arg(&eating),
        "--actions",
        "walking,eating,smoking",
        "--metrics",
        "euler",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let column = format!(
        "| lstm3lr, one per action ({}) |",
        tmp.join("per-action").display()
    );
    let sections: Vec<&str> = text.split("### ").skip(1).collect();
    assert_eq!(sections.len(), 3, "{text}");
    for (section, scored) in sections.iter().zip([true, true, false]) {
        assert_eq!(section.contains(&column), scored, "{section}");
    }
    // A run that learnt an action its folder's column already has is a column of its own.
    let again = tmp.join("per-action/walking-again");
    std::fs::create_dir_all(&again).unwrap();
    for entry in std::fs::read_dir(&walking).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), again.join(entry.file_name())).unwrap();
    }
    let o = daelstm(&[
        "score",
        "--data",
        &data,
        "--model",
        arg(&walking),
        "--model",
        arg(&eating),
        "--model",
        arg(&again),
        "--actions",
        "walking",
        "--metrics",
        "euler",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains(&column), "{text}");
    assert!(
        text.contains(&format!("| lstm3lr ({}) |", again.display())),
        "{text}"
    );
    // BVH files name no action.
    let fixture = format!("bvh:{}", common::fixture("cmu").display());
    let o = train("lstm3lr", &fixture, &tmp.join("bvh"), "--actions walking");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--actions"), "{}", stderr(&o));
}

/// A data format the tool does not know is refused by its name.
#[test]
fn an_unknown_data_format_is_refused_naming_it() {
    refused(
        &["score", "--data", "h36n:/tmp"],
        &["unknown data format `h36n`".into()],
    );
}

/// A folder that holds no Human3.6M dataset is refused, asking whether it is the dataset.
#[test]
fn a_folder_that_is_not_the_dataset_is_refused_saying_so() {
    let tmp = scratch("bad-dataset");
    let not_a_dataset = format!("h36m:{}", tmp.display());
    refused(
        &["score", "--data", &not_a_dataset],
        &["is this the unpacked dataset folder?".into()],
    );
}
