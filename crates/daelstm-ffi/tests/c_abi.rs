//! The C ABI as C sees it: the header is what cbindgen makes of the source, and a C program
//! built against it with the system `cc` drives the shipped walk model for 60 s.

use std::path::{Path, PathBuf};
use std::process::Command;

fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_header_is_what_cbindgen_makes_of_the_source() {
    let config = cbindgen::Config::from_file(crate_dir().join("cbindgen.toml")).unwrap();
    let mut made = Vec::new();
    cbindgen::Builder::new()
        .with_crate(crate_dir())
        .with_config(config)
        .generate()
        .expect("cbindgen reads the crate")
        .write(&mut made);
    let path = crate_dir().join("include/daelstm.h");
    if std::env::var_os("DAELSTM_WRITE_HEADER").is_some() {
        std::fs::write(&path, &made).unwrap();
    }
    let checked_in = std::fs::read(&path).unwrap_or_default();
    assert!(
        made == checked_in,
        "include/daelstm.h is stale: run `DAELSTM_WRITE_HEADER=1 cargo test -p daelstm-ffi \
         --test c_abi` and commit it"
    );
}

/// The folder of the shared library cargo built for this test: `deps/`, where a test build
/// puts it, before the profile folder that `cargo build` copies it to, which may be older.
fn library_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    [deps, deps.parent().unwrap()]
        .into_iter()
        .find(|d| d.join("libdaelstm_ffi.so").exists() || d.join("libdaelstm_ffi.dylib").exists())
        .unwrap_or_else(|| panic!("no libdaelstm_ffi beside {}", deps.display()))
        .to_path_buf()
}

#[test]
fn a_c_program_drives_a_character_for_a_minute() {
    let root = crate_dir().join("../..");
    let tmp = std::env::temp_dir().join(format!("daelstm-ffi-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let (lib, exe) = (library_dir(), tmp.join("drive"));
    let arg = |p: &Path| p.to_str().unwrap().to_string();
    let built = Command::new("cc")
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(crate_dir().join("include"))
        .arg(crate_dir().join("tests/c/drive.c"))
        .arg(format!("-L{}", arg(&lib)))
        .arg(format!("-Wl,-rpath,{}", arg(&lib)))
        .args(["-ldaelstm_ffi", "-lm", "-o"])
        .arg(&exe)
        .output()
        .expect("the system C compiler `cc` (install gcc or clang)");
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    assert!(built.status.success(), "cc: {}", text(&built.stderr));
    // cargo's own library path may name an older copy of the library; this one wins.
    let ran = Command::new(&exe)
        .env("LD_LIBRARY_PATH", &lib)
        .env("DYLD_LIBRARY_PATH", &lib)
        .arg(root.join("models/cmu-walk-dae-lstm"))
        .arg(root.join("tests/fixtures/cmu-walk/35_33.bvh"))
        .arg(root.join("models/bandai-steer-dae-lstm"))
        .arg(root.join("tests/fixtures/bandai2/dataset-2_walk_normal_008.bvh"))
        .arg(root.join("tests/fixtures/plain-walk-model"))
        .output()
        .unwrap();
    let out = text(&ran.stdout);
    println!("{out}");
    assert!(ran.status.success(), "{out}{}", text(&ran.stderr));
    assert!(
        out.contains("walked 1800 steps")
            && out.contains("steered: turned")
            && out.contains("followed: worst corner")
            && out.ends_with("ok\n"),
        "{out}"
    );
    assert!(
        out.contains("crowd of 3 walked 1800 steps, poses apart: yes"),
        "{out}"
    );
    // The walker travels: the CMU walk covers about 25 units (inches / 0.45) a second.
    let walked: f64 = out
        .split("steps, ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|d| d.parse().ok())
        .unwrap_or_else(|| panic!("{out}"));
    assert!(walked > 300.0, "walked {walked} units in 60 s: {out}");
}
