//! Limb lifts from the source: when the human source raises one hand (a wave, a raised hand, a
//! call) or one foot (a kick), the animal lifts the matching paw, and only that one.
//!
//! The network does not carry this across: a waving human's hand rose 0.9 m while the dog's paw
//! moved 4 mm, and the training loss on end-effector velocities cannot ask for a paw that is held
//! up (its velocity is zero). So each library window stores its four limb ends' heights per frame,
//! and the decoded clip's matching leg is swung at its upper joint (and the next joint folded back
//! the other way, so the paw tucks like a real paw lift) until the paw is as high as asked.
//! A limb is lifted only while its partner on the other side stays down: an animal cannot hold
//! both front paws up without rearing, which the leg alone cannot show.

use glam::{DQuat, DVec3};

use crate::data::tracks::LIMB_SLOTS;
use crate::error::Result;
use crate::motion::fk::{self, Transform};
use crate::motion::skeleton::JointId;
use crate::motion::{Clip, Skeleton};

/// Rise (÷ the source's standing height) above the limb's own low level at which the animal's
/// paw starts to lift.
pub const THRESHOLD: f64 = 0.15;

/// Paw lift per unit of source rise beyond [`THRESHOLD`], as a fraction of the animal's leg
/// height (shoulder height for front paws, standing height for hind ones).
pub const GAIN: f64 = 0.6;

/// Highest lift, as a fraction of that leg height (a standing animal's paw-lift range).
pub const MAX_LIFT: f64 = 0.4;

/// How far the next joint may fold, per radian the upper joint swings (either way).
const FOLDS: [f64; 4] = [-1.5, -0.9, 0.9, 1.5];

/// The swing angle a leg's way of lifting is chosen at (radians).
const PROBE: f64 = 0.6;

/// The animal's paw lifts (metres, per frame, in [`LIMB_SLOTS`] order) for source limb heights
/// `source` (÷ the source's standing height, per frame): each limb's rise above its low level
/// (its own 10th percentile over the span, or its partner's median when lower), beyond [`THRESHOLD`], times [`GAIN`], at most [`MAX_LIFT`], of
/// `legs` (the animal's hind and front leg heights); zero while the partner limb also rises.
pub fn lifts(source: &[[f32; 4]], legs: [f64; 2]) -> Vec<[f64; 4]> {
    if source.is_empty() {
        return Vec::new();
    }
    let quantile = |k: usize, q: usize| {
        let mut v: Vec<f64> = source.iter().map(|r| r[k] as f64).collect();
        v.sort_by(f64::total_cmp);
        v[(v.len() - 1) * q / 100]
    };
    // A limb's low level: its own 10th percentile, or its partner's median when lower (a hand
    // held up for the whole span is still up).
    let low: [f64; 4] = std::array::from_fn(|k| quantile(k, 10).min(quantile(k ^ 1, 50)));
    source
        .iter()
        .map(|r| {
            let rise: [f64; 4] = std::array::from_fn(|k| r[k] as f64 - low[k] - THRESHOLD);
            std::array::from_fn(|k| {
                let partner = k ^ 1;
                if rise[k] <= 0.0 || rise[partner] > 0.0 {
                    return 0.0;
                }
                (GAIN * rise[k]).min(MAX_LIFT) * legs[k / 2]
            })
        })
        .collect()
}

/// One leg: the upper joint that swings, the next joint that folds, the paw and its end point,
/// and its way of lifting.
struct Leg {
    upper: JointId,
    lower: JointId,
    paw: JointId,
    tip: DVec3,
    /// +1 swings the upper joint forward about the body's right axis, −1 backward.
    swing: f64,
    /// Radians the next joint turns per radian of swing.
    fold: f64,
}

