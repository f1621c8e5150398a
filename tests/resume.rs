//! Crash safety and determinism of `daelstm train`: a run killed with SIGKILL mid-epoch resumes
//! with the same command, loses at most the epoch it was in, and ends with the same checkpoint,
//! byte for byte, as a run never interrupted; two runs of one seed and config write identical
//! checkpoints; a diverging run stops with a named error and keeps its last good epoch; a run
//! folder that cannot be written is reported, not panicked on.

mod common;

use common::{scratch, stderr, stdout};

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use daelstm_core::run::RunDir;

fn daelstm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_daelstm"))
}

/// A data folder of two copies of the Bandai fixture (one trains, one validates).
fn bandai(dir: &Path) -> String {
    let data = dir.join("bandai");
    std::fs::create_dir_all(&data).unwrap();
    let clip = common::fixture("bandai/dataset-1_walk_normal_002.bvh");
    for name in ["a.bvh", "b.bvh"] {
        std::fs::copy(&clip, data.join(name)).unwrap();
    }
    format!("bvh:{}", data.display())
}

/// `train` of `model` on `data` into `out` with `options`.
fn train(model: &str, data: &str, out: &Path, options: &str) -> Command {
    let mut c = daelstm();
    c.args(["train", "--model", model, "--data", data, "--out"])
        .arg(out)
        .args(options.split_whitespace());
    c
}

fn run_ok(mut c: Command) -> String {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    stdout(&o)
}

/// The files of a finished run that must match between runs: weights, Adam's moments, and the
/// losses of every epoch (the log's seconds differ, and run.json records the command line).
fn checkpoint(run: &Path, epoch: usize) -> (Vec<u8>, Vec<u8>, Vec<String>) {
    let read =
        |name: String| std::fs::read(run.join(&name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let log = std::fs::read_to_string(run.join("log.jsonl")).unwrap();
    let losses = log
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            format!("{} {} {}", v["epoch"], v["train_loss"], v["valid_loss"])
        })
        .collect();
    (
        read(format!("model-{epoch}.bpk")),
        read(format!("optimizer-{epoch}.bpk")),
        losses,
    )
}

fn epochs_done(run: &Path) -> usize {
    RunDir::new(run).state().unwrap().map_or(0, |s| s.epoch)
}

const EPOCHS: usize = 6;
const OPTIONS: &str = "--epochs 6 --batches-per-epoch 150 --hidden 48 --seed 5";

#[test]
fn killed_mid_epoch_resumes_to_the_uninterrupted_checkpoint() {
    let tmp = scratch("kill");
    let data = bandai(&tmp);
    let (whole, killed) = (tmp.join("whole"), tmp.join("killed"));
    run_ok(train("dae", &data, &whole, OPTIONS));
    assert_eq!(epochs_done(&whole), EPOCHS);

    // Start the same run, and SIGKILL it as soon as its first checkpoint is complete, which is
    // while it trains the next epoch.
    let mut child = train("dae", &data, &killed, OPTIONS)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let mut at_kill = 0;
    while at_kill == 0 {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no checkpoint after 2 minutes"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it was killed"
        );
        std::thread::sleep(Duration::from_millis(5));
        // run.json names an epoch only once its files are complete (written atomically).
        at_kill = epochs_done(&killed);
    }
    child.kill().unwrap(); // SIGKILL on Unix: no handler, no cleanup
    child.wait().unwrap();
    let after_kill = epochs_done(&killed);
    assert!(
        (1..EPOCHS).contains(&after_kill) && after_kill <= at_kill + 1,
        "killed after epoch {at_kill}, folder holds epoch {after_kill}"
    );
    // What the folder names is loadable: its files exist and match their checksums.
    let state = RunDir::new(&killed).state().unwrap().unwrap();
    for kind in ["model", "optimizer"] {
        RunDir::new(&killed).read(&state, kind).unwrap();
    }

    // The same command with --resume carries on after the last complete epoch and ends where the
    // uninterrupted run did, bit for bit.
    let out = run_ok(train("dae", &data, &killed, &format!("{OPTIONS} --resume")));
    assert!(
        out.contains(&format!(
            "resuming {} after epoch {after_kill}",
            killed.display()
        )),
        "{out}"
    );
    let resumed = out.lines().filter(|l| l.starts_with("epoch ")).count();
    assert_eq!(resumed, EPOCHS - after_kill, "{out}");
    assert_eq!(epochs_done(&killed), EPOCHS);
    let (a, b) = (checkpoint(&whole, EPOCHS), checkpoint(&killed, EPOCHS));
    assert_eq!(a.2, b.2, "the epochs' losses differ");
    assert!(
        a.0 == b.0,
        "resumed weights differ from the uninterrupted run's"
    );
    assert!(
        a.1 == b.1,
        "resumed optimizer state differs from the uninterrupted run's"
    );
    // No earlier epoch and no temporary file of the killed process is left behind.
    let mut names: Vec<String> = std::fs::read_dir(&killed)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "log.jsonl",
            "model-6.bpk",
            "optimizer-6.bpk",
            "range.json",
            "run.json"
        ]
    );
}

