//! Left–right mirroring: a clip reflected across its skeleton's sagittal plane (world x = 0;
//! omg's skeletons face +Z with their left at +X), so a right turn becomes a left turn and a
//! raised right paw a raised left one.
//!
//! Each joint takes its partner's local rotation reflected (for a reflection `M` across the
//! x = 0 plane, `M R M` is the quaternion `(w, x, −y, −z)`), the root's path flips in x, and
//! translation tracks move to the partner with x negated. Partners are found by name
//! ([`partners`]). This is exact for a symmetric rest pose and close for a captured one (the
//! dog's rest differs between sides by a few centimetres at the shoulders).

use glam::{DQuat, DVec3};

use crate::error::Result;
use crate::motion::skeleton::JointId;
use crate::motion::{Clip, Skeleton};

/// Each joint's left–right partner (itself on the midline), by name: `Left…`/`Right…`,
/// `left…`/`right…`, `L…`/`R…` before a capital, and `…_L`/`…_R`, `….L`/`….R` suffixes.
pub fn partners(skeleton: &Skeleton) -> Vec<JointId> {
    skeleton
        .joints()
        .iter()
        .enumerate()
        .map(|(i, j)| {
            counterpart(&j.name)
                .and_then(|n| skeleton.find(&n))
                .unwrap_or(JointId(i))
        })
        .collect()
}

/// The side a joint name names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NameSide {
    /// `Left…`, `left…`, `…_L`, `….L`, `L` before a capital.
    Left,
    /// The same with right.
    Right,
}

/// The side `name` names, if any (the patterns of [`partners`]).
pub fn side_of(name: &str) -> Option<NameSide> {
    named_side(name).map(|(side, _)| side)
}

/// The name of the other side's joint, if `name` names a side.
fn counterpart(name: &str) -> Option<String> {
    named_side(name).map(|(_, other)| other)
}

/// The side `name` names and the name of its other-side twin: the first rule that matches of
/// `Left…`/`…Left` (and `Right`, `left`, `right`), `…_L`/`….L` (and R), `L`/`R` before a capital.
fn named_side(name: &str) -> Option<(NameSide, String)> {
    use NameSide::{Left, Right};
    let words = [
        ("Left", "Right", Left),
        ("Right", "Left", Right),
        ("left", "right", Left),
        ("right", "left", Right),
    ];
    for (this, other, side) in words {
        if let Some(rest) = name.strip_prefix(this) {
            return Some((side, format!("{other}{rest}")));
        }
        if let Some(head) = name.strip_suffix(this) {
            return Some((side, format!("{head}{other}")));
        }
    }
    let suffixes = [
        ("_L", "_R", Left),
        ("_R", "_L", Right),
        (".L", ".R", Left),
        (".R", ".L", Right),
    ];
    for (this, other, side) in suffixes {
        if let Some(head) = name.strip_suffix(this) {
            return Some((side, format!("{head}{other}")));
        }
    }
    let mut chars = name.chars();
    let first = chars.next()?;
    let capital = chars.next().is_some_and(|c| c.is_uppercase());
    match first {
        'L' if capital => Some((Left, format!("R{}", &name[1..]))),
        'R' if capital => Some((Right, format!("L{}", &name[1..]))),
        _ => None,
    }
}

/// The reflection of rotation `q` across the x = 0 plane.
pub fn reflect(q: DQuat) -> DQuat {
    DQuat::from_xyzw(q.x, -q.y, -q.z, q.w)
}

/// `clip` (on `skeleton`) mirrored left to right.
pub fn mirror(skeleton: &Skeleton, clip: &Clip) -> Result<Clip> {
    let pair = partners(skeleton);
    let joints = clip.joint_count();
    let flip = |v: DVec3| DVec3::new(-v.x, v.y, v.z);
    let root = clip.root_translation().iter().map(|&t| flip(t)).collect();
    let mut rotations = Vec::with_capacity(clip.rotations().len());
    for f in 0..clip.frames() {
        let pose = clip.pose(f);
        rotations.extend((0..joints).map(|j| reflect(pose[pair[j].0])));
    }
    let mut out = Clip::new(clip.fps(), joints, root, rotations)?;
    for (j, &p) in pair.iter().enumerate().skip(1) {
        if let Some(track) = clip.animated_offset(p) {
            out.set_animated_offset(JointId(j), track.iter().map(|&v| flip(v)).collect())?;
        }
    }
    Ok(out)
}

/// A library track row `(x, z, heading, height)` ([`crate::data::tracks::track`]) mirrored.
pub fn mirror_track(row: [f32; 4]) -> [f32; 4] {
    [-row[0], row[1], -row[2], row[3]]
}

