//! Helpers: run the real `omg` binary, scratch directories, project paths, fixture generators.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use glam::{DQuat, DVec3};
use omg::motion::{Clip, Joint, JointId, Skeleton};

/// The project root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs `omg` with `args`.
pub fn omg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_omg"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("omg runs")
}

/// Runs `omg` with `args` on `threads` worker threads (`RAYON_NUM_THREADS`), for determinism
/// checks.
pub fn omg_threads(args: &[&str], threads: usize) -> Output {
    Command::new(env!("CARGO_BIN_EXE_omg"))
        .env("RAYON_NUM_THREADS", threads.to_string())
        .args(args)
        .current_dir(root())
        .output()
        .expect("omg runs")
}

/// Builds the dataset from the real dog and human captures under `shared` (see [`data_dir`])
/// into `out` with `omg data build` on `threads` worker threads, and asserts it succeeded.
pub fn build_dataset(shared: &Path, out: &Path, threads: usize) {
    let run = omg_threads(
        &[
            "data",
            "build",
            "--animal",
            shared.join("dog-mann").to_str().unwrap(),
            "--human",
            shared.join("human-bandai").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        threads,
    );
    assert!(run.status.success(), "{}", text(&run));
}

/// A scratch folder holding the real dataset as `ds/` (built on 2 threads), for tests that also
/// need the text model; `None` (the test returns) when the data or the text model is missing.
pub fn real_dataset() -> Option<(tempfile::TempDir, PathBuf)> {
    let shared = data_dir()?;
    if !have_text_model() {
        return None;
    }
    let dir = scratch();
    let data = dir.path().join("ds");
    build_dataset(&shared, &data, 2);
    Some((dir, data))
}

/// Stdout and stderr of `out` as one string, for assertion messages.
pub fn text(out: &Output) -> String {
    format!(
        "status: {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Whether the text model is installed; `false` with a printed reason. With
/// `OMG_REQUIRE_TEXT_MODEL=1` a missing model is a failure, not a skip.
pub fn have_text_model() -> bool {
    match omg::text::encoder::locate(None) {
        Ok(_) => true,
        Err(e) => {
            let required = std::env::var_os("OMG_REQUIRE_TEXT_MODEL").is_some_and(|v| v == "1");
            assert!(!required, "OMG_REQUIRE_TEXT_MODEL=1 but {e}");
            eprintln!("skipping: {e}");
            false
        }
    }
}

/// Every file under `dir` (relative path → bytes), leaving out `.omg/` (the resume journal).
pub fn tree(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    fn walk(base: &Path, dir: &Path, out: &mut std::collections::BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).expect("read dir") {
            let p = e.expect("entry").path();
            let rel = p
                .strip_prefix(base)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            if rel == ".omg" {
                continue;
            }
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                out.insert(rel, std::fs::read(&p).expect("read file"));
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// A fresh temporary directory.
pub fn scratch() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// Whether golden files and fixtures should be rewritten instead of compared (`OMG_BLESS=1`).
pub fn bless() -> bool {
    std::env::var_os("OMG_BLESS").is_some_and(|v| v == "1")
}

/// The shared real-data folder, or `None` with a printed reason. With `OMG_REQUIRE_DATA=1` a
/// missing folder is a failure, not a skip.
pub fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("OMG_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared/data"));
    if dir.join("dog-mann").is_dir() {
        return Some(dir);
    }
    let required = std::env::var_os("OMG_REQUIRE_DATA").is_some_and(|v| v == "1");
    assert!(
        !required,
        "OMG_REQUIRE_DATA=1 but {} has no dog-mann folder",
        dir.display()
    );
    eprintln!(
        "skipping: real data not found at {} (set OMG_DATA)",
        dir.display()
    );
    None
}

/// Compares `actual` with the file at `path`, or rewrites it when blessing.
pub fn check_golden(path: &Path, actual: &[u8]) {
    if bless() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, actual).unwrap();
        return;
    }
    let expected = std::fs::read(path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (run with OMG_BLESS=1 to create it)",
            path.display()
        )
    });
    if expected != actual {
        let tmp = std::env::temp_dir().join(format!(
            "actual-{}",
            path.file_name().unwrap().to_string_lossy()
        ));
        std::fs::write(&tmp, actual).unwrap();
        panic!(
            "{} differs from the output (written to {}); if the change is intended, rerun with OMG_BLESS=1",
            path.display(),
            tmp.display()
        );
    }
}

fn joint(name: &str, parent: Option<usize>, offset: [f64; 3], end: Option<[f64; 3]>) -> Joint {
    Joint {
        name: name.into(),
        parent: parent.map(JointId),
        offset: DVec3::from_array(offset),
        end_site: end.map(DVec3::from_array),
    }
}

