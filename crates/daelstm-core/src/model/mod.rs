//! Models, as burn modules. Device-agnostic: the backend is the `Device` they are built on
//! (see [`crate::backend`]), so the same code trains on the CPU or a GPU.

pub mod dae;
pub mod dae_lstm;
pub mod erd;
pub mod joint_dropout;
pub mod lstm;
pub mod next_pose;
pub mod srnn;

/// A model with ordinary dropout between its layers (section 4.2: 0.5 in the first stage of
/// training, annealed as validation stalls, off for fine-tuning). Not the D-AE's joint dropout,
/// which is part of its corruption process. Dropout is only active on an autodiff device, so
/// inference never sees it.
pub trait LayerDropout {
    /// Sets the rate of every intermediate dropout layer.
    fn set_layer_dropout(&mut self, rate: f64);
}

/// A dropout layer of rate `rate`, clamped into the range burn accepts.
pub(crate) fn dropout(rate: f64) -> burn::nn::Dropout {
    burn::nn::DropoutConfig::new(rate.clamp(0.0, 0.95)).init()
}

/// The rate `dropout` drops at now: its rate on an autodiff device, 0 elsewhere (burn's rule).
pub(crate) fn active_rate(dropout: &burn::nn::Dropout) -> f64 {
    if dropout.training.is_enabled() {
        dropout.prob
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::LayerDropout;
    use super::lstm::Lstm3Config;
    use super::next_pose::NextPose;
    use super::next_pose::tests::seeded;
    use burn::prelude::*;
    use burn::tensor::Distribution;

    #[test]
    fn layer_dropout_acts_in_training_only() {
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 4);
        let mut model = Lstm3Config::new(6).with_hidden(32).init(&device);
        let poses = Tensor::<3>::random([2, 5, 6], Distribution::Default, &device);
        let diff = |m: &super::lstm::Lstm3| -> f32 {
            let a = m.forward(poses.clone(), None).0;
            let b = m.forward(poses.clone(), None).0;
            (a - b).abs().max().into_scalar()
        };
        assert_eq!(diff(&model), 0.0, "no dropout by default");
        model.set_layer_dropout(0.5);
        assert!(diff(&model) > 1e-3, "rate 0.5 must change training outputs");
        // In inference mode the same model is deterministic again.
        let valid = model.valid();
        let x = poses.clone().inner();
        let (a, b) = (valid.forward(x.clone(), None).0, valid.forward(x, None).0);
        assert_eq!((a - b).abs().max().into_scalar::<f32>(), 0.0);
    }
}
