//! BVH (Biovision Hierarchy) files: [`load_bvh`] and [`parse_bvh`] read one into a [`Motion`];
//! [`to_bvh_string`] and [`save_bvh`] write one.
//!
//! The reader is our own, not `bvh_anim`'s: bvh_anim 0.4 keeps offsets and values as `f32`, panics
//! on some malformed hierarchies (`ROOT` without a name, no `HIERARCHY` keyword), silently drops a
//! leaf joint that has no `End Site`, accepts `nan`, reports 0-based line numbers and pools all
//! MOTION values, so a short frame cannot be located. Its writer cannot be fed our data either (its
//! `Builder::build` ignores the joints). The tests keep it as an independent reader: it must agree
//! with us on the real files and read back what we write.

use std::fmt::{self, Write as _};
use std::path::Path;
use std::sync::Arc;

use glam::DVec3;
use ndarray::Array2;

use crate::error::{Error, Result};
use crate::io::write_atomically;
use crate::motion::Motion;
use crate::skeleton::{Axis, Channel, Joint, Skeleton};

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

// ---------------------------------------------------------------------------------------------
// Reading

/// A whitespace-separated word with its 1-based line and (byte) column.
struct Token<'a> {
    text: &'a str,
    line: usize,
    column: usize,
}

impl<'a> Token<'a> {
    fn new(text: &'a str, line: usize, column: usize) -> Self {
        Token { text, line, column }
    }

    fn is(&self, keyword: &str) -> bool {
        self.text.eq_ignore_ascii_case(keyword)
    }

    /// An [`Error::Parse`] at this word.
    fn error(&self, path: &Path, message: String) -> Error {
        parse_error(path, self.line, Some(self.column), message)
    }

    fn unexpected(&self, path: &Path, expected: &str) -> Error {
        self.error(
            path,
            format!("expected {expected}, found `{}`", shown(self.text)),
        )
    }
}

/// The words of the text, across lines. The hierarchy is free-form (`JOINT A {` on one line is
/// as good as three lines), but MOTION is line-based, so after `MOTION` the rest goes on by lines.
struct Tokens<'a> {
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    line_no: usize,
    words: std::vec::IntoIter<(usize, &'a str)>,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        Tokens {
            lines: text.lines().enumerate(),
            line_no: 0,
            words: Vec::new().into_iter(),
        }
    }

    fn next(&mut self) -> Option<Token<'a>> {
        loop {
            if let Some((column, text)) = self.words.next() {
                return Some(Token::new(text, self.line_no, column));
            }
            let (i, line) = self.lines.next()?;
            self.line_no = i + 1;
            self.words = words(line).collect::<Vec<_>>().into_iter();
        }
    }

    /// The next word, or an error saying the file ended where `expected` should be.
    fn expect(&mut self, path: &Path, expected: &str) -> Result<Token<'a>> {
        self.next()
            .ok_or_else(|| self.eof(path, format!("expected {expected}")))
    }

    fn eof(&self, path: &Path, message: String) -> Error {
        let message = format!("unexpected end of file: {message}");
        parse_error(path, self.line_no.max(1), None, message)
    }
}

/// The words of one line with their 1-based columns. BVH separators are ASCII (a stray `\r` of a
/// mixed-line-ending file included), each one byte, which keeps the column arithmetic simple.
fn words(line: &str) -> impl Iterator<Item = (usize, &str)> {
    let mut column = 1;
    line.split(|c: char| c.is_ascii_whitespace())
        .filter_map(move |word| {
            let at = column;
            column += word.len() + 1;
            (!word.is_empty()).then_some((at, word))
        })
}

/// A joint whose `{` is open, and what its block has had so far.
struct Open {
    joint: usize,
    line: usize,
    has_offset: bool,
    has_channels: bool,
}

