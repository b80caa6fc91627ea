//! A moved motion ([`Moved`]) added to the user's glTF binary as one more animation: the file
//! is otherwise the user's, byte for byte in its JSON values (meshes, materials, textures,
//! skins, node names, other animations), with the animation's keys appended to its binary chunk.
//!
//! Channels: a rotation for every joint of the skin and a translation for each joint whose local
//! translation moves (the hips), one linear key per frame.

use glam::{DMat4, DQuat, DVec3};
use serde_json::{json, Value};

use super::gltf::GltfRig;
use super::transfer::Moved;
use crate::error::{Error, Result};

/// Joint `j`'s world matrix at frame `t` of `moved` (its rest scale kept).
pub fn moved_world(rig: &GltfRig, moved: &Moved, t: usize, j: usize) -> DMat4 {
    moved.change(t, j, rig.rig.joints[j].rest) * rig.rest_world[j]
}

/// `r` in the hemisphere of `previous` (which becomes `r`), so linear blending between
/// consecutive keys takes the short way.
pub(super) fn continuous(previous: &mut DQuat, r: DQuat) -> DQuat {
    let r = if previous.dot(r) < 0.0 { -r } else { r };
    *previous = r;
    r
}

/// The glTF binary of `rig`'s file with `moved` added as the animation `name` (made unique
/// among the file's animations with a ` (2)`, ` (3)` … suffix); `extras` goes into the
/// animation's `extras` unless null.
pub fn write(rig: &GltfRig, moved: &Moved, name: &str, extras: Value) -> Result<Vec<u8>> {
    let n = rig.nodes.len();
    if moved.joints != n {
        return Err(Error::Clip(format!(
            "the motion has {} joints, the rig's skin {n}",
            moved.joints
        )));
    }
    let frames = moved.frames();
    // Local transforms per frame and joint.
    let mut rot = vec![DQuat::IDENTITY; frames * n];
    let mut tra = vec![DVec3::ZERO; frames * n];
    let mut previous = vec![DQuat::IDENTITY; n];
    for t in 0..frames {
        for j in 0..n {
            let parent = match rig.joint_ancestor[j] {
                Some(a) => moved.change(t, a, rig.rig.joints[a].rest) * rig.parent_rest_world[j],
                None => rig.parent_rest_world[j],
            };
            let (_, r, p) =
                (parent.inverse() * moved_world(rig, moved, t, j)).to_scale_rotation_translation();
            rot[t * n + j] = continuous(&mut previous[j], r.normalize());
            tra[t * n + j] = p;
        }
    }
    let size = rig
        .rig
        .joints
        .iter()
        .map(|j| j.rest.length())
        .fold(1e-9, f64::max);
    let moves = |j: usize| {
        (1..frames).any(|t| tra[t * n + j].distance(tra[j]) > 1e-6 * size)
            || rig.rest_world[j]
                .to_scale_rotation_translation()
                .2
                .distance(moved.position[j])
                > 1e-6 * size
    };

    let mut gltf = rig.json.clone();
    let mut bin = rig.bin.clone();
    let obj = gltf
        .as_object_mut()
        .ok_or_else(|| Error::Clip("the glTF JSON is not an object".into()))?;
    if let Some(b0) = obj.get("buffers").and_then(|b| b.get(0)) {
        if b0.get("uri").is_some() {
            return Err(Error::Clip(
                "the file's first buffer is external (a uri), not the GLB binary chunk".into(),
            ));
        }
    }
    let mut views: Vec<Value> = Vec::new();
    let mut accessors: Vec<Value> = Vec::new();
    let view0 = obj
        .get("bufferViews")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    let acc0 = obj
        .get("accessors")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    let mut push = |floats: &[f32], ty: &str, bounds: Option<(f32, f32)>| -> usize {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        let offset = bin.len();
        for f in floats {
            bin.extend_from_slice(&f.to_le_bytes());
        }
        views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": 4 * floats.len()}));
        let width = match ty {
            "SCALAR" => 1,
            "VEC3" => 3,
            _ => 4,
        };
        let mut acc = json!({
            "bufferView": view0 + views.len() - 1,
            "componentType": 5126,
            "count": floats.len() / width,
            "type": ty,
        });
        if let Some((lo, hi)) = bounds {
            acc["min"] = json!([lo]);
            acc["max"] = json!([hi]);
        }
        accessors.push(acc);
        acc0 + accessors.len() - 1
    };
    let times: Vec<f32> = (0..frames).map(|t| (t as f64 / moved.fps) as f32).collect();
    let input = push(&times, "SCALAR", Some((times[0], times[frames - 1])));
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    for j in 0..n {
        let q: Vec<f32> = (0..frames)
            .flat_map(|t| rot[t * n + j].to_array().map(|c| c as f32))
            .collect();
        let out = push(&q, "VEC4", None);
        samplers.push(json!({"input": input, "output": out, "interpolation": "LINEAR"}));
        channels.push(json!({"sampler": samplers.len() - 1,
            "target": {"node": rig.nodes[j], "path": "rotation"}}));
        if moves(j) {
            let p: Vec<f32> = (0..frames)
                .flat_map(|t| tra[t * n + j].to_array().map(|c| c as f32))
                .collect();
            let out = push(&p, "VEC3", None);
            samplers.push(json!({"input": input, "output": out, "interpolation": "LINEAR"}));
            channels.push(json!({"sampler": samplers.len() - 1,
                "target": {"node": rig.nodes[j], "path": "translation"}}));
        }
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let taken: Vec<String> = obj
        .get("animations")
        .and_then(Value::as_array)
        .map(|a| {
            a.iter()
                .filter_map(|x| x.get("name").and_then(Value::as_str).map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    let mut unique = name.to_string();
    let mut k = 2;
    while taken.contains(&unique) {
        unique = format!("{name} ({k})");
        k += 1;
    }
    let mut animation = json!({"name": unique, "channels": channels, "samplers": samplers});
    if !extras.is_null() {
        animation["extras"] = extras;
    }
    let append = |obj: &mut serde_json::Map<String, Value>, key: &str, items: Vec<Value>| {
        let slot = obj.entry(key).or_insert_with(|| Value::Array(Vec::new()));
        if let Some(a) = slot.as_array_mut() {
            a.extend(items);
        }
    };
    append(obj, "bufferViews", views);
    append(obj, "accessors", accessors);
    append(obj, "animations", vec![animation]);
    let buffers = obj.entry("buffers").or_insert_with(|| json!([{}]));
    if let Some(b0) = buffers.get_mut(0) {
        b0["byteLength"] = json!(bin.len());
    }
    let text = serde_json::to_vec(&gltf).map_err(|e| Error::Clip(e.to_string()))?;
    crate::io::glb::container(text, bin)
}
