//! Per-frame tracks of a clip that a motion library stores beside its latents, for generation
//! to put back what the network does not carry: the root's path and heading
//! ([`track`]), the heights of the four limb ends ([`limb_heights`]) and of the head
//! ([`head_heights`]).

use glam::DVec3;

use crate::motion::repose::heading;
use crate::motion::{fk, Clip, Skeleton};

/// Limb ends in the order of [`limb_heights`]: left hind / left foot, right hind / right foot,
/// left front / left hand, right front / right hand (primal slots 1, 2, 4, 5).
pub const LIMB_SLOTS: [usize; 4] = [1, 2, 4, 5];

/// Per frame, the heights of `skeleton`'s four limb ends ([`LIMB_SLOTS`]) in `clip`, metres
/// above the floor (y = 0), divided by `height`. Empty when the skeleton has no roles.
pub fn limb_heights(skeleton: &Skeleton, clip: &Clip, height: f64) -> Vec<[f32; 4]> {
    let Some(roles) = skeleton.roles() else {
        return Vec::new();
    };
    let mut pose = Vec::new();
    (0..clip.frames())
        .map(|f| {
            fk::pose_world(skeleton, clip, f, &mut pose);
            LIMB_SLOTS.map(|s| (pose[roles.primal[s].0].translation.y / height) as f32)
        })
        .collect()
}

/// Per frame, the height of `skeleton`'s head joint (primal slot 3) in `clip`, metres above the
/// floor (y = 0), divided by `height`. Empty when the skeleton has no roles.
pub fn head_heights(skeleton: &Skeleton, clip: &Clip, height: f64) -> Vec<f32> {
    let Some(roles) = skeleton.roles() else {
        return Vec::new();
    };
    let head = roles.primal[3];
    let mut pose = Vec::new();
    (0..clip.frames())
        .map(|f| {
            fk::pose_world(skeleton, clip, f, &mut pose);
            (pose[head.0].translation.y / height) as f32
        })
        .collect()
}

/// Per frame (x, z, heading, height) of a clip's root on `skeleton`: metres, metres, radians
/// about +Y (0 = facing +Z, a left turn positive; unwrapped), metres. `None` when the skeleton has no
/// `across` joints to tell which way it faces.
pub fn track(skeleton: &Skeleton, clip: &Clip) -> Option<Vec<[f32; 4]>> {
    let across = skeleton.roles()?.across?;
    let mut pose = Vec::new();
    let mut out: Vec<[f32; 4]> = Vec::with_capacity(clip.frames());
    let mut last: Option<f64> = None;
    for f in 0..clip.frames() {
        fk::pose_world(skeleton, clip, f, &mut pose);
        let p: Vec<DVec3> = pose.iter().map(|t| t.translation).collect();
        let mut h = heading(&p, across);
        if let Some(prev) = last {
            h = prev + wrap(h - prev);
        }
        last = Some(h);
        out.push([p[0].x as f32, p[0].z as f32, h as f32, p[0].y as f32]);
    }
    Some(out)
}

/// `a` wrapped into `(−π, π]`.
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut a = a % t;
    if a > std::f64::consts::PI {
        a -= t;
    } else if a <= -std::f64::consts::PI {
        a += t;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::wrap;

    #[test]
    fn wrap_keeps_angles_in_one_turn() {
        let tau = std::f64::consts::TAU;
        for a in [-7.0, -3.2, -1.0, 0.0, 1.0, 3.2, 7.0, 12.0] {
            let w = wrap(a);
            assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI);
            let turns = (a - w) / tau;
            assert!((turns - turns.round()).abs() < 1e-9, "{a} → {w}");
        }
    }
}
