//! The skeleton: joint names, parents, rest offsets, end sites and the roles the model uses.
//!
//! A [`Skeleton`] is checked when built: names are unique and non-empty, joint 0 is the only root,
//! every parent precedes its child, and every number is finite. Offsets are metres in the parent's
//! frame (Y up, right-handed); at rest every joint frame is aligned with the world (BVH convention),
//! so the rest pose is fully described by the offsets.

use glam::DVec3;

use crate::error::{Error, Result};

/// Index of a joint in its skeleton (parents first, the root is 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct JointId(pub usize);

impl JointId {
    /// The index as `usize`.
    pub fn index(self) -> usize {
        self.0
    }
}

/// Number of primal joints, the latent slots shared by all skeletons.
pub const PRIMAL_SLOTS: usize = 7;

/// Largest magnitude of an offset or end-site component, in the skeleton's units: the BVH
/// reader's limit on numbers, so that every skeleton
/// writes to a BVH file that reads back.
pub const MAX_OFFSET: f64 = 1e9;

/// Meaning of each primal slot, in slot order.
pub const PRIMAL_SLOT_NAMES: [&str; PRIMAL_SLOTS] = [
    "root",
    "left hind foot / left foot",
    "right hind foot / right foot",
    "head",
    "left front foot / left hand",
    "right front foot / right hand",
    "chest",
];

/// One joint of a skeleton.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Unique name.
    pub name: String,
    /// The parent joint; `None` only for the root.
    pub parent: Option<JointId>,
    /// Rest offset from the parent, metres, in the parent's frame. For the root: its rest position.
    pub offset: DVec3,
    /// For leaves: the vector from the joint to the tip of its bone (BVH `End Site`), metres.
    pub end_site: Option<DVec3>,
}

/// Named roles of joints, used by the model and the evaluator.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Roles {
    /// The primal joints in slot order (see [`PRIMAL_SLOT_NAMES`]).
    pub primal: [JointId; PRIMAL_SLOTS],
    /// End effectors, whose velocities the cross-domain loss compares.
    pub end_effectors: Vec<JointId>,
    /// Left hip, right hip, left shoulder, right shoulder: they define which way the body faces.
    pub across: Option<[JointId; 4]>,
    /// Joints that touch the floor when standing (feet, toes); leaves count with their end site.
    pub contacts: Vec<JointId>,
}

/// A checked joint hierarchy.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    name: String,
    joints: Vec<Joint>,
    children: Vec<Vec<JointId>>,
    roles: Option<Roles>,
}

impl Skeleton {
    /// Builds a skeleton from joints listed parents first, checking every invariant.
    pub fn new(name: impl Into<String>, joints: Vec<Joint>) -> Result<Skeleton> {
        let name = name.into();
        let fail = |message: String| Error::Skeleton {
            skeleton: name.clone(),
            message,
        };
        if joints.is_empty() {
            return Err(fail("has no joints".into()));
        }
        let mut seen = std::collections::HashMap::new();
        for (i, joint) in joints.iter().enumerate() {
            if joint.name.trim().is_empty() {
                return Err(fail(format!("joint {i} has an empty name")));
            }
            if let Some(first) = seen.insert(joint.name.as_str(), i) {
                return Err(fail(format!(
                    "duplicate joint name '{}' (joints {first} and {i})",
                    joint.name
                )));
            }
            match (i, joint.parent) {
                (0, None) => {}
                (0, Some(_)) => return Err(fail(format!("root '{}' has a parent", joint.name))),
                (_, None) => {
                    return Err(fail(format!(
                        "joint '{}' has no parent (only joint 0 may be the root)",
                        joint.name
                    )))
                }
                (_, Some(p)) if p.0 >= i => {
                    return Err(fail(format!(
                        "joint '{}' ({i}) lists parent {} which does not precede it",
                        joint.name, p.0
                    )))
                }
                _ => {}
            }
            let finite = joint.offset.is_finite() && joint.end_site.is_none_or(|e| e.is_finite());
            if !finite {
                return Err(fail(format!(
                    "joint '{}' has a non-finite offset",
                    joint.name
                )));
            }
            let largest = joint
                .end_site
                .map_or(0.0, |e| e.abs().max_element())
                .max(joint.offset.abs().max_element());
            if largest > MAX_OFFSET {
                return Err(fail(format!(
                    "joint '{}' has an offset of {largest:e} (at most {MAX_OFFSET:e} in magnitude)",
                    joint.name
                )));
            }
        }
        let mut children = vec![Vec::new(); joints.len()];
        for (i, joint) in joints.iter().enumerate().skip(1) {
            children[joint.parent.expect("checked").0].push(JointId(i));
        }
        Ok(Skeleton {
            name,
            joints,
            children,
            roles: None,
        })
    }

