//! A [`Rig`] from a glTF binary: the first skin's joints, their parents from the nodes'
//! children, and their rest transforms from the nodes' translations, rotations and scales
//! composed down from the scene's roots. [`GltfRig`] keeps what writing an animation back into
//! the same file needs ([`super::gltf_write`]).

use std::path::Path;

use glam::{DMat4, DQuat, DVec3};
use gltf::json;

use super::{Rig, RigJoint};
use crate::error::{Error, Result};

/// A rig read from a glTF binary, with the file itself.
#[derive(Clone, Debug)]
pub struct GltfRig {
    /// The skin's joints in skin order.
    pub rig: Rig,
    /// Each joint's node index.
    pub nodes: Vec<usize>,
    /// Each joint's rest world matrix (the file's units).
    pub rest_world: Vec<DMat4>,
    /// Each joint's node parent's rest world matrix (identity for a scene root).
    pub parent_rest_world: Vec<DMat4>,
    /// Each joint's nearest ancestor among the skin's joints, through nodes outside the skin
    /// (`None` for the skin's root): the same as the rig joint's parent.
    pub joint_ancestor: Vec<Option<usize>>,
    /// The glTF JSON, unchanged, as a generic value (so nothing the `gltf` crate does not model
    /// is lost when it is written back).
    pub json: serde_json::Value,
    /// The binary chunk.
    pub bin: Vec<u8>,
}

/// The rig in the GLB `bytes` (read from `path`, named in errors).
pub fn read(bytes: &[u8], path: &Path) -> Result<Rig> {
    Ok(read_full(bytes, path)?.rig)
}

/// The rig in the GLB `bytes` with the file's JSON and binary chunk (read from `path`, named in
/// errors).
pub fn read_full(bytes: &[u8], path: &Path) -> Result<GltfRig> {
    let (json_bytes, bin) = crate::io::glb_read::chunks(bytes, path)?;
    let root = json::Root::from_slice(json_bytes)
        .map_err(|e| Error::invalid(path, format!("bad glTF JSON: {e}")))?;
    let value: serde_json::Value = serde_json::from_slice(json_bytes)
        .map_err(|e| Error::invalid(path, format!("bad glTF JSON: {e}")))?;
    let skin = root.skins.first().ok_or_else(|| {
        Error::invalid(
            path,
            "no skin: a rig to animate needs a skinned mesh (glTF `skins`)",
        )
    })?;
    let nodes: Vec<usize> = skin.joints.iter().map(|n| n.value()).collect();
    if let Some(&bad) = nodes.iter().find(|&&n| n >= root.nodes.len()) {
        return Err(Error::invalid(
            path,
            format!(
                "the skin names node {bad}, but the file has {}",
                root.nodes.len()
            ),
        ));
    }
    // Every node's parent, to compose world transforms through nodes outside the skin too.
    let mut node_parent = vec![None; root.nodes.len()];
    for (i, n) in root.nodes.iter().enumerate() {
        for c in n.children.iter().flatten() {
            if let Some(slot) = node_parent.get_mut(c.value()) {
                *slot = Some(i);
            }
        }
    }
    let local = |i: usize| {
        let n = &root.nodes[i];
        if let Some(m) = n.matrix {
            return DMat4::from_cols_array(&m.map(f64::from));
        }
        let t = n.translation.unwrap_or([0.0; 3]).map(f64::from);
        let r = n
            .rotation
            .map_or([0.0, 0.0, 0.0, 1.0], |r| r.0)
            .map(f64::from);
        let s = n.scale.unwrap_or([1.0; 3]).map(f64::from);
        DMat4::from_scale_rotation_translation(
            DVec3::from(s),
            DQuat::from_xyzw(r[0], r[1], r[2], r[3]).normalize(),
            DVec3::from(t),
        )
    };
    let world = |i: Option<usize>| {
        let mut m = DMat4::IDENTITY;
        let mut at = i;
        let mut hops = 0;
        while let Some(p) = at {
            m = local(p) * m;
            at = node_parent[p];
            hops += 1;
            if hops > root.nodes.len() {
                break;
            }
        }
        m
    };
    let joint_ancestor: Vec<Option<usize>> = nodes
        .iter()
        .map(|&n| {
            let mut p = node_parent[n];
            loop {
                match p {
                    None => break None,
                    Some(q) => match nodes.iter().position(|&m| m == q) {
                        Some(slot) => break Some(slot),
                        None => p = node_parent[q],
                    },
                }
            }
        })
        .collect();
    let rest_world: Vec<DMat4> = nodes.iter().map(|&n| world(Some(n))).collect();
    let joints = nodes
        .iter()
        .enumerate()
        .map(|(k, &n)| {
            let (_, rotation, translation) = rest_world[k].to_scale_rotation_translation();
            RigJoint {
                name: root.nodes[n]
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("joint{k}")),
                parent: joint_ancestor[k],
                rest: translation,
                rest_rotation: rotation.normalize(),
                end: None,
            }
        })
        .collect();
    Ok(GltfRig {
        rig: Rig { joints },
        parent_rest_world: nodes.iter().map(|&n| world(node_parent[n])).collect(),
        rest_world,
        nodes,
        joint_ancestor,
        json: value,
        bin: bin.to_vec(),
    })
}

