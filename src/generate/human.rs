//! A user's own human motion (`--human-motion`): a BVH on a common human rig or a HumanML3D-style
//! joint-position array, turned into a canonical clip on the checkpoint's human skeleton.
//!
//! Source joints are matched to the checkpoint skeleton's joints by name: built-in maps for the
//! Bandai, CMU, Mixamo and SMPL namings (found by the names present), or a user's TOML map
//! (`OurJoint = "TheirJoint"`). The matched world positions are scaled by the ratio of leg lengths
//! and fitted with inverse kinematics, so any rest pose and bone lengths work.

use std::collections::BTreeMap;
use std::path::Path;

use glam::DVec3;

use crate::data::canonical;
use crate::error::{Error, Result};
use crate::io::{bvh, npy};
use crate::motion::{fk, ik, Clip, Skeleton};

/// The checkpoint human skeleton's joints (the Bandai names) and their names on other rigs:
/// `(ours, cmu, mixamo, smpl)`.
const RIGS: [(&str, &str, &str, &str); 21] = [
    ("Hips", "Hips", "Hips", "pelvis"),
    ("Spine", "Spine", "Spine", "spine1"),
    ("Chest", "Spine1", "Spine2", "spine3"),
    ("Neck", "Neck", "Neck", "neck"),
    ("Head", "Head", "Head", "head"),
    ("Shoulder_L", "LeftShoulder", "LeftShoulder", "left_collar"),
    ("UpperArm_L", "LeftArm", "LeftArm", "left_shoulder"),
    ("LowerArm_L", "LeftForeArm", "LeftForeArm", "left_elbow"),
    ("Hand_L", "LeftHand", "LeftHand", "left_wrist"),
    (
        "Shoulder_R",
        "RightShoulder",
        "RightShoulder",
        "right_collar",
    ),
    ("UpperArm_R", "RightArm", "RightArm", "right_shoulder"),
    ("LowerArm_R", "RightForeArm", "RightForeArm", "right_elbow"),
    ("Hand_R", "RightHand", "RightHand", "right_wrist"),
    ("UpperLeg_L", "LeftUpLeg", "LeftUpLeg", "left_hip"),
    ("LowerLeg_L", "LeftLeg", "LeftLeg", "left_knee"),
    ("Foot_L", "LeftFoot", "LeftFoot", "left_ankle"),
    ("Toes_L", "LeftToeBase", "LeftToeBase", "left_foot"),
    ("UpperLeg_R", "RightUpLeg", "RightUpLeg", "right_hip"),
    ("LowerLeg_R", "RightLeg", "RightLeg", "right_knee"),
    ("Foot_R", "RightFoot", "RightFoot", "right_ankle"),
    ("Toes_R", "RightToeBase", "RightToeBase", "right_foot"),
];

/// The 22 joints of a HumanML3D / SMPL position array, in index order.
pub const SMPL22: [&str; 22] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
];

/// Frame rate assumed for `.npy` position arrays (HumanML3D's).
pub const NPY_FPS: f64 = 20.0;

/// A source name without a namespace prefix (`mixamorig:Hips` → `Hips`).
fn bare(name: &str) -> &str {
    name.rsplit(':').next().unwrap_or(name)
}

