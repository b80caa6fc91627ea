//! Root motion from the source: the heading of the human motion a generation translates, put on
//! the animal, so "turns left while walking" turns left.
//!
//! The network transfers limb motion but barely any heading (a human's 100° turn came out as
//! −10°), because the root slot holds world-frame steps that differ in scale and meaning between
//! the domains. The source's heading change per frame is applied to the animal as a yaw about its
//! root, and its own steps are turned with it, so its gait keeps its speed and the feet still
//! match the body's travel.

use glam::{DQuat, DVec3};

use crate::data::tracks::track;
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
            let step = root[f + 1] - root[f];
            at += q * DVec3::new(step.x, 0.0, step.z);
        }
    }
    Clip::new(clip.fps(), joints, positions, rotations)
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
}