/// Reads `HIERARCHY` up to and including the `MOTION` keyword. An explicit stack rather than
/// recursion, so that no nesting depth in a file can overflow ours.
fn parse_hierarchy(tokens: &mut Tokens<'_>, path: &Path) -> Result<Vec<Joint>> {
    match tokens.next() {
        Some(t) if t.is("HIERARCHY") => {}
        Some(t) => return Err(t.unexpected(path, "`HIERARCHY`")),
        None => {
            return Err(parse_error(
                path,
                1,
                None,
                "empty file: expected `HIERARCHY`",
            ));
        }
    }
    let mut joints: Vec<Joint> = Vec::new();
    loop {
        let expected = if joints.is_empty() {
            "`ROOT`"
        } else {
            "`ROOT` or `MOTION`"
        };
        let t = tokens.expect(path, expected)?;
        if t.is("MOTION") && !joints.is_empty() {
            return Ok(joints);
        }
        if !t.is("ROOT") {
            return Err(t.unexpected(path, expected));
        }
        let mut stack = vec![open_joint(tokens, path, &mut joints, None)?];
        while let Some(top) = stack.last_mut() {
            let name = joints[top.joint].name.clone();
            let Some(t) = tokens.next() else {
                let line = top.line;
                return Err(tokens.eof(path, format!("joint `{name}` (line {line}) is not closed")));
            };
            let duplicate = |what: &str| t.error(path, format!("second {what} in joint `{name}`"));
            match t.text.to_ascii_uppercase().as_str() {
                "OFFSET" if top.has_offset => return Err(duplicate("OFFSET")),
                "OFFSET" => {
                    joints[top.joint].offset = parse_vec3(tokens, path)?;
                    top.has_offset = true;
                }
                "CHANNELS" if top.has_channels => return Err(duplicate("CHANNELS")),
                "CHANNELS" => {
                    let count = tokens.expect(path, "the number of channels")?;
                    let n: usize = count
                        .text
                        .parse()
                        .map_err(|_| count.unexpected(path, "the number of channels"))?;
                    let channels = (0..n)
                        .map(|_| parse_channel(&tokens.expect(path, "a channel name")?, path))
                        .collect::<Result<_>>()?;
                    joints[top.joint].channels = channels;
                    top.has_channels = true;
                }
                "JOINT" => {
                    let parent = top.joint;
                    let open = open_joint(tokens, path, &mut joints, Some(parent))?;
                    stack.push(open);
                }
                "END" => {
                    if joints[top.joint].end_site.is_some() {
                        return Err(duplicate("End Site"));
                    }
                    let joint = top.joint;
                    for keyword in ["Site", "{", "OFFSET"] {
                        let t = tokens.expect(path, &format!("`{keyword}`"))?;
                        if !t.is(keyword) {
                            return Err(t.unexpected(path, &format!("`{keyword}` of `End Site`")));
                        }
                    }
                    joints[joint].end_site = Some(parse_vec3(tokens, path)?);
                    let t = tokens.expect(path, "`}` closing the `End Site`")?;
                    if t.text != "}" {
                        return Err(t.unexpected(path, "`}` closing the `End Site`"));
                    }
                }
                "}" if !top.has_offset => {
                    let line = top.line;
                    return Err(
                        t.error(path, format!("joint `{name}` (line {line}) has no OFFSET"))
                    );
                }
                "}" => {
                    stack.pop();
                }
                _ => {
                    let expected = format!(
                        "`OFFSET`, `CHANNELS`, `JOINT`, `End Site` or `}}` in joint `{name}`"
                    );
                    return Err(t.unexpected(path, &expected));
                }
            }
        }
    }
}

/// Reads `<name> {` after `ROOT` or `JOINT` and appends the joint.
fn open_joint(
    tokens: &mut Tokens<'_>,
    path: &Path,
    joints: &mut Vec<Joint>,
    parent: Option<usize>,
) -> Result<Open> {
    let name = tokens.expect(path, "a joint name")?;
    if name.text == "{" || name.text == "}" {
        return Err(name.unexpected(path, "a joint name"));
    }
    let brace = tokens.expect(path, "`{`")?;
    if brace.text != "{" {
        return Err(brace.unexpected(path, &format!("`{{` after joint name `{}`", name.text)));
    }
    joints.push(Joint {
        name: name.text.to_string(),
        parent,
        offset: DVec3::ZERO,
        channels: Vec::new(),
        end_site: None,
    });
    let (joint, line) = (joints.len() - 1, name.line);
    Ok(Open {
        joint,
        line,
        has_offset: false,
        has_channels: false,
    })
}

fn parse_vec3(tokens: &mut Tokens<'_>, path: &Path) -> Result<DVec3> {
    let mut v = [0.0; 3];
    for (value, what) in v
        .iter_mut()
        .zip(["the x offset", "the y offset", "the z offset"])
    {
        let t = tokens.expect(path, what)?;
        *value = match t.text.parse::<f64>() {
            Ok(x) if x.is_finite() => x,
            Ok(_) => return Err(not_finite(path, &t, what)),
            Err(_) => return Err(t.unexpected(path, what)),
        };
    }
    Ok(DVec3::from_array(v))
}

fn parse_channel(t: &Token<'_>, path: &Path) -> Result<Channel> {
    use Axis::*;
    Ok(match t.text.to_ascii_lowercase().as_str() {
        "xposition" => Channel::Position(X),
        "yposition" => Channel::Position(Y),
        "zposition" => Channel::Position(Z),
        "xrotation" => Channel::Rotation(X),
        "yrotation" => Channel::Rotation(Y),
        "zrotation" => Channel::Rotation(Z),
        _ => return Err(t.unexpected(path, "a channel name (Xposition ... Zrotation)")),
    })
}

