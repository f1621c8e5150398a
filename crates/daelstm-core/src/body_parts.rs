//! The body's five parts: the torso, both arms and both legs. They are the main joints of the
//! paper's dependency graph (section 4.5) and the nodes of Jain et al.'s S-RNN. A joint's part
//! comes from its name, so that BVH skeletons of other studios split too.

use crate::error::{Error, Result};
use crate::skeleton::Skeleton;

/// One of the body's five parts, in the paper's order of main joints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BodyPart {
    /// The right leg, from the hip down.
    RightLeg,
    /// The left leg.
    LeftLeg,
    /// The torso: hips, spine, neck and head.
    Torso,
    /// The left arm, from the collar bone out.
    LeftArm,
    /// The right arm.
    RightArm,
}

impl BodyPart {
    /// All five, in the paper's order.
    pub const ALL: [BodyPart; 5] = [
        BodyPart::RightLeg,
        BodyPart::LeftLeg,
        BodyPart::Torso,
        BodyPart::LeftArm,
        BodyPart::RightArm,
    ];

    /// The part's name: the paper's main joint names, with the torso as its spine.
    pub const fn name(self) -> &'static str {
        match self {
            BodyPart::RightLeg => "RightLeg",
            BodyPart::LeftLeg => "LeftLeg",
            BodyPart::Torso => "Spine",
            BodyPart::LeftArm => "LeftArm",
            BodyPart::RightArm => "RightArm",
        }
    }

    /// The part a joint's name says it belongs to, by common BVH naming; `None` for a name that
    /// says nothing, and for fingers, thumbs and end sites.
    ///
    /// A limb joint has a side (`Left` / `Right`, a `_L` / `.R` token, or an `l` / `r` prefix
    /// before a body-part word as in CMU's `lhumerus` or `RHipJoint`) and a leg word (hip, upleg,
    /// thigh, femur, leg, knee, tibia, shin, calf, ankle, foot, toe) or an arm word (collar,
    /// clavicle, shoulder, arm, humerus, elbow, radius, ulna, wrist, hand). A torso joint has no
    /// side and is named spine, back, chest, thorax, torso, abdomen, neck or head.
    pub fn of_name(name: &str) -> Option<BodyPart> {
        let lower = name.to_lowercase();
        if SKIP.iter().any(|w| lower.contains(w)) {
            return None;
        }
        // Some(true) for a leg word, Some(false) for an arm word.
        let part = if LEG.iter().any(|w| lower.contains(w)) {
            Some(true)
        } else if ARM.iter().any(|w| lower.contains(w)) {
            Some(false)
        } else {
            None
        };
        let tokens: Vec<&str> = lower
            .split(|c: char| !c.is_ascii_alphanumeric())
            .filter(|t| !t.is_empty())
            .collect();
        let side = if lower.contains("left") || tokens.contains(&"l") {
            Some(true)
        } else if lower.contains("right") || tokens.contains(&"r") {
            Some(false)
        } else {
            // An `l` / `r` prefix only where a body-part word follows it directly (`lhumerus`,
            // not `lowerback`).
            let limb_word = |rest: &str| LEG.iter().chain(&ARM).any(|w| rest.starts_with(w));
            tokens.iter().find_map(|t| match t.split_at_checked(1) {
                Some(("l", rest)) if limb_word(rest) => Some(true),
                Some(("r", rest)) if limb_word(rest) => Some(false),
                _ => None,
            })
        };
        match (side, part) {
            (Some(true), Some(true)) => Some(BodyPart::LeftLeg),
            (Some(false), Some(true)) => Some(BodyPart::RightLeg),
            (Some(true), Some(false)) => Some(BodyPart::LeftArm),
            (Some(false), Some(false)) => Some(BodyPart::RightArm),
            (None, _) if SPINE.iter().any(|w| lower.contains(w)) => Some(BodyPart::Torso),
            _ => None,
        }
    }

    /// Every joint's part, in the skeleton's joint order: the part its name says, else its
    /// parent's, else the torso's (the root, and joints named for nothing above the limbs). An
    /// error names a part that no joint is named for: such a skeleton cannot be split.
    pub fn split(skeleton: &Skeleton) -> Result<Vec<BodyPart>> {
        let mut parts: Vec<BodyPart> = Vec::with_capacity(skeleton.joints().len());
        for joint in skeleton.joints() {
            // Parents come first, so a parent's part is known.
            let inherited = joint.parent.map_or(BodyPart::Torso, |p| parts[p]);
            parts.push(BodyPart::of_name(&joint.name).unwrap_or(inherited));
        }
        let named: Vec<BodyPart> = skeleton
            .joints()
            .iter()
            .filter_map(|j| BodyPart::of_name(&j.name))
            .collect();
        if let Some(missing) = BodyPart::ALL
            .into_iter()
            .filter(|p| *p != BodyPart::Torso)
            .find(|p| !named.contains(p))
        {
            return Err(Error::invalid(
                "body parts",
                format!(
                    "no joint of the skeleton (root `{}`) is named like a {}: name the joints \
                     Left/Right with a leg or arm word, e.g. LeftUpLeg, RightForeArm",
                    skeleton.joints()[0].name,
                    missing.name()
                ),
            ));
        }
        Ok(parts)
    }
}

