//! Changing a skeleton's rest pose, and removing a dummy root, without changing the motion.
//!
//! BVH rigs put their rest pose wherever the capture software did (the MANN dog lies along +X, the
//! Bandai human has its bones along local X). Given per-joint world rest rotations `G` (usually a
//! standing frame of real motion, turned to face +Z), [`repose_skeleton`] and [`repose_clip`] bake
//! them into offsets and local rotations: `o'_j = G_parent · o_j`, `e'_j = G_j · e_j`,
//! `q'_j = G_parent · q_j · G_j⁻¹`. World joint positions are unchanged at every frame; at the new
//! rest (all rotations identity) the skeleton stands in the chosen pose.

use glam::{DQuat, DVec3};

use crate::error::{Error, Result};
use crate::motion::clip::Clip;
use crate::motion::fk;
use crate::motion::skeleton::{Joint, JointId, Skeleton};

/// World rotation of every joint at `frame` of `clip`.
pub fn world_rotations(skeleton: &Skeleton, clip: &Clip, frame: usize) -> Vec<DQuat> {
    let mut pose = Vec::new();
    fk::pose_world(skeleton, clip, frame, &mut pose);
    pose.iter().map(|t| t.rotation).collect()
}

/// Heading (radians about +Y, 0 = facing +Z) of a pose, from its hips and shoulders: forward is
/// `Y × ((right_hip − left_hip) + (right_shoulder − left_shoulder))`.
///
/// `across` lists left hip, right hip, left shoulder, right shoulder.
pub fn heading(positions: &[DVec3], across: [JointId; 4]) -> f64 {
    let [lh, rh, ls, rs] = across.map(|j| positions[j.0]);
    let side = (rh - lh) + (rs - ls);
    let forward = DVec3::Y.cross(side);
    forward.x.atan2(forward.z)
}

/// The body's horizontal right axis (unit) in world pose `w`, from the `across` joints (left
/// hip, right hip, left shoulder, right shoulder); −X when they give none.
pub fn body_right(w: &[crate::motion::fk::Transform], across: [JointId; 4]) -> DVec3 {
    let [lh, rh, ls, rs] = across.map(|j| w[j.0].translation);
    let right = ((rh - lh) + (rs - ls)) * DVec3::new(1.0, 0.0, 1.0);
    right.try_normalize().unwrap_or(DVec3::NEG_X)
}

/// The skeleton whose rest pose is world rotations `rest` (one per joint) of `skeleton`.
pub fn repose_skeleton(skeleton: &Skeleton, rest: &[DQuat]) -> Result<Skeleton> {
    let joints = skeleton
        .joints()
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            let parent_rest = joint.parent.map_or(DQuat::IDENTITY, |p| rest[p.0]);
            Joint {
                name: joint.name.clone(),
                parent: joint.parent,
                offset: if joint.parent.is_some() {
                    parent_rest * joint.offset
                } else {
                    joint.offset
                },
                end_site: joint.end_site.map(|e| rest[j] * e),
            }
        })
        .collect();
    let out = Skeleton::new(skeleton.name(), joints)?;
    match skeleton.roles() {
        Some(r) => out.with_roles(r.clone()),
        None => Ok(out),
    }
}

/// `clip` re-expressed on the skeleton re-posed with `rest` (see [`repose_skeleton`]).
pub fn repose_clip(skeleton: &Skeleton, clip: &Clip, rest: &[DQuat]) -> Clip {
    let n = skeleton.len();
    let parent_rest: Vec<DQuat> = skeleton
        .joints()
        .iter()
        .map(|j| j.parent.map_or(DQuat::IDENTITY, |p| rest[p.0]))
        .collect();
    let inverse: Vec<DQuat> = rest.iter().map(|g| g.inverse()).collect();
    let mut rotations = Vec::with_capacity(clip.rotations().len());
    for f in 0..clip.frames() {
        for (j, q) in clip.pose(f).iter().enumerate() {
            rotations.push((parent_rest[j] * *q * inverse[j]).normalize());
        }
    }
    let offsets = clip
        .animated_offsets()
        .iter()
        .enumerate()
        .map(|(j, t)| {
            t.as_ref()
                .map(|t| t.iter().map(|v| parent_rest[j] * *v).collect())
        })
        .collect();
    debug_assert_eq!(rotations.len(), clip.frames() * n);
    Clip::from_parts(
        clip.fps(),
        n,
        clip.root_translation().to_vec(),
        rotations,
        offsets,
    )
}

