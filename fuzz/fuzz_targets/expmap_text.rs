//! The Human3.6M and CMU exp-map text readers on arbitrary bytes (the first byte picks which).
#![no_main]

use std::path::Path;
use std::sync::Arc;

use daelstm_core::Skeleton;
use daelstm_core::io::expmap_text::{CMU_FPS, H36M_FPS, parse_expmap_text};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, text)) = data.split_first() else {
        return;
    };
    let (skeleton, fps) = if pick % 2 == 0 {
        (Skeleton::h36m(), H36M_FPS)
    } else {
        (Skeleton::cmu_expmap(), CMU_FPS)
    };
    if let Ok(m) = parse_expmap_text(text, Path::new("fuzz.txt"), Arc::new(skeleton), fps) {
        assert!(m.frames.iter().all(|v| v.is_finite()));
    }
});
