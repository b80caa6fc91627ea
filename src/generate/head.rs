//! Head drops from the source: when the human source bows or bends down, the animal lowers its
//! head, the way it would to sniff or graze.
//!
//! The network carries little of it across (a bowing human came out as a dog whose head sank
//! 4 % of its height, where the check asks for 25 %). Each library window stores its head's
//! height per frame; the drop below the source's upright level is put on the animal by pitching
//! its neck (the head's parent joint) about the body's left–right axis, the angle found by a scan
//! and bisection ([`reach`]).

use glam::{DQuat, DVec3};

use crate::error::Result;
use crate::motion::fk::{self, Transform};
use crate::motion::repose::body_right;
use crate::motion::{Clip, Skeleton};

/// Drop (÷ the source's standing height) below its upright level that is ignored: a walk's
/// bob (2–3 %). The Bandai bows drop a person's head 6–11 %, so this must stay under that
/// (`reports/experiments.md` row 24).
pub const THRESHOLD: f64 = 0.04;

/// Head drop per unit of source drop beyond [`THRESHOLD`], as a fraction of the animal's
/// head height at rest. 5: the shipped decoder carries its head at 1.01–1.06 of its standing
/// height, and a 6–11 % bow must still take it under three quarters of it
/// (`reports/experiments.md` rows 24 and 29).
pub const GAIN: f64 = 5.0;

/// Largest drop, as a fraction of that head height (a grazing head near the ground).
pub const MAX_DROP: f64 = 0.5;

/// The deepest drop, as a fraction of the animal's head height at rest, when the prompt itself
/// asks for the head to go down ("bows its head", "sniffs the ground"): a person's bow drops
/// their head 6–11 % of their height, and a shallow one at [`GAIN`] left a horse's or a deer's
/// head at 0.8–0.96 of its height, where a person reading the prompt expects it well down.
pub const BOW: f64 = 0.45;

/// The deepest drop, as [`BOW`], when the prompt puts the head on the ground ("sniffs the
/// ground", "grazes"): at [`BOW`] a deer's head stopped at its back's height, far above
/// the ground it was asked to sniff. A neck that cannot pitch that far goes as far as it can.
pub const GROUND: f64 = 0.8;

/// The animal's head drops (metres, per frame) for source head heights `source` (÷ the
/// source's standing height): below the upright level (the source's 90th percentile), beyond
/// [`THRESHOLD`], times [`GAIN`], at most [`MAX_DROP`], of `head_height` (the animal's head
/// height at rest, metres). When the prompt asks for the head to go down, `depth` is the
/// deepest drop it asks for ([`BOW`] or [`GROUND`], a fraction of `head_height`; see
/// [`depth`]), and where the source does drop its head, the drops are scaled up so the deepest
/// reaches it, keeping their timing.
pub fn drops(source: &[f32], head_height: f64, depth: Option<f64>) -> Vec<f64> {
    if source.is_empty() {
        return Vec::new();
    }
    let mut sorted: Vec<f64> = source.iter().map(|&h| h as f64).collect();
    sorted.sort_by(f64::total_cmp);
    let upright = sorted[(sorted.len() - 1) * 9 / 10];
    let mut out: Vec<f64> = source
        .iter()
        .map(|&h| {
            let drop = upright - h as f64 - THRESHOLD;
            (GAIN * drop.max(0.0)).min(MAX_DROP) * head_height
        })
        .collect();
    let deepest = out.iter().copied().fold(0.0, f64::max);
    if let Some(depth) = depth {
        if deepest > 0.0 && deepest < depth * head_height {
            let k = depth * head_height / deepest;
            out.iter_mut().for_each(|d| *d *= k);
        }
    }
    out
}

/// The deepest head drop a prompt with these cues asks for: none unless it lowers the head;
/// [`GROUND`] when it names the ground or what is on it, else [`BOW`].
pub fn depth(cues: &crate::text::cues::Cues) -> Option<f64> {
    use crate::text::cues::Action;
    cues.has(Action::HeadDown)
        .then_some(if cues.ground { GROUND } else { BOW })
}

