//! AnimalML3D (OmniMotionGPT's animal data) in the "maa" format, onto per-animal SMAL-35 skeletons.
//!
//! Layout of the dataset folder (unpacked from the `OmniMotionGPT: data/` archives):
//! - `motions/<animal>_<action>.npy`: `[T, 36, 6]` unnormalised maa motion: slots 0..34 are the
//!   6D rotations of the 35 SMAL joints (first two matrix columns), slot 35 is the root position
//!   (x, y, z) and three zeros;
//! - `offsets/<animal>/offset.npy`: `[35, 3]` parent-to-child rest vectors of that animal (the
//!   archive ships `offset.pkl`; convert it once with [`CONVERT_OFFSET_COMMAND`]);
//! - `captions/<animal>_<action>.txt`: one caption per line (missing: no captions).
//!
//! The animal is the file stem before its first `_`. Positions come from the maa forward
//! kinematics of the reference code ([`maa_positions`]); rotations on omg's skeleton are then
//! solved by inverse kinematics. Lengths stay in the dataset's units: the reference code divides
//! the joints by each animal's fitted SMAL template scale, so they are not necessarily metres.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};

use super::ImportedClip;
use super::{imported, npy_files, points, read_all, read_lines, read_shaped, require_dir};
use crate::error::{Error, Result};
use crate::motion::rotation::sixd_to_matrix;
use crate::motion::skeleton_file::builtin;
use crate::motion::{Joint, Skeleton};

/// Joints of the SMAL skeleton.
pub const JOINTS: usize = 35;

/// Slots per maa frame: one 6D rotation per joint, then the root position.
pub const SLOTS: usize = JOINTS + 1;

/// The 13 animal identities held out for testing (`ylib: ylib/deforming_things_4d/prior.py`);
/// every other animal is in the training split.
pub const HELD_OUT: [&str; 13] = [
    "bearVGG",
    "bucksYJL",
    "bullMJ6",
    "canieLTT",
    "catBG",
    "cattleAFK",
    "deer2MB",
    "deerA4K",
    "deerK5L",
    "deerLO1",
    "foxZED",
    "grizzRSS",
    "hippoDG",
];

/// The kinematic chains of the maa forward kinematics, copied as data from
/// `shared/notes/skeletons.json` (`smal35.kinematic_chain`, from `ylib: ylib/skeleton_prior.py`
/// `smal_35_kinematic_chain`). Each chain starts at an already placed joint; every chain,
/// including those starting at spine3 (6) or the head (16), restarts from the root rotation.
pub const SMAL35_CHAINS: [&[usize]; 8] = [
    &[0, 1, 2, 3, 4, 5, 6, 15, 16, 32],
    &[6, 7, 8, 9, 10],
    &[6, 11, 12, 13, 14],
    &[0, 17, 18, 19, 20],
    &[0, 21, 22, 23, 24],
    &[0, 25, 26, 27, 28, 29, 30, 31],
    &[16, 33],
    &[16, 34],
];

/// The one-line command, run inside `offsets/<animal>/`, that turns the archive's `offset.pkl`
/// into the `offset.npy` this reader needs.
pub const CONVERT_OFFSET_COMMAND: &str = "python -c \"import pickle, numpy; numpy.save('offset.npy', numpy.asarray(pickle.load(open('offset.pkl','rb')), dtype='float32'))\"";

/// The split of `animal`: `"test"` for the [`HELD_OUT`] identities, else `"train"`.
pub fn split_of(animal: &str) -> &'static str {
    if HELD_OUT.contains(&animal) {
        "test"
    } else {
        "train"
    }
}

