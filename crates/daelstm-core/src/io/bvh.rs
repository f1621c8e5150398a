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
        parse_error(path, line, Some(valid.len() - line_start + 1), "not UTF-8 text")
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

impl Token<'_> {
    fn is(&self, keyword: &str) -> bool {
        self.text.eq_ignore_ascii_case(keyword)
    }

    fn unexpected(&self, path: &Path, expected: &str) -> Error {
        let found = shown(self.text);
        parse_error(path, self.line, Some(self.column), format!("expected {expected}, found `{found}`"))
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
        Tokens { lines: text.lines().enumerate(), line_no: 0, words: Vec::new().into_iter() }
    }

    fn next(&mut self) -> Option<Token<'a>> {
        loop {
            if let Some((column, text)) = self.words.next() {
                return Some(Token { text, line: self.line_no, column });
            }
            let (i, line) = self.lines.next()?;
            self.line_no = i + 1;
            self.words = words(line).collect::<Vec<_>>().into_iter();
        }
    }

    /// The next word, or an error saying the file ended where `expected` should be.
    fn expect(&mut self, path: &Path, expected: &str) -> Result<Token<'a>> {
        self.next().ok_or_else(|| self.eof(path, format!("expected {expected}")))
    }

    fn eof(&self, path: &Path, message: String) -> Error {
        parse_error(path, self.line_no.max(1), None, format!("unexpected end of file: {message}"))
    }
}

