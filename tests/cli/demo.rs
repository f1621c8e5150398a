//! `daelstm demo`: the shipped walk model on a fresh clone, and on every take its training held
//! out.

use daelstm_core::io::bvh::load_bvh;
use daelstm_metrics::plausibility::MotionRange;

use crate::common::{self, arg, daelstm, scratch, stderr, stdout};
use crate::helpers::{check_bvh, table_rows};

/// The main job on a fresh clone: the shipped walk model predicts 12 s from the CMU walk its
/// training held out, beats the frozen pose at 1 s, keeps walking, and everything it writes loads
/// back. Its long-term checks pass over 12 s and over 60 s, where zero-velocity's energy and
/// speed fail. `score --long` on the seed's folder gives the 60 s verdicts again.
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
    let o60 = daelstm(&["demo", "--out", arg(&long), "--seconds", "60"]);
    assert!(o60.status.success(), "{}", stderr(&o60));
    for (dir, out) in [(&tmp, &out), (&long, &stdout(&o60))] {
        let checks: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("checks.json")).unwrap()).unwrap();
        let verdicts = |name: &str| checks[name].as_array().unwrap().clone();
        for v in verdicts("DAE-LSTM") {
            assert_eq!(v["pass"], true, "{v}\n{out}");
        }
        let frozen = verdicts("zero-velocity");
        assert_eq!(frozen.len(), 5);
        for v in &frozen[..2] {
            assert_eq!(v["pass"], false, "energy and speed of a frozen pose: {v}");
        }
    }
    // `score --long` judges a folder's takes as the demo judges its seed, batched.
    let json = tmp.join("long.json");
    let model = common::root().join("models/cmu-walk-dae-lstm");
    let folder = format!("bvh:{}", arg(&common::fixture("cmu-walk")));
    let o = daelstm(&[
        "score",
        "--long",
        "--data",
        &folder,
        "--split",
        "all",
        "--model",
        arg(&model),
        "--json",
        arg(&json),
        "--plots",
        arg(&tmp.join("long")),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let strip = tmp.join("long/cmu-walk-dae-lstm/35_33.png");
    let len = std::fs::metadata(&strip).map_or(0, |m| m.len());
    assert!(len > 1000, "{}: {len} bytes", strip.display());
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let demo: serde_json::Value =
        serde_json::from_slice(&std::fs::read(long.join("checks.json")).unwrap()).unwrap();
    assert_eq!(
        report[0]["takes"][0]["checks"],
        demo["DAE-LSTM"],
        "{}",
        stdout(&o)
    );
    assert!(
        stdout(&o).contains("1 of 1 takes pass every check over 60 s"),
        "{}",
        stdout(&o)
    );
}

/// The shipped walk model seeded from each CMU walk its training held out, for 60 s: every take
/// passes every long-term check (models/README.md has each take's numbers), and the D-AE filter
/// lowers the error on those takes (Table 1).
/// Subject 39 walks faster than the others, with more arm swing: a model reading its root as
/// recorded leaned past the training range from its seeds.
#[test]
fn the_shipped_model_walks_on_from_held_out_takes() {
    let Some(walks) = common::data("locomotion/cmu") else {
        return;
    };
    let model = common::root().join("models/cmu-walk-dae-lstm");
    let json = scratch("held-out-walks").join("long.json");
    let data = format!("bvh:{}", arg(&walks));
    let o = daelstm(&[
        "score",
        "--long",
        "--data",
        &data,
        "--model",
        arg(&model),
        "--json",
        arg(&json),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let takes = report[0]["takes"].as_array().unwrap();
    let names: Vec<&str> = takes.iter().map(|t| t["take"].as_str().unwrap()).collect();
    assert_eq!(names.len(), HELD_OUT_WALKS.len(), "{names:?}");
    for take in HELD_OUT_WALKS {
        assert!(
            names.iter().any(|n| n.ends_with(take)),
            "{take} not judged: {names:?}"
        );
    }
    let failed: Vec<_> = takes
        .iter()
        .filter(|t| {
            t["checks"]
                .as_array()
                .unwrap()
                .iter()
                .any(|v| v["pass"] != true)
        })
        .collect();
    assert!(failed.is_empty(), "{}", stdout(&o));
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
