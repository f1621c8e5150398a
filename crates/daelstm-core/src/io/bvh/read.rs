//! Reading: the HIERARCHY and MOTION sections of BVH text parsed into joints and frames.

use std::path::Path;

use glam::DVec3;
use ndarray::Array2;

use super::lex::{Token, Tokens, parse_error, shown, words};
use crate::error::{Error, Result};
use crate::skeleton::{Axis, Channel, Joint};

/// A joint whose `{` is open, and what its block has had so far.
struct Open {
    joint: usize,
    line: usize,
    has_offset: bool,
    has_channels: bool,
}

/// Reads `HIERARCHY` up to and including the `MOTION` keyword. An explicit stack rather than
/// recursion, so that no nesting depth in a file can overflow ours.
pub(super) fn parse_hierarchy(tokens: &mut Tokens<'_>, path: &Path) -> Result<Vec<Joint>> {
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
pub(super) fn parse_motion(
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
pub(super) fn fps_from_frame_time(seconds: f64, text: &str) -> f64 {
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
