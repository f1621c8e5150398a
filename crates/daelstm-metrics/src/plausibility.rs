//! Is a rollout still a person? Checks that need no ground truth, judged against the training data.
//!
//! Past a few seconds a good prediction may rightly differ from the truth, so errors stop saying
//! much. What a viewer sees instead: joints bent beyond what people do, a body lying down or
//! flying, feet sliding over the floor, a figure that freezes or races. [`MotionRange`] learns the
//! bounds of each from training frames; [`MotionRange::check`] measures a motion against them.

use daelstm_core::fk::{local_rotation, pose};
use daelstm_core::motion::check_frames;
use daelstm_core::predict::foot_plant::CONTACT_CM;
use daelstm_core::rotation::quat_to_expmap;
use daelstm_core::{Error, JointRotation, Result, Skeleton};
use glam::{DQuat, DVec3};
use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

use crate::body::{Body, relative_positions};
use crate::energy::step_speeds;
use crate::position::REFERENCE_HEIGHT_M;

/// The share of the training values cut off at each end of a range.
const TAIL: f64 = 0.005;
/// How far a range is widened on each side, as a share of its span.
const WIDEN: f64 = 0.1;
/// The least a range is widened on each side, in radians (5 degrees). A hinge such as CMU's
/// knee never twists in the data, so its twist range is a point; a model that twists it by two
/// degrees, which nobody can see, would otherwise fail every frame.
const MIN_PAD: f64 = 0.087;
/// A joint is checked when what it turns reaches this share of the figure's height. In CMU's
/// skeleton that leaves out the toes, fingers, thumbs and the head, which barely show in a
/// figure, and whose angles differ from subject to subject: subject 39's thumbs and finger bases
/// lie outside the other subjects' range in a third of its frames.
const VISIBLE: f64 = 0.08;
/// A foot stands on the floor once it stays within [`CONTACT_CM`] of it this long, in seconds:
/// a sprinter's stance, the shortest there is. A swinging foot that skims the floor passes
/// through in a frame or two, fast; counted, it would swamp the slide of the feet that stand.
const STAND_S: f64 = 0.1;
/// At most this many training frames are kept for the angle ranges (evenly spaced).
const MAX_FRAMES: usize = 50_000;

/// One joint's accepted rotations. A rotation is read as the rotation vector that takes the
/// joint's mean rotation to it, three numbers free of the aliases of Euler angles (two triples
/// for one rotation, jumps at 180 degrees); each must lie in its training range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct JointRange {
    joint: usize,
    mean: DQuat,
    low: [f64; 3],
    high: [f64; 3],
}

impl JointRange {
    fn offset(&self, q: DQuat) -> DVec3 {
        // The short way round: q and -q are one rotation.
        quat_to_expmap(self.mean.inverse() * q)
    }

    fn contains(&self, q: DQuat) -> bool {
        let v = self.offset(q).to_array();
        (0..3).all(|k| v[k] >= self.low[k] && v[k] <= self.high[k])
    }
}

/// What the training data does: the bounds every check is measured against. Saved beside a run
/// as `range.json`, so that a shipped model carries the bounds of the data it learnt from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionRange {
    joints: Vec<JointRange>,
    root: usize,
    /// The root's rest-pose direction to the head, in its own axes.
    rest_up: DVec3,
    /// The vertical: the world axis nearest the training frames' mean root-to-head direction.
    up: DVec3,
    height: (f64, f64),
    tilt_deg: f64,
    feet: Vec<usize>,
    cm_per_unit: f64,
    speed: f64,
}

