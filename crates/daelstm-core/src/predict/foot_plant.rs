//! Foot plant: the feet walk on the seed's floor, and while a foot stands on it, the root
//! travels so that the foot stays put.
//!
//! A BVH model predicts the root's step and the legs' angles as separate features, and nothing
//! ties them together. A stride a little shorter than the step slides the standing foot over the
//! floor, which a viewer notices at once. Engines take root motion from the feet for this reason;
//! the predictor does the same before a pose is fed back, so the model walks on from the
//! corrected root; it needs no retraining. It costs one forward-kinematics pass per step and
//! sequence.
//!
//! A foot stands until it lifts. A steered character's model can shuffle, its swinging foot
//! never leaving the floor's band: held, it drags the body back each step. So a steerable
//! model's walk lets go a foot that moves faster than the body; the CMU walk model needs its foot held,
//! and a stop is the plant's (docs/experiments/2026-12-24-foot-plant.md).
//!
//! A model also predicts the root's height for an average figure, so a shorter or taller
//! seed's feet hover over its floor or sink into it. The plant grounds them first: it lifts
//! the root until the lower foot's lowest heights of the last 2 s sit where the seed's did.
//! The lift is for the frame only; the model reads its own heights.
//!
//! Heights are along y, as in BVH files, the only data whose root travels by steps, plain or
//! in a steered character's facing.

use glam::{DQuat, DVec3};
use ndarray::{ArrayView1, ArrayView2};

use crate::features::RootMotion;
use crate::fk::{pose, pose_into};
use crate::skeleton::Skeleton;

/// A foot this close to the floor, in cm of a figure 1.7 m tall, stands on it.
pub const CONTACT_CM: f64 = 5.0;

/// The grounding compares the lower foot's heights over this many frames, 2 s at 30 fps: a
/// few steps, so one stride or a run's flight does not move the floor.
const GROUND_FRAMES: usize = 60;

/// Where among those heights the feet stand: near their lowest, past the odd dip. A run's
/// stance reaches as low as a walk's, though its feet spend less time there.
const GROUND_QUANTILE: f64 = 0.03;

/// The share of the lift still lacking that a frame adds, so the figure settles over a second
/// instead of jumping.
const GROUND_RATE: f64 = 0.05;

/// One sequence's foot plant: where the standing foot is, and the scratch space to find it.
#[derive(Clone, Debug)]
pub struct FootPlant {
    feet: Vec<usize>,
    /// The travelling joint's x and z position columns.
    columns: [usize; 2],
    /// Its height column, where the model has one.
    height: Option<usize>,
    /// The lower foot's height in the last [`GROUND_FRAMES`] frames, the lift aside, as a ring.
    lows: Vec<f64>,
    /// The next slot of `lows`, and scratch space to order them.
    next_low: usize,
    sorted: Vec<f64>,
    /// Where the seed's lower foot stood, and how far the root is lifted now.
    stood: f64,
    lift: f64,
    /// Below this height a foot stands on the floor.
    contact: f64,
    /// The travelling joint.
    traveller: usize,
    /// The standing foot and where it stands.
    planted: Option<(usize, DVec3)>,
    /// Every joint's world pose in this frame and in the one before.
    world: Vec<(DVec3, DQuat)>,
    before: Vec<(DVec3, DQuat)>,
}

