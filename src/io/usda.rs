//! USD ASCII (.usda) writer for UsdSkel: SkelRoot → Skeleton → SkelAnimation (+ proxy mesh).
//!
//! The Skeleton carries the SkelBindingAPI and binds its animation with `skel:animationSource`.
//! `bindTransforms` are rest world matrices, `restTransforms` rest local ones; joint tokens are
//! paths with parents first. The animation samples `translations` (float3[]), `rotations`
//! (quatf[], real part first) and `scales` (half3[]) at every frame: frame `i` is time code `i + 1`,
//! and `timeCodesPerSecond = framesPerSecond = fps`, so Blender's frame numbers match.
//!
//! Numbers use Rust's shortest round-trip formatting, so output is deterministic; values below
//! 1e-9 in magnitude are written as 0.

use std::fmt::Write as _;

use glam::{DMat4, DQuat, DVec3};

use crate::io::mesh::ProxyMesh;
use crate::io::names::unique_names;
use crate::io::ExportOptions;
use crate::motion::fk::{rest_world, Transform};
use crate::motion::skeleton::JointId;
use crate::motion::{Clip, Skeleton};

/// Whether `c` may appear in a USD prim name.
fn identifier_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// A valid USD prim name from `name`.
pub fn prim_name(name: &str) -> String {
    let mut clean = unique_names(std::iter::once(name), identifier_char).remove(0);
    if clean.starts_with(|c: char| c.is_ascii_digit()) {
        clean.insert(0, '_');
    }
    clean
}

/// Appends `v` as a 32-bit float (0 below 1e-9 in magnitude).
pub(crate) fn num32(out: &mut String, v: f64) {
    let v = v as f32;
    if v.abs() < 1e-9 {
        out.push('0');
    } else {
        write!(out, "{v}").expect("string");
    }
}

fn num64(out: &mut String, v: f64) {
    if v.abs() < 1e-9 {
        out.push('0');
    } else {
        write!(out, "{v}").expect("string");
    }
}

fn vec3_32(out: &mut String, v: DVec3) {
    out.push('(');
    num32(out, v.x);
    out.push_str(", ");
    num32(out, v.y);
    out.push_str(", ");
    num32(out, v.z);
    out.push(')');
}

/// Appends `m` as a USD `matrix4d` (row-vector convention).
pub(crate) fn matrix(out: &mut String, m: DMat4) {
    // USD matrices are row-vector: row r of the text = column r of glam's column-vector matrix.
    out.push('(');
    for (r, col) in m.to_cols_array_2d().iter().enumerate() {
        if r > 0 {
            out.push_str(", ");
        }
        out.push('(');
        for (c, v) in col.iter().enumerate() {
            if c > 0 {
                out.push_str(", ");
            }
            num64(out, *v);
        }
        out.push(')');
    }
    out.push(')');
}

fn matrices(out: &mut String, ms: impl Iterator<Item = DMat4>) {
    out.push('[');
    for (i, m) in ms.enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        matrix(out, m);
    }
    out.push(']');
}

fn tokens(out: &mut String, items: &[String]) {
    out.push('[');
    for (i, t) in items.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        write!(out, "\"{t}\"").expect("string");
    }
    out.push(']');
}

/// The joint path tokens of `skeleton`: `Hips`, `Hips/Spine`, …, names made prim-safe.
pub fn joint_paths(skeleton: &Skeleton) -> Vec<String> {
    let names = unique_names(
        skeleton.joints().iter().map(|j| j.name.as_str()),
        identifier_char,
    );
    let names: Vec<String> = names
        .into_iter()
        .map(|n| {
            if n.starts_with(|c: char| c.is_ascii_digit()) {
                format!("_{n}")
            } else {
                n
            }
        })
        .collect();
    let mut paths: Vec<String> = Vec::with_capacity(names.len());
    for (j, joint) in skeleton.joints().iter().enumerate() {
        let path = match joint.parent {
            Some(p) => format!("{}/{}", paths[p.0], names[j]),
            None => names[j].clone(),
        };
        paths.push(path);
    }
    paths
}

/// The USDA text of `clip` on `skeleton`.
pub fn write(skeleton: &Skeleton, clip: &Clip, options: &ExportOptions) -> String {
    let name = prim_name(&options.name);
    let frames = clip.frames();
    let fps = clip.fps();
    let paths = joint_paths(skeleton);
    let mut out = String::with_capacity(4096 + frames * skeleton.len() * 80);
    out.push_str("#usda 1.0\n(\n");
    writeln!(out, "    defaultPrim = \"{name}\"").expect("string");
    writeln!(out, "    doc = \"omg {}\"", env!("CARGO_PKG_VERSION")).expect("string");
    writeln!(out, "    endTimeCode = {frames}").expect("string");
    out.push_str("    framesPerSecond = ");
    num64(&mut out, fps);
    out.push_str("\n    metersPerUnit = 1\n    startTimeCode = 1\n    timeCodesPerSecond = ");
    num64(&mut out, fps);
    out.push_str("\n    upAxis = \"Y\"\n)\n\n");
    writeln!(out, "def SkelRoot \"{name}\"\n{{").expect("string");
    out.push_str("    def Skeleton \"Skel\" (\n        prepend apiSchemas = [\"SkelBindingAPI\"]\n    )\n    {\n");
    out.push_str("        uniform token[] joints = ");
    tokens(&mut out, &paths);
    let rest = rest_world(skeleton);
    out.push_str("\n        uniform matrix4d[] bindTransforms = ");
    matrices(&mut out, rest.iter().map(Transform::to_matrix));
    out.push_str("\n        uniform matrix4d[] restTransforms = ");
    let local = skeleton
        .joints()
        .iter()
        .map(|j| DMat4::from_translation(j.offset));
    matrices(&mut out, local);
    writeln!(
        out,
        "\n        rel skel:animationSource = </{name}/Skel/Anim>\n"
    )
    .expect("string");
    animation(&mut out, skeleton, clip, &paths);
    out.push_str("    }\n");
    if options.mesh {
        mesh(&mut out, skeleton, &name);
    }
    out.push_str("}\n");
    out
}