/// A motion measured against a [`MotionRange`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Checks {
    /// Frames measured.
    pub frames: usize,
    /// Share of frames whose every joint angle lies inside the training range.
    pub plausible: f64,
    /// The joint most often outside its range, and the share of frames it is.
    pub worst_joint: Option<(String, f64)>,
    /// Share of frames whose root height lies outside the training range (lying down, flying).
    pub height_outside: f64,
    /// The largest tilt of the root from upright, in degrees.
    pub max_tilt_deg: f64,
    /// Share of frames tilted beyond the training range.
    pub tilted: f64,
    /// Mean horizontal speed of a foot while it stands on the floor, in cm/s (figure scaled to
    /// 1.7 m); `None` when no foot stands on it.
    pub skating_cm_s: Option<f64>,
    /// Mean horizontal speed of the root, in m/s (figure scaled to 1.7 m).
    pub root_speed_m_s: f64,
    /// Mean height of the root above the lower foot, in cm (figure scaled to 1.7 m): about a
    /// leg's length standing, less seated or crouching. It tells a seated figure that stands up.
    pub stance_cm: f64,
    /// Mean joint speed relative to the root, over the training data's.
    pub energy: f64,
}

impl Checks {
    /// No frame lies down, flies or tilts beyond the training range.
    pub fn upright(&self) -> bool {
        self.height_outside == 0.0 && self.tilted == 0.0
    }
}

