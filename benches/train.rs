//! Training-step benchmarks: one step (forward, backward, Adam with per-parameter clipping at 10,
//! as `daelstm train` takes it) on `Device::flex().autodiff()`, random weights and inputs, 54
//! features as in Human3.6M:
//!
//! - `train lstm3lr/IMPL/HIDDEN`: an LSTM-3LR of 3 layers, batch 16 windows of 101 frames (100
//!   time steps seen), the shape of `../shared/bench/torch_reference.py train`, at hidden 256 and
//!   1000 (the issue's) and 512 (the `cpu` preset). IMPL `hand` is the hand-written training step
//!   of `model::bptt` that `daelstm train` uses on the CPU, `graph` burn's autodiff graph (slow:
//!   only at 256). No dropout, like the PyTorch reference; `hand-dropout` adds the training's
//!   0.5 between layers.
//! - `train erd/IMPL/cpu`: the ERD at the `cpu` preset (encoder 500, LSTM 2 x 512, decoder 500,
//!   100), batch 16 windows of 75 frames; `hand` back-propagates its stack by hand
//!   (`bptt::train_step_above`), `graph` is burn's graph throughout.
//! - `train dae/PRESET`: a D-AE step on 64 poses (3 x 1024 or 3 x 3000), burn's graph.
//! - `train dae-lstm finetune/IMPL/PRESET`: the DAE-LSTM fine-tuning step (eq. 2 through the D-AE
//!   plus eq. 1), batch 16 windows of 75 frames, at the `cpu` and `paper` sizes; at `cpu` also
//!   with the last 24 inputs fed back (`train --fed-back 24`), by hand (`hand-fed-back-24`,
//!   `bptt::train_step_fed_back`) and by burn's graph (`graph-fed-back-24`).
//!
//! - `train srnn/graph/PRESET`: the S-RNN (edge LSTMs 256 and node LSTMs 128, or the paper's 512
//!   and 256), batch 16 windows of 75 frames, Human3.6M's five nodes of 8, 8, 18, 10 and 10
//!   features; burn's graph, as `daelstm train` takes it. `scripts/srnn_torch.py` is the same
//!   graph in PyTorch.
//!
//! Throughput is in training steps. `scripts/bench-train-vs-torch` runs this beside PyTorch.

use std::hint::black_box;
use std::time::Duration;

use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::Distribution;
use criterion::measurement::WallTime;
use criterion::{
    BenchmarkGroup, BenchmarkId, Criterion, SamplingMode, Throughput, criterion_group,
    criterion_main,
};
use daelstm_core::model::LayerDropout;
use daelstm_core::model::dae::{DaeConfig, corrupt};
use daelstm_core::model::dae_lstm::DaeLstmConfig;
use daelstm_core::model::erd::ErdConfig;
use daelstm_core::model::lstm::Lstm3Config;
use daelstm_core::model::next_pose::{NextPose, next_pose_loss};
use daelstm_core::model::srnn::SrnnConfig;
use daelstm_core::train::bptt::next_pose_step;
use daelstm_core::train::finetune::Objective;

const FEATURES: usize = 54;
const BATCH: usize = 16;

/// A group of steps that take up to seconds each: ten samples of one step, eight seconds.
fn slow_group<'a>(c: &'a mut Criterion, name: &str) -> BenchmarkGroup<'a, WallTime> {
    let mut group = c.benchmark_group(name);
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8))
        .throughput(Throughput::Elements(1));
    group
}

/// Times `step` (which returns the loss and gradients of the model it is given) followed by
/// Adam, carrying the model from one iteration to the next.
fn bench_steps<M: Module>(
    b: &mut criterion::Bencher,
    model: M,
    step: impl Fn(&M) -> (Tensor<1>, GradientsParams),
) {
    let mut optim = AdamConfig::new()
        .with_grad_clipping(Some(GradientClippingConfig::Norm(10.0)))
        .init();
    let mut slot = Some(model);
    b.iter(|| {
        let model = slot.take().expect("the model");
        let (loss, grads) = step(&model);
        let model = optim.step(1e-4, model, grads);
        black_box(loss.into_scalar::<f32>());
        slot = Some(model);
    });
}

fn lstm(c: &mut Criterion) {
    let device = Device::flex().autodiff();
    let mut group = slow_group(c, "train lstm3lr");
    for hidden in [256, 512, 1000] {
        device.seed(3);
        let model = Lstm3Config::new(FEATURES).with_hidden(hidden).init(&device);
        let windows = Tensor::<3>::random([BATCH, 101, FEATURES], Distribution::Default, &device);
        let mut impls = vec!["hand", "hand-dropout"];
        if hidden == 256 {
            impls.push("graph");
        }
        for name in impls {
            let mut model = model.clone();
            if name == "hand-dropout" {
                model.set_layer_dropout(0.5);
            }
            group.bench_with_input(BenchmarkId::new(name, hidden), &hidden, |b, _| {
                bench_steps(b, model.clone(), |m| {
                    if name == "graph" {
                        let loss = next_pose_loss(windows.clone(), |x| m.forward(x, None).0);
                        let grads = GradientsParams::from_grads(loss.backward(), m);
                        (loss, grads)
                    } else {
                        next_pose_step(m, windows.clone(), 0.0)
                    }
                })
            });
        }
    }
    group.finish();
}

