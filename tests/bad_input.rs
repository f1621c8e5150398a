//! Bad input through the `daelstm` binary, one case per way a user's file or folder can be wrong:
//! every case exits non-zero without panicking, names the file and, where there is one, the line
//! and field (or the run.json field), and writes nothing: its output path is absent afterwards and
//! no temporary file is left behind. The bad files are real fixtures cut or edited in a scratch
//! folder.

mod common;

use common::{arg, daelstm, scratch, stderr};

use std::path::{Path, PathBuf};

/// The CMU fixture: `Frames:` is line 186, the first frame line 188, 994 frames of 96 values.
const CMU: &str = "cmu/131_01.bvh";
const CMU_FRAMES_LINE: usize = 186;
const CMU_FIRST_FRAME_LINE: usize = 188;

/// The lines of `text` with line `n` (1-based) replaced by `edit` of it.
fn edit_line(text: &str, n: usize, edit: impl Fn(&str) -> String) -> String {
    text.split_inclusive('\n')
        .enumerate()
        .map(|(i, l)| if i + 1 == n { edit(l) } else { l.to_string() })
        .collect()
}

/// Replaces the `k`-th (0-based) whitespace-separated value of a frame line by `value`.
fn set_value(line: &str, k: usize, value: &str) -> String {
    let mut words: Vec<&str> = line.split_whitespace().collect();
    words[k] = value;
    format!("{}\r\n", words.join(" "))
}

/// The 1-based byte column of the `k`-th word of `line`.
fn column_of_word(line: &str, k: usize) -> usize {
    let mut column = 0;
    let mut in_word = false;
    let mut seen = 0;
    for (i, c) in line.char_indices() {
        let space = c.is_ascii_whitespace();
        if !space && !in_word {
            if seen == k {
                column = i + 1;
                break;
            }
            seen += 1;
        }
        in_word = !space;
    }
    column
}

/// Runs `args` and checks the contract: exit status 1, no panic, every needle in the error, every
/// `absent` path absent, and no temporary file left in `dir`.
fn fails(args: &[&str], needles: &[String], absent: &[&Path], dir: &Path) {
    let o = daelstm(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?} should fail: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for needle in needles {
        assert!(
            err.contains(needle.as_str()),
            "{args:?}: `{needle}` not in:\n{err}"
        );
    }
    for path in absent {
        assert!(!path.exists(), "{args:?} wrote {}", path.display());
    }
    let leftovers: Vec<String> = walk(dir)
        .into_iter()
        .filter(|p| p.to_string_lossy().contains(".tmp"))
        .map(|p| p.display().to_string())
        .collect();
    assert!(leftovers.is_empty(), "{args:?} left {leftovers:?}");
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(walk(&path));
        }
        out.push(path);
    }
    out
}