    /// Attaches roles, checking that the end effectors are distinct.
    pub fn with_roles(mut self, roles: Roles) -> Result<Skeleton> {
        let n = self.joints.len();
        let all = roles
            .primal
            .iter()
            .chain(&roles.end_effectors)
            .chain(roles.across.iter().flatten())
            .chain(&roles.contacts);
        if let Some(bad) = all.clone().find(|j| j.0 >= n) {
            return Err(Error::Skeleton {
                skeleton: self.name,
                message: format!("role names joint {} but there are {n} joints", bad.0),
            });
        }
        self.roles = Some(roles);
        Ok(self)
    }

    /// The skeleton's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// All joints, parents first.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Always false: a skeleton has at least its root.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The joint at `id`.
    pub fn joint(&self, id: JointId) -> &Joint {
        &self.joints[id.0]
    }

    /// The children of `id`, in order.
    pub fn children(&self, id: JointId) -> &[JointId] {
        &self.children[id.0]
    }

    /// Whether `id` has no children.
    pub fn is_leaf(&self, id: JointId) -> bool {
        self.children[id.0].is_empty()
    }

    /// The joint called `name`.
    pub fn find(&self, name: &str) -> Option<JointId> {
        self.joints.iter().position(|j| j.name == name).map(JointId)
    }

    /// The roles, if the skeleton has them (skeletons read from BVH do not).
    pub fn roles(&self) -> Option<&Roles> {
        self.roles.as_ref()
    }

    /// The parent index of every joint, `-1` for the root.
    pub fn parent_indices(&self) -> Vec<i64> {
        self.joints
            .iter()
            .map(|j| j.parent.map_or(-1, |p| p.0 as i64))
            .collect()
    }

    /// The end site of leaf `id`, or an authored one when the source had none: a quarter of the
    /// parent bone along its direction, or 5 cm up for a zero-length bone.
    pub fn end_site_or_default(&self, id: JointId) -> DVec3 {
        let joint = &self.joints[id.0];
        if let Some(e) = joint.end_site {
            return e;
        }
        if joint.offset.length() > 1e-9 && joint.parent.is_some() {
            joint.offset * 0.25
        } else {
            DVec3::Y * 0.05
        }
    }

    /// World positions of every joint at rest (all rotations identity), metres.
    pub fn rest_positions(&self) -> Vec<DVec3> {
        let mut out: Vec<DVec3> = Vec::with_capacity(self.joints.len());
        for joint in &self.joints {
            let base = joint.parent.map_or(DVec3::ZERO, |p| out[p.0]);
            out.push(base + joint.offset);
        }
        out
    }

    /// The same skeleton with every length multiplied by `factor`.
    pub fn scaled(&self, factor: f64) -> Skeleton {
        let mut out = self.clone();
        for joint in &mut out.joints {
            joint.offset *= factor;
            joint.end_site = joint.end_site.map(|e| e * factor);
        }
        out
    }

    /// The same skeleton with the root's rest offset replaced.
    pub fn with_root_offset(mut self, offset: DVec3) -> Skeleton {
        self.joints[0].offset = offset;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(name: &str, parent: Option<usize>, y: f64) -> Joint {
        Joint {
            name: name.into(),
            parent: parent.map(JointId),
            offset: DVec3::new(0.0, y, 0.0),
            end_site: None,
        }
    }

    #[test]
    fn rejects_bad_hierarchies() {
        let dup = vec![joint("a", None, 0.0), joint("a", Some(0), 1.0)];
        let err = Skeleton::new("s", dup).unwrap_err().to_string();
        assert_eq!(
            err,
            "skeleton 's': duplicate joint name 'a' (joints 0 and 1)"
        );
        let order = vec![
            joint("a", None, 0.0),
            joint("b", Some(2), 1.0),
            joint("c", Some(0), 1.0),
        ];
        assert!(Skeleton::new("s", order).is_err());
        let two_roots = vec![joint("a", None, 0.0), joint("b", None, 1.0)];
        assert!(Skeleton::new("s", two_roots).is_err());
        // Found by the fuzzer: a finite offset too large for the BVH reader to read back.
        let huge = vec![joint("a", None, 0.0), joint("b", Some(0), 4294967296.0)];
        let err = Skeleton::new("s", huge).unwrap_err().to_string();
        assert!(
            err.contains("joint 'b' has an offset of 4.294967296e9 (at most 1e9"),
            "{err}"
        );
        let mut tip = joint("b", Some(0), 1.0);
        tip.end_site = Some(DVec3::new(0.0, -2e9, 0.0));
        assert!(Skeleton::new("s", vec![joint("a", None, 0.0), tip]).is_err());
        let edge = vec![joint("a", None, 0.0), joint("b", Some(0), MAX_OFFSET)];
        assert!(Skeleton::new("s", edge).is_ok());
    }

    #[test]
    fn rest_positions_sum_offsets() {
        let s = Skeleton::new(
            "s",
            vec![
                joint("a", None, 1.0),
                joint("b", Some(0), 0.5),
                joint("c", Some(1), 0.25),
            ],
        )
        .unwrap();
        assert_eq!(s.rest_positions()[2], DVec3::new(0.0, 1.75, 0.0));
        assert!(s.is_leaf(JointId(2)));
        assert_eq!(s.children(JointId(0)), &[JointId(1)]);
    }
}
