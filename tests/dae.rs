//! The D-AE learns the spatial structure of real poses: after a short training on Human3.6M it fills
//! in joints that were dropped far better than the training mean does.

mod common;

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::TensorData;
use daelstm_core::dataset::DatasetIndex;
use daelstm_core::dataset::numpy_random::RandomState;
use daelstm_core::features::{Normalizer, Scaling};
use daelstm_core::model::dae::{DaeConfig, corrupt};
use daelstm_core::model::joint_dropout::JointGroups;
use daelstm_core::{Motion, Skeleton};
use ndarray::Array2;

fn tensor(rows: &[f32], cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(
        TensorData::new(rows.to_vec(), [rows.len() / cols, cols]),
        device,
    )
}

#[test]
fn dae_reconstructs_dropped_joints_from_the_others() {
    let Some(dir) = common::data("h3.6m/dataset") else {
        return;
    };
    let index = DatasetIndex::h36m(dir).unwrap();
    let load = |subject: &str, action: &str, sub: u32| -> Motion {
        let clip = index.clip(subject, action, sub).unwrap();
        index.load(clip).unwrap().resample(25.0).unwrap()
    };
    let train: Vec<Motion> = ["walking", "eating", "smoking", "greeting"]
        .iter()
        .flat_map(|a| [load("S1", a, 1), load("S6", a, 1)])
        .collect();
    // Held out: the other take of S1's walking.
    let test = load("S1", "walking", 2);
    let views: Vec<_> = train.iter().map(|m| m.frames.view()).collect();
    let normalizer = Normalizer::fit(Scaling::MinMax, &views).unwrap();
    let features = |m: &Motion| -> Array2<f32> { normalizer.normalize(m.frames.view()).unwrap() };
    let train_x: Vec<f32> = train.iter().flat_map(|m| features(m).into_iter()).collect();
    let test_x: Vec<f32> = features(&test).into_iter().collect();
    let dim = normalizer.feature_dim();
    let groups = JointGroups::new(&Skeleton::h36m(), &normalizer);

    let device = Device::flex().autodiff();
    device.seed(7);
    let mut model = DaeConfig::new(dim).with_hidden(256).init(&device);
    let mut optim = AdamConfig::new().init();
    let mut rng = RandomState::new(7);
    let (batch, rows) = (64, train_x.len() / dim);
    for _ in 0..2000 {
        let picks: Vec<usize> = (0..batch)
            .map(|_| rng.randint(0, rows as i64) as usize)
            .collect();
        let clean: Vec<f32> = picks
            .iter()
            .flat_map(|&r| train_x[r * dim..(r + 1) * dim].to_vec())
            .collect();
        let mask = groups.mask(batch, 0.2, &mut rng);
        let clean = tensor(&clean, dim, &device);
        let corrupted = corrupt(clean.clone(), tensor(&mask, dim, &device), 0.01);
        let loss = model.loss(clean, corrupted);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(1e-3, model, grads);
    }

    // Held-out take: drop one joint group at a time and compare what the D-AE puts there with
    // the training mean of those features (the best guess that ignores the other joints).
    let model = model.valid();
    let eval = Device::flex();
    let mean: Vec<f32> = (0..dim)
        .map(|k| train_x.iter().skip(k).step_by(dim).sum::<f32>() / rows as f32)
        .collect();
    let (mut err_dae, mut err_mean) = (0.0f64, 0.0f64);
    let test_rows = test_x.len() / dim;
    // The root's group (global translation and facing) is left out: where the body is in the room
    // is not implied by the other joints.
    for group in groups.groups.iter().skip(1) {
        let mut corrupted = test_x.clone();
        for r in 0..test_rows {
            group.iter().for_each(|&k| corrupted[r * dim + k] = 0.0);
        }
        let out = model
            .forward(tensor(&corrupted, dim, &eval))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let (mut d, mut m) = (0.0, 0.0);
        for r in 0..test_rows {
            for &k in group {
                let truth = test_x[r * dim + k] as f64;
                d += (out[r * dim + k] as f64 - truth).powi(2);
                m += (mean[k] as f64 - truth).powi(2);
            }
        }
        err_dae += d;
        err_mean += m;
    }
    eprintln!("dropped-joint squared error: D-AE {err_dae:.1}, training mean {err_mean:.1}");
    // Measured: D-AE 958.5 against 1662.0 for the mean (0.58). A D-AE that ignored the other
    // joints could do no better than the mean.
    assert!(
        err_dae < 0.75 * err_mean,
        "D-AE {err_dae:.1} vs mean {err_mean:.1}"
    );
}
