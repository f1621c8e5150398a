//! What the subcommands' tests share: `train` and `predict` run as a user runs them, the options
//! of a training that takes a second, and readers of what the binary printed and wrote.

use std::path::Path;
use std::process::Output;

use daelstm_core::io::bvh::load_bvh;

use crate::common::{arg, daelstm, stderr};

/// `daelstm train --model MODEL --data DATA --out OUT` plus `options` (whitespace-separated).
pub fn train(model: &str, data: &str, out: &Path, options: &str) -> Output {
    let mut args = vec!["train", "--model", model, "--data", data, "--out", arg(out)];
    args.extend(options.split_whitespace());
    daelstm(&args)
}

/// `daelstm predict` of 300 frames from `seed` into `out` with every model of `models`.
pub fn predict(models: &[&Path], seed: &str, out: &Path, options: &str) -> Output {
    let mut args = vec!["predict", "--seed", seed, "--out", arg(out)];
    for m in models {
        args.extend(["--model", arg(m)]);
    }
    args.extend(options.split_whitespace());
    daelstm(&args)
}

/// The options of a training that takes a second: every stage runs, nothing is learnt.
pub const TINY: &str = "--fps 30 --epochs 1 --batches-per-epoch 2 --hidden 16 --window 20";

/// [`TINY`] for a DAE-LSTM: its D-AE small too, one epoch of fine-tuning.
pub const TINY_DAE_LSTM: &str = "--fps 30 --epochs 1 --batches-per-epoch 2 --hidden 16 \
                    --window 20 --dae-hidden 16 --finetune-epochs 1";

/// The numbers of every markdown table row of `text` that starts with `prefix`, row by row.
pub fn table_rows(text: &str, prefix: &str) -> Vec<Vec<f64>> {
    text.lines()
        .filter(|l| l.starts_with(prefix))
        .map(|l| l.split('|').filter_map(|c| c.trim().parse().ok()).collect())
        .collect()
}

/// Loads a BVH file this project wrote and checks its length and skeleton against `like`'s.
pub fn check_bvh(path: &Path, frames: usize, like: &daelstm_core::Skeleton) {
    let m = load_bvh(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(m.num_frames(), frames, "{}", path.display());
    assert!(
        m.skeleton.same_layout(like),
        "{}: another skeleton",
        path.display()
    );
    assert!(m.frames.iter().all(|v| v.is_finite()));
}

/// Each bad input gives a non-zero exit and an error naming the file and, where there is one, the
/// line and field; never a panic: `daelstm args` exits 1, does not panic, and says each of
/// `needles` on stderr.
pub fn refused(args: &[&str], needles: &[String]) {
    let o = daelstm(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for needle in needles {
        assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
    }
}