/// The leg of limb slot `slot`, its way of lifting chosen on the rest pose: the swing direction
/// and fold that raise the paw tip most at [`PROBE`] radians, so each rig lifts its paw the way
/// its joints bend (front legs swing forward, hind legs backward).
fn leg(skeleton: &Skeleton, slot: usize) -> Option<Leg> {
    let paw = skeleton.roles()?.primal[slot];
    let lower = skeleton.joints()[paw.0].parent?;
    let upper = skeleton.joints()[lower.0].parent?;
    let mut leg = Leg {
        upper,
        lower,
        paw,
        tip: skeleton.end_site_or_default(paw),
        swing: if slot >= 4 { 1.0 } else { -1.0 },
        fold: 0.0,
    };
    let rest = fk::rest_world(skeleton);
    let base = swung(skeleton, &rest, &leg, DVec3::NEG_X, 0.0).0;
    let mut best = f64::NEG_INFINITY;
    let mut choice = (leg.swing, 0.0);
    for swing in [leg.swing, -leg.swing] {
        for fold in FOLDS {
            leg.fold = fold;
            let rise = swung(skeleton, &rest, &leg, DVec3::NEG_X * swing, PROBE).0 - base;
            if rise > best + 1e-9 {
                best = rise;
                choice = (swing, fold);
            }
        }
    }
    (leg.swing, leg.fold) = choice;
    Some(leg)
}

/// Height of the paw tip when `leg` swings by `angle` about world `axis` in pose `w`, and the
/// two new local rotations.
fn swung(
    skeleton: &Skeleton,
    w: &[Transform],
    leg: &Leg,
    axis: DVec3,
    angle: f64,
) -> (f64, DQuat, DQuat) {
    let joints = skeleton.joints();
    let parent = joints[leg.upper.0]
        .parent
        .map_or(Transform::IDENTITY, |p| w[p.0]);
    let up = DQuat::from_axis_angle(axis, angle) * w[leg.upper.0].rotation;
    let low_local = w[leg.upper.0].rotation.inverse() * w[leg.lower.0].rotation;
    let low_world = DQuat::from_axis_angle(axis, leg.fold * angle) * up * low_local;
    let p_lower = w[leg.upper.0].translation + up * joints[leg.lower.0].offset;
    let p_paw = p_lower + low_world * joints[leg.paw.0].offset;
    let paw_world = low_world * (w[leg.lower.0].rotation.inverse() * w[leg.paw.0].rotation);
    let tip = p_paw + paw_world * leg.tip;
    let q_up = (parent.rotation.inverse() * up).normalize();
    let q_low = (up.inverse() * low_world).normalize();
    (tip.y, q_up, q_low)
}

/// `clip` with each paw lifted by `lifts` (metres per frame, [`LIMB_SLOTS`] order; frames past
/// the end of `lifts` keep its last row): the leg's upper joint swings about the body's
/// left–right axis and the next joint folds (the way [`leg`] chose on the rest pose), the angle
/// found by bisection for the asked height.
pub fn raise(skeleton: &Skeleton, clip: &Clip, lifts: &[[f64; 4]]) -> Result<Clip> {
    let legs: Vec<Option<Leg>> = LIMB_SLOTS.iter().map(|&s| leg(skeleton, s)).collect();
    let Some(across) = skeleton.roles().and_then(|r| r.across) else {
        return Ok(clip.clone());
    };
    if lifts.is_empty() {
        return Ok(clip.clone());
    }
    let joints = clip.joint_count();
    let mut rotations = clip.rotations().to_vec();
    let mut w = Vec::new();
    for f in 0..clip.frames() {
        let want = lifts[f.min(lifts.len() - 1)];
        if want.iter().all(|&l| l <= 1e-4) {
            continue;
        }
        fk::pose_world(skeleton, clip, f, &mut w);
        let right = crate::motion::repose::body_right(&w, across);
        for (k, leg) in legs.iter().enumerate() {
            let Some(leg) = leg.as_ref().filter(|_| want[k] > 1e-4) else {
                continue;
            };
            let axis = right * leg.swing;
            let angle = reach(|a| swung(skeleton, &w, leg, axis, a).0, want[k]);
            let (_, q_up, q_low) = swung(skeleton, &w, leg, axis, angle);
            rotations[f * joints + leg.upper.0] = q_up;
            rotations[f * joints + leg.lower.0] = q_low;
        }
    }
    Clip::new(
        clip.fps(),
        joints,
        clip.root_translation().to_vec(),
        rotations,
    )
}

/// Widest swing tried, radians.
const MAX_SWING: f64 = 1.6;