/// Reads what follows `MOTION`: `Frames:`, `Frame Time:` and one line per frame.
fn parse_motion(
    mut tokens: Tokens<'_>,
    channels: usize,
    path: &Path,
) -> Result<(f64, Array2<f64>)> {
    if let Some((column, text)) = tokens.words.next() {
        let t = Token::new(text, tokens.line_no, column);
        return Err(t.unexpected(path, "the end of the line after `MOTION`"));
    }
    let end = tokens.line_no;
    let mut lines = tokens
        .lines
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.trim().is_empty());

    let mut header = |keywords: &[&str], what: &str| {
        let expected = format!("`{}: <{what}>`", keywords.join(" "));
        let (line, text) = lines.next().ok_or_else(|| {
            parse_error(
                path,
                end,
                None,
                format!("unexpected end of file: expected {expected}"),
            )
        })?;
        let (column, value) = after_keywords(text, keywords)
            .ok_or_else(|| Token::new(text.trim(), line, 1).unexpected(path, &expected))?;
        Ok::<_, Error>(Token::new(value, line, column))
    };
    let count = header(&["Frames"], "count")?;
    let num_frames: usize = count
        .text
        .parse()
        .map_err(|_| count.unexpected(path, "the number of frames"))?;
    let time = header(&["Frame", "Time"], "seconds")?;
    let seconds = match time.text.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => s,
        _ => return Err(time.unexpected(path, "a positive frame time in seconds")),
    };

    let mut values = Vec::new();
    let mut frame = 0;
    while let Some((line, text)) = lines.next() {
        let before = values.len();
        for (column, word) in words(text) {
            let t = || Token::new(word, line, column);
            match word.parse::<f64>() {
                Ok(v) if v.is_finite() => values.push(v),
                Ok(_) => {
                    let what = format!("frame {frame}, value {}", values.len() - before + 1);
                    return Err(not_finite(path, &t(), &what));
                }
                Err(_) => return Err(t().unexpected(path, &format!("a number (frame {frame})"))),
            }
        }
        let got = values.len() - before;
        if got != channels {
            let last = lines.clone().next().is_none();
            let hint = if last && frame < num_frames {
                "; the file looks truncated"
            } else {
                ""
            };
            let message = format!(
                "frame {frame} has {got} values, expected {channels} (one per channel){hint}"
            );
            return Err(Error::invalid(at(path, line, None), message));
        }
        frame += 1;
    }
    if frame != num_frames {
        let hint = if frame < num_frames {
            "; the file looks truncated"
        } else {
            ""
        };
        let message = format!("`Frames: {num_frames}` but {frame} frames follow{hint}");
        return Err(Error::invalid(
            at(path, count.line, Some(count.column)),
            message,
        ));
    }
    let frames = Array2::from_shape_vec((frame, channels), values)
        .map_err(|e| Error::invalid(path.display().to_string(), e.to_string()))?;
    Ok((fps_from_frame_time(seconds, time.text), frames))
}

/// The value after `keywords` and a colon (`Frames: 120`, `Frame Time:\t.0083333`), keywords
/// matched case-insensitively and spaces optional, with its column.
fn after_keywords<'a>(line: &'a str, keywords: &[&str]) -> Option<(usize, &'a str)> {
    let line = line.trim_end();
    let mut rest = line;
    for keyword in keywords.iter().chain(&[":"]) {
        rest = rest.trim_start();
        if !rest.get(..keyword.len())?.eq_ignore_ascii_case(keyword) {
            return None;
        }
        rest = rest.get(keyword.len()..)?;
    }
    let rest = rest.trim_start();
    Some((line.len() - rest.len() + 1, rest))
}

/// Frames per second of a `Frame Time` of `seconds`, printed as `text`.
///
/// Exporters print `1/fps` rounded to a few decimals, so `1/seconds` is an integer rate plus
/// rounding noise that can exceed 1e-3 (CMU's scaled files say `0.008333`: 120.0048 fps). So the
/// rate is an integer when it is within 1e-3 of one, or when exactly one integer rate's frame time
/// rounds to the printed digits; otherwise it is the raw `1/seconds` (`0.03` could be 32 or 33 fps).
fn fps_from_frame_time(seconds: f64, text: &str) -> f64 {
    let raw = 1.0 / seconds;
    let n = raw.round();
    if n >= 1.0 && (raw - n).abs() <= 1e-3 {
        return n;
    }
    let (mantissa, exponent) = match text.split_once(['e', 'E']) {
        Some((m, e)) => (m, e.parse::<i32>().unwrap_or(0)),
        None => (text, 0),
    };
    let decimals = mantissa.split_once('.').map_or(0, |(_, d)| d.len());
    let half_digit =
        0.5 * 10f64.powi(exponent.saturating_sub(i32::try_from(decimals).unwrap_or(i32::MAX)));
    let prints_as_text =
        |k: f64| k >= 1.0 && (1.0 / k - seconds).abs() <= half_digit * (1.0 + 1e-9);
    if prints_as_text(n) && !prints_as_text(n - 1.0) && !prints_as_text(n + 1.0) {
        n
    } else {
        raw
    }
}

fn parse_error(
    path: &Path,
    line: usize,
    column: Option<usize>,
    message: impl Into<String>,
) -> Error {
    Error::Parse {
        path: path.to_path_buf(),
        line,
        column,
        message: message.into(),
    }
}

fn not_finite(path: &Path, t: &Token<'_>, what: &str) -> Error {
    let message = format!("{what} is `{}`, not a finite number", shown(t.text));
    Error::invalid(at(path, t.line, Some(t.column)), message)
}

