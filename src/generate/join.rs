//! Joining clips end to end without a pop: each clip is turned and moved so it starts where
//! the one before would have gone next, facing its way, and the difference between the two
//! poses at the join is inertialized (Bollo, GDC 2018): the offset of every rotation and of the
//! root, and its rate of change, carried into the new clip and decayed by a critically damped
//! spring, so position and velocity are continuous at the join and the new clip's own motion
//! takes over within a few tenths of a second.

use glam::{DQuat, DVec3};

use crate::data::canonical;
use crate::error::{Error, Result};
use crate::motion::{Clip, Skeleton};

/// Half-life of the offset's decay at a join, seconds (the spring's offset with no initial
/// rate halves in this time; inertialization blends take 0.2–0.5 s in games).
pub const HALF_LIFE: f64 = 0.25;

/// `pieces` (clips on `skeleton` at one frame rate) one after another; returns the clip and the
/// first frame of each piece in it.
pub fn chain(skeleton: &Skeleton, pieces: &[Clip]) -> Result<(Clip, Vec<usize>)> {
    let Some(first) = pieces.first() else {
        return Err(Error::Clip("nothing to join".into()));
    };
    let mut out = first.clone();
    let mut starts = vec![0];
    for next in &pieces[1..] {
        starts.push(out.frames());
        out = append(skeleton, &out, next)?;
    }
    Ok((out, starts))
}

/// `b` played after `a` (same joints and frame rate), aligned and inertialized at the join.
pub fn append(skeleton: &Skeleton, a: &Clip, b: &Clip) -> Result<Clip> {
    if a.joint_count() != b.joint_count() || (a.fps() - b.fps()).abs() > 1e-9 {
        return Err(Error::Clip(format!(
            "cannot join a {}-joint clip at {} fps to a {}-joint clip at {} fps",
            a.joint_count(),
            a.fps(),
            b.joint_count(),
            b.fps()
        )));
    }
    let n = a.frames();
    let joints = a.joint_count();
    let dt = 1.0 / a.fps();
    let last = n - 1;
    let prev = last.saturating_sub(1);
    let root_a = a.root_translation();
    let velocity = (root_a[last] - root_a[prev]) / dt;
    // Where `a` would be a frame later, facing the way it faces at its end.
    let yaw =
        canonical::frame_heading(skeleton, a, last)? - canonical::frame_heading(skeleton, b, 0)?;
    let turned = canonical::move_clip(b, yaw, DVec3::ZERO);
    let goal = root_a[last] + velocity * dt;
    let start = turned.root_translation()[0];
    let aligned = canonical::move_clip(
        &turned,
        0.0,
        DVec3::new(goal.x - start.x, 0.0, goal.z - start.z),
    );
    let b_root = aligned.root_translation();
    let m = aligned.frames();
    let b_velocity = match m {
        1 => DVec3::ZERO,
        _ => (b_root[1] - b_root[0]) / dt,
    };
    // Offsets at the join and their rates: the root's height (its horizontal place is aligned)
    // and horizontal velocity, and each joint's rotation.
    let root_offset = DVec3::new(0.0, goal.y - b_root[0].y, 0.0);
    let root_rate = velocity - b_velocity;
    let mut rot_offset = Vec::with_capacity(joints);
    let mut rot_rate = Vec::with_capacity(joints);
    for j in 0..joints {
        let (qa, qa0) = (a.pose(last)[j], a.pose(prev)[j]);
        let spin_a = log(qa * closest(qa, qa0).inverse()) / dt;
        let expected = (exp(spin_a * dt) * qa).normalize();
        let qb = aligned.pose(0)[j];
        let spin_b = match m {
            1 => DVec3::ZERO,
            _ => log(closest(qb, aligned.pose(1)[j]) * qb.inverse()) / dt,
        };
        rot_offset.push(log(closest(qb, expected) * qb.inverse()));
        rot_rate.push(spin_a - spin_b);
    }
    let stiffness = 2.0 * std::f64::consts::LN_2 / HALF_LIFE;
    let mut root: Vec<DVec3> = root_a.to_vec();
    let mut rotations = a.rotations().to_vec();
    for (f, &base) in b_root.iter().enumerate() {
        let t = f as f64 * dt;
        let decay = (-stiffness * t).exp();
        let spring = |x: DVec3, v: DVec3| (x + (v + stiffness * x) * t) * decay;
        // Height springs back to the new clip's; the horizontal velocity difference decays
        // and leaves the distance it covered (the body does not slide back onto the new path).
        let vertical = spring(root_offset, DVec3::new(0.0, root_rate.y, 0.0));
        let carried = DVec3::new(root_rate.x, 0.0, root_rate.z) * (1.0 - decay) / stiffness;
        root.push(base + vertical + carried);
        for j in 0..joints {
            let offset = exp(spring(rot_offset[j], rot_rate[j]));
            rotations.push((offset * aligned.pose(f)[j]).normalize());
        }
    }
    Clip::new(a.fps(), joints, root, rotations)
}

/// `q` or `-q`, whichever is nearer `to` (the same rotation).
fn closest(to: DQuat, q: DQuat) -> DQuat {
    if to.dot(q) < 0.0 {
        -q
    } else {
        q
    }
}

/// The rotation vector (axis × angle, radians) of `q`.
fn log(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    q.to_scaled_axis()
}

/// The rotation of rotation vector `v`.
fn exp(v: DVec3) -> DQuat {
    DQuat::from_scaled_axis(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::fk;

    fn skeleton() -> Skeleton {
        crate::species::find("dog")
            .and_then(|s| s.skeleton())
            .expect("dog skeleton")
    }

    /// A clip on `s` walking along +Z at `speed` m/s with joint 5 bent by `bend` radians.
    fn walk(s: &Skeleton, frames: usize, speed: f64, bend: f64) -> Clip {
        let rest = Clip::rest(s, 30.0, frames, s.joints()[0].offset).expect("rest");
        let root = (0..frames)
            .map(|f| rest.root_translation()[f] + DVec3::Z * speed * f as f64 / 30.0)
            .collect();
        let mut rot = rest.rotations().to_vec();
        for f in 0..frames {
            rot[f * s.len() + 5] = DQuat::from_rotation_x(bend);
        }
        Clip::new(30.0, s.len(), root, rot).expect("clip")
    }

    #[test]
    fn a_join_keeps_place_and_pose_continuous_then_lets_the_new_clip_take_over() {
        let s = skeleton();
        let a = walk(&s, 30, 1.0, 0.0);
        let b = canonical::move_clip(&walk(&s, 60, 0.0, 0.8), 1.0, DVec3::new(5.0, 0.0, -3.0));
        let joined = append(&s, &a, &b).expect("joins");
        assert_eq!(joined.frames(), 90);
        let p = fk::positions(&s, &joined);
        let j = s.len();
        // The largest joint step across the join is about a walking frame's, not the gap
        // between the two clips' poses (metres at 30 fps).
        let step = |f: usize| {
            (0..j)
                .map(|k| (p[(f + 1) * j + k] - p[f * j + k]).length())
                .fold(0.0, f64::max)
        };
        assert!(step(29) < 0.06, "step over the join {}", step(29));
        // Within a second the bend is the new clip's.
        let bend = joined.pose(29 + 30)[5].angle_between(DQuat::from_rotation_x(0.8));
        assert!(bend < 0.05, "bend off by {bend}");
        // And it faces the way the first clip went.
        let heading = canonical::frame_heading(&s, &joined, 89).expect("heading");
        assert!(heading.abs() < 1e-4, "heading {heading}");
    }
}
