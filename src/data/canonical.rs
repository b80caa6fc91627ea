//! Canonical clips: metres, 20 fps, floor at y = 0, first frame's root at the x/z origin facing +Z;
//! and the training windows cut from them.

use glam::{DQuat, DVec3};

use crate::error::{Error, Result};
use crate::motion::fk::{self, Transform};
use crate::motion::repose::heading;
use crate::motion::resample::resample;
use crate::motion::skeleton::JointId;
use crate::motion::{Clip, Skeleton};

/// Frame rate of every canonical clip.
pub const FPS: f64 = 20.0;

/// Shortest training window, frames (2 s).
pub const MIN_WINDOW: usize = 40;

/// Longest training window, frames (9.8 s).
pub const MAX_WINDOW: usize = 196;

/// World positions of the contact points of one frame: each contact joint, and for leaves also the
/// tip of its end site.
pub fn contact_points(skeleton: &Skeleton, pose: &[Transform], contacts: &[JointId]) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(contacts.len() * 2);
    for &j in contacts {
        let t = &pose[j.0];
        if skeleton.is_leaf(j) {
            out.push(t.translation + t.rotation * skeleton.end_site_or_default(j));
        } else {
            out.push(t.translation);
        }
    }
    out
}

/// The lowest contact point of every frame (metres).
pub fn lowest_contacts(skeleton: &Skeleton, clip: &Clip) -> Vec<f64> {
    let contacts = contacts_of(skeleton);
    let mut pose = Vec::new();
    (0..clip.frames())
        .map(|f| {
            fk::pose_world(skeleton, clip, f, &mut pose);
            contact_points(skeleton, &pose, &contacts)
                .iter()
                .map(|p| p.y)
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// The skeleton's contact joints, or its leaves when the roles name none.
pub fn contacts_of(skeleton: &Skeleton) -> Vec<JointId> {
    match skeleton.roles() {
        Some(r) if !r.contacts.is_empty() => r.contacts.clone(),
        _ => (0..skeleton.len())
            .map(JointId)
            .filter(|&j| skeleton.is_leaf(j))
            .collect(),
    }
}

/// Standing height of `skeleton`: its rest root height above the lowest rest contact point,
/// metres (at least 1 mm).
pub fn standing_height(skeleton: &Skeleton) -> f64 {
    rest_height(skeleton, JointId(0))
}

/// Height of `joint` above the lowest rest contact point of `skeleton` at rest, metres (at
/// least 1 mm).
pub fn rest_height(skeleton: &Skeleton, joint: JointId) -> f64 {
    let rest = crate::motion::fk::rest_world(skeleton);
    let floor = contact_points(skeleton, &rest, &contacts_of(skeleton))
        .iter()
        .map(|p| p.y)
        .fold(f64::INFINITY, f64::min);
    (rest[joint.0].translation.y - floor).max(1e-3)
}

/// Heading of frame `frame` (radians about +Y, 0 = facing +Z).
pub fn frame_heading(skeleton: &Skeleton, clip: &Clip, frame: usize) -> Result<f64> {
    let across = skeleton
        .roles()
        .and_then(|r| r.across)
        .ok_or_else(|| Error::Skeleton {
            skeleton: skeleton.name().to_string(),
            message: "roles.across is needed to tell which way the body faces".into(),
        })?;
    let mut pose = Vec::new();
    fk::pose_world(skeleton, clip, frame, &mut pose);
    let positions: Vec<DVec3> = pose.iter().map(|t| t.translation).collect();
    Ok(heading(&positions, across))
}

/// Turns `clip` by `yaw` radians about +Y around the world origin, then moves it by `shift`.
pub fn move_clip(clip: &Clip, yaw: f64, shift: DVec3) -> Clip {
    let turn = DQuat::from_rotation_y(yaw);
    let n = clip.joint_count();
    let mut rotations = clip.rotations().to_vec();
    for f in 0..clip.frames() {
        rotations[f * n] = (turn * rotations[f * n]).normalize();
    }
    let root = clip
        .root_translation()
        .iter()
        .map(|t| turn * *t + shift)
        .collect();
    Clip::from_parts(
        clip.fps(),
        n,
        root,
        rotations,
        clip.animated_offsets().to_vec(),
    )
}

/// The canonical form of `clip` on `skeleton` (already in metres): resampled to [`FPS`], lowest
/// contact over the clip at y = 0, frame 0's root at the x/z origin, facing +Z.
pub fn canonicalize(skeleton: &Skeleton, clip: &Clip) -> Result<Clip> {
    let clip = resample(clip, FPS)?;
    let floor = lowest_contacts(skeleton, &clip)
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    let yaw = -frame_heading(skeleton, &clip, 0)?;
    let start = clip.root_translation()[0];
    let turned = DQuat::from_rotation_y(yaw) * DVec3::new(start.x, 0.0, start.z);
    Ok(move_clip(
        &clip,
        yaw,
        DVec3::new(-turned.x, -floor, -turned.z),
    ))
}

/// Frames `start..start + len` of `clip` as a clip of their own, re-centred: the window's first
/// root at the x/z origin facing +Z, its height unchanged.
pub fn window(skeleton: &Skeleton, clip: &Clip, start: usize, len: usize) -> Result<Clip> {
    let n = clip.joint_count();
    let end = start + len;
    if len == 0 || end > clip.frames() {
        return Err(Error::Clip(format!(
            "window {start}..{end} is outside the clip's {} frames",
            clip.frames()
        )));
    }
    let offsets = clip
        .animated_offsets()
        .iter()
        .map(|t| t.as_ref().map(|t| t[start..end].to_vec()))
        .collect();
    let part = Clip::from_parts(
        clip.fps(),
        n,
        clip.root_translation()[start..end].to_vec(),
        clip.rotations()[start * n..end * n].to_vec(),
        offsets,
    );
    let yaw = -frame_heading(skeleton, &part, 0)?;
    let first = part.root_translation()[0];
    let turned = DQuat::from_rotation_y(yaw) * DVec3::new(first.x, 0.0, first.z);
    Ok(move_clip(&part, yaw, DVec3::new(-turned.x, 0.0, -turned.z)))
}

/// How a clip is cut into windows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WindowSpec {
    /// Window length in frames (clips shorter than this give one window of their own length).
    pub length: usize,
    /// Frames between window starts.
    pub stride: usize,
}

/// Start and length of every window of a clip of `frames` frames. Clips shorter than
/// [`MIN_WINDOW`] give none; the last window always ends at the clip's end.
pub fn window_ranges(frames: usize, spec: WindowSpec) -> Vec<(usize, usize)> {
    let length = spec.length.clamp(MIN_WINDOW, MAX_WINDOW);
    if frames < MIN_WINDOW {
        return Vec::new();
    }
    if frames <= length {
        return vec![(0, frames.min(MAX_WINDOW))];
    }
    let stride = spec.stride.max(1);
    let mut out: Vec<(usize, usize)> = (0..=frames - length)
        .step_by(stride)
        .map(|s| (s, length))
        .collect();
    let last = frames - length;
    if out.last().is_some_and(|&(s, _)| s != last) {
        out.push((last, length));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_cover_the_clip() {
        let spec = WindowSpec {
            length: 100,
            stride: 30,
        };
        assert!(window_ranges(39, spec).is_empty());
        assert_eq!(window_ranges(60, spec), vec![(0, 60)]);
        assert_eq!(
            window_ranges(170, spec),
            vec![(0, 100), (30, 100), (60, 100), (70, 100)]
        );
        assert_eq!(window_ranges(130, spec), vec![(0, 100), (30, 100)]);
    }
}
