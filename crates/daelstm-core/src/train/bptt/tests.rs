//! Tests against burn's autodiff graph, and the gradient checks other models' tests use.

use super::layer::gates;
use super::*;
use crate::model::LayerDropout;
use crate::model::lstm::{Lstm3, Lstm3Config};
use crate::model::next_pose::tests::seeded;
use crate::model::next_pose::{NextPose, split_next_pose, squared_error};
use burn::module::ParamId;

/// Every `Linear` of `layers` (then `extra`), named: `(name, weight id, bias id)`.
pub(crate) fn linears<'a>(
    layers: &'a [Lstm],
    extra: &[(&str, &'a Linear)],
) -> Vec<(String, &'a Linear)> {
    let mut all = Vec::new();
    for (l, layer) in layers.iter().enumerate() {
        for (q, gate) in gates(layer).into_iter().enumerate() {
            let name = ["input", "forget", "output", "cell"][q];
            all.push((
                format!("layer {l} {name} gate input"),
                &gate.input_transform,
            ));
            all.push((
                format!("layer {l} {name} gate hidden"),
                &gate.hidden_transform,
            ));
        }
    }
    all.extend(extra.iter().map(|(n, l)| (n.to_string(), *l)));
    all
}

/// The largest difference between two gradients relative to the largest reference entry.
fn relative<const D: usize>(a: &GradientsParams, b: &GradientsParams, id: ParamId) -> f32 {
    let (a, b) = (
        a.get::<D>(id).expect("gradient"),
        b.get::<D>(id).expect("reference gradient"),
    );
    let scale: f32 = b.clone().abs().max().into_scalar();
    let diff: f32 = (a - b).abs().max().into_scalar();
    diff / scale.max(1e-12)
}

/// Checks that `ours` holds the same gradient as `reference` for every `Linear`, within
/// `tolerance` relative to the reference's largest entry; returns the worst ratio.
pub(crate) fn assert_same_gradients(
    linears: &[(String, &Linear)],
    ours: &GradientsParams,
    reference: &GradientsParams,
    tolerance: f32,
) -> f32 {
    let mut worst = 0.0f32;
    for (name, linear) in linears {
        let w = relative::<2>(ours, reference, linear.weight.id);
        assert!(w < tolerance, "{name} weight: relative difference {w:e}");
        worst = worst.max(w);
        if let Some(bias) = &linear.bias {
            let b = relative::<1>(ours, reference, bias.id);
            assert!(b < tolerance, "{name} bias: relative difference {b:e}");
            worst = worst.max(b);
        }
    }
    assert_eq!(
        ours.len(),
        reference.len(),
        "the same parameters have gradients"
    );
    worst
}

/// burn's autodiff graph for `model`'s eq. 2 with the given dropout masks on every layer.
fn graph_loss(
    model: &Lstm3,
    seen: Tensor<3>,
    target: Tensor<3>,
    masks: &Option<Vec<Tensor<3>>>,
) -> Tensor<1> {
    let mut x = seen;
    for (l, layer) in model.layers().stack.iter().enumerate() {
        x = layer.forward(x, None).0;
        if let Some(m) = masks {
            x = x * m[l].clone().autodiff();
        }
    }
    squared_error(model.output().forward(x), target)
}

#[test]
fn gradients_equal_burns_autodiff_graph() {
    let device = Device::flex().autodiff();
    let _rng = seeded(&device, 21);
    for (hidden, layers, rate, inputs) in [(12, 3, 0.5, 5), (7, 2, 0.0, 9), (33, 1, 0.25, 4)] {
        let mut model = Lstm3Config::new(inputs)
            .with_hidden(hidden)
            .with_layers(layers)
            .init(&device);
        model.set_layer_dropout(rate);
        // Inputs in [-1.5, 1.5]: gates saturate in places, as in training.
        let poses = Tensor::<3>::random([3, 11, inputs], Distribution::Uniform(-1.5, 1.5), &device);
        let (seen, target) = split_next_pose(poses);
        let masks = dropout_masks(rate, layers, [3, 10, hidden], &device.clone().inner());
        let reference = graph_loss(&model, seen.clone(), target.clone(), &masks);
        let reference_value: f32 = reference.clone().into_scalar();
        let reference = GradientsParams::from_grads(reference.backward(), &model);
        let tape = StackTape::forward(model.layers().stack, seen.inner(), masks.as_deref());
        let (loss, ours) = train_step_with(&model, model.layers().stack, tape, &device, |top| {
            squared_error(model.output().forward(top), target)
        });
        let value: f32 = loss.into_scalar();
        assert!(
            ((value - reference_value) / reference_value).abs() < 1e-5,
            "loss {value} vs {reference_value}"
        );
        let linears = linears(model.layers().stack, &[("read-out", model.output())]);
        let worst = assert_same_gradients(&linears, &ours, &reference, 1e-4);
        eprintln!(
            "hidden {hidden}, {layers} layers, dropout {rate}: worst relative gradient difference {worst:e}"
        );
    }
}

#[test]
fn matmul_transposes() {
    // a [2,3], b [3,2]
    let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let b = [1.0, 0.5, -1.0, 2.0, 0.0, 1.0];
    let mut c = [0.0; 4];
    matmul(2, 2, 3, &a, false, &b, false, &mut c, false);
    assert_eq!(c, [-1.0, 7.5, -1.0, 18.0]);
    let at = [1.0, 4.0, 2.0, 5.0, 3.0, 6.0];
    let bt = [1.0, -1.0, 0.0, 0.5, 2.0, 1.0];
    let mut d = [1.0; 4];
    matmul(2, 2, 3, &at, true, &bt, true, &mut d, true);
    assert_eq!(d, [0.0, 8.5, 0.0, 19.0]);
}
