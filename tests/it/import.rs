//! Dataset importers (HumanML3D, AnimalML3D) on small synthetic folders in the documented layouts.

use std::path::Path;

use glam::{DQuat, DVec3};

use omg::data::import::animalml3d::{self, CONVERT_OFFSET_COMMAND, SLOTS, SMAL35_CHAINS};
use omg::data::import::humanml3d::{feature_dims, recover_positions};
use omg::data::import::{read_animalml3d, read_humanml3d, ImportedClip, FPS};
use omg::io::npy;
use omg::motion::rotation::quat_to_6d;
use omg::motion::skeleton_file::builtin;
use omg::motion::{fk, Clip, Joint, Skeleton};

use super::util::scratch;

/// A deterministic value in [−1, 1] for joint `i`, component `k`.
fn noise(i: usize, k: usize, seed: f64) -> f64 {
    let x = (i as f64 * 12.9898 + k as f64 * 78.233 + seed).sin() * 43758.5453;
    2.0 * (x - x.floor()) - 1.0
}

/// Smooth random-looking motion at 20 fps: the root walks along +Z and turns a little (yaw 0 and
/// x = z = 0 at frame 0); every other joint swings about a fixed random axis.
fn smooth_clip(skeleton: &Skeleton, frames: usize, seed: f64) -> (Clip, Vec<f64>) {
    let n = skeleton.len();
    let (mut root, mut rotations, mut yaws) = (Vec::new(), Vec::new(), Vec::new());
    for f in 0..frames {
        let t = f as f64 / FPS;
        let yaw = 0.6 * (1.3 * t).sin();
        yaws.push(yaw);
        let bob = 0.02 * (6.0 * t).cos();
        root.push(DVec3::new(0.2 * (0.9 * t).sin(), 0.9 + bob, 1.1 * t));
        rotations.push(DQuat::from_rotation_y(yaw) * DQuat::from_rotation_x(0.1 * (5.0 * t).sin()));
        for j in 1..n {
            let axis = DVec3::new(noise(j, 0, seed), noise(j, 1, seed), noise(j, 2, seed));
            let phase = std::f64::consts::PI * noise(j, 3, seed);
            let speed = 3.0 + 3.0 * noise(j, 4, seed);
            rotations.push(DQuat::from_scaled_axis(
                0.5 * axis * (speed * t + phase).sin(),
            ));
        }
    }
    (Clip::new(FPS, n, root, rotations).unwrap(), yaws)
}

fn write(path: &Path, shape: &[usize], values: &[f64]) {
    let data: Vec<f32> = values.iter().map(|&v| v as f32).collect();
    npy::write_f32(path, shape, &data).unwrap();
}

fn flat(points: &[DVec3]) -> Vec<f64> {
    points.iter().flat_map(|p| p.to_array()).collect()
}

/// `points` as written to a float32 file and read back.
fn as_f32(points: &[DVec3]) -> Vec<DVec3> {
    points.iter().map(|p| p.as_vec3().as_dvec3()).collect()
}

/// The largest distance between FK of the imported clip and `expected`, over every frame and joint.
fn fk_error(clip: &ImportedClip, expected: &[DVec3]) -> f64 {
    let got = fk::positions(&clip.skeleton, &clip.clip);
    assert_eq!(got.len(), expected.len(), "{}: frame count", clip.name);
    got.iter()
        .zip(expected)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f64::max)
}

/// Our own encoder of the HumanML3D feature layout ([0] half yaw step, [1..3] root x/z velocity in
/// the yaw frame of the next frame, [3] root height, [4..] x/z-root-relative joints in the yaw
/// frame, the rest zeros), for `T` frames of positions facing `heading` (radians about +Y, 0 at
/// frame 0, root x = z = 0 at frame 0). Gives `T − 1` rows.
fn encode_features(positions: &[DVec3], heading: &[f64], joints: usize) -> Vec<f64> {
    let dims = feature_dims(joints);
    let frames = positions.len() / joints;
    let to_local = |t: usize| DQuat::from_rotation_y(-heading[t]);
    let mut out = vec![0.0; (frames - 1) * dims];
    for t in 0..frames - 1 {
        let row = &mut out[t * dims..(t + 1) * dims];
        let (root, next) = (positions[t * joints], positions[(t + 1) * joints]);
        row[0] = -(heading[t + 1] - heading[t]) / 2.0;
        let v = to_local(t + 1) * (next - root);
        (row[1], row[2], row[3]) = (v.x, v.z, root.y);
        for j in 1..joints {
            let p = to_local(t) * (positions[t * joints + j] - DVec3::new(root.x, 0.0, root.z));
            row[4 + 3 * (j - 1)..4 + 3 * j].copy_from_slice(&p.to_array());
        }
    }
    out
}

