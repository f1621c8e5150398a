//! Exp-map text: one frame a line, comma-separated floats, as in the Human3.6M files of Jain et al. /
//! Martinez et al. (99 values, 50 fps) and the CMU files of Li et al. (117 values).

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use ndarray::Array2;

use crate::error::{Error, Result};
use crate::io::write_atomically;
use crate::motion::Motion;
use crate::skeleton::Skeleton;

/// Frame rate of the Human3.6M exp-map files.
pub const H36M_FPS: f64 = 50.0;

/// Frame rate of Li et al.'s CMU exp-map files: CMU captures at 120 fps, and the root of the walking
/// clips moves ~0.175 ASF units (~1 cm) a frame, a walking pace at that rate.
pub const CMU_FPS: f64 = 120.0;

/// Reads a Human3.6M exp-map file (`S{n}/{action}_{sub}.txt`).
pub fn load_h36m(path: impl AsRef<Path>) -> Result<Motion> {
    load_expmap_text(path.as_ref(), Arc::new(Skeleton::h36m()), H36M_FPS)
}

/// Reads a CMU exp-map file of Li et al. (`{train,test}/{action}/{action}_{n}.txt`).
pub fn load_cmu_expmap(path: impl AsRef<Path>) -> Result<Motion> {
    load_expmap_text(path.as_ref(), Arc::new(Skeleton::cmu_expmap()), CMU_FPS)
}

/// Reads exp-map text whose columns are `skeleton`'s channels.
pub fn load_expmap_text(path: &Path, skeleton: Arc<Skeleton>, fps: f64) -> Result<Motion> {
    let text = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_expmap_text(&text, path, skeleton, fps)
}

/// Parses exp-map text; `path` only names the source in errors. Blank lines are skipped; a line with
/// the wrong number of values, a value that is not a number, or a NaN / infinity is an error naming
/// its line and field.
pub fn parse_expmap_text(
    text: &[u8],
    path: &Path,
    skeleton: Arc<Skeleton>,
    fps: f64,
) -> Result<Motion> {
    let width = skeleton.num_channels();
    let parse_error = |line: usize, column: Option<usize>, message: String| Error::Parse {
        path: path.to_path_buf(),
        line,
        column,
        message,
    };
    let mut values = Vec::new();
    for (n, raw) in text.split(|&b| b == b'\n').enumerate() {
        let line = n + 1;
        let raw = std::str::from_utf8(raw)
            .map_err(|_| parse_error(line, None, "not UTF-8 text".into()))?
            .trim();
        if raw.is_empty() {
            continue;
        }
        let before = values.len();
        for (k, field) in raw.split(',').enumerate() {
            let field = field.trim();
            let v: f64 = field.parse().map_err(|_| {
                parse_error(line, Some(k + 1), format!("`{field}` is not a number"))
            })?;
            if !v.is_finite() {
                return Err(parse_error(line, Some(k + 1), format!("value is {v}")));
            }
            values.push(v);
        }
        let count = values.len() - before;
        if count != width {
            return Err(parse_error(
                line,
                None,
                format!("{count} values, expected {width} (one per channel of the skeleton)"),
            ));
        }
    }
    if values.is_empty() {
        return Err(parse_error(1, None, "no frames".into()));
    }
    let frames = Array2::from_shape_vec((values.len() / width, width), values)
        .map_err(|e| Error::invalid(path.display().to_string(), e.to_string()))?;
    Motion::new(skeleton, fps, frames)
        .map_err(|e| Error::invalid(path.display().to_string(), e.to_string()))
}

/// Exp-map text of a motion, seven decimals a value like the Human3.6M files.
pub fn to_expmap_text(motion: &Motion) -> String {
    let mut out = String::with_capacity(motion.frames.len() * 11);
    for frame in motion.frames.outer_iter() {
        for (k, v) in frame.iter().enumerate() {
            let sep = if k == 0 { "" } else { "," };
            let _ = write!(out, "{sep}{v:.7}");
        }
        out.push('\n');
    }
    out
}

/// Writes exp-map text atomically.
pub fn save_expmap_text(motion: &Motion, path: impl AsRef<Path>) -> Result<()> {
    write_atomically(path.as_ref(), to_expmap_text(motion).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Motion> {
        parse_expmap_text(
            text.as_bytes(),
            Path::new("S5/walking_1.txt"),
            Arc::new(Skeleton::h36m()),
            H36M_FPS,
        )
    }

    fn line(values: &[f64]) -> String {
        values
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(",")
    }

    #[test]
    fn parses_frames_and_round_trips() {
        let a: Vec<f64> = (0..99).map(|i| i as f64 * 0.001 - 0.05).collect();
        let b: Vec<f64> = a.iter().map(|v| -v).collect();
        let m = parse(&format!("{}\r\n\n{}\n", line(&a), line(&b))).unwrap();
        assert_eq!(m.frames.dim(), (2, 99));
        assert_eq!(m.frames[[1, 98]], -a[98]);
        let back = parse(&to_expmap_text(&m)).unwrap();
        assert!(
            back.frames
                .iter()
                .zip(&m.frames)
                .all(|(x, y)| (x - y).abs() < 1e-7)
        );
    }

    #[test]
    fn bad_input_names_line_and_field() {
        let good = line(&[0.0; 99]);
        let err = parse(&format!("{good}\n{}\n", line(&[0.0; 98]))).unwrap_err();
        assert_eq!(
            err.to_string(),
            "S5/walking_1.txt:2: 98 values, expected 99 (one per channel of the skeleton)"
        );
        let mut fields = vec!["0".to_string(); 99];
        fields[4] = "nan".into();
        let err = parse(&fields.join(",")).unwrap_err().to_string();
        assert_eq!(err, "S5/walking_1.txt:1:5: value is NaN");
        fields[4] = "0.1x".into();
        let err = parse(&format!("{good}\n{good}\n{}", fields.join(","))).unwrap_err();
        assert_eq!(
            err.to_string(),
            "S5/walking_1.txt:3:5: `0.1x` is not a number"
        );
        assert!(parse("").unwrap_err().to_string().contains("no frames"));
        let err = load_h36m("/no/such/S5/walking_1.txt").unwrap_err();
        assert!(matches!(err, Error::Io { .. }) && err.to_string().contains("/no/such"));
    }
}