impl FootPlant {
    /// A foot plant for rollouts after `seed` (full frames), or `None` when the model's root does
    /// not travel by steps, the skeleton has no feet, or nothing travels during an unsteered seed.
    pub fn new(skeleton: &Skeleton, root: RootMotion, seed: ArrayView2<f64>) -> Option<Self> {
        let feet = skeleton.feet();
        if seed.nrows() == 0 || feet.is_empty() {
            return None;
        }
        let (traveller, columns) = match root {
            // A steered character travels by its body root, the joints above held at zero.
            RootMotion::Facing(_) => {
                let body = skeleton.body_root();
                match skeleton.position_columns(body) {
                    [Some(x), _, Some(z)] => (body, [x, z]),
                    _ => return None,
                }
            }
            // Otherwise the first joint whose horizontal position moves during the seed.
            RootMotion::Steps => {
                (0..skeleton.len()).find_map(|j| match skeleton.position_columns(j) {
                    [Some(x), _, Some(z)] => {
                        let moves = |c: usize| seed.column(c).iter().any(|v| *v != seed[[0, c]]);
                        (moves(x) || moves(z)).then_some((j, [x, z]))
                    }
                    _ => None,
                })?
            }
            _ => return None,
        };
        let (mut lowest, mut lows, mut tall) = (Vec::new(), Vec::new(), 0.0f64);
        for frame in seed.outer_iter() {
            let p = pose(skeleton, frame);
            let (lo, hi) = p
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                    (a.min(q.0.y), b.max(q.0.y))
                });
            tall = tall.max(hi - lo);
            let heights = feet.iter().map(|&f| p[f].0.y);
            lowest.extend(heights.clone());
            lows.push(heights.fold(f64::INFINITY, f64::min));
        }
        // The ring starts with the seed's last frames, repeated where it is shorter, so a
        // rollout that stands as the seed stood is not lifted at all.
        let lows: Vec<f64> = (0..GROUND_FRAMES)
            .map(|k| lows[lows.len() - 1 - k % lows.len()])
            .collect();
        let mut sorted = lows.clone();
        let stood = quantile(&mut sorted);
        lowest.sort_by(f64::total_cmp);
        // The seed's floor: its feet's lowest heights, past the odd outlier.
        let floor = lowest[(lowest.len() - 1) / 50];
        let last = seed.row(seed.nrows() - 1);
        Some(FootPlant {
            feet,
            columns,
            height: skeleton.position_columns(traveller)[1],
            lows,
            next_low: 0,
            sorted,
            stood,
            lift: 0.0,
            contact: floor + CONTACT_CM * tall / 170.0,
            traveller,
            planted: None,
            world: pose(skeleton, last),
            before: pose(skeleton, last),
        })
    }

    /// Moves the root of `frame` (a full frame, root decoded) so that its feet walk on the
    /// seed's floor and a foot that stood on it in the frame before stands where it stood.
    /// With `swings_go`, a standing foot that the model moves faster than the body swings, and
    /// is let go. Returns the x and z moved. Allocates nothing.
    pub fn apply(&mut self, skeleton: &Skeleton, frame: &mut [f64], swings_go: bool) -> [f64; 2] {
        pose_into(skeleton, ArrayView1::from(&*frame), &mut self.world);
        if let Some(y) = self.height {
            self.ground(y, frame);
        }
        let step = |p: &[(DVec3, DQuat)], q: &[(DVec3, DQuat)], j: usize| {
            (p[j].0 - q[j].0).with_y(0.0).length()
        };
        let body = step(&self.world, &self.before, self.traveller);
        // The foot that stood keeps standing until it lifts, or swings. Then the lowest foot on
        // the floor that moves slower than the body takes over: a foot still landing moves
        // faster.
        let on_floor = |f: usize| self.world[f].0.y < self.contact;
        let slower = |f: usize| step(&self.world, &self.before, f) < body;
        let kept = self
            .planted
            .map(|(f, _)| f)
            .filter(|&f| on_floor(f) && (!swings_go || slower(f)));
        let standing = kept
            .or_else(|| {
                self.feet
                    .iter()
                    .copied()
                    .filter(|&f| on_floor(f) && slower(f))
                    .min_by(|&a, &b| self.world[a].0.y.total_cmp(&self.world[b].0.y))
            })
            .map(|f| (f, self.world[f].0));
        let shift = match (standing, self.planted) {
            (Some((foot, at)), Some((f, stood))) if f == foot => {
                // The whole body moves with the root's translation channels (the joints above
                // the travelling one are static in every skeleton this applies to).
                let shift = [at.x - stood.x, at.z - stood.z];
                frame[self.columns[0]] -= shift[0];
                frame[self.columns[1]] -= shift[1];
                shift
            }
            (standing, _) => {
                self.planted = standing;
                [0.0; 2]
            }
        };
        for (b, w) in self.before.iter_mut().zip(&self.world) {
            *b = (w.0 - DVec3::new(shift[0], 0.0, shift[1]), w.1);
        }
        shift
    }

    /// Lifts the root in `frame`, column `y`, and the world pose with it, so the feet stand as
    /// low as the seed's did. The joints above the traveller hold no foot.
    fn ground(&mut self, y: usize, frame: &mut [f64]) {
        let lowest = self
            .feet
            .iter()
            .map(|&f| self.world[f].0.y)
            .fold(f64::INFINITY, f64::min);
        self.lows[self.next_low] = lowest;
        self.next_low = (self.next_low + 1) % self.lows.len();
        self.sorted.copy_from_slice(&self.lows);
        let stands = quantile(&mut self.sorted);
        self.lift += GROUND_RATE * (self.stood - stands - self.lift);
        frame[y] += self.lift;
        for w in &mut self.world {
            w.0.y += self.lift;
        }
    }

    /// The travelling joint's x and z position columns.
    pub fn columns(&self) -> [usize; 2] {
        self.columns
    }
}