/// `path:line[:column]`, the context of an [`Error::Invalid`] found at a place in a file.
fn at(path: &Path, line: usize, column: Option<usize>) -> String {
    match column {
        Some(c) => format!("{}:{line}:{c}", path.display()),
        None => format!("{}:{line}", path.display()),
    }
}

/// A word of the input as quoted in an error: a binary file can have megabyte-long "words".
fn shown(text: &str) -> String {
    match text.char_indices().nth(40) {
        Some((i, _)) => format!("{}...", text.get(..i).unwrap_or_default()),
        None => text.to_string(),
    }
}

// ---------------------------------------------------------------------------------------------
// Writing

/// Errors for what BVH cannot hold, so that the writer itself cannot fail.
fn check_writable(motion: &Motion) -> Result<()> {
    let skeleton = &motion.skeleton;
    if !(motion.fps.is_finite() && motion.fps > 0.0) {
        return Err(Error::invalid(
            "BVH output",
            format!("frame rate {} is not positive", motion.fps),
        ));
    }
    if motion.frames.ncols() != skeleton.num_channels() {
        let message = format!(
            "frames have {} columns but the skeleton has {} channels",
            motion.frames.ncols(),
            skeleton.num_channels()
        );
        return Err(Error::invalid("BVH output", message));
    }
    for joint in skeleton.joints() {
        let context = || format!("BVH output, joint `{}`", joint.name);
        if joint.name.is_empty()
            || joint
                .name
                .contains(|c: char| c.is_whitespace() || c == '{' || c == '}')
        {
            return Err(Error::invalid(
                context(),
                "a BVH joint name must be one word without braces",
            ));
        }
        if joint
            .channels
            .iter()
            .any(|c| matches!(c, Channel::ExpMap(_)))
        {
            return Err(Error::invalid(
                context(),
                "has exp-map channels: convert the motion to Euler angles first",
            ));
        }
        if !joint.offset.is_finite() || joint.end_site.is_some_and(|e| !e.is_finite()) {
            return Err(Error::invalid(context(), "has a non-finite offset"));
        }
    }
    if let Some(((t, c), v)) = motion.frames.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(Error::invalid(
            "BVH output",
            format!("frame {t}, channel {c} is {v}"),
        ));
    }
    Ok(())
}

/// Joint indices in depth-first order (children in index order), with their depth.
fn depth_first(skeleton: &Skeleton) -> Vec<(usize, usize)> {
    let joints = skeleton.joints();
    let mut children = vec![Vec::new(); joints.len()];
    let mut stack = Vec::new();
    // Walking backwards leaves roots and children on their lists in reverse, so popping yields
    // them in index order.
    for (i, joint) in joints.iter().enumerate().rev() {
        match joint.parent {
            Some(p) => children[p].push(i),
            None => stack.push((i, 0)),
        }
    }
    let mut order = Vec::with_capacity(joints.len());
    while let Some((j, depth)) = stack.pop() {
        order.push((j, depth));
        stack.extend(children[j].iter().map(|&c| (c, depth + 1)));
    }
    order
}

/// The BVH text of a motion that passed [`check_writable`].
fn write_bvh(out: &mut String, motion: &Motion) -> fmt::Result {
    let skeleton = &*motion.skeleton;
    let order = depth_first(skeleton);
    let tabs = |n: usize| "\t".repeat(n);
    out.push_str("HIERARCHY\n");
    let mut open = 0;
    for &(j, depth) in &order {
        for d in (depth..open).rev() {
            writeln!(out, "{}}}", tabs(d))?;
        }
        open = depth + 1;
        let joint = &skeleton.joints()[j];
        let ind = tabs(depth);
        let keyword = if joint.parent.is_none() {
            "ROOT"
        } else {
            "JOINT"
        };
        write!(
            out,
            "{ind}{keyword} {}\n{ind}{{\n{ind}\tOFFSET ",
            joint.name
        )?;
        push_vec3(out, joint.offset)?;
        write!(out, "{ind}\tCHANNELS {}", joint.channels.len())?;
        for channel in &joint.channels {
            let (axis, kind) = match channel {
                Channel::Position(a) => (a, "position"),
                Channel::Rotation(a) | Channel::ExpMap(a) => (a, "rotation"),
            };
            write!(out, " {}{kind}", axis.letter())?;
        }
        out.push('\n');
        if let Some(end) = joint.end_site {
            write!(out, "{ind}\tEnd Site\n{ind}\t{{\n{ind}\t\tOFFSET ")?;
            push_vec3(out, end)?;
            writeln!(out, "{ind}\t}}")?;
        }
    }
    for d in (0..open).rev() {
        writeln!(out, "{}}}", tabs(d))?;
    }
    let columns: Vec<usize> = order
        .iter()
        .flat_map(|&(j, _)| skeleton.channel_range(j))
        .collect();
    write!(out, "MOTION\nFrames: {}\nFrame Time: ", motion.num_frames())?;
    push_number(out, 1.0 / motion.fps)?;
    out.push('\n');
    for row in motion.frames.rows() {
        for (k, &c) in columns.iter().enumerate() {
            if k > 0 {
                out.push(' ');
            }
            push_number(out, row[c])?;
        }
        out.push('\n');
    }
    Ok(())
}