#[test]
fn humanml3d_features_decode_like_recover_from_ric() {
    let skeleton = builtin("smpl22").unwrap().skeleton;
    let (clip, yaws) = smooth_clip(&skeleton, 30, 0.5);
    let positions = fk::positions(&skeleton, &clip);
    let features = encode_features(&positions, &yaws, 22);
    assert_eq!(feature_dims(22), 263);
    let back = recover_positions(&features, 263, 22);
    assert_eq!(back.len(), 29 * 22);
    let err = back
        .iter()
        .zip(&positions)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f64::max);
    assert!(err < 1e-9, "max error {err} m");
}

#[test]
fn imports_humanml3d() {
    let dir = scratch();
    let root = dir.path();
    let skeleton = builtin("smpl22").unwrap().skeleton;
    let (one, _) = smooth_clip(&skeleton, 30, 1.0);
    let one_pos = as_f32(&fk::positions(&skeleton, &one));
    write(
        &root.join("new_joints/000001.npy"),
        &[30, 22, 3],
        &flat(&one_pos),
    );
    let (two, yaws) = smooth_clip(&skeleton, 30, 2.0);
    let two_pos = fk::positions(&skeleton, &two);
    let features = encode_features(&two_pos, &yaws, 22);
    write(
        &root.join("new_joint_vecs/000002.npy"),
        &[29, 263],
        &features,
    );
    std::fs::create_dir_all(root.join("texts")).unwrap();
    std::fs::write(
        root.join("texts/000001.txt"),
        "a person walks forward.#a/DET person/NOUN walk/VERB forward/ADV#0.0#0.0\n\
         \n\
         someone strolls, then sways#someone/PRON stroll/VERB#0.5#1.5\n",
    )
    .unwrap();
    std::fs::write(root.join("train.txt"), "000001\n").unwrap();
    std::fs::write(root.join("test.txt"), "000002\n000099\n").unwrap();

    let clips = read_humanml3d(root, &skeleton).unwrap();
    let names: Vec<&str> = clips.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["000001", "000002"]);
    let (a, b) = (&clips[0], &clips[1]);
    assert_eq!(
        a.captions,
        ["a person walks forward.", "someone strolls, then sways"]
    );
    assert!(b.captions.is_empty());
    assert_eq!(a.split.as_deref(), Some("train"));
    assert_eq!(b.split.as_deref(), Some("test"));
    assert_eq!((a.clip.fps(), b.clip.fps()), (20.0, 20.0));
    assert_eq!((a.clip.frames(), b.clip.frames()), (30, 29));
    assert_eq!(a.skeleton, skeleton);
    let err = fk_error(a, &one_pos);
    assert!(err < 1e-4, "new_joints: max error {err} m");
    let err = fk_error(b, &two_pos[..29 * 22]);
    assert!(err < 1e-4, "new_joint_vecs: max error {err} m");
}

/// The skeleton `animal_skeleton` builds from `offsets`, for generating motion (root offset aside).
fn with_offsets(offsets: &[DVec3]) -> Skeleton {
    let base = builtin("smal35").unwrap().skeleton;
    let joints: Vec<Joint> = base
        .joints()
        .iter()
        .zip(offsets)
        .map(|(j, &offset)| Joint {
            offset,
            ..j.clone()
        })
        .collect();
    Skeleton::new("truth", joints).unwrap()
}

