//! The measures `daelstm score --metrics` names, and how each is spelled.

use std::fmt;
use std::str::FromStr;

use daelstm_core::{Error, Result};
use serde::Serialize;

/// A measure `daelstm score --metrics` can report.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Metric {
    /// Martinez et al.'s Euler-angle error (exp-map data).
    Euler,
    /// The same error joint by joint: which joints it comes from.
    Joints,
    /// Joint-position error: MPJPE in the skeleton's unit (mm for Human3.6M) on exp-map data, the
    /// paper's cm per joint at 1.7 m on BVH data.
    Mpjpe,
    /// The dependency-graph F1 of section 4.5 at 2, 4, 8 and 12 s.
    F1,
    /// The probability an action classifier gives the seed's action, second by second.
    Classifier,
    /// Normalised power-spectrum similarity over the whole horizon.
    Npss,
    /// Predicted over true motion energy, second by second (the collapse detector).
    Energy,
    /// Second by second: frames whose joint angles lie in the training range, whether the root
    /// stays upright, and foot skating on BVH data.
    Plausible,
}

/// Every metric, in report order.
pub const ALL_METRICS: [Metric; 8] = [
    Metric::Euler,
    Metric::Joints,
    Metric::Mpjpe,
    Metric::F1,
    Metric::Classifier,
    Metric::Npss,
    Metric::Energy,
    Metric::Plausible,
];

impl FromStr for Metric {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        ALL_METRICS
            .into_iter()
            .find(|m| m.to_string() == s)
            .ok_or_else(|| {
                Error::invalid(
                    format!("metric `{s}`"),
                    "use euler, joints, mpjpe, f1, classifier, npss, energy or plausible",
                )
            })
    }
}

impl fmt::Display for Metric {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Metric::Euler => "euler",
            Metric::Joints => "joints",
            Metric::Mpjpe => "mpjpe",
            Metric::F1 => "f1",
            Metric::Classifier => "classifier",
            Metric::Npss => "npss",
            Metric::Energy => "energy",
            Metric::Plausible => "plausible",
        })
    }
}
