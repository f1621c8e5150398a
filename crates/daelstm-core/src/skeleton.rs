//! Skeletons: joints, their hierarchy and bone offsets, and how each joint's values are laid out in a
//! frame (its channels).

use std::fmt;
use std::ops::Range;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A coordinate axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Axis {
    /// The x axis.
    X,
    /// The y axis.
    Y,
    /// The z axis.
    Z,
}

impl Axis {
    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The upper-case letter of the axis.
    pub fn letter(self) -> char {
        ['X', 'Y', 'Z'][self.index()]
    }
}

/// One column of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Channel {
    /// A translation along an axis, in the skeleton's length unit.
    Position(Axis),
    /// A BVH Euler angle about an axis, in degrees; the order of a joint's rotation channels is its
    /// rotation order.
    Rotation(Axis),
    /// One component of an exponential-map rotation, in radians, in the row-vector convention of the
    /// Human3.6M and CMU exp-map files (see [`crate::rotation`]).
    ExpMap(Axis),
}

/// The order of a joint's three Euler-angle channels as BVH lists them: `ZXY` means the local rotation
/// is `Rz * Rx * Ry` applied to column vectors (Z outermost).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct RotationOrder(pub [Axis; 3]);

impl RotationOrder {
    /// All six orders whose axes are distinct.
    pub const ALL: [RotationOrder; 6] = {
        use Axis::*;
        [
            RotationOrder([X, Y, Z]),
            RotationOrder([X, Z, Y]),
            RotationOrder([Y, X, Z]),
            RotationOrder([Y, Z, X]),
            RotationOrder([Z, X, Y]),
            RotationOrder([Z, Y, X]),
        ]
    };
}

impl fmt::Display for RotationOrder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.iter().try_for_each(|a| write!(f, "{}", a.letter()))
    }
}

/// One joint of a skeleton.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// The joint's name (the BVH name, or a conventional one for exp-map data).
    pub name: String,
    /// Index of the parent joint; `None` for a root. Parents always come before their children.
    pub parent: Option<usize>,
    /// Rest offset from the parent joint, in the skeleton's length unit.
    pub offset: DVec3,
    /// The joint's columns in a frame, in order.
    pub channels: Vec<Channel>,
    /// The offset of the BVH `End Site` below this joint, if it has one.
    pub end_site: Option<DVec3>,
}

/// How one joint's local rotation is stored in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointRotation {
    /// The joint has no rotation channels.
    None,
    /// Three BVH Euler angles (degrees) in this order, at these frame columns.
    Euler(RotationOrder, [usize; 3]),
    /// An exp-map (radians, row-vector convention) at these frame columns (x, y, z).
    ExpMap([usize; 3]),
}

/// A validated joint hierarchy with the column layout of its frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Joint>", into = "Vec<Joint>")]
pub struct Skeleton {
    joints: Vec<Joint>,
    /// First frame column of each joint, plus the total at the end.
    starts: Vec<usize>,
}

impl Skeleton {
    /// Checks and wraps `joints`: parents must precede children, and a joint's rotation channels must
    /// be three distinct Euler axes or one exp-map x, y, z triple.
    pub fn new(joints: Vec<Joint>) -> Result<Self> {
        if joints.is_empty() {
            return Err(Error::invalid("skeleton", "has no joints"));
        }
        let mut starts = Vec::with_capacity(joints.len() + 1);
        let mut total = 0;
        for (i, joint) in joints.iter().enumerate() {
            if let Some(p) = joint.parent
                && p >= i
            {
                return Err(Error::invalid(
                    format!("skeleton joint {i} `{}`", joint.name),
                    format!("parent {p} does not come before the joint"),
                ));
            }
            starts.push(total);
            total += joint.channels.len();
        }
        starts.push(total);
        let skeleton = Skeleton { joints, starts };
        for j in 0..skeleton.joints.len() {
            skeleton.check_rotation(j)?;
        }
        Ok(skeleton)
    }

