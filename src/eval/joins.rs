//! Transition metrics at the joins of composed clips (FlowMDM, CVPR 2024): jerk is the third
//! time derivative of joint positions; **Peak Jerk** is the largest per-frame jerk (mean over
//! joints, ÷ body height) within [`WINDOW`] seconds either side of a join, **Area Under Jerk**
//! the integral over that window of the jerk above the real captures' median level, and **foot
//! skate** the mean horizontal speed of contact points on the floor in the window
//! ([`super::features::physical`]). Each is set against the same numbers on real dog captures at
//! the same frame rate, measured on windows centred every [`WINDOW`] seconds along every capture.

use serde::Serialize;

use crate::error::Result;
use crate::generate::checkpoint::Checkpoint;
use crate::generate::post;
use crate::motion::{fk, Clip, Skeleton};

use super::features::{body_height, physical};

/// Half-width of the window around a join, seconds.
pub const WINDOW: f64 = 0.5;

/// The three metrics of one window.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Transition {
    /// Largest per-frame jerk in the window, body heights per second³.
    pub peak_jerk: f64,
    /// Jerk above the real median integrated over the window, body heights per second².
    pub area_under_jerk: f64,
    /// Foot skate in the window, body heights per second.
    pub skate: f64,
}

/// The real captures' metrics: median per-frame jerk and the 95th percentile of each metric
/// over their windows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Real {
    /// Median per-frame jerk, body heights per second³.
    pub median_jerk: f64,
    /// 95th percentiles over the real windows.
    pub p95: Transition,
    /// Windows measured.
    pub windows: usize,
}

/// Per-frame jerk of `clip` on `skeleton`: the mean over joints of |third difference| ·
/// fps³ ÷ body height; the first three frames repeat the fourth's.
pub fn jerk(skeleton: &Skeleton, clip: &Clip) -> Vec<f64> {
    let n = skeleton.len();
    let frames = clip.frames();
    let h = body_height(skeleton);
    let fps3 = clip.fps().powi(3);
    let p = fk::positions(skeleton, clip);
    let mut out = vec![0.0; frames];
    for f in 3..frames {
        let mut sum = 0.0;
        for j in 0..n {
            let x = |k: usize| p[(f - k) * n + j];
            sum += (x(0) - 3.0 * x(1) + 3.0 * x(2) - x(3)).length();
        }
        out[f] = sum / n as f64 * fps3 / h;
    }
    for f in 0..3.min(frames) {
        out[f] = out.get(3).copied().unwrap_or(0.0);
    }
    out
}

/// The metrics of the window around frame `at` of `clip` (whose per-frame jerk is `j`), with
/// `level` the real median jerk.
pub fn around(
    skeleton: &Skeleton,
    clip: &Clip,
    j: &[f64],
    at: usize,
    level: f64,
) -> Result<Transition> {
    let w = (WINDOW * clip.fps()).round() as usize;
    let a = at.saturating_sub(w);
    let b = (at + w + 1).min(clip.frames());
    let dt = 1.0 / clip.fps();
    let span = clip.frames_in(a..b);
    Ok(Transition {
        peak_jerk: j[a..b].iter().copied().fold(0.0, f64::max),
        area_under_jerk: j[a..b].iter().map(|v| (v - level).max(0.0) * dt).sum(),
        skate: physical(skeleton, &span).skate,
    })
}

/// The real captures of `ck`'s animal library, played at `fps` on the library's skeleton.
pub fn real(ck: &Checkpoint, fps: f64) -> Result<Real> {
    let skeleton = &ck.animal.skeleton;
    let mut clips = Vec::new();
    for (_, row, frames) in ck.animal_library.captured_clips() {
        let c = ck.animal_library.captured_rows(row, frames, skeleton)?;
        let n = ((c.frames() - 1) as f64 * fps / c.fps()).floor() as usize + 1;
        clips.push(post::resample_exact(&c, fps, n)?);
    }
    let jerks: Vec<Vec<f64>> = clips.iter().map(|c| jerk(skeleton, c)).collect();
    let mut all: Vec<f64> = jerks.iter().flat_map(|j| j[3..].iter().copied()).collect();
    all.sort_by(f64::total_cmp);
    let median_jerk = all.get(all.len() / 2).copied().unwrap_or(0.0);
    let step = (WINDOW * fps).round() as usize;
    let mut windows = Vec::new();
    for (c, j) in clips.iter().zip(&jerks) {
        let mut at = 2 * step;
        while at + 2 * step < c.frames() {
            windows.push(around(skeleton, c, j, at, median_jerk)?);
            at += step;
        }
    }
    let p95 = |f: fn(&Transition) -> f64| {
        let mut v: Vec<f64> = windows.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() * 95 / 100).copied().unwrap_or(0.0)
    };
    Ok(Real {
        median_jerk,
        p95: Transition {
            peak_jerk: p95(|t| t.peak_jerk),
            area_under_jerk: p95(|t| t.area_under_jerk),
            skate: p95(|t| t.skate),
        },
        windows: windows.len(),
    })
}

impl Transition {
    /// Whether each metric is within the real captures' 95th percentile: (peak jerk, area under
    /// jerk, skate).
    pub fn within(&self, real: &Real) -> [bool; 3] {
        [
            self.peak_jerk <= real.p95.peak_jerk,
            self.area_under_jerk <= real.p95.area_under_jerk,
            self.skate <= real.p95.skate,
        ]
    }
}
