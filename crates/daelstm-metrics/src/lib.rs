//! daelstm-metrics: how good a motion prediction is. The Euler-angle error of Martinez et al.'s
//! Human3.6M protocol, the baselines every model must beat, and report tables; for long horizons,
//! where a prediction may rightly differ from the truth, MPJPE, energy (does it still move?), NPSS
//! (does it move at the right frequencies?) and the paper's dependency-graph F1 (do the limbs still
//! move together?).
//!
//! Every position-based metric takes a skeleton and predicted and true `[frames, channels]` full
//! frames: `mpjpe::mpjpe(&skeleton, gt, pred)`, `energy::energy(&skeleton, gt, pred, fps)`,
//! `dependency::dependency_f1(&skeleton, &MainJoints::for_skeleton(&skeleton)?, gt, pred, &horizons)`;
//! NPSS takes `[frames, dims]` features, e.g. `euler::to_euler`'s kept dimensions.
#![warn(missing_docs)]

pub mod baseline;
pub mod body;
pub mod classifier;
pub mod dependency;
pub mod energy;
pub mod euler;
pub mod evaluation;
pub mod h36m;
pub mod locomotion;
pub mod mpjpe;
pub mod npss;
pub mod plausibility;
pub mod plot;
pub mod position;
pub mod report;
pub mod steering;
pub mod targets;
pub mod test_set;

/// A BVH file of the repository's `tests/fixtures/`, for the unit tests.
#[cfg(test)]
fn fixture(path: &str) -> daelstm_core::Motion {
    daelstm_core::io::bvh::load_bvh(format!(
        "{}/../../tests/fixtures/{path}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}
