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
