//! Forward kinematics: (skeleton, clip) → world transforms and positions.
//!
//! Parents precede children, so one pass in joint order suffices (as in smplx's
//! `batch_rigid_transform`). World transform of joint j: `W_j = W_parent · T(t_j) · R(q_j)` where
//! `t_j` is the local translation ([`Clip::local_translation`]) and `q_j` the local rotation.

use glam::{DMat4, DQuat, DVec3};

use crate::motion::clip::Clip;
use crate::motion::skeleton::{JointId, Skeleton};

/// A rigid transform: rotation then translation (`p ↦ rotation·p + translation`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Unit rotation.
    pub rotation: DQuat,
    /// Translation, metres.
    pub translation: DVec3,
}

impl Transform {
    /// The identity transform.
    pub const IDENTITY: Transform = Transform {
        rotation: DQuat::IDENTITY,
        translation: DVec3::ZERO,
    };

    /// `self · child`: `child` expressed in `self`'s parent space.
    pub fn compose(&self, child: &Transform) -> Transform {
        Transform {
            rotation: self.rotation * child.rotation,
            translation: self.translation + self.rotation * child.translation,
        }
    }

    /// The 4×4 matrix (column-major, column vectors).
    pub fn to_matrix(&self) -> DMat4 {
        DMat4::from_rotation_translation(self.rotation, self.translation)
    }
}

/// World transforms of every joint at `frame`, written into `out` (length = joints).
pub fn pose_world(skeleton: &Skeleton, clip: &Clip, frame: usize, out: &mut Vec<Transform>) {
    out.clear();
    let pose = clip.pose(frame);
    for (j, joint) in skeleton.joints().iter().enumerate() {
        let local = Transform {
            rotation: pose[j],
            translation: clip.local_translation(skeleton, frame, JointId(j)),
        };
        let world = match joint.parent {
            Some(p) => out[p.0].compose(&local),
            None => local,
        };
        out.push(world);
    }
}

/// The local rotation of `joint` that turns it, and everything below it, by `angle` radians
/// about world `axis` from world pose `w` (the parent's world rotation kept).
pub fn turned_local(
    skeleton: &Skeleton,
    w: &[Transform],
    joint: JointId,
    axis: DVec3,
    angle: f64,
) -> DQuat {
    let up = skeleton.joints()[joint.0]
        .parent
        .map_or(DQuat::IDENTITY, |p| w[p.0].rotation);
    (up.inverse() * (DQuat::from_axis_angle(axis, angle) * w[joint.0].rotation)).normalize()
}

/// World transforms of every joint at every frame, frame-major (`frames × joints`).
pub fn world_transforms(skeleton: &Skeleton, clip: &Clip) -> Vec<Transform> {
    let mut all = Vec::with_capacity(clip.frames() * skeleton.len());
    let mut pose = Vec::with_capacity(skeleton.len());
    for f in 0..clip.frames() {
        pose_world(skeleton, clip, f, &mut pose);
        all.extend_from_slice(&pose);
    }
    all
}

/// World positions of every joint at every frame, frame-major (`frames × joints`), metres.
pub fn positions(skeleton: &Skeleton, clip: &Clip) -> Vec<DVec3> {
    world_transforms(skeleton, clip)
        .into_iter()
        .map(|t| t.translation)
        .collect()
}

/// World transforms at rest (all rotations identity, root at its rest offset).
pub fn rest_world(skeleton: &Skeleton) -> Vec<Transform> {
    skeleton
        .rest_positions()
        .into_iter()
        .map(|translation| Transform {
            rotation: DQuat::IDENTITY,
            translation,
        })
        .collect()
}