/// The tiny golden-file skeleton: a root with a two-joint chain and a side branch.
pub fn tiny() -> (Skeleton, Clip) {
    let skeleton = Skeleton::new(
        "tiny",
        vec![
            joint("root", None, [0.0, 1.0, 0.0], None),
            joint("spine", Some(0), [0.0, 0.3, 0.0], None),
            joint("head", Some(1), [0.0, 0.25, 0.05], Some([0.0, 0.15, 0.0])),
            joint("arm", Some(1), [0.2, 0.2, 0.0], Some([0.3, 0.0, 0.0])),
        ],
    )
    .unwrap();
    let frames = 4;
    let mut rotations = Vec::new();
    let mut root = Vec::new();
    for f in 0..frames {
        let t = f as f64 / 3.0;
        root.push(DVec3::new(0.1 * t, 1.0, 0.25 * t));
        rotations.push(DQuat::from_rotation_y(0.4 * t));
        rotations.push(DQuat::from_rotation_x(0.2 * t));
        rotations.push(DQuat::from_euler(glam::EulerRot::ZXY, 0.1, -0.3 * t, 0.2));
        rotations.push(DQuat::from_rotation_z(1.2 * t));
    }
    (skeleton, Clip::new(30.0, 4, root, rotations).unwrap())
}

/// The walker: a small biped-like figure taking steps for 2 s at 30 fps (the README's clip).
pub fn walker() -> (Skeleton, Clip) {
    let skeleton = Skeleton::new(
        "walker",
        vec![
            joint("Hips", None, [0.0, 0.9, 0.0], None),
            joint("Spine", Some(0), [0.0, 0.12, 0.0], None),
            joint("Chest", Some(1), [0.0, 0.25, 0.0], None),
            joint("Head", Some(2), [0.0, 0.28, 0.02], Some([0.0, 0.2, 0.0])),
            joint("LeftArm", Some(2), [0.18, 0.2, 0.0], None),
            joint(
                "LeftHand",
                Some(4),
                [0.0, -0.5, 0.0],
                Some([0.0, -0.08, 0.0]),
            ),
            joint("RightArm", Some(2), [-0.18, 0.2, 0.0], None),
            joint(
                "RightHand",
                Some(6),
                [0.0, -0.5, 0.0],
                Some([0.0, -0.08, 0.0]),
            ),
            joint("LeftUpLeg", Some(0), [0.1, -0.05, 0.0], None),
            joint("LeftLeg", Some(8), [0.0, -0.42, 0.0], None),
            joint(
                "LeftFoot",
                Some(9),
                [0.0, -0.4, 0.0],
                Some([0.0, -0.03, 0.12]),
            ),
            joint("RightUpLeg", Some(0), [-0.1, -0.05, 0.0], None),
            joint("RightLeg", Some(11), [0.0, -0.42, 0.0], None),
            joint(
                "RightFoot",
                Some(12),
                [0.0, -0.4, 0.0],
                Some([0.0, -0.03, 0.12]),
            ),
        ],
    )
    .unwrap();
    let (fps, frames) = (30.0, 61);
    let mut rotations = Vec::new();
    let mut root = Vec::new();
    for f in 0..frames {
        let phase = std::f64::consts::TAU * f as f64 / 30.0;
        let swing = 0.45 * phase.sin();
        let knee = |s: f64| 0.6 * s.max(0.0);
        root.push(DVec3::new(
            0.0,
            0.9 + 0.02 * (2.0 * phase).cos(),
            1.2 * f as f64 / fps,
        ));
        let pose = [
            DQuat::from_rotation_y(0.08 * phase.sin()),
            DQuat::from_rotation_x(0.05),
            DQuat::from_rotation_y(-0.1 * phase.sin()),
            DQuat::from_rotation_x(-0.05),
            DQuat::from_rotation_x(-0.5 * swing) * DQuat::from_rotation_z(0.1),
            DQuat::from_rotation_x(-0.2),
            DQuat::from_rotation_x(0.5 * swing) * DQuat::from_rotation_z(-0.1),
            DQuat::from_rotation_x(-0.2),
            DQuat::from_rotation_x(-swing),
            DQuat::from_rotation_x(knee(phase.cos())),
            DQuat::from_rotation_x(0.1),
            DQuat::from_rotation_x(swing),
            DQuat::from_rotation_x(knee(-phase.cos())),
            DQuat::from_rotation_x(0.1),
        ];
        rotations.extend(pose);
    }
    (skeleton, Clip::new(fps, 14, root, rotations).unwrap())
}

/// Runs `omg generate` with `args` (prompt and options, `--formats bvh` among them) into `out`,
/// asserts it succeeded, and reads back the BVH of its one task.
pub fn generate_bvh(args: &[&str], out: &Path) -> omg::io::bvh::BvhFile {
    let r = omg(&[&["generate"], args, &["-o", out.to_str().unwrap()]].concat());
    assert!(r.status.success(), "{}", text(&r));
    let m = omg::batch::manifest::Manifest::read(&out.join("manifest.json")).unwrap();
    omg::io::bvh::read(&out.join(&m.tasks[0].files[0].path), Default::default()).unwrap()
}