/// A limb row in [`crate::data::tracks::LIMB_SLOTS`] order (left hind, right hind, left front,
/// right front) mirrored.
pub fn mirror_limbs(row: [f32; 4]) -> [f32; 4] {
    [row[1], row[0], row[3], row[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::tracks::track;
    use crate::motion::fk;
    use crate::species;

    #[test]
    fn partners_pair_by_name_on_every_rig() {
        let dog = species::find("dog").unwrap().skeleton().unwrap();
        let p = partners(&dog);
        let name = |s: &Skeleton, j: JointId| s.joints()[j.0].name.clone();
        let of = |s: &Skeleton, n: &str| name(s, partners(s)[s.find(n).unwrap().0]);
        assert_eq!(of(&dog, "LeftHand"), "RightHand");
        assert_eq!(of(&dog, "RightUpLeg"), "LeftUpLeg");
        assert_eq!(of(&dog, "Spine1"), "Spine1");
        // An involution.
        for (j, &q) in p.iter().enumerate() {
            assert_eq!(p[q.0], JointId(j));
        }
        assert_eq!(counterpart("Foot_L").as_deref(), Some("Foot_R"));
        assert_eq!(counterpart("LFootBack").as_deref(), Some("RFootBack"));
        assert_eq!(counterpart("Leg.R").as_deref(), Some("Leg.L"));
        assert_eq!(counterpart("Lumbar"), None);
        assert_eq!(counterpart("Head"), None);
        assert_eq!(side_of("LeftHand"), Some(NameSide::Left));
        assert_eq!(side_of("RFootBack"), Some(NameSide::Right));
        assert_eq!(side_of("Foot_L"), Some(NameSide::Left));
        assert_eq!(side_of("Lumbar"), None);
        assert_eq!(side_of("Spine1"), None);
    }

    /// The dog walking along a left-turning arc, its right front paw swung forward.
    fn turning_dog() -> (Skeleton, Clip) {
        let skeleton = species::find("dog").unwrap().skeleton().unwrap();
        let n = skeleton.len();
        let y = skeleton.joints()[0].offset.y;
        let paw = skeleton.find("RightArm").unwrap();
        let mut root = Vec::new();
        let mut rotations = Vec::new();
        for f in 0..40 {
            let a = 1.2 * f as f64 / 39.0;
            root.push(DVec3::new(1.0 - a.cos(), y, a.sin()));
            let mut pose = vec![DQuat::IDENTITY; n];
            pose[0] = DQuat::from_rotation_y(a);
            pose[paw.0] = DQuat::from_rotation_x(-0.6);
            rotations.extend(pose);
        }
        (
            skeleton.clone(),
            Clip::new(20.0, n, root, rotations).unwrap(),
        )
    }

    #[test]
    fn a_left_turn_mirrors_to_a_right_turn_and_twice_is_the_clip() {
        let (skeleton, clip) = turning_dog();
        let m = mirror(&skeleton, &clip).unwrap();
        let (t, tm) = (
            track(&skeleton, &clip).unwrap(),
            track(&skeleton, &m).unwrap(),
        );
        let turn = |t: &[[f32; 4]]| t[39][2] - t[0][2];
        assert!(turn(&t) > 1.0, "{}", turn(&t));
        assert!(
            (turn(&tm) + turn(&t)).abs() < 0.05,
            "{} vs {}",
            turn(&tm),
            turn(&t)
        );
        assert!(m.root_translation()[39].x < -0.5);
        let back = mirror(&skeleton, &m).unwrap();
        for (a, b) in back.rotations().iter().zip(clip.rotations()) {
            assert!(a.dot(*b).abs() > 1.0 - 1e-12);
        }
        assert_eq!(back.root_translation(), clip.root_translation());
    }

    #[test]
    fn the_swung_paw_changes_sides() {
        let (skeleton, clip) = turning_dog();
        let m = mirror(&skeleton, &clip).unwrap();
        let (l, r) = (
            skeleton.find("LeftHand").unwrap(),
            skeleton.find("RightHand").unwrap(),
        );
        let mut w = Vec::new();
        fk::pose_world(&skeleton, &clip, 0, &mut w);
        let right_before = w[r.0].translation;
        fk::pose_world(&skeleton, &m, 0, &mut w);
        let left_after = w[l.0].translation;
        // The mirrored left paw sits where the right one was, reflected (within the rest
        // pose's asymmetry).
        let want = DVec3::new(-right_before.x, right_before.y, right_before.z);
        assert!(
            (left_after - want).length() < 0.06,
            "{left_after} vs {want}"
        );
        assert_eq!(mirror_limbs([1.0, 2.0, 3.0, 4.0]), [2.0, 1.0, 4.0, 3.0]);
        assert_eq!(mirror_track([1.0, 2.0, 0.5, 0.4]), [-1.0, 2.0, -0.5, 0.4]);
    }
}