impl MotionRange {
    /// Learns the bounds from training `clips` of `skeleton` (full frames at `fps`).
    pub fn fit(skeleton: &Skeleton, clips: &[ArrayView2<f64>], fps: f64) -> Result<MotionRange> {
        if clips.iter().all(|c| c.nrows() < 2) {
            return Err(Error::invalid(
                "motion range",
                "needs training clips of two frames or more",
            ));
        }
        for c in clips {
            check_frames("motion range", skeleton, *c)?;
        }
        let root = skeleton.body_root();
        let head = head_joint(skeleton, root);
        let rest_up = skeleton.rest_position(head) - skeleton.rest_position(root);
        if rest_up.length() == 0.0 {
            return Err(Error::invalid(
                "motion range",
                "the skeleton has no joint above its root in the rest pose",
            ));
        }
        let rest_up = rest_up.normalize();
        let feet = skeleton.feet();
        // Two passes of forward kinematics, storing scalars only: Human3.6M's training frames
        // would take most of a gigabyte as poses.
        let frames = || clips.iter().flat_map(|c| c.outer_iter());
        // The world axis nearest the mean root-to-head direction: people lean while they walk,
        // and a leaning "up" would count the travel as height.
        let lean = frames()
            .map(|f| {
                let p = pose(skeleton, f);
                (p[head].0 - p[root].0).normalize_or_zero()
            })
            .sum::<DVec3>();
        let axis = (0..3)
            .max_by(|&a, &b| lean[a].abs().total_cmp(&lean[b].abs()))
            .expect("three axes");
        let mut up = DVec3::ZERO;
        up[axis] = if lean[axis] < 0.0 { -1.0 } else { 1.0 };
        let (mut tall, mut heights, mut tilts) = (vec![], vec![], vec![]);
        for f in frames() {
            let p = pose(skeleton, f);
            let hs = p.iter().map(|(q, _)| q.dot(up));
            let (lo, hi) = hs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), h| {
                (a.min(h), b.max(h))
            });
            tall.push(hi - lo);
            heights.push(p[root].0.dot(up));
            tilts.push(tilt_deg(p[root].1 * rest_up, up));
        }
        let figure = mean(&tall);
        if figure <= 0.0 {
            return Err(Error::invalid("motion range", "the figure has no height"));
        }
        let total: usize = clips.iter().map(|c| c.nrows()).sum();
        let stride = total.div_ceil(MAX_FRAMES).max(1);
        let kept = || frames().step_by(stride);
        let rest_height = rest_extent(skeleton);
        let joints = (root + 1..skeleton.len())
            .filter(|&j| !matches!(skeleton.rotation(j), JointRotation::None))
            .filter(|&j| subtree_reach(skeleton, j) >= VISIBLE * rest_height)
            .map(|joint| {
                let q = |f| local_rotation(skeleton, joint, f);
                let first = kept().next().map_or(DQuat::IDENTITY, q);
                let sum = kept().fold(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0), |acc, f| {
                    let r = q(f);
                    acc + if r.dot(first) < 0.0 { -r } else { r }
                });
                let mut range = JointRange {
                    joint,
                    mean: if sum.length() > 1e-12 {
                        sum.normalize()
                    } else {
                        first
                    },
                    low: [0.0; 3],
                    high: [0.0; 3],
                };
                let offsets: Vec<DVec3> = kept().map(|f| range.offset(q(f))).collect();
                for k in 0..3 {
                    let mut v: Vec<f64> = offsets.iter().map(|o| o[k]).collect();
                    let (lo, hi) = widened(&mut v);
                    let mid = (lo + hi) / 2.0;
                    (range.low[k], range.high[k]) = (lo.min(mid - MIN_PAD), hi.max(mid + MIN_PAD));
                }
                range
            })
            .collect();
        let body = Body::new(skeleton);
        let mut speeds = Vec::new();
        for c in clips.iter().filter(|c| c.nrows() >= 2) {
            let rel = relative_positions(skeleton, *c, body.root, body.relative)?;
            speeds.extend(step_speeds(rel.view(), &body.joints, fps));
        }
        let (_, tilt_high) = widened(&mut tilts);
        Ok(MotionRange {
            joints,
            root,
            rest_up,
            up,
            height: widened(&mut heights),
            tilt_deg: tilt_high,
            feet,
            cm_per_unit: REFERENCE_HEIGHT_M * 100.0 / figure,
            speed: mean(&speeds),
        })
    }

    /// Where the floor is under `frames`: their feet's lowest heights (the 2nd percentile). Takes
    /// differ in where the floor lies, so a rollout is measured on its seed's floor.
    pub fn floor(&self, skeleton: &Skeleton, frames: ArrayView2<f64>) -> f64 {
        let mut heights: Vec<f64> = frames
            .outer_iter()
            .flat_map(|f| {
                let p = pose(skeleton, f);
                self.feet
                    .iter()
                    .map(|&j| p[j].0.dot(self.up))
                    .collect::<Vec<_>>()
            })
            .collect();
        if heights.is_empty() {
            return f64::NEG_INFINITY;
        }
        percentile(&mut heights, 0.02)
    }

    /// Measures `frames` (full frames of the fitted skeleton at `fps`, two or more), whose
    /// feet stand on the floor at height `floor` (see [`Self::floor`]).
    pub fn check(
        &self,
        skeleton: &Skeleton,
        frames: ArrayView2<f64>,
        fps: f64,
        floor: f64,
    ) -> Result<Checks> {
        check_frames("plausibility", skeleton, frames)?;
        if frames.nrows() < 2 {
            return Err(Error::invalid(
                "plausibility",
                "needs two frames or more to measure speeds",
            ));
        }
        let poses: Vec<_> = frames.outer_iter().map(|f| pose(skeleton, f)).collect();
        let n = frames.nrows() as f64;
        let mut outside = vec![0usize; self.joints.len()];
        let mut plausible = 0;
        for f in frames.outer_iter() {
            let mut all = true;
            for (r, count) in self.joints.iter().zip(&mut outside) {
                if !r.contains(local_rotation(skeleton, r.joint, f)) {
                    *count += 1;
                    all = false;
                }
            }
            plausible += usize::from(all);
        }
        let plausible = plausible as f64 / n;
        let worst_joint = (0..self.joints.len())
            .max_by_key(|&k| outside[k])
            .filter(|&k| outside[k] > 0)
            .map(|k| {
                let name = skeleton.joints()[self.joints[k].joint].name.clone();
                (name, outside[k] as f64 / n)
            });
        let (lo, hi) = self.height;
        let height_outside = poses
            .iter()
            .filter(|p| {
                let h = p[self.root].0.dot(self.up);
                !(lo..=hi).contains(&h)
            })
            .count() as f64
            / n;
        let tilts: Vec<f64> = poses
            .iter()
            .map(|p| tilt_deg(p[self.root].1 * self.rest_up, self.up))
            .collect();
        let tilted = tilts.iter().filter(|t| **t > self.tilt_deg).count() as f64 / n;
        let horizontal = |d: DVec3| (d - self.up * d.dot(self.up)).length();
        let contact = CONTACT_CM / self.cm_per_unit + floor;
        let stand = ((STAND_S * fps).round() as usize).max(2);
        let mut slides = Vec::new();
        for &f in &self.feet {
            let low: Vec<bool> = poses
                .iter()
                .map(|p| p[f].0.dot(self.up) < contact)
                .collect();
            let mut start = 0;
            while start < low.len() {
                let end = (start..low.len()).find(|&t| !low[t]).unwrap_or(low.len());
                if end - start >= stand {
                    slides.extend((start + 1..end).map(|t| {
                        horizontal(poses[t][f].0 - poses[t - 1][f].0) * fps * self.cm_per_unit
                    }));
                }
                start = end + 1;
            }
        }
        let root_steps: Vec<f64> = poses
            .windows(2)
            .map(|w| horizontal(w[1][self.root].0 - w[0][self.root].0) * fps)
            .collect();
        let stances: Vec<f64> = poses
            .iter()
            .filter_map(|p| {
                let lowest = self
                    .feet
                    .iter()
                    .map(|&f| p[f].0.dot(self.up))
                    .reduce(f64::min)?;
                Some((p[self.root].0.dot(self.up) - lowest) * self.cm_per_unit)
            })
            .collect();
        let body = Body::new(skeleton);
        let rel = relative_positions(skeleton, frames, body.root, body.relative)?;
        let speed = mean(&step_speeds(rel.view(), &body.joints, fps));
        Ok(Checks {
            frames: frames.nrows(),
            plausible,
            worst_joint,
            height_outside,
            max_tilt_deg: tilts.iter().copied().fold(0.0, f64::max),
            tilted,
            skating_cm_s: (!slides.is_empty()).then(|| mean(&slides)),
            root_speed_m_s: mean(&root_steps) * self.cm_per_unit / 100.0,
            stance_cm: mean(&stances),
            energy: if self.speed > 0.0 {
                speed / self.speed
            } else {
                0.0
            },
        })
    }

    /// [`Self::check`] over consecutive spans of `seconds` (the last one may be short, but keeps
    /// two frames at least).
    pub fn check_spans(
        &self,
        skeleton: &Skeleton,
        frames: ArrayView2<f64>,
        fps: f64,
        seconds: f64,
        floor: f64,
    ) -> Result<Vec<Checks>> {
        let span = ((seconds * fps).round() as usize).max(2);
        (0..frames.nrows().div_ceil(span))
            .filter(|k| frames.nrows() - k * span >= 2)
            .map(|k| {
                let end = ((k + 1) * span).min(frames.nrows());
                self.check(
                    skeleton,
                    frames.slice(ndarray::s![k * span..end, ..]),
                    fps,
                    floor,
                )
            })
            .collect()
    }

    /// The accepted root tilt, in degrees.
    pub fn tilt_limit_deg(&self) -> f64 {
        self.tilt_deg
    }
}