/// Removes a root that only carries translation (identity rotation at every frame, one child):
/// the child becomes the root and takes the root's translation plus its own.
pub fn drop_root(skeleton: &Skeleton, clip: &Clip) -> Result<(Skeleton, Clip)> {
    let fail = |why: &str| Error::Skeleton {
        skeleton: skeleton.name().to_string(),
        message: format!("cannot drop root '{}': {why}", skeleton.joints()[0].name),
    };
    if skeleton.children(JointId(0)).len() != 1 || skeleton.len() < 2 {
        return Err(fail("it does not have exactly one child"));
    }
    let child = skeleton.children(JointId(0))[0];
    if child.0 != 1 {
        return Err(fail("its child is not joint 1"));
    }
    let turned = (0..clip.frames()).any(|f| clip.pose(f)[0].angle_between(DQuat::IDENTITY) > 1e-6);
    if turned {
        return Err(fail("it rotates"));
    }
    let n = skeleton.len();
    let root_joint = &skeleton.joints()[0];
    let joints: Vec<Joint> = skeleton.joints()[1..]
        .iter()
        .map(|j| Joint {
            name: j.name.clone(),
            parent: j.parent.and_then(|p| p.0.checked_sub(1).map(JointId)),
            offset: j.offset,
            end_site: j.end_site,
        })
        .enumerate()
        .map(|(i, mut j)| {
            if i == 0 {
                j.parent = None;
                j.offset += root_joint.offset;
            }
            j
        })
        .collect();
    let new_skeleton = Skeleton::new(skeleton.name(), joints)?;
    let root: Vec<DVec3> = (0..clip.frames())
        .map(|f| clip.root_translation()[f] + clip.local_translation(skeleton, f, child))
        .collect();
    let mut rotations = Vec::with_capacity(clip.frames() * (n - 1));
    for f in 0..clip.frames() {
        rotations.extend_from_slice(&clip.pose(f)[1..]);
    }
    let mut offsets: Vec<Option<Vec<DVec3>>> = clip.animated_offsets()[1..].to_vec();
    offsets[0] = None;
    let new_clip = Clip::from_parts(clip.fps(), n - 1, root, rotations, offsets);
    Ok((new_skeleton, new_clip))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_joint() -> (Skeleton, Clip) {
        let s = Skeleton::new(
            "t",
            vec![
                Joint {
                    name: "a".into(),
                    parent: None,
                    offset: DVec3::ZERO,
                    end_site: None,
                },
                Joint {
                    name: "b".into(),
                    parent: Some(JointId(0)),
                    offset: DVec3::X,
                    end_site: Some(DVec3::X * 0.5),
                },
            ],
        )
        .unwrap();
        let rots = vec![
            DQuat::from_rotation_z(0.3),
            DQuat::from_rotation_y(0.2),
            DQuat::from_rotation_x(0.1),
            DQuat::from_rotation_z(-0.4),
        ];
        let c = Clip::new(20.0, 2, vec![DVec3::Y, DVec3::Y * 1.1], rots).unwrap();
        (s, c)
    }

    #[test]
    fn repose_keeps_world_positions() {
        let (s, c) = two_joint();
        let rest = vec![DQuat::from_rotation_z(1.0), DQuat::from_rotation_x(0.7)];
        let s2 = repose_skeleton(&s, &rest).unwrap();
        let c2 = repose_clip(&s, &c, &rest);
        for (a, b) in fk::positions(&s, &c).iter().zip(fk::positions(&s2, &c2)) {
            assert!(a.distance(b) < 1e-12);
        }
        // At the new rest the bone points where rest rotation 0 sent it.
        assert!((s2.joints()[1].offset - rest[0] * DVec3::X).length() < 1e-12);
    }

    #[test]
    fn dropping_a_translating_root_keeps_motion() {
        let (s, mut c) = two_joint();
        // Make the root rotation identity so it can be dropped.
        let rots: Vec<DQuat> = (0..2)
            .flat_map(|f| [DQuat::IDENTITY, c.pose(f)[1]])
            .collect();
        c = Clip::new(20.0, 2, c.root_translation().to_vec(), rots).unwrap();
        let (s2, c2) = drop_root(&s, &c).unwrap();
        assert_eq!(s2.len(), 1);
        let a = fk::positions(&s, &c);
        let b = fk::positions(&s2, &c2);
        for f in 0..2 {
            assert!(a[f * 2 + 1].distance(b[f]) < 1e-12);
        }
        let (s, c) = two_joint();
        assert!(drop_root(&s, &c)
            .unwrap_err()
            .to_string()
            .contains("it rotates"));
    }
}