fn erd(c: &mut Criterion) {
    let device = Device::flex().autodiff();
    let mut group = slow_group(c, "train erd");
    device.seed(7);
    let model = ErdConfig::new(FEATURES).with_lstm_hidden(512).init(&device);
    let windows = Tensor::<3>::random([BATCH, 75, FEATURES], Distribution::Default, &device);
    for name in ["hand", "graph"] {
        group.bench_with_input(BenchmarkId::new(name, "cpu"), &name, |b, _| {
            bench_steps(b, model.clone(), |m| {
                if name == "graph" {
                    let loss = m.next_pose_loss(windows.clone());
                    let grads = GradientsParams::from_grads(loss.backward(), m);
                    (loss, grads)
                } else {
                    next_pose_step(m, windows.clone(), 0.0)
                }
            })
        });
    }
    group.finish();
}

fn dae(c: &mut Criterion) {
    let device = Device::flex().autodiff();
    let mut group = c.benchmark_group("train dae");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4))
        .throughput(Throughput::Elements(1));
    for (preset, hidden) in [("cpu", 1024), ("paper", 3000)] {
        device.seed(5);
        let model = DaeConfig::new(FEATURES).with_hidden(hidden).init(&device);
        let poses = Tensor::<2>::random([64, FEATURES], Distribution::Default, &device);
        let mask = Tensor::<2>::random([64, FEATURES], Distribution::Bernoulli(0.9), &device);
        group.bench_function(preset, |b| {
            bench_steps(b, model.clone(), |m| {
                let loss = m.loss(poses.clone(), corrupt(poses.clone(), mask.clone(), 0.05));
                let grads = GradientsParams::from_grads(loss.backward(), m);
                (loss, grads)
            })
        });
    }
    group.finish();
}

fn dae_lstm(c: &mut Criterion) {
    let device = Device::flex().autodiff();
    let mut group = slow_group(c, "train dae-lstm finetune");
    for (preset, lstm, dae) in [("cpu", 512, 1024), ("paper", 1000, 3000)] {
        device.seed(9);
        let model = DaeLstmConfig::new(
            Lstm3Config::new(FEATURES).with_hidden(lstm),
            DaeConfig::new(FEATURES).with_hidden(dae),
        )
        .init(&device);
        let windows = Tensor::<3>::random([BATCH, 75, FEATURES], Distribution::Default, &device);
        let mask = Tensor::<2>::random(
            [BATCH * 75, FEATURES],
            Distribution::Bernoulli(0.9),
            &device,
        );
        group.bench_with_input(BenchmarkId::new("hand", preset), &preset, |b, _| {
            bench_steps(b, model.clone(), |m| {
                let paper = Objective {
                    input_noise: 0.03,
                    ..Objective::default()
                };
                m.loss_and_grads(windows.clone(), paper.clone(), mask.clone())
            })
        });
        if preset == "cpu" {
            // `train --fed-back 24`: the last 24 of the 74 inputs are the model's own predictions.
            for name in ["hand-fed-back-24", "graph-fed-back-24"] {
                group.bench_with_input(BenchmarkId::new(name, preset), &preset, |b, _| {
                    let rollout = Objective {
                        fed_back: 24,
                        ..Objective::default()
                    };
                    bench_steps(b, model.clone(), |m| {
                        if name == "graph-fed-back-24" {
                            let loss = m.loss(windows.clone(), rollout.clone(), mask.clone());
                            let grads = GradientsParams::from_grads(loss.backward(), m);
                            (loss, grads)
                        } else {
                            m.loss_and_grads(windows.clone(), rollout.clone(), mask.clone())
                        }
                    })
                });
            }
        }
    }
    group.finish();
}

/// Human3.6M's S-RNN nodes as `daelstm train` finds them: right and left leg, torso, left and
/// right arm.
const SRNN_NODES: [usize; 5] = [8, 8, 18, 10, 10];

fn srnn(c: &mut Criterion) {
    let device = Device::flex().autodiff();
    let mut group = slow_group(c, "train srnn");
    let mut next = 0;
    let nodes: Vec<Vec<usize>> = SRNN_NODES
        .iter()
        .map(|&n| {
            next += n;
            (next - n..next).collect()
        })
        .collect();
    for (preset, node) in [("cpu", 128), ("paper", 256)] {
        device.seed(11);
        let model = SrnnConfig::new(FEATURES, nodes.clone())
            .with_node_hidden(node)
            .with_encoder(node)
            .with_edge_hidden(2 * node)
            .init(&device);
        let windows = Tensor::<3>::random([BATCH, 75, FEATURES], Distribution::Default, &device);
        group.bench_with_input(BenchmarkId::new("graph", preset), &preset, |b, _| {
            bench_steps(b, model.clone(), |m| {
                let loss = next_pose_loss(windows.clone(), |x| m.forward(x, None).0);
                let grads = GradientsParams::from_grads(loss.backward(), m);
                (loss, grads)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, lstm, erd, dae, dae_lstm, srnn);
criterion_main!(benches);
