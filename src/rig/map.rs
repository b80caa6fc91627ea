//! The automatic joint map of a quadruped rig: which joints are the hips, the spine up to the
//! chest, the neck, the head, the tail and each of the four legs (upper joint to paw).
//!
//! Topology and rest pose decide the parts, names only the sides where they tell them:
//! - The paws are the leaves whose tip (end site, else the joint) is near the floor (within
//!   [`PAW_HEIGHT`] of the rig's height); each
//!   leg runs up from its paw to the joint it branches from. Four legs hanging from two branch
//!   joints make a quadruped; two legs are refused as a biped.
//! - The hind legs' branch is the hips (the one nearer the rig's root), the front legs' the chest;
//!   the spine is the chain between them, and the body's forward axis points from hips to chest.
//! - The neck and head continue forward from the chest (a joint named `head` ends the head chain;
//!   what hangs below it, ears and jaw, is left at rest); the tail continues backward from the
//!   hips.
//! - A leg's side comes from its joints' names in the common conventions (`Left`/`Right`, `L`/`R`
//!   as a word, `.L`/`.R`, `_L`/`_R`, `l_`/`r_`, `mixamorig:Left…`, `Bip01 L Thigh`), else from
//!   which side of the forward axis its upper joint is on (Y up).

use std::path::Path;

use glam::DVec3;
use serde::Serialize;

use super::Rig;
use crate::error::{Error, Result};

/// Height above the rig's lowest joint, as a fraction of its height, under which a leaf is a paw.
pub const PAW_HEIGHT: f64 = 0.2;

/// A body side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The character's left.
    Left,
    /// The character's right.
    Right,
}

/// What told a leg's side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Told {
    /// Its joints' names.
    Name,
    /// Its rest position across the forward axis.
    Position,
    /// The user's joint map.
    Map,
}

/// One leg: its joints from the upper one (hip or shoulder) to the paw.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Leg {
    /// Its side.
    pub side: Side,
    /// Front (true) or hind.
    pub front: bool,
    /// Joint indices, upper joint first, paw last.
    pub joints: Vec<usize>,
    /// What told its side.
    pub side_from: Told,
}

/// A rig's joints by body part (joint indices into [`Rig::joints`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Mapping {
    /// The hips: the hind legs' branch joint.
    pub hips: usize,
    /// The spine after the hips, up to and including the chest (the front legs' branch).
    pub spine: Vec<usize>,
    /// The neck joints between the chest and the head.
    pub neck: Vec<usize>,
    /// The head.
    pub head: usize,
    /// The tail, from its base.
    pub tail: Vec<usize>,
    /// The legs: left front, right front, left hind, right hind.
    pub legs: Vec<Leg>,
    /// Joints no part holds, each with why (they are left at rest).
    pub unmapped: Vec<(usize, String)>,
    /// Things to check: names whose side the rest pose contradicts.
    pub warnings: Vec<String>,
}

/// The side a joint's name tells, if any.
pub fn name_side(name: &str) -> Option<Side> {
    let lower = name.to_ascii_lowercase();
    let lower = lower.rsplit(':').next().unwrap_or(&lower);
    if lower.contains("left") {
        return Some(Side::Left);
    }
    if lower.contains("right") {
        return Some(Side::Right);
    }
    // Single letters as words: `Bip01 L Thigh`, `thigh.L`, `leg_r`, `l_hand`.
    let words: Vec<&str> = lower
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|w| !w.is_empty())
        .collect();
    let has = |letter: &str| words.contains(&letter);
    match (has("l"), has("r")) {
        (true, false) => Some(Side::Left),
        (false, true) => Some(Side::Right),
        _ => None,
    }
}