const SKIP: [&str; 8] = [
    "finger", "thumb", "index", "middle", "ring", "pinky", "site", "end",
];
const LEG: [&str; 13] = [
    "hip", "upleg", "upperleg", "thigh", "femur", "leg", "knee", "tibia", "shin", "calf", "ankle",
    "foot", "toe",
];
const ARM: [&str; 10] = [
    "collar", "clavicle", "shoulder", "arm", "humerus", "elbow", "radius", "ulna", "wrist", "hand",
];
const SPINE: [&str; 8] = [
    "spine", "back", "chest", "thorax", "torso", "abdomen", "neck", "head",
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::bvh::load_bvh;

    fn fixture(path: &str) -> Skeleton {
        let path = format!("{}/../../tests/fixtures/{path}", env!("CARGO_MANIFEST_DIR"));
        (*load_bvh(path).unwrap().skeleton).clone()
    }

    /// The joints of `part`, by name.
    fn joints_of(skeleton: &Skeleton, parts: &[BodyPart], part: BodyPart) -> Vec<String> {
        let joints = skeleton.joints().iter().zip(parts);
        joints
            .filter(|(_, p)| **p == part)
            .map(|(j, _)| j.name.clone())
            .collect()
    }

    /// Every joint of Human3.6M's 32 and of the shipped BVH rigs lands in one part, each part
    /// holds joints, and the limbs hold what their names say, fingers and end sites included.
    #[test]
    fn every_joint_of_the_shared_skeletons_has_one_part() {
        let h36m = Skeleton::h36m();
        let parts = BodyPart::split(&h36m).unwrap();
        assert_eq!(parts.len(), 32);
        assert_eq!(
            joints_of(&h36m, &parts, BodyPart::LeftArm),
            [
                "LeftShoulder",
                "LeftArm",
                "LeftForeArm",
                "LeftHand",
                "LeftHandThumb",
                "LeftThumbSite",
                "LeftWristEnd",
                "LeftWristSite"
            ]
        );
        assert_eq!(
            joints_of(&h36m, &parts, BodyPart::Torso),
            ["Hips", "Spine", "Spine1", "Neck", "Head", "HeadSite"]
        );
        assert_eq!(
            joints_of(&h36m, &parts, BodyPart::RightLeg),
            [
                "RightUpLeg",
                "RightLeg",
                "RightFoot",
                "RightToeBase",
                "RightToeSite"
            ]
        );
        for rig in [
            "cmu/131_01.bvh",
            "bandai/dataset-1_walk_normal_002.bvh",
            "bandai2/dataset-2_walk_normal_008.bvh",
        ] {
            let skeleton = fixture(rig);
            let parts = BodyPart::split(&skeleton).unwrap();
            assert_eq!(parts.len(), skeleton.joints().len(), "{rig}");
            for part in BodyPart::ALL {
                let joints = joints_of(&skeleton, &parts, part);
                assert!(joints.len() >= 3, "{rig}: {part:?} has {joints:?}");
                let side = match part {
                    BodyPart::LeftLeg | BodyPart::LeftArm => "l",
                    BodyPart::RightLeg | BodyPart::RightArm => "r",
                    BodyPart::Torso => continue,
                };
                // A limb's joints all start or end with its side, or inherit it (fingers).
                let first = joints[0].to_lowercase();
                assert!(
                    first.starts_with(side) || first.ends_with(side),
                    "{rig}: {part:?} starts with {first}"
                );
            }
        }
    }

    /// A skeleton with no arm names cannot be split, and the error says which part is missing.
    #[test]
    fn a_skeleton_without_arms_is_refused_by_part() {
        let joint = |name: &str, parent| crate::skeleton::Joint {
            name: name.into(),
            parent,
            offset: glam::DVec3::X,
            channels: Vec::new(),
            end_site: None,
        };
        let legs = Skeleton::new(vec![
            joint("Hips", None),
            joint("LeftUpLeg", Some(0)),
            joint("RightUpLeg", Some(0)),
        ]);
        let error = BodyPart::split(&legs.unwrap()).unwrap_err().to_string();
        assert!(error.contains("named like a LeftArm"), "{error}");
    }
}
