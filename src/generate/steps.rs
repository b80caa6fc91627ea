//! Planted paws and steps: the foot-skate cleanup that keeps the body's travel.
//!
//! A decoded walk often glides: its paws stay near the floor and move with the body instead of
//! stepping. Moving the root back by the paws' slide (omg's first cleanup) stops the skating
//! but also the walk: the body is held where the paws are. Here the root keeps its path and the
//! legs do the work instead. Each paw that comes down is planted on the floor where it touches,
//! and its leg is solved by two-bone IK ([`crate::motion::leg`]) to keep it there while the body
//! moves on. When the body has carried on half a stride past a planted paw (or the leg can no
//! longer reach it), the paw steps: it swings on an arc to half a stride ahead of where the
//! decoded motion will have it when the swing ends, unless its partner on the other side of the
//! body is mid-step. A paw the body has left further behind its hip or shoulder than a dog's
//! walk ever does ([`REACH`]) steps at once, partner or not. A paw the decoded motion lifts (a
//! kick, a raised paw, a jump) is its own, blended in from where it stood.

use glam::DVec3;

use crate::data::canonical;
use crate::motion::fk::{self, Transform};
use crate::motion::leg::Leg;
use crate::motion::{Clip, Skeleton};

/// Height above its standing level (the paw's rest clearance), ÷ standing height, below which a
/// decoded paw is on the floor.
pub const DOWN: f64 = 0.03;

/// Height (÷ standing height) above which a decoded paw has left the floor (the gap to
/// [`DOWN`] keeps a paw hovering at the threshold from flickering).
pub const UP: f64 = 0.12;

/// A decoded paw below this height (÷ standing height) that barely moves up or down
/// ([`HOVER_SPEED`]) stands too: the decoder often leaves a supporting paw floating a few
/// centimetres up, and it is put on the floor.
pub const HOVER: f64 = 0.09;

/// Vertical speed (standing heights per second) below which a low paw counts as standing, and
/// above which a planted paw that the decoded motion lifts past [`HOVER`] is let go before [`UP`].
pub const HOVER_SPEED: f64 = 0.3;

/// Stride, as a fraction of the leg's length: a planted paw steps once the body has carried its
/// decoded position half a stride away, and lands half a stride ahead.
pub const STRIDE: f64 = 0.6;

/// How far (horizontally, as a fraction of the leg's length) the body may carry a leg's upper
/// joint past its planted paw before the paw steps: the captured dog walks' hind paws stay
/// within 0.43 of the leg in 99 % of frames (front 0.59), while a paw left planted until half a
/// stride lagged had reached 0.7 to 0.9, the leg stretched out behind.
pub const REACH: f64 = 0.5;

/// How long a step's swing takes, seconds.
pub const SWING_SECONDS: f64 = 0.25;

/// Height of a step's arc, as a fraction of the leg's length.
pub const LIFT: f64 = 0.2;

/// How long a paw takes to go from where it stood to its decoded motion when that lifts it,
/// seconds.
pub const BLEND_SECONDS: f64 = 0.15;

/// Where one paw is, frame by frame.
#[derive(Clone, Copy, Debug)]
enum Paw {
    /// Following the decoded motion; `from` and the frame it was released at, while blending.
    Free { from: Option<(DVec3, usize)> },
    /// Held where it was put down.
    Planted(DVec3),
    /// Stepping from `from` to `to` over `frames` frames from `start`.
    Swing {
        from: DVec3,
        to: DVec3,
        start: usize,
        frames: usize,
    },
}

/// `clip` (on `skeleton`, after grounding) with its paws planted and stepping; the root's path
/// and every other joint are kept. A skeleton without two-bone legs at its contacts is returned
/// as it is.
pub fn plant(skeleton: &Skeleton, clip: &Clip) -> Clip {
    let legs = legs_of(skeleton);
    let n = clip.frames();
    if legs.is_empty() || n < 2 {
        return clip.clone();
    }
    let poses: Vec<Vec<Transform>> = (0..n)
        .map(|f| {
            let mut w = Vec::new();
            fk::pose_world(skeleton, clip, f, &mut w);
            w
        })
        .collect();
    let targets = targets(skeleton, clip, &legs, &poses);
    let joints = clip.joint_count();
    let mut rotations = clip.rotations().to_vec();
    for (f, row) in targets.iter().enumerate() {
        for (leg, target) in legs.iter().zip(row) {
            let Some(target) = target else { continue };
            let bend = poses[f][leg.upper.0].rotation * DVec3::X;
            let q = leg.reach(skeleton, &poses[f], *target, bend);
            leg.set(&mut rotations[f * joints..(f + 1) * joints], q);
        }
    }
    clip.with_rotations(rotations)
}

