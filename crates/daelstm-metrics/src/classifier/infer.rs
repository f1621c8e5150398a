//! Loading a trained classifier and classifying: class probabilities, and the held-out accuracy
//! with its confusion matrix.

use std::path::Path;

use burn::prelude::*;
use burn::tensor::activation::softmax;
use daelstm_core::features::Normalizer;
use daelstm_core::run::{RunDir, load_weights};
use daelstm_core::{Error, Result, Skeleton};
use ndarray::{Array2, ArrayView2, s};
use serde::{Deserialize, Serialize};

use super::data::{LabelledData, motion_features};
use super::model::{ClassifierConfig, ClassifierNet, tensor3};
use super::train::{ACCURACY_FILE, KIND};

/// Held-out accuracy, as the run folder records it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Accuracy {
    /// Share of held-out windows whose most likely class is their own.
    pub accuracy: f64,
    /// `1 / classes`: what guessing would score.
    pub chance: f64,
    /// Windows scored: every `window`-frame window of every held-out clip, half a window apart.
    pub windows: usize,
    /// Per class: `(class, windows, accuracy)`.
    pub per_class: Vec<(String, usize, f64)>,
    /// `confusion[true][predicted]`: held-out windows, by class, in the order of the classes.
    #[serde(default)]
    pub confusion: Vec<Vec<usize>>,
}

impl Accuracy {
    /// The confusion matrix as markdown, a row per true class; `classes` names them. Columns
    /// are numbered like the rows, since class names share their first letters.
    pub fn confusion_markdown(&self, classes: &[String]) -> String {
        let mut out = String::from("| true \\ predicted |");
        for k in 1..=classes.len() {
            out.push_str(&format!(" {k} |"));
        }
        out.push_str("\n|---|");
        out.push_str(&"---:|".repeat(classes.len()));
        for (k, (c, row)) in classes.iter().zip(&self.confusion).enumerate() {
            out.push_str(&format!("\n| {} {c} |", k + 1));
            for n in row {
                out.push_str(&format!(" {n} |"));
            }
        }
        out.push('\n');
        out
    }
}

/// A trained classifier, ready to score frames of its dataset's skeleton.
pub struct ActionClassifier {
    pub(super) net: ClassifierNet,
    pub(super) config: ClassifierConfig,
    pub(super) normalizer: Normalizer,
    pub(super) skeleton: Skeleton,
    pub(super) fps: f64,
    pub(super) device: Device,
    /// The held-out accuracy measured after training, if the run recorded it.
    pub accuracy: Option<Accuracy>,
}

