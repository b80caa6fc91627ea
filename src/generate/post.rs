//! Post-processing of a generated clip: exact length (looping with a cross-fade when the model's
//! motion is shorter), feet on the floor, root motion kept or removed, and the output frame rate.

use glam::{DQuat, DVec3, DVec4};

use crate::data::canonical;
use crate::error::{Error, Result};
use crate::motion::rotation::slerp;
use crate::motion::{Clip, Skeleton};

/// Frames of a cross-fade where a loop joins itself.
pub const BLEND_FRAMES: usize = 8;

/// `clip` cut or extended to exactly `frames` frames. A shorter clip repeats: each repeat turned
/// and moved so its first frame continues the heading and place of the frame it joins, the two
/// blended over [`BLEND_FRAMES`] (slerp of rotations, lerp of the root). Returns the clip and
/// the number of repeats added.
pub fn fit_length(skeleton: &Skeleton, clip: &Clip, frames: usize) -> Result<(Clip, usize)> {
    let n = clip.frames();
    if n == 0 || frames == 0 {
        return Err(Error::Clip("cannot fit an empty clip".into()));
    }
    let joints = clip.joint_count();
    let blend = BLEND_FRAMES.min(n / 4);
    let mut root: Vec<DVec3> = clip.root_translation().to_vec();
    let mut rot = clip.rotations().to_vec();
    let mut repeats = 0;
    while root.len() < frames {
        let join = root.len() - blend;
        // The frame the repeat continues from: the first blended one, or the last frame when
        // the clip is too short to blend (under 4 frames).
        let from = join.min(root.len() - 1);
        let so_far = Clip::new(clip.fps(), joints, root.clone(), rot.clone())?;
        let yaw = canonical::frame_heading(skeleton, &so_far, from)?
            - canonical::frame_heading(skeleton, clip, 0)?;
        let turned = canonical::move_clip(clip, yaw, DVec3::ZERO);
        let start = turned.root_translation()[0];
        let shift = DVec3::new(root[from].x - start.x, 0.0, root[from].z - start.z);
        let next = canonical::move_clip(&turned, 0.0, shift);
        for k in 0..blend {
            let w = (k + 1) as f64 / (blend + 1) as f64;
            let f = join + k;
            root[f] = root[f].lerp(next.root_translation()[k], w);
            for j in 0..joints {
                rot[f * joints + j] = slerp(rot[f * joints + j], next.pose(k)[j], w);
            }
        }
        root.extend_from_slice(&next.root_translation()[blend..]);
        rot.extend_from_slice(&next.rotations()[blend * joints..]);
        repeats += 1;
    }
    root.truncate(frames);
    rot.truncate(frames * joints);
    Ok((Clip::new(clip.fps(), joints, root, rot)?, repeats))
}

/// `clip` with its feet on the floor: moved up or down so the 10th percentile of the per-frame
/// lowest contact joint is at y = 0, then lifted on each frame where a contact would still be
/// below it.
pub fn ground(skeleton: &Skeleton, clip: &Clip) -> Clip {
    let lows = canonical::lowest_contacts(skeleton, clip);
    let mut sorted = lows.clone();
    sorted.sort_by(f64::total_cmp);
    let floor = sorted[sorted.len() / 10];
    let root = clip
        .root_translation()
        .iter()
        .zip(&lows)
        .map(|(t, low)| {
            let y = t.y - floor;
            DVec3::new(t.x, y + (floor - low).max(0.0), t.z)
        })
        .collect();
    with_root(clip, root)
}

/// `clip` with the root's horizontal motion removed (height kept).
pub fn in_place(clip: &Clip) -> Clip {
    let root = clip
        .root_translation()
        .iter()
        .map(|t| DVec3::new(0.0, t.y, 0.0))
        .collect();
    with_root(clip, root)
}

/// A captured animal's `clip` (its path already scaled by `size`, the species' standing height
/// over the captured animal's) played √`size` times slower when `size` is over 1: lengths scale
/// by `size`, so at the same Froude number v² / (g h) times scale by √`size` (a dog's gallop on a
/// horse had covered 17 m/s at the dog's stride rate; now 8.6 m/s). Only the frame rate changes,
/// so the frames stay the capture's. Smaller species keep the capture's timing: a faster one
/// would need more motion than the window holds.
pub fn dynamic_timing(clip: &Clip, size: f64) -> Clip {
    if size <= 1.0 {
        return clip.clone();
    }
    Clip::from_parts(
        clip.fps() / size.sqrt(),
        clip.joint_count(),
        clip.root_translation().to_vec(),
        clip.rotations().to_vec(),
        clip.animated_offsets().to_vec(),
    )
}