impl GltfRig {
    /// The values of accessor `index` as numbers, `count × width` (width 1 for SCALAR, 2–4 for
    /// VEC2–VEC4, 16 for MAT4, column-major), normalised integers mapped to 0..1 as the glTF spec says; sparse accessors
    /// are refused. `path` names the file in errors.
    pub fn accessor(&self, index: usize, path: &Path) -> Result<(Vec<f64>, usize)> {
        let bad = |m: String| Error::invalid(path, format!("accessor {index}: {m}"));
        let acc = &self.json["accessors"][index];
        if acc.is_null() {
            return Err(bad("missing".into()));
        }
        if acc.get("sparse").is_some() {
            return Err(bad("sparse accessors are not read".into()));
        }
        let width = match acc["type"].as_str() {
            Some("SCALAR") => 1,
            Some("VEC2") => 2,
            Some("VEC3") => 3,
            Some("VEC4") => 4,
            Some("MAT4") => 16,
            other => return Err(bad(format!("type {other:?} is not read"))),
        };
        let count = acc["count"].as_u64().unwrap_or(0) as usize;
        let (size, kind) = match acc["componentType"].as_u64() {
            Some(5121) => (1, 'B'),
            Some(5123) => (2, 'H'),
            Some(5125) => (4, 'I'),
            Some(5126) => (4, 'f'),
            other => return Err(bad(format!("component type {other:?} is not read"))),
        };
        let normalized = acc["normalized"].as_bool().unwrap_or(false);
        let view =
            &self.json["bufferViews"][acc["bufferView"].as_u64().unwrap_or(u64::MAX) as usize];
        if view.is_null() {
            return Err(bad("no buffer view".into()));
        }
        if view["buffer"].as_u64().unwrap_or(0) != 0 {
            return Err(bad("data outside the GLB binary chunk".into()));
        }
        let start = view["byteOffset"].as_u64().unwrap_or(0) as usize
            + acc["byteOffset"].as_u64().unwrap_or(0) as usize;
        let stride = view["byteStride"]
            .as_u64()
            .map_or(size * width, |s| s as usize);
        let mut out = Vec::with_capacity(count * width);
        for i in 0..count {
            for k in 0..width {
                let at = start + i * stride + k * size;
                let b = self
                    .bin
                    .get(at..at + size)
                    .ok_or_else(|| bad("reads past the binary chunk".into()))?;
                let v = match kind {
                    'B' => f64::from(b[0]) / if normalized { 255.0 } else { 1.0 },
                    'H' => {
                        f64::from(u16::from_le_bytes([b[0], b[1]]))
                            / if normalized { 65535.0 } else { 1.0 }
                    }
                    'I' => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                    _ => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                };
                out.push(v);
            }
        }
        Ok((out, width))
    }
}
