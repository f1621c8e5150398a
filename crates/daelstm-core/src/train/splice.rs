//! Joined takes for a steerable model: the start of one take, then another from the frame whose
//! pose and motion match best, cross-faded, as a motion graph joins clips.
//!
//! Each take keeps one pace, so a model trained on whole takes reads its pace from the seed's
//! style and barely answers its speed control. A joined take changes pace in mid-window, and
//! its controls, read again across the join, announce the change half a second early.

use ndarray::{Array2, ArrayView2, s};

use crate::dataset::numpy_random::RandomState;
use crate::skeleton::Skeleton;
use crate::steering::Steering;

/// Seconds of each take on either side of the join.
pub const PART_S: f64 = 2.0;
/// Seconds over which the first take fades into the second.
pub const BLEND_S: f64 = 0.5;
/// How much a frame-to-frame change counts against a pose difference when matching frames.
const MOTION_WEIGHT: f64 = 4.0;

/// Joined takes for a `share` of `takes` (encoded by `steering`, controls last), drawn with
/// `seed`: [`PART_S`] of the take up to a frame, then another take from its best-matching frame.
/// Pairs too short for two parts are skipped.
pub fn joined(
    steering: &Steering,
    skeleton: &Skeleton,
    takes: &[Array2<f64>],
    share: f64,
    seed: u32,
) -> Vec<Array2<f64>> {
    let part = (PART_S * steering.fps).round() as usize;
    let blend = ((BLEND_S * steering.fps).round() as usize).max(1);
    let angles = skeleton.euler_columns();
    let mut rng = RandomState::new(seed);
    let mut out = Vec::new();
    if takes.len() < 2 || share <= 0.0 {
        return out;
    }
    let limit: f64 = std::env::var("DAELSTM_STRAIGHT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000.0);
    let straight: Vec<usize> = (0..takes.len())
        .filter(|&k| {
            let (facing, _) = Steering::path(skeleton, takes[k].view());
            facing.iter().all(|f| f.abs().to_degrees() < limit)
        })
        .collect();
    if straight.len() < 2 {
        return out;
    }
    for (i, &a) in straight.iter().enumerate() {
        // Any other take, so that the pace and style change.
        let mut b = rng.randint(0, straight.len() as i64 - 1) as usize;
        if rng.random_sample() >= share {
            continue;
        }
        b += (b >= i) as usize;
        let (first, b) = (&takes[a], straight[b]);
        if let Some(mut take) = join(first.view(), takes[b].view(), &angles, part, blend) {
            steering.recontrol(skeleton, &mut take);
            out.push(take);
        }
    }
    out
}

/// `a` up to its frame `i`, faded over `blend` frames into `b` from its frame `j`, then `b`:
/// `part` frames on either side, at the `(i, j)` whose poses and motions differ least.
fn join(
    a: ArrayView2<f64>,
    b: ArrayView2<f64>,
    angles: &[usize],
    part: usize,
    blend: usize,
) -> Option<Array2<f64>> {
    let (na, nb) = (a.nrows(), b.nrows());
    if na < part + blend + 1 || nb < part + blend + 1 {
        return None;
    }
    let difference = |i: usize, j: usize| -> f64 {
        angles
            .iter()
            .map(|&c| {
                let pose = turn(b[[j, c]] - a[[i, c]]);
                let motion = turn((b[[j + 1, c]] - b[[j, c]]) - (a[[i + 1, c]] - a[[i, c]]));
                pose * pose + MOTION_WEIGHT * motion * motion
            })
            .sum()
    };
    let (mut best, mut at) = (f64::INFINITY, (0, 0));
    for i in part..na - blend {
        for j in 0..nb - blend - part {
            let d = difference(i, j);
            if d < best {
                (best, at) = (d, (i, j));
            }
        }
    }
    let (i, j) = at;
    let width = a.ncols();
    let mut out = Array2::zeros((2 * part + blend, width));
    out.slice_mut(s![..part, ..])
        .assign(&a.slice(s![i - part..i, ..]));
    for k in 0..blend {
        let w = (k + 1) as f64 / (blend + 1) as f64;
        let mut row = out.row_mut(part + k);
        row.assign(&a.row(i + k));
        for c in 0..width {
            let gap = b[[j + k, c]] - a[[i + k, c]];
            let gap = if angles.contains(&c) { turn(gap) } else { gap };
            row[c] += w * gap;
        }
    }
    out.slice_mut(s![part + blend.., ..])
        .assign(&b.slice(s![j + blend..j + blend + part, ..]));
    Some(out)
}

/// An angle difference in degrees taken into `(-180, 180]`.
fn turn(degrees: f64) -> f64 {
    let d = degrees.rem_euclid(360.0);
    if d > 180.0 { d - 360.0 } else { d }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::bvh::load_bvh;
    use crate::steering::CONTROL_WIDTH;

    fn walk() -> crate::motion::Motion {
        load_bvh(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/bandai2/dataset-2_walk_normal_008.bvh"
        ))
        .unwrap()
    }

    /// A take joined to itself played from a later frame matches where the frames are the
    /// same, so the joined take is a stretch of the take itself, controls included.
    #[test]
    fn a_take_joins_itself_without_a_seam() {
        let m = walk();
        let (sk, frames) = (&*m.skeleton, m.frames.view());
        let steering = Steering::new(sk, m.fps, frames).unwrap();
        let take = steering.encode(sk, frames);
        let later = take.slice(s![37.., ..]).to_owned();
        let joined = joined(&steering, sk, &[take.clone(), later], 1.0, 1);
        let first = &joined[0];
        let n = first.nrows();
        assert_eq!(n, 2 * 60 + 15);
        // Where in the take the joined one starts: its first frame, found by value.
        let same =
            |a: ArrayView2<f64>, b: ArrayView2<f64>| (&a - &b).iter().all(|d| d.abs() < 1e-6);
        let width = sk.num_channels();
        let start = (0..take.nrows() - n)
            .find(|&k| {
                same(
                    take.slice(s![k..k + 1, ..width]),
                    first.slice(s![..1, ..width]),
                )
            })
            .expect("the joined take starts at a frame of the take");
        assert!(same(
            take.slice(s![start..start + n, ..width]),
            first.slice(s![.., ..width])
        ));
        // Its controls too, but for the last half second, which reads less of the future.
        let told = n - steering.horizon;
        assert!(same(
            take.slice(s![start..start + told, ..]),
            first.slice(s![..told, ..])
        ));
    }

    /// Joined to a copy played twice as fast, the take's speed control doubles at the join.
    #[test]
    fn a_join_into_a_faster_take_doubles_the_speed_asked() {
        let m = walk();
        let (sk, frames) = (&*m.skeleton, m.frames.view());
        let steering = Steering::new(sk, m.fps, frames).unwrap();
        let take = steering.encode(sk, frames);
        let fast = steering.encode(sk, frames.slice(s![..;2, ..]));
        let joined = &joined(&steering, sk, &[take, fast], 1.0, 1)[0];
        let speed = |rows: std::ops::Range<usize>| {
            let col = joined.ncols() - CONTROL_WIDTH + 2;
            rows.clone().map(|t| joined[[t, col]]).sum::<f64>() / rows.len() as f64
        };
        let (before, after) = (speed(0..40), speed(75..100));
        assert!(
            (after / before - 2.0).abs() < 0.15,
            "{before:.2} m/s before the join, {after:.2} after"
        );
    }
}
