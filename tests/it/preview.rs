//! `omg preview`: contact sheets and GIFs of real files, checked for content (not blank, the
//! body moves), repeatability, and bad input.

use std::path::Path;

use super::util::{have_text_model, omg, scratch, text, walker};
use omg::io::{write_file, ExportOptions};
use omg::preview::scene::BACKGROUND;

/// Decoded RGB pixels of a PNG file: (width, height, bytes).
fn read_png(path: &Path) -> (usize, usize, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

/// The bounding box (x0, y0, x1, y1) of the pixels of `rgb` (`w` wide) inside `x0..x1, y0..y1`
/// that are neither background nor light grey (grid, trails), and how many there are.
fn ink(
    rgb: &[u8],
    w: usize,
    area: (usize, usize, usize, usize),
) -> ((usize, usize, usize, usize), usize) {
    let (mut b, mut n) = ((usize::MAX, usize::MAX, 0, 0), 0);
    for y in area.1..area.3 {
        for x in area.0..area.2 {
            let p = &rgb[(y * w + x) * 3..(y * w + x) * 3 + 3];
            let light = p.iter().all(|&c| c >= 140) && p != BACKGROUND;
            if p == BACKGROUND || light {
                continue;
            }
            n += 1;
            b = (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y));
        }
    }
    (b, n)
}

fn walker_bvh(dir: &Path) -> std::path::PathBuf {
    let (skeleton, clip) = walker();
    let path = dir.join("walk.bvh");
    write_file(&path, &skeleton, &clip, &ExportOptions::default()).unwrap();
    path
}

#[test]
fn a_contact_sheet_shows_the_walker_moving_and_repeats_exactly() {
    let dir = scratch();
    let bvh = walker_bvh(dir.path());
    let png_path = dir.path().join("sheet.png");
    let args = [
        "preview",
        bvh.to_str().unwrap(),
        "-o",
        png_path.to_str().unwrap(),
        "--frames",
        "4",
        "--size",
        "160x240",
        "--caption",
        "a walker walks",
    ];
    let run = omg(&args);
    assert!(run.status.success(), "{}", text(&run));
    let (w, h, rgb) = read_png(&png_path);
    assert_eq!(w, 4 * 160);
    // Caption strip, then one row of cells; the side view is the top 2/5 of each cell.
    let top = h - 240;
    let side = |k: usize| ink(&rgb, w, (k * 160 + 2, top, (k + 1) * 160, top + 96));
    let (first, n_first) = side(0);
    let (last, n_last) = side(3);
    assert!(
        n_first > 150 && n_last > 150,
        "{n_first} / {n_last} body pixels"
    );
    // The walker travels several body lengths, so the side view's camera follows it
    // (issue 37): the body keeps its place in the cell.
    assert!(
        (last.0 as i64 - 3 * 160 - first.0 as i64).abs() <= 12,
        "first cell {first:?}, last {last:?}"
    );
    // The view from above keeps the whole path: there the body is further along.
    let above = |k: usize| ink(&rgb, w, (k * 160 + 2, top + 98, (k + 1) * 160, top + 225)).0;
    let (first, last) = (above(0), above(3));
    assert!(
        last.0 as i64 - 3 * 160 > first.0 as i64 + 5,
        "from above: first cell {first:?}, last {last:?}"
    );
    let bytes = std::fs::read(&png_path).unwrap();
    let again = omg(&args);
    assert!(again.status.success());
    assert_eq!(std::fs::read(&png_path).unwrap(), bytes, "not repeatable");
}

#[test]
fn a_gif_has_one_frame_per_step_and_the_body_moves() {
    let dir = scratch();
    let bvh = walker_bvh(dir.path());
    let gif_path = dir.path().join("walk.gif");
    let run = omg(&[
        "preview",
        bvh.to_str().unwrap(),
        "-o",
        gif_path.to_str().unwrap(),
        "--fps",
        "10",
        "--style",
        "stick",
    ]);
    assert!(run.status.success(), "{}", text(&run));
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(&gif_path).unwrap())
        .unwrap();
    let (w, h) = (decoder.width() as usize, decoder.height() as usize);
    assert_eq!((w, h), (320, 240));
    // Composite the frames (each after the first holds only what changed).
    let mut screen = vec![0u8; w * h * 3];
    let mut boxes = Vec::new();
    while let Some(f) = decoder.read_next_frame().unwrap() {
        for y in 0..f.height as usize {
            for x in 0..f.width as usize {
                let s = &f.buffer[(y * f.width as usize + x) * 4..][..3];
                let (sx, sy) = (f.left as usize + x, f.top as usize + y);
                screen[(sy * w + sx) * 3..][..3].copy_from_slice(s);
            }
        }
        boxes.push(ink(&screen, w, (0, 0, w / 2, h - 20)));
    }
    // The walker clip is 2 s long: 20 frames at 10 fps.
    assert_eq!(boxes.len(), 20);
    let (first, n) = boxes[0];
    let (last, _) = boxes[19];
    assert!(n > 100, "{n} body pixels");
    assert_ne!(first, last, "the body does not move");
}

