//! End-to-end checks on real motion capture: the Human3.6M protocol, forward kinematics and the
//! dataset index, on the shared archives (see tests/common).

mod common;

use daelstm_core::dataset::{DatasetIndex, WindowCount, martinez_window_starts};
use daelstm_core::fk::{bone_lengths, positions};
use daelstm_core::io::bvh::load_bvh;
use daelstm_core::io::expmap_text::{load_cmu_expmap, load_h36m};
use daelstm_core::{Error, Skeleton};
use daelstm_metrics::baseline::zero_velocity;
use daelstm_metrics::h36m::Protocol;
use ndarray::s;

fn h36m() -> Option<DatasetIndex> {
    common::data("h3.6m/dataset").map(|d| DatasetIndex::h36m(d).unwrap())
}

#[test]
fn test_windows_are_the_published_ones() {
    let Some(index) = h36m() else { return };
    let expected = [
        ("walking", [1087, 955, 1145, 332, 660, 304, 201, 54]),
        ("eating", [1426, 374, 1087, 156, 1329, 955, 1145, 332]),
        ("smoking", [1426, 1398, 1087, 1180, 1329, 955, 1145, 332]),
    ];
    for (action, starts) in expected {
        let len = |sub| {
            let clip = index.clip("S5", action, sub).unwrap();
            index
                .load(clip)
                .unwrap()
                .resample(25.0)
                .unwrap()
                .num_frames()
        };
        let windows = martinez_window_starts(len(1), len(2), WindowCount::Eight).unwrap();
        let got: Vec<usize> = windows.iter().map(|w| w.1).collect();
        assert_eq!(got, starts, "{action}");
    }
}

#[test]
fn zero_velocity_reproduces_the_published_euler_errors() {
    let Some(index) = h36m() else { return };
    let protocol = Protocol::new(index, WindowCount::Eight).unwrap();
    // Martinez et al. 2017, Table 1, zero-velocity at 80, 160, 320, 400, 560, 1000 ms.
    let published = [
        ("walking", [0.39, 0.68, 0.99, 1.15, 1.35, 1.32]),
        ("eating", [0.27, 0.48, 0.73, 0.86, 1.04, 1.38]),
        ("smoking", [0.26, 0.48, 0.97, 0.95, 1.02, 1.69]),
    ];
    for (action, numbers) in published {
        let score = protocol
            .score(action, |seed, n| Ok(zero_velocity(seed, n)))
            .unwrap();
        assert_eq!(score.subject, "S5");
        let ours: Vec<f64> = score
            .at_report_frames()
            .iter()
            .map(|(_, e)| (e * 100.0).round() / 100.0)
            .collect();
        assert_eq!(ours, numbers, "{action}: {:?}", score.at_report_frames());
    }
    // S5 discussion is absent from the shared data: the protocol falls back to S11 and says so.
    assert_eq!(protocol.test_subject("discussion"), "S11");
    // The protocol's statistics keep the 54 moving dimensions of the 99 (Martinez et al.).
    assert_eq!(protocol.normalizer.feature_dim(), 54);
}

#[test]
fn index_names_the_missing_files() {
    let Some(index) = h36m() else { return };
    assert_eq!(index.clips.len(), 189);
    assert_eq!(index.missing.len(), 21);
    assert!(index.missing.contains(&"S5/discussion_1.txt".to_string()));
    match index.clip("S5", "discussion", 2) {
        Err(Error::Missing { missing, .. }) => assert_eq!(missing, ["S5/discussion_2.txt"]),
        other => panic!("expected a Missing error, got {other:?}"),
    }
    let Some(cmu) = common::data("cmu_mocap") else {
        return;
    };
    let cmu = DatasetIndex::cmu(cmu).unwrap();
    assert!(cmu.clips.len() >= 90, "{} CMU clips", cmu.clips.len());
    for clip in &cmu.clips {
        let m = load_cmu_expmap(&clip.path).unwrap();
        assert_eq!(m.frames.ncols(), 117, "{}", clip.path.display());
    }
}

#[test]
fn h36m_bone_lengths_are_preserved_frame_to_frame() {
    let Some(index) = h36m() else { return };
    let skeleton = Skeleton::h36m();
    let rest: Vec<f64> = skeleton
        .joints()
        .iter()
        .map(|j| j.offset.length())
        .collect();
    for (subject, action) in [("S1", "walking"), ("S5", "eating"), ("S9", "sitting")] {
        let m = load_h36m(&index.clip(subject, action, 1).unwrap().path).unwrap();
        let p = positions(&m);
        for t in (0..m.num_frames()).step_by(7) {
            let lengths = bone_lengths(&skeleton, p.slice(s![t, .., ..]));
            for (j, (l, r)) in lengths.iter().zip(&rest).enumerate().skip(1) {
                assert!(
                    (l - r).abs() < 1e-6,
                    "{subject} {action} frame {t} joint {j}: {l} vs {r}"
                );
            }
        }
        // A walking body stays stretched out: head to foot at standing length (mm) in every frame.
        let head = skeleton.find("Head").unwrap();
        let foot = skeleton.find("LeftFoot").unwrap();
        if action == "walking" {
            for t in 0..m.num_frames() {
                let d = &p.slice(s![t, head, ..]) - &p.slice(s![t, foot, ..]);
                let h = d.dot(&d).sqrt();
                assert!(
                    h > 1200.0 && h < 1700.0,
                    "{subject} frame {t}: head {h:.0} mm from foot"
                );
            }
        }
    }
}

