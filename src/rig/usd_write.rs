//! A moved motion on the user's character as USD ASCII (UsdSkel): the character's skeleton, its
//! skinned meshes (every primitive of every mesh node bound to the first skin: points, normals,
//! UVs, joint indices and weights, four per vertex) with a preview material from each glTF
//! material's base colour factor, and the animation bound to the skeleton.
//!
//! `bindTransforms` are the inverses of the skin's inverse bind matrices and the meshes'
//! `geomBindTransform` the identity (glTF skins its vertices in the bind pose's world space);
//! joints are written parents first, non-joint nodes above a joint baked into its transforms.
//! Frame `i` is time code `i + 1`, as in omg's own USD ([`crate::io::usda`]). Textures are not
//! written (the .glb keeps them).

use std::fmt::Write as _;
use std::path::Path;

use glam::{DMat4, DQuat, DVec3};

use super::gltf::GltfRig;
use super::gltf_write::{continuous, moved_world};
use super::transfer::Moved;
use crate::error::{Error, Result};
use crate::io::usda::{matrix, num32 as num, prim_name};

fn tuple(out: &mut String, vs: &[f64]) {
    out.push('(');
    for (i, v) in vs.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        num(out, *v);
    }
    out.push(')');
}

/// Appends `items` as a USD array, each by `item`.
pub(super) fn list<T>(out: &mut String, items: &[T], mut item: impl FnMut(&mut String, &T)) {
    out.push('[');
    for (i, x) in items.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        item(out, x);
    }
    out.push(']');
}

/// Per frame `t < frames`, the (translation, rotation, scale) of each joint of `order` from its
/// local matrix `local(t, j)`, rotations kept continuous from frame to frame.
pub(super) fn keys(
    frames: usize,
    order: &[usize],
    local: impl Fn(usize, usize) -> DMat4,
) -> Vec<Vec<(DVec3, DQuat, DVec3)>> {
    let mut previous = vec![DQuat::IDENTITY; order.len()];
    (0..frames)
        .map(|t| {
            order
                .iter()
                .zip(&mut previous)
                .map(|(&j, prev)| {
                    let (s, r, p) = local(t, j).to_scale_rotation_translation();
                    (p, continuous(prev, r.normalize()), s)
                })
                .collect()
        })
        .collect()
}

/// Appends the SkelAnimation's translation, rotation and scale time samples of `keys` (per
/// frame, per joint in the animation's order), frame `i` at time code `i + 1`, each attribute
/// line indented by `pad`.
pub(super) fn samples(out: &mut String, keys: &[Vec<(DVec3, DQuat, DVec3)>], pad: &str) {
    let attrs = [
        "float3[] translations",
        "quatf[] rotations",
        "half3[] scales",
    ];
    for (pick, label) in attrs.iter().enumerate() {
        writeln!(out, "\n{pad}{label}.timeSamples = {{").expect("string");
        for (t, frame) in keys.iter().enumerate() {
            write!(out, "{pad}    {}: ", t + 1).expect("string");
            list(out, frame, |o, (p, r, s)| match pick {
                0 => tuple(o, &p.to_array()),
                1 => tuple(o, &[r.w, r.x, r.y, r.z]),
                _ => tuple(o, &s.to_array()),
            });
            out.push_str(",\n");
        }
        write!(out, "{pad}}}").expect("string");
    }
}

