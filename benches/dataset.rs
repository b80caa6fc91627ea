//! Building the training dataset from `../shared/data` (or `OMG_DATA`), writing it and reading it
//! back. Run: `cargo bench --bench dataset`. Each figure is the median of 3 runs, printed in
//! seconds and as a ratio to reading every BVH file once (the baseline, same run).

use std::path::PathBuf;
use std::time::Instant;

use omg::data::build::{self, DomainSource};
use omg::data::store;
use omg::io::bvh::{self, ReadOptions};

fn median_s(mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..3)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[1]
}

fn bvh_files(dir: &std::path::Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("data folder") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            bvh_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "bvh") {
            out.push(p);
        }
    }
}

fn main() {
    let data = std::env::var_os("OMG_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    if !data.join("dog-mann").is_dir() {
        println!(
            "skipping: no real data at {} (set OMG_DATA)",
            data.display()
        );
        return;
    }
    let mut files = Vec::new();
    bvh_files(&data.join("dog-mann"), &mut files);
    bvh_files(&data.join("human-bandai"), &mut files);
    let keep = ReadOptions {
        keep_translations: true,
    };
    let baseline = median_s(|| {
        for f in &files {
            bvh::read(f, keep).expect("bvh");
        }
    });
    let (animal, human) = DomainSource::shared(&data).expect("builtin skeletons");
    let mut built = None;
    let build_s = median_s(|| {
        built = Some(build::build(&animal, &human, false, &|_, _, _| {}).expect("build"));
    });
    let dataset = built.expect("built").dataset;
    let dir = tempfile::tempdir().expect("temp dir");
    let write_s = median_s(|| store::write(&dataset, dir.path()).expect("write"));
    let read_s = median_s(|| {
        store::read(dir.path()).expect("read");
    });
    let threads = rayon::current_num_threads();
    println!(
        "{} BVH files, {threads} threads, median of 3 runs",
        files.len()
    );
    println!("{:<26} {:>8} {:>8}", "task", "s", "× read");
    for (label, s) in [
        ("read every bvh (baseline)", baseline),
        ("build dataset", build_s),
        ("write dataset", write_s),
        ("read dataset back", read_s),
    ] {
        println!("{label:<26} {s:>8.3} {:>8.2}", s / baseline);
    }
}
