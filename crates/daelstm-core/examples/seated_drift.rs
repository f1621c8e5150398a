//! Where a seated figure's legs go: how far the knees hang below the hips along y, the up axis
//! of Human3.6M and BVH, in the data's units (mm on Human3.6M): about 440 standing, 300 or
//! less seated.
//!
//! ```text
//! cargo run --release -p daelstm-core --example seated_drift -- takes FILE...
//! cargo run --release -p daelstm-core --example seated_drift -- motion FILE...
//! cargo run --release -p daelstm-core --example seated_drift -- filter RUN TAKE ACTION FRAME
//! ```
//!
//! `takes` prints ten points of each Human3.6M take, from its start to its end. `motion`
//! prints each BVH file (what `daelstm predict` writes) every two seconds. `filter` passes 50
//! frames of TAKE from FRAME through RUN's D-AE 1 to 50 times, with ACTION's one-hot, and then
//! through its LSTM fed the truth: whether the filter alone moves a pose
//! (`docs/experiments/2026-12-24-posture-term.md`).

use burn::prelude::*;
use burn::tensor::TensorData;
use daelstm_core::io::bvh::load_bvh;
use daelstm_core::io::expmap_text::load_h36m;
use daelstm_core::model::next_pose::NextPose;
use daelstm_core::predict::{SequenceModel, Trained};
use daelstm_core::{Error, Motion, Result, Skeleton, action, fk};
use ndarray::{Array2, ArrayView2, s};

/// Frames `filter` passes through the D-AE.
const FRAMES: usize = 50;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.split_first() {
        Some((mode, files)) if mode == "takes" => {
            for file in files {
                let take = load_h36m(file)?.resample(25.0)?;
                let n = take.num_frames();
                let points: Vec<usize> = (0..10).map(|i| i * n / 10).collect();
                println!("{file} ({n} frames): {}", knees_at(&take, &points)?);
            }
            Ok(())
        }
        Some((mode, files)) if mode == "motion" => {
            for file in files {
                let motion = load_bvh(file)?;
                let every = (2.0 * motion.fps).round() as usize;
                let points: Vec<usize> = (0..motion.num_frames()).step_by(every).collect();
                println!("{file}: {}", knees_at(&motion, &points)?);
            }
            Ok(())
        }
        Some((mode, rest)) if mode == "filter" && rest.len() == 4 => {
            let start = rest[3]
                .parse()
                .map_err(|_| Error::invalid("FRAME", "is not a frame number"))?;
            filter(&rest[0], &rest[1], &rest[2], start)
        }
        _ => Err(Error::invalid(
            "seated_drift",
            "usage: takes FILE... | motion FILE... | filter RUN TAKE ACTION FRAME",
        )),
    }
}

/// The knees' mean height below the hips over `frames` (full frames of `skeleton`).
fn knees_below_hips(skeleton: &Skeleton, frames: ArrayView2<f64>) -> Result<f64> {
    let joint = |name: &str| {
        skeleton
            .find(name)
            .ok_or_else(|| Error::invalid("skeleton", format!("has no joint {name}")))
    };
    let legs = [
        (joint("LeftUpLeg")?, joint("LeftLeg")?),
        (joint("RightUpLeg")?, joint("RightLeg")?),
    ];
    let mut sum = 0.0;
    for frame in frames.outer_iter() {
        let pose = fk::pose(skeleton, frame);
        for (hip, knee) in legs {
            sum += pose[hip].0.y - pose[knee].0.y;
        }
    }
    Ok(sum / (2 * frames.nrows()) as f64)
}

/// The knees at each frame of `at`, as one line.
fn knees_at(motion: &Motion, at: &[usize]) -> Result<String> {
    let values = at
        .iter()
        .map(|&t| knees_below_hips(&motion.skeleton, motion.frames.slice(s![t..t + 1, ..])))
        .collect::<Result<Vec<_>>>()?;
    Ok(values
        .iter()
        .map(|v| format!("{v:.0}"))
        .collect::<Vec<_>>()
        .join(" "))
}

fn filter(run: &str, take: &str, action_name: &str, start: usize) -> Result<()> {
    let trained = Trained::load(run)?;
    let SequenceModel::DaeLstm(model) = &trained.model else {
        return Err(Error::invalid(run, "is not a dae-lstm run"));
    };
    let state = &trained.state;
    let motion = load_h36m(take)?.resample(state.fps)?;
    let frames = motion.slice(start..start + FRAMES)?.frames;
    let encoded = state.root.encode(&state.skeleton, frames.view());
    let encoded = match state.action_input.as_slice() {
        [] => encoded,
        classes => action::append(encoded.view(), &action::one_hot(classes, action_name)?),
    };
    let normalizer = &state.normalizer;
    let truth = normalizer.normalize(encoded.view())?;
    let dim = normalizer.feature_dim();
    // The action's features stay the seed's, as the predictor holds them.
    let held: Vec<usize> = (0..dim)
        .filter(|&k| normalizer.kept[k] >= state.skeleton.num_channels())
        .collect();
    let device = Device::flex();
    let tensor = |a: &Array2<f32>| {
        let values = a.iter().copied().collect::<Vec<_>>();
        Tensor::<2>::from_data(TensorData::new(values, [FRAMES, dim]), &device)
    };
    let array = |t: Tensor<2>| -> Result<Array2<f32>> {
        let values: Vec<f32> = t
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| Error::invalid("tensor", format!("{e:?}")))?;
        Array2::from_shape_vec((FRAMES, dim), values)
            .map_err(|e| Error::invalid("tensor", e.to_string()))
    };
    let report = |label: &str, features: &Array2<f32>| -> Result<()> {
        let full = normalizer.denormalize(features.view())?;
        let knees = knees_below_hips(&state.skeleton, full.view())?;
        println!("{label:>28}: knees {knees:.0} below the hips");
        Ok(())
    };
    report("the truth", &truth)?;
    let mut poses = truth.clone();
    for pass in 1..=50 {
        poses = array(model.dae.forward(tensor(&poses)))?;
        for &k in &held {
            poses.column_mut(k).assign(&truth.column(k));
        }
        if [1, 10, 50].contains(&pass) {
            report(&format!("D-AE passes: {pass}"), &poses)?;
        }
    }
    let seen = tensor(&truth).unsqueeze_dim::<3>(0);
    let (raw, _) = model.lstm.forward(seen.clone(), None);
    let (filtered, _) = model.forward(seen, None);
    report("the LSTM's next frame, raw", &array(raw.squeeze_dim(0))?)?;
    report("the same, filtered", &array(filtered.squeeze_dim(0))?)?;
    Ok(())
}