/// The words of one line with their 1-based columns. BVH separators are ASCII (a stray `\r` of a
/// mixed-line-ending file included), each one byte, which keeps the column arithmetic simple.
fn words(line: &str) -> impl Iterator<Item = (usize, &str)> {
    let mut column = 1;
    line.split(|c: char| c.is_ascii_whitespace()).filter_map(move |word| {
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
        None => return Err(parse_error(path, 1, None, "empty file: expected `HIERARCHY`")),
    }
    let mut joints: Vec<Joint> = Vec::new();
    loop {
        let t = tokens.expect(path, if joints.is_empty() { "`ROOT`" } else { "`MOTION`" })?;
        if t.is("MOTION") && !joints.is_empty() {
            return Ok(joints);
        }
        if !t.is("ROOT") {
            return Err(t.unexpected(path, if joints.is_empty() { "`ROOT`" } else { "`ROOT` or `MOTION`" }));
        }
        let mut stack = vec![open_joint(tokens, path, &mut joints, None)?];
        while let Some(top) = stack.last_mut() {
            let name = joints[top.joint].name.clone();
            let Some(t) = tokens.next() else {
                let line = top.line;
                return Err(tokens.eof(path, format!("joint `{name}` (line {line}) is not closed")));
            };
            let duplicate = |what: &str| {
                let message = format!("second {what} in joint `{name}`");
                parse_error(path, t.line, Some(t.column), message)
            };
            match t.text.to_ascii_uppercase().as_str() {
                "OFFSET" if top.has_offset => return Err(duplicate("OFFSET")),
                "OFFSET" => {
                    joints[top.joint].offset = parse_vec3(tokens, path)?;
                    top.has_offset = true;
                }
                "CHANNELS" if top.has_channels => return Err(duplicate("CHANNELS")),
                "CHANNELS" => {
                    let count = tokens.expect(path, "the number of channels")?;
                    let n: usize =
                        count.text.parse().map_err(|_| count.unexpected(path, "the number of channels"))?;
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
                    let message = format!("joint `{name}` (line {}) has no OFFSET", top.line);
                    return Err(parse_error(path, t.line, Some(t.column), message));
                }
                "}" => {
                    stack.pop();
                }
                _ => {
                    let expected = format!("`OFFSET`, `CHANNELS`, `JOINT`, `End Site` or `}}` in joint `{name}`");
                    return Err(t.unexpected(path, &expected));
                }
            }
        }
    }
}

/// Reads `<name> {` after `ROOT` or `JOINT` and appends the joint.
fn open_joint(tokens: &mut Tokens<'_>, path: &Path, joints: &mut Vec<Joint>, parent: Option<usize>) -> Result<Open> {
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
    Ok(Open { joint: joints.len() - 1, line: name.line, has_offset: false, has_channels: false })
}

fn parse_vec3(tokens: &mut Tokens<'_>, path: &Path) -> Result<DVec3> {
    let mut v = [0.0; 3];
    for (value, what) in v.iter_mut().zip(["the x offset", "the y offset", "the z offset"]) {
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
fn parse_motion(mut tokens: Tokens<'_>, channels: usize, path: &Path) -> Result<(f64, Array2<f64>)> {
    if let Some((column, text)) = tokens.words.next() {
        let t = Token { text, line: tokens.line_no, column };
        return Err(t.unexpected(path, "the end of the line after `MOTION`"));
    }
    let end = tokens.line_no;
    let mut lines = tokens.lines.map(|(i, l)| (i + 1, l)).filter(|(_, l)| !l.trim().is_empty());

    let mut header = |keywords: &[&str], what: &str| {
        let expected = format!("`{}: <{what}>`", keywords.join(" "));
        let (line, text) = lines.next().ok_or_else(|| {
            parse_error(path, end, None, format!("unexpected end of file: expected {expected}"))
        })?;
        let (column, value) = after_keywords(text, keywords).ok_or_else(|| {
            parse_error(path, line, Some(1), format!("expected {expected}, found `{}`", shown(text.trim())))
        })?;
        Ok::<_, Error>(Token { text: value, line, column })
    };
    let count = header(&["Frames"], "count")?;
    let num_frames: usize = count.text.parse().map_err(|_| count.unexpected(path, "the number of frames"))?;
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
            match word.parse::<f64>() {
                Ok(v) if v.is_finite() => values.push(v),
                Ok(_) => {
                    let t = Token { text: word, line, column };
                    let what = format!("frame {frame}, value {}", values.len() - before + 1);
                    return Err(not_finite(path, &t, &what));
                }
                Err(_) => {
                    let t = Token { text: word, line, column };
                    return Err(t.unexpected(path, &format!("a number (frame {frame})")));
                }
            }
        }
        let got = values.len() - before;
        if got != channels {
            let last = lines.clone().next().is_none();
            let hint = if last && frame < num_frames { "; the file looks truncated" } else { "" };
            let message = format!("frame {frame} has {got} values, expected {channels} (one per channel){hint}");
            return Err(Error::invalid(at(path, line, None), message));
        }
        frame += 1;
    }
    if frame != num_frames {
        let hint = if frame < num_frames { "; the file looks truncated" } else { "" };
        let message = format!("`Frames: {num_frames}` but {frame} frames follow{hint}");
        return Err(Error::invalid(at(path, count.line, Some(count.column)), message));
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
    let half_digit = 0.5 * 10f64.powi(exponent.saturating_sub(i32::try_from(decimals).unwrap_or(i32::MAX)));
    let prints_as_text = |k: f64| k >= 1.0 && (1.0 / k - seconds).abs() <= half_digit * (1.0 + 1e-9);
    if prints_as_text(n) && !prints_as_text(n - 1.0) && !prints_as_text(n + 1.0) { n } else { raw }
}

fn parse_error(path: &Path, line: usize, column: Option<usize>, message: impl Into<String>) -> Error {
    Error::Parse { path: path.to_path_buf(), line, column, message: message.into() }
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

fn check_writable(motion: &Motion) -> Result<()> {
    let skeleton = &motion.skeleton;
    if !(motion.fps.is_finite() && motion.fps > 0.0) {
        return Err(Error::invalid("BVH output", format!("frame rate {} is not positive", motion.fps)));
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
        if joint.name.is_empty() || joint.name.contains(|c: char| c.is_whitespace() || c == '{' || c == '}') {
            return Err(Error::invalid(context(), "a BVH joint name must be one word without braces"));
        }
        if joint.channels.iter().any(|c| matches!(c, Channel::ExpMap(_))) {
            return Err(Error::invalid(context(), "has exp-map channels: convert the motion to Euler angles first"));
        }
        if !joint.offset.is_finite() || joint.end_site.is_some_and(|e| !e.is_finite()) {
            return Err(Error::invalid(context(), "has a non-finite offset"));
        }
    }
    if let Some(((t, c), v)) = motion.frames.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(Error::invalid("BVH output", format!("frame {t}, channel {c} is {v}")));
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
        let (ind, keyword) = (tabs(depth), if joint.parent.is_none() { "ROOT" } else { "JOINT" });
        write!(out, "{ind}{keyword} {}\n{ind}{{\n{ind}\tOFFSET ", joint.name)?;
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
    let columns: Vec<usize> = order.iter().flat_map(|&(j, _)| skeleton.channel_range(j)).collect();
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
