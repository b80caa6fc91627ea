//! File formats: one module per format, each reading and/or writing the data model.
//!
//! | module | reads | writes |
//! |---|---|---|
//! | [`bvh`] | yes | yes |
//! | [`glb`] | no | glTF 2.0 binary with skin, animation and proxy mesh |
//! | [`usda`] | no | USD ASCII with UsdSkel |
//!
//! Every writer is pure and deterministic (same input, same bytes); [`write_file`] puts the bytes
//! on disk atomically.

pub mod atomic;
pub mod bvh;
pub mod glb;
pub mod glb_read;
pub mod mesh;
pub mod names;
pub mod npy;
pub mod usda;
pub mod usda_read;

use std::path::Path;

use crate::error::{Error, Result};
use crate::motion::{Clip, EulerOrder, Skeleton};

/// An output file format, chosen by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Biovision hierarchy (`.bvh`).
    Bvh,
    /// glTF 2.0 binary (`.glb`).
    Glb,
    /// USD ASCII (`.usda`).
    Usda,
}

impl Format {
    /// Every format, in the default output order.
    pub const ALL: [Format; 3] = [Format::Bvh, Format::Glb, Format::Usda];

    /// The format of `path` by its extension (case-insensitive).
    pub fn of_path(path: &Path) -> Result<Format> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        Format::of_name(&ext).ok_or_else(|| {
            Error::Argument(format!(
                "{}: unknown output format '.{ext}' (expected .bvh, .glb or .usda)",
                path.display()
            ))
        })
    }

    /// The format named `name` (`bvh`, `glb` or `usda`, any case).
    pub fn of_name(name: &str) -> Option<Format> {
        match name.to_ascii_lowercase().as_str() {
            "bvh" => Some(Format::Bvh),
            "glb" => Some(Format::Glb),
            "usda" => Some(Format::Usda),
            _ => None,
        }
    }

    /// The file extension (without the dot), also the format's name.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Bvh => "bvh",
            Format::Glb => "glb",
            Format::Usda => "usda",
        }
    }
}

/// Options shared by the writers.
#[derive(Clone, Debug)]
pub struct ExportOptions {
    /// BVH rotation channel order.
    pub order: EulerOrder,
    /// Add a skinned proxy mesh (glTF and USD).
    pub mesh: bool,
    /// Name of the animation / top-level prim.
    pub name: String,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            order: EulerOrder::Zxy,
            mesh: true,
            name: "omg".into(),
        }
    }
}

/// The bytes of `clip` on `skeleton` in `format`.
pub fn encode(
    format: Format,
    skeleton: &Skeleton,
    clip: &Clip,
    options: &ExportOptions,
) -> Result<Vec<u8>> {
    clip.check_fits(skeleton)?;
    Ok(match format {
        Format::Bvh => bvh::write(
            skeleton,
            clip,
            bvh::WriteOptions {
                order: options.order,
            },
        )
        .into_bytes(),
        Format::Glb => glb::write(skeleton, clip, options)?,
        Format::Usda => usda::write(skeleton, clip, options).into_bytes(),
    })
}

/// The skeleton and clip of a motion file, by its extension: a BVH (moving offsets of non-root
/// joints kept as animated offsets, as a retargeted character's hips have), a glTF binary or
/// omg's `.usda` (binary USD is refused with a message).
pub fn read_motion(path: &Path) -> Result<(Skeleton, Clip)> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("glb") => {
            let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            glb_read::read(&bytes, path)
        }
        Some("usda") => {
            let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
            usda_read::read(&text, path)
        }
        Some("usd" | "usdc" | "usdz") => Err(Error::invalid(
            path,
            "binary USD is not read (expected omg's .usda, a .bvh or a .glb)",
        )),
        _ => {
            let options = bvh::ReadOptions {
                keep_translations: true,
            };
            Ok(bvh::read(path, options).map(|f| (f.skeleton, f.clip))?)
        }
    }
}

/// Encodes and writes `path` atomically, the format chosen by its extension.
pub fn write_file(
    path: &Path,
    skeleton: &Skeleton,
    clip: &Clip,
    options: &ExportOptions,
) -> Result<()> {
    let bytes = encode(Format::of_path(path)?, skeleton, clip, options)?;
    atomic::write_atomic(path, &bytes)
}

/// Round trips for the readers: `format`'s bytes of a 12-frame 24 fps clip of `species` (its root
/// travelling, every joint swaying), read back by `read`; the worst FK position difference,
/// metres, and the clip read back.
#[cfg(test)]
pub(crate) fn round_trip(
    species: &str,
    format: Format,
    read: impl Fn(&[u8]) -> Result<(Skeleton, Clip)>,
) -> (f64, Skeleton, Clip) {
    use glam::{DQuat, DVec3};
    let skeleton = crate::species::find(species).unwrap().skeleton().unwrap();
    let n = skeleton.len();
    let y = skeleton.joints()[0].offset.y;
    let (mut root, mut rotations) = (Vec::new(), Vec::new());
    for f in 0..12 {
        let t = f as f64 / 24.0;
        root.push(DVec3::new(0.1 * t, y, 0.7 * t));
        rotations.extend((0..n).map(|j| {
            DQuat::from_rotation_x(0.3 * (t * 5.0 + j as f64).sin())
                * DQuat::from_rotation_z(0.1 * j as f64)
        }));
    }
    let clip = Clip::new(24.0, n, root, rotations).unwrap();
    let bytes = encode(format, &skeleton, &clip, &ExportOptions::default()).unwrap();
    let (s, c) = read(&bytes).unwrap();
    let (a, b) = (
        crate::motion::fk::positions(&skeleton, &clip),
        crate::motion::fk::positions(&s, &c),
    );
    let worst = a
        .iter()
        .zip(&b)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f64::max);
    assert_eq!(
        s.joints().iter().map(|j| &j.name).collect::<Vec<_>>(),
        skeleton
            .joints()
            .iter()
            .map(|j| &j.name)
            .collect::<Vec<_>>()
    );
    (worst, s, c)
}