/// Same seed and config, two processes: the same bytes. A sequence model, so that burn's device
/// generator (input noise, layer dropout) and the host's window draws are both covered; another
/// seed gives other weights, so the comparison can fail.
#[test]
fn same_seed_and_config_give_bit_identical_checkpoints() {
    let tmp = scratch("determinism");
    let data = bandai(&tmp);
    let options = "--epochs 2 --batches-per-epoch 4 --hidden 16 --window 10";
    let runs: Vec<PathBuf> = ["a", "b", "other-seed"]
        .iter()
        .map(|n| tmp.join(n))
        .collect();
    for (run, seed) in runs.iter().zip(["--seed 9", "--seed 9", "--seed 10"]) {
        run_ok(train("lstm3lr", &data, run, &format!("{options} {seed}")));
    }
    let (a, b, c) = (
        checkpoint(&runs[0], 2),
        checkpoint(&runs[1], 2),
        checkpoint(&runs[2], 2),
    );
    assert!(a.0 == b.0, "same seed, different weights");
    assert!(a.1 == b.1, "same seed, different optimizer state");
    assert_eq!(a.2, b.2);
    assert!(a.0 != c.0, "another seed should give other weights");
    let json = |run: &Path| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
        v["command"] = serde_json::Value::Null;
        v
    };
    assert_eq!(
        json(&runs[0]),
        json(&runs[1]),
        "run.json differs beyond the command line"
    );
}

/// An S-RNN stopped after its first epoch and resumed ends on the uninterrupted run's bytes:
/// its sixteen LSTM states, shared weights and noise draws all come back.
#[test]
fn a_stopped_srnn_resumes_to_the_uninterrupted_checkpoint() {
    let tmp = scratch("srnn-resume");
    let data = bandai(&tmp);
    let options = "--epochs 3 --batches-per-epoch 4 --hidden 16 --window 10 --seed 3";
    let (whole, parted) = (tmp.join("whole"), tmp.join("parted"));
    run_ok(train("srnn", &data, &whole, options));
    run_ok(train(
        "srnn",
        &data,
        &parted,
        &format!("{options} --stop-after 1"),
    ));
    assert_eq!(epochs_done(&parted), 1);
    run_ok(train(
        "srnn",
        &data,
        &parted,
        &format!("{options} --resume"),
    ));
    let (a, b) = (checkpoint(&whole, 3), checkpoint(&parted, 3));
    assert_eq!(a.2, b.2, "the epochs' losses differ");
    assert!(
        a.0 == b.0 && a.1 == b.1,
        "resumed S-RNN differs from the uninterrupted run"
    );
}

/// An absurd learning rate makes the loss explode in the first epoch: training stops with an
/// error naming the batch and epoch, and writes no checkpoint. (That an earlier good epoch is kept
/// is `train::fit`'s unit test `a_nan_loss_stops_training_and_keeps_the_last_good_epoch`.)
#[test]
fn a_diverging_run_stops_with_a_named_error() {
    let tmp = scratch("diverge");
    let data = bandai(&tmp);
    let run = tmp.join("run");
    let o = train(
        "dae",
        &data,
        &run,
        "--epochs 2 --batches-per-epoch 20 --hidden 16 --lr 1e30",
    )
    .output()
    .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let expected = format!("{}: training diverged: the loss of batch ", run.display());
    assert!(err.contains(&expected), "{err}");
    assert!(err.contains(" of epoch 1 is "), "{err}");
    assert!(
        err.contains("no epoch was saved. Train into a new --out with a lower --lr than 1e30"),
        "{err}"
    );
    assert!(!run.join("run.json").exists());
}

/// A run folder that cannot be written: the error names the path; nothing panics. Tests run as
/// root, whom permissions do not stop, so the folders are below a regular file and below /proc.
#[test]
fn an_unwritable_run_folder_is_reported() {
    let tmp = scratch("unwritable");
    let data = bandai(&tmp);
    let file = tmp.join("a-file");
    std::fs::write(&file, "").unwrap();
    for out in [file.join("run"), PathBuf::from("/proc/daelstm-run")] {
        let o = train(
            "dae",
            &data,
            &out,
            "--epochs 1 --batches-per-epoch 1 --hidden 8",
        )
        .output()
        .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains(&format!("{}", out.display())), "{err}");
        assert!(!out.exists());
    }
}