/// The joint map of `rig` (read from `path`, named in errors).
pub fn auto(rig: &Rig, path: &Path) -> Result<Mapping> {
    let bad = |m: String| Error::invalid(path, m);
    let n = rig.joints.len();
    if n == 0 {
        return Err(bad("the rig has no joints".into()));
    }
    let roots = rig.roots();
    if roots.len() != 1 {
        let names: Vec<&str> = roots.iter().map(|&r| rig.joints[r].name.as_str()).collect();
        return Err(bad(format!(
            "the rig has {} root joints ({}); expected one skeleton under one root",
            roots.len(),
            names.join(", ")
        )));
    }
    let children = rig.children();
    let ys = rig.joints.iter().flat_map(|j| [j.rest.y, j.tip().y]);
    let floor = ys.clone().fold(f64::INFINITY, f64::min);
    let height = ys.fold(f64::NEG_INFINITY, f64::max) - floor;
    if height <= 0.0 {
        return Err(bad("the rig is flat (every joint at one height)".into()));
    }
    // Legs: from each low leaf up to the joint it branches from.
    let mut legs: Vec<(usize, Vec<usize>)> = Vec::new();
    for i in 0..n {
        let low = rig.joints[i].tip().y - floor <= PAW_HEIGHT * height;
        if !children[i].is_empty() || !low || rig.joints[i].name.to_lowercase().contains("tail") {
            continue;
        }
        let mut chain = vec![i];
        let mut top = i;
        while let Some(p) = rig.joints[top].parent {
            if children[p].len() > 1 {
                break;
            }
            chain.push(p);
            top = p;
        }
        let Some(branch) = rig.joints[top].parent else {
            continue;
        };
        if chain.len() >= 2 {
            chain.reverse();
            legs.push((branch, chain));
        }
    }
    let name = |i: usize| rig.joints[i].name.as_str();
    let paws: Vec<&str> = legs.iter().map(|(_, c)| name(c[c.len() - 1])).collect();
    match legs.len() {
        4 => {}
        2 => {
            return Err(bad(format!(
                "found 2 legs reaching the floor ({}): a biped? omg animates quadrupeds",
                paws.join(", ")
            )))
        }
        k => {
            return Err(bad(format!(
                "found {k} legs reaching the floor ({}), expected 4 (paws are the joints \
                 without children within {:.0} % of the rig's height from its lowest joint)",
                if paws.is_empty() {
                    "none".to_string()
                } else {
                    paws.join(", ")
                },
                100.0 * PAW_HEIGHT
            )))
        }
    }
    let mut branches: Vec<usize> = legs.iter().map(|l| l.0).collect();
    branches.sort_unstable();
    branches.dedup();
    let pairs_ok = branches.len() == 2
        && branches
            .iter()
            .all(|b| legs.iter().filter(|l| l.0 == *b).count() == 2);
    if !pairs_ok {
        return Err(bad(format!(
            "the 4 legs ({}) do not hang in pairs from two joints (hips and chest)",
            paws.join(", ")
        )));
    }
    // The hips are the branch nearer the root; the chest must hang below them.
    let depth = |i: usize| rig.ancestry(i).len();
    let (hips, chest) = if depth(branches[0]) <= depth(branches[1]) {
        (branches[0], branches[1])
    } else {
        (branches[1], branches[0])
    };
    let up_from_chest = rig.ancestry(chest);
    let Some(at) = up_from_chest.iter().position(|&j| j == hips) else {
        return Err(bad(format!(
            "the front legs' joint '{}' does not hang below the hind legs' joint '{}'",
            name(chest),
            name(hips)
        )));
    };
    let spine: Vec<usize> = up_from_chest[..at].iter().rev().copied().collect();
    let flat = |v: DVec3| DVec3::new(v.x, 0.0, v.z);
    let forward = flat(rig.joints[chest].rest - rig.joints[hips].rest)
        .try_normalize()
        .ok_or_else(|| bad("the hips and chest are one above the other".into()))?;
    let left = DVec3::Y.cross(forward);
    // Sides.
    let mut out_legs = Vec::new();
    let mut warnings = Vec::new();
    for &front in &[true, false] {
        let branch = if front { chest } else { hips };
        let pair: Vec<&Vec<usize>> = legs
            .iter()
            .filter(|l| l.0 == branch)
            .map(|l| &l.1)
            .collect();
        let told: Vec<Option<Side>> = pair
            .iter()
            .map(|c| c.iter().find_map(|&j| name_side(name(j))))
            .collect();
        let across: Vec<f64> = pair
            .iter()
            .map(|c| (rig.joints[c[0]].rest - rig.joints[branch].rest).dot(left))
            .collect();
        let by_pose = if across[0] > across[1] {
            [Side::Left, Side::Right]
        } else {
            [Side::Right, Side::Left]
        };
        let (sides, from) = match (told[0], told[1]) {
            (Some(a), Some(b)) if a != b => ([a, b], Told::Name),
            (Some(_), Some(_)) => {
                return Err(bad(format!(
                    "the {} legs' names both say one side ({} and {})",
                    if front { "front" } else { "hind" },
                    name(pair[0][0]),
                    name(pair[1][0])
                )))
            }
            _ => (by_pose, Told::Position),
        };
        if from == Told::Name && sides != by_pose {
            warnings.push(format!(
                "the {} legs' names say {} is on the left, but in the rest pose it is on the                  right of the body (facing from the hips to the chest, Y up): a mirrored rig,                  or names the other way round",
                if front { "front" } else { "hind" },
                name(pair[if sides[0] == Side::Left { 0 } else { 1 }][0])
            ));
        }
        let mut two: Vec<Leg> = pair
            .iter()
            .zip(sides)
            .map(|(c, side)| Leg {
                side,
                front,
                joints: (*c).clone(),
                side_from: from,
            })
            .collect();
        two.sort_by_key(|l| l.side != Side::Left);
        out_legs.extend(two);
    }
    // Neck and head: forward from the chest; tail: backward from the hips.
    let in_legs = |j: usize| legs.iter().any(|l| l.1.contains(&j));
    let along = |j: usize| rig.joints[j].rest.dot(forward);
    let chain_from = |start: usize, sign: f64| {
        let mut chain = vec![start];
        let mut at = start;
        while let Some(&next) = children[at]
            .iter()
            .max_by(|&&a, &&b| (sign * along(a)).total_cmp(&(sign * along(b))))
        {
            chain.push(next);
            at = next;
        }
        chain
    };
    let pick = |branch: usize, sign: f64, skip: &[usize]| {
        children[branch]
            .iter()
            .copied()
            .filter(|&c| !in_legs(c) && !skip.contains(&c))
            .max_by(|&a, &b| (sign * along(a)).total_cmp(&(sign * along(b))))
    };
    let neck_start = pick(chest, 1.0, &[]).ok_or_else(|| {
        bad(format!(
            "nothing continues from the chest '{}' but the front legs: no neck or head",
            name(chest)
        ))
    })?;
    let mut neck = chain_from(neck_start, 1.0);
    let head_at = neck
        .iter()
        .position(|&j| name(j).to_lowercase().contains("head"))
        .unwrap_or(neck.len() - 1);
    let below_head = neck.split_off(head_at + 1);
    let head = neck.pop().expect("the chain holds the head");
    let spine_next = spine.first().copied();
    let tail = pick(hips, -1.0, &spine_next.into_iter().collect::<Vec<_>>())
        .map(|t| chain_from(t, -1.0))
        .unwrap_or_default();
    // Everything else is left at rest.
    let mut mapped = vec![false; n];
    for j in spine
        .iter()
        .chain(&neck)
        .chain(&tail)
        .chain(out_legs.iter().flat_map(|l| &l.joints))
        .chain([&hips, &head])
    {
        mapped[*j] = true;
    }
    let above = rig.ancestry(hips);
    let unmapped = (0..n)
        .filter(|&j| !mapped[j])
        .map(|j| {
            let why = if above.contains(&j) {
                "above the hips: not driven"
            } else if below_head.contains(&j) || rig.ancestry(j).contains(&head) {
                "below the head (ears, jaw): left at rest"
            } else {
                "on no mapped chain: left at rest"
            };
            (j, why.to_string())
        })
        .collect();
    Ok(Mapping {
        hips,
        spine,
        neck,
        head,
        tail,
        legs: out_legs,
        unmapped,
        warnings,
    })
}

