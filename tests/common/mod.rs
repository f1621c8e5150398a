//! What the test suites share: where they find data (the fixtures in the repository, and the shared
//! archives unpacked by `scripts/fetch-data.sh` into `$DAELSTM_DATA`, default `data/` at the
//! workspace root), scratch folders, and the `daelstm` binary run as a user runs it.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `daelstm` binary with `args` and waits for it.
pub fn daelstm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_daelstm"))
        .args(args)
        .output()
        .expect("the daelstm binary runs")
}

/// What a run printed on stdout.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// What a run printed on stderr.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A path as a command-line argument.
pub fn arg(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A fresh, empty scratch folder for one test of this test binary.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("daelstm-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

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
