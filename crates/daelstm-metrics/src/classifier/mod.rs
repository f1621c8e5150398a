//! The action classifier of section 4.6: an LSTM trained on real labelled windows, then asked,
//! second by second along a generated sequence, how likely the seed's action still is. A model
//! that collapses to a mean pose or drifts into other motion loses the class; one that keeps
//! walking keeps it (the paper's Fig. 5 and 6).
//!
//! It reads [`motion_features`], not the predictors' features, so that one classifier judges every
//! model of a dataset, and so that no class hinges on where in the room a take was recorded or
//! which way the actor faced.

mod data;
mod infer;
mod model;
mod train;

pub use data::{LabelledData, WINDOW_SECONDS, label_of, motion_features};
pub use infer::{Accuracy, ActionClassifier};
pub use model::{ClassifierConfig, ClassifierNet, HIDDEN};
pub use train::{KIND, recipe, train_classifier};
