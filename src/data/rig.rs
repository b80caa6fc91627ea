//! Capture rigs ↔ skeleton files: derive a skeleton file from a BVH capture (re-posed to a standing
//! frame that faces +Z), and bring a capture clip onto such a skeleton.
//!
//! A skeleton file derived from a rig stores `source_rest`, the world rotations of the rig's joints
//! in the chosen rest frame, so every other clip of that rig converts exactly
//! (`q' = G_parent · q · G⁻¹`, see [`crate::motion::repose`]).

use glam::{DQuat, DVec3};

use crate::error::{Error, Result};
use crate::io::bvh::BvhFile;
use crate::motion::repose::{drop_root, heading, repose_clip, repose_skeleton, world_rotations};
use crate::motion::skeleton::{JointId, Roles};
use crate::motion::skeleton_file::SkeletonFile;
use crate::motion::{fk, Clip, Skeleton};

/// Largest difference (metres) between a capture's re-posed offsets and the skeleton file's.
pub const OFFSET_TOLERANCE: f64 = 0.005;

/// A capture's skeleton and clip in metres, with a translation-only dummy root removed when the
/// target has no joint of that name.
fn prepare(bvh: &BvhFile, scale: f64, target_root: Option<&str>) -> Result<(Skeleton, Clip)> {
    let mut skeleton = bvh.skeleton.scaled(scale);
    let mut clip = bvh.clip.scaled(scale);
    let root_name = skeleton.joints()[0].name.clone();
    if target_root.is_some_and(|t| t != root_name) {
        (skeleton, clip) = drop_root(&skeleton, &clip)?;
    }
    if let Some(j) = (1..skeleton.len()).find(|&j| clip.animated_offset(JointId(j)).is_some()) {
        return Err(Error::Clip(format!(
            "joint '{}' translates relative to its parent; only the root may move",
            skeleton.joints()[j].name
        )));
    }
    Ok((skeleton, clip))
}

/// Lowest point of the rest pose among `contacts` (with their end sites), or of every joint.
fn rest_floor(skeleton: &Skeleton, contacts: &[JointId]) -> f64 {
    let rest = skeleton.rest_positions();
    let all: Vec<JointId> = (0..skeleton.len()).map(JointId).collect();
    let ids = if contacts.is_empty() {
        &all[..]
    } else {
        contacts
    };
    ids.iter()
        .flat_map(|&j| {
            let tip = skeleton
                .is_leaf(j)
                .then(|| rest[j.0] + skeleton.end_site_or_default(j));
            std::iter::once(rest[j.0]).chain(tip)
        })
        .map(|p| p.y)
        .fold(f64::INFINITY, f64::min)
}

/// Roles of `template` mapped by joint name onto `skeleton`.
pub fn map_roles(template: &Skeleton, skeleton: &Skeleton) -> Result<Option<Roles>> {
    let Some(r) = template.roles() else {
        return Ok(None);
    };
    let map = |j: &JointId| {
        let name = &template.joint(*j).name;
        skeleton.find(name).ok_or_else(|| Error::Skeleton {
            skeleton: skeleton.name().to_string(),
            message: format!(
                "has no joint '{name}' named by the roles of '{}'",
                template.name()
            ),
        })
    };
    let primal: Vec<JointId> = r.primal.iter().map(map).collect::<Result<_>>()?;
    let across = match &r.across {
        Some(a) => Some(
            a.iter()
                .map(map)
                .collect::<Result<Vec<_>>>()?
                .try_into()
                .expect("four"),
        ),
        None => None,
    };
    Ok(Some(Roles {
        primal: primal.try_into().expect("seven"),
        end_effectors: r.end_effectors.iter().map(map).collect::<Result<_>>()?,
        across,
        contacts: r.contacts.iter().map(map).collect::<Result<_>>()?,
    }))
}

