//! A user's character rig (issue 19's first part): its joints as a file holds them, and the map
//! from its joints to the body parts omg animates ([`map`]): root, spine, neck, head, tail and
//! four legs, found from names in the common conventions and from the topology and rest pose.
//!
//! - [`gltf`]: a rig from a glTF binary's first skin (rest pose from the nodes' transforms).
//! - [`map`]: the automatic joint map and its report (`omg rig inspect`).

pub mod gltf;
pub mod map;

use glam::DVec3;

/// One joint of a rig.
#[derive(Clone, Debug, PartialEq)]
pub struct RigJoint {
    /// Its name in the file.
    pub name: String,
    /// Its parent's index, `None` for a root.
    pub parent: Option<usize>,
    /// Its rest position in the file's world space (the file's units; Y up).
    pub rest: DVec3,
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
