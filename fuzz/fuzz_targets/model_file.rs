//! A run folder's model on arbitrary bytes: `run.json`, a NUL byte, then the weights
//! (`model-E.bpk`). The checksum run.json records for the weights is set to theirs, so that the
//! fuzzer reaches burn's weights reader rather than stopping at the checksum. Whatever loads is
//! then stepped by the inference engine on a short seed.
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use daelstm_core::predict::predictor::{Model, Predictor};
use daelstm_core::run::sha256_hex;
use libfuzzer_sys::fuzz_target;

/// One folder per fuzzing process, in memory.
fn dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let base = PathBuf::from("/dev/shm");
        let base = if base.is_dir() {
            base
        } else {
            std::env::temp_dir()
        };
        let dir = base.join(format!("daelstm-fuzz-model-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let split = data.iter().position(|&b| b == 0).unwrap_or(data.len());
    let (json, weights) = (&data[..split], data.get(split + 1..).unwrap_or_default());
    let dir = dir();
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    let mut json = json.to_vec();
    let mut epoch = 1;
    if let Ok(mut v) = serde_json::from_slice::<serde_json::Value>(&json) {
        epoch = v
            .get("epoch")
            .and_then(|e| e.as_u64())
            .unwrap_or(1)
            .min(1 << 20);
        if let Some(obj) = v.as_object_mut() {
            let name = format!("model-{epoch}.bpk");
            obj.insert(
                "checksums".into(),
                serde_json::json!({ name: sha256_hex(weights) }),
            );
        }
        json = serde_json::to_vec(&v).unwrap();
    }
    std::fs::write(dir.join("run.json"), &json).unwrap();
    std::fs::write(dir.join(format!("model-{epoch}.bpk")), weights).unwrap();
    let Ok(model) = Model::load(dir) else {
        return;
    };
    let seed = ndarray::Array2::<f64>::zeros((3, model.skeleton().num_channels()));
    if let Ok(mut predictor) = Predictor::new(&model, seed.view()) {
        predictor.rollout(2);
    }
});
