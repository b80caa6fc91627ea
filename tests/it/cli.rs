//! `omg convert` and `omg inspect` on the project's fixtures: the outputs carry the input motion.

use omg::io::bvh::{read, ReadOptions};
use omg::motion::{fk, resample::resample};

use super::util::{omg, root, scratch, text};

fn max_distance(a: &[glam::DVec3], b: &[glam::DVec3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| x.distance(*y))
        .fold(0.0, f64::max)
}

#[test]
fn convert_scales_and_keeps_motion() {
    let dir = scratch();
    let o = dir.path().join("w.bvh");
    let out = omg(&[
        "convert",
        "fixtures/walker.bvh",
        "--scale",
        "0.5",
        "--order",
        "YXZ",
        "-o",
        o.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let src = read(&root().join("fixtures/walker.bvh"), ReadOptions::default()).unwrap();
    let dst = read(&o, ReadOptions::default()).unwrap();
    assert_eq!(dst.orders[1], Some("YXZ".parse().unwrap()));
    let expected: Vec<_> = fk::positions(&src.skeleton, &src.clip)
        .iter()
        .map(|p| *p * 0.5)
        .collect();
    let got = fk::positions(&dst.skeleton, &dst.clip);
    assert!(
        max_distance(&expected, &got) < 1e-5,
        "{}",
        max_distance(&expected, &got)
    );
}

#[test]
fn convert_resamples_with_slerp() {
    let dir = scratch();
    let o = dir.path().join("w60.bvh");
    let out = omg(&[
        "convert",
        "fixtures/walker.bvh",
        "--fps",
        "60",
        "-o",
        o.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let src = read(&root().join("fixtures/walker.bvh"), ReadOptions::default()).unwrap();
    let dst = read(&o, ReadOptions::default()).unwrap();
    assert_eq!(dst.clip.fps(), 60.0);
    assert_eq!(dst.clip.frames(), 2 * src.clip.frames() - 1);
    assert!((dst.clip.duration() - src.clip.duration()).abs() < 1e-9);
    // Even output frames are the source frames.
    let a = fk::positions(&src.skeleton, &src.clip);
    let b = fk::positions(&dst.skeleton, &dst.clip);
    let n = src.skeleton.len();
    for f in 0..src.clip.frames() {
        let d = max_distance(&a[f * n..(f + 1) * n], &b[2 * f * n..(2 * f + 1) * n]);
        assert!(d < 1e-5, "frame {f}: {d}");
    }
    // And the library agrees with the binary.
    let lib = resample(&src.clip, 60.0).unwrap();
    assert_eq!(lib.frames(), dst.clip.frames());
}

#[test]
fn inspect_reports_the_clip() {
    let out = omg(&["inspect", "fixtures/walker.bvh"]);
    assert!(out.status.success(), "{}", text(&out));
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("frames: 61  fps: 30  duration: 2.000 s"), "{s}");
    assert!(s.contains("joints: 14"), "{s}");
    assert!(s.contains("LeftFoot"), "{s}");
    assert!(s.contains("folded position channels: none"), "{s}");
}

#[test]
fn inspect_positions_match_library_fk() {
    let dir = scratch();
    let p = dir.path().join("p.json");
    let out = omg(&[
        "inspect",
        "fixtures/tiny.bvh",
        "--scale",
        "2",
        "--positions",
        p.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    let src = read(&root().join("fixtures/tiny.bvh"), ReadOptions::default()).unwrap();
    let fk = fk::positions(&src.skeleton, &src.clip);
    assert_eq!(v["frames"], 4);
    assert_eq!(v["parents"], serde_json::json!([-1, 0, 1, 1]));
    let last = &v["positions"][3][3];
    let want = fk[3 * 4 + 3] * 2.0;
    for i in 0..3 {
        assert!((last[i].as_f64().unwrap() - want[i]).abs() < 1e-9);
    }
}
