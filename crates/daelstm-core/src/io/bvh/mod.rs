//! BVH (Biovision Hierarchy) files: [`load_bvh`] and [`parse_bvh`] read one into a [`Motion`];
//! [`to_bvh_string`] and [`save_bvh`] write one.
//!
//! The reader is our own, not `bvh_anim`'s: bvh_anim 0.4 keeps offsets and values as `f32`, panics
//! on some malformed hierarchies (`ROOT` without a name, no `HIERARCHY` keyword), silently drops a
//! leaf joint that has no `End Site`, accepts `nan`, reports 0-based line numbers and pools all
//! MOTION values, so a short frame cannot be located. Its writer cannot be fed our data either (its
//! `Builder::build` ignores the joints). The tests keep it as an independent reader: it must agree
//! with us on the real files and read back what we write.

mod lex;
mod read;
mod write;

#[cfg(test)]
mod tests;

use std::path::Path;
use std::sync::Arc;

use crate::error::{Error, Result};
use crate::io::write_atomically;
use crate::motion::Motion;
use crate::skeleton::Skeleton;

use self::lex::{Tokens, parse_error};
use self::read::{parse_hierarchy, parse_motion};
use self::write::{check_writable, write_bvh};

/// Reads a BVH file.
pub fn load_bvh(path: impl AsRef<Path>) -> Result<Motion> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_bvh(&bytes, path)
}

/// Parses BVH text; `path` is only used in error messages.
///
/// Joints come in the file's depth-first order, their channels in file order; an `End Site`
/// becomes the `end_site` of its joint. Line endings may be LF, CRLF or a mix (CMU's files mix
/// them). Every frame must be one line of exactly one finite number per channel, and the number of
/// frames must match the `Frames:` line.
pub fn parse_bvh(text: &[u8], path: &Path) -> Result<Motion> {
    let text = std::str::from_utf8(text).map_err(|e| {
        let valid = text.get(..e.valid_up_to()).unwrap_or_default();
        let line_start = valid.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let line = valid.iter().filter(|&&b| b == b'\n').count() + 1;
        parse_error(
            path,
            line,
            Some(valid.len() - line_start + 1),
            "not UTF-8 text",
        )
    })?;
    let mut tokens = Tokens::new(text.strip_prefix('\u{feff}').unwrap_or(text));
    let joints = parse_hierarchy(&mut tokens, path)?;
    let in_file = |e: Error| Error::invalid(path.display().to_string(), e.to_string());
    let skeleton = Skeleton::new(joints).map_err(in_file)?;
    let (fps, frames) = parse_motion(tokens, skeleton.num_channels(), path)?;
    Motion::new(Arc::new(skeleton), fps, frames).map_err(in_file)
}

/// BVH text of a motion whose skeleton has only Position/Rotation channels (error otherwise — e.g.
/// exp-map skeletons must be converted first), with enough decimals (at least 6) that loading it
/// back is lossless to 1e-5.
///
/// Each number is written with the shortest digits that read back to exactly the same `f64`,
/// padded to 6 decimals, so a loaded file round-trips exactly and still looks like the usual
/// `%.6f` output. Joints are written depth-first (children in index order), which is the order
/// [`parse_bvh`] returns; a skeleton stored in another parents-first order has its frame columns
/// permuted to match.
pub fn to_bvh_string(motion: &Motion) -> Result<String> {
    check_writable(motion)?;
    let mut out = String::new();
    write_bvh(&mut out, motion).map_err(|_| Error::invalid("BVH output", "formatting failed"))?;
    Ok(out)
}

/// Writes atomically: to a temporary file in the same folder, then rename.
pub fn save_bvh(motion: &Motion, path: impl AsRef<Path>) -> Result<()> {
    write_atomically(path.as_ref(), to_bvh_string(motion)?.as_bytes())
}
