//! daelstm-core: motion data, skeletons, rotations, forward kinematics, features and datasets for
//! learning human motion models (Ghosh et al. 2017, the Dropout-Autoencoder LSTM).
//!
//! One pose's journey: a loader ([`io`]) reads a file into a [`Motion`]; [`features`] turns its
//! channels into a normalised model vector; [`dataset`] indexes folders and draws the standard test
//! windows; [`fk`] turns poses into joint positions.
#![warn(missing_docs)]

pub mod action;
mod activation;
pub mod backend;
pub mod body_parts;
pub mod convert;
pub mod dataset;
pub mod error;
pub mod features;
pub mod fk;
pub mod io;
pub mod model;
pub mod motion;
mod panels;
pub mod predict;
pub mod rotation;
pub mod run;
pub mod skeleton;
pub mod steering;
pub mod train;

pub use error::{Error, Result};
pub use motion::Motion;
pub use skeleton::{Axis, Channel, Joint, JointRotation, RotationOrder, Skeleton};
