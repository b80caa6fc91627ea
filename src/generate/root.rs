//! Root motion from the source: the heading of the human motion a generation translates, put on
//! the animal, so "turns left while walking" turns left.
//!
//! The network transfers limb motion but barely any heading (a human's 100° turn came out as
//! −10°), because the root slot holds world-frame steps that differ in scale and meaning between
//! the domains. The source's heading change per frame is applied to the animal as a yaw about its
//! root, and its own steps are turned with it, so its gait keeps its speed and the feet still
//! match the body's travel.

use glam::{DQuat, DVec3};

use crate::data::tracks::{track, wrap};
use crate::error::Result;
use crate::motion::{Clip, Skeleton};

/// `clip` (on `skeleton`) turned frame by frame so that its heading changes as `source`'s does
/// (a [`track`]; frame `f` of the clip follows row `f`, the last row holding past its end): the
/// root rotation gains a yaw of (source change − own change) since frame 0, so the clip's heading
/// is the source's exactly (the decoder's own heading comes out in steps of one latent frame, and
/// a smoothed correction let those through), and each root step is turned by that frame's yaw. Heights, limbs and the
/// clip's speed are kept.
pub fn follow_heading(skeleton: &Skeleton, clip: &Clip, source: &[[f32; 4]]) -> Result<Clip> {
    follow(skeleton, clip, source, None)
}

/// [`follow_heading`], and the root's path (horizontal and height) replaced by `source`'s,
/// scaled by `scale` and turned to start along the clip's own first heading: for a source that is the same motion
/// the clip was decoded from (an animal library window), so its real path comes back with it
/// ("stands still" stands, "runs" keeps its speed).
pub fn follow_track(
    skeleton: &Skeleton,
    clip: &Clip,
    source: &[[f32; 4]],
    scale: f64,
) -> Result<Clip> {
    follow(skeleton, clip, source, Some(scale))
}

fn follow(
    skeleton: &Skeleton,
    clip: &Clip,
    source: &[[f32; 4]],
    path_scale: Option<f64>,
) -> Result<Clip> {
    let (Some(own), Some(first)) = (track(skeleton, clip), source.first()) else {
        return Ok(clip.clone());
    };
    let frames = clip.frames();
    let joints = clip.joint_count();
    let s0 = first[2] as f64;
    let a0 = own.first().map_or(0.0, |r| r[2] as f64);
    let yaw: Vec<f64> = (0..frames)
        .map(|f| {
            let s = source[f.min(source.len() - 1)][2] as f64 - s0;
            s - (own[f][2] as f64 - a0)
        })
        .collect();
    let root = clip.root_translation();
    let mut rotations = clip.rotations().to_vec();
    let mut positions = Vec::with_capacity(frames);
    let start = DVec3::new(root[0].x, 0.0, root[0].z);
    let mut at = start;
    // The source's path turned from its first heading onto the clip's.
    let turn = DQuat::from_rotation_y(a0 - s0);
    let xz = |r: &[f32; 4]| DVec3::new(r[0] as f64, 0.0, r[1] as f64);
    let travel = travel_angles(source);
    for f in 0..frames {
        let q = DQuat::from_rotation_y(yaw[f]);
        rotations[f * joints] = (q * rotations[f * joints]).normalize();
        let mut y = root[f].y;
        if let Some(k) = path_scale {
            let r = &source[f.min(source.len() - 1)];
            at = start + turn * (xz(r) - xz(first)) * k;
            y = r[3] as f64 * k;
        }
        positions.push(DVec3::new(at.x, y, at.z));
        if path_scale.is_none() && f + 1 < frames {
            let step = DVec3::new(root[f + 1].x - root[f].x, 0.0, root[f + 1].z - root[f].z);
            // The step turned to leave the body the way the source's does (forward, backward,
            // sideways), by as much as the source is moving.
            let (angle, weight) = travel[f.min(travel.len() - 1)];
            let own_angle = body_angle(step, own[f][2] as f64);
            let extra = match own_angle {
                Some(a) => weight * wrap(angle - a),
                None => 0.0,
            };
            at += q * DQuat::from_rotation_y(extra) * step;
        }
    }
    Clip::new(clip.fps(), joints, positions, rotations)
}

/// Window (frames each side, 20 fps) a source's travel direction is measured over.
const TRAVEL_SPAN: usize = 5;

/// Source speeds (÷ its root height, per frame at 20 fps) from which its travel direction is
/// taken in part, and in full.
const TRAVEL_SPEEDS: (f64, f64) = (0.004, 0.012);

