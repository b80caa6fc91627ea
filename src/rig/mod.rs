//! A user's character rig (issue 19's first part): its joints as a file holds them, and the map
//! from its joints to the body parts omg animates ([`map`]): root, spine, neck, head, tail and
//! four legs, found from names in the common conventions and from the topology and rest pose.
//!
//! - [`gltf`]: a rig from a glTF binary's first skin (rest pose from the nodes' transforms);
//!   [`gltf_pack`] packs a `.gltf` with its buffers and images into one.
//! - [`map`]: the automatic joint map and its report (`omg rig inspect`); [`joint_map`]: a
//!   user's TOML map that overrides it part by part.
//! - [`transfer`]: a motion moved onto a rig (world rotations and positions per frame), with
//!   [`chain`]'s arc-length sampling and leg IK.
//! - [`character`]: a character file read and mapped, and a motion retargeted onto it.
//! - [`usd_rig`]: a USD character's skeleton, and the motion as a layer over the user's file.
//! - [`fidelity`]: how closely the moved motion follows its source.
//! - [`gltf_write`], [`usd_write`] and [`bvh`]: the moved motion written as an animation added
//!   to the user's glTF binary, as UsdSkel with the character's skinned meshes, or as a BVH on
//!   the rig's skeleton.

pub mod bvh;
pub mod chain;
pub mod character;
pub mod fidelity;
pub mod gltf;
pub mod gltf_pack;
pub mod gltf_write;
pub mod joint_map;
pub mod map;
pub mod transfer;
pub mod usd_rig;
pub mod usd_write;

use glam::{DQuat, DVec3};

use crate::motion::fk::Transform;
use crate::motion::skeleton::{JointId, Skeleton};

/// One joint of a rig.
#[derive(Clone, Debug, PartialEq)]
pub struct RigJoint {
    /// Its name in the file.
    pub name: String,
    /// Its parent's index, `None` for a root.
    pub parent: Option<usize>,
    /// Its rest position in the file's world space (the file's units; Y up).
    pub rest: DVec3,
    /// Its rest orientation in the file's world space (a glTF node's composed rotation; a BVH
    /// joint's world rotation in the frame taken as rest).
    pub rest_rotation: DQuat,
    /// Where its end site is at rest (a BVH leaf's `End Site`: the paw's sole or the head's
    /// top), when the file says.
    pub end: Option<DVec3>,
}

impl RigJoint {
    /// Its lowest point at rest: the end site when it has one, else the joint.
    pub fn tip(&self) -> DVec3 {
        self.end.unwrap_or(self.rest)
    }
}

/// A character rig: joints in file order, parents before or after their children.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    /// The joints.
    pub joints: Vec<RigJoint>,
}

impl Rig {
    /// The rig of `skeleton` posed by `world` (its joints' world transforms, one per joint, as
    /// [`crate::motion::fk::pose_world`] gives them): names, parents, positions, orientations and
    /// end sites.
    pub fn from_pose(skeleton: &Skeleton, world: &[Transform]) -> Rig {
        let joints = skeleton
            .joints()
            .iter()
            .enumerate()
            .zip(world)
            .map(|((i, j), w)| RigJoint {
                name: j.name.clone(),
                parent: j.parent.map(|p| p.0),
                rest: w.translation,
                rest_rotation: w.rotation,
                end: skeleton
                    .is_leaf(JointId(i))
                    .then(|| w.translation + w.rotation * skeleton.end_site_or_default(JointId(i))),
            })
            .collect();
        Rig { joints }
    }

    /// The joints in an order that puts every parent before its children (roots first, then
    /// breadth first); joints on a parent cycle are left out.
    pub fn order(&self) -> Vec<usize> {
        let children = self.children();
        let mut out = self.roots();
        let mut at = 0;
        while at < out.len() {
            out.extend(children[out[at]].iter().copied());
            at += 1;
        }
        out
    }

    /// The children of each joint, in file order.
    pub fn children(&self) -> Vec<Vec<usize>> {
        let mut out = vec![Vec::new(); self.joints.len()];
        for (i, j) in self.joints.iter().enumerate() {
            if let Some(p) = j.parent {
                out[p].push(i);
            }
        }
        out
    }

    /// The joints without a parent.
    pub fn roots(&self) -> Vec<usize> {
        (0..self.joints.len())
            .filter(|&i| self.joints[i].parent.is_none())
            .collect()
    }

    /// Joint `i` and its ancestors up to the root, `i` first.
    pub fn ancestry(&self, i: usize) -> Vec<usize> {
        let mut out = vec![i];
        while let Some(p) = self.joints[*out.last().expect("nonempty")].parent {
            if out.contains(&p) {
                break;
            }
            out.push(p);
        }
        out
    }
}