    fn check_rotation(&self, j: usize) -> Result<()> {
        let joint = &self.joints[j];
        let euler: Vec<Axis> = joint
            .channels
            .iter()
            .filter_map(|c| match c {
                Channel::Rotation(a) => Some(*a),
                _ => None,
            })
            .collect();
        let expmap: Vec<Axis> = joint
            .channels
            .iter()
            .filter_map(|c| match c {
                Channel::ExpMap(a) => Some(*a),
                _ => None,
            })
            .collect();
        let context = || format!("skeleton joint {j} `{}`", joint.name);
        let distinct = |a: &[Axis]| a.len() == 3 && a[0] != a[1] && a[1] != a[2] && a[0] != a[2];
        match (euler.len(), expmap.len()) {
            (0, 0) => Ok(()),
            (3, 0) if distinct(&euler) => Ok(()),
            (0, 3) if expmap == [Axis::X, Axis::Y, Axis::Z] => Ok(()),
            _ => Err(Error::invalid(
                context(),
                "rotation channels must be three distinct Euler axes or an exp-map x, y, z",
            )),
        }
    }

    /// The joints, parents first.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Always false: a skeleton has at least one joint.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of columns of a frame.
    pub fn num_channels(&self) -> usize {
        self.starts[self.joints.len()]
    }

    /// The frame columns of joint `j`.
    pub fn channel_range(&self, j: usize) -> Range<usize> {
        self.starts[j]..self.starts[j + 1]
    }

    /// Whether `other` has the same joints, hierarchy and channels (offsets may differ): frames of
    /// the two mean the same thing, so a model can learn from both.
    pub fn same_layout(&self, other: &Skeleton) -> bool {
        self.layout_difference(other).is_none()
    }

    /// The first way `other`'s layout differs from this one's, in words (this skeleton named
    /// first), for errors that must say more than "another skeleton"; `None` if they match.
    pub fn layout_difference(&self, other: &Skeleton) -> Option<String> {
        let parent =
            |s: &Skeleton, j: &Joint| j.parent.map_or("none".into(), |p| s.joints[p].name.clone());
        for (i, (a, b)) in self.joints.iter().zip(&other.joints).enumerate() {
            if a.name != b.name {
                return Some(format!(
                    "joint {} is `{}` against `{}`",
                    i + 1,
                    a.name,
                    b.name
                ));
            }
            if a.parent != b.parent {
                return Some(format!(
                    "`{}`'s parent is `{}` against `{}`",
                    a.name,
                    parent(self, a),
                    parent(other, b)
                ));
            }
            if a.channels != b.channels {
                let names = |j: &Joint| -> String {
                    let name = |c: &Channel| match c {
                        Channel::Position(a) => format!("{a:?}position"),
                        Channel::Rotation(a) => format!("{a:?}rotation"),
                        Channel::ExpMap(a) => format!("{a:?}expmap"),
                    };
                    j.channels.iter().map(name).collect::<Vec<_>>().join(" ")
                };
                return Some(format!(
                    "`{}`'s channels are {} against {}",
                    a.name,
                    names(a),
                    names(b)
                ));
            }
        }
        (self.joints.len() != other.joints.len()).then(|| {
            format!(
                "{} joints against {}",
                self.joints.len(),
                other.joints.len()
            )
        })
    }

    /// The index of the joint called `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// How joint `j`'s rotation is stored.
    pub fn rotation(&self, j: usize) -> JointRotation {
        let start = self.starts[j];
        let mut axes = [Axis::X; 3];
        let mut cols = [0; 3];
        let mut n = 0;
        let mut is_expmap = false;
        for (k, c) in self.joints[j].channels.iter().enumerate() {
            if let Channel::Rotation(a) | Channel::ExpMap(a) = c {
                is_expmap = matches!(c, Channel::ExpMap(_));
                axes[n] = *a;
                cols[n] = start + k;
                n += 1;
            }
        }
        match (n, is_expmap) {
            (0, _) => JointRotation::None,
            (_, false) => JointRotation::Euler(RotationOrder(axes), cols),
            (_, true) => JointRotation::ExpMap(cols),
        }
    }

    /// The body's root: from joint 0 down the hierarchy to the first joint with more than one
    /// child (joint 0 itself for Human3.6M and CMU's BVH, whose hips carry the legs and the
    /// spine). Some exporters put a ground-level joint above the hips (Bandai-Namco's
    /// `joint_Root`, which stays at the origin while `Hips` travels).
    pub fn body_root(&self) -> usize {
        let mut j = 0;
        loop {
            let mut children = (0..self.len()).filter(|&c| self.joints[c].parent == Some(j));
            match (children.next(), children.next()) {
                (Some(only), None) => j = only,
                // A single chain (no branch at all) has no better candidate than its first joint.
                (None, _) => return 0,
                _ => return j,
            }
        }
    }