/// How far the joints below `j`, end sites included, lie from it in the rest pose.
fn subtree_reach(skeleton: &Skeleton, j: usize) -> f64 {
    let base = skeleton.rest_position(j);
    let joints = skeleton.joints();
    let mut below = vec![false; joints.len()];
    below[j] = true;
    let mut reach = joints[j].end_site.map_or(0.0, |e| e.length());
    for k in j + 1..joints.len() {
        if let Some(p) = joints[k].parent
            && below[p]
        {
            below[k] = true;
            let at = skeleton.rest_position(k);
            let end = joints[k].end_site.map_or(at, |e| at + e);
            reach = reach.max((at - base).length()).max((end - base).length());
        }
    }
    reach
}

/// The rest pose's height along y: highest joint minus lowest.
fn rest_extent(skeleton: &Skeleton) -> f64 {
    let ys = (0..skeleton.len()).map(|j| skeleton.rest_position(j).y);
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    hi - lo
}

/// The head: the joint named so, else the one highest above `root` in the rest pose (skeletons
/// stand along y at rest). The name comes first because Human3.6M rests with its arms raised,
/// so that its highest joint is a hand.
fn head_joint(skeleton: &Skeleton, root: usize) -> usize {
    if let Some(head) = skeleton.head() {
        return head;
    }
    let base = skeleton.rest_position(root);
    (0..skeleton.len())
        .max_by(|&a, &b| {
            let (pa, pb) = (
                skeleton.rest_position(a) - base,
                skeleton.rest_position(b) - base,
            );
            pa.y.total_cmp(&pb.y)
        })
        .unwrap_or(root)
}