/// The name map (ours → theirs) for a source rig with joint `names`: `custom` if given, else the
/// built-in rig that matches every one of our joints.
fn name_map(
    target: &Skeleton,
    names: &[String],
    custom: Option<&BTreeMap<String, String>>,
    origin: &Path,
) -> Result<Vec<usize>> {
    let find = |n: &str| names.iter().position(|m| m == n || bare(m) == n);
    let mut tried = Vec::new();
    let mut maps: Vec<(&str, Vec<(String, String)>)> = Vec::new();
    if let Some(custom) = custom {
        for k in custom.keys() {
            if target.find(k).is_none() {
                let ours: Vec<&str> = target.joints().iter().map(|j| j.name.as_str()).collect();
                return Err(Error::Argument(format!(
                    "joint map names '{k}', which is not a joint of the human skeleton (joints: {})",
                    ours.join(", ")
                )));
            }
        }
        maps.push((
            "custom",
            custom.iter().map(|(a, b)| (a.clone(), b.clone())).collect(),
        ));
    } else {
        for (column, rig) in ["Bandai", "CMU", "Mixamo", "SMPL"].into_iter().enumerate() {
            let pairs = RIGS
                .iter()
                .map(|r| {
                    let theirs = [r.0, r.1, r.2, r.3][column];
                    (r.0.to_string(), theirs.to_string())
                })
                .collect();
            maps.push((rig, pairs));
        }
    }
    for (rig, pairs) in &maps {
        let lookup: BTreeMap<&str, &str> = pairs
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_str()))
            .collect();
        let mut missing = Vec::new();
        let mut out = Vec::new();
        for j in target.joints() {
            match lookup.get(j.name.as_str()).and_then(|n| find(n)) {
                Some(i) => out.push(i),
                None => missing.push(
                    lookup
                        .get(j.name.as_str())
                        .map_or(format!("{} (not in the map)", j.name), |n| n.to_string()),
                ),
            }
        }
        if missing.is_empty() {
            return Ok(out);
        }
        tried.push(format!(
            "{rig}: missing {}",
            missing
                .iter()
                .take(4)
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Err(Error::invalid(
        origin,
        format!(
            "its joints match none of the known human rigs ({}); give a joint map with \
             --joint-map FILE.toml (lines `OurJoint = \"TheirJoint\"` for the joints {})",
            tried.join("; "),
            target
                .joints()
                .iter()
                .map(|j| j.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    ))
}

/// Reads a joint map file: `OurJoint = "TheirJoint"` per line.
pub fn read_joint_map(path: &Path) -> Result<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    toml::from_str(&text).map_err(|e: toml::de::Error| {
        let line = e
            .span()
            .map_or(1, |s| text[..s.start].matches('\n').count() + 1);
        Error::parse(
            path,
            line,
            format!(
                "{} (expected lines `OurJoint = \"TheirJoint\"`)",
                e.message().to_lowercase()
            ),
        )
    })
}

/// Sum of the leg bone lengths (hip → knee → ankle, both sides) of positions `p` indexed by our
/// joints.
fn leg_length(target: &Skeleton, p: &[DVec3]) -> f64 {
    let pick = |n: &str| target.find(n).map(|j| p[j.0]);
    let chain = |a: &str, b: &str, c: &str| match (pick(a), pick(b), pick(c)) {
        (Some(a), Some(b), Some(c)) => a.distance(b) + b.distance(c),
        _ => 0.0,
    };
    chain("UpperLeg_L", "LowerLeg_L", "Foot_L") + chain("UpperLeg_R", "LowerLeg_R", "Foot_R")
}

/// The canonical 20 fps clip on `target` of a human motion file (`.bvh`, or `.npy` of shape
/// `(T, 22, 3)` in SMPL order, metres, Y up, 20 fps).
pub fn load(
    path: &Path,
    target: &Skeleton,
    joint_map: Option<&BTreeMap<String, String>>,
) -> Result<Clip> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let (names, rest, positions, fps): (Vec<String>, Vec<DVec3>, Vec<DVec3>, f64) =
        match ext.as_deref() {
            Some("bvh") => {
                let options = bvh::ReadOptions {
                    keep_translations: true,
                };
                let file = bvh::read(path, options)?;
                let s = &file.skeleton;
                let names = s.joints().iter().map(|j| j.name.clone()).collect();
                (
                    names,
                    s.rest_positions(),
                    fk::positions(s, &file.clip),
                    file.clip.fps(),
                )
            }
            Some("npy") => {
                let (shape, values) = npy::read_f64(path)?;
                if shape.len() != 3 || shape[1] != 22 || shape[2] != 3 || shape[0] == 0 {
                    return Err(Error::invalid(
                        path,
                        format!(
                            "array of shape {shape:?}; expected (T, 22, 3): frames × SMPL joints × \
                             xyz in metres, as HumanML3D, MDM, MoMask and T2M-GPT write"
                        ),
                    ));
                }
                let p: Vec<DVec3> = values
                    .chunks_exact(3)
                    .map(|c| DVec3::new(c[0], c[1], c[2]))
                    .collect();
                let names = SMPL22.iter().map(|s| s.to_string()).collect();
                (names, p[..22].to_vec(), p, NPY_FPS)
            }
            _ => {
                return Err(Error::invalid(
                    path,
                    "unknown human motion format (expected .bvh or .npy)",
                ))
            }
        };
    let n = names.len();
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::invalid(
            path,
            format!(
                "frame {} joint '{}' has a position that is not a finite number",
                i / n.max(1),
                names[i % n.max(1)]
            ),
        ));
    }
    let map = name_map(target, &names, joint_map, path)?;
    let ours_rest: Vec<DVec3> = map.iter().map(|&i| rest[i]).collect();
    let their_legs = leg_length(target, &ours_rest);
    let our_legs = leg_length(target, &target.rest_positions());
    if their_legs < 1e-9 {
        return Err(Error::invalid(
            path,
            "the first frame's legs have no length (cannot scale it to the human skeleton)",
        ));
    }
    let scale = our_legs / their_legs;
    let mapped: Vec<DVec3> = positions
        .chunks_exact(n)
        .flat_map(|frame| map.iter().map(|&i| frame[i] * scale))
        .collect();
    let clip = ik::clip_from_positions(target, &mapped, fps)
        .map_err(|e| Error::invalid(path, e.to_string()))?;
    canonical::canonicalize(target, &clip).map_err(|e| Error::invalid(path, e.to_string()))
}
