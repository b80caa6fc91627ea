//! A segment's path bent to the shape its text names ([`crate::text::shape`]): "runs in a
//! circle" runs the motion the gait picked with its heading turned steadily through full
//! turns, so the path closes on itself; "turns right" turns the body by the turn's angle.
//!
//! The body's heading gets an added yaw `a = ψ(u) − (H(t) − H(0))`, where ψ is the shape's
//! heading profile, u the share of the segment's path travelled so far (of its time, for a
//! motion that stays on the spot) and H the source's own heading smoothed over
//! [`SMOOTH_SECONDS`]: the source's sway stays, its turns (a trot window that drifts left, then
//! back) are replaced by the shape's. A body turn ("turns right": 90°) is a profile like the
//! others, ψ rising evenly to the turn's angle, so the segment ends turned by just that angle
//! whatever the capture turned. Each frame's horizontal step is
//! turned by the same yaw, so the animal travels the way it faces at the source's speed, and
//! since the heading turns by distance, not time, a circle closes even when the speed varies.
//! Feet are planted afterwards by the finishing stages.

use std::f64::consts::{PI, TAU};

use glam::{DQuat, DVec3};

use crate::data::tracks::track;
use crate::error::Result;
use crate::motion::{Clip, Skeleton};
use crate::text::cues::Side;
use crate::text::shape::Shape;

/// Slowest mean speed, m/s, at which the shape is laid out by distance travelled (slower: by
/// time, as for turning on the spot).
pub const MIN_TRAVEL: f64 = 0.1;

/// Window over which the source's heading is averaged to tell its turns (removed) from its
/// gait's sway (kept), seconds.
pub const SMOOTH_SECONDS: f64 = 1.0;

/// Peak heading swing of a zigzag to either side, radians.
pub const ZIGZAG_SWING: f64 = PI / 4.0;

/// Time of one zigzag (left and back, right and back), seconds.
pub const ZIGZAG_PERIOD: f64 = 2.5;

/// The heading profile ψ(t) of `shape` at `t` (0 to 1 over a segment of `seconds`), radians,
/// left positive; `left` says which way a shape with no side of its own turns.
pub fn heading(shape: Shape, t: f64, seconds: f64, left: bool) -> f64 {
    let sign = |side: Option<Side>| match side.map_or(left, |s| s != Side::Right) {
        true => 1.0,
        false => -1.0,
    };
    match shape {
        Shape::Circle { laps, side } => sign(side) * TAU * laps as f64 * t,
        Shape::FigureEight { side } => sign(side) * 2.0 * TAU * t.min(1.0 - t),
        Shape::Zigzag => {
            let turns = (seconds / ZIGZAG_PERIOD).round().max(1.0);
            sign(None) * ZIGZAG_SWING * (TAU * turns * t).sin()
        }
        Shape::Turn { degrees, side } => sign(side) * (degrees as f64).to_radians() * t,
    }
}

/// `clip` on `skeleton` with its heading and path bent to `shape` (see the module docs);
/// `left` picks the side of a shape that names none. A clip the skeleton gives no heading for
/// is returned as it is.
pub fn bend(skeleton: &Skeleton, clip: &Clip, shape: Shape, left: bool) -> Result<Clip> {
    let frames = clip.frames();
    let Some(own) = track(skeleton, clip) else {
        return Ok(clip.clone());
    };
    if frames < 2 {
        return Ok(clip.clone());
    }
    let seconds = (frames - 1) as f64 / clip.fps();
    let smooth = smoothed(&own, (SMOOTH_SECONDS * clip.fps() / 2.0).round() as usize);
    let joints = clip.joint_count();
    let root = clip.root_translation();
    let mut rotations = clip.rotations().to_vec();
    // Share of the path travelled by each frame (or of the time, on the spot).
    let flat = |v: DVec3| DVec3::new(v.x, 0.0, v.z).length();
    let mut travelled = vec![0.0; frames];
    for f in 1..frames {
        travelled[f] = travelled[f - 1] + flat(root[f] - root[f - 1]);
    }
    let path = travelled[frames - 1];
    let share = |f: usize| match path / seconds >= MIN_TRAVEL {
        true => travelled[f] / path,
        false => f as f64 / (frames - 1) as f64,
    };
    let mut positions = Vec::with_capacity(frames);
    let mut at = root[0];
    for f in 0..frames {
        let t = share(f);
        let yaw =
            DQuat::from_rotation_y(heading(shape, t, seconds, left) - (smooth[f] - smooth[0]));
        if f > 0 {
            let step = root[f] - root[f - 1];
            let turned = yaw * DVec3::new(step.x, 0.0, step.z);
            at += DVec3::new(turned.x, step.y, turned.z);
        }
        positions.push(at);
        rotations[f * joints] = (yaw * rotations[f * joints]).normalize();
    }
    Clip::new(clip.fps(), joints, positions, rotations)
}