    /// The head: the joint named so (in any case), else the first whose name holds "head".
    pub fn head(&self) -> Option<usize> {
        let name = |j: usize| self.joints[j].name.to_lowercase();
        (0..self.len())
            .find(|&j| name(j) == "head")
            .or_else(|| (0..self.len()).find(|&j| name(j).contains("head")))
    }

    /// Where joint `j` lies in the rest pose (every rotation zero): its offsets summed up to
    /// the root.
    pub fn rest_position(&self, j: usize) -> DVec3 {
        let mut p = DVec3::ZERO;
        let mut at = Some(j);
        while let Some(k) = at {
            p += self.joints[k].offset;
            at = self.joints[k].parent;
        }
        p
    }

    /// The feet: the joints named like a toe, else a foot, else an ankle (end sites aside).
    pub fn feet(&self) -> Vec<usize> {
        for word in ["toe", "foot", "ankle"] {
            let found: Vec<usize> = (0..self.len())
                .filter(|&j| {
                    let name = self.joints[j].name.to_lowercase();
                    name.contains(word) && !name.contains("site")
                })
                .collect();
            if !found.is_empty() {
                return found;
            }
        }
        Vec::new()
    }

    /// Every frame column that holds a BVH Euler angle (degrees), joint by joint.
    pub fn euler_columns(&self) -> Vec<usize> {
        (0..self.len())
            .flat_map(|j| {
                let channels = self.joints[j].channels.iter().enumerate();
                channels
                    .filter(|(_, c)| matches!(c, Channel::Rotation(_)))
                    .map(move |(k, _)| self.starts[j] + k)
            })
            .collect()
    }

    /// The frame columns of joint `j`'s translation channels, by axis.
    pub fn position_columns(&self, j: usize) -> [Option<usize>; 3] {
        let mut cols = [None; 3];
        for (k, c) in self.joints[j].channels.iter().enumerate() {
            if let Channel::Position(a) = c {
                cols[a.index()] = Some(self.starts[j] + k);
            }
        }
        cols
    }

    /// The 32-joint Human3.6M skeleton of the exp-map files (Martinez et al.'s forward kinematics),
    /// in millimetres: 99 channels, root translation and exp-map on joint 0, an exp-map on every other
    /// joint.
    pub fn h36m() -> Skeleton {
        expmap_skeleton(&H36M_JOINTS)
    }

    /// The 38-joint CMU skeleton of Li et al.'s exp-map files (117 channels, laid out like
    /// [`Skeleton::h36m`]), with the bone offsets of the LTD / HRI forward kinematics (70 x the ASF
    /// lengths, roughly millimetres). Joints are named after the ASF bone that starts at them.
    pub fn cmu_expmap() -> Skeleton {
        expmap_skeleton(&CMU_JOINTS)
    }
}

/// A skeleton whose root carries a translation and every joint an exp-map, from a table of
/// (name, parent or -1, offset).
fn expmap_skeleton(table: &[(&str, i32, [f64; 3])]) -> Skeleton {
    use Axis::*;
    let expmap = [Channel::ExpMap(X), Channel::ExpMap(Y), Channel::ExpMap(Z)];
    let translation = [
        Channel::Position(X),
        Channel::Position(Y),
        Channel::Position(Z),
    ];
    let joints = table
        .iter()
        .map(|&(name, parent, offset)| Joint {
            name: name.to_string(),
            parent: usize::try_from(parent).ok(),
            offset: DVec3::from_array(offset),
            channels: match parent {
                -1 => translation.iter().chain(&expmap).copied().collect(),
                _ => expmap.to_vec(),
            },
            end_site: None,
        })
        .collect();
    Skeleton::new(joints).expect("built-in skeleton tables are valid")
}

impl TryFrom<Vec<Joint>> for Skeleton {
    type Error = Error;
    fn try_from(joints: Vec<Joint>) -> Result<Self> {
        Skeleton::new(joints)
    }
}

impl From<Skeleton> for Vec<Joint> {
    fn from(s: Skeleton) -> Self {
        s.joints
    }
}