/// The smallest swing angle in `[0, MAX_SWING]` at which `height(angle)` rises `want` above
/// `height(0)`: scanned in steps of 0.05 rad, then bisected inside the first step that gets
/// there; the angle of the highest rise when none does (a folded leg's tip rises and falls
/// again as it swings on, so the widest swing is not the highest).
pub fn reach(height: impl Fn(f64) -> f64, want: f64) -> f64 {
    const STEPS: usize = 32;
    let base = height(0.0);
    let (mut best, mut best_angle) = (0.0, 0.0);
    let mut prev = 0.0;
    for k in 1..=STEPS {
        let a = MAX_SWING * k as f64 / STEPS as f64;
        let rise = height(a) - base;
        if rise >= want {
            let (mut lo, mut hi) = (prev, a);
            for _ in 0..20 {
                let mid = 0.5 * (lo + hi);
                if height(mid) - base < want {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return hi;
        }
        if rise > best {
            (best, best_angle) = (rise, a);
        }
        prev = a;
    }
    best_angle
}

#[cfg(test)]
mod tests {

    use super::*;
    use crate::data::canonical::contact_points;
    use crate::species;

    /// Tip heights of the four paws ([`LIMB_SLOTS`] order) at `frame`.
    fn tips(skeleton: &Skeleton, clip: &Clip, frame: usize) -> [f64; 4] {
        let roles = skeleton.roles().unwrap();
        let paws = LIMB_SLOTS.map(|s| roles.primal[s]);
        let mut w = Vec::new();
        fk::pose_world(skeleton, clip, frame, &mut w);
        let p = contact_points(skeleton, &w, &paws);
        [p[0].y, p[1].y, p[2].y, p[3].y]
    }

    #[test]
    fn only_the_asked_paw_rises_by_about_the_asked_height() {
        let skeleton = species::find("dog").unwrap().skeleton().unwrap();
        let root = skeleton.joints()[0].offset;
        let clip = Clip::rest(&skeleton, 20.0, 3, root).unwrap();
        let before = tips(&skeleton, &clip, 1);
        let lifts = vec![[0.0, 0.0, 0.0, 0.12]; 3];
        let out = raise(&skeleton, &clip, &lifts).unwrap();
        let after = tips(&skeleton, &out, 1);
        assert!(
            (after[3] - before[3] - 0.12).abs() < 0.01,
            "{before:?} → {after:?}"
        );
        for k in 0..3 {
            assert!((after[k] - before[k]).abs() < 1e-9, "paw {k} moved");
        }
        assert_eq!(out.root_translation()[1], root);
    }

    #[test]
    fn a_hind_paw_reaches_a_kick_height() {
        for name in ["dog", "horse", "cat"] {
            let skeleton = species::find(name).unwrap().skeleton().unwrap();
            let root = skeleton.joints()[0].offset;
            let clip = Clip::rest(&skeleton, 20.0, 2, root).unwrap();
            let want = MAX_LIFT * crate::data::canonical::standing_height(&skeleton);
            let before = tips(&skeleton, &clip, 1);
            let out = raise(&skeleton, &clip, &[[0.0, want, 0.0, 0.0]; 2]).unwrap();
            let after = tips(&skeleton, &out, 1);
            assert!(
                (after[1] - before[1] - want).abs() < 0.01 * want.max(0.1),
                "{name}: asked {want:.3}, {before:?} → {after:?}"
            );
        }
    }

    #[test]
    fn the_first_swing_that_reaches_wins_and_the_highest_when_none_does() {
        // A tip that rises to 1 at 0.8 rad and falls after.
        let arc = |a: f64| 1.0 - (a - 0.8).powi(2);
        let base = arc(0.0);
        assert!((arc(reach(arc, 0.2)) - base - 0.2).abs() < 1e-6);
        assert!(reach(arc, 0.2) < 0.8);
        assert!((reach(arc, 5.0) - 0.8).abs() < 0.06);
    }

    #[test]
    fn a_raised_hand_lifts_its_paw_unless_both_hands_are_up() {
        // Hands at 0.9, the right one up to 1.8 for the middle half.
        let src: Vec<[f32; 4]> = (0..40)
            .map(|f| [0.1, 0.1, 0.9, if (10..30).contains(&f) { 1.8 } else { 0.9 }])
            .collect();
        let l = lifts(&src, [0.5, 0.4]);
        assert_eq!(l[0], [0.0; 4]);
        assert!((l[20][3] - MAX_LIFT * 0.4).abs() < 1e-9, "{:?}", l[20]);
        assert_eq!(l[20][2], 0.0);
        let both: Vec<[f32; 4]> = src.iter().map(|r| [r[0], r[1], r[3], r[3]]).collect();
        assert!(lifts(&both, [0.5, 0.4]).iter().all(|r| *r == [0.0; 4]));
    }
}
