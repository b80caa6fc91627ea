//! Nothing under the floor: the chains that carry no weight (a tail, the neck and head) are
//! lifted where they would pass through it.
//!
//! The paws are put on the floor ([`super::post::ground`]) and planted ([`super::steps`]), but
//! the rest of the body follows the motion it came from: a dog's tail played on a lion's
//! longer one, or a dog's lowered head on a horse's long neck, went half a metre under the
//! floor (the lion lying down: its tail tip 0.52 m; the horse sniffing: its head 0.69 m). Each
//! free chain's first joint is pitched about the body's left–right axis, frame by frame, by the
//! smallest angle that brings its lowest point up to the floor ([`super::head::reach`]); the
//! angles are spread over neighbouring frames ([`spread`]) so that the chain rises into the
//! correction instead of jumping.

use glam::{DQuat, DVec3};

use super::head::reach;
use crate::data::canonical;
use crate::error::Result;
use crate::motion::fk::{self, Transform};
use crate::motion::repose::body_right;
use crate::motion::skeleton::JointId;
use crate::motion::{Clip, Skeleton};

/// Seconds on either side over which a lift is held, and then smoothed: a lift eases in and out
/// over up to twice as long.
pub const SPREAD: f64 = 0.13;

/// [`SPREAD`] in frames at `fps` (at least one): 4 at 30 fps.
pub fn spread_frames(fps: f64) -> usize {
    (SPREAD * fps).round().max(1.0) as usize
}

/// The first joints of `skeleton`'s free chains: the highest joints (below the root) none of
/// whose descendants is a contact ([`canonical::contacts_of`]) and that have a contact as a
/// sibling or a parent's descendant; for the dog-derived species the tail and the neck.
pub fn free_chains(skeleton: &Skeleton) -> Vec<JointId> {
    let contacts = canonical::contacts_of(skeleton);
    let n = skeleton.len();
    // Whether each joint's subtree holds a contact (children come after their parent).
    let mut holds = vec![false; n];
    for c in &contacts {
        holds[c.0] = true;
    }
    for j in (1..n).rev() {
        if let Some(p) = skeleton.joints()[j].parent {
            holds[p.0] |= holds[j];
        }
    }
    (1..n)
        .filter(|&j| !holds[j])
        .filter(|&j| skeleton.joints()[j].parent.is_some_and(|p| holds[p.0]))
        .map(JointId)
        .collect()
}

/// `clip` (on `skeleton`, its floor at y = 0) with every free chain ([`free_chains`]) pitched
/// up where its lowest point (joints and bone tips) would be below the floor. Clips without
/// roles (no left–right axis) come back unchanged.
pub fn clear(skeleton: &Skeleton, clip: &Clip) -> Result<Clip> {
    let Some(across) = skeleton.roles().and_then(|r| r.across) else {
        return Ok(clip.clone());
    };
    let rest = fk::rest_world(skeleton);
    let right = body_right(&rest, across);
    // Every frame's world pose, once: the chains are disjoint, so lifting one moves no other.
    let poses: Vec<Vec<Transform>> = (0..clip.frames())
        .map(|f| {
            let mut w = Vec::new();
            fk::pose_world(skeleton, clip, f, &mut w);
            w
        })
        .collect();
    let joints = clip.joint_count();
    let mut rotations = clip.rotations().to_vec();
    for chain in free_chains(skeleton) {
        let members = subtree(skeleton, chain);
        let low =
            |w: &[Transform], axis: DVec3, a: f64| lowest(skeleton, w, chain, &members, axis, a);
        // The pitch that lifts the chain's tip at rest.
        let way = if low(&rest, right, 0.2) >= low(&rest, -right, 0.2) {
            1.0
        } else {
            -1.0
        };
        let axis = |w: &[Transform]| body_right(w, across) * way;
        let angles: Vec<f64> = poses
            .iter()
            .map(|w| {
                let ax = axis(w);
                let under = -low(w, ax, 0.0);
                if under <= 0.0 {
                    0.0
                } else {
                    reach(|a| low(w, ax, a), under)
                }
            })
            .collect();
        if angles.iter().all(|&a| a == 0.0) {
            continue;
        }
        let spread = spread(&angles, spread_frames(clip.fps()));
        for (f, (w, &angle)) in poses.iter().zip(&spread).enumerate() {
            if angle != 0.0 {
                rotations[f * joints + chain.0] =
                    fk::turned_local(skeleton, w, chain, axis(w), angle);
            }
        }
    }
    Clip::new(
        clip.fps(),
        joints,
        clip.root_translation().to_vec(),
        rotations,
    )
}

/// `chain` and its descendants.
fn subtree(skeleton: &Skeleton, chain: JointId) -> Vec<JointId> {
    let mut out = vec![chain];
    let mut k = 0;
    while k < out.len() {
        out.extend_from_slice(skeleton.children(out[k]));
        k += 1;
    }
    out
}