/// World joint positions (`frames × 35`, frame-major) of maa motion `maa` (`frames × 36 × 6`
/// values) with the animal's rest vectors `offsets` (35; entry 0 is unused), by the reference
/// forward kinematics: joint 0 is the root position slot; along each of [`SMAL35_CHAINS`],
/// `M` starts as the root rotation `R(slot 0)`, then for each next joint `i`: `M ← M·R(slot i)`,
/// `pos[i] = M·offsets[i] + pos[previous joint of the chain]`.
///
/// Errors if the lengths do not match or a 6D value is not a rotation (parallel or zero halves).
pub fn maa_positions(maa: &[f64], offsets: &[DVec3]) -> Result<Vec<DVec3>> {
    let frame_len = SLOTS * 6;
    if maa.len() % frame_len != 0 || offsets.len() != JOINTS {
        return Err(Error::Argument(format!(
            "maa motion needs frames × {SLOTS} × 6 values and {JOINTS} offsets, got {} and {}",
            maa.len(),
            offsets.len()
        )));
    }
    let mut out = Vec::with_capacity(maa.len() / frame_len * JOINTS);
    let mut rot = [DMat3::IDENTITY; JOINTS];
    for (f, frame) in maa.chunks_exact(frame_len).enumerate() {
        for (s, r) in rot.iter_mut().enumerate() {
            let v: [f64; 6] = frame[s * 6..s * 6 + 6].try_into().expect("six values");
            *r = sixd_to_matrix(v);
            if !r.is_finite() {
                return Err(Error::Argument(format!(
                    "frame {f}: slot {s} holds {v:?}, which is not a 6D rotation (expected two non-parallel columns)"
                )));
            }
        }
        let mut pos = [DVec3::ZERO; JOINTS];
        pos[0] = DVec3::from_slice(&frame[JOINTS * 6..JOINTS * 6 + 3]);
        for chain in SMAL35_CHAINS {
            let mut m = rot[0];
            for pair in chain.windows(2) {
                let (prev, i) = (pair[0], pair[1]);
                m *= rot[i];
                pos[i] = m * offsets[i] + pos[prev];
            }
        }
        out.extend_from_slice(&pos);
    }
    Ok(out)
}

/// The skeleton of `animal`: names, parents and roles of the built-in `smal35`, joint offsets
/// 1..34 from `offsets` (the animal's rest vectors), leaf end sites of `smal35` scaled by the ratio
/// of total bone lengths, and a root rest offset that puts the lowest rest joint or end site on
/// y = 0 (the maa root position replaces it in every frame).
pub fn animal_skeleton(animal: &str, offsets: &[DVec3]) -> Result<Skeleton> {
    let base = builtin("smal35")?.skeleton;
    if offsets.len() != base.len() {
        return Err(Error::Argument(format!(
            "skeleton of '{animal}' needs {} offsets, got {}",
            base.len(),
            offsets.len()
        )));
    }
    let total = |v: &mut dyn Iterator<Item = DVec3>| v.skip(1).map(|o| o.length()).sum::<f64>();
    let base_total = total(&mut base.joints().iter().map(|j| j.offset));
    let scale = match total(&mut offsets.iter().copied()) {
        t if t > 0.0 && base_total > 0.0 => t / base_total,
        _ => 1.0,
    };
    let joints: Vec<Joint> = base
        .joints()
        .iter()
        .zip(offsets)
        .enumerate()
        .map(|(i, (j, &o))| Joint {
            name: j.name.clone(),
            parent: j.parent,
            offset: if i == 0 { DVec3::ZERO } else { o },
            end_site: j.end_site.map(|e| e * scale),
        })
        .collect();
    let skeleton = Skeleton::new(animal, joints)?;
    let rest = skeleton.rest_positions();
    let lowest = skeleton
        .joints()
        .iter()
        .zip(&rest)
        .map(|(j, p)| j.end_site.map_or(p.y, |e| p.y.min(p.y + e.y)))
        .fold(f64::INFINITY, f64::min);
    let skeleton = skeleton.with_root_offset(DVec3::new(0.0, -lowest, 0.0));
    match base.roles() {
        Some(roles) => skeleton.with_roles(roles.clone()),
        None => Ok(skeleton),
    }
}

