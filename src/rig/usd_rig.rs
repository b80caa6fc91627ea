//! A USD character (`.usda`, or `.usd`/`.usdc` through `usdcat` when it is binary): its first
//! UsdSkel Skeleton read as a [`Rig`], and the retargeted motion written as a new layer that
//! sublayers the user's file and binds a SkelAnimation to that skeleton, so the user's meshes,
//! materials and skinning are used as they are.
//!
//! Read: the prim hierarchy (`def`/`over`/`class` blocks, metadata in parentheses skipped), the
//! skeleton's `joints` and `restTransforms`, and the stage's `upAxis` (a Z-up stage is turned to
//! Y up for mapping and transfer, and back on writing). Prim transforms above the skeleton are
//! taken as the identity.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use glam::DMat4;

use super::transfer::Moved;
use super::{Rig, RigJoint};
use crate::error::{Error, Result};

/// A character read from USD.
#[derive(Clone, Debug)]
pub struct UsdRig {
    /// The skeleton, Y up.
    pub rig: Rig,
    /// The file it came from.
    pub path: PathBuf,
    /// The skeleton prim's path components (`["root", "root", "Armature"]`).
    pub skeleton: Vec<String>,
    /// The joint tokens, in the skeleton's order (= the rig's joint order).
    pub tokens: Vec<String>,
    /// Whether the stage is Z up.
    pub z_up: bool,
    /// The stage's default prim, if it names one.
    pub default_prim: Option<String>,
    /// The stage's metres per unit (1 when it says none).
    pub meters_per_unit: f64,
    /// Each joint's rest world matrix, Y up.
    pub rest_world: Vec<DMat4>,
}

/// Y up from the stage's axes.
fn to_y_up(z_up: bool) -> DMat4 {
    if z_up {
        DMat4::from_rotation_x(-std::f64::consts::FRAC_PI_2)
    } else {
        DMat4::IDENTITY
    }
}

