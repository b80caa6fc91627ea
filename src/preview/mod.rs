//! Previews: pictures of a clip to judge its motion without a 3-D package — a contact sheet
//! (PNG) of evenly spaced frames from the side and from above, and an animation (GIF, or MP4
//! through `ffmpeg`) of the whole clip. Pure CPU, no display; the same clip and options give
//! the same bytes.
//!
//! - [`canvas`]: the software raster (lines, discs, depth-tested triangles, text).
//! - [`scene`]: views, framing, floor grid, trails, stick figure and proxy body.
//! - [`encode`]: PNG, GIF and MP4 files.
//! - [`font`]: the 5×7 caption font.

pub mod canvas;
pub mod encode;
pub mod font;
pub mod scene;

use crate::error::{Error, Result};
use crate::motion::{Clip, Skeleton};

use canvas::Canvas;
use scene::{Scene, Style, View, BACKGROUND, INK};

/// Height of a caption line at scale 1, pixels (the font and a pixel each side).
const LINE: usize = font::HEIGHT + 3;

/// What a contact sheet shows.
#[derive(Clone, Debug, PartialEq)]
pub struct SheetOptions {
    /// Frames shown, evenly spaced from the first to the last (at least 1).
    pub frames: usize,
    /// Cells per row (the frames wrap onto more rows).
    pub columns: usize,
    /// One cell (a side view over a top view), pixels.
    pub cell: (usize, usize),
    /// Stick figure or proxy body.
    pub style: Style,
    /// The caption over the sheet (the prompt), if any.
    pub caption: Option<String>,
}

impl Default for SheetOptions {
    fn default() -> Self {
        SheetOptions {
            frames: 9,
            columns: 9,
            cell: (200, 300),
            style: Style::Body,
            caption: None,
        }
    }
}

/// What an animation shows.
#[derive(Clone, Debug, PartialEq)]
pub struct AnimationOptions {
    /// Frames per second of the animation (the clip is sampled at these times).
    pub fps: f64,
    /// The picture (a side view beside a top view, a caption under them), pixels.
    pub size: (usize, usize),
    /// Stick figure or proxy body.
    pub style: Style,
    /// The caption (the prompt), if any; the frame number is always shown.
    pub caption: Option<String>,
}

impl Default for AnimationOptions {
    fn default() -> Self {
        AnimationOptions {
            fps: 20.0,
            size: (320, 240),
            style: Style::Body,
            caption: None,
        }
    }
}

/// The frames of a contact sheet of `frames` frames from a clip of `total`: evenly spaced,
/// first and last included.
pub fn sheet_frames(total: usize, frames: usize) -> Vec<usize> {
    let n = frames.max(1).min(total.max(1));
    if n == 1 || total <= 1 {
        return vec![0; n];
    }
    (0..n)
        .map(|k| ((k * (total - 1)) as f64 / (n - 1) as f64).round() as usize)
        .collect()
}

/// The contact sheet of `clip` on `skeleton`.
pub fn sheet(skeleton: &Skeleton, clip: &Clip, opts: &SheetOptions) -> Result<Canvas> {
    check_clip(clip)?;
    let (cw, ch) = opts.cell;
    if cw < 32 || ch < 48 {
        return Err(Error::Argument(format!(
            "a contact sheet cell of {cw}×{ch} pixels is too small (at least 32×48)"
        )));
    }
    let scene = Scene::new(skeleton, clip);
    let frames = sheet_frames(scene.frames(), opts.frames);
    let columns = opts.columns.clamp(1, frames.len());
    let rows = frames.len().div_ceil(columns);
    let top = if opts.caption.is_some() { 2 * LINE } else { 0 };
    let mut sheet = Canvas::new(columns * cw, top + rows * ch, BACKGROUND);
    if let Some(c) = &opts.caption {
        sheet.text(6, 5, &fit(c, columns * cw - 12, 2), 2, INK);
    }
    let (side_h, top_h) = (ch * 2 / 5, ch - ch * 2 / 5 - LINE);
    let side = scene.frame(View::Side, cw, side_h);
    let above = scene.frame(View::Top, cw, top_h);
    let (side_back, above_back) = (scene.backdrop(&side), scene.backdrop(&above));
    let seconds = |f: usize| f as f64 / clip.fps();
    let follows = scene.follows();
    for (k, &f) in frames.iter().enumerate() {
        let (x, y) = ((k % columns) * cw, top + (k / columns) * ch);
        // A travelling animal: the side view's camera follows it.
        let (side, mut cell) = match follows {
            true => {
                let at = scene.follow(cw, side_h, f);
                (at, scene.backdrop(&at))
            }
            false => (side, side_back.clone()),
        };
        scene.draw_pose(&mut cell, &side, f, opts.style);
        sheet.blit(&cell, x, y);
        let mut cell = above_back.clone();
        scene.draw_pose(&mut cell, &above, f, opts.style);
        sheet.blit(&cell, x, y + side_h);
        let label = format!("frame {f}  {:.2} s", seconds(f));
        sheet.text(x as i64 + 4, (y + ch - LINE + 2) as i64, &label, 1, INK);
        // Cell borders.
        sheet.rect(x as i64, y as i64, 1, ch as i64, scene::GRID);
    }
    Ok(sheet)
}

