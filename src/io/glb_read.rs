//! Reading a glTF binary back into a [`Skeleton`] and [`Clip`]: the skin's joints (names, parents
//! from the nodes' children, rest offsets from their translations) and the first animation's
//! rotation and translation samplers, one key per frame as omg's writer lays them out
//! ([`super::glb`]). Rest rotations, scales and non-linear interpolation are refused with a
//! message, not guessed; end sites are not stored in glTF, so leaves get the default one.

use std::path::Path;

use glam::{DQuat, DVec3};
use gltf::json;

use crate::error::{Error, Result};
use crate::motion::skeleton::{Joint, JointId};
use crate::motion::{Clip, Skeleton};

/// The JSON and binary chunks of a GLB container.
pub(crate) fn chunks<'a>(bytes: &'a [u8], path: &Path) -> Result<(&'a [u8], &'a [u8])> {
    let bad = |m: &str| Error::invalid(path, format!("not a glTF binary: {m}"));
    let u32_at = |i: usize| -> Result<usize> {
        bytes
            .get(i..i + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
            .ok_or_else(|| bad("truncated"))
    };
    if bytes.get(..4) != Some(b"glTF") || u32_at(4)? != 2 {
        return Err(bad("no 'glTF' version 2 header"));
    }
    let json_len = u32_at(12)?;
    if bytes.get(16..20) != Some(b"JSON") {
        return Err(bad("the first chunk is not JSON"));
    }
    let json = bytes
        .get(20..20 + json_len)
        .ok_or_else(|| bad("truncated JSON chunk"))?;
    let at = 20 + json_len;
    let bin = match bytes.get(at + 4..at + 8) {
        Some(b"BIN\0") => {
            let n = u32_at(at)?;
            bytes
                .get(at + 8..at + 8 + n)
                .ok_or_else(|| bad("truncated BIN chunk"))?
        }
        _ => &[],
    };
    Ok((json, bin))
}

/// The floats of accessor `index` (`width` per element) from `bin`.
fn floats(
    root: &json::Root,
    bin: &[u8],
    index: usize,
    width: usize,
    path: &Path,
) -> Result<Vec<f32>> {
    let bad = |m: String| Error::invalid(path, m);
    let acc = root
        .accessors
        .get(index)
        .ok_or_else(|| bad(format!("no accessor {index}")))?;
    let view = acc
        .buffer_view
        .and_then(|v| root.buffer_views.get(v.value()))
        .ok_or_else(|| bad(format!("accessor {index} has no buffer view")))?;
    let count = acc.count.0 as usize;
    let start =
        view.byte_offset.map_or(0, |o| o.0 as usize) + acc.byte_offset.map_or(0, |o| o.0 as usize);
    let stride = view.byte_stride.map_or(4 * width, |s| s.0);
    let mut out = Vec::with_capacity(count * width);
    for i in 0..count {
        for k in 0..width {
            let at = start + i * stride + 4 * k;
            let b = bin
                .get(at..at + 4)
                .ok_or_else(|| bad(format!("accessor {index} reads past the binary chunk")))?;
            out.push(f32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        }
    }
    Ok(out)
}

/// The skeleton and clip in the GLB `bytes` (read from `path`, named in errors).
pub fn read(bytes: &[u8], path: &Path) -> Result<(Skeleton, Clip)> {
    let (json_bytes, bin) = chunks(bytes, path)?;
    let root = json::Root::from_slice(json_bytes)
        .map_err(|e| Error::invalid(path, format!("bad glTF JSON: {e}")))?;
    let bad = |m: String| Error::invalid(path, m);
    let skin = root
        .skins
        .first()
        .ok_or_else(|| bad("no skin (expected a skinned skeleton)".into()))?;
    let nodes: Vec<usize> = skin.joints.iter().map(|n| n.value()).collect();
    let slot = |node: usize| nodes.iter().position(|&n| n == node);
    let mut parents: Vec<Option<JointId>> = vec![None; nodes.len()];
    for (j, &n) in nodes.iter().enumerate() {
        for c in root.nodes[n].children.iter().flatten() {
            if let Some(k) = slot(c.value()) {
                parents[k] = Some(JointId(j));
            }
        }
    }
    let mut joints = Vec::with_capacity(nodes.len());
    for (j, &n) in nodes.iter().enumerate() {
        let node = &root.nodes[n];
        if node.rotation.is_some_and(|r| r.0 != [0.0, 0.0, 0.0, 1.0])
            || node.scale.is_some_and(|s| s != [1.0; 3])
        {
            return Err(bad(format!(
                "joint node '{}' has a rest rotation or scale (only rest translations are read)",
                node.name.as_deref().unwrap_or("?")
            )));
        }
        let t = node.translation.unwrap_or([0.0; 3]);
        joints.push(Joint {
            name: node.name.clone().unwrap_or_else(|| format!("joint{j}")),
            parent: parents[j],
            offset: DVec3::new(t[0] as f64, t[1] as f64, t[2] as f64),
            end_site: None,
        });
    }
    let skeleton = Skeleton::new("glb", joints)?;
    let anim = root
        .animations
        .first()
        .ok_or_else(|| bad("no animation".into()))?;
    let n = nodes.len();
    let (mut frames, mut fps) = (0usize, 0.0);
    let mut rotations: Vec<Option<Vec<f32>>> = vec![None; n];
    let mut root_track: Option<Vec<f32>> = None;
    for ch in &anim.channels {
        let Some(j) = slot(ch.target.node.value()) else {
            continue;
        };
        let sampler = &anim.samplers[ch.sampler.value()];
        if sampler.interpolation
            != json::validation::Checked::Valid(json::animation::Interpolation::Linear)
        {
            return Err(bad("only LINEAR animation samplers are read".into()));
        }
        let times = floats(&root, bin, sampler.input.value(), 1, path)?;
        frames = frames.max(times.len());
        if times.len() > 1 {
            fps = 1.0 / (times[1] - times[0]) as f64;
        }
        match ch.target.path {
            json::validation::Checked::Valid(json::animation::Property::Rotation) => {
                rotations[j] = Some(floats(&root, bin, sampler.output.value(), 4, path)?);
            }
            json::validation::Checked::Valid(json::animation::Property::Translation) if j == 0 => {
                root_track = Some(floats(&root, bin, sampler.output.value(), 3, path)?);
            }
            _ => {}
        }
    }
    if frames == 0 {
        return Err(bad("the animation has no keys".into()));
    }
    let fps = if fps.is_finite() && fps > 0.0 {
        (fps * 1000.0).round() / 1000.0
    } else {
        30.0
    };
    let offset = skeleton.joints()[0].offset;
    let root_pos = (0..frames)
        .map(|f| match &root_track {
            Some(t) if t.len() >= 3 * (f + 1) => {
                DVec3::new(t[3 * f] as f64, t[3 * f + 1] as f64, t[3 * f + 2] as f64)
            }
            _ => offset,
        })
        .collect();
    let mut quats = Vec::with_capacity(frames * n);
    for f in 0..frames {
        for r in &rotations {
            quats.push(match r {
                Some(r) if r.len() >= 4 * (f + 1) => {
                    let q = &r[4 * f..4 * f + 4];
                    DQuat::from_xyzw(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64).normalize()
                }
                _ => DQuat::IDENTITY,
            });
        }
    }
    let clip = Clip::new(fps, n, root_pos, quats)?;
    Ok((skeleton, clip))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::{round_trip, Format};

    #[test]
    fn a_written_glb_reads_back_to_the_same_poses() {
        let (worst, s, c) = round_trip("fox", Format::Glb, |b| read(b, Path::new("x.glb")));
        assert!(worst < 1e-5, "{worst} m");
        assert_eq!((c.frames(), c.fps(), s.len()), (12, 24.0, 21));
        assert!(read(b"glTF\x01\0\0\0", Path::new("x.glb")).is_err());
    }
}
