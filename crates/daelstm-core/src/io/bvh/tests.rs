//! Tests of the BVH reader and writer, and of both against `bvh_anim` on real files.

use std::path::PathBuf;
use std::time::Instant;

use glam::DVec3;
use ndarray::{Array2, array};

use super::read::fps_from_frame_time;
use super::*;
use crate::skeleton::{Axis, Channel, Joint};

/// Three joints (one `End Site`, one leaf without), ZXY order, CRLF line endings.
const SAMPLE: &str = "HIERARCHY\r\nROOT Hips\r\n{\r\n\tOFFSET 1.5 -2 0.25\r\n\
    \tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\r\n\
    \tJOINT Chest\r\n\t{\r\n\t\tOFFSET 0 10.125 0\r\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\r\n\
    \t\tEnd Site\r\n\t\t{\r\n\t\t\tOFFSET 0 7.5 -1e-3\r\n\t\t}\r\n\t}\r\n\
    \tJOINT LeftHip\r\n\t{\r\n\t\tOFFSET 3 -4 0\r\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\r\n\t}\r\n\
    }\r\nMOTION\r\nFrames: 2\r\nFrame Time: 0.0333333\r\n\
    0.5 90 -3.25 10 -20 30 1 2 3 -4 5.5e-2 6\r\n\
    -0.5 91 -3 -179.5 0 -0 0.125 0 0 4 5 6\r\n";
/// 1-based line numbers in `SAMPLE`.
const FRAMES_LINE: usize = 22;
const FIRST_FRAME_LINE: usize = 24;

fn path() -> PathBuf {
    PathBuf::from("sample.bvh")
}

fn parse(text: impl AsRef<[u8]>) -> Result<Motion> {
    parse_bvh(text.as_ref(), &path())
}