/// Per source frame, the direction it travels relative to its own heading (radians, 0 ahead,
/// +π/2 to its left, π behind) over ±[`TRAVEL_SPAN`] frames, and how much to follow it: 0 when
/// it barely moves, 1 from a slow walk on ([`TRAVEL_SPEEDS`]).
fn travel_angles(source: &[[f32; 4]]) -> Vec<(f64, f64)> {
    let n = source.len();
    let mut heights: Vec<f64> = source.iter().map(|r| r[3] as f64).collect();
    heights.sort_by(f64::total_cmp);
    let height = heights.get(n / 2).copied().unwrap_or(1.0).max(1e-3);
    (0..n)
        .map(|f| {
            let (a, b) = (f.saturating_sub(TRAVEL_SPAN), (f + TRAVEL_SPAN).min(n - 1));
            if b <= a {
                return (0.0, 0.0);
            }
            let d = DVec3::new(
                (source[b][0] - source[a][0]) as f64,
                0.0,
                (source[b][1] - source[a][1]) as f64,
            );
            let speed = d.length() / (b - a) as f64 / height;
            let (lo, hi) = TRAVEL_SPEEDS;
            let weight = ((speed - lo) / (hi - lo)).clamp(0.0, 1.0);
            match body_angle(d, source[f][2] as f64) {
                Some(angle) => (angle, weight),
                None => (0.0, 0.0),
            }
        })
        .collect()
}

/// The direction of horizontal step `d` relative to heading `h` (radians about +Y, 0 facing
/// +Z): 0 ahead, +π/2 to the left; `None` for no step.
fn body_angle(d: DVec3, h: f64) -> Option<f64> {
    (d.x * d.x + d.z * d.z > 1e-18).then(|| wrap(d.x.atan2(d.z) - h))
}

#[cfg(test)]
mod tests {
    use glam::{DQuat, DVec3};

    use super::*;
    use crate::data::tracks::track;
    use crate::species;

    /// The dog walking straight along +Z at 0.5 m/s for 3 s at 20 fps.
    fn straight() -> (Skeleton, Clip) {
        let skeleton = species::find("dog").unwrap().skeleton().unwrap();
        let y = skeleton.joints()[0].offset.y;
        let n = skeleton.len();
        let root = (0..60)
            .map(|f| DVec3::new(0.0, y, 0.025 * f as f64))
            .collect();
        let clip = Clip::new(20.0, n, root, vec![DQuat::IDENTITY; 60 * n]).unwrap();
        (skeleton, clip)
    }

    /// A source track turning left by `turn` radians over 60 frames along a quarter circle.
    fn turning(turn: f64) -> Vec<[f32; 4]> {
        (0..60)
            .map(|f| {
                let a = turn * f as f64 / 59.0;
                [(1.0 - a.cos()) as f32, a.sin() as f32, a as f32, 0.4]
            })
            .collect()
    }

    #[test]
    fn the_clip_turns_as_the_source_does_at_its_own_speed() {
        let (skeleton, clip) = straight();
        let turned = follow_heading(&skeleton, &clip, &turning(1.5)).unwrap();
        let t = track(&skeleton, &turned).unwrap();
        // A steady turn comes through whole, ends included.
        let mid = (t[30][2] - t[0][2]) as f64;
        assert!(
            (mid - 1.5 * 30.0 / 59.0).abs() < 1e-3,
            "heading change {mid} by frame 30"
        );
        let change = (t[59][2] - t[0][2]) as f64;
        assert!((change - 1.5).abs() < 1e-3, "heading change {change}");
        // Same path length (its own speed), now bending to the left (+X when facing +Z).
        let len = |c: &Clip| {
            let r = c.root_translation();
            r.windows(2).map(|w| (w[1] - w[0]).length()).sum::<f64>()
        };
        assert!((len(&turned) - len(&clip)).abs() < 1e-9);
        assert!(turned.root_translation()[59].x > 0.3);
    }

    #[test]
    fn an_animal_source_gives_back_its_path_scaled() {
        let (skeleton, clip) = straight();
        let source = turning(1.0);
        let out = follow_track(&skeleton, &clip, &source, 0.5).unwrap();
        let r = out.root_translation();
        // Turned from the source's first heading (0) onto the clip's own.
        let a0 = track(&skeleton, &clip).unwrap()[0][2] as f64;
        let want = DQuat::from_rotation_y(a0)
            * DVec3::new(source[59][0] as f64, 0.0, source[59][1] as f64)
            * 0.5;
        let got = DVec3::new(r[59].x, 0.0, r[59].z);
        assert!((got - want).length() < 1e-5, "{got} vs {want}");
        assert!((r[30].y - 0.2).abs() < 1e-6, "the source's height, scaled");
    }

    #[test]
    fn the_clip_leaves_its_body_the_way_the_source_does() {
        let (skeleton, clip) = straight();
        // A source facing +Z that walks backward (−Z), then one that steps to its right (−X).
        let back: Vec<[f32; 4]> = (0..60).map(|f| [0.0, -0.02 * f as f32, 0.0, 0.9]).collect();
        let right: Vec<[f32; 4]> = (0..60).map(|f| [-0.02 * f as f32, 0.0, 0.0, 0.9]).collect();
        let end = |source: &[[f32; 4]]| {
            let out = follow_heading(&skeleton, &clip, source).unwrap();
            let r = out.root_translation();
            r[59] - r[0]
        };
        let (b, s) = (end(&back), end(&right));
        assert!(b.z < -1.4 && b.x.abs() < 1e-3, "{b}");
        assert!(s.x < -1.4 && s.z.abs() < 1e-3, "{s}");
        // A source standing still leaves the clip's own steps alone.
        let still = vec![[0.0, 0.0, 0.0, 0.9]; 60];
        let e = end(&still);
        assert!((e.z - 0.025 * 59.0).abs() < 1e-9 && e.x.abs() < 1e-9, "{e}");
    }
}
