//! The `daelstm` binary as a user runs it: real files in, named errors for bad ones.

mod common;

use common::{arg, daelstm, scratch, stderr, stdout};

use std::path::Path;
use std::process::Output;

use daelstm_core::fk::positions;
use daelstm_core::io::bvh::load_bvh;
use daelstm_core::io::expmap_text::load_h36m;
use daelstm_core::predict::Trained;
use daelstm_metrics::plausibility::MotionRange;
use ndarray::s;

/// `daelstm train --model MODEL --data DATA --out OUT` plus `options` (whitespace-separated).
fn train(model: &str, data: &str, out: &Path, options: &str) -> Output {
    let mut args = vec!["train", "--model", model, "--data", data, "--out", arg(out)];
    args.extend(options.split_whitespace());
    daelstm(&args)
}

/// `daelstm predict` of 300 frames from `seed` into `out` with every model of `models`.
fn predict(models: &[&Path], seed: &str, out: &Path, options: &str) -> Output {
    let mut args = vec!["predict", "--seed", seed, "--out", arg(out)];
    for m in models {
        args.extend(["--model", arg(m)]);
    }
    args.extend(options.split_whitespace());
    daelstm(&args)
}

/// The options of a training that takes a second: every stage runs, nothing is learnt.
const TINY: &str = "--fps 30 --epochs 1 --batches-per-epoch 2 --hidden 16 --dae-hidden 16 \
                    --finetune-epochs 1 --window 20";

/// The numbers of every markdown table row of `text` that starts with `prefix`, row by row.
fn table_rows(text: &str, prefix: &str) -> Vec<Vec<f64>> {
    text.lines()
        .filter(|l| l.starts_with(prefix))
        .map(|l| l.split('|').filter_map(|c| c.trim().parse().ok()).collect())
        .collect()
}