/// The two-bone legs at `skeleton`'s contacts, in [`canonical::contacts_of`]'s order.
fn legs_of(skeleton: &Skeleton) -> Vec<Leg> {
    canonical::contacts_of(skeleton)
        .into_iter()
        .filter_map(|c| Leg::of(skeleton, c))
        .collect()
}

/// Per frame and leg, where its contact point goes (`None`: where the decoded pose puts it).
fn targets(
    skeleton: &Skeleton,
    clip: &Clip,
    legs: &[Leg],
    poses: &[Vec<Transform>],
) -> Vec<Vec<Option<DVec3>>> {
    let n = clip.frames();
    let h = canonical::standing_height(skeleton);
    let frames_of = |s: f64| ((s * clip.fps()).round() as usize).max(1);
    let (swing, blend) = (frames_of(SWING_SECONDS).max(2), frames_of(BLEND_SECONDS));
    let tips: Vec<Vec<DVec3>> = poses
        .iter()
        .map(|w| legs.iter().map(|l| l.contact(w)).collect())
        .collect();
    let partner = partners(legs, &poses[0]);
    // Each paw's height when it stands: its contact point's height at rest over the lowest one's.
    let rest = fk::rest_world(skeleton);
    let rest_y: Vec<f64> = legs.iter().map(|l| l.contact(&rest).y).collect();
    let lowest = rest_y.iter().copied().fold(f64::INFINITY, f64::min);
    let floor: Vec<f64> = rest_y.iter().map(|y| y - lowest).collect();
    let mut paws = vec![Paw::Free { from: None }; legs.len()];
    let mut out = vec![vec![None; legs.len()]; n];
    for f in 0..n {
        for k in 0..legs.len() {
            let decoded = tips[f][k];
            let leg = &legs[k];
            let stride = STRIDE * leg.length();
            let rise = if f > 0 {
                (decoded.y - tips[f - 1][k].y) * clip.fps()
            } else {
                0.0
            };
            let above = decoded.y - floor[k];
            let lifted = above > UP * h || (above > HOVER * h && rise > HOVER_SPEED * h);
            let standing = above < DOWN * h || (above < HOVER * h && rise.abs() < HOVER_SPEED * h);
            let (next, target) = match paws[k] {
                Paw::Free { from } => {
                    if standing {
                        // Put down on the floor where it is.
                        let at = DVec3::new(decoded.x, floor[k], decoded.z);
                        (Paw::Planted(at), Some(at))
                    } else {
                        let blended = from.and_then(|(p, at)| {
                            let u = (f - at) as f64 / blend as f64;
                            (u < 1.0).then(|| p.lerp(decoded, u))
                        });
                        (
                            Paw::Free {
                                from: blended.and(from),
                            },
                            blended,
                        )
                    }
                }
                Paw::Planted(at) if lifted => (
                    Paw::Free {
                        from: Some((at, f)),
                    },
                    Some(at),
                ),
                Paw::Planted(at) => {
                    let lag = flat(decoded - at).length();
                    let hip = poses[f][leg.upper.0].translation;
                    let out_of_reach = (at - hip).length() > 0.98 * leg.length() + leg.tip.length();
                    // Left behind: the body has carried the hip or shoulder past the paw
                    // while the decoded paw moved on from it (a lying dog's forelegs stretched
                    // out ahead, held still, stay where they are).
                    let past = flat(hip - at);
                    let behind = lag > 0.05 * stride
                        && past.dot(flat(decoded - at)) > 0.0
                        && past.length() > REACH * leg.length();
                    // Its partner across the body must not be mid-step.
                    let partner_down =
                        partner[k].is_none_or(|p| !matches!(paws[p], Paw::Swing { .. }));
                    // A paw left behind steps even while its partner is mid-step: two paws
                    // that came down together would otherwise lag together, the second one
                    // waiting a whole swing with its leg stretched out.
                    if ((lag > 0.5 * stride || out_of_reach) && partner_down || behind) && f + 1 < n
                    {
                        let end = (f + swing).min(n - 1);
                        let ahead = tips[end][k];
                        let travel = flat(ahead - decoded).normalize_or_zero() * 0.5 * stride;
                        let to = DVec3::new(ahead.x, floor[k], ahead.z) + travel;
                        let step = Paw::Swing {
                            from: at,
                            to,
                            start: f,
                            frames: end - f,
                        };
                        (step, Some(at))
                    } else {
                        (Paw::Planted(at), Some(at))
                    }
                }
                Paw::Swing {
                    from,
                    to,
                    start,
                    frames,
                } => {
                    let u = (f - start) as f64 / frames as f64;
                    let arc = from.lerp(to, smooth(u))
                        + DVec3::Y * LIFT * leg.length() * (std::f64::consts::PI * u).sin();
                    if u >= 1.0 {
                        (Paw::Planted(to), Some(to))
                    } else if lifted && decoded.y > arc.y {
                        // The decoded motion lifts the paw higher than the step would.
                        (
                            Paw::Free {
                                from: Some((arc, f)),
                            },
                            Some(arc),
                        )
                    } else {
                        (paws[k], Some(arc))
                    }
                }
            };
            paws[k] = next;
            out[f][k] = target;
        }
    }
    out
}

