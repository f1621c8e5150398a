//! `daelstm train --resume`: an interrupted training ends where an uninterrupted one does.

use std::path::Path;

use crate::common::{self, scratch, stderr, stdout};
use crate::helpers::train;

/// The D-AE of a run folder applied to a fixed input.
fn dae_output(run: &Path, epoch: usize) -> Vec<f32> {
    use burn::prelude::*;
    use burn::store::ModuleRecord;
    use burn::tensor::Bytes;
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    let config: daelstm_core::model::dae::DaeConfig =
        serde_json::from_value(state["model_config"].clone()).unwrap();
    let device = Device::flex();
    let bytes = std::fs::read(run.join(format!("model-{epoch}.bpk"))).unwrap();
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes)).unwrap();
    let model = config.init(&device).load_record(record);
    let input = Tensor::<2>::ones([2, config.features], &device).mul_scalar(0.5);
    model
        .forward(input)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()
}

/// Training stopped half-way and started again with the same command ends bit-identical to an
/// uninterrupted run: seeds are per epoch, and Adam's moments are checkpointed with the weights.
#[test]
fn interrupted_dae_training_resumes_bit_identically() {
    let Some(dir) = common::data("dataset-1/data") else {
        return;
    };
    let tmp = scratch("resume");
    let data = format!("bvh:{}", dir.display());
    let options = "--epochs 4 --batches-per-epoch 20 --hidden 64 --seed 3";
    let run = |out: &Path, extra: &str| {
        let o = train("dae", &data, out, &format!("{options} {extra}"));
        assert!(o.status.success(), "{}", stderr(&o));
        stdout(&o)
    };
    let (whole, parts) = (tmp.join("whole"), tmp.join("parts"));
    run(&whole, "");
    let first = run(&parts, "--stop-after 2");
    assert!(
        first.contains("epoch   2:") && !first.contains("epoch   3:"),
        "{first}"
    );
    assert!(parts.join("model-2.bpk").exists() && !parts.join("model-4.bpk").exists());
    let second = run(&parts, "--resume");
    assert!(
        second.contains("resuming") && second.contains("epoch   4:"),
        "{second}"
    );
    // The weight files carry random parameter ids, so compare what the weights compute.
    let (a, b) = (dae_output(&whole, 4), dae_output(&parts, 4));
    assert!(a == b, "resumed weights differ from uninterrupted ones");
    let logs = |d: &Path| std::fs::read_to_string(d.join("log.jsonl")).unwrap();
    let losses = |log: String| -> Vec<(f64, f64)> {
        log.lines()
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                (
                    v["train_loss"].as_f64().unwrap(),
                    v["valid_loss"].as_f64().unwrap(),
                )
            })
            .collect()
    };
    assert_eq!(losses(logs(&whole)), losses(logs(&parts)));
    assert!(
        !parts.join("model-2.bpk").exists(),
        "old epochs are cleaned up"
    );
    let log = std::fs::read_to_string(parts.join("log.jsonl")).unwrap();
    assert_eq!(log.lines().count(), 4);
    // The validation loss of the last epoch is below that of the first: it learned something.
    let loss = |line: &str| -> f64 {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        v["valid_loss"].as_f64().unwrap()
    };
    let lines: Vec<&str> = log.lines().collect();
    assert!(loss(lines[3]) < loss(lines[0]), "{log}");
    // An existing run is never overwritten by accident...
    let o = train("dae", &data, &parts, "");
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("add --resume"), "{}", stderr(&o));
    // ...a different config in the same folder is refused, not mixed in, and so is another --seed,
    // which draws another BVH validation split: other data...
    let o = train("dae", &data, &parts, "--epochs 5 --seed 3 --resume");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("choose another --out")
            && stderr(&o).contains("batches_per_epoch")
            && stderr(&o).contains("differ"),
        "{}",
        stderr(&o)
    );
    let o = train(
        "dae",
        &data,
        &parts,
        "--epochs 4 --batches-per-epoch 20 --hidden 64 --resume",
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--seed"), "{}", stderr(&o));
    // ...and so is data of another skeleton.
    let cmu = common::data("bvh11-cmu131").unwrap();
    let cmu = format!("bvh:{}", cmu.display());
    let o = train("dae", &cmu, &parts, &format!("{options} --resume"));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("another skeleton"), "{}", stderr(&o));
    // More epochs with the run's own options train on from where it stopped.
    let more = options.replace("--epochs 4", "--epochs 6");
    let o = train("dae", &data, &parts, &format!("{more} --resume"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("epoch   5:") && stdout(&o).contains("epoch   6:"),
        "{}",
        stdout(&o)
    );
    assert_eq!(logs(&parts).lines().count(), 6);
}