/// Maa frames (`T × 36 × 6`) whose reference chain FK reproduces omg's FK of `clip`: slot 0 is the
/// root's world rotation; along each chain, slot `i` turns the chain's running rotation into the
/// world rotation of `i`'s parent (which places `i` in omg's convention).
fn to_maa(skeleton: &Skeleton, clip: &Clip) -> Vec<f64> {
    let n = skeleton.len();
    let world = fk::world_transforms(skeleton, clip);
    let mut out = Vec::new();
    for f in 0..clip.frames() {
        let w = &world[f * n..(f + 1) * n];
        let mut slots = vec![DQuat::IDENTITY; n];
        slots[0] = w[0].rotation;
        for chain in SMAL35_CHAINS {
            let mut m = w[0].rotation;
            for pair in chain.windows(2) {
                slots[pair[1]] = m.inverse() * w[pair[0]].rotation;
                m = w[pair[0]].rotation;
            }
        }
        for q in slots {
            out.extend(quat_to_6d(q));
        }
        out.extend(w[0].translation.to_array());
        out.extend([0.0; 3]);
    }
    out
}

/// Writes one animal's offsets (the built-in smal35's × `scale`, joints `zero` collapsed, row 0
/// zero) and returns them as float32 values.
fn write_offsets(root: &Path, animal: &str, scale: f64, zero: &[usize]) -> Vec<DVec3> {
    let base = builtin("smal35").unwrap().skeleton;
    let offsets: Vec<DVec3> = base
        .joints()
        .iter()
        .enumerate()
        .map(|(i, j)| match i {
            0 => DVec3::ZERO,
            _ if zero.contains(&i) => DVec3::ZERO,
            _ => j.offset * scale,
        })
        .collect();
    let offsets = as_f32(&offsets);
    write(
        &root.join(format!("offsets/{animal}/offset.npy")),
        &[35, 3],
        &flat(&offsets),
    );
    offsets
}

#[test]
fn imports_animalml3d() {
    let dir = scratch();
    let root = dir.path();
    let cases = [
        ("bearVGG", "bearVGG_run", 0.9, vec![], 3.0),
        (
            "wolfAB",
            "wolfAB_walk_fast",
            1.1,
            vec![1, 27, 28, 29, 30, 31],
            4.0,
        ),
    ];
    let mut truth = Vec::new();
    for (animal, name, scale, zero, seed) in &cases {
        let offsets = write_offsets(root, animal, *scale, zero);
        let skeleton = with_offsets(&offsets);
        let (clip, _) = smooth_clip(&skeleton, 25, *seed);
        let maa = to_maa(&skeleton, &clip);
        write(
            &root.join(format!("motions/{name}.npy")),
            &[25, SLOTS, 6],
            &maa,
        );
        truth.push((offsets, fk::positions(&skeleton, &clip)));
    }
    std::fs::create_dir_all(root.join("captions")).unwrap();
    std::fs::write(
        root.join("captions/bearVGG_run.txt"),
        "a bear runs forward\n\na bear is running\na bear gallops\n",
    )
    .unwrap();

    let clips = read_animalml3d(root).unwrap();
    let names: Vec<&str> = clips.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["bearVGG_run", "wolfAB_walk_fast"]);
    assert_eq!(
        clips[0].captions,
        ["a bear runs forward", "a bear is running", "a bear gallops"]
    );
    assert!(clips[1].captions.is_empty());
    assert_eq!(clips[0].split.as_deref(), Some("test"));
    assert_eq!(clips[1].split.as_deref(), Some("train"));
    let smal = builtin("smal35").unwrap().skeleton;
    for (clip, (offsets, positions)) in clips.iter().zip(&truth) {
        assert_eq!(clip.clip.fps(), 20.0);
        assert_eq!(clip.clip.frames(), 25);
        assert_eq!(clip.skeleton.name(), clip.name.split('_').next().unwrap());
        assert_eq!(clip.skeleton.roles(), smal.roles());
        for (i, (j, s)) in clip.skeleton.joints().iter().zip(smal.joints()).enumerate() {
            assert_eq!((&j.name, j.parent), (&s.name, s.parent));
            if i > 0 {
                assert_eq!(j.offset, offsets[i], "offset of {}", j.name);
            }
        }
        let err = fk_error(clip, positions);
        assert!(err < 1e-4, "{}: max error {err} m", clip.name);
        // The reference FK of the file itself gives the same positions.
        let (_, maa) = npy::read_f64(&root.join(format!("motions/{}.npy", clip.name))).unwrap();
        let reference = animalml3d::maa_positions(&maa, offsets).unwrap();
        let err = reference
            .iter()
            .zip(positions)
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, f64::max);
        assert!(err < 1e-4, "{}: reference fk differs by {err} m", clip.name);
    }
}

