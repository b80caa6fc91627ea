//! A [`Rig`] from a glTF binary: the first skin's joints, their parents from the nodes'
//! children, and their rest positions from the nodes' translations, rotations and scales
//! composed down from the scene's roots.

use std::path::Path;

use glam::{DMat4, DQuat, DVec3};
use gltf::json;

use super::{Rig, RigJoint};
use crate::error::{Error, Result};

/// The rig in the GLB `bytes` (read from `path`, named in errors).
pub fn read(bytes: &[u8], path: &Path) -> Result<Rig> {
    let (json_bytes, _) = crate::io::glb_read::chunks(bytes, path)?;
    let root = json::Root::from_slice(json_bytes)
        .map_err(|e| Error::invalid(path, format!("bad glTF JSON: {e}")))?;
    let skin = root.skins.first().ok_or_else(|| {
        Error::invalid(
            path,
            "no skin: a rig to animate needs a skinned mesh (glTF `skins`)",
        )
    })?;
    let nodes: Vec<usize> = skin.joints.iter().map(|n| n.value()).collect();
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
    let world = |i: usize| {
        let mut m = local(i);
        let mut at = i;
        let mut hops = 0;
        while let Some(p) = node_parent[at] {
            m = local(p) * m;
            at = p;
            hops += 1;
            if hops > root.nodes.len() {
                break;
            }
        }
        m
    };
    let joints = nodes
        .iter()
        .enumerate()
        .map(|(k, &n)| {
            // The nearest ancestor node that is a joint of the skin.
            let mut p = node_parent[n];
            let parent = loop {
                match p {
                    None => break None,
                    Some(q) => match nodes.iter().position(|&m| m == q) {
                        Some(slot) => break Some(slot),
                        None => p = node_parent[q],
                    },
                }
            };
            RigJoint {
                name: root.nodes[n]
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("joint{k}")),
                parent,
                rest: world(n).transform_point3(DVec3::ZERO),
                end: None,
            }
        })
        .collect();
    Ok(Rig { joints })
}
