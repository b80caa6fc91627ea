//! Golden files for the three writers, produced by the real binary from `fixtures/tiny.bvh`.
//! `OMG_BLESS=1 cargo test` rewrites them after an intended change.

use super::util::{check_golden, omg, omg_threads, root, scratch, text};

#[test]
fn writers_match_golden_files() {
    let dir = scratch();
    let outs: Vec<_> = ["bvh", "glb", "usda"]
        .iter()
        .map(|ext| dir.path().join(format!("tiny.{ext}")))
        .collect();
    let mut args = vec!["convert", "fixtures/tiny.bvh"];
    for o in &outs {
        args.extend(["-o", o.to_str().unwrap()]);
    }
    let out = omg(&args);
    assert!(out.status.success(), "{}", text(&out));
    for o in &outs {
        let name = o.file_name().unwrap();
        check_golden(
            &root().join("fixtures/golden").join(name),
            &std::fs::read(o).unwrap(),
        );
    }
}

#[test]
fn writers_are_deterministic_across_threads() {
    let dir = scratch();
    let mut first = Vec::new();
    for threads in [1, 2, 1] {
        let o = dir.path().join(format!("w{threads}.usda"));
        let g = dir.path().join(format!("w{threads}.glb"));
        let out = omg_threads(
            &[
                "convert",
                "fixtures/walker.bvh",
                "-o",
                o.to_str().unwrap(),
                "-o",
                g.to_str().unwrap(),
            ],
            threads,
        );
        assert!(out.status.success(), "{}", text(&out));
        let bytes = (std::fs::read(&o).unwrap(), std::fs::read(&g).unwrap());
        if first.is_empty() {
            first.push(bytes);
        } else {
            assert!(
                first[0] == bytes,
                "output changed with RAYON_NUM_THREADS={threads}"
            );
        }
    }
}
