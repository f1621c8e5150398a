//! `daelstm data info` and `daelstm data convert`: what the tool reads, and how it says what it
//! cannot read.

use std::process::Output;

use daelstm_core::fk::positions;
use daelstm_core::io::bvh::load_bvh;
use daelstm_core::io::expmap_text::load_h36m;

use crate::common::{self, arg, daelstm, scratch, stderr, stdout};
use crate::helpers::{TINY_DAE_LSTM, check_bvh, predict, refused, train};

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

/// A BVH file cut off two thirds of the way through is refused as truncated, by its name.
#[test]
fn a_truncated_bvh_file_is_refused_naming_the_file() {
    let tmp = scratch("bad-truncated");
    let clip = std::fs::read_to_string(common::fixture("cmu/131_01.bvh")).unwrap();
    let truncated = tmp.join("truncated.bvh");
    std::fs::write(&truncated, &clip[..clip.len() * 2 / 3]).unwrap();
    refused(
        &["data", "info", arg(&truncated)],
        &[format!("{}:", truncated.display()), "truncated".into()],
    );
}

/// A NaN in exp-map text is refused by the file, line and field that hold it.
#[test]
fn a_nan_in_exp_map_text_is_refused_naming_its_line_and_field() {
    let tmp = scratch("bad-nan");
    let nan = tmp.join("nan.txt");
    let mut fields = vec!["0.0"; 99];
    fields[17] = "nan";
    std::fs::write(
        &nan,
        format!("{}\n{}\n", vec!["0.0"; 99].join(","), fields.join(",")),
    )
    .unwrap();
    refused(
        &["data", "info", arg(&nan)],
        &[format!("{}:2:18", nan.display()), "NaN".into()],
    );
}

/// An exp-map line one value short is refused by its file and line, with the count it has.
#[test]
fn a_short_exp_map_line_is_refused_naming_its_line_and_count() {
    let tmp = scratch("bad-short");
    let short = tmp.join("short.txt");
    std::fs::write(&short, vec!["0.0"; 98].join(",")).unwrap();
    refused(
        &["data", "info", arg(&short)],
        &[
            format!("{}:1", short.display()),
            "98 values, expected 99".into(),
        ],
    );
}

/// A file that is not there is refused by its name.
#[test]
fn a_missing_file_is_refused_naming_it() {
    let tmp = scratch("bad-absent");
    let missing = tmp.join("absent.bvh");
    refused(
        &["data", "info", arg(&missing)],
        &[missing.display().to_string(), "No such file".into()],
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
        ok(train("dae-lstm", &data, &run, TINY_DAE_LSTM), "train");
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
    let o = train("dae-lstm", &data, &run, TINY_DAE_LSTM);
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