fn push_vec3(out: &mut String, v: DVec3) -> fmt::Result {
    for (k, x) in v.to_array().into_iter().enumerate() {
        if k > 0 {
            out.push(' ');
        }
        push_number(out, x)?;
    }
    out.push('\n');
    Ok(())
}

/// Rust's `{}` gives the shortest digits that read back to the same `f64` (never an exponent);
/// padding to 6 decimals only adds zeros.
fn push_number(out: &mut String, v: f64) -> fmt::Result {
    let start = out.len();
    write!(out, "{v}")?;
    let decimals = match out.get(start..).and_then(|s| s.find('.')) {
        Some(dot) => out.len() - start - dot - 1,
        None => {
            out.push('.');
            0
        }
    };
    out.extend(std::iter::repeat_n('0', 6usize.saturating_sub(decimals)));
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;
    use std::time::Instant;

    use ndarray::array;

    use super::*;

    /// Three joints (one `End Site`, one leaf without), ZXY order, CRLF line endings.
    const SAMPLE: &str = "HIERARCHY\r\nROOT Hips\r\n{\r\n\tOFFSET 1.5 -2 0.25\r\n\
        \tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\r\n\
        \tJOINT Chest\r\n\t{\r\n\t\tOFFSET 0 10.125 0\r\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\r\n\
        \t\tEnd Site\r\n\t\t{\r\n\t\t\tOFFSET 0 7.5 -1e-3\r\n\t\t}\r\n\t}\r\n\
        \tJOINT LeftHip\r\n\t{\r\n\t\tOFFSET 3 -4 0\r\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\r\n\t}\r\n\
        }\r\nMOTION\r\nFrames: 2\r\nFrame Time: 0.0333333\r\n\
        0.5 90 -3.25 10 -20 30 1 2 3 -4 5.5e-2 6\r\n\
        -0.5 91 -3 -179.5 0 -0 0.125 0 0 4 5 6\r\n";
    /// 1-based line numbers in `SAMPLE`.
    const FRAMES_LINE: usize = 22;
    const FIRST_FRAME_LINE: usize = 24;

    fn path() -> PathBuf {
        PathBuf::from("sample.bvh")
    }

    fn parse(text: impl AsRef<[u8]>) -> Result<Motion> {
        parse_bvh(text.as_ref(), &path())
    }

    fn err(text: impl AsRef<[u8]>) -> String {
        match parse(text) {
            Ok(_) => panic!("malformed input was accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn sample_parses_to_exact_skeleton_and_values() {
        use Axis::*;
        let m = parse(SAMPLE).unwrap();
        let zxy = vec![
            Channel::Rotation(Z),
            Channel::Rotation(X),
            Channel::Rotation(Y),
        ];
        let root_channels = [
            Channel::Position(X),
            Channel::Position(Y),
            Channel::Position(Z),
        ]
        .into_iter()
        .chain(zxy.clone());
        let expected = vec![
            Joint {
                name: "Hips".into(),
                parent: None,
                offset: DVec3::new(1.5, -2.0, 0.25),
                channels: root_channels.collect(),
                end_site: None,
            },
            Joint {
                name: "Chest".into(),
                parent: Some(0),
                offset: DVec3::new(0.0, 10.125, 0.0),
                channels: zxy.clone(),
                end_site: Some(DVec3::new(0.0, 7.5, -0.001)),
            },
            Joint {
                name: "LeftHip".into(),
                parent: Some(0),
                offset: DVec3::new(3.0, -4.0, 0.0),
                channels: zxy,
                end_site: None,
            },
        ];
        assert_eq!(m.skeleton.joints(), expected.as_slice());
        assert_eq!(m.fps, 30.0);
        let frames = array![
            [
                0.5, 90.0, -3.25, 10.0, -20.0, 30.0, 1.0, 2.0, 3.0, -4.0, 0.055, 6.0
            ],
            [
                -0.5, 91.0, -3.0, -179.5, 0.0, -0.0, 0.125, 0.0, 0.0, 4.0, 5.0, 6.0
            ],
        ];
        assert_eq!(m.frames, frames);

        // Writing then reading gives back exactly the same motion.
        let text = to_bvh_string(&m).unwrap();
        assert!(text.contains("\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0.000000 7.500000 -0.001000\n"), "{text}");
        assert!(
            text.contains(
                "\nFrames: 2\nFrame Time: 0.03333333333333333\n0.500000 90.000000 -3.250000 "
            ),
            "{text}"
        );
        assert_eq!(parse(&text).unwrap(), m);
    }

    #[test]
    fn writer_reorders_non_depth_first_skeletons_and_rejects_exp_maps() {
        use Axis::*;
        let joint = |name: &str, parent, channels: Vec<Channel>| Joint {
            name: name.into(),
            parent,
            offset: DVec3::X,
            channels,
            end_site: None,
        };
        let rot = |a| {
            vec![
                Channel::Rotation(a),
                Channel::Rotation(Y),
                Channel::Rotation(Z),
            ]
        };
        // Parents first but not depth-first: `b` (child of the root) comes between `a` and `a`'s child.
        let skeleton = Skeleton::new(vec![
            joint("root", None, vec![Channel::Position(X)]),
            joint("a", Some(0), rot(X)),
            joint("b", Some(0), rot(X)),
            joint("a_child", Some(1), rot(X)),
        ])
        .unwrap();
        let frames = Array2::from_shape_fn((2, 10), |(t, c)| (10 * t + c) as f64);
        let m = Motion::new(Arc::new(skeleton), 25.0, frames).unwrap();
        let back = parse(to_bvh_string(&m).unwrap()).unwrap();
        let names: Vec<&str> = back
            .skeleton
            .joints()
            .iter()
            .map(|j| j.name.as_str())
            .collect();
        assert_eq!(names, ["root", "a", "a_child", "b"]);
        assert_eq!(
            back.frames.row(1).to_vec(),
            [10., 11., 12., 13., 17., 18., 19., 14., 15., 16.]
        );
        assert_eq!(back.fps, 25.0);

        let err = to_bvh_string(
            &Motion::new(Arc::new(Skeleton::h36m()), 50.0, Array2::zeros((1, 99))).unwrap(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("exp-map channels"), "{err}");
    }

    #[test]
    fn malformed_inputs_give_named_errors_with_lines() {
        let frame = |k: usize| SAMPLE.lines().nth(FIRST_FRAME_LINE - 1 + k).unwrap();
        let l0 = FIRST_FRAME_LINE;

        // Cut in the middle of the last frame.
        let cut = SAMPLE.len() - 8;
        let e = err(&SAMPLE[..cut]);
        assert!(
            e.starts_with(&format!(
                "sample.bvh:{}: frame 1 has 9 values, expected 12",
                l0 + 1
            )),
            "{e}"
        );
        assert!(e.contains("truncated"), "{e}");

        // A frame one value short.
        let short = SAMPLE.replace(" 5.5e-2 6\r\n", " 5.5e-2\r\n");
        let e = err(&short);
        assert!(matches!(parse(&short), Err(Error::Invalid { .. })), "{e}");
        assert_eq!(
            e,
            format!("sample.bvh:{l0}: frame 0 has 11 values, expected 12 (one per channel)")
        );

        // NaN and infinity, with line and column.
        let nan = SAMPLE.replace(" 10 -20 ", " 10 nan ");
        let column = frame(0).find(" -20 ").unwrap() + 2;
        assert_eq!(
            err(&nan),
            format!("sample.bvh:{l0}:{column}: frame 0, value 5 is `nan`, not a finite number")
        );
        let e = err(SAMPLE.replace("0.125 0 0 4", "0.125 0 -inf 4"));
        assert!(
            e.starts_with(&format!("sample.bvh:{}:", l0 + 1)) && e.contains("`-inf`"),
            "{e}"
        );
        let e = err(SAMPLE.replace("OFFSET 3 -4 0", "OFFSET 3 NaN 0"));
        assert!(
            e.starts_with("sample.bvh:17:") && e.contains("the y offset is `NaN`"),
            "{e}"
        );

        // `Frames: 10` over 9 frames.
        let header = SAMPLE.split("Frames: 2").next().unwrap();
        let nine = format!(
            "{header}Frames: 10\r\nFrame Time: 0.0333333\r\n{}",
            format!("{}\r\n", frame(0)).repeat(9)
        );
        assert_eq!(
            err(nine),
            format!(
                "sample.bvh:{FRAMES_LINE}:9: `Frames: 10` but 9 frames follow; the file looks truncated"
            )
        );
        let e = err(SAMPLE.replace("Frames: 2", "Frames: 1"));
        assert_eq!(
            e,
            format!("sample.bvh:{FRAMES_LINE}:9: `Frames: 1` but 2 frames follow")
        );

        // Empty and non-text input.
        assert!(matches!(parse(""), Err(Error::Parse { line: 1, .. })));
        assert_eq!(
            err(" \r\n\n"),
            "sample.bvh:1: empty file: expected `HIERARCHY`"
        );
        assert_eq!(
            err([0xff, 0xfe, 0x00, 0x12, b'\n', 0x80]),
            "sample.bvh:1:1: not UTF-8 text"
        );
        let mut latin1 = SAMPLE.as_bytes().to_vec();
        latin1.splice(33..33, [0xe9]);
        assert_eq!(err(latin1), "sample.bvh:4:9: not UTF-8 text");

        // A missing file is an I/O error naming the path.
        let missing = Path::new("/nonexistent/daelstm/missing.bvh");
        match load_bvh(missing) {
            Err(e @ Error::Io { .. }) => {
                assert!(matches!(&e, Error::Io { path, .. } if path == missing));
                assert!(
                    e.to_string()
                        .starts_with("/nonexistent/daelstm/missing.bvh: "),
                    "{e}"
                );
            }
            other => panic!("expected Error::Io, got {other:?}"),
        }

        // Hierarchy errors, several of which make bvh_anim panic or silently lose joints.
        let cases = [
            (
                SAMPLE.replace("HIERARCHY\r\n", ""),
                "sample.bvh:1:1: expected `HIERARCHY`, found `ROOT`",
            ),
            (
                SAMPLE.replace("ROOT Hips", "ROOT"),
                "sample.bvh:3:1: expected a joint name, found `{`",
            ),
            (
                SAMPLE.replace(
                    "Xrotation Yrotation\r\n\t\tEnd",
                    "Xrotatio Yrotation\r\n\t\tEnd",
                ),
                "sample.bvh:9:24: expected a channel name (Xposition ... Zrotation), found `Xrotatio`",
            ),
            (
                SAMPLE.replace(
                    "CHANNELS 3 Zrotation Xrotation Yrotation\r\n\t\tEnd",
                    "CHANNELS 2 Zrotation Xrotation Yrotation\r\n\t\tEnd",
                ),
                "sample.bvh:9:34: expected `OFFSET`, `CHANNELS`, `JOINT`, `End Site` or `}` in joint `Chest`, found `Yrotation`",
            ),
            (
                SAMPLE.replace("}\r\nMOTION", "}\r\n}\r\nMOTION"),
                "sample.bvh:21:1: expected `ROOT` or `MOTION`, found `}`",
            ),
            (
                SAMPLE[..SAMPLE.find("\tJOINT LeftHip").unwrap()].to_string(),
                "sample.bvh:14: unexpected end of file: joint `Hips` (line 2) is not closed",
            ),
            (
                SAMPLE.replace("\t\tOFFSET 3 -4 0\r\n", ""),
                "sample.bvh:18:2: joint `LeftHip` (line 15) has no OFFSET",
            ),
            (
                SAMPLE.replace("Frame Time: 0.0333333", "Frame Time: 0"),
                "sample.bvh:23:13: expected a positive frame time in seconds, found `0`",
            ),
            (
                SAMPLE.replace("Frames: 2", "Frames 2x"),
                "sample.bvh:22:1: expected `Frames: <count>`, found `Frames 2x`",
            ),
            (
                SAMPLE.replace(
                    "Xposition Yposition Zposition Zrotation",
                    "Xposition Xrotation Zposition Zrotation",
                ),
                "rotation channels must be three distinct Euler axes",
            ),
        ];
        for (text, expected) in cases {
            let e = err(&text);
            assert!(e.contains(expected), "{e}\n  expected: {expected}");
        }
    }

    #[test]
    fn never_panics_on_cut_or_mutated_input() {
        let bytes = SAMPLE.as_bytes();
        for i in 0..=bytes.len() {
            let _ = parse(&bytes[..i]);
            for b in [b'}', b'{', b'\n', b'x', 0xff] {
                let mut mutated = bytes.to_vec();
                mutated[i.min(bytes.len() - 1)] = b;
                let _ = parse(&mutated);
            }
            let mut deleted = bytes.to_vec();
            deleted.remove(i.min(bytes.len() - 1));
            let _ = parse(&deleted);
        }
        let deep = format!(
            "HIERARCHY\nROOT r\n{}",
            "{\nOFFSET 0 0 0\nJOINT j\n".repeat(100_000) + "{\n"
        );
        assert!(err(deep).contains("is not closed"));
    }

    #[test]
    fn frame_rate_snaps_to_the_integer_the_text_was_rounded_from() {
        assert_eq!(fps_from_frame_time(0.0083333, ".0083333"), 120.0);
        assert_eq!(fps_from_frame_time(0.008333, "0.008333"), 120.0);
        assert_eq!(fps_from_frame_time(0.0333333, "0.0333333"), 30.0);
        assert_eq!(fps_from_frame_time(0.0333, "0.0333"), 30.0);
        assert_eq!(fps_from_frame_time(8.333e-3, "8.333e-3"), 120.0);
        assert_eq!(fps_from_frame_time(0.03, "0.03"), 1.0 / 0.03);
        assert_eq!(fps_from_frame_time(0.0125, "0.0125"), 80.0);
        assert_eq!(fps_from_frame_time(2.5, "2.5"), 0.4);
    }

    /// The data folder: `$DAELSTM_DATA`, else `<workspace>/data`.
    fn data_dir() -> PathBuf {
        std::env::var_os("DAELSTM_DATA").map_or_else(
            || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data"),
            PathBuf::from,
        )
    }

    fn bvh_files(dir: &Path) -> Vec<PathBuf> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
            .collect();
        files.sort();
        files
    }

    /// The count on the `Frames:` line, read independently of the parser.
    fn header_frames(text: &[u8]) -> usize {
        let text = std::str::from_utf8(text).unwrap();
        text.lines()
            .find_map(|l| l.trim().strip_prefix("Frames:"))
            .unwrap()
            .trim()
            .parse()
            .unwrap()
    }

    /// bvh_anim (`f32`) reads `text` as the same skeleton and frames as `m`.
    fn agrees_with_bvh_anim(m: &Motion, text: &[u8]) {
        let bvh = bvh_anim::from_bytes(text).unwrap();
        let close = |a: f32, b: f64| (f64::from(a) - b).abs() <= 1e-6 * (1.0 + b.abs());
        let joints: Vec<_> = bvh.joints().collect();
        assert_eq!(joints.len(), m.skeleton.len());
        for (theirs, ours) in joints.iter().map(|j| j.data()).zip(m.skeleton.joints()) {
            assert_eq!(theirs.name().to_string(), ours.name);
            assert_eq!(theirs.parent_index(), ours.parent);
            let channels: Vec<Channel> = theirs
                .channels()
                .iter()
                .map(|c| {
                    let t = c.channel_type();
                    let axis = [Axis::X, Axis::Y, Axis::Z][t.axis() as usize];
                    if t.is_position() {
                        Channel::Position(axis)
                    } else {
                        Channel::Rotation(axis)
                    }
                })
                .collect();
            assert_eq!(channels, ours.channels);
            let o = theirs.offset();
            assert!(
                close(o.x, ours.offset.x) && close(o.y, ours.offset.y) && close(o.z, ours.offset.z)
            );
            assert_eq!(theirs.end_site().is_some(), ours.end_site.is_some());
        }
        assert_eq!(bvh.num_frames(), m.num_frames());
        assert!((bvh.frame_time().as_secs_f64() - 1.0 / m.fps).abs() < 1e-6);
        for (theirs, ours) in bvh.frames().zip(m.frames.rows()) {
            assert!(
                theirs
                    .as_slice()
                    .iter()
                    .zip(ours)
                    .all(|(&a, &b)| close(a, b))
            );
        }
    }

    #[test]
    fn real_files_load_agree_with_bvh_anim_and_round_trip() {
        let root = data_dir();
        let (bandai, cmu) = (root.join("dataset-1/data"), root.join("bvh11-cmu131"));
        if !bandai.is_dir() || !cmu.is_dir() {
            let msg = format!(
                "{} or {} not found; run scripts/fetch-data.sh",
                bandai.display(),
                cmu.display()
            );
            // scripts/test sets this whenever it unpacked the archives: then absence is a failure.
            assert!(std::env::var_os("DAELSTM_REQUIRE_DATA").is_none(), "{msg}");
            eprintln!("SKIPPED: {msg}");
            return;
        }
        let tmp = std::env::temp_dir().join(format!("daelstm-bvh-test-{}", std::process::id()));
        std::fs::create_dir_all(&tmp).unwrap();
        let start = Instant::now();
        let mut frames = 0;
        for (dir, min_files, joints, fps) in [(&bandai, 174, 22, 30.0), (&cmu, 6, 31, 120.0)] {
            let files = bvh_files(dir);
            assert!(
                files.len() >= min_files,
                "{} has {} BVH files",
                dir.display(),
                files.len()
            );
            for file in &files {
                let text = std::fs::read(file).unwrap();
                let m = parse_bvh(&text, file).unwrap_or_else(|e| panic!("{e}"));
                let name = file.display();
                assert_eq!(m.skeleton.len(), joints, "{name}");
                assert_eq!(m.fps, fps, "{name}");
                assert_eq!(m.num_frames(), header_frames(&text), "{name}");
                frames += m.num_frames();
                let (first, rest) = m.skeleton.joints().split_first().unwrap();
                assert_eq!(first.channels.len(), 6, "{name}");
                assert!(
                    rest.iter()
                        .all(|j| j.channels.len() == if dir == &bandai { 6 } else { 3 }),
                    "{name}"
                );
                if dir == &bandai {
                    // Below the Hips, Bandai's position channels just repeat the bone offsets.
                    for j in 2..m.skeleton.len() {
                        let [x, y, z] = m.skeleton.position_columns(j).map(Option::unwrap);
                        let offset = m.skeleton.joints()[j].offset;
                        let drift =
                            m.frames.rows().into_iter().map(|r| {
                                (DVec3::new(r[x], r[y], r[z]) - offset).abs().max_element()
                            });
                        assert!(drift.fold(0.0, f64::max) < 1e-4, "{name} joint {j}");
                    }
                }
                agrees_with_bvh_anim(&m, &text);

                let copy = tmp.join(file.file_name().unwrap());
                save_bvh(&m, &copy).unwrap();
                assert_eq!(load_bvh(&copy).unwrap(), m, "{name}: round trip");
                agrees_with_bvh_anim(&m, &std::fs::read(&copy).unwrap());
                std::fs::remove_file(&copy).unwrap();
            }
        }
        std::fs::remove_dir(&tmp).unwrap();
        eprintln!(
            "{frames} frames loaded, checked and round-tripped in {:.2?}",
            start.elapsed()
        );
    }
}