/// The lowest height (metres) of `members` (joints and the tips of leaf bones) in world pose `w`
/// once the chain turns by `angle` about world `axis` at its first joint `chain`.
fn lowest(
    skeleton: &Skeleton,
    w: &[Transform],
    chain: JointId,
    members: &[JointId],
    axis: DVec3,
    angle: f64,
) -> f64 {
    let pivot = w[chain.0].translation;
    let q = DQuat::from_axis_angle(axis, angle);
    members
        .iter()
        .flat_map(|&j| {
            let p = w[j.0].translation;
            let tip = skeleton.joints()[j.0]
                .end_site
                .map(|e| p + w[j.0].rotation * e);
            [Some(p), tip].into_iter().flatten()
        })
        .map(|p| pivot.y + (q * (p - pivot)).y)
        .fold(f64::INFINITY, f64::min)
}

/// Each frame's angle raised to the largest within `r` frames, then smoothed with binomial
/// weights over the same span: no frame ends below its own angle (every frame the weights reach
/// holds at least it), and a lift begins and ends over up to `2r` frames.
pub fn spread(angles: &[f64], r: usize) -> Vec<f64> {
    let n = angles.len();
    let held: Vec<f64> = (0..n)
        .map(|f| {
            angles[f.saturating_sub(r)..(f + r + 1).min(n)]
                .iter()
                .copied()
                .fold(0.0, f64::max)
        })
        .collect();
    // Binomial weights C(2r, k), normalised over the frames inside the clip.
    let weights: Vec<f64> = (0..=2 * r)
        .scan(1.0, |c, k| {
            let w = *c;
            *c = *c * (2 * r - k) as f64 / (k + 1) as f64;
            Some(w)
        })
        .collect();
    (0..n)
        .map(|f| {
            let (mut sum, mut total) = (0.0, 0.0);
            for (k, w) in weights.iter().enumerate() {
                let g = f as i64 + k as i64 - r as i64;
                if (0..n as i64).contains(&g) {
                    sum += w * held[g as usize];
                    total += w;
                }
            }
            sum / total
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::species;

    fn lion() -> Skeleton {
        species::find("lion").unwrap().skeleton().unwrap()
    }

    /// The lowest point of each free chain in every frame of `clip`.
    fn lows(skeleton: &Skeleton, clip: &Clip) -> Vec<f64> {
        let mut w = Vec::new();
        let chains = free_chains(skeleton);
        (0..clip.frames())
            .flat_map(|f| {
                fk::pose_world(skeleton, clip, f, &mut w);
                chains
                    .iter()
                    .map(|&c| lowest(skeleton, &w, c, &subtree(skeleton, c), DVec3::X, 0.0))
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    #[test]
    fn the_free_chains_of_a_quadruped_are_its_tail_and_neck() {
        let s = lion();
        let mut names: Vec<&str> = free_chains(&s)
            .iter()
            .map(|j| s.joints()[j.0].name.as_str())
            .collect();
        names.sort();
        assert_eq!(names, ["Neck", "Tail"]);
    }

    #[test]
    fn a_body_sunk_into_the_floor_gets_its_tail_and_head_out_and_nothing_else_moves() {
        let s = lion();
        let n = s.len();
        // The rest pose sunk on the middle frames until the lower of the chains' first joints is
        // 2 cm above the floor: the tail hangs through it.
        let h = s.joints()[0].offset.y;
        let rest = fk::rest_world(&s);
        let pivot = free_chains(&s)
            .iter()
            .map(|c| rest[c.0].translation.y)
            .fold(f64::INFINITY, f64::min);
        let sink = |f: usize| {
            if (10..20).contains(&f) {
                h - pivot + 0.02
            } else {
                h
            }
        };
        let root = (0..30).map(|f| DVec3::new(0.0, sink(f), 0.0)).collect();
        let clip = Clip::new(30.0, n, root, vec![DQuat::IDENTITY; 30 * n]).unwrap();
        let before = lows(&s, &clip);
        assert!(before.iter().any(|&y| y < -0.05), "{before:?}");
        let out = clear(&s, &clip).unwrap();
        let after = lows(&s, &out);
        assert!(after.iter().all(|&y| y > -1e-6), "{after:?}");
        // Frames far from the sunk ones, and every joint outside the chains, keep their pose.
        let chains = free_chains(&s);
        for f in 0..30 {
            for j in 0..n {
                let moved = out.pose(f)[j] != clip.pose(f)[j];
                let r = spread_frames(30.0);
                let far = !(10 - 2 * r..20 + 2 * r).contains(&f);
                if far || !chains.contains(&JointId(j)) {
                    assert!(!moved, "frame {f} joint {} moved", s.joints()[j].name);
                }
            }
        }
        assert_eq!(out.root_translation(), clip.root_translation());
    }

    #[test]
    fn spreading_never_lowers_a_frame_and_eases_in_and_out() {
        let mut a = vec![0.0; 20];
        a[10] = 1.0;
        a[11] = 0.4;
        let r = 4;
        let s = spread(&a, r);
        for (x, y) in a.iter().zip(&s) {
            assert!(y + 1e-12 >= *x);
        }
        assert!((s[10] - 1.0).abs() < 1e-12);
        assert!(s[10 - r - 1] > 0.0 && s[10 - r - 1] < 0.5);
        assert_eq!(s[10 - 2 * r - 1], 0.0);
        assert_eq!(spread_frames(30.0), 4);
        assert_eq!(spread_frames(1.0), 1);
    }
}