fn err(text: impl AsRef<[u8]>) -> String {
    match parse(text) {
        Ok(_) => panic!("malformed input was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn sample_parses_to_exact_skeleton_and_values() {
    use Axis::*;
    let m = parse(SAMPLE).unwrap();
    let zxy = vec![
        Channel::Rotation(Z),
        Channel::Rotation(X),
        Channel::Rotation(Y),
    ];
    let root_channels = [
        Channel::Position(X),
        Channel::Position(Y),
        Channel::Position(Z),
    ]
    .into_iter()
    .chain(zxy.clone());
    let expected = vec![
        Joint {
            name: "Hips".into(),
            parent: None,
            offset: DVec3::new(1.5, -2.0, 0.25),
            channels: root_channels.collect(),
            end_site: None,
        },
        Joint {
            name: "Chest".into(),
            parent: Some(0),
            offset: DVec3::new(0.0, 10.125, 0.0),
            channels: zxy.clone(),
            end_site: Some(DVec3::new(0.0, 7.5, -0.001)),
        },
        Joint {
            name: "LeftHip".into(),
            parent: Some(0),
            offset: DVec3::new(3.0, -4.0, 0.0),
            channels: zxy,
            end_site: None,
        },
    ];
    assert_eq!(m.skeleton.joints(), expected.as_slice());
    assert_eq!(m.fps, 30.0);
    let frames = array![
        [
            0.5, 90.0, -3.25, 10.0, -20.0, 30.0, 1.0, 2.0, 3.0, -4.0, 0.055, 6.0
        ],
        [
            -0.5, 91.0, -3.0, -179.5, 0.0, -0.0, 0.125, 0.0, 0.0, 4.0, 5.0, 6.0
        ],
    ];
    assert_eq!(m.frames, frames);

    // Writing then reading gives back exactly the same motion.
    let text = to_bvh_string(&m).unwrap();
    assert!(text.contains("\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0.000000 7.500000 -0.001000\n"), "{text}");
    assert!(
        text.contains(
            "\nFrames: 2\nFrame Time: 0.03333333333333333\n0.500000 90.000000 -3.250000 "
        ),
        "{text}"
    );
    assert_eq!(parse(&text).unwrap(), m);
}

#[test]
fn writer_reorders_non_depth_first_skeletons_and_rejects_exp_maps() {
    use Axis::*;
    let joint = |name: &str, parent, channels: Vec<Channel>| Joint {
        name: name.into(),
        parent,
        offset: DVec3::X,
        channels,
        end_site: None,
    };
    let rot = |a| {
        vec![
            Channel::Rotation(a),
            Channel::Rotation(Y),
            Channel::Rotation(Z),
        ]
    };
    // Parents first but not depth-first: `b` (child of the root) comes between `a` and `a`'s child.
    let skeleton = Skeleton::new(vec![
        joint("root", None, vec![Channel::Position(X)]),
        joint("a", Some(0), rot(X)),
        joint("b", Some(0), rot(X)),
        joint("a_child", Some(1), rot(X)),
    ])
    .unwrap();
    let frames = Array2::from_shape_fn((2, 10), |(t, c)| (10 * t + c) as f64);
    let m = Motion::new(Arc::new(skeleton), 25.0, frames).unwrap();
    let back = parse(to_bvh_string(&m).unwrap()).unwrap();
    let names: Vec<&str> = back
        .skeleton
        .joints()
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(names, ["root", "a", "a_child", "b"]);
    assert_eq!(
        back.frames.row(1).to_vec(),
        [10., 11., 12., 13., 17., 18., 19., 14., 15., 16.]
    );
    assert_eq!(back.fps, 25.0);

    let err = to_bvh_string(
        &Motion::new(Arc::new(Skeleton::h36m()), 50.0, Array2::zeros((1, 99))).unwrap(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("exp-map channels"), "{err}");
}

#[test]
fn malformed_inputs_give_named_errors_with_lines() {
    let frame = |k: usize| SAMPLE.lines().nth(FIRST_FRAME_LINE - 1 + k).unwrap();
    let l0 = FIRST_FRAME_LINE;

    // Cut in the middle of the last frame.
    let cut = SAMPLE.len() - 8;
    let e = err(&SAMPLE[..cut]);
    assert!(
        e.starts_with(&format!(
            "sample.bvh:{}: frame 1 has 9 values, expected 12",
            l0 + 1
        )),
        "{e}"
    );
    assert!(e.contains("truncated"), "{e}");

    // A frame one value short.
    let short = SAMPLE.replace(" 5.5e-2 6\r\n", " 5.5e-2\r\n");
    let e = err(&short);
    assert!(matches!(parse(&short), Err(Error::Invalid { .. })), "{e}");
    assert_eq!(
        e,
        format!("sample.bvh:{l0}: frame 0 has 11 values, expected 12 (one per channel)")
    );

    // NaN and infinity, with line and column.
    let nan = SAMPLE.replace(" 10 -20 ", " 10 nan ");
    let column = frame(0).find(" -20 ").unwrap() + 2;
    assert_eq!(
        err(&nan),
        format!("sample.bvh:{l0}:{column}: frame 0, value 5 is `nan`, not a finite number")
    );
    let e = err(SAMPLE.replace("0.125 0 0 4", "0.125 0 -inf 4"));
    assert!(
        e.starts_with(&format!("sample.bvh:{}:", l0 + 1)) && e.contains("`-inf`"),
        "{e}"
    );
    let e = err(SAMPLE.replace("OFFSET 3 -4 0", "OFFSET 3 NaN 0"));
    assert!(
        e.starts_with("sample.bvh:17:") && e.contains("the y offset is `NaN`"),
        "{e}"
    );

    // `Frames: 10` over 9 frames.
    let header = SAMPLE.split("Frames: 2").next().unwrap();
    let nine = format!(
        "{header}Frames: 10\r\nFrame Time: 0.0333333\r\n{}",
        format!("{}\r\n", frame(0)).repeat(9)
    );
    assert_eq!(
        err(nine),
        format!(
            "sample.bvh:{FRAMES_LINE}:9: `Frames: 10` but 9 frames follow; the file looks truncated"
        )
    );
    let e = err(SAMPLE.replace("Frames: 2", "Frames: 1"));
    assert_eq!(
        e,
        format!("sample.bvh:{FRAMES_LINE}:9: `Frames: 1` but 2 frames follow")
    );

    // Empty and non-text input.
    assert!(matches!(parse(""), Err(Error::Parse { line: 1, .. })));
    assert_eq!(
        err(" \r\n\n"),
        "sample.bvh:1: empty file: expected `HIERARCHY`"
    );
    assert_eq!(
        err([0xff, 0xfe, 0x00, 0x12, b'\n', 0x80]),
        "sample.bvh:1:1: not UTF-8 text"
    );
    let mut latin1 = SAMPLE.as_bytes().to_vec();
    latin1.splice(33..33, [0xe9]);
    assert_eq!(err(latin1), "sample.bvh:4:9: not UTF-8 text");

    // A missing file is an I/O error naming the path.
    let missing = Path::new("/nonexistent/daelstm/missing.bvh");
    match load_bvh(missing) {
        Err(e @ Error::Io { .. }) => {
            assert!(matches!(&e, Error::Io { path, .. } if path == missing));
            assert!(
                e.to_string()
                    .starts_with("/nonexistent/daelstm/missing.bvh: "),
                "{e}"
            );
        }
        other => panic!("expected Error::Io, got {other:?}"),
    }

    // Hierarchy errors, several of which make bvh_anim panic or silently lose joints.
    let cases = [
        (
            SAMPLE.replace("HIERARCHY\r\n", ""),
            "sample.bvh:1:1: expected `HIERARCHY`, found `ROOT`",
        ),
        (
            SAMPLE.replace("ROOT Hips", "ROOT"),
            "sample.bvh:3:1: expected a joint name, found `{`",
        ),
        (
            SAMPLE.replace(
                "Xrotation Yrotation\r\n\t\tEnd",
                "Xrotatio Yrotation\r\n\t\tEnd",
            ),
            "sample.bvh:9:24: expected a channel name (Xposition ... Zrotation), found `Xrotatio`",
        ),
        (
            SAMPLE.replace(
                "CHANNELS 3 Zrotation Xrotation Yrotation\r\n\t\tEnd",
                "CHANNELS 2 Zrotation Xrotation Yrotation\r\n\t\tEnd",
            ),
            "sample.bvh:9:34: expected `OFFSET`, `CHANNELS`, `JOINT`, `End Site` or `}` in joint `Chest`, found `Yrotation`",
        ),
        (
            SAMPLE.replace("}\r\nMOTION", "}\r\n}\r\nMOTION"),
            "sample.bvh:21:1: expected `ROOT` or `MOTION`, found `}`",
        ),
        (
            SAMPLE[..SAMPLE.find("\tJOINT LeftHip").unwrap()].to_string(),
            "sample.bvh:14: unexpected end of file: joint `Hips` (line 2) is not closed",
        ),
        (
            SAMPLE.replace("\t\tOFFSET 3 -4 0\r\n", ""),
            "sample.bvh:18:2: joint `LeftHip` (line 15) has no OFFSET",
        ),
        (
            SAMPLE.replace("Frame Time: 0.0333333", "Frame Time: 0"),
            "sample.bvh:23:13: expected a positive frame time in seconds, found `0`",
        ),
        (
            SAMPLE.replace("Frames: 2", "Frames 2x"),
            "sample.bvh:22:1: expected `Frames: <count>`, found `Frames 2x`",
        ),
        (
            SAMPLE.replace(
                "Xposition Yposition Zposition Zrotation",
                "Xposition Xrotation Zposition Zrotation",
            ),
            "rotation channels must be three distinct Euler axes",
        ),
    ];
    for (text, expected) in cases {
        let e = err(&text);
        assert!(e.contains(expected), "{e}\n  expected: {expected}");
    }
}

#[test]
fn never_panics_on_cut_or_mutated_input() {
    let bytes = SAMPLE.as_bytes();
    for i in 0..=bytes.len() {
        let _ = parse(&bytes[..i]);
        for b in [b'}', b'{', b'\n', b'x', 0xff] {
            let mut mutated = bytes.to_vec();
            mutated[i.min(bytes.len() - 1)] = b;
            let _ = parse(&mutated);
        }
        let mut deleted = bytes.to_vec();
        deleted.remove(i.min(bytes.len() - 1));
        let _ = parse(&deleted);
    }
    let deep = format!(
        "HIERARCHY\nROOT r\n{}",
        "{\nOFFSET 0 0 0\nJOINT j\n".repeat(100_000) + "{\n"
    );
    assert!(err(deep).contains("is not closed"));
}

#[test]
fn frame_rate_snaps_to_the_integer_the_text_was_rounded_from() {
    assert_eq!(fps_from_frame_time(0.0083333, ".0083333"), 120.0);
    assert_eq!(fps_from_frame_time(0.008333, "0.008333"), 120.0);
    assert_eq!(fps_from_frame_time(0.0333333, "0.0333333"), 30.0);
    assert_eq!(fps_from_frame_time(0.0333, "0.0333"), 30.0);
    assert_eq!(fps_from_frame_time(8.333e-3, "8.333e-3"), 120.0);
    assert_eq!(fps_from_frame_time(0.03, "0.03"), 1.0 / 0.03);
    assert_eq!(fps_from_frame_time(0.0125, "0.0125"), 80.0);
    assert_eq!(fps_from_frame_time(2.5, "2.5"), 0.4);
}

/// The data folder: `$DAELSTM_DATA`, else `<workspace>/data`.
fn data_dir() -> PathBuf {
    std::env::var_os("DAELSTM_DATA").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data"),
        PathBuf::from,
    )
}

fn bvh_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    files.sort();
    files
}

/// The count on the `Frames:` line, read independently of the parser.
fn header_frames(text: &[u8]) -> usize {
    let text = std::str::from_utf8(text).unwrap();
    text.lines()
        .find_map(|l| l.trim().strip_prefix("Frames:"))
        .unwrap()
        .trim()
        .parse()
        .unwrap()
}

/// bvh_anim (`f32`) reads `text` as the same skeleton and frames as `m`.
fn agrees_with_bvh_anim(m: &Motion, text: &[u8]) {
    let bvh = bvh_anim::from_bytes(text).unwrap();
    let close = |a: f32, b: f64| (f64::from(a) - b).abs() <= 1e-6 * (1.0 + b.abs());
    let joints: Vec<_> = bvh.joints().collect();
    assert_eq!(joints.len(), m.skeleton.len());
    for (theirs, ours) in joints.iter().map(|j| j.data()).zip(m.skeleton.joints()) {
        assert_eq!(theirs.name().to_string(), ours.name);
        assert_eq!(theirs.parent_index(), ours.parent);
        let channels: Vec<Channel> = theirs
            .channels()
            .iter()
            .map(|c| {
                let t = c.channel_type();
                let axis = [Axis::X, Axis::Y, Axis::Z][t.axis() as usize];
                if t.is_position() {
                    Channel::Position(axis)
                } else {
                    Channel::Rotation(axis)
                }
            })
            .collect();
        assert_eq!(channels, ours.channels);
        let o = theirs.offset();
        assert!(
            close(o.x, ours.offset.x) && close(o.y, ours.offset.y) && close(o.z, ours.offset.z)
        );
        assert_eq!(theirs.end_site().is_some(), ours.end_site.is_some());
    }
    assert_eq!(bvh.num_frames(), m.num_frames());
    assert!((bvh.frame_time().as_secs_f64() - 1.0 / m.fps).abs() < 1e-6);
    for (theirs, ours) in bvh.frames().zip(m.frames.rows()) {
        assert!(
            theirs
                .as_slice()
                .iter()
                .zip(ours)
                .all(|(&a, &b)| close(a, b))
        );
    }
}

#[test]
fn real_files_load_agree_with_bvh_anim_and_round_trip() {
    let root = data_dir();
    let (bandai, cmu) = (root.join("dataset-1/data"), root.join("bvh11-cmu131"));
    if !bandai.is_dir() || !cmu.is_dir() {
        let msg = format!(
            "{} or {} not found; run scripts/fetch-data.sh",
            bandai.display(),
            cmu.display()
        );
        // scripts/test sets this whenever it unpacked the archives: then absence is a failure.
        assert!(std::env::var_os("DAELSTM_REQUIRE_DATA").is_none(), "{msg}");
        eprintln!("SKIPPED: {msg}");
        return;
    }
    let tmp = std::env::temp_dir().join(format!("daelstm-bvh-test-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let start = Instant::now();
    let mut frames = 0;
    for (dir, min_files, joints, fps) in [(&bandai, 174, 22, 30.0), (&cmu, 6, 31, 120.0)] {
        let files = bvh_files(dir);
        assert!(
            files.len() >= min_files,
            "{} has {} BVH files",
            dir.display(),
            files.len()
        );
        for file in &files {
            let text = std::fs::read(file).unwrap();
            let m = parse_bvh(&text, file).unwrap_or_else(|e| panic!("{e}"));
            let name = file.display();
            assert_eq!(m.skeleton.len(), joints, "{name}");
            assert_eq!(m.fps, fps, "{name}");
            assert_eq!(m.num_frames(), header_frames(&text), "{name}");
            frames += m.num_frames();
            let (first, rest) = m.skeleton.joints().split_first().unwrap();
            assert_eq!(first.channels.len(), 6, "{name}");
            assert!(
                rest.iter()
                    .all(|j| j.channels.len() == if dir == &bandai { 6 } else { 3 }),
                "{name}"
            );
            if dir == &bandai {
                // Below the Hips, Bandai's position channels just repeat the bone offsets.
                for j in 2..m.skeleton.len() {
                    let [x, y, z] = m.skeleton.position_columns(j).map(Option::unwrap);
                    let offset = m.skeleton.joints()[j].offset;
                    let drift = m
                        .frames
                        .rows()
                        .into_iter()
                        .map(|r| (DVec3::new(r[x], r[y], r[z]) - offset).abs().max_element());
                    assert!(drift.fold(0.0, f64::max) < 1e-4, "{name} joint {j}");
                }
            }
            agrees_with_bvh_anim(&m, &text);

            let copy = tmp.join(file.file_name().unwrap());
            save_bvh(&m, &copy).unwrap();
            assert_eq!(load_bvh(&copy).unwrap(), m, "{name}: round trip");
            agrees_with_bvh_anim(&m, &std::fs::read(&copy).unwrap());
            std::fs::remove_file(&copy).unwrap();
        }
    }
    std::fs::remove_dir(&tmp).unwrap();
    eprintln!(
        "{frames} frames loaded, checked and round-tripped in {:.2?}",
        start.elapsed()
    );
}
