//! Importers for the public text-motion datasets OmniMotionGPT trains on, into omg clips.
//!
//! - [`humanml3d`]: HumanML3D (`new_joints/` or `new_joint_vecs/`, `texts/`, split files) onto
//!   the built-in `smpl22` skeleton.
//! - [`animalml3d`]: AnimalML3D in the maa format (`motions/`, per-animal `offsets/`, `captions/`)
//!   onto per-animal skeletons of the `smal35` topology.
//!
//! Both read joint positions (directly, or from the dataset's own representation), then solve
//! rotations with [`crate::motion::ik::clip_from_positions`]. Clips come back sorted by name; the
//! same folder always gives the same result, at any thread count.

pub mod animalml3d;
pub mod humanml3d;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::DVec3;
use rayon::prelude::*;

pub use animalml3d::read_animalml3d;
pub use humanml3d::read_humanml3d;

use crate::error::{Error, Result};
use crate::io::npy;
use crate::motion::{ik, Clip, Skeleton};

/// Frame rate of every imported clip, frames per second (HumanML3D's rate; AnimalML3D is read at
/// the same rate since its archives do not state one).
pub const FPS: f64 = 20.0;

/// One clip read from a dataset.
#[derive(Clone, Debug)]
pub struct ImportedClip {
    /// The dataset's id of the clip: the file stem (`000021`, `bearVGG_run`).
    pub name: String,
    /// The skeleton the clip animates.
    pub skeleton: Skeleton,
    /// The motion at [`FPS`] frames per second: root translation (metres, or the dataset's own
    /// units) and `frames × joints` local rotations.
    pub clip: Clip,
    /// Captions of the whole clip, in file order (may be empty).
    pub captions: Vec<String>,
    /// `"train"`, `"val"` or `"test"` when the dataset assigns one.
    pub split: Option<String>,
}

/// Errors unless `dir` is an existing folder; `what` says what it should hold.
pub(crate) fn require_dir(dir: &Path, what: &str) -> Result<()> {
    if dir.is_dir() {
        Ok(())
    } else {
        Err(Error::invalid(
            dir,
            format!("folder not found (expected {what})"),
        ))
    }
}

/// The `.npy` files directly in `dir`, by file stem, sorted. An absent folder gives none.
pub(crate) fn npy_files(dir: &Path) -> Result<BTreeMap<String, PathBuf>> {
    let mut out = BTreeMap::new();
    if !dir.is_dir() {
        return Ok(out);
    }
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        let is_npy = path
            .extension()
            .is_some_and(|x| x.eq_ignore_ascii_case("npy"));
        if is_npy && path.is_file() {
            let stem = path.file_stem().unwrap_or_default().to_string_lossy();
            out.insert(stem.into_owned(), path);
        }
    }
    Ok(out)
}

/// Reads a float `.npy` file whose shape must match `expected` (`None` = any length ≥ 1 there);
/// `pattern` spells the expected shape for the error, e.g. `"(T, 22, 3)"`.
pub(crate) fn read_shaped(
    path: &Path,
    expected: &[Option<usize>],
    pattern: &str,
) -> Result<(Vec<usize>, Vec<f64>)> {
    let (shape, values) = npy::read_f64(path)?;
    let fits = shape.len() == expected.len()
        && shape
            .iter()
            .zip(expected)
            .all(|(&s, e)| e.map_or(s >= 1, |e| s == e));
    if !fits {
        let got: Vec<String> = shape.iter().map(usize::to_string).collect();
        return Err(Error::invalid(
            path,
            format!("array has shape ({}) (expected {pattern})", got.join(", ")),
        ));
    }
    Ok((shape, values))
}

/// The trimmed non-empty lines of a text file, or `None` when it does not exist.
pub(crate) fn read_lines(path: &Path) -> Result<Option<Vec<String>>> {
    match std::fs::read_to_string(path) {
        Ok(text) => Ok(Some(
            text.lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .map(String::from)
                .collect(),
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(Error::io(path, e)),
    }
}

/// Consecutive triples of `values` as points (the length must be a multiple of 3).
pub(crate) fn points(values: &[f64]) -> Vec<DVec3> {
    values
        .chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect()
}

/// Solves the rotations of one clip from its `frames × joints` world positions.
pub(crate) fn imported(
    name: String,
    skeleton: Skeleton,
    positions: &[DVec3],
    captions: Vec<String>,
    split: Option<String>,
    origin: &Path,
) -> Result<ImportedClip> {
    let clip = ik::clip_from_positions(&skeleton, positions, FPS)
        .map_err(|e| Error::invalid(origin, e.to_string()))?;
    Ok(ImportedClip {
        name,
        skeleton,
        clip,
        captions,
        split,
    })
}

/// Runs `read` on every job in parallel, keeping the input order; the first error in that order
/// wins, so failures are reported the same way at any thread count.
pub(crate) fn read_all<T: Sync>(
    jobs: &[T],
    read: impl Fn(&T) -> Result<ImportedClip> + Sync + Send,
) -> Result<Vec<ImportedClip>> {
    jobs.par_iter()
        .map(read)
        .collect::<Vec<_>>()
        .into_iter()
        .collect()
}
