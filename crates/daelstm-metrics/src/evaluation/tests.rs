//! Scoring the CMU 131 walk: the truth, a frozen pose, a falling root and a short prediction.

use super::*;
use crate::baseline::zero_velocity;

/// Four windows of 50 seed + 100 frames of the CMU 131 walk, at 30 fps.
fn walk() -> (Arc<Skeleton>, WindowGroup) {
    let m = crate::fixture("cmu/131_01.bvh").resample(30.0).unwrap();
    let cases = (0..4)
        .map(|i| {
            let start = 20 + 20 * i;
            TestCase {
                id: format!("131_01@{start}"),
                seed: m.frames.slice(s![start..start + 50, ..]).to_owned(),
                target: m.frames.slice(s![start + 50..start + 150, ..]).to_owned(),
            }
        })
        .collect();
    let group = WindowGroup {
        label: "walk".into(),
        source: "131_01".into(),
        cases,
    };
    (m.skeleton.clone(), group)
}

/// Every metric the walk's skeleton has, with the bounds of the walk's own take.
fn evaluation(skeleton: Arc<Skeleton>) -> Evaluation<'static> {
    let train = crate::fixture("cmu/131_01.bvh").resample(30.0).unwrap();
    let range = MotionRange::fit(&skeleton, &[train.frames.view()], 30.0).unwrap();
    Evaluation {
        skeleton,
        fps: 30.0,
        metrics: &ALL_METRICS,
        horizons_ms: vec![80, 1000, 3000],
        classifier: None,
        // A test's few kilobytes, kept for the test binary's life.
        range: Some(Box::leak(Box::new(range))),
    }
}

#[test]
fn the_truth_passes_the_checks_and_a_falling_root_fails_them() {
    let (skeleton, group) = walk();
    let ev = Evaluation {
        metrics: &[Metric::Plausible],
        ..evaluation(skeleton.clone())
    };
    let truth: Vec<Array2<f64>> = group.cases.iter().map(|c| c.target.clone()).collect();
    let checks = ev
        .score("truth", &group, |_, _| Ok(truth))
        .unwrap()
        .checks
        .unwrap();
    assert_eq!(
        checks.len(),
        4,
        "100 frames at 30 fps: three seconds and a rest"
    );
    for c in &checks {
        assert_eq!(c.plausible, c.truth_plausible);
        assert_eq!(c.skating_cm_s, c.truth_skating_cm_s);
        assert!(c.plausible > 0.9 && c.upright(), "{c:?}");
        assert!(c.skating_cm_s.is_some(), "a walk touches the floor");
    }
    // The root tipped forward by 3 degrees a frame: flat on the ground within a second.
    let x = skeleton.channel_range(0).start + 5;
    let fallen: Vec<Array2<f64>> = group
        .cases
        .iter()
        .map(|c| {
            let mut f = c.target.clone();
            for (t, mut row) in f.outer_iter_mut().enumerate() {
                row[x] += (3.0 * (t + 1) as f64).min(90.0);
            }
            f
        })
        .collect();
    let checks = ev
        .score("fallen", &group, |_, _| Ok(fallen))
        .unwrap()
        .checks
        .unwrap();
    assert!(
        !checks[1].upright() && checks[1].max_tilt_deg > 80.0,
        "{:?}",
        checks[1]
    );
    let err = Evaluation { range: None, ..ev }
        .score("no range", &group, |s, n| {
            Ok(s.iter().map(|s| zero_velocity(*s, n)).collect())
        })
        .unwrap_err();
    assert!(err.to_string().contains("range"), "{err}");
}

#[test]
fn the_truth_scores_perfectly_and_a_frozen_pose_has_no_energy() {
    let (skeleton, group) = walk();
    let ev = evaluation(skeleton);
    assert!(
        !ev.has_euler(),
        "BVH Euler channels are not the protocol's angles"
    );
    let truth: Vec<Array2<f64>> = group.cases.iter().map(|c| c.target.clone()).collect();
    let perfect = ev.score("truth", &group, |_, _| Ok(truth)).unwrap();
    let position = perfect.position.unwrap();
    assert_eq!(position.unit, "cm/joint");
    let ms: Vec<u32> = position.values.iter().map(|v| v.0).collect();
    assert_eq!(ms, [80, 1000, 3000], "every horizon within the 100 frames");
    assert!(position.per_frame.iter().all(|&e| e == 0.0));
    assert_eq!(perfect.npss, Some(0.0));
    assert_eq!(
        perfect.f1.unwrap(),
        [(2.0, 1.0)],
        "only 2 s fits in 100 frames at 30 fps"
    );
    for second in perfect.energy.unwrap() {
        assert!((second.ratio.unwrap() - 1.0).abs() < 1e-12);
    }
    let euler = perfect.euler.unwrap();
    assert_eq!(euler.unit, "rad, BVH channels");
    assert!(euler.per_frame.iter().all(|&e| e == 0.0));
    // By joint on the BVH channels: every joint exact, so none is listed as moving.
    assert!(perfect.joints.as_ref().is_some_and(|j| j.is_empty()));
    assert!(perfect.classifier.is_none());

    let frozen = ev
        .score("zero-velocity", &group, |seeds, n| {
            Ok(seeds.iter().map(|s| zero_velocity(*s, n)).collect())
        })
        .unwrap();
    let error = frozen.position.unwrap().per_frame;
    assert!(
        error[0] > 0.0 && error[99] > error[0],
        "a walk moves away from its last pose"
    );
    assert!(frozen.npss.unwrap() > 0.1, "{:?}", frozen.npss);
    for second in frozen.energy.unwrap() {
        assert_eq!(second.pred_speed, 0.0);
        assert_eq!(second.ratio, Some(0.0));
    }
}

#[test]
fn a_prediction_of_the_wrong_length_is_refused() {
    let (skeleton, group) = walk();
    let err = evaluation(skeleton)
        .score("short", &group, |seeds, n| {
            Ok(seeds.iter().map(|s| zero_velocity(*s, n - 1)).collect())
        })
        .unwrap_err();
    assert!(err.to_string().contains("short"), "{err}");
}

#[test]
fn metrics_parse_by_name() {
    for m in ALL_METRICS {
        assert_eq!(m.to_string().parse::<Metric>().unwrap(), m);
    }
    let err = "mpjep".parse::<Metric>().unwrap_err().to_string();
    assert!(err.contains("mpjep") && err.contains("npss"), "{err}");
}
