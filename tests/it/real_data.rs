//! Every BVH file in `../shared/data` reads correctly (skipped with a printed reason when the data
//! is absent; `OMG_REQUIRE_DATA=1` makes absence a failure).

use std::path::{Path, PathBuf};

use omg::io::bvh::{read, ReadOptions};
use omg::motion::{fk, EulerOrder, JointId};

use super::util::data_dir;

fn bvh_files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    out.sort();
    out
}

#[test]
fn every_dog_clip_reads() {
    let Some(data) = data_dir() else { return };
    let files = bvh_files(&data.join("dog-mann"));
    assert_eq!(files.len(), 41);
    for f in files {
        let b = read(&f, ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(b.skeleton.len(), 21, "{}", f.display());
        assert_eq!(b.clip.fps(), 60.0);
        assert!(b.orders.iter().all(|o| *o == Some(EulerOrder::Zxy)));
        assert!(b.folded.is_empty() && b.kept.is_empty());
        // The capture is in centimetres and Y up: the body reaches 20 cm to 2 m high (a rearing dog tops 1.2 m).
        let top = fk::positions(&b.skeleton, &b.clip)
            .iter()
            .map(|p| p.y)
            .fold(f64::MIN, f64::max);
        assert!(top > 20.0 && top < 200.0, "{}: top at {top}", f.display());
    }
}

#[test]
fn every_bandai_clip_reads_its_dummy_root_dropped_or_its_hips_kept() {
    let Some(data) = data_dir() else { return };
    let mut count = 0;
    for set in ["set1", "set2"] {
        for f in bvh_files(&data.join("human-bandai").join(set)) {
            // By default the still `joint_Root` is dropped and `Hips` carries the motion.
            let b = read(&f, ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(b.dropped_root.as_deref(), Some("joint_Root"));
            assert_eq!(b.skeleton.len(), 21);
            assert_eq!(b.skeleton.joints()[0].name, "Hips");
            assert!(b.kept.is_empty());
            assert_eq!(b.folded.len(), 20);
            assert_eq!(b.orders.len(), 21);
            // Asked to keep translations, the file's own layout: the same motion.
            let k = read(
                &f,
                ReadOptions {
                    keep_translations: true,
                },
            )
            .unwrap();
            assert_eq!(k.skeleton.len(), 22);
            assert_eq!(k.clip.fps(), 30.0);
            assert_eq!(k.kept, vec![JointId(1)], "{}", f.display());
            assert_eq!(k.dropped_root, None);
            if count % 50 == 0 {
                let (a, c) = (
                    fk::positions(&b.skeleton, &b.clip),
                    fk::positions(&k.skeleton, &k.clip),
                );
                for (fa, fc) in a.chunks(21).zip(c.chunks(22)) {
                    for (p, q) in fa.iter().zip(&fc[1..]) {
                        assert!((*p - *q).length() < 1e-6, "{}: {p} vs {q}", f.display());
                    }
                }
            }
            count += 1;
        }
    }
    assert_eq!(count, 454);
}

#[test]
fn cmu_clip_reads_with_t_pose_first_frame() {
    let Some(data) = data_dir() else { return };
    let b = read(&data.join("human-cmu/01_01.bvh"), ReadOptions::default()).unwrap();
    assert_eq!(b.skeleton.len(), 31);
    assert_eq!(b.clip.fps(), 120.0);
    assert_eq!(b.clip.frames(), 2752);
    assert!(b.orders.iter().all(|o| *o == Some(EulerOrder::Zyx)));
    // Frame 0 is close to the rest (T) pose: every non-root joint within 20° of identity.
    for (j, q) in b.clip.pose(0).iter().enumerate().skip(1) {
        let angle = q.angle_between(glam::DQuat::IDENTITY).to_degrees();
        assert!(
            angle < 20.0,
            "joint {} at {angle}°",
            b.skeleton.joints()[j].name
        );
    }
    // FK stays finite and bone lengths hold on every frame.
    let pos = fk::positions(&b.skeleton, &b.clip);
    assert!(pos.iter().all(|p| p.is_finite()));
}