/// `clip` played at `pace` times its rate (its frames kept, its frame rate scaled).
pub fn paced(clip: &Clip, pace: f64) -> Clip {
    Clip::from_parts(
        clip.fps() * pace,
        clip.joint_count(),
        clip.root_translation().to_vec(),
        clip.rotations().to_vec(),
        clip.animated_offsets().to_vec(),
    )
}

fn with_root(clip: &Clip, root: Vec<DVec3>) -> Clip {
    Clip::from_parts(
        clip.fps(),
        clip.joint_count(),
        root,
        clip.rotations().to_vec(),
        clip.animated_offsets().to_vec(),
    )
}

/// Source frames at `from` fps needed to cover `frames` frames at `fps`.
pub fn frames_needed(frames: usize, fps: f64, from: f64) -> usize {
    if frames <= 1 {
        return frames;
    }
    ((frames - 1) as f64 * from / fps - 1e-9).ceil() as usize + 1
}

/// Exactly `frames` frames of `clip` at `fps`: frame `i` samples the source at `i / fps` seconds
/// (slerp of rotations, lerp of translations), holding the last frame past its end.
pub fn resample_exact(clip: &Clip, fps: f64, frames: usize) -> Result<Clip> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(Error::Argument(format!(
            "fps must be a positive number, got {fps}"
        )));
    }
    let n = clip.frames();
    let joints = clip.joint_count();
    let mut root = Vec::with_capacity(frames);
    let mut rot = Vec::with_capacity(frames * joints);
    for i in 0..frames {
        let src = i as f64 * clip.fps() / fps;
        let k = (src.floor() as usize).min(n - 1);
        let next = (k + 1).min(n - 1);
        let a = (src - k as f64).clamp(0.0, 1.0);
        root.push(clip.root_translation()[k].lerp(clip.root_translation()[next], a));
        let (p0, p1) = (clip.pose(k), clip.pose(next));
        rot.extend(p0.iter().zip(p1).map(|(q0, q1)| slerp(*q0, *q1, a)));
    }
    Clip::new(fps, joints, root, rot)
}

/// Binomial weights of [`smooth_rotations`], over frames −2..=2 (at 20 fps: ±0.1 s).
pub const SMOOTHING: [f64; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];

