//! Skeleton files: the TOML format under `skeletons/`, and the skeletons built into the binary.
//!
//! ```toml
//! name = "dog-mann"
//! description = "..."
//! units = "m"
//! [[joints]]
//! name = "Hips"
//! offset = [0.0, 0.52, 0.0]
//! [[joints]]
//! name = "Spine"
//! parent = "Hips"
//! offset = [0.0, 0.0, 0.0]
//! end_site = [0.0, 0.1, 0.0]   # leaves only
//! [roles]
//! primal = ["Hips", "LeftFoot", "RightFoot", "Head", "LeftHand", "RightHand", "Spine1"]
//! end_effectors = ["RightFoot", "LeftFoot", "Head", "RightHand", "LeftHand"]
//! ```
//! Joints are listed parents first; `roles` is optional.

use std::path::Path;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::motion::skeleton::{Joint, JointId, Roles, Skeleton, PRIMAL_SLOTS};

/// The skeleton files compiled into the binary: (name, TOML text).
pub const BUILTIN: [(&str, &str); 4] = [
    ("dog-mann", include_str!("../../skeletons/dog-mann.toml")),
    (
        "human-bandai",
        include_str!("../../skeletons/human-bandai.toml"),
    ),
    ("smal35", include_str!("../../skeletons/smal35.toml")),
    ("smpl22", include_str!("../../skeletons/smpl22.toml")),
];

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSkeleton {
    name: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    description: String,
    units: String,
    joints: Vec<FileJoint>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    roles: Option<FileRoles>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileJoint {
    name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    parent: Option<String>,
    offset: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    end_site: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    source_rest: Option<[f64; 4]>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRoles {
    primal: Vec<String>,
    end_effectors: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    across: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    contacts: Vec<String>,
}

/// A skeleton file's contents: the skeleton and its one-line description.
#[derive(Clone, Debug)]
pub struct SkeletonFile {
    /// The checked skeleton, with roles when the file gives them.
    pub skeleton: Skeleton,
    /// One sentence on what the skeleton is.
    pub description: String,
    /// For skeletons re-posed from a capture rig: per joint, the world rotation of the source
    /// rig's joint frame in the pose that is this skeleton's rest (see [`crate::motion::repose`]).
    pub source_rest: Option<Vec<DQuat>>,
}

/// Parses skeleton TOML `text`; `origin` names the file in errors.
pub fn parse(text: &str, origin: &Path) -> Result<SkeletonFile> {
    let file: FileSkeleton = toml::from_str(text).map_err(|e| {
        let line = e.span().map_or(1, |s| {
            text[..s.start.min(text.len())].matches('\n').count() + 1
        });
        Error::parse(origin, line, e.message().to_lowercase())
    })?;
    if file.units != "m" {
        return Err(Error::invalid(
            origin,
            format!("units '{}' are not supported (expected \"m\")", file.units),
        ));
    }
    let mut joints: Vec<Joint> = Vec::with_capacity(file.joints.len());
    let index_of = |joints: &[Joint], name: &str| joints.iter().position(|j| j.name == name);
    for j in &file.joints {
        let parent = match &j.parent {
            None => None,
            Some(p) => Some(JointId(index_of(&joints, p).ok_or_else(|| {
                Error::invalid(
                    origin,
                    format!(
                        "joint '{}' names parent '{p}', which is not listed before it",
                        j.name
                    ),
                )
            })?)),
        };
        joints.push(Joint {
            name: j.name.clone(),
            parent,
            offset: DVec3::from_array(j.offset),
            end_site: j.end_site.map(DVec3::from_array),
        });
    }
    let mut skeleton = Skeleton::new(file.name.clone(), joints)?;
    if let Some(roles) = &file.roles {
        let lookup = |name: &String| {
            skeleton
                .find(name)
                .ok_or_else(|| Error::invalid(origin, format!("role names unknown joint '{name}'")))
        };
        let primal: Vec<JointId> = roles.primal.iter().map(lookup).collect::<Result<_>>()?;
        let primal: [JointId; PRIMAL_SLOTS] = primal.try_into().map_err(|p: Vec<JointId>| {
            Error::invalid(
                origin,
                format!(
                    "roles.primal lists {} joints (expected {PRIMAL_SLOTS})",
                    p.len()
                ),
            )
        })?;
        let end_effectors = roles
            .end_effectors
            .iter()
            .map(lookup)
            .collect::<Result<_>>()?;
        let across = match &roles.across {
            None => None,
            Some(names) => {
                let ids: Vec<JointId> = names.iter().map(lookup).collect::<Result<_>>()?;
                Some(ids.try_into().map_err(|v: Vec<JointId>| {
                    Error::invalid(
                        origin,
                        format!(
                            "roles.across lists {} joints (expected 4: left hip, right hip, left shoulder, right shoulder)",
                            v.len()
                        ),
                    )
                })?)
            }
        };
        let contacts = roles.contacts.iter().map(lookup).collect::<Result<_>>()?;
        skeleton = skeleton.with_roles(Roles {
            primal,
            end_effectors,
            across,
            contacts,
        })?;
    }
    let given = file
        .joints
        .iter()
        .filter(|j| j.source_rest.is_some())
        .count();
    let source_rest = match given {
        0 => None,
        n if n == file.joints.len() => Some(
            file.joints
                .iter()
                .map(|j| {
                    let [w, x, y, z] = j.source_rest.expect("counted");
                    DQuat::from_xyzw(x, y, z, w).normalize()
                })
                .collect(),
        ),
        n => {
            return Err(Error::invalid(
                origin,
                format!(
                    "{n} of {} joints give source_rest (give it for all or none)",
                    file.joints.len()
                ),
            ))
        }
    };
    Ok(SkeletonFile {
        skeleton,
        description: file.description,
        source_rest,
    })
}

/// Reads a skeleton TOML file.
pub fn load(path: &Path) -> Result<SkeletonFile> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text, path)
}

