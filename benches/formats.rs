//! Reading and writing a 10-minute 60 fps clip (36,000 frames) of the dog skeleton in each format.
//!
//! Run: `cargo bench --bench formats`. Each figure is the median of 5 runs, printed in
//! milliseconds and as a ratio to forward kinematics of the same clip measured in the same run
//! (the machine is noisy; ratios travel better than seconds).

use std::hint::black_box;
use std::time::Instant;

use glam::{DQuat, DVec3};
use omg::io::{bvh, encode, ExportOptions, Format};
use omg::motion::{fk, skeleton_file, Clip};

fn median_ms(mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..5)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[2]
}

fn main() {
    let skeleton = skeleton_file::builtin("dog-mann")
        .expect("builtin")
        .skeleton;
    let (fps, frames) = (60.0, 36_000);
    let n = skeleton.len();
    let mut rotations = Vec::with_capacity(frames * n);
    let mut root = Vec::with_capacity(frames);
    for f in 0..frames {
        let t = f as f64 / fps;
        root.push(DVec3::new(0.3 * t.sin(), 0.5, 1.1 * t));
        for j in 0..n {
            let p = t * (1.0 + j as f64 * 0.37);
            rotations.push(DQuat::from_euler(
                glam::EulerRot::ZXY,
                0.4 * p.sin(),
                0.3 * p.cos(),
                0.2 * (2.0 * p).sin(),
            ));
        }
    }
    let clip = Clip::new(fps, n, root, rotations).expect("clip");
    let options = ExportOptions::default();

    let baseline = median_ms(|| {
        black_box(fk::positions(&skeleton, &clip));
    });
    println!("36,000 frames × {n} joints (dog-mann), median of 5 runs");
    println!("{:<14} {:>10} {:>10} {:>12}", "task", "ms", "× FK", "bytes");
    println!(
        "{:<14} {:>10.1} {:>10.2} {:>12}",
        "fk (baseline)", baseline, 1.0, "-"
    );
    let mut bvh_text = String::new();
    for (label, format) in [
        ("write bvh", Format::Bvh),
        ("write glb", Format::Glb),
        ("write usda", Format::Usda),
    ] {
        let mut size = 0;
        let ms = median_ms(|| {
            let bytes = encode(format, &skeleton, &clip, &options).expect("encode");
            size = bytes.len();
            if format == Format::Bvh {
                bvh_text = String::from_utf8(bytes).expect("utf8");
            }
        });
        println!("{label:<14} {ms:>10.1} {:>10.2} {size:>12}", ms / baseline);
    }
    let ms = median_ms(|| {
        let file = bvh::parse(
            &bvh_text,
            std::path::Path::new("bench.bvh"),
            Default::default(),
        );
        black_box(file.expect("parse"));
    });
    println!(
        "{:<14} {ms:>10.1} {:>10.2} {:>12}",
        "read bvh",
        ms / baseline,
        bvh_text.len()
    );
}
