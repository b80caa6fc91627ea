//! Skeleton-agnostic motion features for the evaluator, and the physical checks.
//!
//! Per frame at 5 fps ([`STRIDE`] = 4 of the 20 fps canonical frames): the six non-root primal
//! joints (limb ends, head, chest) relative to the root, the root height, and the root's
//! horizontal velocity, every length divided by the skeleton's standing height (its rest root
//! height above the lowest contact), so one evaluator scores humans and animals alike.

use glam::DVec3;

use crate::data::canonical;
use crate::error::{Error, Result};
use crate::motion::{fk, Clip, Skeleton};

/// Numbers per feature frame: 6 joints × 3, root height, root velocity x and z.
pub const DIM: usize = 21;

/// Canonical (20 fps) frames per feature frame.
pub const STRIDE: usize = 4;

/// Standing height of `skeleton` (see [`canonical::standing_height`]), metres.
pub fn body_height(skeleton: &Skeleton) -> f64 {
    canonical::standing_height(skeleton)
}

/// Evaluator features of a 20 fps `clip` on `skeleton`: `ceil(frames / STRIDE)` rows of [`DIM`].
pub fn motion_features(skeleton: &Skeleton, clip: &Clip) -> Result<Vec<[f32; DIM]>> {
    let roles = skeleton.roles().ok_or_else(|| Error::Skeleton {
        skeleton: skeleton.name().to_string(),
        message: "the evaluator needs primal joints".into(),
    })?;
    let h = body_height(skeleton);
    let n = skeleton.len();
    let p = fk::positions(skeleton, clip);
    let frames = clip.frames();
    let fps = clip.fps();
    let mut out = Vec::with_capacity(frames.div_ceil(STRIDE));
    for f in (0..frames).step_by(STRIDE) {
        let root = p[f * n];
        let next = if f + STRIDE < frames {
            p[(f + STRIDE) * n]
        } else if f >= STRIDE {
            root + (root - p[(f - STRIDE) * n])
        } else {
            root
        };
        let vel = (next - root) * (fps / STRIDE as f64) / h;
        let mut row = [0f32; DIM];
        for (i, j) in roles.primal[1..].iter().enumerate() {
            let d = (p[f * n + j.0] - root) / h;
            row[3 * i..3 * i + 3].copy_from_slice(&d.as_vec3().to_array());
        }
        row[18] = (root.y / h) as f32;
        row[19] = vel.x as f32;
        row[20] = vel.z as f32;
        out.push(row);
    }
    Ok(out)
}

/// Physical plausibility of a clip (any fps).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Physical {
    /// Mean horizontal speed of contact points while in contact (within 2 % of body height of the
    /// floor), body heights per second.
    pub skate: f64,
    /// Mean depth of the lowest contact point below the floor over frames, centimetres.
    pub penetration_cm: f64,
    /// Mean jerk magnitude of all joints, body heights per second³.
    pub jitter: f64,
    /// Largest relative change of a bone's length over the clip.
    pub bone_error: f64,
}

/// The physical checks of `clip` on `skeleton`.
pub fn physical(skeleton: &Skeleton, clip: &Clip) -> Physical {
    let h = body_height(skeleton);
    let n = skeleton.len();
    let frames = clip.frames();
    let dt = 1.0 / clip.fps();
    let contacts = canonical::contacts_of(skeleton);
    let mut pose = Vec::new();
    let points: Vec<Vec<DVec3>> = (0..frames)
        .map(|f| {
            fk::pose_world(skeleton, clip, f, &mut pose);
            canonical::contact_points(skeleton, &pose, &contacts)
        })
        .collect();
    let (mut skate, mut count) = (0.0, 0usize);
    for f in 1..frames {
        for (a, b) in points[f - 1].iter().zip(&points[f]) {
            if a.y.max(b.y) < 0.02 * h {
                let v = DVec3::new(b.x - a.x, 0.0, b.z - a.z).length() / dt / h;
                skate += v;
                count += 1;
            }
        }
    }
    let penetration = points
        .iter()
        .map(|c| (-c.iter().map(|p| p.y).fold(f64::INFINITY, f64::min)).max(0.0))
        .sum::<f64>()
        / frames.max(1) as f64;
    let p = fk::positions(skeleton, clip);
    let mut jerk = 0.0;
    for f in 3..frames {
        for j in 0..n {
            let x = |k: usize| p[(f - k) * n + j];
            let d3 = x(0) - 3.0 * x(1) + 3.0 * x(2) - x(3);
            jerk += d3.length() / dt.powi(3) / h;
        }
    }
    let jitter = jerk / ((frames.saturating_sub(3)) * n).max(1) as f64;
    let mut bone_error: f64 = 0.0;
    for (j, joint) in skeleton.joints().iter().enumerate() {
        if let Some(parent) = joint.parent {
            let rest = joint.offset.length();
            if rest < 1e-6 {
                continue;
            }
            for f in 0..frames {
                let l = p[f * n + j].distance(p[f * n + parent.0]);
                bone_error = bone_error.max((l - rest).abs() / rest);
            }
        }
    }
    Physical {
        skate: if count > 0 { skate / count as f64 } else { 0.0 },
        penetration_cm: 100.0 * penetration,
        jitter,
        bone_error,
    }
}
