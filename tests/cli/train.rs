//! `daelstm train`: every model on real windows, the recipes and their stages, the curricula,
//! and the warnings and refusals of a training.

use std::path::Path;

use daelstm_core::io::bvh::load_bvh;
use daelstm_core::predict::predictor::{Model, Predictor};
use ndarray::s;

use crate::common::{self, arg, daelstm, scratch, stderr, stdout};
use crate::helpers::{TINY, TINY_DAE_LSTM, check_bvh, predict, train};

/// LSTM-3LR, ERD and S-RNN train on real BVH windows: validation loss (eq. 2) falls, and the run
/// folder records the model, its config and the command.
#[test]
fn sequence_models_train_on_real_windows() {
    let Some(dir) = common::data("dataset-1/data") else {
        return;
    };
    let tmp = scratch("sequence");
    let data = format!("bvh:{}", dir.display());
    for model in ["lstm3lr", "erd", "srnn"] {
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
        let loaded = Model::load(&out).unwrap();
        let rollout = |seed: ndarray::ArrayView2<f64>, frames| {
            Predictor::new(&loaded, seed)
                .unwrap()
                .rollout(frames)
                .remove(0)
        };
        let clip = load_bvh(dir.join("dataset-1_walk_normal_002.bvh")).unwrap();
        let seed = clip.frames.slice(s![..20, ..]);
        let rolled = rollout(seed, 6);
        assert_eq!(rolled.dim(), (6, clip.frames.ncols()));
        for k in 0..5 {
            let longer =
                ndarray::concatenate(ndarray::Axis(0), &[seed, rolled.slice(s![..k + 1, ..])])
                    .unwrap();
            let next = rollout(longer.view(), 1);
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
        let options = if model == "dae-lstm" {
            TINY_DAE_LSTM
        } else {
            TINY
        };
        let o = train(model, &data, &out, options);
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
    assert!(
        !stdout(&o).contains("warning: the validation loss"),
        "{}",
        stdout(&o)
    );
}

/// CMU 131's takes turn round, and their exporter keeps Y within 90 degrees, so the root's Z
/// and X jump by 180: `data info` and `train` say that rollouts will lie down, and what fixes
/// it. CMU's walk keeps its heading and gets no such warning.
#[test]
fn a_root_that_flips_with_the_heading_is_named_before_training() {
    let tmp = scratch("flips");
    let options = "--fps 30 --epochs 1 --batches-per-epoch 2 --hidden 16";
    for (fixture, warned) in [("cmu", true), ("cmu-walk", false)] {
        let data = format!("bvh:{}", common::fixture(fixture).display());
        let o = train("dae", &data, &tmp.join(fixture), options);
        assert!(o.status.success(), "{}", stderr(&o));
        let said = stdout(&o);
        let warning = said
            .lines()
            .find(|l| l.contains("spread over more than 90 degrees"));
        assert_eq!(warning.is_some(), warned, "{fixture}: {said}");
        if let Some(w) = warning {
            assert!(
                w.contains("Hips Zrotation") && w.contains("Hips Xrotation"),
                "{w}"
            );
            assert!(w.contains("train with --control heading,speed"), "{w}");
        }
        // `data info`, which a new folder meets first, says the same.
        let info = daelstm(&["data", "info", &data]);
        assert_eq!(
            stdout(&info).contains("spread over more than 90 degrees"),
            warned,
            "{fixture}: {}",
            stdout(&info)
        );
    }
}

/// The shared release's S8 smoking takes are S5's: `train` says it trains on them, and
/// `--without-test-copies` leaves them out and says so.
#[test]
fn training_without_test_copies_leaves_them_out() {
    let Some(dir) = common::data("h3.6m/dataset") else {
        return;
    };
    let tmp = scratch("test-copies");
    let data = format!("h36m:{}", dir.display());
    let trains = |name: &str, flag: &str, clips: usize, says: &str| {
        let options =
            format!("--actions smoking --epochs 1 --batches-per-epoch 1 --hidden 8 {flag}");
        let o = train("lstm3lr", &data, &tmp.join(name), &options);
        assert!(o.status.success(), "{}", stderr(&o));
        let said = stdout(&o);
        let wanted = format!("{clips} training and {clips} validation clips");
        assert!(said.contains(&wanted), "{said}");
        assert!(
            said.contains("S8/smoking_1.txt = S5/smoking_1.txt"),
            "{said}"
        );
        assert!(said.contains(says), "{said}");
    };
    trains("with", "", 8, "so their test windows are trained on");
    trains(
        "without",
        "--without-test-copies",
        6,
        "left out by --without-test-copies",
    );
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
