//! daelstm-metrics: how good a motion prediction is. The Euler-angle error of Martinez et al.'s
//! Human3.6M protocol, the baselines every model must beat, and report tables.
#![warn(missing_docs)]

pub mod baseline;
pub mod euler;
pub mod h36m;
pub mod position;
pub mod report;
