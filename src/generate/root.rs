//! Root motion from the source: the heading and path of the motion a generation starts from,
//! put on the animal, so "turns left while walking" turns left and "stands still" stands.
//!
//! The network transfers limb motion but barely any heading (a human's 100° turn came out as
//! −10°) or speed, because the root slot holds world-frame steps that differ in scale and meaning
//! between the domains. The source's heading change per frame is applied to the animal as a yaw
//! about its root, and its horizontal path replaces the decoded one: a human's scaled for
//! dynamic similarity ([`froude_scale`]), an animal window's by the two animals' sizes.

use glam::{DQuat, DVec3};

use crate::data::canonical::standing_height;
use crate::data::tracks::track;
use crate::error::Result;
use crate::motion::{Clip, Skeleton};

/// The factor that takes a path of `source`'s (a human's) to `target`'s (an animal's) at the same
/// Froude number v² / (g h), the ratio under which legged animals of different sizes move alike
/// (walk, trot and gallop change at about the same value): over the same time, distances scale
/// by √(h_target / h_source), h the standing root height ([`standing_height`]).
pub fn froude_scale(target: &Skeleton, source: &Skeleton) -> f64 {
    (standing_height(target) / standing_height(source)).sqrt()
}

/// `clip` (on `skeleton`) turned frame by frame so that its heading changes as `source`'s does
/// (a [`track`]; frame `f` of the clip follows row `f`, the last row holding past its end), and
/// its root moved along `source`'s horizontal path scaled by `scale` and turned to start along
/// the clip's own first heading: the root rotation gains a yaw of (source change − own change)
/// since frame 0, so the clip's heading is the source's exactly (the decoder's own heading comes
/// out in steps of one latent frame). Root heights and limbs are the clip's; the decoded steps
/// are dropped, so a source that stands still gives a clip that stays where it is.
pub fn follow_path(
    skeleton: &Skeleton,
    clip: &Clip,
    source: &[[f32; 4]],
    scale: f64,
) -> Result<Clip> {
    follow(skeleton, clip, source, scale, false)
}

/// [`follow_path`], and the root's height too replaced by `source`'s, scaled by `scale`: for a
/// source that is the same motion the clip was decoded from (an animal library window), so its
/// real path comes back with it ("stands still" stands, "runs" keeps its speed).
pub fn follow_track(
    skeleton: &Skeleton,
    clip: &Clip,
    source: &[[f32; 4]],
    scale: f64,
) -> Result<Clip> {
    follow(skeleton, clip, source, scale, true)
}

/// Standard deviation of [`steady`]'s smoothing of a person's path, seconds: about a third of
/// a human stride (two steps, ~1.1 s), so the sway and surge of each step (1–2 Hz) go and what
/// the walk does over a second or more (speed, curves, stops) stays.
pub const STEADY_SECONDS: f64 = 0.35;

/// A person's root `track` (rows of [`track`], `fps` frames per second) with its steps taken
/// out of the path: x and z low-passed by a Gaussian of [`STEADY_SECONDS`], the track continued
/// past each end by its point reflection through that end (so the first and last rows stay
/// where they are and a steady walk keeps its speed to the last frame); heading and height as
/// they are. A person's pelvis sways sideways and surges forward with every step (a walk at
/// 0.88 m/s on the dog varied by ±0.17 m/s frame to frame, now ±0.03, a captured dog's by ±0.10); a
/// four-legged body carried on that path jerked as no animal does. The heading needs none of
/// this: hips and shoulders counter-rotate, and their mean yaws by about 1.5° a step.
pub fn steady(track: &[[f32; 4]], fps: f64) -> Vec<[f32; 4]> {
    let n = track.len() as i64;
    if n == 0 {
        return Vec::new();
    }
    let sigma = STEADY_SECONDS * fps;
    let reach = (3.0 * sigma).ceil() as i64;
    let weights: Vec<f64> = (-reach..=reach)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    let value = |g: i64, c: usize| -> f64 {
        let at = |i: i64| track[i as usize][c] as f64;
        match g {
            g if g < 0 => 2.0 * at(0) - at((-g).min(n - 1)),
            g if g >= n => 2.0 * at(n - 1) - at((2 * (n - 1) - g).max(0)),
            g => at(g),
        }
    };
    (0..n)
        .map(|i| {
            let mut row = track[i as usize];
            for (c, out) in row.iter_mut().enumerate().take(2) {
                let sum: f64 = (-reach..=reach)
                    .zip(&weights)
                    .map(|(k, w)| w * value(i + k, c))
                    .sum();
                *out = (sum / total) as f32;
            }
            row
        })
        .collect()
}