#[test]
fn bad_bvh_files_are_named_by_line_and_field() {
    let tmp = scratch("bvh");
    let clip = std::fs::read_to_string(common::fixture(CMU)).unwrap();
    let out = tmp.join("out.txt");
    let write = |name: &str, text: &str| {
        let path = tmp.join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let convert = |input: &Path, needles: &[String]| {
        fails(
            &["data", "convert", arg(input), arg(&out)],
            needles,
            &[&out],
            &tmp,
        );
    };

    // Cut two thirds of the way in: the last line is a partial frame.
    let cut = clip.len() * 2 / 3;
    let truncated = write("truncated.bvh", &clip[..cut]);
    let last_line = clip[..cut].lines().count();
    convert(
        &truncated,
        &[
            format!("{}:{last_line}: frame ", truncated.display()),
            "expected 96".into(),
            "the file looks truncated".into(),
        ],
    );

    // One value too many on frame 10.
    let line = CMU_FIRST_FRAME_LINE + 10;
    let extra = write(
        "extra-value.bvh",
        &edit_line(&clip, line, |l| format!("{} 0.5\r\n", l.trim_end())),
    );
    convert(
        &extra,
        &[format!(
            "{}:{line}: frame 10 has 97 values, expected 96 (one per channel)",
            extra.display()
        )],
    );

    // A CHANNELS count that does not match the channel names that follow it (line 9).
    let channels = write(
        "channel-count.bvh",
        &edit_line(&clip, 9, |l| l.replace("CHANNELS 3", "CHANNELS 2")),
    );
    convert(
        &channels,
        &[
            format!("{}:9:", channels.display()),
            "found `Xrotation`".into(),
        ],
    );

    // `Frames:` over more frames than follow, and over fewer.
    for (count, hint) in [(1000, "; the file looks truncated"), (990, "")] {
        let path = write(
            &format!("frames-{count}.bvh"),
            &clip.replace("Frames: 994", &format!("Frames: {count}")),
        );
        convert(
            &path,
            &[format!(
                "{}:{CMU_FRAMES_LINE}:9: `Frames: {count}` but 994 frames follow{hint}",
                path.display()
            )],
        );
    }

    // NaN and infinity in frame 3, value 7 and 8.
    let line = CMU_FIRST_FRAME_LINE + 3;
    for (value, k) in [("nan", 6), ("-inf", 7)] {
        let text = edit_line(&clip, line, |l| set_value(l, k, value));
        let column = column_of_word(text.lines().nth(line - 1).unwrap(), k);
        let path = write(&format!("{}.bvh", value.trim_start_matches('-')), &text);
        convert(
            &path,
            &[format!(
                "{}:{line}:{column}: frame 3, value {} is `{value}`, not a finite number",
                path.display(),
                k + 1
            )],
        );
    }

    // Empty, and blank.
    for (name, text) in [("empty.bvh", ""), ("blank.bvh", "\n \r\n")] {
        let path = write(name, text);
        convert(
            &path,
            &[format!(
                "{}:1: empty file: expected `HIERARCHY`",
                path.display()
            )],
        );
    }

    // A file that is not there, and a folder of no BVH files as training data.
    let missing = tmp.join("absent.bvh");
    convert(
        &missing,
        &[missing.display().to_string(), "No such file".into()],
    );
    let empty_dir = tmp.join("no-data");
    std::fs::create_dir_all(empty_dir.join("sub")).unwrap();
    std::fs::write(empty_dir.join("sub/notes.txt"), "not motion").unwrap();
    let run = tmp.join("run");
    let data = format!("bvh:{}", empty_dir.display());
    let args = [
        "train",
        "--model",
        "dae",
        "--data",
        &data,
        "--out",
        arg(&run),
    ];
    fails(
        &args,
        &[format!("{}: no .bvh files", empty_dir.display())],
        &[&run],
        &tmp,
    );
}

#[test]
fn bad_exp_map_text_is_named_by_line_and_field() {
    let Some(h36m) = common::data("h3.6m/dataset") else {
        return;
    };
    let tmp = scratch("text");
    let real = std::fs::read_to_string(h36m.join("S1/walking_1.txt")).unwrap();
    // The first 40 frames of a real clip, edited.
    let head: String = real.split_inclusive('\n').take(40).collect();
    let out = tmp.join("out.bvh");
    let convert = |name: &str, text: &str, format: &str, needles: &[String]| {
        let path = tmp.join(name);
        std::fs::write(&path, text).unwrap();
        let needles: Vec<String> = needles
            .iter()
            .map(|n| n.replace("FILE", &path.display().to_string()))
            .collect();
        fails(
            &["data", "convert", arg(&path), arg(&out), "--format", format],
            &needles,
            &[&out],
            &tmp,
        );
    };
    let set_field = |line: usize, k: usize, value: &str| {
        edit_line(&head, line, |l| {
            let mut fields: Vec<&str> = l.trim_end().split(',').collect();
            fields[k] = value;
            format!("{}\n", fields.join(","))
        })
    };

    convert(
        "nan.txt",
        &set_field(12, 40, "nan"),
        "h36m",
        &["FILE:12:41: value is NaN".into()],
    );
    convert(
        "inf.txt",
        &set_field(5, 0, "inf"),
        "h36m",
        &["FILE:5:1: value is inf".into()],
    );
    convert(
        "word.txt",
        &set_field(7, 98, "0.1.2"),
        "h36m",
        &["FILE:7:99: `0.1.2` is not a number".into()],
    );
    // Line 20 loses its last value; a whole Human3.6M file read as CMU has 99 columns, not 117.
    let short = edit_line(&head, 20, |l| {
        format!("{}\n", l.trim_end().rsplit_once(',').unwrap().0)
    });
    convert(
        "short.txt",
        &short,
        "h36m",
        &["FILE:20: 98 values, expected 99".into()],
    );
    convert(
        "as-cmu.txt",
        &head,
        "cmu",
        &["FILE:1: 99 values, expected 117".into()],
    );
    convert("empty.txt", "", "h36m", &["FILE:1: no frames".into()]);
    convert(
        "blank.txt",
        "\n\n  \n",
        "h36m",
        &["FILE:1: no frames".into()],
    );

    // A folder that is not a dataset, and a subject or action the dataset lacks.
    let empty = tmp.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let data = format!("h36m:{}", empty.display());
    let o = daelstm(&["data", "info", &data]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains(&format!(
            "{}: no `S1` here or in h3.6m/dataset, dataset: is this the unpacked dataset folder?",
            empty.display()
        )),
        "{}",
        stderr(&o)
    );
    let run = trained_run(&tmp);
    let pred = tmp.join("pred.bvh");
    for (window, file) in [
        ("S99/walking_1@0", "S99/walking_1.txt"),
        ("S5/flying_1@0", "S5/flying_1.txt"),
        ("S5/discussion_1@0", "S5/discussion_1.txt"),
    ] {
        let seed = format!("h36m:{}:{window}", h36m.display());
        fails(
            &[
                "predict",
                "--model",
                arg(&run),
                "--seed",
                &seed,
                "--out",
                arg(&pred),
            ],
            &[format!("expected file(s) missing: {file}")],
            &[&pred],
            &tmp,
        );
    }
}

/// A tiny LSTM-3LR trained on two copies of the Bandai fixture, in `dir/run`.
fn trained_run(dir: &Path) -> PathBuf {
    let data = dir.join("bandai");
    std::fs::create_dir_all(&data).unwrap();
    let clip = common::fixture("bandai/dataset-1_walk_normal_002.bvh");
    for name in ["a.bvh", "b.bvh"] {
        std::fs::copy(&clip, data.join(name)).unwrap();
    }
    let run = dir.join("run");
    let data = format!("bvh:{}", data.display());
    let o = daelstm(&[
        "train",
        "--model",
        "lstm3lr",
        "--data",
        &data,
        "--out",
        arg(&run),
        "--epochs",
        "1",
        "--batches-per-epoch",
        "2",
        "--hidden",
        "8",
        "--window",
        "10",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    run
}

/// A copy of the run folder `run` as `name`, with `edit` applied to its folder.
fn copy_run(run: &Path, name: &str, edit: impl Fn(&Path)) -> PathBuf {
    let copy = run.with_file_name(name);
    std::fs::create_dir_all(&copy).unwrap();
    for entry in std::fs::read_dir(run).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, copy.join(path.file_name().unwrap())).unwrap();
    }
    edit(&copy);
    copy
}

fn edit_json(path: &Path, edit: impl Fn(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

#[test]
fn bad_models_seeds_and_outputs_are_refused_by_name() {
    let tmp = scratch("model");
    let run = trained_run(&tmp);
    let bandai = common::fixture("bandai/dataset-1_walk_normal_002.bvh");
    let seed = arg(&bandai);
    let pred = tmp.join("pred.bvh");
    let predict = |model: &Path, seed: &str, out: &Path, extra: &[&str], needles: &[String]| {
        let mut args = vec![
            "predict",
            "--model",
            arg(model),
            "--seed",
            seed,
            "--out",
            arg(out),
        ];
        args.extend(extra);
        fails(&args, needles, &[out], &tmp);
    };
    // The run itself works on this seed, so each failure below is the edit's doing.
    let o = daelstm(&[
        "predict",
        "--model",
        arg(&run),
        "--seed",
        seed,
        "--out",
        arg(&pred),
        "--seed-frames",
        "20",
        "--frames",
        "5",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_file(&pred).unwrap();

    // run.json of another format version, older and newer, and of no version.
    for (version, needle) in [
        (
            serde_json::json!(2),
            "format_version: run format 2, written by an older daelstm",
        ),
        (
            serde_json::json!(99),
            "format_version: run format 99, written by a newer daelstm",
        ),
        (
            serde_json::Value::Null,
            "format_version: missing or not a number: not a daelstm run.json",
        ),
    ] {
        let old = copy_run(&run, &format!("v{version}"), |d| {
            edit_json(&d.join("run.json"), |v| {
                v["format_version"] = version.clone()
            })
        });
        predict(
            &old,
            seed,
            &pred,
            &["--seed-frames", "20"],
            &[format!("{}: {needle}", old.join("run.json").display())],
        );
    }
    // run.json cut short: the parse error names its line and column.
    let cut = copy_run(&run, "cut-json", |d| {
        let text = std::fs::read_to_string(d.join("run.json")).unwrap();
        std::fs::write(d.join("run.json"), &text[..text.len() / 2]).unwrap();
    });
    predict(
        &cut,
        seed,
        &pred,
        &[],
        &[
            format!("{}:", cut.join("run.json").display()),
            "EOF while parsing".into(),
        ],
    );
    // A normaliser that does not fit the skeleton.
    let bad_norm = copy_run(&run, "bad-normalizer", |d| {
        edit_json(&d.join("run.json"), |v| {
            v["normalizer"]["mean"].as_array_mut().unwrap().pop();
        })
    });
    predict(
        &bad_norm,
        seed,
        &pred,
        &[],
        &["normalizer.mean: 131 values for a skeleton of 132 channels".into()],
    );

    // One byte of the weights flipped: the checksum names the file.
    let corrupt = copy_run(&run, "corrupt", |d| {
        let file = d.join("model-1.bpk");
        let mut bytes = std::fs::read(&file).unwrap();
        let k = bytes.len() - 3;
        bytes[k] ^= 0x40;
        std::fs::write(&file, bytes).unwrap();
    });
    predict(
        &corrupt,
        seed,
        &pred,
        &["--seed-frames", "20"],
        &[
            format!(
                "{}: corrupted: its SHA-256 is",
                corrupt.join("model-1.bpk").display()
            ),
            "restore the run folder".into(),
        ],
    );
    // The weights file gone.
    let gone = copy_run(&run, "no-weights", |d| {
        std::fs::remove_file(d.join("model-1.bpk")).unwrap()
    });
    predict(
        &gone,
        seed,
        &pred,
        &[],
        &[format!(
            "{}: No such file",
            gone.join("model-1.bpk").display()
        )],
    );
    // A folder that holds no run.
    predict(
        &tmp.join("bandai"),
        seed,
        &pred,
        &[],
        &["holds no run (no run.json)".into()],
    );

    // A seed of another skeleton (CMU, 31 joints) for the Bandai model (22 joints).
    predict(
        &run,
        arg(&common::fixture(CMU)),
        &pred,
        &[],
        &["was trained on another skeleton than the seed's (joint 1 is `joint_Root` against `Hips`)".into()],
    );
    // A seed shorter than asked for: the Bandai clip has 31 frames, the default seed 50.
    predict(
        &run,
        seed,
        &pred,
        &[],
        &[format!(
            "{seed}: a 50-frame seed from frame 0 needs 50 frames, the clip has 31 at 30 fps"
        )],
    );
    predict(
        &run,
        seed,
        &pred,
        &["--seed-range", "10..40"],
        &["--seed-range 10..40: the clip has frames 0..31 at 30 fps".into()],
    );

    // Unwritable outputs: a path below a regular file (as root, permissions would not stop it).
    let file = tmp.join("a-file");
    std::fs::write(&file, "").unwrap();
    let below = file.join("pred.bvh");
    predict(
        &run,
        seed,
        &below,
        &["--seed-frames", "20"],
        &[format!("creating {}", file.display()), "File exists".into()],
    );
    let out = file.join("x.txt");
    fails(
        &["data", "convert", seed, arg(&out)],
        &[format!("creating {}", file.display()), "File exists".into()],
        &[&out],
        &tmp,
    );
    let runs = file.join("runs");
    let data = format!("bvh:{}", tmp.join("bandai").display());
    fails(
        &[
            "train",
            "--model",
            "dae",
            "--data",
            &data,
            "--out",
            arg(&runs),
            "--epochs",
            "1",
            "--batches-per-epoch",
            "1",
            "--hidden",
            "8",
        ],
        &[runs.display().to_string(), "Not a directory".into()],
        &[&runs],
        &tmp,
    );
    // /proc refuses new files even to root.
    let proc_out = Path::new("/proc/daelstm-pred.bvh");
    predict(
        &run,
        seed,
        proc_out,
        &["--seed-frames", "20"],
        &["/proc/daelstm-pred.bvh".into()],
    );
}

/// The fine-tuning options are refused, before any training, for a model without fine-tuning,
/// `--fed-back` for windows it would leave without a seed frame, a speed or energy term or frame
/// weights without fed-back frames to weigh, and noise, weights or exponents below zero.
#[test]
fn finetuning_options_are_checked_before_training() {
    let tmp = scratch("bad-finetuning");
    let data = format!("bvh:{}", common::fixture("cmu").display());
    let run = tmp.join("run");
    let not_dae_lstm = "applies to --model dae-lstm, not ";
    for (model, option, value, error) in [
        ("lstm3lr", "--fed-back", "24", not_dae_lstm),
        ("erd", "--finetune-noise", "0", not_dae_lstm),
        ("dae", "--finetune-lr", "1e-5", not_dae_lstm),
        ("lstm3lr", "--finetune-speed", "1", not_dae_lstm),
        (
            "dae-lstm",
            "--finetune-speed",
            "1",
            "--finetune-speed: weighs the speed of fed-back frames: add --fed-back",
        ),
        (
            "dae-lstm",
            "--finetune-energy",
            "1",
            "--finetune-energy: weighs the motion of fed-back frames: add --fed-back",
        ),
        (
            "dae-lstm",
            "--finetune-energy=-1",
            "",
            "--finetune-energy: -1 is not a weight",
        ),
        ("erd", "--finetune-relative", "1", not_dae_lstm),
        (
            "dae-lstm",
            "--finetune-relative",
            "1",
            "--finetune-relative: weighs a rollout's frames against zero-velocity's: add --fed-back",
        ),
        (
            "lstm3lr",
            "--finetune-relative-unit",
            "feature",
            not_dae_lstm,
        ),
        (
            "dae-lstm",
            "--finetune-relative-unit",
            "feature",
            "--finetune-relative-unit: chooses what each weight of --finetune-relative covers: add --finetune-relative",
        ),
        (
            "dae-lstm",
            "--finetune-relative=-1",
            "",
            "--finetune-relative: -1 is not an exponent",
        ),
        (
            "dae-lstm",
            "--finetune-speed=-1",
            "",
            "--finetune-speed: -1 is not a weight",
        ),
        (
            "dae-lstm",
            "--fed-back",
            "74",
            "74 fed-back frames leave no seed in windows of 75 frames",
        ),
        (
            "dae-lstm",
            "--finetune-noise=-0.1",
            "",
            "--finetune-noise: -0.1 is not a standard deviation",
        ),
        (
            "lstm3lr",
            "--noise",
            "0.01,NaN",
            "NaN is not a standard deviation",
        ),
    ] {
        let mut args = vec![
            "train",
            "--model",
            model,
            "--data",
            &data,
            "--out",
            arg(&run),
            option,
        ];
        args.extend((!value.is_empty()).then_some(value));
        fails(&args, &[error.into()], &[&run], &tmp);
    }
}