#[test]
fn bad_input_is_a_clear_error_and_writes_nothing() {
    let dir = scratch();
    let bvh = walker_bvh(dir.path());
    let out = dir.path().join("x.jpg");
    let run = omg(&[
        "preview",
        bvh.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(text(&run).contains("expected .png"), "{}", text(&run));
    let missing = dir.path().join("none.bvh");
    let png = dir.path().join("x.png");
    let run = omg(&[
        "preview",
        missing.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(text(&run).contains("none.bvh"), "{}", text(&run));
    let run = omg(&[
        "preview",
        bvh.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
        "--size",
        "10x10",
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(text(&run).contains("too small"), "{}", text(&run));
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "only the BVH: {names:?}");
}

#[test]
fn a_batch_task_is_previewed_by_id_with_its_prompt() {
    if !have_text_model() {
        eprintln!("skipping: the text model is not installed (scripts/setup.sh)");
        return;
    }
    let dir = scratch();
    let out = dir.path().join("gen");
    let run = omg(&[
        "generate",
        "a dog walks forward",
        "--species",
        "dog",
        "--seconds",
        "2",
        "--formats",
        "bvh",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run));
    let manifest = out.join("manifest.json");
    let png = dir.path().join("task.png");
    let run = omg(&[
        "preview",
        manifest.to_str().unwrap(),
        "--task",
        "a-dog-walks-forward-s0",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run));
    let (w, h, rgb) = read_png(&png);
    let (_, n) = ink(&rgb, w, (0, 0, w, h));
    assert!(n > 500, "{n} pixels of ink");
    let run = omg(&[
        "preview",
        manifest.to_str().unwrap(),
        "--task",
        "nope",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(text(&run).contains("no task 'nope'"), "{}", text(&run));
    // A manifest from a newer omg is refused, not half understood.
    let mut m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&manifest).unwrap()).unwrap();
    m["omg_version"] = "99.0.0".into();
    std::fs::write(&manifest, serde_json::to_vec(&m).unwrap()).unwrap();
    let newer = dir.path().join("newer.png");
    let run = omg(&[
        "preview",
        manifest.to_str().unwrap(),
        "--task",
        "a-dog-walks-forward-s0",
        "-o",
        newer.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(text(&run).contains("newer than this omg"), "{}", text(&run));
    assert!(!newer.exists());
}

#[test]
fn a_glb_and_a_usda_preview_and_binary_usd_is_refused_clearly() {
    let dir = scratch();
    let (skeleton, clip) = walker();
    let glb = dir.path().join("walk.glb");
    write_file(&glb, &skeleton, &clip, &ExportOptions::default()).unwrap();
    let png = dir.path().join("glb.png");
    let run = omg(&[
        "preview",
        glb.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
        "--frames",
        "3",
    ]);
    assert!(run.status.success(), "{}", text(&run));
    let (w, h, rgb) = read_png(&png);
    let (_, n) = ink(&rgb, w, (0, 0, w, h));
    assert!(n > 300, "{n} pixels of ink");
    let usda = dir.path().join("walk.usda");
    write_file(&usda, &skeleton, &clip, &ExportOptions::default()).unwrap();
    let from_usd = dir.path().join("usda.png");
    let args = [
        "preview",
        usda.to_str().unwrap(),
        "-o",
        from_usd.to_str().unwrap(),
        "--frames",
        "3",
    ];
    let run = omg(&args);
    assert!(run.status.success(), "{}", text(&run));
    // The same poses from either file (glTF and USD both store no end sites).
    assert_eq!(
        std::fs::read(&from_usd).unwrap(),
        std::fs::read(&png).unwrap()
    );
    let usdc = dir.path().join("walk.usdc");
    std::fs::write(&usdc, b"PXR-USDC").unwrap();
    let run = omg(&[
        "preview",
        usdc.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(
        text(&run).contains("binary USD is not read"),
        "{}",
        text(&run)
    );
}
