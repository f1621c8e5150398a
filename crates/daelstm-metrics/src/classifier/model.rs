//! The classifier network: its config, the LSTM with its read-out, their forward, and its input.

use burn::nn::{Dropout, DropoutConfig, Linear, LinearConfig, Lstm, LstmConfig};
use burn::prelude::*;
use burn::tensor::TensorData;
use daelstm_core::features::Normalizer;
use daelstm_core::model::LayerDropout;
use ndarray::Array2;

#[cfg(doc)]
use super::motion_features;

/// LSTM units unless `--hidden` says otherwise.
pub const HIDDEN: usize = 256;

/// Hyperparameters of the classifier.
#[derive(Config, Debug)]
pub struct ClassifierConfig {
    /// Features per frame (after the normaliser drops constant ones).
    pub features: usize,
    /// The class names, in output order.
    pub classes: Vec<String>,
    /// Frames per classified window.
    pub window: usize,
    /// Statistics of the training clips' [`motion_features`]. (The run's own normaliser, like
    /// every run's, is of the skeleton's full frames.)
    pub features_normalizer: Normalizer,
    /// LSTM units.
    #[config(default = 256)]
    pub hidden: usize,
}

impl ClassifierConfig {
    /// A classifier with fresh weights on `device`.
    pub fn init(&self, device: &Device) -> ClassifierNet {
        ClassifierNet {
            lstm: LstmConfig::new(self.features, self.hidden, true).init(device),
            output: LinearConfig::new(self.hidden, self.classes.len()).init(device),
            dropout: DropoutConfig::new(0.0).init(),
        }
    }
}

/// One LSTM layer over the window, then a linear map from its mean output to class scores.
#[derive(Module, Debug)]
pub struct ClassifierNet {
    lstm: Lstm,
    output: Linear,
    dropout: Dropout,
}

impl LayerDropout for ClassifierNet {
    fn set_layer_dropout(&mut self, rate: f64) {
        self.dropout = DropoutConfig::new(rate.clamp(0.0, 0.95)).init();
    }
}

impl ClassifierNet {
    /// Class scores (logits) `[batch, classes]` of windows `[batch, frames, features]`.
    pub fn forward(&self, windows: Tensor<3>) -> Tensor<2> {
        // The mean over the window, not the last state: a class shows across the window, and
        // the mean generalises to unseen actors (held-out accuracy 0.49 to 0.53).
        let (out, _) = self.lstm.forward(windows, None);
        self.output
            .forward(self.dropout.forward(out.mean_dim(1).squeeze_dim(1)))
    }
}

/// Windows `[n, frames, features]` of normalised features.
pub(super) fn tensor3(windows: &[Array2<f32>], device: &Device) -> Tensor<3> {
    let (frames, dim) = windows[0].dim();
    let values: Vec<f32> = windows.iter().flat_map(|w| w.iter().copied()).collect();
    Tensor::from_data(
        TensorData::new(values, [windows.len(), frames, dim]),
        device,
    )
}
