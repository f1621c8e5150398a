//! Loaders and writers: BVH files, the exp-map text of Human3.6M and CMU, and CSV; [`load`]
//! and [`save`] pick one by the file's extension.

pub mod bvh;
pub mod expmap_text;

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::convert::{RotationFormat, convert_rotations};
use crate::error::{Error, Result};
use crate::motion::Motion;
use crate::skeleton::{Axis, Channel, RotationOrder};

/// The layout of an exp-map `.txt` file, which names no skeleton of its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TextLayout {
    /// Human3.6M: 99 values a frame, 50 fps.
    H36m,
    /// CMU of Li et al.: 117 values a frame, 120 fps.
    Cmu,
}

/// Reads a motion file by its extension: `.bvh`, or exp-map `.txt` in `layout`.
pub fn load(path: &Path, layout: TextLayout) -> Result<Motion> {
    let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase());
    match (ext.as_deref(), layout) {
        (Some("bvh"), _) => bvh::load_bvh(path),
        (Some("txt"), TextLayout::H36m) => expmap_text::load_h36m(path),
        (Some("txt"), TextLayout::Cmu) => expmap_text::load_cmu_expmap(path),
        _ if path.is_dir() => Err(Error::invalid(
            path.display().to_string(),
            format!(
                "a folder: name its format, as in bvh:{0}, h36m:{0} or cmu:{0}",
                path.display()
            ),
        )),
        _ => Err(Error::invalid(
            path.display().to_string(),
            "unknown file type: expected .bvh or .txt",
        )),
    }
}

/// Writes `motion` in the format `path`'s extension names, creating its folder: `.bvh`, `.txt`
/// (exp-map text) or `.csv` (a `time` column, then one per channel). BVH holds Euler angles:
/// with `order` every rotation is re-expressed in it; without, exp-map joints become ZXY and
/// Euler ones stay as they are.
pub fn save(motion: &Motion, path: &Path, order: Option<RotationOrder>) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| Error::invalid(format!("creating {}", dir.display()), e.to_string()))?;
    }
    let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase());
    match ext.as_deref() {
        Some("bvh") => {
            let expmap = motion
                .skeleton
                .joints()
                .iter()
                .any(|j| j.channels.iter().any(|c| matches!(c, Channel::ExpMap(_))));
            match (order, expmap) {
                (Some(o), _) => {
                    bvh::save_bvh(&convert_rotations(motion, RotationFormat::Euler(o))?, path)
                }
                (None, true) => {
                    let zxy = RotationFormat::Euler(RotationOrder([Axis::Z, Axis::X, Axis::Y]));
                    bvh::save_bvh(&convert_rotations(motion, zxy)?, path)
                }
                (None, false) => bvh::save_bvh(motion, path),
            }
        }
        Some("txt") => {
            let expmap = convert_rotations(motion, RotationFormat::ExpMap)?;
            expmap_text::save_expmap_text(&expmap, path)
        }
        Some("csv") => write_atomically(path, to_csv(motion).as_bytes()),
        _ => Err(Error::invalid(
            path.display().to_string(),
            "unknown file type: write .bvh, .txt or .csv",
        )),
    }
}

/// One header row of `joint.channel` names, then one row per frame.
fn to_csv(motion: &Motion) -> String {
    let mut header = vec!["time".to_string()];
    for joint in motion.skeleton.joints() {
        for c in &joint.channels {
            let (axis, kind) = match c {
                Channel::Position(a) => (a, "position"),
                Channel::Rotation(a) => (a, "rotation"),
                Channel::ExpMap(a) => (a, "expmap"),
            };
            header.push(format!("{}.{}{kind}", joint.name, axis.letter()));
        }
    }
    let mut out = header.join(",");
    out.push('\n');
    for (t, frame) in motion.frames.outer_iter().enumerate() {
        let _ = write!(out, "{:.6}", t as f64 / motion.fps);
        for v in frame {
            let _ = write!(out, ",{v:.6}");
        }
        out.push('\n');
    }
    out
}

/// Writes `bytes` to a temporary file beside `path`, flushes it to the disk, renames it over `path`
/// and flushes the folder, so that a crash, a kill or a full disk never leaves a half-written file
/// under the final name, and a file reported written survives a power cut. On failure the
/// temporary file is removed and the error names `path`.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| Error::invalid(path.display().to_string(), "is not a file name"))?;
    // Unique per process and call, so concurrent writers never share a temporary file.
    static CALLS: AtomicUsize = AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    let pid = std::process::id();
    let tmp = dir.join(format!(".{}.tmp{pid}-{call}", name.to_string_lossy()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        // The rename lives in the folder's entries: without this a power cut can undo it.
        std::fs::File::open(dir)?.sync_all()
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A real walk goes out and back in by extension; unknown extensions and folders are named.
    #[test]
    fn files_are_read_and_written_by_their_extension() {
        let walk =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/cmu/131_01.bvh");
        let m = load(&walk, TextLayout::H36m).unwrap();
        let dir = std::env::temp_dir().join(format!("daelstm-io-{}", std::process::id()));
        let bvh = dir.join("out/walk.bvh");
        save(&m, &bvh, None).unwrap();
        let back = load(&bvh, TextLayout::H36m).unwrap();
        assert!(back.skeleton.same_layout(&m.skeleton));
        let diff = (&back.frames - &m.frames)
            .mapv(f64::abs)
            .fold(0.0, |a: f64, &b| a.max(b));
        assert!(diff < 1e-3, "{diff}");
        let csv = dir.join("walk.csv");
        save(&m, &csv, None).unwrap();
        let text = std::fs::read_to_string(&csv).unwrap();
        assert!(text.starts_with("time,Hips."), "{}", &text[..40]);
        assert_eq!(text.lines().count(), m.num_frames() + 1);
        let err = save(&m, &dir.join("walk.xyz"), None)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("walk.xyz") && err.contains(".bvh, .txt or .csv"),
            "{err}"
        );
        let err = load(&dir, TextLayout::H36m).unwrap_err().to_string();
        assert!(err.contains("a folder"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