/// The animation of `clip` on `skeleton`: one picture per frame at `opts.fps`.
pub fn animation(skeleton: &Skeleton, clip: &Clip, opts: &AnimationOptions) -> Result<Vec<Canvas>> {
    check_clip(clip)?;
    let (w, h) = opts.size;
    if w < 64 || h < 48 {
        return Err(Error::Argument(format!(
            "an animation of {w}×{h} pixels is too small (at least 64×48)"
        )));
    }
    if !(opts.fps.is_finite() && opts.fps > 0.0 && opts.fps <= 100.0) {
        return Err(Error::Argument(format!(
            "preview fps {} is out of range (expected more than 0 and at most 100)",
            opts.fps
        )));
    }
    let scene = Scene::new(skeleton, clip);
    let view_h = h - 2 * LINE;
    let half = w / 2;
    let side = scene.frame(View::Side, half, view_h);
    let above = scene.frame(View::Top, w - half, view_h);
    let (side_back, above_back) = (scene.backdrop(&side), scene.backdrop(&above));
    let count = ((clip.duration() * opts.fps).round() as usize).max(1);
    let follows = scene.follows();
    let mut out = Vec::with_capacity(count);
    for k in 0..count {
        let f = ((k as f64 / opts.fps) * clip.fps()).round() as usize;
        let f = f.min(clip.frames() - 1);
        let mut picture = Canvas::new(w, h, BACKGROUND);
        let (side, mut cell) = match follows {
            true => {
                let at = scene.follow(half, view_h, f);
                (at, scene.backdrop(&at))
            }
            false => (side, side_back.clone()),
        };
        scene.draw_pose(&mut cell, &side, f, opts.style);
        picture.blit(&cell, 0, 0);
        let mut cell = above_back.clone();
        scene.draw_pose(&mut cell, &above, f, opts.style);
        picture.blit(&cell, half, 0);
        picture.rect(half as i64, 0, 1, view_h as i64, scene::GRID);
        let label = format!("frame {f}/{}", clip.frames());
        picture.text(4, (view_h + 2) as i64, &label, 1, INK);
        if let Some(c) = &opts.caption {
            picture.text(4, (view_h + LINE + 1) as i64, &fit(c, w - 8, 1), 1, INK);
        }
        out.push(picture);
    }
    Ok(out)
}

fn check_clip(clip: &Clip) -> Result<()> {
    if clip.frames() == 0 {
        return Err(Error::Argument("the clip has no frames to preview".into()));
    }
    Ok(())
}

/// `text` shortened with "..." to fit `width` pixels at `scale`.
fn fit(text: &str, width: usize, scale: usize) -> String {
    let max = (width / scale.max(1) + 1) / font::ADVANCE;
    if text.chars().count() <= max {
        return text.to_string();
    }
    let keep: String = text.chars().take(max.saturating_sub(3)).collect();
    format!("{keep}...")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sheet_frames_span_the_clip() {
        assert_eq!(sheet_frames(100, 5), [0, 25, 50, 74, 99]);
        assert_eq!(sheet_frames(3, 9), [0, 1, 2]);
        assert_eq!(sheet_frames(1, 4), [0]);
        assert_eq!(sheet_frames(10, 1), [0]);
    }

    #[test]
    fn long_captions_are_cut_to_fit() {
        assert_eq!(fit("short", 200, 1), "short");
        let cut = fit(&"x".repeat(100), 60, 1);
        assert!(
            cut.ends_with("...") && font::text_width(&cut) <= 60,
            "{cut}"
        );
    }
}