fn tilt_deg(v: DVec3, up: DVec3) -> f64 {
    v.normalize_or_zero()
        .dot(up)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The 0.5 and 99.5 percentiles, each moved out by a tenth of the span between them.
fn widened(v: &mut [f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NEG_INFINITY, f64::INFINITY);
    }
    let (lo, hi) = (percentile(v, TAIL), percentile(v, 1.0 - TAIL));
    let pad = (hi - lo) * WIDEN;
    (lo - pad, hi + pad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::zero_velocity;
    use crate::fixture;
    use ndarray::{Array2, s};

    const FPS: f64 = 120.0;

    /// CMU walk 35_33 at 120 fps and the bounds of its own frames: the cases below change it.
    /// (Held-out takes against the bounds of other takes: `tests/cli/demo.rs`, on the shared data.)
    fn walks() -> (daelstm_core::Motion, MotionRange, Array2<f64>) {
        let test = fixture("cmu-walk/35_33.bvh");
        let range = MotionRange::fit(&test.skeleton, &[test.frames.view()], FPS).unwrap();
        let frames = test.frames.clone();
        (test, range, frames)
    }

    /// `frames` checked on the floor of the test take.
    fn check(range: &MotionRange, test: &daelstm_core::Motion, frames: ArrayView2<f64>) -> Checks {
        let floor = range.floor(&test.skeleton, test.frames.view());
        range.check(&test.skeleton, frames, FPS, floor).unwrap()
    }

    #[test]
    fn the_walk_itself_passes() {
        let (test, range, frames) = walks();
        let c = check(&range, &test, frames.view());
        // The tails cut 1% of each of 90 rotation components, and the widening takes back most:
        // a few frames keep an odd thumb or hand.
        assert!(c.plausible >= 0.97, "{c:?}");
        assert!(c.upright(), "{c:?}");
        assert!((0.6..1.6).contains(&c.energy), "{c:?}");
        // A person walks at about 1 m/s, and feet on the floor barely move.
        assert!((0.3..2.0).contains(&c.root_speed_m_s), "{c:?}");
        let skating = c.skating_cm_s.expect("a walk touches the floor");
        assert!(skating < 100.0, "{c:?}");
    }

    #[test]
    fn a_frozen_pose_has_no_energy() {
        let (test, range, frames) = walks();
        let frozen = zero_velocity(frames.slice(s![..40, ..]), 400);
        let c = check(&range, &test, frozen.view());
        assert_eq!(c.energy, 0.0);
        assert_eq!(c.root_speed_m_s, 0.0);
        assert!(c.upright() && c.plausible == 1.0, "{c:?}");
    }

    #[test]
    fn a_falling_root_is_not_upright() {
        let (test, range, mut frames) = walks();
        // CMU's Hips rotate Z, Y, X: tip the body forward about x by up to 90 degrees.
        let x = test.skeleton.channel_range(0).start + 5;
        let n = frames.nrows();
        for t in 0..n {
            frames[[t, x]] += 90.0 * t as f64 / (n - 1) as f64;
        }
        let c = check(&range, &test, frames.view());
        assert!(!c.upright(), "{c:?}");
        assert!(c.max_tilt_deg > 80.0, "{c:?}");
        assert!(c.tilted > 0.3, "{c:?}");
    }

    #[test]
    fn a_racing_rollout_has_triple_energy_and_speed() {
        let (test, range, frames) = walks();
        let normal = check(&range, &test, frames.view());
        // Every third frame at the same rate: the same walk, three times as fast.
        let racing = test.every_nth(3);
        let c = check(&range, &test, racing.frames.view());
        assert!(c.energy > 2.5 * normal.energy, "{c:?} against {normal:?}");
        let ratio = c.root_speed_m_s / normal.root_speed_m_s;
        assert!((2.7..3.3).contains(&ratio), "{ratio}");
    }

    /// The walk with its root held in place: each standing foot slides back at the walk's speed.
    #[test]
    fn a_walk_on_the_spot_skates() {
        let (test, range, mut frames) = walks();
        let [Some(x), _, Some(z)] = test.skeleton.position_columns(0) else {
            panic!("CMU's Hips travel")
        };
        for t in 0..frames.nrows() {
            frames[[t, x]] = frames[[0, x]];
            frames[[t, z]] = frames[[0, z]];
        }
        let walk = check(&range, &test, test.frames.view())
            .skating_cm_s
            .unwrap();
        let spot = check(&range, &test, frames.view()).skating_cm_s.unwrap();
        // About 1.4 m/s. Counting every frame in the floor's band, the swinging feet's too,
        // this came out 1.1 times the walk's.
        assert!(spot > 3.0 * walk && spot > 80.0, "{spot} against {walk}");
    }

    /// The body lowered for 67 ms whenever the first foot swings fast, so that foot skims the
    /// floor 1 cm over it, as a model's swinging foot does: it does not stand, nor skate.
    #[test]
    fn a_swinging_foot_that_skims_the_floor_does_not_stand() {
        let (test, range, mut frames) = walks();
        let floor = range.floor(&test.skeleton, test.frames.view());
        let y = test.skeleton.position_columns(0)[1].unwrap();
        let poses: Vec<_> = frames
            .outer_iter()
            .map(|f| pose(&test.skeleton, f))
            .collect();
        let foot = range.feet[0];
        let speed = |t: usize| {
            let step = (poses[t][foot].0 - poses[t - 1][foot].0).with_y(0.0);
            step.length() * FPS * range.cm_per_unit
        };
        let (skim, mut dips, mut t) = ((0.067 * FPS) as usize, 0, 1);
        while t + skim < poses.len() {
            if speed(t) > 200.0 {
                for k in t..t + skim {
                    frames[[k, y]] -= poses[k][foot].0.y - floor - 1.0 / range.cm_per_unit;
                }
                dips += 1;
                t += (0.5 * FPS) as usize;
            } else {
                t += 1;
            }
        }
        assert!(dips >= 3, "{dips}");
        let walk = check(&range, &test, test.frames.view())
            .skating_cm_s
            .unwrap();
        let skimmed = check(&range, &test, frames.view()).skating_cm_s.unwrap();
        // The lowered body sets the standing foot deeper in the floor's band, so it stands a
        // frame longer now and then. Counting every frame in the band doubled the skating.
        assert!(
            (skimmed - walk).abs() < 0.1 * walk,
            "{skimmed} against {walk}"
        );
    }

    /// Both knees turned a right angle about x, which swings each shin level with its knee: the
    /// root stands about a thigh above the feet, half a leg.
    #[test]
    fn bent_knees_lower_the_stance() {
        let (test, range, mut frames) = walks();
        let normal = check(&range, &test, frames.view());
        // About a leg's length: CMU's figure stands about 110 cm above its toes at 1.7 m.
        assert!((80.0..120.0).contains(&normal.stance_cm), "{normal:?}");
        for knee in ["LeftLeg", "RightLeg"] {
            let col = test
                .skeleton
                .channel_range(test.skeleton.find(knee).unwrap())
                .start
                + 2;
            frames.column_mut(col).fill(-90.0);
        }
        let c = check(&range, &test, frames.view());
        let ratio = c.stance_cm / normal.stance_cm;
        assert!((0.4..0.7).contains(&ratio), "{ratio}: {c:?}");
    }

    #[test]
    fn a_joint_bent_backwards_is_implausible() {
        let (test, range, mut frames) = walks();
        let knee = test.skeleton.find("LeftLeg").unwrap();
        // 120 degrees the wrong way about the knee's hinge, on every other frame.
        let col = test.skeleton.channel_range(knee).start + 2;
        for t in (0..frames.nrows()).step_by(2) {
            frames[[t, col]] -= 120.0;
        }
        let c = check(&range, &test, frames.view());
        assert!(c.plausible < 0.55, "{c:?}");
    }

    #[test]
    fn the_range_survives_json() {
        let (_, range, _) = walks();
        let back: MotionRange =
            serde_json::from_str(&serde_json::to_string(&range).unwrap()).unwrap();
        assert_eq!(back, range);
    }
}