impl ActionClassifier {
    /// Loads the classifier trained in `path`.
    pub fn load(path: &Path) -> Result<Self> {
        let run = RunDir::new(path);
        let state = run.state()?.ok_or_else(|| {
            Error::invalid(path.display().to_string(), "holds no run (no run.json)")
        })?;
        if state.model != KIND || state.epoch == 0 {
            return Err(Error::invalid(
                path.display().to_string(),
                format!(
                    "holds a `{}` run after {} epochs, not a trained classifier: train one with \
                     `daelstm train --model classifier`",
                    state.model, state.epoch
                ),
            ));
        }
        let config: ClassifierConfig = serde_json::from_value(state.model_config.clone())
            .map_err(|e| Error::invalid(path.display().to_string(), e.to_string()))?;
        let device = Device::flex();
        let net = load_weights(&run, &state, config.init(&device))?;
        let accuracy = std::fs::read(path.join(ACCURACY_FILE))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok());
        Ok(ActionClassifier {
            net,
            normalizer: config.features_normalizer.clone(),
            config,
            skeleton: state.skeleton,
            fps: state.fps,
            device,
            accuracy,
        })
    }

    /// Frames per classified window.
    pub fn window(&self) -> usize {
        self.config.window
    }

    /// The class names.
    pub fn classes(&self) -> &[String] {
        &self.config.classes
    }

    /// Frame rate it was trained at.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The output index of `label`, or an error naming the classes there are.
    pub fn class_index(&self, label: &str) -> Result<usize> {
        self.config
            .classes
            .iter()
            .position(|c| c == label)
            .ok_or_else(|| {
                Error::invalid(
                    format!("class `{label}`"),
                    format!("the classifier knows {}", self.config.classes.join(", ")),
                )
            })
    }

    /// Class probabilities of each of `windows` (full frames of the classifier's skeleton, at its
    /// frame rate; each at least [`Self::window`] frames, of which the last window is read).
    pub fn probabilities(&self, windows: &[ArrayView2<f64>]) -> Result<Vec<Vec<f64>>> {
        let w = self.window();
        let mut features = Vec::with_capacity(windows.len());
        for frames in windows {
            if frames.nrows() < w {
                return Err(Error::invalid(
                    "classifier",
                    format!("needs {w} frames, got {}", frames.nrows()),
                ));
            }
            let f = motion_features(
                &self.skeleton,
                frames.slice(s![frames.nrows() - w.., ..]),
                self.fps,
            )?;
            features.push(self.normalizer.normalize(f.view())?);
        }
        self.classify(&features)
    }

    fn classify(&self, features: &[Array2<f32>]) -> Result<Vec<Vec<f64>>> {
        let mut out = Vec::with_capacity(features.len());
        // Chunks keep the batch tensor small on long evaluations.
        for chunk in features.chunks(256) {
            let p = softmax(self.net.forward(tensor3(chunk, &self.device)), 1);
            let values = p
                .into_data()
                .try_to_vec::<f32>()
                .map_err(|e| Error::invalid("classifier", format!("{e:?}")))?;
            let k = self.config.classes.len();
            out.extend(
                values
                    .chunks(k)
                    .map(|c| c.iter().map(|&v| v as f64).collect()),
            );
        }
        Ok(out)
    }

    /// Accuracy on every window of `labelled`'s held-out clips, half a window apart.
    pub fn held_out_accuracy(&self, labelled: &LabelledData) -> Result<Accuracy> {
        let w = self.window();
        let (mut features, mut truth) = (Vec::new(), Vec::new());
        for (class, f) in &labelled.held_out {
            let normalised = self.normalizer.normalize(f.view())?;
            for t in (0..(f.nrows() + 1).saturating_sub(w)).step_by((w / 2).max(1)) {
                features.push(normalised.slice(s![t..t + w, ..]).to_owned());
                truth.push(*class);
            }
        }
        if features.is_empty() {
            return Err(Error::invalid(
                "classifier",
                format!("no held-out clip has {w} frames"),
            ));
        }
        let probabilities = self.classify(&features)?;
        let k = labelled.classes.len();
        let (mut right, mut seen) = (vec![0usize; k], vec![0usize; k]);
        let mut confusion = vec![vec![0usize; k]; k];
        for (p, &c) in probabilities.iter().zip(&truth) {
            let best = (0..k)
                .max_by(|&a, &b| p[a].total_cmp(&p[b]))
                .expect("classes");
            seen[c] += 1;
            right[c] += usize::from(best == c);
            confusion[c][best] += 1;
        }
        Ok(Accuracy {
            accuracy: right.iter().sum::<usize>() as f64 / truth.len() as f64,
            chance: 1.0 / k as f64,
            windows: truth.len(),
            per_class: (0..k)
                .filter(|&c| seen[c] > 0)
                .map(|c| {
                    (
                        labelled.classes[c].clone(),
                        seen[c],
                        right[c] as f64 / seen[c] as f64,
                    )
                })
                .collect(),
            confusion,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_confusion_matrix_reads_by_true_class() {
        let a = Accuracy {
            accuracy: 5.0 / 6.0,
            chance: 0.5,
            windows: 6,
            per_class: vec![],
            confusion: vec![vec![2, 1], vec![0, 3]],
        };
        let table = a.confusion_markdown(&["sitting".into(), "sittingdown".into()]);
        assert!(table.contains("| true \\ predicted | 1 | 2 |"), "{table}");
        assert!(table.contains("| 1 sitting | 2 | 1 |"), "{table}");
        assert!(table.contains("| 2 sittingdown | 0 | 3 |"), "{table}");
    }
}
