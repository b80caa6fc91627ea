//! Limb lifts from the source: when the human source raises one hand (a wave, a raised hand, a
//! call) or one foot (a kick), the animal lifts the matching paw, and only that one.
//!
//! The network does not carry this across: a waving human's hand rose 0.9 m while the dog's paw
//! moved 4 mm, and the training loss on end-effector velocities cannot ask for a paw that is held
//! up (its velocity is zero). So each library window stores its four limb ends' heights per frame,
//! and the decoded clip's matching paw is put as high as asked by two-bone leg IK
//! ([`crate::motion::leg`]): a front paw up and a little forward (a wave, a reach), a hind paw up
//! and back (a kick), the knee bending the way it already bends.
//! A limb is lifted only while its partner on the other side stays down: an animal cannot hold
//! both front paws up without rearing, which the leg alone cannot show.

use glam::DVec3;

use crate::data::tracks::LIMB_SLOTS;
use crate::error::Result;
use crate::motion::fk;
use crate::motion::leg::Leg;
use crate::motion::{Clip, Skeleton};

/// Rise (÷ the source's standing height) above the limb's own low level at which the animal's
/// paw starts to lift.
pub const THRESHOLD: f64 = 0.15;

/// Paw lift per unit of source rise beyond [`THRESHOLD`], as a fraction of the animal's leg
/// height (shoulder height for front paws, standing height for hind ones).
pub const GAIN: f64 = 0.6;

/// Highest lift, as a fraction of that leg height (a standing animal's paw-lift range).
pub const MAX_LIFT: f64 = 0.4;

/// How far a raised front paw also moves forward, per metre it rises.
const FRONT_FORWARD: f64 = 0.3;

/// How far a kicking hind paw also moves back, per metre it rises.
const HIND_BACK: f64 = 0.5;

/// Lift (÷ the lifted leg's length) by which the partner paw is fully on the floor.
const PLANT_BY: f64 = 0.1;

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

/// `clip` with each paw lifted by `lifts` (metres per frame, [`LIMB_SLOTS`] order; frames past
/// the end of `lifts` keep its last row): the paw's contact point goes that far up, and forward
/// (front paws, [`FRONT_FORWARD`]) or back (hind paws, [`HIND_BACK`]) along the body, by
/// two-bone IK of its leg; a height the leg cannot reach is met as nearly as it allows. The
/// lifted paw's partner on the other side is brought down onto the floor under the paws that
/// stay down, so the animal stands on it.
pub fn raise(skeleton: &Skeleton, clip: &Clip, lifts: &[[f64; 4]]) -> Result<Clip> {
    let Some(roles) = skeleton.roles() else {
        return Ok(clip.clone());
    };
    let Some(across) = roles.across else {
        return Ok(clip.clone());
    };
    let legs: Vec<Option<Leg>> = LIMB_SLOTS
        .iter()
        .map(|&s| Leg::of(skeleton, roles.primal[s]))
        .collect();
    if lifts.is_empty() {
        return Ok(clip.clone());
    }
    // Each paw's contact height over the lowest one's at rest.
    let rest = fk::rest_world(skeleton);
    let rest_y: Vec<Option<f64>> = legs
        .iter()
        .map(|l| l.as_ref().map(|l| l.contact(&rest).y))
        .collect();
    let rest_floor = rest_y
        .iter()
        .flatten()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let clear: Vec<f64> = rest_y
        .iter()
        .map(|y| y.map_or(0.0, |y| y - rest_floor))
        .collect();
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
        let forward = DVec3::Y.cross(right).normalize_or_zero();
        // The floor the decoded frame stands on: its lowest paw, less that paw's clearance. The
        // paw about to lift counts too (as decoded, before the lift): a decoder that leaves the
        // other paws hovering over it would otherwise set its partner down in mid-air.
        let floor = legs
            .iter()
            .enumerate()
            .filter_map(|(k, l)| l.as_ref().map(|l| l.contact(&w).y - clear[k]))
            .fold(f64::INFINITY, f64::min);
        for (k, leg) in legs.iter().enumerate() {
            let Some(leg) = leg.as_ref().filter(|_| want[k] > 1e-4) else {
                continue;
            };
            let along = if k < 2 {
                -HIND_BACK * forward
            } else {
                FRONT_FORWARD * forward
            };
            let target = leg.contact(&w) + (DVec3::Y + along) * want[k];
            let q = leg.reach(skeleton, &w, target, right);
            leg.set(&mut rotations[f * joints..(f + 1) * joints], q);
            // Its partner stands on the floor meanwhile (a decoded partner often hovers,
            // copying the source's lifted limb), fully once the lift is a tenth of the leg.
            let partner = k ^ 1;
            if let (Some(other), true) = (legs[partner].as_ref(), floor.is_finite()) {
                let at = other.contact(&w);
                let down = floor + clear[partner];
                let weight = (want[k] / (PLANT_BY * leg.length())).min(1.0);
                if at.y > down + 1e-3 {
                    let target = DVec3::new(at.x, at.y + (down - at.y) * weight, at.z);
                    let q = other.reach(skeleton, &w, target, right);
                    other.set(&mut rotations[f * joints..(f + 1) * joints], q);
                }
            }
        }
    }
    Ok(clip.with_rotations(rotations))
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
    fn the_lifted_paws_partner_comes_down_onto_the_floor() {
        let skeleton = species::find("horse").unwrap().skeleton().unwrap();
        let root = skeleton.joints()[0].offset;
        let rest = Clip::rest(&skeleton, 20.0, 2, root).unwrap();
        let before = tips(&skeleton, &rest, 1);
        // The right hind paw hovers 0.2 m up, as a decoded kick's other leg did.
        let hovering = raise(&skeleton, &rest, &[[0.0, 0.2, 0.0, 0.0]; 2]).unwrap();
        assert!(tips(&skeleton, &hovering, 1)[1] - before[1] > 0.19);
        // Kicking with the left hind leg brings it down.
        let kick = 0.5;
        let out = raise(&skeleton, &hovering, &[[kick, 0.0, 0.0, 0.0]; 2]).unwrap();
        let after = tips(&skeleton, &out, 1);
        assert!(after[0] - before[0] > 0.9 * kick, "{before:?} → {after:?}");
        assert!(
            (after[1] - before[1]).abs() < 0.01,
            "{before:?} → {after:?}"
        );
        for k in 2..4 {
            assert!((after[k] - before[k]).abs() < 1e-9, "front paw {k} moved");
        }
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
