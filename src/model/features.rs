//! The network's input and output features: a clip as normalised `(J+1) × 6` slots per frame
//! (joint 6D rotations, then the root slot), a skeleton's offsets as the network sees them, and
//! the way back from features to a clip. Training, generation and the library all use these.

use glam::DVec3;

use crate::data::canonical;
use crate::data::features::{pack_frame, root_track};
use crate::error::Result;
use crate::motion::rotation::sixd_to_quat;
use crate::motion::{Clip, Skeleton};

/// The model features of every frame of `clip`, normalised: `frames × (J+1) × 6` floats.
pub fn normalised(clip: &Clip, mean: &[[f32; 6]], std: &[[f32; 6]]) -> Vec<f32> {
    let mut f = Vec::with_capacity(clip.frames() * mean.len() * 6);
    for frame in 0..clip.frames() {
        for (s, slot) in pack_frame(clip, frame).iter().enumerate() {
            for (i, v) in slot.iter().enumerate() {
                f.push(((v - mean[s][i] as f64) / std[s][i] as f64) as f32);
            }
        }
    }
    f
}

/// Offsets of every joint `(J+1) × 3` with the root joint and root slot zero.
pub fn offsets_of(skeleton: &Skeleton) -> Vec<f32> {
    let mut out = vec![0f32; (skeleton.len() + 1) * 3];
    for (j, joint) in skeleton.joints().iter().enumerate().skip(1) {
        for i in 0..3 {
            out[j * 3 + i] = joint.offset[i] as f32;
        }
    }
    out
}

/// A clip from denormalised model features `[frame][slot][6]`.
pub fn unpack(frames: &[Vec<Vec<f32>>], mean: &[[f32; 6]], std: &[[f32; 6]]) -> Result<Clip> {
    let slots = mean.len();
    let (mut rot, mut root) = (Vec::new(), Vec::new());
    for f in frames {
        let v = |s: usize, i: usize| f[s][i] as f64 * std[s][i] as f64 + mean[s][i] as f64;
        for s in 0..slots - 1 {
            rot.push(sixd_to_quat([
                v(s, 0),
                v(s, 1),
                v(s, 2),
                v(s, 3),
                v(s, 4),
                v(s, 5),
            ]));
        }
        root.push(DVec3::new(
            v(slots - 1, 0),
            v(slots - 1, 1),
            v(slots - 1, 2),
        ));
    }
    Clip::new(canonical::FPS, slots - 1, root_track(&root), rot)
}