/// `clip` with the head lowered by `drops` (metres per frame; frames past its end keep its
/// last value): the head's parent joint pitches about the body's left–right axis (taken from
/// the `across` joints), the way that lowers the head at rest.
pub fn lower(skeleton: &Skeleton, clip: &Clip, drops: &[f64]) -> Result<Clip> {
    let Some(roles) = skeleton.roles() else {
        return Ok(clip.clone());
    };
    let (Some(across), Some(neck)) = (roles.across, skeleton.joints()[roles.primal[3].0].parent)
    else {
        return Ok(clip.clone());
    };
    if drops.iter().all(|&d| d <= 1e-4) {
        return Ok(clip.clone());
    }
    let head = roles.primal[3];
    // The head's height when the neck pitches by `angle` about world `axis` in pose `w`.
    let pitched = |w: &[Transform], axis: DVec3, angle: f64| {
        let rot = DQuat::from_axis_angle(axis, angle) * w[neck.0].rotation;
        w[neck.0].translation.y + (rot * skeleton.joints()[head.0].offset).y
    };
    // The pitch direction that lowers the head at rest.
    let rest = fk::rest_world(skeleton);
    let right = body_right(&rest, across);
    let way = if pitched(&rest, right, 0.3) < pitched(&rest, -right, 0.3) {
        1.0
    } else {
        -1.0
    };
    let joints = clip.joint_count();
    let mut rotations = clip.rotations().to_vec();
    let mut w = Vec::new();
    for f in 0..clip.frames() {
        let want = drops[f.min(drops.len() - 1)];
        if want <= 1e-4 {
            continue;
        }
        fk::pose_world(skeleton, clip, f, &mut w);
        let axis = body_right(&w, across) * way;
        let angle = reach(|a| -pitched(&w, axis, a), want);
        rotations[f * joints + neck.0] = fk::turned_local(skeleton, &w, neck, axis, angle);
    }
    Clip::new(
        clip.fps(),
        joints,
        clip.root_translation().to_vec(),
        rotations,
    )
}

/// Height of `skeleton`'s head joint above its paws at rest, metres.
pub fn rest_height(skeleton: &Skeleton) -> f64 {
    skeleton.roles().map_or(1e-3, |r| {
        crate::data::canonical::rest_height(skeleton, r.primal[3])
    })
}

/// Widest pitch tried, radians.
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
    use crate::species;

    fn head_y(skeleton: &Skeleton, clip: &Clip, f: usize) -> f64 {
        let mut w = Vec::new();
        fk::pose_world(skeleton, clip, f, &mut w);
        w[skeleton.roles().unwrap().primal[3].0].translation.y
    }

    #[test]
    fn sniffing_and_grazing_go_to_the_ground_and_a_bow_does_not() {
        use crate::text::cues::cues;
        let at = |p: &str| depth(&cues(p));
        assert_eq!(at("a deer bends down to sniff the ground"), Some(GROUND));
        assert_eq!(at("a goat lowers its head to graze"), Some(GROUND));
        assert_eq!(at("the horse bows its head"), Some(BOW));
        assert_eq!(
            at("a dog sits on the ground"),
            None,
            "no lowered head asked for"
        );
    }

    #[test]
    fn a_bow_lowers_the_head_by_its_share_and_nothing_else() {
        // Upright at 1.7 standing heights, bowing to 1.3 for the middle frames.
        let src: Vec<f32> = (0..40)
            .map(|f| if (15..25).contains(&f) { 1.3 } else { 1.7 })
            .collect();
        let d = drops(&src, 0.5, None);
        assert_eq!(d[0], 0.0);
        let want = (GAIN * (0.4 - THRESHOLD)).min(MAX_DROP) * 0.5;
        assert!((d[20] - want).abs() < 1e-6, "{} (want {want})", d[20]);
        // A shallow bow (0.06 of the person's height) under a prompt that asks for one goes
        // down to BOW of the head height, its timing kept; without a bow in the source, none.
        let shallow: Vec<f32> = (0..40)
            .map(|f| if (15..25).contains(&f) { 1.64 } else { 1.7 })
            .collect();
        let (plain, asked) = (drops(&shallow, 0.5, None), drops(&shallow, 0.5, Some(BOW)));
        assert!(plain[20] > 0.0 && plain[20] < BOW * 0.5);
        assert!((asked[20] - BOW * 0.5).abs() < 1e-9 && asked[0] == 0.0);
        assert!(drops(&[1.7; 40], 0.5, Some(BOW)).iter().all(|&d| d == 0.0));
        assert_eq!(drops(&src, 0.5, Some(BOW)), d, "a deep bow needs no help");
        // Sniffing the ground goes deeper than a bow.
        let sniff = drops(&shallow, 0.5, Some(GROUND));
        assert!((sniff[20] - GROUND * 0.5).abs() < 1e-9 && sniff[0] == 0.0);
        for name in ["dog", "horse", "goat"] {
            let skeleton = species::find(name).unwrap().skeleton().unwrap();
            let root = skeleton.joints()[0].offset;
            let clip = Clip::rest(&skeleton, 20.0, 2, root).unwrap();
            let out = lower(&skeleton, &clip, &[0.0, 0.1]).unwrap();
            let drop = head_y(&skeleton, &clip, 1) - head_y(&skeleton, &out, 1);
            assert!((drop - 0.1).abs() < 1e-3, "{name}: dropped {drop}");
            assert_eq!(head_y(&skeleton, &out, 0), head_y(&skeleton, &clip, 0));
            // Only the neck turned.
            let n = skeleton.len();
            let changed = (0..n)
                .filter(|&j| out.rotations()[n + j] != clip.rotations()[n + j])
                .count();
            assert_eq!(changed, 1, "{name}");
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
}
