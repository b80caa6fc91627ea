//! HumanML3D (Guo et al. 2022): joint positions or the 263-dimensional features, captions, splits.
//!
//! Layout of the dataset folder (all optional except one motion folder):
//! - `new_joints/<id>.npy`: `[T, 22, 3]` world joint positions, metres, Y up, 20 fps (preferred);
//! - `new_joint_vecs/<id>.npy`: `[T − 1, 263]` features, used for ids that have no `new_joints`
//!   file; positions are recovered from them by [`recover_positions`];
//! - `texts/<id>.txt`: one caption per line, `caption#word/POS word/POS ...#start#end` (seconds,
//!   `0.0#0.0` = the whole clip). Every line counts as a caption of the whole clip, including lines
//!   whose start/end name a sub-span: omg trains on whole clips and keeps the reader simple;
//! - `train.txt`, `val.txt`, `test.txt`: one id per line.
//!
//! Ids are the file stems (HumanML3D's mirrored clips, `M000021`, are ids of their own).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};

use super::ImportedClip;
use super::{imported, npy_files, points, read_all, read_lines, read_shaped, require_dir};
use crate::error::{Error, Result};
use crate::motion::Skeleton;

/// The split files read, and the split each names.
pub const SPLIT_FILES: [(&str, &str); 3] = [
    ("train.txt", "train"),
    ("val.txt", "val"),
    ("test.txt", "test"),
];

/// Length of a HumanML3D feature vector for a skeleton of `joints` joints: root (4), root-relative
/// positions (3 per non-root joint), 6D rotations (6 per non-root joint), velocities (3 per joint),
/// foot contacts (4). 263 for the 22 SMPL joints.
pub fn feature_dims(joints: usize) -> usize {
    12 * joints - 1
}

/// World joint positions (metres, `frames × joints`, frame-major) from HumanML3D features.
///
/// `features` holds `frames × dims` values, frame-major, in the layout of
/// `HumanML3D: motion_representation.ipynb`: `[0]` root yaw velocity, `[1..3]` root x/z velocity in
/// the root's yaw frame, `[3]` root height, `[4..4 + 3(joints − 1)]` joints 1.. relative to the root
/// in x/z (y is the height above the floor), rotated into the root's yaw frame. As in HumanML3D's
/// `recover_from_ric`: the yaw quaternion of frame `t` is `(cos φ, 0, sin φ, 0)` with `φ` the sum
/// of `[0]` over frames `0..t` (so `[0]` is *half* the yaw change per frame, in radians: the
/// encoder stores `arcsin` of the y component of the frame-to-frame root quaternion); frame 0 has
/// yaw 0 and its root at x = z = 0. The root's x/z at frame `t` sums the velocities of frames
/// `0..t`, each turned back by the yaw of the following frame. Other features are ignored.
///
/// Panics if `dims < 4 + 3 (joints − 1)` or `features.len()` is not a multiple of `dims`.
pub fn recover_positions(features: &[f64], dims: usize, joints: usize) -> Vec<DVec3> {
    assert!(
        joints >= 1 && dims >= 4 + 3 * (joints - 1),
        "too few feature dims"
    );
    assert_eq!(features.len() % dims, 0, "features are not frames × {dims}");
    let mut out = Vec::with_capacity(features.len() / dims * joints);
    let (mut half_yaw, mut root_xz) = (0.0f64, DVec3::ZERO);
    for (t, row) in features.chunks_exact(dims).enumerate() {
        if t > 0 {
            let prev = &features[(t - 1) * dims..t * dims];
            half_yaw += prev[0];
            let back = DQuat::from_rotation_y(-2.0 * half_yaw);
            root_xz += back * DVec3::new(prev[1], 0.0, prev[2]);
        }
        let back = DQuat::from_rotation_y(-2.0 * half_yaw);
        out.push(DVec3::new(root_xz.x, row[3], root_xz.z));
        for p in points(&row[4..4 + 3 * (joints - 1)]) {
            out.push(back * p + root_xz);
        }
    }
    out
}

