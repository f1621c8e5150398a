//! Writing: a `Motion` as BVH text.

use std::fmt::{self, Write as _};

use glam::DVec3;

use crate::error::{Error, Result};
use crate::motion::Motion;
use crate::skeleton::{Channel, Skeleton};

/// Errors for what BVH cannot hold, so that the writer itself cannot fail.
pub(super) fn check_writable(motion: &Motion) -> Result<()> {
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
pub(super) fn write_bvh(out: &mut String, motion: &Motion) -> fmt::Result {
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