/// Reads every clip of the AnimalML3D folder `dir`, sorted by name, at [`super::FPS`], each on
/// its animal's skeleton ([`animal_skeleton`]) with the split of [`split_of`].
///
/// Errors name the file: a missing `dir` or `motions/`, a motion name without `_`, a missing
/// `offset.npy` (with the conversion command when `offset.pkl` is there), arrays of the wrong
/// shape, 6D values that are not rotations.
pub fn read_animalml3d(dir: &Path) -> Result<Vec<ImportedClip>> {
    require_dir(
        dir,
        "an AnimalML3D folder with motions/, offsets/ and captions/",
    )?;
    let motions_dir = dir.join("motions");
    require_dir(&motions_dir, "<animal>_<action>.npy maa motions")?;
    let motions = npy_files(&motions_dir)?;
    let mut jobs: Vec<(String, String, PathBuf)> = Vec::with_capacity(motions.len());
    for (name, path) in motions {
        let animal = match name.split_once('_') {
            Some((a, _)) if !a.is_empty() => a.to_string(),
            _ => {
                return Err(Error::invalid(
                    &path,
                    "file name is not <animal>_<action>.npy",
                ))
            }
        };
        jobs.push((name, animal, path));
    }
    let mut skeletons: BTreeMap<String, Skeleton> = BTreeMap::new();
    for (_, animal, _) in &jobs {
        if !skeletons.contains_key(animal) {
            let (path, offsets) = read_offsets(dir, animal)?;
            let skeleton = animal_skeleton(animal, &offsets)
                .map_err(|e| Error::invalid(&path, e.to_string()))?;
            skeletons.insert(animal.clone(), skeleton);
        }
    }
    read_all(&jobs, |(name, animal, path)| {
        let skeleton = &skeletons[animal];
        let pattern = format!("(T, {SLOTS}, 6): frames × (35 joint rotations + root position) × 6");
        let (_, maa) = read_shaped(path, &[None, Some(SLOTS), Some(6)], &pattern)?;
        let offsets: Vec<DVec3> = skeleton.joints().iter().map(|j| j.offset).collect();
        let positions =
            maa_positions(&maa, &offsets).map_err(|e| Error::invalid(path, e.to_string()))?;
        let captions_path = dir.join("captions").join(format!("{name}.txt"));
        let captions = read_lines(&captions_path)?.unwrap_or_default();
        let split = Some(split_of(animal).to_string());
        imported(
            name.clone(),
            skeleton.clone(),
            &positions,
            captions,
            split,
            path,
        )
    })
}

/// The file and rest vectors of `offsets/<animal>/offset.npy`.
fn read_offsets(dir: &Path, animal: &str) -> Result<(PathBuf, Vec<DVec3>)> {
    let folder = dir.join("offsets").join(animal);
    let path = folder.join("offset.npy");
    if !path.is_file() {
        let message = if folder.join("offset.pkl").is_file() {
            format!(
                "not found, but offset.pkl is there; convert it once, in {}, with: {CONVERT_OFFSET_COMMAND}",
                folder.display()
            )
        } else {
            format!("not found (expected the {JOINTS}×3 rest offsets of animal '{animal}')")
        };
        return Err(Error::invalid(&path, message));
    }
    let (_, values) = read_shaped(&path, &[Some(JOINTS), Some(3)], "(35, 3): joints × xyz")?;
    Ok((path, points(&values)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chains_follow_the_smal35_parents_and_cover_every_joint_once() {
        let s = builtin("smal35").unwrap().skeleton;
        let mut seen = vec![0; JOINTS];
        for chain in SMAL35_CHAINS {
            for pair in chain.windows(2) {
                assert_eq!(
                    s.joint(crate::motion::JointId(pair[1])).parent.unwrap().0,
                    pair[0]
                );
                seen[pair[1]] += 1;
            }
        }
        assert_eq!(seen[0], 0);
        assert!(seen[1..].iter().all(|&n| n == 1), "{seen:?}");
    }

    #[test]
    fn identity_maa_gives_the_rest_pose() {
        let s = builtin("smal35").unwrap().skeleton;
        let offsets: Vec<DVec3> = s.joints().iter().map(|j| j.offset).collect();
        let mut frame = [0.0; SLOTS * 6].to_vec();
        for slot in 0..JOINTS {
            frame[slot * 6] = 1.0;
            frame[slot * 6 + 4] = 1.0;
        }
        frame[JOINTS * 6..JOINTS * 6 + 3].copy_from_slice(&offsets[0].to_array());
        let pos = maa_positions(&frame, &offsets).unwrap();
        for (a, b) in pos.iter().zip(s.rest_positions()) {
            assert!(a.distance(b) < 1e-12);
        }
        assert!(maa_positions(&[0.0; SLOTS * 6], &offsets).is_err());
    }

    #[test]
    fn held_out_animals_are_the_test_split() {
        assert_eq!(split_of("hippoDG"), "test");
        assert_eq!(split_of("bear3EP"), "train");
    }
}
