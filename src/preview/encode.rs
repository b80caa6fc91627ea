//! Preview files: PNG (one picture), GIF (an animation, palette exact: previews draw with a
//! small fixed set of colours) and MP4 (frames piped to `ffmpeg`, when it is on PATH). PNG and
//! GIF come back as bytes for `io::atomic::write_atomic`; the MP4 is written to a temporary
//! name beside the target and renamed into place.

use std::borrow::Cow;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

use crate::error::{Error, Result};

use super::canvas::Canvas;

/// The PNG bytes of `picture` (8-bit RGB, no metadata, so no timestamp).
pub fn png(picture: &Canvas) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, picture.width as u32, picture.height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let fail = |e: png::EncodingError| Error::Argument(format!("cannot encode the PNG: {e}"));
    let mut writer = enc.write_header().map_err(fail)?;
    writer.write_image_data(&picture.pixels).map_err(fail)?;
    writer.finish().map_err(fail)?;
    Ok(bytes)
}

/// The GIF bytes of `frames` (all the same size) shown at `fps`, looping forever. The palette
/// holds the colours in order of first appearance.
pub fn gif(frames: &[Canvas], fps: f64) -> Result<Vec<u8>> {
    let first = frames
        .first()
        .ok_or_else(|| Error::Argument("an animation needs at least one frame".into()))?;
    let (w, h) = (first.width, first.height);
    if w > u16::MAX as usize || h > u16::MAX as usize {
        return Err(Error::Argument(format!("{w}×{h} is too large for a GIF")));
    }
    let mut palette: Vec<[u8; 3]> = Vec::new();
    let mut lookup = std::collections::HashMap::new();
    let mut indexed = Vec::with_capacity(frames.len());
    for f in frames {
        if (f.width, f.height) != (w, h) {
            return Err(Error::Argument("animation frames differ in size".into()));
        }
        let mut idx = Vec::with_capacity(w * h);
        for px in f.pixels.chunks_exact(3) {
            let c = [px[0], px[1], px[2]];
            let i = *lookup.entry(c).or_insert_with(|| {
                palette.push(c);
                palette.len() - 1
            });
            if i > 255 {
                return Err(Error::Argument(format!(
                    "the animation uses more than 256 colours ({})",
                    palette.len()
                )));
            }
            idx.push(i as u8);
        }
        indexed.push(idx);
    }
    // A GIF palette has a power-of-two size of at least 2.
    let size = palette.len().max(2).next_power_of_two();
    palette.resize(size, [0, 0, 0]);
    let flat: Vec<u8> = palette.iter().flatten().copied().collect();
    let fail = |e: gif::EncodingError| Error::Argument(format!("cannot encode the GIF: {e}"));
    let mut bytes = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut bytes, w as u16, h as u16, &flat).map_err(fail)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(fail)?;
        let delay = (100.0 / fps).round().clamp(2.0, 65535.0) as u16;
        for (k, idx) in indexed.iter().enumerate() {
            // After the first frame only the rectangle that changed is stored (the frame
            // before stays underneath), which makes a GIF several times smaller and faster.
            let (x0, y0, x1, y1) = match k {
                0 => (0, 0, w, h),
                _ => changed(&indexed[k - 1], idx, w, h).unwrap_or((0, 0, 1, 1)),
            };
            let rect: Vec<u8> = (y0..y1)
                .flat_map(|y| idx[y * w + x0..y * w + x1].iter().copied())
                .collect();
            let frame = gif::Frame {
                left: x0 as u16,
                top: y0 as u16,
                width: (x1 - x0) as u16,
                height: (y1 - y0) as u16,
                delay,
                dispose: gif::DisposalMethod::Keep,
                buffer: Cow::Owned(rect),
                ..gif::Frame::default()
            };
            enc.write_frame(&frame).map_err(fail)?;
        }
    }
    Ok(bytes)
}

/// The smallest rectangle `(x0, y0, x1, y1)` (ends exclusive) holding every pixel where `a`
/// and `b` (`w × h` indices) differ; `None` when they are the same.
fn changed(a: &[u8], b: &[u8], w: usize, h: usize) -> Option<(usize, usize, usize, usize)> {
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for y in 0..h {
        let (ra, rb) = (&a[y * w..(y + 1) * w], &b[y * w..(y + 1) * w]);
        if ra == rb {
            continue;
        }
        let first = ra.iter().zip(rb).position(|(p, q)| p != q).unwrap_or(0);
        let last = w - ra
            .iter()
            .rev()
            .zip(rb.iter().rev())
            .position(|(p, q)| p != q)
            .unwrap_or(0);
        (x0, x1) = (x0.min(first), x1.max(last));
        (y0, y1) = (y0.min(y), y + 1);
    }
    (x1 > x0).then_some((x0, y0, x1, y1))
}

/// Writes `frames` at `fps` to `path` as H.264 MP4 through `ffmpeg` (single-threaded, bit-exact
/// flags), via a temporary file renamed into place. A clear error when `ffmpeg` is not on PATH.
pub fn mp4(frames: &[Canvas], fps: f64, path: &Path) -> Result<()> {
    let first = frames
        .first()
        .ok_or_else(|| Error::Argument("an animation needs at least one frame".into()))?;
    let tmp = path.with_extension("partial.mp4");
    let mut child = Command::new("ffmpeg")
        .args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24"])
        .args(["-s", &format!("{}x{}", first.width, first.height)])
        .args(["-r", &format!("{fps}"), "-i", "-"])
        .args(["-c:v", "libx264", "-pix_fmt", "yuv420p", "-threads", "1"])
        .args(["-fflags", "+bitexact", "-flags:v", "+bitexact"])
        .arg(&tmp)
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => Error::Argument(
                "MP4 previews need ffmpeg on PATH, and none was found: install ffmpeg, or write .gif or .png".into(),
            ),
            _ => Error::Io {
                path: "ffmpeg".into(),
                source: e,
            },
        })?;
    let mut stdin = child.stdin.take().expect("piped");
    for f in frames {
        if stdin.write_all(&f.pixels).is_err() {
            break;
        }
    }
    drop(stdin);
    let out = child.wait_with_output().map_err(|e| Error::Io {
        path: "ffmpeg".into(),
        source: e,
    })?;
    if !out.status.success() {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::Argument(format!(
            "ffmpeg failed writing {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    std::fs::rename(&tmp, path).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_and_gif_start_with_their_signatures_and_repeat_exactly() {
        let mut a = Canvas::new(8, 6, [10, 20, 30]);
        a.put(2, 2, [200, 0, 0]);
        let p = png(&a).unwrap();
        assert_eq!(&p[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(p, png(&a).unwrap());
        let g = gif(&[a.clone(), Canvas::new(8, 6, [10, 20, 30])], 20.0).unwrap();
        assert_eq!(&g[..6], b"GIF89a");
        assert_eq!(
            g,
            gif(&[a.clone(), Canvas::new(8, 6, [10, 20, 30])], 20.0).unwrap()
        );
        assert!(gif(&[], 20.0).is_err());
        let (p, q) = (vec![0u8; 12], {
            let mut q = vec![0u8; 12];
            q[5] = 1;
            q[10] = 1;
            q
        });
        // Pixels (1, 1) and (2, 2) of a 4 × 3 picture.
        assert_eq!(changed(&p, &q, 4, 3), Some((1, 1, 3, 3)));
        assert_eq!(changed(&p, &p, 4, 3), None);
        assert!(gif(&[a, Canvas::new(4, 4, [0, 0, 0])], 20.0).is_err());
    }
}
