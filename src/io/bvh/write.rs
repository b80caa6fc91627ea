//! BVH writer: root OFFSET 0 with six channels, three rotation channels elsewhere (six for joints
//! with animated offsets), an End Site on every leaf, degrees unwrapped between frames.
//!
//! Output is deterministic: numbers are written with six decimals and negative zero as zero.

use std::fmt::Write as _;

use glam::DVec3;

use crate::io::names::unique_names;
use crate::motion::rotation::{quat_to_euler, EulerOrder};
use crate::motion::skeleton::{JointId, Skeleton};
use crate::motion::Clip;

/// Options for [`write`].
#[derive(Clone, Copy, Debug, Default)]
pub struct WriteOptions {
    /// Rotation channel order of every joint.
    pub order: EulerOrder,
}

/// Appends `v` with six decimals, writing `-0.000000` as `0.000000`.
fn push_num(out: &mut String, v: f64) {
    if v.abs() < 5e-7 {
        out.push_str("0.000000");
    } else {
        write!(out, "{v:.6}").expect("writing to a String cannot fail");
    }
}

fn push_vec(out: &mut String, v: DVec3) {
    for (i, c) in v.to_array().into_iter().enumerate() {
        if i > 0 {
            out.push(' ');
        }
        push_num(out, c);
    }
}

/// The BVH text of `clip` on `skeleton`.
pub fn write(skeleton: &Skeleton, clip: &Clip, options: WriteOptions) -> String {
    let names = unique_names(skeleton.joints().iter().map(|j| j.name.as_str()), |c| {
        !c.is_whitespace() && c != '{' && c != '}'
    });
    let order = options.order;
    let rot_channels = order
        .axes()
        .map(|a| format!("{}rotation", a.letter()))
        .join(" ");
    let mut out = String::with_capacity(64 * skeleton.len() + clip.frames() * skeleton.len() * 30);
    out.push_str("HIERARCHY\n");
    hierarchy(
        skeleton,
        clip,
        &names,
        &rot_channels,
        JointId(0),
        0,
        &mut out,
    );
    writeln!(
        out,
        "MOTION\nFrames: {}\nFrame Time: {:.9}",
        clip.frames(),
        1.0 / clip.fps()
    )
    .expect("writing to a String cannot fail");
    // Channel values follow the hierarchy's depth-first order, which may differ from joint order.
    let order_dfs = depth_first(skeleton);
    let mut previous: Vec<Option<DVec3>> = vec![None; skeleton.len()];
    for f in 0..clip.frames() {
        let pose = clip.pose(f);
        push_vec(&mut out, clip.root_translation()[f]);
        for &j in &order_dfs {
            if j > 0 {
                if let Some(track) = clip.animated_offset(JointId(j)) {
                    out.push(' ');
                    push_vec(&mut out, track[f]);
                }
            }
            let e = quat_to_euler(pose[j], order, previous[j]);
            previous[j] = Some(e);
            out.push(' ');
            push_vec(
                &mut out,
                DVec3::new(e.x.to_degrees(), e.y.to_degrees(), e.z.to_degrees()),
            );
        }
        out.push('\n');
    }
    out
}

/// Joint indices in depth-first order (children in index order), as the hierarchy lists them.
fn depth_first(skeleton: &Skeleton) -> Vec<usize> {
    let mut out = Vec::with_capacity(skeleton.len());
    let mut stack = vec![JointId(0)];
    while let Some(id) = stack.pop() {
        out.push(id.0);
        stack.extend(skeleton.children(id).iter().rev());
    }
    out
}

fn hierarchy(
    skeleton: &Skeleton,
    clip: &Clip,
    names: &[String],
    rot_channels: &str,
    id: JointId,
    depth: usize,
    out: &mut String,
) {
    let pad = "\t".repeat(depth);
    let joint = skeleton.joint(id);
    let keyword = if id.0 == 0 { "ROOT" } else { "JOINT" };
    let offset = if id.0 == 0 { DVec3::ZERO } else { joint.offset };
    writeln!(out, "{pad}{keyword} {}\n{pad}{{", names[id.0]).expect("string");
    write!(out, "{pad}\tOFFSET ").expect("string");
    push_vec(out, offset);
    out.push('\n');
    if clip.has_translation_track(id) {
        writeln!(
            out,
            "{pad}\tCHANNELS 6 Xposition Yposition Zposition {rot_channels}"
        )
    } else {
        writeln!(out, "{pad}\tCHANNELS 3 {rot_channels}")
    }
    .expect("string");
    for &child in skeleton.children(id) {
        hierarchy(skeleton, clip, names, rot_channels, child, depth + 1, out);
    }
    if skeleton.is_leaf(id) {
        write!(out, "{pad}\tEnd Site\n{pad}\t{{\n{pad}\t\tOFFSET ").expect("string");
        push_vec(out, skeleton.end_site_or_default(id));
        writeln!(out, "\n{pad}\t}}").expect("string");
    }
    writeln!(out, "{pad}}}").expect("string");
}