/// The horizontal part of `v`.
fn flat(v: DVec3) -> DVec3 {
    DVec3::new(v.x, 0.0, v.z)
}

/// Smoothstep on `[0, 1]`.
fn smooth(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Each leg's partner across the body: the other leg whose upper joint is nearest in pose `w`
/// (the two front legs' shoulders are closer together than a shoulder and a hip).
fn partners(legs: &[Leg], w: &[Transform]) -> Vec<Option<usize>> {
    (0..legs.len())
        .map(|k| {
            let at = w[legs[k].upper.0].translation;
            (0..legs.len()).filter(|&j| j != k).min_by(|&a, &b| {
                let da = (w[legs[a].upper.0].translation - at).length();
                let db = (w[legs[b].upper.0].translation - at).length();
                da.total_cmp(&db)
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use glam::DQuat;

    use super::*;
    use crate::species;

    /// A dog whose rest pose glides forward at `speed` m/s for `seconds` at 30 fps.
    fn gliding(speed: f64, seconds: f64) -> (Skeleton, Clip) {
        let skeleton = species::find("dog").unwrap().skeleton().unwrap();
        let frames = (seconds * 30.0) as usize;
        let root = skeleton.joints()[0].offset;
        let path: Vec<DVec3> = (0..frames)
            .map(|f| root + DVec3::Z * speed * f as f64 / 30.0)
            .collect();
        let rotations = vec![DQuat::IDENTITY; frames * skeleton.len()];
        let clip = Clip::new(30.0, skeleton.len(), path, rotations).unwrap();
        (skeleton, clip)
    }

    /// Per frame, the contact points of the legs.
    fn contacts(skeleton: &Skeleton, clip: &Clip) -> Vec<Vec<DVec3>> {
        let legs = legs_of(skeleton);
        let mut w = Vec::new();
        (0..clip.frames())
            .map(|f| {
                fk::pose_world(skeleton, clip, f, &mut w);
                legs.iter().map(|l| l.contact(&w)).collect()
            })
            .collect()
    }

    #[test]
    fn a_gliding_walk_keeps_its_travel_and_its_paws_step_instead_of_sliding() {
        let (skeleton, clip) = gliding(0.8, 4.0);
        let out = plant(&skeleton, &clip);
        assert_eq!(out.root_translation(), clip.root_translation());
        let h = canonical::standing_height(&skeleton);
        let paws = contacts(&skeleton, &out);
        let (mut slide, mut down, mut lifts) = (0.0, 0, vec![0usize; 4]);
        for f in 1..paws.len() {
            for k in 0..4 {
                let (a, b) = (paws[f - 1][k], paws[f][k]);
                if a.y.max(b.y) < DOWN * h {
                    slide += flat(b - a).length();
                    down += 1;
                }
                if b.y > HOVER * h && a.y <= HOVER * h {
                    lifts[k] += 1;
                }
            }
        }
        // 3.2 m of travel: every paw steps several times, and a paw on the floor stays put.
        assert!(lifts.iter().all(|&l| l >= 4), "steps per paw {lifts:?}");
        assert!(
            slide / down as f64 * 30.0 < 0.02,
            "paws slide {} m/s",
            slide / down as f64 * 30.0
        );
        // Each paw follows the body: it ends within a stride of where the glide put it.
        let end = contacts(&skeleton, &clip).pop().unwrap();
        for (p, q) in paws.last().unwrap().iter().zip(&end) {
            assert!(flat(*p - *q).length() < STRIDE * 0.6, "{p} vs {q}");
        }
    }

    #[test]
    fn a_planted_paw_steps_before_the_body_leaves_it_further_behind_than_a_dogs_reach() {
        // The body glides on at 0.2 m/s while each decoded paw sweeps back under it at 0.1 m/s
        // (its upper joint turning), never lifted: the planted paw's lag behind the decoded one
        // grows at only half the pace the hip leaves it, so half a stride of lag comes late.
        let (skeleton, mut clip) = gliding(0.2, 1.0);
        let legs = legs_of(&skeleton);
        let rest = fk::rest_world(&skeleton);
        let joints = skeleton.len();
        let mut rotations = clip.rotations().to_vec();
        for f in 0..clip.frames() {
            for leg in &legs {
                let d = (leg.contact(&rest) - rest[leg.upper.0].translation).length();
                let back = 0.1 * f as f64 / 30.0;
                rotations[f * joints + leg.upper.0] = DQuat::from_rotation_x((back / d).asin());
            }
        }
        clip = clip.with_rotations(rotations);
        let out = plant(&skeleton, &clip);
        let h = canonical::standing_height(&skeleton);
        let mut w = Vec::new();
        let mut worst = 0f64;
        for f in 0..out.frames() {
            fk::pose_world(&skeleton, &out, f, &mut w);
            for leg in &legs {
                let (paw, hip) = (leg.contact(&w), w[leg.upper.0].translation);
                if paw.y < DOWN * h && paw.z < hip.z {
                    worst = worst.max(flat(hip - paw).length() / leg.length());
                }
            }
        }
        // One frame's travel of slack past the limit.
        let slack = 0.2 / 30.0 / legs[0].length();
        assert!(
            worst <= REACH + slack,
            "a planted paw {worst:.3} legs behind"
        );
    }

    #[test]
    fn forelegs_stretched_out_ahead_of_a_still_body_stay_put() {
        // A lying dog's forelegs: both front paws held well ahead of the shoulders
        // and on the floor (the body lowered to them), the decoded legs trembling by a few
        // tenths of a degree, the body still.
        let (skeleton, clip) = gliding(0.0, 2.0);
        let legs = legs_of(&skeleton);
        let rest = fk::rest_world(&skeleton);
        let mut order: Vec<usize> = (0..legs.len()).collect();
        order.sort_by(|&a, &b| {
            let z = |k: usize| rest[legs[k].upper.0].translation.z;
            z(b).total_cmp(&z(a))
        });
        let front = &order[..2];
        let d = (legs[front[0]].contact(&rest) - rest[legs[front[0]].upper.0].translation).length();
        let lean = (0.9 * legs[front[0]].length() / d).min(1.0).asin();
        let joints = skeleton.len();
        let mut rotations = clip.rotations().to_vec();
        for f in 0..clip.frames() {
            for &k in front {
                let tremble = 0.005 * (f as f64 * 1.3).sin();
                rotations[f * joints + legs[k].upper.0] = DQuat::from_rotation_x(-lean + tremble);
            }
        }
        let lowered: Vec<DVec3> = (clip.root_translation().iter())
            .map(|p| *p - DVec3::Y * d * (1.0 - lean.cos()))
            .collect();
        let clip = Clip::new(30.0, joints, lowered, rotations).unwrap();
        let out = plant(&skeleton, &clip);
        let paws = contacts(&skeleton, &out);
        let h = canonical::standing_height(&skeleton);
        for &k in front {
            // The set-up: on the floor, further ahead of the shoulder than the reach.
            let ahead = paws[0][k].z - rest[legs[k].upper.0].translation.z;
            assert!(ahead > REACH * legs[k].length() && paws[0][k].y < DOWN * h);
            let moved = paws
                .iter()
                .map(|p| flat(p[k] - paws[0][k]).length())
                .fold(0.0, f64::max);
            assert!(moved < 0.01, "front paw {k} moved {moved:.3} m");
        }
    }

    #[test]
    fn a_standing_animal_keeps_its_paws_and_a_lifted_paw_is_its_own() {
        let (skeleton, still) = gliding(0.0, 2.0);
        let out = plant(&skeleton, &still);
        let (a, b) = (contacts(&skeleton, &still), contacts(&skeleton, &out));
        for (p, q) in a.iter().flatten().zip(b.iter().flatten()) {
            assert!((*p - *q).length() < 1e-6, "{p} vs {q}");
        }
        // The right hind paw kicks from frame 20 to 44: once blended in, it is the decoded one.
        let lifts: Vec<[f64; 4]> = (0..60)
            .map(|f| {
                [
                    0.0,
                    if (20..44).contains(&f) { 0.15 } else { 0.0 },
                    0.0,
                    0.0,
                ]
            })
            .collect();
        let kick = crate::generate::limbs::raise(&skeleton, &still, &lifts).unwrap();
        let out = plant(&skeleton, &kick);
        let paw = skeleton.roles().unwrap().primal[2];
        let k = canonical::contacts_of(&skeleton)
            .iter()
            .position(|&c| c == paw)
            .unwrap();
        let (a, b) = (contacts(&skeleton, &kick), contacts(&skeleton, &out));
        for f in 28..44 {
            assert!(
                (a[f][k] - b[f][k]).length() < 1e-6,
                "frame {f}: {} vs {}",
                a[f][k],
                b[f][k]
            );
        }
        // The other paws stayed where they stood.
        for f in 0..60 {
            for j in (0..4).filter(|&j| j != k) {
                assert!((b[f][j] - b[0][j]).length() < 1e-6);
            }
        }
    }
}