/// Derives a skeleton file from a capture: lengths times `scale`, rest pose = frame `frame` turned
/// to face +Z (when the roles give `across`), root above the floor, roles taken by name from
/// `roles_from`. A dummy root is dropped when `roles_from`'s root is another joint.
pub fn derive(
    bvh: &BvhFile,
    scale: f64,
    frame: usize,
    name: &str,
    description: &str,
    roles_from: Option<&Skeleton>,
) -> Result<SkeletonFile> {
    let target_root = roles_from.map(|t| t.joints()[0].name.as_str());
    let (skeleton, clip) = prepare(bvh, scale, target_root)?;
    if frame >= clip.frames() {
        return Err(Error::Argument(format!(
            "frame {frame} is past the clip's last frame {}",
            clip.frames() - 1
        )));
    }
    let roles = match roles_from {
        Some(t) => map_roles(t, &skeleton)?,
        None => None,
    };
    let mut rest = world_rotations(&skeleton, &clip, frame);
    if let Some(across) = roles.as_ref().and_then(|r| r.across) {
        let mut pose = Vec::new();
        fk::pose_world(&skeleton, &clip, frame, &mut pose);
        let positions: Vec<DVec3> = pose.iter().map(|t| t.translation).collect();
        let turn = DQuat::from_rotation_y(-heading(&positions, across));
        for g in &mut rest {
            *g = (turn * *g).normalize();
        }
    }
    let mut reposed = Skeleton::new(name, skeleton.joints().to_vec())?;
    reposed = repose_skeleton(&reposed, &rest)?.with_root_offset(DVec3::ZERO);
    if let Some(roles) = roles {
        reposed = reposed.with_roles(roles)?;
    }
    let contacts = reposed
        .roles()
        .map(|r| r.contacts.clone())
        .unwrap_or_default();
    let floor = rest_floor(&reposed, &contacts);
    let reposed = reposed.with_root_offset(DVec3::new(0.0, -floor, 0.0));
    Ok(SkeletonFile {
        skeleton: reposed,
        description: description.to_string(),
        source_rest: Some(rest),
    })
}

/// Brings a capture clip (file units × `scale`) onto `target`, a skeleton file derived from the same
/// rig: joints matched by name, a dummy root dropped, rotations converted with `source_rest`.
/// Offsets must agree within [`OFFSET_TOLERANCE`]; the target's offsets are used.
pub fn import(bvh: &BvhFile, scale: f64, target: &SkeletonFile) -> Result<Clip> {
    let t = &target.skeleton;
    let (skeleton, clip) = prepare(bvh, scale, Some(&t.joints()[0].name))?;
    let mismatch = |why: String| Error::Skeleton {
        skeleton: t.name().to_string(),
        message: why,
    };
    if skeleton.len() != t.len() {
        return Err(mismatch(format!(
            "the capture has {} joints, the skeleton {}",
            skeleton.len(),
            t.len()
        )));
    }
    for (a, b) in skeleton.joints().iter().zip(t.joints()) {
        let pa = a.parent.map(|p| &skeleton.joint(p).name);
        let pb = b.parent.map(|p| &t.joint(p).name);
        if a.name != b.name || pa != pb {
            return Err(mismatch(format!(
                "capture joint '{}' (parent {:?}) does not match skeleton joint '{}' (parent {:?})",
                a.name, pa, b.name, pb
            )));
        }
    }
    let identity = vec![DQuat::IDENTITY; t.len()];
    let rest = target.source_rest.as_deref().unwrap_or(&identity);
    let reposed = repose_skeleton(&skeleton, rest)?;
    for (j, (a, b)) in reposed.joints().iter().zip(t.joints()).enumerate().skip(1) {
        let d = a.offset.distance(b.offset);
        if d > OFFSET_TOLERANCE {
            return Err(mismatch(format!(
                "joint '{}' offset differs by {:.4} m from the capture's (joint {j}); is this the same rig and scale?",
                a.name, d
            )));
        }
    }
    Ok(repose_clip(&skeleton, &clip, rest))
}
