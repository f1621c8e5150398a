//! The kinds of model a run folder can hold, named in `run.json` as they are on the command line
//! (`daelstm train --model KIND`).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Which model a run folder holds: `run.json`'s `model`, serialised as its kebab-case name
/// (`dae`, `lstm3lr`, `erd`, `dae-lstm`, `srnn`, `classifier`), the same text [`fmt::Display`] writes and
/// [`FromStr`] reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// The Dropout Autoencoder (section 3.1): `dae`.
    Dae,
    /// Three stacked LSTM layers (section 3.2): `lstm3lr`.
    Lstm3lr,
    /// Fragkiadaki et al.'s encoder-recurrent-decoder: `erd`.
    Erd,
    /// The Dropout-Autoencoder LSTM (section 3.3): `dae-lstm`.
    DaeLstm,
    /// The action classifier of `daelstm-metrics` (section 4.6): `classifier`.
    Classifier,
    /// Jain et al.'s Structural-RNN, a baseline of the paper's tables: `srnn`.
    Srnn,
}

impl ModelKind {
    /// Every kind, in the order the command line lists them.
    pub const ALL: [ModelKind; 6] = [
        ModelKind::Dae,
        ModelKind::Lstm3lr,
        ModelKind::Erd,
        ModelKind::DaeLstm,
        ModelKind::Srnn,
        ModelKind::Classifier,
    ];

    /// The name `run.json` and the command line give it.
    pub const fn as_str(self) -> &'static str {
        match self {
            ModelKind::Dae => "dae",
            ModelKind::Lstm3lr => "lstm3lr",
            ModelKind::Erd => "erd",
            ModelKind::DaeLstm => "dae-lstm",
            ModelKind::Classifier => "classifier",
            ModelKind::Srnn => "srnn",
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for ModelKind {
    type Err = Error;

    /// The kind named `s`; an error naming the known kinds otherwise.
    fn from_str(s: &str) -> Result<Self, Error> {
        ModelKind::ALL
            .into_iter()
            .find(|kind| kind.as_str() == s)
            .ok_or_else(|| {
                let known: Vec<&str> = ModelKind::ALL.iter().map(|k| k.as_str()).collect();
                Error::invalid(
                    "model kind",
                    format!("unknown kind `{s}`: expected one of {}", known.join(", ")),
                )
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// run.json, `Display` and `FromStr` agree on every name, and those are today's names.
    #[test]
    fn names_round_trip() {
        let names = ["dae", "lstm3lr", "erd", "dae-lstm", "srnn", "classifier"];
        for (kind, name) in ModelKind::ALL.into_iter().zip(names) {
            assert_eq!(kind.to_string(), name);
            assert_eq!(serde_json::to_string(&kind).unwrap(), format!("\"{name}\""));
            assert_eq!(
                serde_json::from_str::<ModelKind>(&format!("\"{name}\"")).unwrap(),
                kind
            );
            assert_eq!(name.parse::<ModelKind>().unwrap(), kind);
        }
        let err = "lstm".parse::<ModelKind>().unwrap_err().to_string();
        assert!(
            err.contains("lstm") && err.contains("dae-lstm, srnn, classifier"),
            "{err}"
        );
    }
}
