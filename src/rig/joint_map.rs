//! A user's joint map (`--joint-map MAP.toml`): body parts named by the character's joint
//! names, overriding the automatic map part by part.
//!
//! ```toml
//! hips = "pelvis"
//! spine = ["spine1", "spine2", "chest"]   # after the hips, up to the chest
//! neck = ["neck1", "neck2"]
//! head = "head"
//! tail = ["tail1", "tail2"]
//! left_front = ["upperarm.L", "forearm.L", "hand.L"]   # upper joint first, paw last
//! right_front = ["upperarm.R", "forearm.R", "hand.R"]
//! left_hind = ["thigh.L", "shin.L", "foot.L", "toe.L"]
//! right_hind = ["thigh.R", "shin.R", "foot.R", "toe.R"]
//! ```
//!
//! Parts left out come from the automatic map; when that fails (an unusual rig), the file must
//! give the hips, spine, head and the four legs.

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use super::map::{self, Leg, Mapping, Side, Told};
use super::Rig;
use crate::error::{Error, Result};

/// The parts a joint map file may name.
pub const PARTS: [&str; 9] = [
    "hips",
    "spine",
    "neck",
    "head",
    "tail",
    "left_front",
    "right_front",
    "left_hind",
    "right_hind",
];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    hips: Option<Spanned<String>>,
    spine: Option<Vec<Spanned<String>>>,
    neck: Option<Vec<Spanned<String>>>,
    head: Option<Spanned<String>>,
    tail: Option<Vec<Spanned<String>>>,
    left_front: Option<Vec<Spanned<String>>>,
    right_front: Option<Vec<Spanned<String>>>,
    left_hind: Option<Vec<Spanned<String>>>,
    right_hind: Option<Vec<Spanned<String>>>,
}