/// The USDA text of `moved` on the character `rig` (read from `path`, named in errors), the
/// animation and root prim named after `name`.
pub fn write(rig: &GltfRig, moved: &Moved, name: &str, path: &Path) -> Result<String> {
    let n = rig.nodes.len();
    let root = prim_name(name);
    let frames = moved.frames();
    let order = rig.rig.order();
    let mut slot = vec![0usize; n];
    for (k, &j) in order.iter().enumerate() {
        slot[j] = k;
    }
    // Joint paths, parents first, names made prim-safe and unique among siblings.
    let names =
        crate::io::names::unique_names(rig.rig.joints.iter().map(|j| j.name.as_str()), |c| {
            c.is_ascii_alphanumeric() || c == '_'
        });
    let mut paths = vec![String::new(); n];
    for &j in &order {
        let own = if names[j].starts_with(|c: char| c.is_ascii_digit()) {
            format!("_{}", names[j])
        } else {
            names[j].clone()
        };
        paths[j] = match rig.joint_ancestor[j] {
            Some(a) => format!("{}/{own}", paths[a]),
            None => own,
        };
    }
    let ordered: Vec<String> = order.iter().map(|&j| paths[j].clone()).collect();
    // Locals relative to the nearest joint ancestor (the skeleton's space for roots).
    let local = |world: &dyn Fn(usize) -> DMat4, j: usize| match rig.joint_ancestor[j] {
        Some(a) => world(a).inverse() * world(j),
        None => world(j),
    };
    let inverse_binds = bind_matrices(rig, path)?;
    let fps = moved.fps;

    let mut out = String::with_capacity(8192 + frames * n * 100);
    out.push_str("#usda 1.0\n(\n");
    writeln!(out, "    defaultPrim = \"{root}\"").expect("string");
    writeln!(
        out,
        "    doc = \"omg {} on {}\"",
        env!("CARGO_PKG_VERSION"),
        prim_name(
            &path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default()
        )
    )
    .expect("string");
    writeln!(out, "    endTimeCode = {frames}").expect("string");
    writeln!(out, "    framesPerSecond = {fps}\n    metersPerUnit = 1\n    startTimeCode = 1\n    timeCodesPerSecond = {fps}\n    upAxis = \"Y\"\n)\n").expect("string");
    writeln!(out, "def SkelRoot \"{root}\"\n{{").expect("string");
    out.push_str("    def Skeleton \"Skel\" (\n        prepend apiSchemas = [\"SkelBindingAPI\"]\n    )\n    {\n        uniform token[] joints = ");
    list(&mut out, &ordered, |o, p| {
        write!(o, "\"{p}\"").expect("string")
    });
    out.push_str("\n        uniform matrix4d[] bindTransforms = ");
    let binds: Vec<DMat4> = order.iter().map(|&j| inverse_binds[j].inverse()).collect();
    list(&mut out, &binds, |o, m| matrix(o, *m));
    out.push_str("\n        uniform matrix4d[] restTransforms = ");
    let rest_world = |j: usize| rig.rest_world[j];
    let rests: Vec<DMat4> = order.iter().map(|&j| local(&rest_world, j)).collect();
    list(&mut out, &rests, |o, m| matrix(o, *m));
    writeln!(
        out,
        "\n        rel skel:animationSource = </{root}/Skel/Anim>\n"
    )
    .expect("string");
    out.push_str(
        "        def SkelAnimation \"Anim\"\n        {\n            uniform token[] joints = ",
    );
    list(&mut out, &ordered, |o, p| {
        write!(o, "\"{p}\"").expect("string")
    });
    let keys = keys(frames, &order, |t, j| {
        local(&|k| moved_world(rig, moved, t, k), j)
    });
    samples(&mut out, &keys, "            ");
    out.push_str("\n        }\n    }\n");
    meshes(&mut out, rig, &slot, &root, path)?;
    out.push_str("}\n");
    Ok(out)
}

/// The skin's inverse bind matrices (identity where the file gives none).
fn bind_matrices(rig: &GltfRig, path: &Path) -> Result<Vec<DMat4>> {
    let n = rig.nodes.len();
    match rig.json["skins"][0]["inverseBindMatrices"].as_u64() {
        None => Ok(vec![DMat4::IDENTITY; n]),
        Some(a) => {
            if rig.json["accessors"][a as usize]["type"].as_str() != Some("MAT4") {
                return Err(Error::invalid(
                    path,
                    "the skin's inverse bind matrices are not MAT4",
                ));
            }
            let (v, _) = rig.accessor(a as usize, path)?;
            Ok((0..n)
                .map(|j| {
                    let m: [f64; 16] = std::array::from_fn(|k| v[16 * j + k]);
                    DMat4::from_cols_array(&m)
                })
                .collect())
        }
    }
}

