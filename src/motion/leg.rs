//! Two-bone leg inverse kinematics: put a paw's contact point (the tip of its end site) at a
//! target by turning the leg's upper and lower joints, the knee bending in the plane it already
//! bends in and the paw keeping its world orientation.

use glam::{DQuat, DVec3};

use crate::motion::fk::Transform;
use crate::motion::skeleton::{JointId, Skeleton};

/// Fraction of the leg's full length the IK stretches to at most (a straight knee flips).
pub const MAX_STRETCH: f64 = 0.995;

/// A leg: the joint that swings it (hip or shoulder), the one that bends (knee or elbow), and
/// the paw, with the paw's contact point in the paw's frame and the two bone lengths (metres).
#[derive(Clone, Debug)]
pub struct Leg {
    /// The upper joint (hip or shoulder).
    pub upper: JointId,
    /// The lower joint (knee or elbow).
    pub lower: JointId,
    /// The paw.
    pub paw: JointId,
    /// The contact point in the paw's frame (its end site, or the origin).
    pub tip: DVec3,
    /// Upper bone length, metres (upper → lower).
    pub thigh: f64,
    /// Lower bone length, metres (lower → paw).
    pub shin: f64,
}

impl Leg {
    /// The leg ending in contact joint `paw`: its parent and grandparent, when it has both and
    /// both bones have length.
    pub fn of(skeleton: &Skeleton, paw: JointId) -> Option<Leg> {
        let joints = skeleton.joints();
        let lower = joints[paw.0].parent?;
        let upper = joints[lower.0].parent?;
        let thigh = joints[lower.0].offset.length();
        let shin = joints[paw.0].offset.length();
        let tip = if skeleton.is_leaf(paw) {
            skeleton.end_site_or_default(paw)
        } else {
            DVec3::ZERO
        };
        (thigh > 1e-6 && shin > 1e-6).then_some(Leg {
            upper,
            lower,
            paw,
            tip,
            thigh,
            shin,
        })
    }

    /// Writes the `(upper, lower, paw)` local rotations `q` of [`Leg::reach`] into `pose`, one
    /// frame's rotations (a joint each).
    pub fn set(&self, pose: &mut [DQuat], q: (DQuat, DQuat, DQuat)) {
        pose[self.upper.0] = q.0;
        pose[self.lower.0] = q.1;
        pose[self.paw.0] = q.2;
    }

    /// Hip-to-paw reach of the straight leg, metres.
    pub fn length(&self) -> f64 {
        self.thigh + self.shin
    }

    /// The world position of the contact point in pose `w`.
    pub fn contact(&self, w: &[Transform]) -> DVec3 {
        let p = &w[self.paw.0];
        p.translation + p.rotation * self.tip
    }