fn follow(
    skeleton: &Skeleton,
    clip: &Clip,
    source: &[[f32; 4]],
    scale: f64,
    heights: bool,
) -> Result<Clip> {
    let (Some(own), Some(first)) = (track(skeleton, clip), source.first()) else {
        return Ok(clip.clone());
    };
    let frames = clip.frames();
    let joints = clip.joint_count();
    let s0 = first[2] as f64;
    let a0 = own.first().map_or(0.0, |r| r[2] as f64);
    let root = clip.root_translation();
    let mut rotations = clip.rotations().to_vec();
    let start = DVec3::new(root[0].x, 0.0, root[0].z);
    // The source's path turned from its first heading onto the clip's.
    let turn = DQuat::from_rotation_y(a0 - s0);
    let xz = |r: &[f32; 4]| DVec3::new(r[0] as f64, 0.0, r[1] as f64);
    let mut positions = Vec::with_capacity(frames);
    for f in 0..frames {
        let r = &source[f.min(source.len() - 1)];
        let yaw = (r[2] as f64 - s0) - (own[f][2] as f64 - a0);
        rotations[f * joints] = (DQuat::from_rotation_y(yaw) * rotations[f * joints]).normalize();
        let at = start + turn * (xz(r) - xz(first)) * scale;
        let y = if heights {
            r[3] as f64 * scale
        } else {
            root[f].y
        };
        positions.push(DVec3::new(at.x, y, at.z));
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
    fn the_clip_turns_and_travels_as_the_source_does() {
        let (skeleton, clip) = straight();
        let source = turning(1.5);
        let turned = follow_path(&skeleton, &clip, &source, 0.5).unwrap();
        let t = track(&skeleton, &turned).unwrap();
        // A steady turn comes through whole, ends included.
        let mid = (t[30][2] - t[0][2]) as f64;
        assert!(
            (mid - 1.5 * 30.0 / 59.0).abs() < 1e-3,
            "heading change {mid} by frame 30"
        );
        let change = (t[59][2] - t[0][2]) as f64;
        assert!((change - 1.5).abs() < 1e-3, "heading change {change}");
        // The source's path at half its length, bending to the left (+X when facing +Z), at the
        // clip's own heights.
        let len = |r: &[DVec3]| r.windows(2).map(|w| (w[1] - w[0]).length()).sum::<f64>();
        let src: Vec<DVec3> = source
            .iter()
            .map(|r| DVec3::new(r[0] as f64, 0.0, r[1] as f64))
            .collect();
        let r = turned.root_translation();
        assert!((len(r) - 0.5 * len(&src)).abs() < 1e-5);
        assert!(r[59].x > 0.3);
        assert!(r
            .iter()
            .zip(clip.root_translation())
            .all(|(a, b)| a.y == b.y));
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
            let out = follow_path(&skeleton, &clip, source, 1.0).unwrap();
            let r = out.root_translation();
            r[59] - r[0]
        };
        let (b, s) = (end(&back), end(&right));
        assert!((b.z + 1.18).abs() < 1e-4 && b.x.abs() < 1e-4, "{b}");
        assert!((s.x + 1.18).abs() < 1e-4 && s.z.abs() < 1e-4, "{s}");
        // A source standing still holds the clip where it is, whatever its decoded steps.
        let still = vec![[0.0, 0.0, 0.0, 0.9]; 60];
        assert!(end(&still).length() < 1e-9);
    }

    #[test]
    fn a_steady_path_loses_the_sway_of_steps_and_keeps_the_walk() {
        // A person walking +Z at 1.2 m/s, swaying 3 cm sideways per stride (0.9 Hz), surging
        // 10 % with each step (1.8 Hz), yawing 6° per stride as it turns left at 0.3 rad/s.
        let fps = 20.0;
        let w = std::f64::consts::TAU * 0.9;
        let track: Vec<[f32; 4]> = (0..200)
            .map(|f| {
                let t = f as f64 / fps;
                let z = 1.2 * t + 0.01 * (2.0 * w * t).sin();
                let x = 0.03 * (w * t).sin();
                let yaw = 0.3 * t + 0.1 * (w * t).sin();
                [x as f32, z as f32, yaw as f32, 0.9]
            })
            .collect();
        let out = steady(&track, fps);
        assert_eq!(out.len(), track.len());
        for f in [0, 199] {
            assert!(
                (out[f][0] - track[f][0]).abs() < 1e-6 && (out[f][1] - track[f][1]).abs() < 1e-6
            );
        }
        let lateral = |t: &[[f32; 4]]| {
            t[40..160]
                .iter()
                .map(|r| r[0] as f64)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(x), b.max(x))
                })
        };
        let (lo, hi) = lateral(&out);
        assert!(hi - lo < 0.01, "sway {:.3} m left of 0.06", hi - lo);
        // Speed steady within 2 %; heading and height untouched.
        for f in 40..160 {
            let v = (out[f + 1][1] - out[f][1]) as f64 * fps;
            assert!((v - 1.2).abs() < 0.024, "frame {f}: {v} m/s");
            assert_eq!((out[f][2], out[f][3]), (track[f][2], track[f][3]));
        }
        // The distance covered is the walk's.
        let end = out[199][1] as f64;
        assert!((end - 1.2 * 199.0 / fps).abs() < 0.05, "{end}");
        assert!(steady(&[], fps).is_empty());
    }

    #[test]
    fn dynamic_similarity_slows_a_smaller_animal_by_the_root_of_its_size() {
        let human = crate::motion::skeleton_file::builtin("human-bandai")
            .unwrap()
            .skeleton;
        let dog = species::find("dog").unwrap().skeleton().unwrap();
        let k = froude_scale(&dog, &human);
        let ratio = standing_height(&dog) / standing_height(&human);
        assert!(ratio < 1.0, "the dog stands lower than a person");
        assert!((k * k - ratio).abs() < 1e-12 && k > ratio);
        assert!((froude_scale(&human, &human) - 1.0).abs() < 1e-12);
    }
}