/// Name, parent (-1 for the root) and bone offset in mm of the Human3.6M joints, from the README of
/// the shared data (Martinez et al.'s `forward_kinematics.py`). Names follow the Human3.6M metadata;
/// `*Site` joints are end effectors with no motion of their own.
#[rustfmt::skip]
const H36M_JOINTS: [(&str, i32, [f64; 3]); 32] = [
    ("Hips", -1, [0.0, 0.0, 0.0]),
    ("RightUpLeg", 0, [-132.948591, 0.0, 0.0]),
    ("RightLeg", 1, [0.0, -442.894612, 0.0]),
    ("RightFoot", 2, [0.0, -454.206447, 0.0]),
    ("RightToeBase", 3, [0.0, 0.0, 162.767078]),
    ("RightToeSite", 4, [0.0, 0.0, 74.999437]),
    ("LeftUpLeg", 0, [132.948826, 0.0, 0.0]),
    ("LeftLeg", 6, [0.0, -442.894413, 0.0]),
    ("LeftFoot", 7, [0.0, -454.206590, 0.0]),
    ("LeftToeBase", 8, [0.0, 0.0, 162.767426]),
    ("LeftToeSite", 9, [0.0, 0.0, 74.999948]),
    ("Spine", 0, [0.0, 0.1, 0.0]),
    ("Spine1", 11, [0.0, 233.383263, 0.0]),
    ("Neck", 12, [0.0, 257.077681, 0.0]),
    ("Head", 13, [0.0, 121.134938, 0.0]),
    ("HeadSite", 14, [0.0, 115.002227, 0.0]),
    ("LeftShoulder", 12, [0.0, 257.077681, 0.0]),
    ("LeftArm", 16, [0.0, 151.034226, 0.0]),
    ("LeftForeArm", 17, [0.0, 278.882773, 0.0]),
    ("LeftHand", 18, [0.0, 251.733451, 0.0]),
    ("LeftHandThumb", 19, [0.0, 0.0, 0.0]),
    ("LeftThumbSite", 20, [0.0, 0.0, 99.999627]),
    ("LeftWristEnd", 19, [0.0, 100.000188, 0.0]),
    ("LeftWristSite", 22, [0.0, 0.0, 0.0]),
    ("RightShoulder", 12, [0.0, 257.077681, 0.0]),
    ("RightArm", 24, [0.0, 151.031437, 0.0]),
    ("RightForeArm", 25, [0.0, 278.892924, 0.0]),
    ("RightHand", 26, [0.0, 251.728680, 0.0]),
    ("RightHandThumb", 27, [0.0, 0.0, 0.0]),
    ("RightThumbSite", 28, [0.0, 0.0, 99.999888]),
    ("RightWristEnd", 27, [0.0, 137.499922, 0.0]),
    ("RightWristSite", 30, [0.0, 0.0, 0.0]),
];