/// `omg rig inspect`'s text: each part with its joints, then the unmapped ones and why.
pub fn report(rig: &Rig, m: &Mapping) -> String {
    let names = |js: &[usize]| {
        if js.is_empty() {
            "-".to_string()
        } else {
            js.iter()
                .map(|&j| rig.joints[j].name.as_str())
                .collect::<Vec<_>>()
                .join(" → ")
        }
    };
    let mut out = format!(
        "{} joints, a quadruped\n  {:<12} {}\n  {:<12} {}\n  {:<12} {}\n  {:<12} {}\n  {:<12} {}\n",
        rig.joints.len(),
        "hips",
        names(&[m.hips]),
        "spine",
        names(&m.spine),
        "neck",
        names(&m.neck),
        "head",
        names(&[m.head]),
        "tail",
        names(&m.tail)
    );
    for leg in &m.legs {
        let part = format!(
            "{} {}",
            if leg.side == Side::Left {
                "left"
            } else {
                "right"
            },
            if leg.front { "front" } else { "hind" }
        );
        let from = match leg.side_from {
            Told::Name => "side from the names",
            Told::Position => "side from the rest pose",
            Told::Map => "from the joint map",
        };
        out.push_str(&format!("  {part:<12} {} ({from})\n", names(&leg.joints)));
    }
    for w in &m.warnings {
        out.push_str(&format!("  warning: {w}\n"));
    }
    if m.unmapped.is_empty() {
        out.push_str("  every joint is mapped\n");
    } else {
        out.push_str(&format!("  unmapped ({}):\n", m.unmapped.len()));
        for (j, why) in &m.unmapped {
            out.push_str(&format!("    {}: {why}\n", rig.joints[*j].name));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::RigJoint;

    /// A horse-like rig facing +Z with `.L/.R` names (or none), a four-joint spine, ears.
    fn horse(named: bool) -> Rig {
        let mut joints = Vec::new();
        let mut add = |name: &str, parent: Option<usize>, at: [f64; 3]| {
            joints.push(RigJoint {
                name: name.to_string(),
                parent,
                rest: DVec3::from(at),
                rest_rotation: glam::DQuat::IDENTITY,
                end: None,
            });
            joints.len() - 1
        };
        let root = add("root", None, [0.0, 0.0, 0.0]);
        let pelvis = add("pelvis", Some(root), [0.0, 1.0, -0.5]);
        let mut prev = pelvis;
        for k in 1..=4 {
            prev = add(
                &format!("spine{k}"),
                Some(prev),
                [0.0, 1.05, -0.5 + 0.25 * k as f64],
            );
        }
        let chest = prev;
        let neck = add("neck", Some(chest), [0.0, 1.4, 0.7]);
        let head = add("head", Some(neck), [0.0, 1.6, 0.9]);
        add("ear.L", Some(head), [0.1, 1.75, 0.85]);
        add("ear.R", Some(head), [-0.1, 1.75, 0.85]);
        let tail = add("tail1", Some(pelvis), [0.0, 1.0, -0.7]);
        add("tail2", Some(tail), [0.0, 0.8, -0.8]);
        for (side, x) in [("L", 0.2), ("R", -0.2)] {
            for (part, base, z) in [("fore", chest, 0.5), ("hind", pelvis, -0.5)] {
                let nm = |s: &str| {
                    if named {
                        format!("{part}_{s}.{side}")
                    } else {
                        format!("{part}_{s}_{}", if x > 0.0 { "a" } else { "b" })
                    }
                };
                let a = add(&nm("upper"), Some(base), [x, 0.9, z]);
                let b = add(&nm("lower"), Some(a), [x, 0.5, z]);
                let c = add(&nm("paw"), Some(b), [x, 0.1, z]);
                add(&nm("toe"), Some(c), [x, 0.0, z + 0.05]);
            }
        }
        Rig { joints }
    }

    fn joint_names(rig: &Rig, js: &[usize]) -> Vec<String> {
        js.iter().map(|&j| rig.joints[j].name.clone()).collect()
    }

    #[test]
    fn names_in_common_conventions_tell_the_side() {
        for (name, side) in [
            ("b_LeftLeg01_015", Some(Side::Left)),
            ("mixamorig:RightUpLeg", Some(Side::Right)),
            ("Bip01 L Thigh", Some(Side::Left)),
            ("thigh.R", Some(Side::Right)),
            ("leg_l", Some(Side::Left)),
            ("r_hand", Some(Side::Right)),
            ("Spine01", None),
            ("LR_dummy", None),
        ] {
            assert_eq!(name_side(name), side, "{name}");
        }
    }

    #[test]
    fn a_horse_rig_maps_with_names_or_by_its_rest_pose() {
        for named in [true, false] {
            let rig = horse(named);
            let m = auto(&rig, Path::new("horse.glb")).unwrap();
            assert_eq!(rig.joints[m.hips].name, "pelvis");
            assert_eq!(
                joint_names(&rig, &m.spine),
                ["spine1", "spine2", "spine3", "spine4"]
            );
            assert_eq!(joint_names(&rig, &m.neck), ["neck"]);
            assert_eq!(rig.joints[m.head].name, "head");
            assert_eq!(joint_names(&rig, &m.tail), ["tail1", "tail2"]);
            let sides: Vec<(Side, bool)> = m.legs.iter().map(|l| (l.side, l.front)).collect();
            assert_eq!(
                sides,
                [
                    (Side::Left, true),
                    (Side::Right, true),
                    (Side::Left, false),
                    (Side::Right, false)
                ]
            );
            // Left is +X for a rig facing +Z.
            for leg in &m.legs {
                let x = rig.joints[leg.joints[0]].rest.x;
                assert_eq!(leg.side == Side::Left, x > 0.0, "{leg:?}");
                assert_eq!(leg.joints.len(), 4);
                let told = if named { Told::Name } else { Told::Position };
                assert_eq!(leg.side_from, told);
            }
            let unmapped = joint_names(&rig, &m.unmapped.iter().map(|u| u.0).collect::<Vec<_>>());
            assert_eq!(unmapped, ["root", "ear.L", "ear.R"]);
        }
    }

    #[test]
    fn names_the_rest_pose_contradicts_are_reported() {
        let mut rig = horse(true);
        assert!(auto(&rig, Path::new("h.glb")).unwrap().warnings.is_empty());
        for j in &mut rig.joints {
            if j.name.starts_with("hind") {
                j.rest.x = -j.rest.x;
            }
        }
        let m = auto(&rig, Path::new("h.glb")).unwrap();
        assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
        assert!(m.warnings[0].contains("hind legs' names say hind_upper.L is on the left"));
        // The names still decide.
        assert_eq!(rig.joints[m.legs[2].joints[0]].name, "hind_upper.L");
    }

    #[test]
    fn bipeds_and_two_roots_are_refused_by_name() {
        let mut rig = horse(true);
        // Lift the front paws off the floor: a rearing biped as far as the floor can tell.
        for j in &mut rig.joints {
            if j.name.starts_with("fore") {
                j.rest.y += 1.0;
            }
        }
        let e = auto(&rig, Path::new("biped.glb")).unwrap_err().to_string();
        assert!(
            e.contains("biped.glb") && e.contains("found 2 legs") && e.contains("a biped"),
            "{e}"
        );
        let mut two = horse(true);
        two.joints[1].parent = None;
        let e = auto(&two, Path::new("two.glb")).unwrap_err().to_string();
        assert!(e.contains("2 root joints (root, pelvis)"), "{e}");
    }
}
