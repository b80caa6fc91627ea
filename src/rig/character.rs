//! A user's character read from disk, mapped, and a motion retargeted onto it: the one call
//! `omg retarget` and `omg generate --rig` make.

use std::path::{Path, PathBuf};

use glam::DVec3;
use serde_json::Value;

use super::fidelity::{self, Fidelity};
use super::gltf::GltfRig;
use super::map::{self, Mapping};
use super::transfer::{self, Moved, Source};
use super::Rig;
use crate::error::{Error, Result};
use crate::motion::{fk, Clip, Skeleton};

/// `target` as a path from the folder of `from` (a file), `/`-separated; absolute when the two
/// share no root.
fn relative(target: &Path, from: &Path) -> String {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (t, f) = (abs(target), abs(from.parent().unwrap_or(Path::new("."))));
    let (tc, fc): (Vec<_>, Vec<_>) = (t.components().collect(), f.components().collect());
    let common = tc.iter().zip(&fc).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return t.display().to_string();
    }
    let mut parts: Vec<String> = vec!["..".into(); fc.len() - common];
    parts.extend(
        tc[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    if parts.first().is_none_or(|p| p != "..") {
        parts.insert(0, ".".into());
    }
    parts.join("/")
}

/// What a character file holds.
#[derive(Clone, Debug)]
pub enum Body {
    /// A glTF binary (or a `.gltf` packed into one): the skin's rig and the file, written back
    /// with the animation added.
    Glb(Box<GltfRig>),
    /// A BVH: its skeleton in the first frame (no mesh).
    Bvh(Rig),
    /// A USD character: its skeleton; the output is a layer over the user's file.
    Usd(Box<super::usd_rig::UsdRig>),
}

/// A character: its file, its rig and the joint map.
#[derive(Clone, Debug)]
pub struct Character {
    /// Where it was read from.
    pub path: PathBuf,
    /// The file's contents.
    pub body: Body,
    /// Its body parts.
    pub map: Mapping,
}

impl Character {
    /// Reads and maps the character in `path` (`.glb`, `.gltf` or `.bvh`).
    pub fn load(path: &Path) -> Result<Character> {
        Character::load_with(path, None)
    }

    /// Reads the character in `path` and maps it, the parts `joint_map` names (a TOML file,
    /// [`super::joint_map`]) in place of the automatic ones.
    pub fn load_with(path: &Path, joint_map: Option<&Path>) -> Result<Character> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        let body = match ext.as_str() {
            "glb" => {
                let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
                Body::Glb(Box::new(super::gltf::read_full(&bytes, path)?))
            }
            "gltf" => {
                let bytes = super::gltf_pack::pack(path)?;
                Body::Glb(Box::new(super::gltf::read_full(&bytes, path)?))
            }
            "usda" | "usd" | "usdc" => Body::Usd(Box::new(super::usd_rig::read(path)?)),
            "bvh" => {
                // A BVH's offsets need not be a standing pose; its first frame is the one to map.
                let file = crate::io::bvh::read(path, crate::io::bvh::ReadOptions::default())?;
                let mut first = Vec::new();
                fk::pose_world(&file.skeleton, &file.clip, 0, &mut first);
                Body::Bvh(Rig::from_pose(&file.skeleton, &first))
            }
            _ => {
                return Err(Error::invalid(
                    path,
                    format!(
                        "a character is read from a .glb, .gltf, .usda, .usd, .usdc or .bvh file, \
                         not '.{ext}'"
                    ),
                ))
            }
        };
        let rig = match &body {
            Body::Glb(g) => &g.rig,
            Body::Bvh(r) => r,
            Body::Usd(u) => &u.rig,
        };
        let map = match joint_map {
            Some(file) => super::joint_map::apply(rig, path, file)?,
            None => map::auto(rig, path)?,
        };
        Ok(Character {
            path: path.to_path_buf(),
            body,
            map,
        })
    }

    /// The rig.
    pub fn rig(&self) -> &Rig {
        match &self.body {
            Body::Glb(g) => &g.rig,
            Body::Bvh(r) => r,
            Body::Usd(u) => &u.rig,
        }
    }

    /// The rig's standing height: its highest rest joint over its lowest (the file's units).
    pub fn height(&self) -> f64 {
        let ys = self.rig().joints.iter().map(|j| j.rest.y);
        ys.clone().fold(f64::NEG_INFINITY, f64::max) - ys.fold(f64::INFINITY, f64::min)
    }

    /// `clip` on `skeleton` (omg's or any quadruped motion read from `source`, named in
    /// errors) moved onto this character, with how closely it follows.
    pub fn retarget(
        &self,
        skeleton: &Skeleton,
        clip: &Clip,
        source: &Path,
    ) -> Result<(Moved, Fidelity)> {
        clip.check_fits(skeleton)?;
        // The source's standing pose: its rest (omg's skeletons stand at rest), else, for a
        // capture whose offsets are not a standing pose, its first frame.
        let mut rest = Rig::from_pose(skeleton, &fk::rest_world(skeleton));
        let src_map = match map::auto(&rest, source) {
            Ok(m) => m,
            Err(at_rest) => {
                let mut first = Vec::new();
                fk::pose_world(skeleton, clip, 0, &mut first);
                rest = Rig::from_pose(skeleton, &first);
                map::auto(&rest, source).map_err(|_| at_rest)?
            }
        };
        let positions: Vec<DVec3> = fk::positions(skeleton, clip);
        let src = Source {
            rig: &rest,
            map: &src_map,
            positions: &positions,
            fps: clip.fps(),
        };
        let moved = transfer::transfer(&src, self.rig(), &self.map, &self.path)?;
        let fidelity = fidelity::measure(&src, &moved, self.rig(), &self.map);
        Ok((moved, fidelity))
    }

    /// The glTF binary of the character's own file with `moved` added as animation `name`.
    pub fn glb(&self, moved: &Moved, name: &str, extras: Value) -> Result<Vec<u8>> {
        match &self.body {
            Body::Glb(g) => super::gltf_write::write(g, moved, name, extras),
            Body::Bvh(_) | Body::Usd(_) => Err(Error::invalid(
                &self.path,
                "a .glb is written for a glTF character only (this one is not: ask for usda or bvh)",
            )),
        }
    }

    /// The USDA text of `moved` on the character's skeleton and skinned meshes (UsdSkel), to be
    /// written to `out` (a USD character's output sublayers its file by a path relative to it).
    pub fn usda(&self, moved: &Moved, name: &str, out: &Path) -> Result<String> {
        match &self.body {
            Body::Glb(g) => super::usd_write::write(g, moved, name, &self.path),
            Body::Usd(u) => super::usd_rig::write(u, moved, name, &relative(&self.path, out)),
            Body::Bvh(_) => Err(Error::invalid(
                &self.path,
                "a BVH character has no mesh to write USD of: give the character as a .glb",
            )),
        }
    }

    /// Per paw joint (by name), the runs of frames `[first, last]` in which it is planted:
    /// contact curves for game engines and clean-up tools (written into the .glb animation's
    /// `extras.omg.contacts`).
    pub fn contacts(&self, moved: &Moved) -> Value {
        let mut out = serde_json::Map::new();
        for (k, leg) in self.map.legs.iter().enumerate() {
            let paw = *leg.joints.last().expect("a leg has joints");
            let runs: Vec<[usize; 2]> =
                moved.contacts(k).into_iter().map(|(a, b)| [a, b]).collect();
            out.insert(self.rig().joints[paw].name.clone(), serde_json::json!(runs));
        }
        Value::Object(out)
    }

    /// The BVH text of `moved` on the character's skeleton.
    pub fn bvh(&self, moved: &Moved, name: &str) -> Result<String> {
        let (skeleton, clip) = super::bvh::skeleton_and_clip(self.rig(), moved, name)?;
        Ok(crate::io::bvh::write(
            &skeleton,
            &clip,
            crate::io::bvh::WriteOptions::default(),
        ))
    }
}