/// `clip` with every joint's rotation low-passed over time by [`SMOOTHING`] (each neighbour
/// sign-aligned to the frame, the weighted sum renormalised; the window is cut at the ends). The
/// decoder upsamples its latent by repeating each latent frame four times, and its output turns
/// in steps at those boundaries; this takes the steps out and keeps slower motion.
pub fn smooth_rotations(clip: &Clip) -> Result<Clip> {
    let (frames, n) = (clip.frames(), clip.joint_count());
    let src = clip.rotations();
    let mut out = src.to_vec();
    let r = SMOOTHING.len() as i64 / 2;
    for j in 0..n {
        for f in 0..frames as i64 {
            let q = src[f as usize * n + j];
            let mut acc = DVec4::ZERO;
            for (k, w) in SMOOTHING.iter().enumerate() {
                let g = f + k as i64 - r;
                if !(0..frames as i64).contains(&g) {
                    continue;
                }
                let p = src[g as usize * n + j];
                let p = if p.dot(q) < 0.0 { -p } else { p };
                acc += DVec4::from(p) * *w;
            }
            out[f as usize * n + j] = DQuat::from_vec4(acc).normalize();
        }
    }
    Clip::new(clip.fps(), n, clip.root_translation().to_vec(), out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    fn line(frames: usize) -> Clip {
        let root = (0..frames)
            .map(|i| DVec3::new(0.0, 1.0, 0.1 * i as f64))
            .collect();
        Clip::new(20.0, 1, root, vec![DQuat::IDENTITY; frames]).unwrap()
    }

    #[test]
    fn a_bigger_species_plays_a_capture_slower_and_a_smaller_one_as_it_is() {
        let clip = line(40);
        let slow = dynamic_timing(&clip, 4.0);
        assert_eq!(slow.fps(), clip.fps() / 2.0);
        assert_eq!(slow.root_translation(), clip.root_translation());
        assert_eq!(slow.rotations(), clip.rotations());
        assert_eq!(dynamic_timing(&clip, 0.5).fps(), clip.fps());
        // Resampled at the capture's rate, the slow clip covers half the path in the same time.
        let out = resample_exact(&slow, clip.fps(), 40).unwrap();
        let end = out.root_translation()[39].distance(out.root_translation()[0]);
        let full = clip.root_translation()[39].distance(clip.root_translation()[0]);
        assert!((end / full - 0.5).abs() < 0.05, "{end} of {full}");
    }

    #[test]
    fn exact_resampling_gives_the_asked_frames() {
        let c = line(21);
        for (fps, frames) in [(30.0, 31), (24.0, 25), (60.0, 61), (20.0, 21), (12.5, 13)] {
            let r = resample_exact(&c, fps, frames).unwrap();
            assert_eq!(r.frames(), frames);
            assert_eq!(r.fps(), fps);
            let end = r.root_translation()[frames - 1].z;
            let want = 2.0 * ((frames - 1) as f64 / fps).min(1.0);
            assert!(
                (end - want).abs() < 1e-9,
                "{fps}: ends at {end}, not {want}"
            );
        }
        assert_eq!(frames_needed(180, 30.0, 20.0), 121);
        assert_eq!(frames_needed(181, 30.0, 20.0), 121);
        assert_eq!(frames_needed(182, 30.0, 20.0), 122);
    }

    #[test]
    fn looping_reaches_the_length_and_continues_the_path() {
        let species = crate::species::find("dog").unwrap();
        let skel = species.skeleton().unwrap();
        let n = skel.len();
        let root = (0..40)
            .map(|i| DVec3::new(0.0, 0.5, 0.05 * i as f64))
            .collect();
        let clip = Clip::new(20.0, n, root, vec![DQuat::IDENTITY; 40 * n]).unwrap();
        let (long, repeats) = fit_length(&skel, &clip, 100).unwrap();
        assert_eq!((long.frames(), repeats), (100, 2));
        let z: Vec<f64> = long.root_translation().iter().map(|t| t.z).collect();
        for w in z.windows(2) {
            let step = w[1] - w[0];
            assert!(
                step > 0.0 && step < 0.11,
                "root jumps by {step} m at a join"
            );
        }
        let (short, repeats) = fit_length(&skel, &clip, 10).unwrap();
        assert_eq!((short.frames(), repeats), (10, 0));
        // Clips too short to blend (1 to 3 frames) repeat from their last frame.
        for n_frames in 1..4 {
            let root = (0..n_frames)
                .map(|i| DVec3::new(0.0, 0.5, 0.05 * i as f64))
                .collect();
            let tiny = Clip::new(20.0, n, root, vec![DQuat::IDENTITY; n_frames * n]).unwrap();
            let (long, _) = fit_length(&skel, &tiny, 20).unwrap();
            assert_eq!(long.frames(), 20, "{n_frames}-frame clip");
        }
    }

    #[test]
    fn smoothing_removes_a_step_and_keeps_a_steady_turn() {
        use glam::DQuat;
        let n = 12;
        let step: Vec<DQuat> = (0..n)
            .map(|f| DQuat::from_rotation_y(if f < 6 { 0.0 } else { 0.4 }))
            .collect();
        let ramp: Vec<DQuat> = (0..n)
            .map(|f| DQuat::from_rotation_y(0.05 * f as f64))
            .collect();
        for (rot, steady) in [(step, false), (ramp, true)] {
            let clip = Clip::new(20.0, 1, vec![DVec3::ZERO; n], rot.clone()).unwrap();
            let out = smooth_rotations(&clip).unwrap();
            let angle = |q: DQuat| q.to_axis_angle().1 * q.to_axis_angle().0.y.signum();
            let jump = (angle(out.rotations()[6]) - angle(out.rotations()[5])).abs();
            if steady {
                assert!((angle(out.rotations()[6]) - 0.3).abs() < 1e-9);
            } else {
                assert!(jump < 0.2, "a 0.4 rad step stays {jump} rad");
            }
        }
    }
}
