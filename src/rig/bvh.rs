//! A moved motion as a [`Skeleton`] and [`Clip`] on the rig's own joints, for the BVH writer:
//! the rig's rest pose becomes the skeleton's (offsets are the rest positions' differences, in
//! world axes, so every rest rotation is the identity) and each joint's local rotation is its
//! parent's world delta undone from its own. A joint that moves against its parent (the hips
//! under a still root joint) gets position channels.

use glam::{DQuat, DVec3};

use super::transfer::Moved;
use super::Rig;
use crate::error::{Error, Result};
use crate::motion::skeleton::{Joint, JointId};
use crate::motion::{Clip, Skeleton};

/// The rig as a skeleton (joints parents first, named as in the rig) with `moved` as its clip;
/// `name` names the skeleton.
pub fn skeleton_and_clip(rig: &Rig, moved: &Moved, name: &str) -> Result<(Skeleton, Clip)> {
    let roots = rig.roots();
    if roots.len() != 1 {
        return Err(Error::Clip(format!(
            "a BVH has one root; the rig has {}",
            roots.len()
        )));
    }
    let order = rig.order();
    let mut slot = vec![usize::MAX; rig.joints.len()];
    for (k, &j) in order.iter().enumerate() {
        slot[j] = k;
    }
    let children = rig.children();
    let joints: Vec<Joint> = order
        .iter()
        .map(|&j| {
            let rj = &rig.joints[j];
            Joint {
                name: rj.name.clone(),
                parent: rj.parent.map(|p| JointId(slot[p])),
                offset: rj.parent.map_or(rj.rest, |p| rj.rest - rig.joints[p].rest),
                end_site: (children[j].is_empty())
                    .then(|| rj.end.map(|e| e - rj.rest))
                    .flatten(),
            }
        })
        .collect();
    let skeleton = Skeleton::new(name, joints)?;
    let n = rig.joints.len();
    let frames = moved.frames();
    let mut rotations = Vec::with_capacity(frames * n);
    let mut root = Vec::with_capacity(frames);
    for t in 0..frames {
        let d = &moved.delta[t * n..(t + 1) * n];
        for &j in &order {
            let parent = rig.joints[j].parent.map_or(DQuat::IDENTITY, |p| d[p]);
            rotations.push(parent.inverse() * d[j]);
        }
        root.push(moved.position[t * n + order[0]]);
    }
    let mut clip = Clip::new(moved.fps, n, root, rotations)?;
    // A joint below the root that moves against its parent (the hips under a still root
    // joint) keeps its path as an animated offset: six channels in the BVH.
    let size = rig
        .joints
        .iter()
        .map(|j| j.rest.length())
        .fold(1e-9, f64::max);
    for (k, &j) in order.iter().enumerate().skip(1) {
        let Some(p) = rig.joints[j].parent else {
            continue;
        };
        let track: Vec<DVec3> = (0..frames)
            .map(|t| {
                let (a, b) = (t * n + p, t * n + j);
                moved.delta[a].inverse() * (moved.position[b] - moved.position[a])
            })
            .collect();
        let offset = skeleton.joints()[k].offset;
        if track.iter().any(|o| o.distance(offset) > 1e-9 * size) {
            clip.set_animated_offset(JointId(k), track)?;
        }
    }
    Ok((skeleton, clip))
}