/// The map of `rig` (read from `rig_path`) with the parts the joint map file `path` names put
/// in place of the automatic ones.
pub fn apply(rig: &Rig, rig_path: &Path, path: &Path) -> Result<Mapping> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let file: File = toml::from_str(&text).map_err(|e| {
        let accepted = PARTS.join(", ");
        Error::at(
            path,
            &text,
            e.span().map_or(0, |s| s.start),
            format!("{} (a joint map names body parts: {accepted})", e.message()),
        )
    })?;
    // Every named joint must be in the rig; all missing ones are listed at once.
    let mut missing = Vec::new();
    let mut find = |part: &str, name: &Spanned<String>| {
        let found = rig.joints.iter().position(|j| &j.name == name.get_ref());
        if found.is_none() {
            missing.push((part.to_string(), name.clone()));
        }
        found.unwrap_or(0)
    };
    let one = |part: &str,
               v: &Option<Spanned<String>>,
               find: &mut dyn FnMut(&str, &Spanned<String>) -> usize| {
        v.as_ref().map(|n| find(part, n))
    };
    let many = |part: &str,
                v: &Option<Vec<Spanned<String>>>,
                find: &mut dyn FnMut(&str, &Spanned<String>) -> usize| {
        v.as_ref()
            .map(|ns| ns.iter().map(|n| find(part, n)).collect::<Vec<_>>())
    };
    let hips = one("hips", &file.hips, &mut find);
    let spine = many("spine", &file.spine, &mut find);
    let neck = many("neck", &file.neck, &mut find);
    let head = one("head", &file.head, &mut find);
    let tail = many("tail", &file.tail, &mut find);
    let legs = [
        many("left_front", &file.left_front, &mut find),
        many("right_front", &file.right_front, &mut find),
        many("left_hind", &file.left_hind, &mut find),
        many("right_hind", &file.right_hind, &mut find),
    ];
    if let Some((_, first)) = missing.first() {
        let list: Vec<String> = missing
            .iter()
            .map(|(p, n)| format!("'{}' ({p})", n.get_ref()))
            .collect();
        return Err(Error::at(
            path,
            &text,
            first.span().start,
            format!(
                "{} not in {} (its joints: {})",
                if missing.len() == 1 {
                    format!("joint {} is", list[0])
                } else {
                    format!("joints {} are", list.join(", "))
                },
                rig_path.display(),
                rig.joints
                    .iter()
                    .map(|j| j.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    let empty = |part: &str, v: &Option<Vec<usize>>| match v {
        Some(js) if js.is_empty() => Err(Error::invalid(
            path,
            format!("{part} = []: a spine or leg needs at least one joint"),
        )),
        _ => Ok(()),
    };
    empty("spine", &spine)?;
    for (k, leg) in legs.iter().enumerate() {
        empty(PARTS[5 + k], leg)?;
    }
    let mut m = match map::auto(rig, rig_path) {
        Ok(m) => m,
        Err(auto) => {
            let complete = hips.is_some()
                && spine.is_some()
                && head.is_some()
                && legs.iter().all(Option::is_some);
            if !complete {
                return Err(Error::invalid(
                    path,
                    format!(
                        "the automatic map of {} failed ({auto}), so the joint map must name \
                         hips, spine, head, left_front, right_front, left_hind and right_hind",
                        rig_path.display()
                    ),
                ));
            }
            Mapping {
                hips: 0,
                spine: Vec::new(),
                neck: Vec::new(),
                head: 0,
                tail: Vec::new(),
                legs: Vec::new(),
                unmapped: Vec::new(),
                warnings: Vec::new(),
            }
        }
    };
    if let Some(h) = hips {
        m.hips = h;
    }
    if let Some(s) = spine {
        m.spine = s;
    }
    if let Some(n) = neck {
        m.neck = n;
    }
    if let Some(h) = head {
        m.head = h;
    }
    if let Some(t) = tail {
        m.tail = t;
    }
    let sides = [
        (Side::Left, true),
        (Side::Right, true),
        (Side::Left, false),
        (Side::Right, false),
    ];
    let mut out_legs = Vec::new();
    for (k, leg) in legs.into_iter().enumerate() {
        match leg {
            Some(joints) => {
                let said: Vec<Side> = joints
                    .iter()
                    .filter_map(|&j| map::name_side(&rig.joints[j].name))
                    .collect();
                if said.iter().any(|&s| s != sides[k].0) {
                    m.warnings.push(format!(
                        "the joint map's {} holds joints named for the other side ({})",
                        PARTS[5 + k],
                        joints
                            .iter()
                            .map(|&j| rig.joints[j].name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ));
                }
                out_legs.push(Leg {
                    side: sides[k].0,
                    front: sides[k].1,
                    joints,
                    side_from: Told::Map,
                })
            }
            None => out_legs.push(m.legs[k].clone()),
        }
    }
    m.legs = out_legs;
    check_chains(rig, &m).map_err(|msg| Error::invalid(path, msg))?;
    // What no part holds now.
    let mut held = vec![false; rig.joints.len()];
    for j in m
        .spine
        .iter()
        .chain(&m.neck)
        .chain(&m.tail)
        .chain(m.legs.iter().flat_map(|l| &l.joints))
        .chain([&m.hips, &m.head])
    {
        held[*j] = true;
    }
    m.unmapped = (0..rig.joints.len())
        .filter(|&j| !held[j])
        .map(|j| (j, "not in the joint map's parts: left at rest".to_string()))
        .collect();
    Ok(m)
}

/// Each part must run down the hierarchy: every joint a descendant of the one before, the spine
/// from the hips, the neck and head from the chest.
fn check_chains(rig: &Rig, m: &Mapping) -> std::result::Result<(), String> {
    let name = |j: usize| rig.joints[j].name.as_str();
    let below = |j: usize, above: usize| rig.ancestry(j).contains(&above) && j != above;
    let run = |part: &str, from: usize, js: &[usize]| -> std::result::Result<(), String> {
        let mut prev = from;
        for &j in js {
            if !below(j, prev) {
                return Err(format!(
                    "{part}: '{}' is not below '{}' in the rig's hierarchy",
                    name(j),
                    name(prev)
                ));
            }
            prev = j;
        }
        Ok(())
    };
    run("spine", m.hips, &m.spine)?;
    let chest = m.spine.last().copied().unwrap_or(m.hips);
    let neck_head: Vec<usize> = m.neck.iter().copied().chain([m.head]).collect();
    run("neck and head", chest, &neck_head)?;
    run("tail", m.hips, &m.tail)?;
    for (k, leg) in m.legs.iter().enumerate() {
        run(PARTS[5 + k], leg.joints[0], &leg.joints[1..])?;
    }
    Ok(())
}