/// Every primitive of every mesh node bound to the first skin, as a skinned USD Mesh.
fn meshes(out: &mut String, rig: &GltfRig, slot: &[usize], root: &str, path: &Path) -> Result<()> {
    let nodes = rig.json["nodes"].as_array().cloned().unwrap_or_default();
    let mut materials = std::collections::BTreeSet::new();
    let mut taken = Vec::new();
    for node in nodes.iter().filter(|n| n["skin"].as_u64() == Some(0)) {
        let Some(m) = node["mesh"].as_u64() else {
            continue;
        };
        let mesh = &rig.json["meshes"][m as usize];
        let base = node["name"]
            .as_str()
            .or(mesh["name"].as_str())
            .unwrap_or("mesh");
        for (p, prim) in mesh["primitives"]
            .as_array()
            .cloned()
            .unwrap_or_default()
            .iter()
            .enumerate()
        {
            if prim["mode"].as_u64().unwrap_or(4) != 4 {
                return Err(Error::invalid(
                    path,
                    format!("mesh {m} primitive {p}: only triangles are written to USD"),
                ));
            }
            let attr = |k: &str| prim["attributes"][k].as_u64().map(|a| a as usize);
            let get = |a: Option<usize>| a.map(|a| rig.accessor(a, path)).transpose();
            let (points, _) = get(attr("POSITION"))?.ok_or_else(|| {
                Error::invalid(path, format!("mesh {m} primitive {p} has no POSITION"))
            })?;
            let count = points.len() / 3;
            let indices: Vec<usize> = match get(prim["indices"].as_u64().map(|a| a as usize))? {
                Some((v, _)) => v.into_iter().map(|x| x as usize).collect(),
                None => (0..count).collect(),
            };
            let (joints, jw) = get(attr("JOINTS_0"))?.ok_or_else(|| {
                Error::invalid(path, format!("mesh {m} primitive {p} has no JOINTS_0"))
            })?;
            let (weights, _) = get(attr("WEIGHTS_0"))?.ok_or_else(|| {
                Error::invalid(path, format!("mesh {m} primitive {p} has no WEIGHTS_0"))
            })?;
            if jw != 4 {
                return Err(Error::invalid(path, "JOINTS_0 is not VEC4"));
            }
            let mut name = prim_name(&format!("{base}_{p}"));
            while taken.contains(&name) {
                name.push('_');
            }
            taken.push(name.clone());
            writeln!(out, "\n    def Mesh \"{name}\" (\n        prepend apiSchemas = [\"SkelBindingAPI\", \"MaterialBindingAPI\"]\n    )\n    {{").expect("string");
            let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
            for c in points.chunks(3) {
                let v = DVec3::new(c[0], c[1], c[2]);
                lo = lo.min(v);
                hi = hi.max(v);
            }
            out.push_str("        float3[] extent = ");
            list(out, &[lo, hi], |o, v| tuple(o, &v.to_array()));
            out.push_str("\n        int[] faceVertexCounts = ");
            list(out, &vec![3; indices.len() / 3], |o, c| {
                write!(o, "{c}").expect("string")
            });
            out.push_str("\n        int[] faceVertexIndices = ");
            list(out, &indices, |o, i| write!(o, "{i}").expect("string"));
            out.push_str("\n        point3f[] points = ");
            list(out, &points.chunks(3).collect::<Vec<_>>(), |o, c| {
                tuple(o, c)
            });
            if let Some((normals, _)) = get(attr("NORMAL"))? {
                out.push_str("\n        normal3f[] normals = ");
                list(out, &normals.chunks(3).collect::<Vec<_>>(), |o, c| {
                    tuple(o, c)
                });
                out.push_str(" (\n            interpolation = \"vertex\"\n        )");
            }
            if let Some((uv, _)) = get(attr("TEXCOORD_0"))? {
                out.push_str("\n        texCoord2f[] primvars:st = ");
                list(out, &uv.chunks(2).collect::<Vec<_>>(), |o, c| {
                    tuple(o, &[c[0], 1.0 - c[1]])
                });
                out.push_str(" (\n            interpolation = \"vertex\"\n        )");
            }
            out.push_str("\n        matrix4d primvars:skel:geomBindTransform = ");
            matrix(out, DMat4::IDENTITY);
            out.push_str("\n        int[] primvars:skel:jointIndices = ");
            let remapped: Vec<usize> = joints
                .iter()
                .map(|&j| slot.get(j as usize).copied().unwrap_or(0))
                .collect();
            list(out, &remapped, |o, i| write!(o, "{i}").expect("string"));
            out.push_str(" (\n            elementSize = 4\n            interpolation = \"vertex\"\n        )\n        float[] primvars:skel:jointWeights = ");
            list(out, &weights, |o, w| num(o, *w));
            out.push_str(" (\n            elementSize = 4\n            interpolation = \"vertex\"\n        )");
            if let Some(mat) = prim["material"].as_u64() {
                materials.insert(mat);
                writeln!(
                    out,
                    "\n        rel material:binding = </{root}/Materials/m{mat}>"
                )
                .expect("string");
            } else {
                out.push('\n');
            }
            writeln!(out, "        rel skel:skeleton = </{root}/Skel>\n        uniform token subdivisionScheme = \"none\"\n    }}").expect("string");
        }
    }
    if !materials.is_empty() {
        out.push_str("\n    def Scope \"Materials\"\n    {\n");
        for m in materials {
            let mat = &rig.json["materials"][m as usize];
            let pbr = &mat["pbrMetallicRoughness"];
            let color: Vec<f64> = (0..3)
                .map(|k| pbr["baseColorFactor"][k].as_f64().unwrap_or(1.0))
                .collect();
            let metallic = pbr["metallicFactor"].as_f64().unwrap_or(1.0);
            let rough = pbr["roughnessFactor"].as_f64().unwrap_or(1.0);
            writeln!(out, "        def Material \"m{m}\"\n        {{\n            token outputs:surface.connect = </{root}/Materials/m{m}/Surface.outputs:surface>\n\n            def Shader \"Surface\"\n            {{\n                uniform token info:id = \"UsdPreviewSurface\"").expect("string");
            out.push_str("                color3f inputs:diffuseColor = ");
            tuple(out, &color);
            write!(out, "\n                float inputs:metallic = ").expect("string");
            num(out, metallic);
            out.push_str("\n                float inputs:roughness = ");
            num(out, rough);
            out.push_str("\n                token outputs:surface\n            }\n        }\n");
        }
        out.push_str("    }\n");
    }
    Ok(())
}