fn animation(out: &mut String, skeleton: &Skeleton, clip: &Clip, paths: &[String]) {
    let n = skeleton.len();
    out.push_str(
        "        def SkelAnimation \"Anim\"\n        {\n            uniform token[] joints = ",
    );
    tokens(out, paths);
    out.push_str("\n            float3[] translations.timeSamples = {\n");
    // Static joints write the same translation every frame: format it once.
    let fixed: Vec<Option<String>> = (0..n)
        .map(|j| {
            (!clip.has_translation_track(JointId(j))).then(|| {
                let mut s = String::new();
                vec3_32(&mut s, skeleton.joints()[j].offset);
                s
            })
        })
        .collect();
    for f in 0..clip.frames() {
        write!(out, "                {}: [", f + 1).expect("string");
        for (j, fixed) in fixed.iter().enumerate() {
            if j > 0 {
                out.push_str(", ");
            }
            match fixed {
                Some(s) => out.push_str(s),
                None => vec3_32(out, clip.local_translation(skeleton, f, JointId(j))),
            }
        }
        out.push_str("],\n");
    }
    out.push_str("            }\n            quatf[] rotations.timeSamples = {\n");
    let mut previous = vec![DQuat::IDENTITY; n];
    for f in 0..clip.frames() {
        write!(out, "                {}: [", f + 1).expect("string");
        for (j, q) in clip.pose(f).iter().enumerate() {
            let mut q = q.normalize();
            if q.dot(previous[j]) < 0.0 {
                q = -q;
            }
            previous[j] = q;
            if j > 0 {
                out.push_str(", ");
            }
            out.push('(');
            for (i, c) in [q.w, q.x, q.y, q.z].into_iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                num32(out, c);
            }
            out.push(')');
        }
        out.push_str("],\n");
    }
    out.push_str("            }\n            half3[] scales.timeSamples = {\n");
    let ones = vec!["(1, 1, 1)"; n].join(", ");
    for f in 0..clip.frames() {
        writeln!(out, "                {}: [{ones}],", f + 1).expect("string");
    }
    out.push_str("            }\n        }\n");
}

fn mesh(out: &mut String, skeleton: &Skeleton, root: &str) {
    let proxy = ProxyMesh::of(skeleton);
    if proxy.quads.is_empty() {
        return;
    }
    let join = |items: Vec<String>| items.join(", ");
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    let points = proxy
        .positions
        .iter()
        .map(|p| {
            let v = glam::Vec3::from_array(*p).as_dvec3();
            lo = lo.min(v);
            hi = hi.max(v);
            let mut s = String::new();
            vec3_32(&mut s, v);
            s
        })
        .collect();
    let points = join(points);
    let mut extent = String::new();
    vec3_32(&mut extent, lo);
    extent.push_str(", ");
    vec3_32(&mut extent, hi);
    let counts = join(vec!["4".to_string(); proxy.quads.len()]);
    let indices = join(proxy.quads.iter().flatten().map(u32::to_string).collect());
    let joints = join(proxy.joints.iter().map(u16::to_string).collect());
    let weights = join(vec!["1".to_string(); proxy.joints.len()]);
    let mut bind = String::new();
    matrix(&mut bind, DMat4::IDENTITY);
    write!(
        out,
        "\n    def Mesh \"Proxy\" (\n        prepend apiSchemas = [\"SkelBindingAPI\"]\n    )\n    {{\n\
         \x20       float3[] extent = [{extent}]\n\
         \x20       int[] faceVertexCounts = [{counts}]\n\
         \x20       int[] faceVertexIndices = [{indices}]\n\
         \x20       point3f[] points = [{points}]\n\
         \x20       matrix4d primvars:skel:geomBindTransform = {bind}\n\
         \x20       int[] primvars:skel:jointIndices = [{joints}] (\n            elementSize = 1\n            interpolation = \"vertex\"\n        )\n\
         \x20       float[] primvars:skel:jointWeights = [{weights}] (\n            elementSize = 1\n            interpolation = \"vertex\"\n        )\n\
         \x20       rel skel:skeleton = </{root}/Skel>\n\
         \x20       uniform token subdivisionScheme = \"none\"\n    }}\n"
    )
    .expect("string");
}