/// A built-in skeleton by name.
pub fn builtin(name: &str) -> Result<SkeletonFile> {
    let (_, text) = BUILTIN.iter().find(|(n, _)| *n == name).ok_or_else(|| {
        let known: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        Error::Argument(format!(
            "unknown skeleton '{name}' (known: {})",
            known.join(", ")
        ))
    })?;
    parse(text, Path::new(&format!("skeletons/{name}.toml")))
}

/// Serialises a skeleton file (lengths rounded to 1e-6 m, rotations to 1e-9).
pub fn to_toml(file: &SkeletonFile) -> String {
    let skeleton = &file.skeleton;
    let round = |v: DVec3| v.to_array().map(|x| (x * 1e6).round() / 1e6 + 0.0);
    let round_q = |q: DQuat| [q.w, q.x, q.y, q.z].map(|x| (x * 1e9).round() / 1e9 + 0.0);
    let joints = skeleton
        .joints()
        .iter()
        .enumerate()
        .map(|(i, j)| FileJoint {
            name: j.name.clone(),
            parent: j.parent.map(|p| skeleton.joint(p).name.clone()),
            offset: round(j.offset),
            end_site: j.end_site.map(round),
            source_rest: file.source_rest.as_ref().map(|r| round_q(r[i])),
        })
        .collect();
    let names = |ids: &[JointId]| {
        ids.iter()
            .map(|&i| skeleton.joint(i).name.clone())
            .collect()
    };
    let file = FileSkeleton {
        name: skeleton.name().to_string(),
        description: file.description.clone(),
        units: "m".into(),
        joints,
        roles: skeleton.roles().map(|r| FileRoles {
            primal: names(&r.primal),
            end_effectors: names(&r.end_effectors),
            across: r.across.map(|a| names(&a)),
            contacts: names(&r.contacts),
        }),
    };
    toml::to_string(&file).expect("skeleton files always serialise")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses_with_roles() {
        for (name, _) in BUILTIN {
            let file = builtin(name).unwrap();
            assert_eq!(file.skeleton.name(), name);
            assert!(file.skeleton.roles().is_some(), "{name} has no roles");
        }
    }

    #[test]
    fn round_trips_through_toml() {
        let file = builtin("dog-mann").unwrap();
        let text = to_toml(&file);
        let back = parse(&text, Path::new("x.toml")).unwrap();
        assert_eq!(back.skeleton, file.skeleton);
    }

    #[test]
    fn unknown_parent_is_an_error() {
        let text = "name = \"s\"\nunits = \"m\"\n[[joints]]\nname = \"a\"\noffset = [0,0,0]\n\
                    [[joints]]\nname = \"b\"\nparent = \"zz\"\noffset = [0,1,0]\n";
        let err = parse(text, Path::new("s.toml")).unwrap_err().to_string();
        assert!(err.contains("names parent 'zz'"), "{err}");
    }
}
