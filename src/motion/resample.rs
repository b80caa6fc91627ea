//! Changing a clip's frame rate: linear interpolation of translations, slerp of rotations.
//!
//! Euler angles are never interpolated. The resampled clip keeps the duration (up to one output
//! frame): frame `i` of the result is the source sampled at `i / fps_out` seconds.

use crate::error::{Error, Result};
use crate::motion::clip::Clip;
use crate::motion::rotation::slerp;

/// Resamples `clip` to `fps` frames per second.
pub fn resample(clip: &Clip, fps: f64) -> Result<Clip> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(Error::Argument(format!(
            "fps must be a positive number, got {fps}"
        )));
    }
    if (fps - clip.fps()).abs() < 1e-9 {
        return Ok(clip.clone());
    }
    let frames_in = clip.frames();
    let frames_out = (clip.duration() * fps + 1e-6).floor() as usize + 1;
    let joints = clip.joint_count();
    // Source position of each output frame: (index, fraction).
    let at: Vec<(usize, f64)> = (0..frames_out)
        .map(|i| {
            let src = i as f64 * clip.fps() / fps;
            let k = (src.floor() as usize).min(frames_in - 1);
            let k = k.min(frames_in.saturating_sub(2));
            let a = if frames_in == 1 {
                0.0
            } else {
                (src - k as f64).clamp(0.0, 1.0)
            };
            (k, a)
        })
        .collect();
    let lerp_track = |track: &[glam::DVec3]| -> Vec<glam::DVec3> {
        at.iter()
            .map(|&(k, a)| {
                let next = (k + 1).min(frames_in - 1);
                track[k].lerp(track[next], a)
            })
            .collect()
    };
    let root = lerp_track(clip.root_translation());
    let mut rotations = Vec::with_capacity(frames_out * joints);
    for &(k, a) in &at {
        let next = (k + 1).min(frames_in - 1);
        let (p0, p1) = (clip.pose(k), clip.pose(next));
        rotations.extend(p0.iter().zip(p1).map(|(q0, q1)| slerp(*q0, *q1, a)));
    }
    let offsets = clip
        .animated_offsets()
        .iter()
        .map(|t| t.as_deref().map(lerp_track))
        .collect();
    Ok(Clip::from_parts(fps, joints, root, rotations, offsets))
}