    /// New local rotations `(upper, lower, paw)` that put the contact point at `target` in
    /// world pose `w` (the decoded pose, parents of `upper` unchanged): the knee stays in the
    /// plane of hip, knee and paw (`bend` when that plane is degenerate, a world axis), the paw
    /// keeps its world rotation, and a target out of reach is met as nearly as the leg allows.
    pub fn reach(
        &self,
        skeleton: &Skeleton,
        w: &[Transform],
        target: DVec3,
        bend: DVec3,
    ) -> (DQuat, DQuat, DQuat) {
        let (u, l, p) = (&w[self.upper.0], &w[self.lower.0], &w[self.paw.0]);
        // Where the paw joint must be for its contact point to land on the target.
        let want = target - p.rotation * self.tip;
        let (a, b, c) = (u.translation, l.translation, p.translation);
        let reach = want - a;
        let lo = (self.thigh - self.shin).abs() * 1.001 + 1e-9;
        let d = reach.length().clamp(lo, MAX_STRETCH * self.length());
        let dir = reach
            .try_normalize()
            .unwrap_or((c - a).normalize_or(DVec3::NEG_Y));
        // Turning the new hip–paw line about this axis (square to it) moves it toward the knee.
        let mut normal = dir.cross(b - a);
        if normal.length_squared() < 1e-12 {
            normal = bend;
        }
        let normal = normal.normalize_or(DVec3::X);
        // Angle at the hip between the hip–paw line and the thigh (law of cosines).
        let cos = ((self.thigh * self.thigh + d * d - self.shin * self.shin)
            / (2.0 * self.thigh * d))
            .clamp(-1.0, 1.0);
        // The knee on the side it bends to now: the thigh turns from the hip–paw line about
        // the bend plane's normal.
        let knee = a + DQuat::from_axis_angle(normal, cos.acos()) * dir * self.thigh;
        let paw_at = a + dir * d;
        let up_world =
            DQuat::from_rotation_arc((b - a).normalize(), (knee - a).normalize()) * u.rotation;
        let shin_now =
            up_world * (u.rotation.inverse() * (l.rotation * skeleton.joints()[self.paw.0].offset));
        let low_world = DQuat::from_rotation_arc(
            shin_now.normalize(),
            (paw_at - knee).normalize_or(shin_now.normalize()),
        ) * up_world
            * (u.rotation.inverse() * l.rotation);
        let parent = skeleton.joints()[self.upper.0]
            .parent
            .map_or(DQuat::IDENTITY, |j| w[j.0].rotation);
        (
            (parent.inverse() * up_world).normalize(),
            (up_world.inverse() * low_world).normalize(),
            (low_world.inverse() * p.rotation).normalize(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::fk;
    use crate::motion::Clip;
    use crate::species;

    /// The world pose of `clip` frame 0 with `leg`'s three rotations replaced.
    fn posed(
        skeleton: &Skeleton,
        clip: &Clip,
        leg: &Leg,
        q: (DQuat, DQuat, DQuat),
    ) -> Vec<Transform> {
        let mut rotations = clip.rotations().to_vec();
        leg.set(&mut rotations, q);
        let c = clip.with_rotations(rotations);
        let mut w = Vec::new();
        fk::pose_world(skeleton, &c, 0, &mut w);
        w
    }

    #[test]
    fn the_paw_lands_on_reachable_targets_and_keeps_its_orientation() {
        for name in ["dog", "horse", "cat"] {
            let skeleton = species::find(name).unwrap().skeleton().unwrap();
            let root = skeleton.joints()[0].offset;
            let clip = Clip::rest(&skeleton, 20.0, 1, root).unwrap();
            let mut w = Vec::new();
            fk::pose_world(&skeleton, &clip, 0, &mut w);
            for &paw in &skeleton.roles().unwrap().contacts {
                let leg = Leg::of(&skeleton, paw).unwrap();
                let rest = leg.contact(&w);
                // The rest legs are close to straight: targets toward the hip are the reachable ones.
                for shift in [
                    DVec3::new(0.0, 0.1, 0.0),
                    DVec3::new(0.0, 0.15, 0.08),
                    DVec3::new(0.03, 0.1, -0.08),
                ] {
                    let target = rest + shift * leg.length();
                    let q = leg.reach(&skeleton, &w, target, DVec3::X);
                    let after = posed(&skeleton, &clip, &leg, q);
                    let got = leg.contact(&after);
                    assert!(
                        (got - target).length() < 1e-6,
                        "{name} {}: {got} vs {target}",
                        skeleton.joint(paw).name
                    );
                    let turn = after[paw.0].rotation.angle_between(w[paw.0].rotation);
                    assert!(turn < 1e-6, "the paw turned {turn}");
                    // The knee bends the way it did.
                    let side = |w: &[Transform]| {
                        let (a, b, c) = (
                            w[leg.upper.0].translation,
                            w[leg.lower.0].translation,
                            w[leg.paw.0].translation,
                        );
                        let line = (c - a).normalize();
                        (b - a) - line * (b - a).dot(line)
                    };
                    assert!(side(&after).dot(side(&w)) > 0.0, "{name}: the knee flipped");
                    // The hip did not move.
                    assert!(
                        (after[leg.upper.0].translation - w[leg.upper.0].translation).length()
                            < 1e-12
                    );
                }
                // Out of reach: as near as the stretched leg allows, on the line to the target.
                let far = w[leg.upper.0].translation + DVec3::new(0.0, -3.0, 0.0) * leg.length();
                let q = leg.reach(&skeleton, &w, far, DVec3::X);
                let got = leg.contact(&posed(&skeleton, &clip, &leg, q));
                assert!(got.is_finite() && got.y < rest.y + 1e-9);
            }
        }
    }
}