#[test]
fn cmu_131_walk_feet_stay_near_the_floor() {
    let Some(dir) = common::data("bvh11-cmu131") else {
        return;
    };
    // The metre-scaled copy, so that thresholds read in metres.
    let m = load_bvh(dir.join("scaled_131_01.bvh")).unwrap();
    let p = positions(&m);
    let s = &m.skeleton;
    let toes = [s.find("LeftToe").unwrap(), s.find("RightToe").unwrap()];
    let feet = [s.find("LeftAnkle").unwrap(), s.find("RightAnkle").unwrap()];
    let lowest: Vec<f64> = (0..m.num_frames())
        .map(|t| {
            toes.iter()
                .chain(&feet)
                .map(|&j| p[[t, j, 1]])
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let floor = lowest.iter().copied().fold(f64::INFINITY, f64::min);
    let head = s.find("Head").unwrap();
    let mut standing = 0;
    for (t, low) in lowest.iter().enumerate() {
        // Walking keeps a foot on the ground: the lower foot never rises 10 cm above the floor...
        assert!(
            low - floor < 0.10,
            "frame {t}: lowest foot {:.3} m above the floor",
            low - floor
        );
        // ...and the head is at standing height (the clip has a short crouch in the middle).
        let h = p[[t, head, 1]] - floor;
        assert!(h > 0.7 && h < 1.6, "frame {t}: head at {h:.2} m");
        standing += usize::from(h > 1.15);
    }
    assert!(
        standing * 10 > m.num_frames() * 8,
        "standing in {standing} frames"
    );
    // The figure actually walks: the root travels more than 2 m.
    let start = p.slice(s![0, 0, ..]).to_owned();
    let end = p.slice(s![m.num_frames() - 1, 0, ..]).to_owned();
    let travelled = (&end - &start).mapv(|v| v * v).sum().sqrt();
    assert!(travelled > 2.0, "root travelled {travelled:.2} m");
}

#[test]
fn shipped_fixtures_load() {
    let cmu = load_bvh(common::fixture("cmu/131_01.bvh")).unwrap();
    assert_eq!(
        (cmu.skeleton.len(), cmu.fps, cmu.num_frames()),
        (31, 120.0, 994)
    );
    let bandai = load_bvh(common::fixture("bandai/dataset-1_walk_normal_002.bvh")).unwrap();
    assert_eq!((bandai.skeleton.len(), bandai.fps), (22, 30.0));
    assert!(
        bandai
            .skeleton
            .joints()
            .iter()
            .all(|j| j.channels.len() == 6)
    );
}

#[test]
fn bandai_fk_is_plausible_on_every_clip() {
    let Some(dir) = common::data("dataset-1/data") else {
        return;
    };
    let index = DatasetIndex::bvh(dir).unwrap();
    assert_eq!(index.clips.len(), 174);
    let (mut above, mut frames) = (0, 0);
    for clip in &index.clips {
        let m = index.load(clip).unwrap();
        let p = positions(&m);
        let s = &m.skeleton;
        let (hips, head) = (s.find("Hips").unwrap(), s.find("Head").unwrap());
        let first = bone_lengths(s, p.slice(s![0, .., ..]));
        let mut head_above_hips = 0;
        for t in 0..m.num_frames() {
            // Below the hips the position channels repeat the offsets: rigid bones.
            let lengths = bone_lengths(s, p.slice(s![t, .., ..]));
            for j in (hips + 1)..s.len() {
                assert!(
                    (lengths[j] - first[j]).abs() < 1e-3,
                    "{}: bone {j} stretches",
                    clip.action
                );
            }
            head_above_hips += usize::from(p[[t, head, 1]] > p[[t, hips, 1]] + 30.0);
        }
        // y is up and units are cm: every clip starts standing, head well above the hips.
        assert!(
            p[[0, head, 1]] > p[[0, hips, 1]] + 30.0,
            "{} starts upside down",
            clip.action
        );
        above += head_above_hips;
        frames += m.num_frames();
    }
    // ...and stays so in nearly all frames (bows and crouches are the exceptions).
    assert!(
        above * 10 >= frames * 9,
        "head above hips in {above} of {frames} frames"
    );
}