fn error_text<T: std::fmt::Debug>(result: omg::Result<T>) -> String {
    result.unwrap_err().to_string()
}

#[test]
fn bad_import_inputs_name_the_file() {
    let dir = scratch();
    let root = dir.path();
    let smpl = builtin("smpl22").unwrap().skeleton;

    let missing = root.join("no-such-dataset");
    let e = error_text(read_humanml3d(&missing, &smpl));
    assert!(
        e.contains("no-such-dataset") && e.contains("folder not found"),
        "{e}"
    );
    let e = error_text(read_animalml3d(&missing));
    assert!(
        e.contains("no-such-dataset") && e.contains("folder not found"),
        "{e}"
    );
    std::fs::create_dir_all(root.join("empty")).unwrap();
    let e = error_text(read_humanml3d(&root.join("empty"), &smpl));
    assert!(e.contains("neither new_joints/ nor new_joint_vecs/"), "{e}");
    let e = error_text(read_animalml3d(&root.join("empty")));
    assert!(
        e.contains("motions") && e.contains("folder not found"),
        "{e}"
    );

    let human = root.join("human");
    write(
        &human.join("new_joints/000003.npy"),
        &[30, 21, 3],
        &[0.0; 30 * 21 * 3],
    );
    let e = error_text(read_humanml3d(&human, &smpl));
    assert!(
        e.contains("000003.npy") && e.contains("shape (30, 21, 3)") && e.contains("(T, 22, 3"),
        "{e}"
    );
    std::fs::remove_dir_all(human.join("new_joints")).unwrap();
    write(
        &human.join("new_joint_vecs/000004.npy"),
        &[10, 251],
        &[0.0; 10 * 251],
    );
    let e = error_text(read_humanml3d(&human, &smpl));
    assert!(e.contains("000004.npy") && e.contains("(T, 263)"), "{e}");

    let animal = root.join("animal");
    write_offsets(&animal, "bearVGG", 1.0, &[]);
    write(
        &animal.join("motions/bearVGG_sit.npy"),
        &[10, 35, 6],
        &[0.0; 10 * 35 * 6],
    );
    let e = error_text(read_animalml3d(&animal));
    assert!(
        e.contains("bearVGG_sit.npy") && e.contains("(T, 36, 6)"),
        "{e}"
    );
    std::fs::remove_file(animal.join("motions/bearVGG_sit.npy")).unwrap();

    write(
        &animal.join("motions/catBG_walk.npy"),
        &[2, 36, 6],
        &[0.0; 2 * 36 * 6],
    );
    std::fs::create_dir_all(animal.join("offsets/catBG")).unwrap();
    std::fs::write(
        animal.join("offsets/catBG/offset.pkl"),
        b"not really a pickle",
    )
    .unwrap();
    let e = error_text(read_animalml3d(&animal));
    let npy_path = animal.join("offsets/catBG/offset.npy");
    assert!(e.contains(&npy_path.display().to_string()), "{e}");
    assert!(
        e.contains("offset.pkl") && e.contains(CONVERT_OFFSET_COMMAND),
        "{e}"
    );
    std::fs::remove_file(animal.join("offsets/catBG/offset.pkl")).unwrap();
    let e = error_text(read_animalml3d(&animal));
    assert!(
        e.contains("offset.npy: not found") && e.contains("'catBG'"),
        "{e}"
    );

    write_offsets(&animal, "catBG", 1.0, &[]);
    let e = error_text(read_animalml3d(&animal));
    assert!(
        e.contains("catBG_walk.npy") && e.contains("not a 6D rotation"),
        "{e}"
    );
    std::fs::write(
        animal.join("motions/nounderscore.npy"),
        npy::encode_f32(&[1], &[0.0]),
    )
    .unwrap();
    let e = error_text(read_animalml3d(&animal));
    assert!(
        e.contains("nounderscore.npy") && e.contains("<animal>_<action>"),
        "{e}"
    );
}
