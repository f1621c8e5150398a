//! What scoring one group gives: the errors at each horizon, by joint and second by second,
//! and the whole of one method's score on one group.

use serde::Serialize;

use crate::dependency::Graph;

/// A per-frame error reduced to its horizons.
#[derive(Clone, Debug, Serialize)]
pub struct AtHorizons {
    /// The unit (`rad`, `mm`, `cm/joint` ...).
    pub unit: String,
    /// `(milliseconds, error)`.
    pub values: Vec<(u32, f64)>,
    /// The windows long enough for each of `values`' horizons, which its error averages.
    pub windows: Vec<usize>,
    /// The mean over the windows at every predicted frame.
    pub per_frame: Vec<f64>,
}

/// The Euler-angle error of one joint (see [`joint_errors`](crate::euler::joint_errors)).
#[derive(Clone, Debug, Serialize)]
pub struct JointScore {
    /// The joint's name.
    pub joint: String,
    /// `(milliseconds, error in rad)`, the mean over the windows.
    pub values: Vec<(u32, f64)>,
}

/// Energy of one second of horizon, over all windows.
#[derive(Clone, Debug, Serialize)]
pub struct EnergySecond {
    /// Which second, from 0.
    pub second: usize,
    /// Mean joint speed of the truth.
    pub truth_speed: f64,
    /// Mean joint speed of the prediction.
    pub pred_speed: f64,
    /// `pred_speed / truth_speed`: 0 for a frozen pose, 1 for motion as lively as the truth.
    pub ratio: Option<f64>,
}

/// The long-term checks of one second of horizon, over all windows (see
/// [`MotionRange::check`](crate::plausibility::MotionRange::check)).
#[derive(Clone, Debug, Serialize)]
pub struct CheckSecond {
    /// Which second, from 0.
    pub second: usize,
    /// Share of predicted frames whose every joint angle lies in the training range.
    pub plausible: f64,
    /// The same share of the truth's frames.
    pub truth_plausible: f64,
    /// Share of predicted frames whose root height lies outside the training range.
    pub height_outside: f64,
    /// Share of predicted frames whose root tilts beyond the training range.
    pub tilted: f64,
    /// The largest root tilt of any window, in degrees.
    pub max_tilt_deg: f64,
    /// Mean foot skating in cm/s on BVH data; `None` on exp-map data, whose root is not placed
    /// in the room.
    pub skating_cm_s: Option<f64>,
    /// The truth's own skating.
    pub truth_skating_cm_s: Option<f64>,
    /// Mean height of the root above the lower foot, in cm.
    pub stance_cm: f64,
    /// The truth's own.
    pub truth_stance_cm: f64,
}

impl CheckSecond {
    /// No frame of the second lies down, flies or tilts beyond the training range.
    pub fn upright(&self) -> bool {
        self.height_outside == 0.0 && self.tilted == 0.0
    }
}

/// A class and its probability, `seconds` after the seed: `(seconds, class, probability)`.
pub type ClassAt = (f64, String, f64);

/// Everything measured of one method on one group.
#[derive(Clone, Debug, Serialize)]
pub struct GroupScore {
    /// The method.
    pub method: String,
    /// The group's label.
    pub group: String,
    /// Windows scored.
    pub windows: usize,
    /// Windows as long as the longest, which the measures over the whole horizon (F1, the
    /// classifier, NPSS, energy and the checks) score.
    pub windows_whole: usize,
    /// Euler-angle error.
    pub euler: Option<AtHorizons>,
    /// Euler-angle error of each joint that moves in some window.
    pub joints: Option<Vec<JointScore>>,
    /// Joint-position error.
    pub position: Option<AtHorizons>,
    /// Dependency F1 (diagonal included, the paper's Table 4) `(seconds, mean F1)`.
    pub f1: Option<Vec<(f64, f64)>>,
    /// The first window's graphs at the longest F1 horizon, `(truth, prediction)`: the paper's
    /// Fig. 4 for this method.
    pub graphs: Option<(Graph, Graph)>,
    /// Mean probability of the seed's class `(seconds after the seed, probability)`.
    pub classifier: Option<Vec<(f64, f64)>>,
    /// The likeliest class besides the seed's by the mean probabilities at each second
    /// `(seconds after the seed, class, probability)`: what a rollout that loses its class is
    /// taken for, as in the paper's Fig. 6.
    pub rival: Option<Vec<ClassAt>>,
    /// NPSS over the whole horizon (lower is better; 0 for identical spectra).
    pub npss: Option<f64>,
    /// Energy per second.
    pub energy: Option<Vec<EnergySecond>>,
    /// Plausibility, upright and skating per second.
    pub checks: Option<Vec<CheckSecond>>,
}
