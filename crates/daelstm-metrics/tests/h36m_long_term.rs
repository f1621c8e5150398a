//! The long-horizon metrics on real Human3.6M windows (S5, the protocol's 8 windows per action,
//! 100 frames at 25 fps after a 50-frame seed), for the zero-velocity baseline. Needs the shared
//! archives unpacked (`scripts/fetch-data.sh`); skips without them unless `DAELSTM_REQUIRE_DATA`
//! is set, as CI does.

use std::path::PathBuf;

use daelstm_core::Skeleton;
use daelstm_core::dataset::{
    DatasetIndex, SEED_FRAMES, TARGET_FRAMES, WindowCount, martinez_window_starts,
};
use daelstm_metrics::baseline::zero_velocity;
use daelstm_metrics::dependency::{MainJoints, dependency_f1, horizon_frames};
use daelstm_metrics::energy::energy;
use daelstm_metrics::mpjpe::{at_report_frames, mpjpe};
use daelstm_metrics::npss::{Spectrum, euler_features, npss_batch};
use ndarray::{Array2, s};

fn h36m() -> Option<DatasetIndex> {
    let base = std::env::var_os("DAELSTM_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data"),
        PathBuf::from,
    );
    let path = base.join("h3.6m/dataset");
    if path.exists() {
        return Some(DatasetIndex::h36m(path).unwrap());
    }
    let msg = format!("{} not found: run scripts/fetch-data.sh", path.display());
    assert!(std::env::var_os("DAELSTM_REQUIRE_DATA").is_none(), "{msg}");
    eprintln!("SKIPPED: {msg}");
    None
}

/// The protocol's windows of `action` on S5 as (seed, target) full frames at 25 fps.
fn windows(index: &DatasetIndex, action: &str) -> Vec<(Array2<f64>, Array2<f64>)> {
    let load = |sub| {
        let clip = index.clip("S5", action, sub).unwrap();
        index.load(clip).unwrap().resample(25.0).unwrap().frames
    };
    let (one, two) = (load(1), load(2));
    martinez_window_starts(one.nrows(), two.nrows(), WindowCount::Eight)
        .unwrap()
        .into_iter()
        .map(|(sub, start)| {
            let f = if sub == 1 { &one } else { &two };
            let seed_end = start + SEED_FRAMES;
            (
                f.slice(s![start..seed_end, ..]).to_owned(),
                f.slice(s![seed_end..seed_end + TARGET_FRAMES, ..])
                    .to_owned(),
            )
        })
        .collect()
}

#[test]
fn zero_velocity_on_h36m_long_term_metrics() {
    let Some(index) = h36m() else { return };
    let skeleton = Skeleton::h36m();
    let joints = MainJoints::for_skeleton(&skeleton).unwrap();
    let horizons = horizon_frames(&[2.0, 4.0], 25.0);
    for action in ["walking", "eating", "smoking"] {
        let windows = windows(&index, action);
        let mut curve = vec![0.0; TARGET_FRAMES];
        let mut features = Vec::new();
        for (seed, target) in &windows {
            let pred = zero_velocity(seed.view(), TARGET_FRAMES);
            let e = mpjpe(&skeleton, target.view(), pred.view()).unwrap();
            curve.iter_mut().zip(&e).for_each(|(c, e)| *c += e / 8.0);
            // A frozen pose has no energy and no dependencies; the truth has both in full.
            let bins = energy(&skeleton, target.view(), pred.view(), 25.0).unwrap();
            assert!(bins.iter().all(|b| b.ratio == Some(0.0)), "{bins:?}");
            let truth = energy(&skeleton, target.view(), target.view(), 25.0).unwrap();
            assert!(truth.iter().all(|b| b.ratio == Some(1.0)));
            let f1 = dependency_f1(&skeleton, &joints, target.view(), pred.view(), &horizons);
            assert!(f1.unwrap().iter().all(|s| s.f1 == 0.0));
            let same = dependency_f1(&skeleton, &joints, target.view(), target.view(), &horizons);
            assert!(same.unwrap().iter().all(|s| s.f1 == 1.0));
            features.push(euler_features(&skeleton, target.view(), pred.view()).unwrap());
        }
        let pairs: Vec<_> = features.iter().map(|(g, p)| (g.view(), p.view())).collect();
        let npss = npss_batch(&pairs, Spectrum::Power).unwrap();
        let npss_ref = npss_batch(&pairs, Spectrum::ReferenceRealPart).unwrap();
        let at = at_report_frames(&curve).unwrap();
        println!(
            "S5 {action}, zero-velocity, 8 windows: MPJPE mm at 80/160/320/400/560/1000 ms {:.1?}, \
             at 4 s {:.1}; NPSS over 4 s {npss:.4} (reference real part {npss_ref:.4})",
            at.iter().map(|(_, e)| *e).collect::<Vec<_>>(),
            curve[TARGET_FRAMES - 1]
        );
        assert!(at.iter().all(|&(_, e)| e > 0.0) && at[0].1 < at[5].1);
        assert!(npss > 0.0 && npss_ref > 0.0);
    }
}