/// The text of a USD file: a `.usda` as it is, binary crate files through `usdcat`.
fn text_of(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if bytes.starts_with(b"#usda") {
        return String::from_utf8(bytes).map_err(|_| Error::invalid(path, "not UTF-8 text"));
    }
    let out = std::process::Command::new("usdcat")
        .arg(path)
        .output()
        .map_err(|_| {
            Error::invalid(
                path,
                "binary USD is read through `usdcat` (usd-core), which is not on PATH; save the \
                 character as .usda",
            )
        })?;
    if !out.status.success() {
        return Err(Error::invalid(
            path,
            format!(
                "usdcat failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        ));
    }
    String::from_utf8(out.stdout).map_err(|_| Error::invalid(path, "usdcat printed no text"))
}

/// Every number in `s`.
fn numbers(s: &str) -> Vec<f64> {
    s.split(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')))
        .filter_map(|t| t.parse().ok())
        .collect()
}

/// The bracketed value after `name =` in `block` (`[` to its matching `]`).
fn array<'a>(block: &'a str, name: &str) -> Option<&'a str> {
    let at = block.find(&format!("{name} ="))?;
    let open = at + block[at..].find('[')?;
    let mut depth = 0;
    for (i, c) in block[open..].char_indices() {
        match c {
            '[' => depth += 1,
            ']' => {
                depth -= 1;
                if depth == 0 {
                    return Some(&block[open + 1..open + i]);
                }
            }
            _ => {}
        }
    }
    None
}

/// The path and body text of the first prim of type `kind`.
fn find_prim<'a>(text: &'a str, kind: &str) -> Option<(Vec<String>, &'a str)> {
    let bytes = text.as_bytes();
    let (mut i, mut parens, mut in_str) = (0, 0usize, false);
    let mut stack: Vec<(Option<(String, String)>, usize)> = Vec::new();
    let mut pending: Option<(String, String)> = None;
    let mut line_start = 0;
    while i < bytes.len() {
        let c = bytes[i] as char;
        if in_str {
            in_str = c != '"';
        } else {
            match c {
                '"' => in_str = true,
                '(' => parens += 1,
                ')' => parens = parens.saturating_sub(1),
                '\n' => line_start = i + 1,
                '{' if parens == 0 => {
                    stack.push((pending.take(), i + 1));
                }
                '}' if parens == 0 => {
                    if let Some((Some((ty, _)), start)) = stack.last().cloned() {
                        if ty == kind {
                            let path = stack
                                .iter()
                                .filter_map(|(p, _)| p.as_ref().map(|(_, n)| n.clone()))
                                .collect();
                            return Some((path, &text[start..i]));
                        }
                    }
                    stack.pop();
                }
                _ => {}
            }
        }
        if parens == 0 && !in_str && i == line_start {
            let line = text[i..].lines().next().unwrap_or("").trim();
            let words: Vec<&str> = line.split_whitespace().collect();
            if matches!(words.first(), Some(&("def" | "over" | "class"))) {
                let name = line.split('"').nth(1).unwrap_or("").to_string();
                let ty = if words.get(1).is_some_and(|w| !w.starts_with('"')) {
                    words[1].to_string()
                } else {
                    String::new()
                };
                pending = Some((ty, name));
            }
        }
        i += 1;
    }
    None
}

/// The USD character at `path`.
pub fn read(path: &Path) -> Result<UsdRig> {
    let text = text_of(path)?;
    let head = text.split("\ndef ").next().unwrap_or("");
    let z_up = head.contains("upAxis = \"Z\"");
    let default_prim = head
        .split("defaultPrim = \"")
        .nth(1)
        .and_then(|r| r.split('"').next())
        .map(str::to_string);
    let meters_per_unit = head
        .split("metersPerUnit = ")
        .nth(1)
        .and_then(|r| numbers(r.lines().next().unwrap_or("")).first().copied())
        .unwrap_or(1.0);
    let (skeleton, block) = find_prim(&text, "Skeleton").ok_or_else(|| {
        Error::invalid(
            path,
            "no UsdSkel Skeleton prim: a character to animate needs one",
        )
    })?;
    let tokens: Vec<String> = array(block, "joints")
        .ok_or_else(|| Error::invalid(path, "the Skeleton has no joints"))?
        .split('"')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect();
    let rest = numbers(
        array(block, "restTransforms")
            .ok_or_else(|| Error::invalid(path, "the Skeleton has no restTransforms"))?,
    );
    if rest.len() != 16 * tokens.len() || tokens.is_empty() {
        return Err(Error::invalid(
            path,
            format!(
                "the Skeleton has {} joints but {} numbers of restTransforms (16 per joint)",
                tokens.len(),
                rest.len()
            ),
        ));
    }
    let parent: Vec<Option<usize>> = tokens
        .iter()
        .map(|t| {
            t.rsplit_once('/')
                .and_then(|(p, _)| tokens.iter().position(|u| u == p))
        })
        .collect();
    let up = to_y_up(z_up);
    let mut world = vec![DMat4::IDENTITY; tokens.len()];
    for j in 0..tokens.len() {
        if let Some(p) = parent[j].filter(|&p| p >= j) {
            return Err(Error::invalid(
                path,
                format!(
                    "joint '{}' comes before its parent '{}'",
                    tokens[j], tokens[p]
                ),
            ));
        }
        let m: [f64; 16] = std::array::from_fn(|k| rest[16 * j + k]);
        let local = DMat4::from_cols_array(&m);
        world[j] = parent[j].map_or(up, |p| world[p]) * local;
    }
    let joints = tokens
        .iter()
        .enumerate()
        .map(|(j, t)| {
            let (_, r, p) = world[j].to_scale_rotation_translation();
            RigJoint {
                name: t.rsplit('/').next().unwrap_or(t).to_string(),
                parent: parent[j],
                rest: p,
                rest_rotation: r.normalize(),
                end: None,
            }
        })
        .collect();
    Ok(UsdRig {
        rig: Rig { joints },
        path: path.to_path_buf(),
        skeleton,
        tokens,
        z_up,
        default_prim,
        meters_per_unit,
        rest_world: world,
    })
}

/// The USDA layer that sublayers the character's file (by `sublayer`, as it should be written:
/// a path relative to where the layer goes) and binds `moved` to its skeleton as the
/// SkelAnimation `name`.
pub fn write(rig: &UsdRig, moved: &Moved, name: &str, sublayer: &str) -> Result<String> {
    let n = rig.tokens.len();
    if moved.joints != n {
        return Err(Error::Clip(format!(
            "the motion has {} joints, the skeleton {n}",
            moved.joints
        )));
    }
    let frames = moved.frames();
    let fps = moved.fps;
    let anim = crate::io::usda::prim_name(name);
    let back = to_y_up(rig.z_up).inverse();
    let mut out = String::with_capacity(4096 + frames * n * 100);
    out.push_str("#usda 1.0\n(\n");
    if let Some(d) = &rig.default_prim {
        writeln!(out, "    defaultPrim = \"{d}\"").expect("string");
    }
    writeln!(
        out,
        "    doc = \"omg {}: an animation for {sublayer}\"",
        env!("CARGO_PKG_VERSION")
    )
    .expect("string");
    writeln!(out, "    endTimeCode = {frames}\n    framesPerSecond = {fps}\n    metersPerUnit = {}\n    startTimeCode = 1\n    subLayers = [\n        @{sublayer}@\n    ]\n    timeCodesPerSecond = {fps}\n    upAxis = \"{}\"\n)\n", rig.meters_per_unit, if rig.z_up { "Z" } else { "Y" }).expect("string");
    let depth = rig.skeleton.len();
    for (k, prim) in rig.skeleton.iter().enumerate() {
        let pad = "    ".repeat(k);
        writeln!(out, "{pad}over \"{prim}\"\n{pad}{{").expect("string");
    }
    let pad = "    ".repeat(depth);
    let skel_path = format!("/{}", rig.skeleton.join("/"));
    writeln!(
        out,
        "{pad}rel skel:animationSource = <{skel_path}/{anim}>\n"
    )
    .expect("string");
    writeln!(out, "{pad}def SkelAnimation \"{anim}\"\n{pad}{{").expect("string");
    write!(out, "{pad}    uniform token[] joints = ").expect("string");
    super::usd_write::list(&mut out, &rig.tokens, |o, t| {
        write!(o, "\"{t}\"").expect("string")
    });
    let world = |t: usize, j: usize| moved.change(t, j, rig.rig.joints[j].rest) * rig.rest_world[j];
    let order: Vec<usize> = (0..n).collect();
    let keys = super::usd_write::keys(frames, &order, |t, j| match rig.rig.joints[j].parent {
        Some(p) => world(t, p).inverse() * world(t, j),
        None => back * world(t, j),
    });
    super::usd_write::samples(&mut out, &keys, &format!("{pad}    "));
    writeln!(out, "\n{pad}}}").expect("string");
    for k in (0..depth).rev() {
        writeln!(out, "{}}}", "    ".repeat(k)).expect("string");
    }
    Ok(out)
}
