//! The model's per-frame input features and their statistics.
//!
//! A frame of a clip with `J` joints packs into `J + 1` slots of 6 numbers: slots `0..J` are the
//! joints' local rotations in 6D (first two matrix columns), slot `J` is the root position
//! `(x, y, z)` followed by three zeros (the paper's layout).

use crate::motion::rotation::quat_to_6d;
use crate::motion::Clip;

/// The features of frame `frame`: `joints + 1` slots of 6.
pub fn pack_frame(clip: &Clip, frame: usize) -> Vec<[f64; 6]> {
    let mut out: Vec<[f64; 6]> = clip.pose(frame).iter().map(|q| quat_to_6d(*q)).collect();
    let t = clip.root_translation()[frame];
    out.push([t.x, t.y, t.z, 0.0, 0.0, 0.0]);
    out
}

/// Running mean and variance of features (Welford, in f64).
#[derive(Clone, Debug)]
pub struct Stats {
    count: f64,
    mean: Vec<[f64; 6]>,
    m2: Vec<[f64; 6]>,
}

impl Stats {
    /// Empty statistics for `slots` slots.
    pub fn new(slots: usize) -> Stats {
        Stats {
            count: 0.0,
            mean: vec![[0.0; 6]; slots],
            m2: vec![[0.0; 6]; slots],
        }
    }

    /// Adds every frame of `clip`.
    pub fn add_clip(&mut self, clip: &Clip) {
        for f in 0..clip.frames() {
            self.count += 1.0;
            for (s, slot) in pack_frame(clip, f).iter().enumerate() {
                for (i, x) in slot.iter().enumerate() {
                    let d = x - self.mean[s][i];
                    self.mean[s][i] += d / self.count;
                    self.m2[s][i] += d * (x - self.mean[s][i]);
                }
            }
        }
    }

    /// Mean and standard deviation per feature; a standard deviation below 1e-6 becomes 1.
    pub fn finish(&self) -> (Vec<[f32; 6]>, Vec<[f32; 6]>) {
        let mean = self.mean.iter().map(|m| m.map(|v| v as f32)).collect();
        let std = self
            .m2
            .iter()
            .map(|m| {
                m.map(|v| {
                    let s = (v / self.count.max(1.0)).sqrt();
                    if s < 1e-6 {
                        1.0
                    } else {
                        s as f32
                    }
                })
            })
            .collect();
        (mean, std)
    }
}