/// The [`GROUND_QUANTILE`] of `heights`, which it reorders.
fn quantile(heights: &mut [f64]) -> f64 {
    let k = ((heights.len() - 1) as f64 * GROUND_QUANTILE).round() as usize;
    *heights.select_nth_unstable_by(k, f64::total_cmp).1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::bvh::load_bvh;

    fn walk() -> crate::Motion {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/cmu-walk/35_33.bvh"
        );
        load_bvh(path).unwrap().resample(30.0).unwrap()
    }

    /// A recorded walk moves little: its standing feet mostly stay put already. (CMU's
    /// recordings slide a little themselves, 47 cm/s on the floor for this take.)
    #[test]
    fn a_recorded_walk_needs_little_correction() {
        let m = walk();
        let mut plant = FootPlant::new(&m.skeleton, RootMotion::Steps, m.frames.view()).unwrap();
        let (mut moved, mut travel) = (0.0, 0.0);
        let root = plant.columns();
        for t in 1..m.num_frames() {
            let mut frame = m.frames.row(t).to_vec();
            let [dx, dz] = plant.apply(&m.skeleton, &mut frame, false);
            moved += dx.hypot(dz);
            let step = |c: usize| m.frames[[t, c]] - m.frames[[t - 1, c]];
            travel += step(root[0]).hypot(step(root[1]));
        }
        assert!(moved < 0.35 * travel, "moved {moved} of {travel}");
    }

    /// A Bandai-Namco walk after its first 50 frames, as a model of a shorter or taller
    /// figure would predict it: sunk 3 cm into the seed's floor or hovering 3 cm over it. The
    /// plant sets it on the floor, and leaves the walk as recorded where it was.
    #[test]
    fn a_hovering_or_sinking_walk_is_set_on_the_seeds_floor() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/bandai2/dataset-2_walk_normal_008.bvh"
        );
        let m = load_bvh(path).unwrap();
        let cm = plant_scale(&m);
        let seed = m.frames.slice(ndarray::s![..50, ..]);
        for hover in [-3.0, 0.0, 3.0] {
            let mut plant = FootPlant::new(&m.skeleton, RootMotion::Steps, seed).unwrap();
            let y = plant.height.unwrap();
            let mut lifts = Vec::new();
            for t in 50..m.num_frames() {
                let mut frame = m.frames.row(t).to_vec();
                frame[y] += hover / cm;
                plant.apply(&m.skeleton, &mut frame, false);
                lifts.push((frame[y] - m.frames[[t, y]]) * cm);
            }
            // The last second, once the lift has settled.
            let last = &lifts[lifts.len() - 30..];
            let worst = last.iter().fold(0.0f64, |a, l| a.max(l.abs()));
            assert!(worst < 0.7, "hovering {hover} cm: lifted {last:?} cm");
        }
    }

    /// Centimetres per unit of `m`'s figure, scaled to 1.7 m as the plant scales it.
    fn plant_scale(m: &crate::Motion) -> f64 {
        let tall = m
            .frames
            .outer_iter()
            .map(|f| {
                let p = pose(&m.skeleton, f);
                let ys = p.iter().map(|q| q.0.y);
                ys.clone().fold(f64::MIN, f64::max) - ys.fold(f64::MAX, f64::min)
            })
            .fold(0.0, f64::max);
        170.0 / tall
    }

    /// A walk whose root races ahead at twice its pace: the plant takes back the extra travel
    /// while a foot stands.
    #[test]
    fn a_sliding_foot_is_held_in_place() {
        let m = walk();
        let mut plant = FootPlant::new(&m.skeleton, RootMotion::Steps, m.frames.view()).unwrap();
        let [x, z] = plant.columns();
        let mut fast = m.frames.clone();
        for t in 0..m.num_frames() {
            fast[[t, x]] = 2.0 * m.frames[[t, x]] - m.frames[[0, x]];
            fast[[t, z]] = 2.0 * m.frames[[t, z]] - m.frames[[0, z]];
        }
        let (mut slide_before, mut slide_after) = (0.0, 0.0);
        let mut corrected: Vec<Vec<f64>> = vec![fast.row(0).to_vec()];
        let mut offset = [0.0; 2];
        for t in 1..m.num_frames() {
            let mut frame = fast.row(t).to_vec();
            frame[x] -= offset[0];
            frame[z] -= offset[1];
            let [dx, dz] = plant.apply(&m.skeleton, &mut frame, false);
            offset = [offset[0] + dx, offset[1] + dz];
            corrected.push(frame);
        }
        // The standing foot's slide, before and after.
        let feet = m.skeleton.feet();
        let contact = plant.contact;
        for t in 1..m.num_frames() {
            for &f in &feet {
                let at = |frames: &dyn Fn(usize) -> Vec<f64>, t: usize| {
                    pose(&m.skeleton, ArrayView1::from(&frames(t)))[f].0
                };
                let before = |t: usize| fast.row(t).to_vec();
                let after = |t: usize| corrected[t].clone();
                let (a0, a1) = (at(&before, t - 1), at(&before, t));
                if a0.y < contact && a1.y < contact {
                    slide_before += (a1 - a0).with_y(0.0).length();
                }
                let (b0, b1) = (at(&after, t - 1), at(&after, t));
                if b0.y < contact && b1.y < contact {
                    slide_after += (b1 - b0).with_y(0.0).length();
                }
            }
        }
        assert!(
            slide_after < 0.5 * slide_before,
            "{slide_after} against {slide_before}"
        );
    }
}
