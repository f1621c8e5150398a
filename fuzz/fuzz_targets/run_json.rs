//! The config parsers on arbitrary text: `run.json` (format version, model and training configs,
//! skeleton, normaliser, schedule), and the `FORMAT:DIR` data names of the command line.
#![no_main]

use std::path::Path;

use daelstm_core::dataset::DataSpec;
use daelstm_core::run::RunState;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(state) = RunState::from_json(data, Path::new("run.json")) {
        // What the loaders do next with an accepted state must not panic either.
        let n = &state.normalizer;
        let frame = ndarray::Array2::<f64>::zeros((2, n.frame_dim()));
        let features = n.normalize(frame.view()).expect("widths were checked");
        n.denormalize(features.view()).expect("widths were checked");
        let _ = serde_json::to_string(&state).expect("an accepted state serialises");
    }
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = text.parse::<DataSpec>();
    }
});