/// Reads every clip of the HumanML3D folder `dir` onto `skeleton` (the built-in `smpl22`, or any
/// skeleton with HumanML3D's joint order), sorted by id, at [`super::FPS`].
///
/// Errors name the file: a missing folder, a folder with neither `new_joints/` nor
/// `new_joint_vecs/`, an array of the wrong shape, an id listed in two split files.
pub fn read_humanml3d(dir: &Path, skeleton: &Skeleton) -> Result<Vec<ImportedClip>> {
    require_dir(
        dir,
        "a HumanML3D folder with new_joints/ or new_joint_vecs/",
    )?;
    let (joints_dir, vecs_dir) = (dir.join("new_joints"), dir.join("new_joint_vecs"));
    if !joints_dir.is_dir() && !vecs_dir.is_dir() {
        return Err(Error::invalid(
            dir,
            "has neither new_joints/ nor new_joint_vecs/ (expected a HumanML3D folder)",
        ));
    }
    let joints = npy_files(&joints_dir)?;
    let vecs = npy_files(&vecs_dir)?;
    let ids: BTreeSet<&String> = joints.keys().chain(vecs.keys()).collect();
    let splits = read_splits(dir)?;
    let jobs: Vec<(String, Source)> = ids
        .into_iter()
        .map(|id| {
            let source = match joints.get(id) {
                Some(p) => Source::Joints(p.clone()),
                None => Source::Features(vecs[id].clone()),
            };
            (id.clone(), source)
        })
        .collect();
    read_all(&jobs, |(id, source)| {
        let (path, positions) = source.positions(skeleton.len())?;
        let captions = read_captions(&dir.join("texts").join(format!("{id}.txt")))?;
        let split = splits.get(id).map(|s| s.to_string());
        imported(
            id.clone(),
            skeleton.clone(),
            &positions,
            captions,
            split,
            path,
        )
    })
}

/// Where one clip's motion comes from.
enum Source {
    /// `new_joints/<id>.npy`.
    Joints(PathBuf),
    /// `new_joint_vecs/<id>.npy`.
    Features(PathBuf),
}

impl Source {
    /// The file and its `frames × joints` world positions.
    fn positions(&self, joints: usize) -> Result<(&Path, Vec<DVec3>)> {
        match self {
            Source::Joints(path) => {
                let pattern = format!("(T, {joints}, 3): frames × joints × xyz");
                let (_, values) = read_shaped(path, &[None, Some(joints), Some(3)], &pattern)?;
                Ok((path, points(&values)))
            }
            Source::Features(path) => {
                let dims = feature_dims(joints);
                let pattern =
                    format!("(T, {dims}): frames × HumanML3D features of {joints} joints");
                let (_, values) = read_shaped(path, &[None, Some(dims)], &pattern)?;
                Ok((path, recover_positions(&values, dims, joints)))
            }
        }
    }
}

/// The captions of `texts/<id>.txt`: each line's text before its first `#` (a line without `#`
/// is a caption as it stands). A missing file gives no captions.
fn read_captions(path: &Path) -> Result<Vec<String>> {
    Ok(read_lines(path)?
        .unwrap_or_default()
        .iter()
        .map(|line| {
            line.split('#')
                .next()
                .unwrap_or_default()
                .trim()
                .to_string()
        })
        .filter(|c| !c.is_empty())
        .collect())
}

/// Id → split from the split files present in `dir`.
fn read_splits(dir: &Path) -> Result<HashMap<String, &'static str>> {
    let mut out: HashMap<String, &'static str> = HashMap::new();
    let mut first_file: BTreeMap<String, &str> = BTreeMap::new();
    for (file, split) in SPLIT_FILES {
        let path = dir.join(file);
        for id in read_lines(&path)?.unwrap_or_default() {
            if let Some(&other) = first_file.get(&id) {
                if other == file {
                    continue;
                }
                return Err(Error::invalid(
                    &path,
                    format!("id '{id}' is also listed in {other} (expected each id in one split)"),
                ));
            }
            first_file.insert(id.clone(), file);
            out.insert(id, split);
        }
    }
    Ok(out)
}