/// The heading (third column of `track`, unwrapped) averaged over `half` frames each side (fewer
/// near the ends, the window staying centred, so a steady turn is followed to the last frame).
fn smoothed(track: &[[f32; 4]], half: usize) -> Vec<f64> {
    let n = track.len();
    (0..n)
        .map(|f| {
            let h = half.min(f).min(n - 1 - f);
            let (a, b) = (f - h, f + h + 1);
            track[a..b].iter().map(|r| r[2] as f64).sum::<f64>() / (b - a) as f64
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::species;

    /// The dog walking straight along +Z at 1 m/s for `seconds` at 30 fps.
    fn straight(seconds: f64) -> (Skeleton, Clip) {
        let skeleton = species::find("dog").unwrap().skeleton().unwrap();
        let y = skeleton.joints()[0].offset.y;
        let n = skeleton.len();
        let frames = (seconds * 30.0) as usize + 1;
        let root = (0..frames)
            .map(|f| DVec3::new(0.0, y, f as f64 / 30.0))
            .collect();
        let clip = Clip::new(30.0, n, root, vec![DQuat::IDENTITY; frames * n]).unwrap();
        (skeleton, clip)
    }

    #[test]
    fn a_circle_turns_once_and_closes_the_path() {
        let (skeleton, clip) = straight(6.0);
        for (side, sign) in [(Side::Left, 1.0), (Side::Right, -1.0)] {
            let shape = Shape::Circle {
                laps: 1,
                side: Some(side),
            };
            let bent = bend(&skeleton, &clip, shape, false).unwrap();
            let t = track(&skeleton, &bent).unwrap();
            let turn = (t[t.len() - 1][2] - t[0][2]) as f64;
            assert!((turn - sign * TAU).abs() < 0.05, "turn {turn}");
            let r = bent.root_translation();
            let (first, last) = (r[0], r[r.len() - 1]);
            // 6 m of path round a circle of 6 m circumference: back within a few cm.
            assert!((last - first).length() < 0.1, "{first} → {last}");
            let far = r.iter().map(|p| (*p - first).length()).fold(0.0, f64::max);
            assert!((far - 6.0 / PI).abs() < 0.1, "diameter {far}");
            // Speed is kept frame to frame.
            let step = (r[10] - r[9]).length();
            assert!((step - 1.0 / 30.0).abs() < 1e-6, "step {step}");
        }
    }

    #[test]
    fn a_turn_ends_at_its_angle_whatever_the_source_turned() {
        let (skeleton, clip) = straight(4.0);
        let quarter = |side| Shape::Turn {
            degrees: 90,
            side: Some(side),
        };
        // From a straight walk, and from one already turning a full turn the other way.
        let back = Shape::Circle {
            laps: 1,
            side: Some(Side::Left),
        };
        let turning = bend(&skeleton, &clip, back, false).unwrap();
        for source in [&clip, &turning] {
            let bent = bend(&skeleton, source, quarter(Side::Right), true).unwrap();
            let t = track(&skeleton, &bent).unwrap();
            let turn = (t[t.len() - 1][2] - t[0][2]) as f64;
            assert!((turn + PI / 2.0).abs() < 0.05, "turn {turn}");
        }
    }

    #[test]
    fn a_circle_closes_when_the_speed_varies() {
        let (skeleton, clip) = straight(6.0);
        // Slow for the first half, three times as fast after.
        let mut root = Vec::new();
        let mut z = 0.0;
        for f in 0..clip.frames() {
            z += if f < 90 { 0.5 } else { 1.5 } / 30.0;
            root.push(DVec3::new(0.0, clip.root_translation()[0].y, z));
        }
        let n = clip.joint_count();
        let uneven = Clip::new(30.0, n, root, clip.rotations().to_vec()).unwrap();
        let circle = Shape::Circle {
            laps: 1,
            side: None,
        };
        let r = bend(&skeleton, &uneven, circle, true)
            .unwrap()
            .root_translation()
            .to_vec();
        let far = r.iter().map(|p| (*p - r[0]).length()).fold(0.0, f64::max);
        assert!(
            (r[r.len() - 1] - r[0]).length() < 0.05 * far,
            "{:?}",
            r.last()
        );
    }

    #[test]
    fn a_source_turn_is_replaced_and_a_figure_eight_comes_back_to_its_heading() {
        let (skeleton, clip) = straight(8.0);
        // The same walk already turning right through a full turn.
        let turning = bend(
            &skeleton,
            &clip,
            Shape::Circle {
                laps: 1,
                side: Some(Side::Right),
            },
            false,
        )
        .unwrap();
        let eight = bend(&skeleton, &turning, Shape::FigureEight { side: None }, true).unwrap();
        let t = track(&skeleton, &eight).unwrap();
        let net = (t[t.len() - 1][2] - t[0][2]) as f64;
        assert!(net.abs() < 0.05, "net turn {net}");
        let most = t
            .iter()
            .map(|r| (r[2] - t[0][2]) as f64)
            .fold(0.0, f64::max);
        assert!((most - TAU).abs() < 0.1, "first loop turns {most}");
    }
}
