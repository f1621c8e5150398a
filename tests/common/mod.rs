//! Where the tests find data: the fixtures in the repository, and the shared archives unpacked by
//! `scripts/fetch-data.sh` into `$DAELSTM_DATA` (default: `data/` at the workspace root).

#![allow(dead_code)]

use std::path::PathBuf;

/// The workspace root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A file under `tests/fixtures/`.
pub fn fixture(rel: &str) -> PathBuf {
    root().join("tests/fixtures").join(rel)
}

/// `$DAELSTM_DATA/rel` if it exists. Otherwise says so and returns `None` so that the test can
/// skip, unless `DAELSTM_REQUIRE_DATA` is set (as CI does), where the absence fails the test.
pub fn data(rel: &str) -> Option<PathBuf> {
    let base = std::env::var_os("DAELSTM_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("data"));
    let path = base.join(rel);
    if path.exists() {
        return Some(path);
    }
    let msg = format!(
        "{} not found: run scripts/fetch-data.sh (or set DAELSTM_DATA to the unpacked archives)",
        path.display()
    );
    if std::env::var_os("DAELSTM_REQUIRE_DATA").is_some() {
        panic!("{msg}");
    }
    eprintln!("SKIPPED: {msg}");
    None
}