/// Name, parent (-1 for the root) and bone offset of the 38 joints of Li et al.'s CMU exp-map data,
/// as in the CMU forward kinematics of LTD / HRI (their `_some_variables_cmu`, 70 x the listed values).
#[rustfmt::skip]
const CMU_JOINTS: [(&str, i32, [f64; 3]); 38] = [
    ("root", -1, [0.0, 0.0, 0.0]),
    ("lhipjoint", 0, [0.0, 0.0, 0.0]),
    ("lfemur", 1, [115.9718, -126.1974, 43.7339]),
    ("ltibia", 2, [181.804, -499.5032, 0.0]),
    ("lfoot", 3, [174.4652, -479.339, 0.0]),
    ("ltoes", 4, [13.7928, -37.8952, 150.2067]),
    ("ltoes_site", 5, [0.0, 0.0, 77.8743]),
    ("rhipjoint", 0, [0.0, 0.0, 0.0]),
    ("rfemur", 7, [-112.749, -126.1974, 43.7332]),
    ("rtibia", 8, [-181.6514, -499.0839, 0.0]),
    ("rfoot", 9, [-172.746, -474.6168, 0.0]),
    ("rtoes", 10, [-16.1168, -44.2806, 149.3576]),
    ("rtoes_site", 11, [0.0, 0.0, 78.0983]),
    ("lowerback", 0, [0.0, 0.0, 0.0]),
    ("upperback", 13, [1.3727, 143.815, -9.8784]),
    ("thorax", 14, [0.7147, 144.5052, -4.1447]),
    ("lowerneck", 15, [0.0, 0.0, 0.0]),
    ("upperneck", 16, [0.4991, 109.6977, 10.4776]),
    ("head", 17, [2.4003, 109.2287, -7.0042]),
    ("head_site", 18, [0.9135, 113.792, -3.6855]),
    ("lclavicle", 15, [0.0, 0.0, 0.0]),
    ("lhumerus", 20, [247.9435, 63.3052, -12.1548]),
    ("lradius", 21, [340.5591, 0.0, 0.0]),
    ("lwrist", 22, [234.8878, 0.0, 0.0]),
    ("lhand", 23, [0.0, 0.0, 0.0]),
    ("lfingers", 24, [46.2819, 0.0, 0.0]),
    ("lfingers_site", 25, [37.3142, 0.0, 0.0]),
    ("lthumb", 23, [0.0, 0.0, 0.0]),
    ("lthumb_site", 27, [37.884, 0.0, 37.884]),
    ("rclavicle", 15, [0.0, 0.0, 0.0]),
    ("rhumerus", 29, [-244.8614, 53.1958, -22.8312]),
    ("rradius", 30, [-351.8543, 0.0, 0.0]),
    ("rwrist", 31, [-235.5017, 0.0, 0.0]),
    ("rhand", 32, [0.0, 0.0, 0.0]),
    ("rfingers", 33, [-51.1287, 0.0, 0.0]),
    ("rfingers_site", 34, [-41.2209, 0.0, 0.0]),
    ("rthumb", 32, [0.0, 0.0, 0.0]),
    ("rthumb_site", 36, [-41.8502, 0.0, 41.8502]),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_layout_difference_names_the_first_joint_that_differs() {
        let h36m = Skeleton::h36m();
        assert_eq!(h36m.layout_difference(&h36m), None);
        let mut renamed = h36m.clone();
        renamed.joints[2].name = "knee".into();
        let said = h36m.layout_difference(&renamed).unwrap();
        assert!(said.starts_with("joint 3 is `"), "{said}");
        assert!(said.ends_with("against `knee`"), "{said}");
        let mut fewer = h36m.clone();
        fewer.joints.pop();
        assert_eq!(
            h36m.layout_difference(&fewer).as_deref(),
            Some("32 joints against 31")
        );
        let mut turned = h36m.clone();
        turned.joints[1].channels.reverse();
        let said = h36m.layout_difference(&turned).unwrap();
        assert!(
            said.contains("channels are Xexpmap Yexpmap Zexpmap against Zexpmap"),
            "{said}"
        );
    }

    #[test]
    fn h36m_layout_matches_the_99_columns() {
        let s = Skeleton::h36m();
        assert_eq!(s.len(), 32);
        assert_eq!(s.num_channels(), 99);
        assert_eq!(s.rotation(0), JointRotation::ExpMap([3, 4, 5]));
        assert_eq!(s.rotation(31), JointRotation::ExpMap([96, 97, 98]));
        assert_eq!(Skeleton::cmu_expmap().num_channels(), 117);
        assert_eq!(s.position_columns(0), [Some(0), Some(1), Some(2)]);
        let parents: Vec<i32> = s
            .joints()
            .iter()
            .map(|j| j.parent.map_or(-1, |p| p as i32))
            .collect();
        assert_eq!(
            parents,
            [
                -1, 0, 1, 2, 3, 4, 0, 6, 7, 8, 9, 0, 11, 12, 13, 14, 12, 16, 17, 18, 19, 20, 19,
                22, 12, 24, 25, 26, 27, 28, 27, 30
            ]
        );
    }

    #[test]
    fn rejects_child_before_parent_and_bad_rotation_channels() {
        let joint = |parent, channels| Joint {
            name: "j".into(),
            parent,
            offset: DVec3::ZERO,
            channels,
            end_site: None,
        };
        let err = Skeleton::new(vec![joint(Some(0), vec![])]).unwrap_err();
        assert!(err.to_string().contains("parent 0"), "{err}");
        let twice_x = vec![
            Channel::Rotation(Axis::X),
            Channel::Rotation(Axis::X),
            Channel::Rotation(Axis::Y),
        ];
        assert!(Skeleton::new(vec![joint(None, twice_x)]).is_err());
    }
}
