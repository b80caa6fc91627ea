//! The model's per-frame input features and their statistics.
//!
//! A frame of a clip with `J` joints packs into `J + 1` slots of 6 numbers: slots `0..J` are the
//! joints' local rotations in 6D (first two matrix columns), slot `J` is the root's horizontal
//! velocity and height `(vx, y, vz)` followed by three zeros.
//!
//! The paper stores the absolute root position there; a velocity does not depend on where a crop
//! of a window starts, so the trajectory of any span can be learned and integrated back
//! ([`root_track`]). `vx, vz` are metres per frame: frame `f` holds the step from `f` to `f + 1`
//! (the last frame repeats the one before).

use glam::DVec3;

use crate::motion::rotation::quat_to_6d;
use crate::motion::Clip;

/// The features of frame `frame`: `joints + 1` slots of 6.
pub fn pack_frame(clip: &Clip, frame: usize) -> Vec<[f64; 6]> {
    let mut out: Vec<[f64; 6]> = clip.pose(frame).iter().map(|q| quat_to_6d(*q)).collect();
    let root = clip.root_translation();
    let t = root[frame];
    let step = match root.len() {
        0 | 1 => DVec3::ZERO,
        n => {
            let f = frame.min(n - 2);
            root[f + 1] - root[f]
        }
    };
    out.push([step.x, t.y, step.z, 0.0, 0.0, 0.0]);
    out
}

/// Root positions from per-frame root slots `(vx, y, vz)`: frame 0 at the x/z origin, each next
/// frame one step further.
pub fn root_track(slots: &[DVec3]) -> Vec<DVec3> {
    let (mut x, mut z) = (0.0, 0.0);
    slots
        .iter()
        .map(|s| {
            let p = DVec3::new(x, s.y, z);
            x += s.x;
            z += s.z;
            p
        })
        .collect()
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

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn root_slots_integrate_back_to_the_track() {
        let track: Vec<DVec3> = (0..7)
            .map(|i| {
                let f = i as f64;
                DVec3::new(0.3 * f.sin() * f, 0.5 + 0.01 * f, 0.2 * f * f)
            })
            .collect();
        let clip = Clip::new(20.0, 1, track.clone(), vec![DQuat::IDENTITY; 7]).unwrap();
        let slots: Vec<DVec3> = (0..7)
            .map(|f| {
                let s = pack_frame(&clip, f)[1];
                DVec3::new(s[0], s[1], s[2])
            })
            .collect();
        let back = root_track(&slots);
        for (a, b) in back.iter().zip(&track) {
            assert!(a.distance(*b) < 1e-12, "{a} vs {b}");
        }
    }
}
