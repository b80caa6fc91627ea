//! Reading a UsdSkel clip that omg wrote (`.usda`, see [`super::usda`]) back into a
//! [`Skeleton`] and [`Clip`]: the SkelAnimation's joint paths (names and parents), the rest
//! translations of the Skeleton's `restTransforms`, and the `translations` (root only) and
//! `rotations` time samples, one per frame. This is a reader for omg's own layout, not a USD
//! parser: other files get a clear error naming what is missing.

use std::path::Path;

use glam::{DQuat, DVec3};

use crate::error::{Error, Result};
use crate::motion::skeleton::{Joint, JointId};
use crate::motion::{Clip, Skeleton};

/// Every number in `text`, in order.
fn numbers(text: &str) -> Vec<f64> {
    text.split(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')))
        .filter(|t| !t.is_empty())
        .filter_map(|t| t.parse().ok())
        .collect()
}

/// The quoted strings of a `token[]` line.
fn tokens(line: &str) -> Vec<String> {
    line.split('"')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// The time samples of attribute `name` (e.g. `rotations`) after line `from`: per sample (in
/// file order) its numbers.
fn samples(lines: &[&str], from: usize, name: &str) -> Option<Vec<Vec<f64>>> {
    let key = format!("{name}.timeSamples = {{");
    let start = lines[from..].iter().position(|l| l.contains(&key))? + from;
    let mut out = Vec::new();
    for l in &lines[start + 1..] {
        let l = l.trim();
        if l.starts_with('}') {
            break;
        }
        if let Some((_, values)) = l.split_once(':') {
            out.push(numbers(values));
        }
    }
    Some(out)
}

/// The skeleton and clip in omg's USD ASCII `text` (read from `path`, named in errors).
pub fn read(text: &str, path: &Path) -> Result<(Skeleton, Clip)> {
    let bad = |m: &str| Error::invalid(path, format!("not a UsdSkel clip omg wrote: {m}"));
    let lines: Vec<&str> = text.lines().collect();
    let fps = lines
        .iter()
        .find_map(|l| l.trim().strip_prefix("timeCodesPerSecond = "))
        .and_then(|v| v.trim().parse::<f64>().ok())
        .ok_or_else(|| bad("no timeCodesPerSecond"))?;
    let anim = lines
        .iter()
        .position(|l| l.contains("def SkelAnimation"))
        .ok_or_else(|| bad("no SkelAnimation"))?;
    let paths = lines[..anim]
        .iter()
        .rev()
        .find(|l| l.contains("uniform token[] joints"))
        .map(|l| tokens(l))
        .ok_or_else(|| bad("no Skeleton joints"))?;
    let rest = lines[..anim]
        .iter()
        .find(|l| l.contains("restTransforms = "))
        .map(|l| numbers(l.split_once('=').map_or("", |x| x.1)))
        .ok_or_else(|| bad("no restTransforms"))?;
    if rest.len() != 16 * paths.len() {
        return Err(bad("restTransforms do not match the joints"));
    }
    let mut joints = Vec::with_capacity(paths.len());
    for (j, p) in paths.iter().enumerate() {
        let (parent, name) = match p.rsplit_once('/') {
            Some((head, name)) => (paths.iter().position(|q| q == head).map(JointId), name),
            None => (None, p.as_str()),
        };
        if parent.is_none() && j > 0 {
            return Err(bad(&format!("joint '{p}' has no parent among the joints")));
        }
        let m = &rest[16 * j..16 * j + 16];
        joints.push(Joint {
            name: name.to_string(),
            parent,
            offset: DVec3::new(m[12], m[13], m[14]),
            end_site: None,
        });
    }
    let skeleton = Skeleton::new("usda", joints)?;
    let n = skeleton.len();
    let rotations = samples(&lines, anim, "rotations").ok_or_else(|| bad("no rotations"))?;
    let translations = samples(&lines, anim, "translations").unwrap_or_default();
    if rotations.is_empty() || rotations.iter().any(|r| r.len() != 4 * n) {
        return Err(bad("rotation samples do not hold one quaternion per joint"));
    }
    let offset = skeleton.joints()[0].offset;
    let root = (0..rotations.len())
        .map(|f| match translations.get(f) {
            Some(t) if t.len() >= 3 => DVec3::new(t[0], t[1], t[2]),
            _ => offset,
        })
        .collect();
    // USD quaternions are written real part first: (w, x, y, z).
    let quats = rotations
        .iter()
        .flat_map(|r| {
            r.chunks_exact(4)
                .map(|q| DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize())
        })
        .collect();
    let clip = Clip::new(fps, n, root, quats)?;
    Ok((skeleton, clip))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::{round_trip, Format};

    #[test]
    fn a_written_usda_reads_back_to_the_same_poses() {
        let text = |b: &[u8]| read(std::str::from_utf8(b).unwrap(), Path::new("x.usda"));
        let (worst, s, c) = round_trip("horse", Format::Usda, text);
        assert!(worst < 1e-4, "{worst} m");
        assert_eq!((c.frames(), c.fps(), s.len()), (12, 24.0, 21));
        assert!(read("#usda 1.0\n", Path::new("x.usda")).is_err());
    }
}