/// Loads a BVH file this project wrote and checks its length and skeleton against `like`'s.
fn check_bvh(path: &Path, frames: usize, like: &daelstm_core::Skeleton) {
    let m = load_bvh(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(m.num_frames(), frames, "{}", path.display());
    assert!(
        m.skeleton.same_layout(like),
        "{}: another skeleton",
        path.display()
    );
    assert!(m.frames.iter().all(|v| v.is_finite()));
}

#[test]
fn data_info_describes_a_bvh_file() {
    let o = daelstm(&["data", "info", arg(&common::fixture("cmu/131_01.bvh"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("31 joints, 96 channels; root `Hips`"), "{out}");
    assert!(out.contains("rate: 120 fps; frames: 994"), "{out}");
    assert!(out.contains("dimensions kept"), "{out}");
}

/// A flat folder of one skeleton, two actors' bone lengths: one layout, summarised whole.
#[test]
fn data_info_on_a_bvh_folder_tells_actors_from_skeletons() {
    let tmp = scratch("info-folder");
    let take = std::fs::read_to_string(common::fixture("cmu/131_01.bvh")).unwrap();
    std::fs::write(tmp.join("a.bvh"), &take).unwrap();
    // Another actor: a longer first thigh, the same joints and channels.
    let other = take.replacen("OFFSET 1.24777 -1.64261 0.71711", "OFFSET 1.3 -1.8 0.8", 1);
    assert_ne!(other, take);
    std::fs::write(tmp.join("b.bvh"), other).unwrap();
    let o = daelstm(&["data", "info", &format!("bvh:{}", tmp.display())]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("2 clips, in one folder"), "{out}");
    assert!(out.contains("2 sets of bone offsets"), "{out}");
    assert!(!out.contains("other joints"), "{out}");
    assert!(out.contains("frames: 1988"), "both clips summarised: {out}");
    // A folder without its format says which to write.
    let o = daelstm(&["data", "info", arg(&tmp)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("bvh:"), "{}", stderr(&o));
}

#[test]
fn data_info_on_a_dataset_lists_missing_files() {
    let Some(dir) = common::data("h3.6m/dataset") else {
        return;
    };
    let o = daelstm(&["data", "info", &format!("h36m:{}", dir.display())]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("189 clips, subjects S1 S11 S5 S6 S7 S8 S9"),
        "{out}"
    );
    assert!(
        out.contains("missing 21 files: S5/discussion_1.txt"),
        "{out}"
    );
    assert!(
        out.contains("dimensions kept (std >= 1e-4): 54 of 99"),
        "{out}"
    );
}

#[test]
fn h36m_clip_converts_to_bvh_with_the_same_joint_positions() {
    let Some(dir) = common::data("h3.6m/dataset") else {
        return;
    };
    let tmp = scratch("convert");
    let input = dir.join("S5/walking_1.txt");
    let bvh = tmp.join("walking_1.bvh");
    let o = daelstm(&["data", "convert", arg(&input), arg(&bvh)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let original = positions(&load_h36m(&input).unwrap());
    let converted = positions(&load_bvh(&bvh).unwrap());
    let worst = (&original - &converted)
        .iter()
        .fold(0.0f64, |a, d| a.max(d.abs()));
    assert!(worst < 1e-3, "joint positions moved by {worst} mm");
    // And back to exp-map text: same frames count, loadable.
    let txt = tmp.join("again.txt");
    let o = daelstm(&["data", "convert", arg(&bvh), arg(&txt)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(load_h36m(&txt).unwrap().num_frames(), 3000);
}

/// BVH to exp-map text and back: the text holds no skeleton, `--skeleton` gives it again, and
/// every joint lands where it was.
#[test]
fn a_bvh_file_converts_to_text_and_back() {
    let tmp = scratch("round-trip");
    let original = common::fixture("cmu/131_01.bvh");
    let (txt, back) = (tmp.join("walk.txt"), tmp.join("walk.bvh"));
    let o = daelstm(&["data", "convert", arg(&original), arg(&txt)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = daelstm(&["data", "convert", arg(&txt), arg(&back)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--skeleton"), "{}", stderr(&o));
    let o = daelstm(&[
        "data",
        "convert",
        arg(&txt),
        arg(&back),
        "--skeleton",
        arg(&original),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (load_bvh(&original).unwrap(), load_bvh(&back).unwrap());
    assert_eq!((a.fps, a.num_frames()), (b.fps, b.num_frames()));
    let worst = (&positions(&a) - &positions(&b))
        .iter()
        .fold(0.0f64, |m, d| m.max(d.abs()));
    assert!(worst < 1e-3, "joint positions moved by {worst}");
}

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
    let (frozen, truth) = (&group["long"][0], &group["long"][1]);
    assert_eq!(frozen["method"], "zero-velocity");
    assert_eq!(truth["method"], "ground truth");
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

/// The main job on a fresh clone: the shipped walk model predicts 12 s from the CMU walk its
/// training held out, beats the frozen pose at 1 s, keeps walking, and everything it writes loads
/// back. Its long-term checks pass over 60 s, where zero-velocity's energy and speed fail.
#[test]
fn demo_walks_with_the_shipped_model() {
    let tmp = scratch("demo");
    let o = daelstm(&["demo", "--out", arg(&tmp)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("models/cmu-walk-dae-lstm (shipped)"), "{out}");
    // `| model | 0.5 s | 1 s |` rows of the error table, then of the energy table.
    let (model, frozen) = (
        table_rows(&out, "| DAE-LSTM |"),
        table_rows(&out, "| zero-velocity |"),
    );
    assert_eq!((model.len(), frozen.len()), (2, 2), "{out}");
    assert!(model[0][1] < frozen[0][1], "error at 1 s: {out}");
    assert!(model[1][0] > 0.5 && frozen[1][0] == 0.0, "energy: {out}");
    let skeleton = load_bvh(common::fixture("cmu-walk/35_33.bvh"))
        .unwrap()
        .skeleton;
    for (name, frames) in [
        ("prediction.bvh", 50 + 360),
        ("zero_velocity.bvh", 50 + 360),
        ("ground_truth.bvh", 50 + 53),
    ] {
        check_bvh(&tmp.join(name), frames, &skeleton);
    }
    for name in [
        "strip.png",
        "motion.gif",
        "viewer.html",
        "error.png",
        "energy.png",
    ] {
        let len = std::fs::metadata(tmp.join("pictures").join(name)).map_or(0, |m| m.len());
        assert!(len > 1000, "{name}: {len} bytes");
    }
    let long = tmp.join("60s");
    let o = daelstm(&["demo", "--out", arg(&long), "--seconds", "60"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let checks: serde_json::Value =
        serde_json::from_slice(&std::fs::read(long.join("checks.json")).unwrap()).unwrap();
    let verdicts = |name: &str| checks[name].as_array().unwrap().clone();
    for v in verdicts("DAE-LSTM") {
        assert_eq!(v["pass"], true, "{v}\n{}", stdout(&o));
    }
    let frozen = verdicts("zero-velocity");
    assert_eq!(frozen.len(), 5);
    for v in &frozen[..2] {
        assert_eq!(v["pass"], false, "energy and speed of a frozen pose: {v}");
    }
}

/// The shipped walk model seeded from each CMU walk its training held out, for 60 s: the demo's
/// take and at least three others pass every long-term check (models/README.md has each take's
/// numbers), and the D-AE filter lowers the error on those takes (Table 1).
#[test]
fn the_shipped_model_walks_on_from_held_out_takes() {
    let Some(walks) = common::data("locomotion/cmu") else {
        return;
    };
    let model = common::root().join("models/cmu-walk-dae-lstm");
    let tmp = scratch("held-out-walks");
    let mut passed = Vec::new();
    for take in HELD_OUT_WALKS {
        let out = tmp.join(take);
        let seed = walks.join(take);
        let o = daelstm(&[
            "demo",
            "--out",
            arg(&out),
            "--model",
            arg(&model),
            "--seed",
            arg(&seed),
            "--seconds",
            "60",
        ]);
        assert!(o.status.success(), "{take}: {}", stderr(&o));
        let checks: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("checks.json")).unwrap()).unwrap();
        let verdicts = checks["DAE-LSTM"].as_array().unwrap();
        if verdicts.iter().all(|v| v["pass"] == true) {
            passed.push(take);
        }
    }
    assert!(
        passed.len() >= 4 && passed.contains(&"35_33.bvh"),
        "{passed:?}"
    );
    let data = format!("bvh:{}", arg(&walks));
    let o = daelstm(&[
        "score",
        "--data",
        &data,
        "--model",
        arg(&model),
        "--without-filter",
        // The shortest held-out take, 16_21, has 78 frames: a 50-frame seed and 0.8 s.
        "--horizon",
        "800ms",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for take in HELD_OUT_WALKS {
        assert!(
            text.contains(take.trim_end_matches(".bvh")),
            "{take} not scored:\n{text}"
        );
    }
    let mean = |prefix: &str| -> f64 {
        let rows = table_rows(&text, prefix);
        let v = rows
            .first()
            .unwrap_or_else(|| panic!("no `{prefix}` row in\n{text}"));
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (filtered, unfiltered) = (mean("| dae-lstm ("), mean("| dae-lstm without filter ("));
    assert!(filtered < unfiltered, "{filtered} vs {unfiltered}: {text}");
}

/// The long-term checks pass real motion: each held-out CMU walk against the bounds of the 59
/// training takes, as `daelstm train` fits them into the shipped model's `range.json`. Each is
/// upright and moves like the training walks; 16_21, the fastest, has 94.9% plausible frames.
#[test]
fn held_out_walks_pass_the_checks_of_the_training_range() {
    let Some(walks) = common::data("locomotion/cmu") else {
        return;
    };
    let text = std::fs::read(common::root().join("models/cmu-walk-dae-lstm/range.json")).unwrap();
    let range: MotionRange = serde_json::from_slice(&text).unwrap();
    for take in HELD_OUT_WALKS {
        let m = load_bvh(walks.join(take)).unwrap().resample(30.0).unwrap();
        let floor = range.floor(&m.skeleton, m.frames.view());
        let c = range
            .check(&m.skeleton, m.frames.view(), 30.0, floor)
            .unwrap();
        assert!(c.plausible >= 0.9 && c.upright(), "{take}: {c:?}");
        assert!((0.6..1.6).contains(&c.energy), "{take}: {c:?}");
    }
}

/// The takes of `locomotion/cmu` that `train --seed 1` holds out (`bvh_validation(66, 1)`).
const HELD_OUT_WALKS: [&str; 7] = [
    "07_02.bvh",
    "16_21.bvh",
    "35_13.bvh",
    "35_32.bvh",
    "35_33.bvh",
    "39_05.bvh",
    "39_07.bvh",
];

/// `export` halves the weights, the export predicts what its run does to within f16 rounding, and
/// it refuses to be resumed.
#[test]
fn export_writes_a_half_size_run_that_predicts_alike() {
    let tmp = scratch("export");
    let run = tmp.join("run");
    let data = format!("bvh:{}", arg(&common::fixture("cmu")));
    let options = "--epochs 1 --batches-per-epoch 3 --hidden 32 --window 30 --fps 30";
    let o = train("lstm3lr", &data, &run, options);
    assert!(o.status.success(), "{}", stderr(&o));
    let half = tmp.join("half");
    let o = daelstm(&["export", "--model", arg(&run), "--out", arg(&half)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let size = |dir: &Path| std::fs::metadata(dir.join("model-1.bpk")).unwrap().len() as f64;
    let ratio = size(&half) / size(&run);
    assert!((0.45..0.55).contains(&ratio), "{ratio}");
    assert!(!half.join("optimizer-1.bpk").exists());
    let seed = common::fixture("cmu/131_02.bvh");
    let frames = |model: &Path| {
        let out = tmp.join(format!(
            "{}.bvh",
            model.file_name().unwrap().to_string_lossy()
        ));
        let o = predict(&[model], arg(&seed), &out, "--frames 10");
        assert!(o.status.success(), "{}", stderr(&o));
        load_bvh(&out).unwrap().frames
    };
    let worst = (&frames(&run) - &frames(&half))
        .iter()
        .fold(0.0f64, |m, d| m.max(d.abs()));
    assert!(worst < 0.5, "f16 moves a channel by {worst}");
    let o = train("lstm3lr", &data, &half, &format!("{options} --resume"));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("is an export of"), "{}", stderr(&o));
}

/// Each bad input gives a non-zero exit and an error naming the file and, where there is one, the
/// line and field; never a panic.
#[test]
fn bad_input_gives_named_errors() {
    let tmp = scratch("bad");
    let clip = std::fs::read_to_string(common::fixture("cmu/131_01.bvh")).unwrap();
    let truncated = tmp.join("truncated.bvh");
    std::fs::write(&truncated, &clip[..clip.len() * 2 / 3]).unwrap();
    let nan = tmp.join("nan.txt");
    let mut fields = vec!["0.0"; 99];
    fields[17] = "nan";
    std::fs::write(
        &nan,
        format!("{}\n{}\n", vec!["0.0"; 99].join(","), fields.join(",")),
    )
    .unwrap();
    let short = tmp.join("short.txt");
    std::fs::write(&short, vec!["0.0"; 98].join(",")).unwrap();
    let missing = tmp.join("absent.bvh");
    let not_a_dataset = format!("h36m:{}", tmp.display());
    let cases: Vec<(Vec<&str>, Vec<String>)> = vec![
        (
            vec!["data", "info", arg(&truncated)],
            vec![format!("{}:", truncated.display()), "truncated".into()],
        ),
        (
            vec!["data", "info", arg(&nan)],
            vec![format!("{}:2:18", nan.display()), "NaN".into()],
        ),
        (
            vec!["data", "info", arg(&short)],
            vec![
                format!("{}:1", short.display()),
                "98 values, expected 99".into(),
            ],
        ),
        (
            vec!["data", "info", arg(&missing)],
            vec![missing.display().to_string(), "No such file".into()],
        ),
        (
            vec!["score", "--data", "h36n:/tmp"],
            vec!["unknown data format `h36n`".into()],
        ),
        (
            vec!["score", "--data", &not_a_dataset],
            vec!["is this the unpacked dataset folder?".into()],
        ),
    ];
    for (args, needles) in cases {
        let o = daelstm(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        for needle in needles {
            assert!(err.contains(&needle), "{args:?}: `{needle}` not in: {err}");
        }
    }
}

/// The D-AE of a run folder applied to a fixed input.
fn dae_output(run: &Path, epoch: usize) -> Vec<f32> {
    use burn::prelude::*;
    use burn::store::ModuleRecord;
    use burn::tensor::Bytes;
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    let config: daelstm_core::model::dae::DaeConfig =
        serde_json::from_value(state["model_config"].clone()).unwrap();
    let device = Device::flex();
    let bytes = std::fs::read(run.join(format!("model-{epoch}.bpk"))).unwrap();
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes)).unwrap();
    let model = config.init(&device).load_record(record);
    let input = Tensor::<2>::ones([2, config.features], &device).mul_scalar(0.5);
    model
        .forward(input)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()
}

/// Training stopped half-way and started again with the same command ends bit-identical to an
/// uninterrupted run: seeds are per epoch, and Adam's moments are checkpointed with the weights.
#[test]
fn interrupted_dae_training_resumes_bit_identically() {
    let Some(dir) = common::data("dataset-1/data") else {
        return;
    };
    let tmp = scratch("resume");
    let data = format!("bvh:{}", dir.display());
    let options = "--epochs 4 --batches-per-epoch 20 --hidden 64 --seed 3";
    let run = |out: &Path, extra: &str| {
        let o = train("dae", &data, out, &format!("{options} {extra}"));
        assert!(o.status.success(), "{}", stderr(&o));
        stdout(&o)
    };
    let (whole, parts) = (tmp.join("whole"), tmp.join("parts"));
    run(&whole, "");
    let first = run(&parts, "--stop-after 2");
    assert!(
        first.contains("epoch   2:") && !first.contains("epoch   3:"),
        "{first}"
    );
    assert!(parts.join("model-2.bpk").exists() && !parts.join("model-4.bpk").exists());
    let second = run(&parts, "--resume");
    assert!(
        second.contains("resuming") && second.contains("epoch   4:"),
        "{second}"
    );
    // The weight files carry random parameter ids, so compare what the weights compute.
    let (a, b) = (dae_output(&whole, 4), dae_output(&parts, 4));
    assert!(a == b, "resumed weights differ from uninterrupted ones");
    let logs = |d: &Path| std::fs::read_to_string(d.join("log.jsonl")).unwrap();
    let losses = |log: String| -> Vec<(f64, f64)> {
        log.lines()
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                (
                    v["train_loss"].as_f64().unwrap(),
                    v["valid_loss"].as_f64().unwrap(),
                )
            })
            .collect()
    };
    assert_eq!(losses(logs(&whole)), losses(logs(&parts)));
    assert!(
        !parts.join("model-2.bpk").exists(),
        "old epochs are cleaned up"
    );
    let log = std::fs::read_to_string(parts.join("log.jsonl")).unwrap();
    assert_eq!(log.lines().count(), 4);
    // The validation loss of the last epoch is below that of the first: it learned something.
    let loss = |line: &str| -> f64 {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        v["valid_loss"].as_f64().unwrap()
    };
    let lines: Vec<&str> = log.lines().collect();
    assert!(loss(lines[3]) < loss(lines[0]), "{log}");
    // An existing run is never overwritten by accident...
    let o = train("dae", &data, &parts, "");
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("add --resume"), "{}", stderr(&o));
    // ...a different config in the same folder is refused, not mixed in, and so is another --seed,
    // which draws another BVH validation split: other data...
    let o = train("dae", &data, &parts, "--epochs 5 --seed 3 --resume");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("choose another --out")
            && stderr(&o).contains("batches_per_epoch")
            && stderr(&o).contains("differ"),
        "{}",
        stderr(&o)
    );
    let o = train(
        "dae",
        &data,
        &parts,
        "--epochs 4 --batches-per-epoch 20 --hidden 64 --resume",
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--seed"), "{}", stderr(&o));
    // ...and so is data of another skeleton.
    let cmu = common::data("bvh11-cmu131").unwrap();
    let cmu = format!("bvh:{}", cmu.display());
    let o = train("dae", &cmu, &parts, &format!("{options} --resume"));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("another skeleton"), "{}", stderr(&o));
    // More epochs with the run's own options train on from where it stopped.
    let more = options.replace("--epochs 4", "--epochs 6");
    let o = train("dae", &data, &parts, &format!("{more} --resume"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("epoch   5:") && stdout(&o).contains("epoch   6:"),
        "{}",
        stdout(&o)
    );
    assert_eq!(logs(&parts).lines().count(), 6);
}

/// LSTM-3LR and ERD train on real BVH windows: validation loss (eq. 2) falls, and the run folder
/// records the model, its config and the command.
#[test]
fn sequence_models_train_on_real_windows() {
    let Some(dir) = common::data("dataset-1/data") else {
        return;
    };
    let tmp = scratch("sequence");
    let data = format!("bvh:{}", dir.display());
    for model in ["lstm3lr", "erd"] {
        let out = tmp.join(model);
        let options = "--epochs 3 --batches-per-epoch 15 --hidden 32 --window 30";
        let o = train(model, &data, &out, options);
        assert!(o.status.success(), "{model}: {}", stderr(&o));
        assert!(
            stdout(&o).contains("validation loss of zero-velocity"),
            "{}",
            stdout(&o)
        );
        let log = std::fs::read_to_string(out.join("log.jsonl")).unwrap();
        let valid: Vec<f64> = log
            .lines()
            .map(|l| {
                serde_json::from_str::<serde_json::Value>(l).unwrap()["valid_loss"]
                    .as_f64()
                    .unwrap()
            })
            .collect();
        assert_eq!(valid.len(), 3);
        assert!(valid[2] < valid[0] * 0.8, "{model}: validation {valid:?}");
        let state: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
        assert_eq!(state["model"], model);
        assert_eq!(state["train"]["window"], 30);
        assert!(
            state["command"]
                .as_array()
                .unwrap()
                .iter()
                .any(|a| a == "--window")
        );
        assert_eq!(state["normalizer"]["scaling"], "min-max");

        // Rolling out is feeding each prediction back: the (k+1)-th predicted frame is what the
        // model predicts next after the seed plus the first k predicted frames.
        let trained = Trained::load(&out).unwrap();
        let clip = load_bvh(dir.join("dataset-1_walk_normal_002.bvh")).unwrap();
        let seed = clip.frames.slice(s![..20, ..]);
        let rolled = trained.rollout(seed, 6).unwrap();
        assert_eq!(rolled.dim(), (6, clip.frames.ncols()));
        for k in 0..5 {
            let longer =
                ndarray::concatenate(ndarray::Axis(0), &[seed, rolled.slice(s![..k + 1, ..])])
                    .unwrap();
            let next = trained.rollout(longer.view(), 1).unwrap();
            let worst = (&next.row(0) - &rolled.row(k + 1))
                .iter()
                .fold(0.0f64, |a, d| a.max(d.abs()));
            assert!(worst < 1e-3, "{model}: frame {}: {worst}", k + 1);
        }
        // 300 predicted frames from a Bandai seed, on the seed's own skeleton, beside the truth.
        let seed = common::fixture("bandai/dataset-1_walk_normal_002.bvh");
        let pred = out.join("pred.bvh");
        // Bandai clips are short (this one: 31 frames at 30 fps): seed with the first 20.
        let o = predict(
            &[&out],
            arg(&seed),
            &pred,
            "--seed-range 0..20 --with-ground-truth",
        );
        assert!(o.status.success(), "{model}: {}", stderr(&o));
        let bandai = load_bvh(&seed).unwrap();
        check_bvh(&pred, 300, &bandai.skeleton);
        let truth = load_bvh(out.join("pred.truth.bvh")).unwrap();
        assert_eq!(truth.num_frames(), 11, "as far as the data goes");
        assert_eq!(
            truth.frames.row(0),
            bandai.frames.row(20),
            "the truth follows the seed"
        );
        // A Bandai model is not a Human3.6M model: score says so.
        if let Some(h36m) = common::data("h3.6m/dataset") {
            let o = daelstm(&[
                "score",
                "--data",
                &format!("h36m:{}", h36m.display()),
                "--model",
                arg(&out),
            ]);
            assert_eq!(o.status.code(), Some(1));
            assert!(
                stderr(&o).contains("not on Human3.6M at 25 fps"),
                "{}",
                stderr(&o)
            );
        }
        // Scored on the Bandai files it held out, in the paper's cm per joint.
        let json = out.join("score.json");
        let o = daelstm(&[
            "score",
            "--data",
            &format!("bvh:{}", dir.display()),
            "--model",
            arg(&out),
            "--metrics",
            "mpjpe,npss,energy",
            "--horizon",
            "2s",
            "--windows",
            "1",
            "--json",
            arg(&json),
        ]);
        assert!(o.status.success(), "{model}: {}", stderr(&o));
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert!(
            report["data"]
                .as_str()
                .unwrap()
                .contains("validation files")
        );
        let groups = report["groups"].as_array().unwrap();
        assert!(groups.len() >= 3, "{}", stdout(&o));
        for g in groups {
            let (frozen, rolled) = (&g["long"][0], &g["long"][1]);
            assert_eq!(frozen["position"]["unit"], "cm/joint");
            // Files shorter than the horizon are scored to their own end.
            assert!(g["long_frames"].as_u64().unwrap() <= 60, "2 s at 30 fps");
            assert!(
                frozen["energy"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .all(|s| s["ratio"] == 0.0)
            );
            let errors = rolled["position"]["per_frame"].as_array().unwrap();
            assert!(errors.iter().all(|e| e.as_f64().unwrap().is_finite()));
        }
        // The last group pools every window: at each horizon its error is the mean of the
        // actions' weighted by the windows that reach it there.
        let (all, actions) = groups.split_last().unwrap();
        assert_eq!(all["label"], "all");
        assert_eq!(all["long_frames"], 60, "the longest files reach 2 s");
        let weight = |g: &serde_json::Value| g["source"].as_str().unwrap().split(", ").count();
        let files: usize = actions.iter().map(weight).sum();
        assert_eq!(all["source"], format!("{files} files"));
        for row in 0..2 {
            let at = |g: &serde_json::Value| -> Vec<(u64, f64, f64)> {
                let p = &g["long"][row]["position"];
                let values = p["values"].as_array().unwrap();
                let windows = p["windows"].as_array().unwrap();
                values
                    .iter()
                    .zip(windows)
                    .map(|(v, n)| {
                        let v = v.as_array().unwrap();
                        let ms = v[0].as_u64().unwrap();
                        (ms, v[1].as_f64().unwrap(), n.as_f64().unwrap())
                    })
                    .collect()
            };
            let pooled_all = at(all);
            assert_eq!(pooled_all[0].2 as usize, files, "one window per file");
            assert!(
                pooled_all.last().unwrap().2 < files as f64,
                "short files stop early"
            );
            for (ms, got, n) in pooled_all {
                let (sum, count) = actions
                    .iter()
                    .flat_map(|g| at(g).into_iter().filter(|h| h.0 == ms))
                    .fold((0.0, 0.0), |(s, c), (_, e, w)| (s + e * w, c + w));
                assert_eq!(count, n, "{ms} ms");
                let pooled = sum / count;
                assert!(
                    (got - pooled).abs() <= 1e-6 * pooled.abs().max(1.0),
                    "{ms} ms: {got} {pooled}"
                );
            }
        }
    }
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

/// The DAE-LSTM recipe runs its three stages, resumes as a whole, and can start from a D-AE trained
/// elsewhere.
#[test]
fn dae_lstm_recipe_runs_resumes_and_reuses_parts() {
    let Some(dir) = common::data("dataset-1/data") else {
        return;
    };
    let tmp = scratch("dae-lstm");
    let data = format!("bvh:{}", dir.display());
    let out = tmp.join("full");
    let options = "--epochs 2 --batches-per-epoch 8 --hidden 32 --dae-hidden 32 --window 20";
    let run = |out: &Path, extra: &str| {
        let o = train("dae-lstm", &data, out, &format!("{options} {extra}"));
        assert!(o.status.success(), "{}", stderr(&o));
        stdout(&o)
    };
    let first = run(&out, "");
    for stage in ["1/3", "2/3", "3/3"] {
        assert!(first.contains(&format!("stage {stage}")), "{first}");
    }
    for folder in ["pretrain-dae", "pretrain-lstm", "."] {
        assert!(out.join(folder).join("model-2.bpk").exists(), "{folder}");
    }
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(state["model"], "dae-lstm");
    assert_eq!(state["train"]["learning_rate"], 1e-4);
    assert_eq!(state["train"]["dropout"], serde_json::json!([0.1, 0.0]));
    // Everything is done: running again trains nothing.
    let again = run(&out, "--resume");
    assert!(!again.contains("epoch   1:"), "{again}");
    // A D-AE from another run replaces the pre-training stage.
    let reused = tmp.join("reused");
    let dae = out.join("pretrain-dae");
    let third = run(&reused, &format!("--from-dae {}", dae.display()));
    assert!(
        !third.contains("stage 1/3") && third.contains("stage 3/3"),
        "{third}"
    );
    assert!(!reused.join("pretrain-dae").exists());
    // Fine-tuning on rollouts (the hand-written backward pass through the fed-back frames), its
    // features weighed against zero-velocity's, from both parts: only stage 3 runs, its validation
    // losses are those of rollouts, and the weighting is saved with the run.
    let rolled = tmp.join("fed-back");
    let lstm = out.join("pretrain-lstm");
    let parts = format!(
        "--from-dae {} --from-lstm {}",
        dae.display(),
        lstm.display()
    );
    let fourth = run(
        &rolled,
        &format!("{parts} --fed-back 8 --finetune-relative 1 --finetune-relative-unit feature"),
    );
    assert!(
        !fourth.contains("stage 2/3") && fourth.contains("epoch   2:"),
        "{fourth}"
    );
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rolled.join("run.json")).unwrap()).unwrap();
    assert_eq!(state["train"]["relative"], 1.0);
    assert_eq!(state["train"]["relative_unit"], "feature");
    assert_eq!(state["train"]["fed_back"], 8);
    let log = std::fs::read_to_string(rolled.join("log.jsonl")).unwrap();
    for line in log.lines() {
        let epoch: serde_json::Value = serde_json::from_str(line).unwrap();
        let valid = epoch["valid_loss"].as_f64().unwrap();
        assert!(valid.is_finite() && valid > 0.0, "{line}");
    }
    // The DAE-LSTM and its own unfiltered LSTM side by side, one file each.
    let seed = common::fixture("bandai/dataset-1_walk_normal_002.bvh");
    let o = predict(
        &[&out, &lstm],
        arg(&seed),
        &tmp.join("pred.bvh"),
        "--seed-frames 20",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let skeleton = load_bvh(&seed).unwrap().skeleton;
    check_bvh(&tmp.join("pred.full.bvh"), 300, &skeleton);
    check_bvh(&tmp.join("pred.pretrain-lstm.bvh"), 300, &skeleton);
    let (a, b) = (
        load_bvh(tmp.join("pred.full.bvh")).unwrap(),
        load_bvh(tmp.join("pred.pretrain-lstm.bvh")).unwrap(),
    );
    assert!(a.frames != b.frames, "the D-AE filter changes the rollout");
}

/// The D-AE's noise and joint-dropout curricula and the plateau rule come from the command line
/// (Fig. 2's schemes; longer schedules) and are saved in run.json; joint dropout is refused for a
/// model that has none.
#[test]
fn training_curricula_are_chosen_and_recorded() {
    let tmp = scratch("curricula");
    let data = format!("bvh:{}", arg(&common::fixture("cmu")));
    let out = tmp.join("dae");
    // Only a 90% gain counts as progress, so the second epoch is flat and, with a patience of
    // one epoch, halves the rate and the layer dropout.
    let o = train(
        "dae",
        &data,
        &out,
        "--epochs 2 --batches-per-epoch 2 --hidden 16 --fps 30 --noise 0 --joint-dropout 0,0.2 \
         --patience 1 --min-gain 0.9",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(state["train"]["noise"], serde_json::json!([0.0]));
    assert_eq!(state["train"]["dropout"], serde_json::json!([0.0, 0.2]));
    assert_eq!(state["train"]["patience"], 1);
    assert_eq!(state["train"]["min_gain"], 0.9);
    assert_eq!(state["plateau"]["lr"], 2.5e-4);
    assert_eq!(state["plateau"]["layer_dropout"], 0.25);
    let o = train("dae", &data, &tmp.join("p"), "--patience 0");
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--patience: 0"), "{}", stderr(&o));
    let o = train("lstm3lr", &data, &tmp.join("l"), "--joint-dropout 0.1");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--joint-dropout applies to"),
        "{}",
        stderr(&o)
    );
}

/// A folder of one BVH file has no file to spare for validation: its last tenth validates, and
/// every model trains on it with a finite validation loss (issue 30: it panicked, or logged NaN).
#[test]
fn a_folder_of_one_bvh_file_trains() {
    let tmp = scratch("one-file");
    let folder = tmp.join("walks");
    std::fs::create_dir_all(&folder).unwrap();
    std::fs::copy(common::fixture("cmu/131_01.bvh"), folder.join("131_01.bvh")).unwrap();
    let data = format!("bvh:{}", folder.display());
    for model in ["dae", "lstm3lr", "dae-lstm"] {
        let out = tmp.join(model);
        let o = train(model, &data, &out, TINY);
        assert!(o.status.success(), "{model}: {}", stderr(&o));
        assert!(
            stdout(&o).contains("1 training and 1 validation clips"),
            "{}",
            stdout(&o)
        );
        let log = std::fs::read_to_string(out.join("log.jsonl")).unwrap();
        let last: serde_json::Value = serde_json::from_str(log.lines().last().unwrap()).unwrap();
        assert!(
            last["valid_loss"].as_f64().is_some_and(f64::is_finite),
            "{model}: {log}"
        );
    }
    // Its last tenth, 24 frames, holds no window of 30: said before training starts.
    let out = tmp.join("long-window");
    let o = train("dae-lstm", &data, &out, "--fps 30 --window 30");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("no validation clip has the 30 frames"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists(), "a refused command leaves no folder behind");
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

/// A next-pose model far behind zero-velocity says that its first frame will jump, and what
/// fixes it; a residual one, which starts from zero-velocity, does not (issue 30's first-frame
/// jump on a briefly trained rig).
#[test]
fn an_undertrained_model_warns_that_it_jumps_from_the_seed() {
    let tmp = scratch("undertrained");
    let data = format!("bvh:{}", common::fixture("cmu").display());
    let options = "--fps 30 --epochs 1 --batches-per-epoch 2 --hidden 16 --window 20";
    let o = train("lstm3lr", &data, &tmp.join("plain"), options);
    assert!(o.status.success(), "{}", stderr(&o));
    let said = stdout(&o);
    assert!(
        said.contains("warning: the validation loss")
            && said.contains("times zero-velocity's")
            && said.contains("add --residual"),
        "{said}"
    );
    let o = train(
        "lstm3lr",
        &data,
        &tmp.join("residual"),
        &format!("{options} --residual"),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stdout(&o).contains("warning:"), "{}", stdout(&o));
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

/// Rigs the tests do not otherwise use, made from a CMU take: each command exits 0 on each
/// (issue 30: a user's own folder, end to end).
#[test]
fn every_command_runs_on_rigs_of_other_sources() {
    let take = std::fs::read_to_string(common::fixture("cmu/131_01.bvh")).unwrap();
    let (hierarchy, motion) = take.split_once("MOTION").unwrap();
    let frames: Vec<&str> = motion
        .lines()
        .skip(3)
        .filter(|l| !l.trim().is_empty())
        .collect();
    let write = |hierarchy: &str, frames: &[String], frame_time: f64| {
        format!(
            "{hierarchy}MOTION\nFrames: {}\nFrame Time: {frame_time}\n{}\n",
            frames.len(),
            frames.join("\n")
        )
    };
    let all: Vec<String> = frames.iter().map(|l| l.to_string()).collect();
    let rigs: Vec<(&str, String)> = vec![
        // Joint names with a namespace, as Mixamo writes them.
        (
            "renamed",
            write(
                &hierarchy
                    .replace("ROOT ", "ROOT rig:")
                    .replace("JOINT ", "JOINT rig:"),
                &all,
                1.0 / 120.0,
            ),
        ),
        // Rotations in XYZ order.
        (
            "xyz",
            write(
                &hierarchy.replace(
                    "Zrotation Yrotation Xrotation",
                    "Xrotation Yrotation Zrotation",
                ),
                &all,
                1.0 / 120.0,
            ),
        ),
        // 60 fps: every other frame.
        (
            "60fps",
            write(
                hierarchy,
                &all.iter().step_by(2).cloned().collect::<Vec<_>>(),
                1.0 / 60.0,
            ),
        ),
        // A static root at the origin above the hips, as Bandai-Namco and iClone write.
        (
            "static-root",
            write(
                &(hierarchy.replacen(
                    "ROOT Hips\n{",
                    "ROOT ground\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition \
                     Zrotation Yrotation Xrotation\n\tJOINT Hips\n{",
                    1,
                ) + "}\n"),
                &all.iter()
                    .map(|l| format!("0 0 0 0 0 0 {l}"))
                    .collect::<Vec<_>>(),
                1.0 / 120.0,
            ),
        ),
    ];
    // Two finger joints under the left wrist, as a rig with hands has: their channels come
    // right after the wrist's.
    let wrist = hierarchy.find("JOINT LeftWrist").unwrap();
    let after = wrist + hierarchy[wrist..].find("CHANNELS").unwrap();
    let after = after + hierarchy[after..].find('\n').unwrap() + 1;
    let column: usize = hierarchy[..after]
        .lines()
        .filter_map(|l| l.trim().strip_prefix("CHANNELS "))
        .map(|c| {
            c.split_whitespace()
                .next()
                .unwrap()
                .parse::<usize>()
                .unwrap()
        })
        .sum();
    let finger = "JOINT LIndex1\n{\nOFFSET 0 -1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n\
                  JOINT LIndex2\n{\nOFFSET 0 -0.5 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n\
                  End Site\n{\nOFFSET 0 -0.4 0\n}\n}\n}\n";
    let with_fingers = format!("{}{finger}{}", &hierarchy[..after], &hierarchy[after..]);
    let finger_frames: Vec<String> = all
        .iter()
        .map(|l| {
            let mut v: Vec<&str> = l.split_whitespace().collect();
            v.splice(column..column, ["5", "0", "0", "10", "0", "0"]);
            v.join(" ")
        })
        .collect();
    let mut rigs = rigs;
    rigs.push(("fingers", write(&with_fingers, &finger_frames, 1.0 / 120.0)));
    let tmp = scratch("rigs");
    for (name, text) in rigs {
        let folder = tmp.join(name);
        std::fs::create_dir_all(&folder).unwrap();
        let file = folder.join(format!("{name}.bvh"));
        std::fs::write(&file, text).unwrap();
        let data = format!("bvh:{}", folder.display());
        let ok = |o: Output, what: &str| {
            assert!(o.status.success(), "{name}, {what}: {}", stderr(&o));
            stdout(&o)
        };
        let info = ok(daelstm(&["data", "info", &data]), "data info");
        let joints = if name == "fingers" {
            33
        } else if name == "static-root" {
            32
        } else {
            31
        };
        assert!(info.contains(&format!("{joints} joints")), "{name}: {info}");
        let run = tmp.join(format!("{name}-run"));
        ok(train("dae-lstm", &data, &run, TINY), "train");
        let pred = tmp.join(format!("{name}-pred.bvh"));
        ok(
            predict(&[&run], arg(&file), &pred, "--frames 60"),
            "predict",
        );
        check_bvh(&pred, 60, &load_bvh(&file).unwrap().skeleton);
        ok(
            daelstm(&[
                "score",
                "--data",
                &data,
                "--model",
                arg(&run),
                "--split",
                "all",
                "--horizon",
                "1s",
            ]),
            "score",
        );
        let txt = tmp.join(format!("{name}.txt"));
        let back = tmp.join(format!("{name}-back.bvh"));
        ok(
            daelstm(&["data", "convert", arg(&file), arg(&txt)]),
            "convert to text",
        );
        ok(
            daelstm(&[
                "data",
                "convert",
                arg(&txt),
                arg(&back),
                "--skeleton",
                arg(&file),
            ]),
            "convert back",
        );
        let strip = tmp.join(format!("{name}.png"));
        ok(
            daelstm(&[
                "render",
                "strip",
                "--bvh",
                arg(&file),
                "--bvh",
                arg(&pred),
                "--out",
                arg(&strip),
            ]),
            "render",
        );
    }
    // A folder of two skeletons: each command names the file it leaves out and how it differs.
    let mixed = tmp.join("mixed");
    std::fs::create_dir_all(&mixed).unwrap();
    std::fs::copy(common::fixture("cmu/131_01.bvh"), mixed.join("a.bvh")).unwrap();
    let other = mixed.join("b.bvh");
    std::fs::copy(common::fixture("cmu-walk/35_33.bvh"), &other).unwrap();
    let data = format!("bvh:{}", mixed.display());
    let why = "b.bvh: joint 3 is `LeftHip` against `LeftUpLeg`";
    let info = stdout(&daelstm(&["data", "info", &data]));
    assert!(
        info.contains("1 clip of another skeleton") && info.contains(why),
        "{info}"
    );
    let run = tmp.join("mixed-run");
    let o = train("dae-lstm", &data, &run, TINY);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("1 clip of another skeleton or rate skipped"),
        "{}",
        stdout(&o)
    );
    assert!(stdout(&o).contains(why), "{}", stdout(&o));
    let o = daelstm(&[
        "score",
        "--data",
        &data,
        "--model",
        arg(&run),
        "--split",
        "all",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("1 file of another skeleton left out"),
        "{}",
        stdout(&o)
    );
    let o = predict(&[&run], arg(&other), &tmp.join("mixed.bvh"), "");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("joint 3 is `LeftHip` against `LeftUpLeg`"),
        "{}",
        stderr(&o)
    );
}

/// `drive` steers the shipped steering model by a script file: a table row per command, the
/// 10 s spans, BVH of seed and drive, measures and pictures. A model without controls, a
/// script line that is not a command and a built-in name it does not know are named.
#[test]
fn drive_steers_the_shipped_model_by_a_script() {
    let tmp = scratch("drive");
    let script = tmp.join("turn.txt");
    std::fs::write(&script, "# walk, then turn left\n0 0 1.2\n3 90 1.2\n").unwrap();
    let seed = common::fixture("bandai2/dataset-2_walk_normal_008.bvh");
    let out = tmp.join("out");
    let steer = common::root().join("models/bandai-steer-dae-lstm");
    let walker = common::root().join("models/cmu-walk-dae-lstm");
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

    let bad = tmp.join("bad.txt");
    std::fs::write(&bad, "0 0 1.2\n2 left 1.2\n").unwrap();
    let cmu = common::fixture("cmu/131_01.bvh");
    for (args, says) in [
        (
            vec![
                "--model",
                model,
                "--seed",
                arg(&seed),
                "--script",
                arg(&bad),
            ],
            format!("{}:2: `left` is not a number", bad.display()),
        ),
        (
            vec!["--model", model, "--seed", arg(&seed), "--script", "spiral"],
            "neither a file nor a built-in".into(),
        ),
        (
            vec!["--model", arg(&walker), "--seed", arg(&cmu)],
            "trained without controls".into(),
        ),
    ] {
        let mut full = vec!["drive", "--out", arg(&out)];
        full.extend(args);
        let run = daelstm(&full);
        assert!(!run.status.success());
        assert!(stderr(&run).contains(&says), "{}", stderr(&run));
    }
}

/// `score --control` replays the held-out fixture by its own controls and writes the report;
/// a model without controls, or data that is not BVH, is refused by name.
#[test]
fn score_control_replays_takes_by_their_own_controls() {
    let tmp = scratch("score-control");
    let steer = common::root().join("models/bandai-steer-dae-lstm");
    let walker = common::root().join("models/cmu-walk-dae-lstm");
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

    let cmu = format!("bvh:{}", common::fixture("cmu").display());
    for (data, model, says) in [
        (cmu.as_str(), &walker, "trained without controls"),
        ("cmu:nowhere", &steer, "--control replays BVH takes"),
    ] {
        let run = daelstm(&["score", "--control", "--data", data, "--model", arg(model)]);
        assert!(!run.status.success());
        assert!(stderr(&run).contains(says), "{}", stderr(&run));
    }
}

/// `train --recipe FILE` trains exactly what the file's flags given by hand train, and the run
/// records those flags, with the command line's own winning.
#[test]
fn a_recipe_file_trains_as_its_flags_do() {
    let tmp = scratch("recipe");
    let data = format!("bvh:{}", common::fixture("cmu").display());
    let recipe = tmp.join("tiny.toml");
    std::fs::write(
        &recipe,
        "# a tiny LSTM-3LR\nmodel = \"lstm3lr\"\nepochs = 5\nhidden = 16\nwindow = 20\n\
         residual = true\nnoise = [0, 0.01]\n",
    )
    .unwrap();
    let by_file = tmp.join("by-file");
    let o = daelstm(&[
        "train",
        "--recipe",
        arg(&recipe),
        "--data",
        &data,
        "--out",
        arg(&by_file),
        "--epochs",
        "2",
        "--batches-per-epoch",
        "3",
        "--fps",
        "30",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let by_hand = tmp.join("by-hand");
    let o = train(
        "lstm3lr",
        &data,
        &by_hand,
        "--epochs 2 --hidden 16 --window 20 --residual --noise 0,0.01 --batches-per-epoch 3 --fps 30",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for file in ["model-2.bpk", "optimizer-2.bpk"] {
        let read = |dir: &Path| std::fs::read(dir.join(file)).unwrap();
        assert!(read(&by_file) == read(&by_hand), "{file} differs");
    }
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(by_file.join("run.json")).unwrap()).unwrap();
    let command: Vec<&str> = state["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap())
        .collect();
    assert!(!command.contains(&"--recipe"), "{command:?}");
    for flag in ["--model", "lstm3lr", "--residual", "--noise", "0,0.01"] {
        assert!(command.contains(&flag), "{flag} in {command:?}");
    }
    assert_eq!(state["train"]["epochs"], 2);

    let bad = tmp.join("bad.toml");
    std::fs::write(&bad, "model = \"lstm3lr\"\nfedback = 50\n").unwrap();
    let o = daelstm(&[
        "train",
        "--recipe",
        arg(&bad),
        "--data",
        &data,
        "--out",
        "x",
    ]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("bad.toml") && err.contains("`fedback`"),
        "{err}"
    );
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
    // Two runs of one folder that learnt the same action cannot share its column.
    let o = daelstm(&[
        "score",
        "--data",
        &data,
        "--model",
        arg(&walking),
        "--model",
        arg(&walking),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("score them apart"), "{}", stderr(&o));
    // BVH files name no action.
    let fixture = format!("bvh:{}", common::fixture("cmu").display());
    let o = train("lstm3lr", &fixture, &tmp.join("bvh"), "--actions walking");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--actions"), "{}", stderr(&o));
}
