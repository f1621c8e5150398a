//! `daelstm export`: a half-size run that predicts as its run does.

use std::path::Path;

use daelstm_core::io::bvh::load_bvh;

use crate::common::{self, arg, daelstm, scratch, stderr};
use crate::helpers::{predict, train};

/// `export` halves the weights, the export predicts what its run does to within f16 rounding, and
/// it refuses to be resumed.
#[test]
fn export_writes_a_half_size_run_that_predicts_alike() {
    let tmp = scratch("export");
    let run = tmp.join("run");
    let data = format!("bvh:{}", arg(&common::fixture("cmu")));
    let options = "--epochs 1 --batches-per-epoch 3 --hidden 32 --window 30 --fps 30";
    let o = train("lstm3lr", &data, &run, options);
    assert!(o.status.success(), "{}", stderr(&o));
    let half = tmp.join("half");
    let o = daelstm(&["export", "--model", arg(&run), "--out", arg(&half)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let size = |dir: &Path| std::fs::metadata(dir.join("model-1.bpk")).unwrap().len() as f64;
    let ratio = size(&half) / size(&run);
    assert!((0.45..0.55).contains(&ratio), "{ratio}");
    assert!(!half.join("optimizer-1.bpk").exists());
    let seed = common::fixture("cmu/131_02.bvh");
    let frames = |model: &Path| {
        let out = tmp.join(format!(
            "{}.bvh",
            model.file_name().unwrap().to_string_lossy()
        ));
        let o = predict(&[model], arg(&seed), &out, "--frames 10");
        assert!(o.status.success(), "{}", stderr(&o));
        load_bvh(&out).unwrap().frames
    };
    let worst = (&frames(&run) - &frames(&half))
        .iter()
        .fold(0.0f64, |m, d| m.max(d.abs()));
    assert!(worst < 0.5, "f16 moves a channel by {worst}");
    let o = train("lstm3lr", &data, &half, &format!("{options} --resume"));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("is an export of"), "{}", stderr(&o));
}
