//! Preview speed (release build, one thread): a 9-frame contact sheet and a 6-second 30 fps
//! 320×240 GIF of a walking dog, each split into drawing and encoding, against the issue's
//! targets (sheet under 0.1 s, GIF under 0.5 s on one core) and as shares of the GIF's time
//! measured in the same run. Run: `cargo bench --bench preview`. Medians of 5.

use std::time::Instant;

use glam::{DQuat, DVec3};

use omg::motion::Clip;
use omg::preview::{self, encode, scene::Style, AnimationOptions, SheetOptions};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time<T>(mut f: impl FnMut() -> T) -> f64 {
    median(
        (0..5)
            .map(|_| {
                let s = Instant::now();
                std::hint::black_box(f());
                s.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// The dog walking forward 6 s at 30 fps, its legs swinging.
fn walk() -> (omg::Skeleton, Clip) {
    let skeleton = omg::species::find("dog")
        .expect("dog")
        .skeleton()
        .expect("skeleton");
    let n = skeleton.len();
    let y = skeleton.joints()[0].offset.y;
    let legs: Vec<usize> = ["LeftArm", "RightArm", "LeftUpLeg", "RightUpLeg"]
        .iter()
        .map(|j| skeleton.find(j).expect("leg").0)
        .collect();
    let (mut root, mut rotations) = (Vec::new(), Vec::new());
    for f in 0..180 {
        let t = f as f64 / 30.0;
        root.push(DVec3::new(0.0, y, 0.8 * t));
        let mut pose = vec![DQuat::IDENTITY; n];
        for (k, &j) in legs.iter().enumerate() {
            let phase = if k % 3 == 0 {
                0.0
            } else {
                std::f64::consts::PI
            };
            pose[j] = DQuat::from_rotation_x(0.4 * (6.0 * t + phase).sin());
        }
        rotations.extend(pose);
    }
    let clip = Clip::new(30.0, n, root, rotations).expect("clip");
    (skeleton, clip)
}

fn main() {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .ok();
    let (skeleton, clip) = walk();
    for style in [Style::Body, Style::Stick] {
        let sheet_opts = SheetOptions {
            style,
            caption: Some("a dog walks forward".into()),
            ..SheetOptions::default()
        };
        let anim_opts = AnimationOptions {
            fps: 30.0,
            style,
            caption: Some("a dog walks forward".into()),
            ..AnimationOptions::default()
        };
        let sheet = preview::sheet(&skeleton, &clip, &sheet_opts).expect("sheet");
        let t_sheet = time(|| preview::sheet(&skeleton, &clip, &sheet_opts).expect("sheet"));
        let t_png = time(|| encode::png(&sheet).expect("png"));
        let frames = preview::animation(&skeleton, &clip, &anim_opts).expect("frames");
        let t_draw = time(|| preview::animation(&skeleton, &clip, &anim_opts).expect("frames"));
        let t_gif = time(|| encode::gif(&frames, 30.0).expect("gif"));
        let gif_total = t_draw + t_gif;
        let bytes = encode::gif(&frames, 30.0).expect("gif").len();
        println!("style {style:?}:");
        println!(
            "  contact sheet, 9 frames {}×{}: draw {:.1} ms + PNG {:.1} ms = {:.1} ms (target < 100 ms)",
            sheet.width,
            sheet.height,
            t_sheet * 1e3,
            t_png * 1e3,
            (t_sheet + t_png) * 1e3
        );
        println!(
            "  GIF, {} frames 320×240: draw {:.1} ms ({:.0} %) + encode {:.1} ms ({:.0} %) = {:.1} ms (target < 500 ms), {} KiB",
            frames.len(),
            t_draw * 1e3,
            100.0 * t_draw / gif_total,
            t_gif * 1e3,
            100.0 * t_gif / gif_total,
            gif_total * 1e3,
            bytes / 1024
        );
    }
}
