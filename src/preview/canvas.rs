//! A small software raster: an RGB image with a depth buffer, and the few primitives previews
//! draw with (thick lines, discs, flat-shaded triangles, text). Pixel centres sit half a pixel
//! in from their integer corner; y grows downward. Everything is plain integer or `f64` arithmetic in a fixed order,
//! so the same drawing gives the same bytes on every machine.

use super::font;

/// An RGB colour, 8 bits a channel.
pub type Rgb = [u8; 3];

/// An image being drawn: `width × height` RGB pixels, row-major from the top left, and a depth
/// per pixel (smaller is nearer) for [`Canvas::triangle`].
#[derive(Clone, Debug, PartialEq)]
pub struct Canvas {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width × height × 3` bytes.
    pub pixels: Vec<u8>,
    depth: Vec<f64>,
}

impl Canvas {
    /// A canvas filled with `background`, its depth buffer empty.
    pub fn new(width: usize, height: usize, background: Rgb) -> Canvas {
        Canvas {
            width,
            height,
            pixels: background.repeat(width * height),
            depth: vec![f64::INFINITY; width * height],
        }
    }

    /// Sets pixel (`x`, `y`) to `c`; outside the canvas nothing happens.
    pub fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            return;
        }
        let i = (y as usize * self.width + x as usize) * 3;
        self.pixels[i..i + 3].copy_from_slice(&c);
    }

    /// The colour of pixel (`x`, `y`).
    pub fn get(&self, x: usize, y: usize) -> Rgb {
        let i = (y * self.width + x) * 3;
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }

    /// A disc of `radius` pixels centred at (`x`, `y`).
    pub fn disc(&mut self, x: f64, y: f64, radius: f64, c: Rgb) {
        let r = radius.max(0.5);
        let (x0, x1) = ((x - r).floor() as i64, (x + r).ceil() as i64);
        let (y0, y1) = ((y - r).floor() as i64, (y + r).ceil() as i64);
        for py in y0..=y1 {
            for px in x0..=x1 {
                let (dx, dy) = (px as f64 + 0.5 - x, py as f64 + 0.5 - y);
                if dx * dx + dy * dy <= r * r {
                    self.put(px, py, c);
                }
            }
        }
    }

    /// A line from `a` to `b`, `width` pixels thick, with round ends.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], width: f64, c: Rgb) {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let steps = (dx.abs().max(dy.abs()) * 2.0).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            self.disc(a[0] + dx * t, a[1] + dy * t, width * 0.5, c);
        }
    }

    /// A filled axis-aligned rectangle, pixels `x..x + w`, `y..y + h`.
    pub fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        for py in y..y + h {
            for px in x..x + w {
                self.put(px, py, c);
            }
        }
    }

    /// A filled triangle with per-vertex depth (screen x, y and depth each), drawn where it is
    /// nearer than what the depth buffer holds.
    pub fn triangle(&mut self, v: [[f64; 3]; 3], c: Rgb) {
        let area = edge(v[0], v[1], v[2]);
        if area.abs() < 1e-12 {
            return;
        }
        let xs = v.map(|p| p[0]);
        let ys = v.map(|p| p[1]);
        let clamp_x = |t: f64| (t.max(0.0) as usize).min(self.width);
        let clamp_y = |t: f64| (t.max(0.0) as usize).min(self.height);
        let x0 = clamp_x(xs.iter().copied().fold(f64::INFINITY, f64::min).floor());
        let x1 = clamp_x(xs.iter().copied().fold(f64::NEG_INFINITY, f64::max).ceil());
        let y0 = clamp_y(ys.iter().copied().fold(f64::INFINITY, f64::min).floor());
        let y1 = clamp_y(ys.iter().copied().fold(f64::NEG_INFINITY, f64::max).ceil());
        for py in y0..y1 {
            for px in x0..x1 {
                let p = [px as f64 + 0.5, py as f64 + 0.5, 0.0];
                let w = [
                    edge(v[1], v[2], p),
                    edge(v[2], v[0], p),
                    edge(v[0], v[1], p),
                ]
                .map(|e| e / area);
                if w.iter().any(|&w| w < 0.0) {
                    continue;
                }
                let z = w[0] * v[0][2] + w[1] * v[1][2] + w[2] * v[2][2];
                let i = py * self.width + px;
                if z < self.depth[i] {
                    self.depth[i] = z;
                    self.pixels[i * 3..i * 3 + 3].copy_from_slice(&c);
                }
            }
        }
    }

    /// `text` with its top left at (`x`, `y`), each font pixel `scale × scale` pixels.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: usize, c: Rgb) {
        let s = scale.max(1) as i64;
        for (k, ch) in text.chars().enumerate() {
            let gx = x + (k * font::ADVANCE) as i64 * s;
            for (fx, fy) in font::pixels(ch) {
                self.rect(gx + fx as i64 * s, y + fy as i64 * s, s, s, c);
            }
        }
    }

    /// Copies `other` onto this canvas with its top left at (`x`, `y`).
    pub fn blit(&mut self, other: &Canvas, x: usize, y: usize) {
        for row in 0..other.height.min(self.height.saturating_sub(y)) {
            let w = other.width.min(self.width.saturating_sub(x));
            let src = &other.pixels[row * other.width * 3..(row * other.width + w) * 3];
            let at = ((y + row) * self.width + x) * 3;
            self.pixels[at..at + w * 3].copy_from_slice(src);
        }
    }
}

/// Twice the signed area of triangle `a`, `b`, `p` (x, y only).
fn edge(a: [f64; 3], b: [f64; 3], p: [f64; 3]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    const WHITE: Rgb = [255, 255, 255];
    const RED: Rgb = [200, 0, 0];
    const BLUE: Rgb = [0, 0, 200];

    fn count(c: &Canvas, colour: Rgb) -> usize {
        (0..c.height)
            .flat_map(|y| (0..c.width).map(move |x| (x, y)))
            .filter(|&(x, y)| c.get(x, y) == colour)
            .count()
    }

    #[test]
    fn a_line_covers_about_its_length_times_its_width() {
        let mut c = Canvas::new(100, 20, WHITE);
        c.line([10.0, 10.0], [90.0, 10.0], 3.0, RED);
        // 80 px long, 3 wide: on a pixel boundary the disc stamps cover 4 rows of centres.
        let n = count(&c, RED);
        assert!((240..=340).contains(&n), "{n} pixels");
        assert_eq!(c.get(50, 10), RED);
        assert_eq!(c.get(50, 2), WHITE);
    }

    #[test]
    fn the_nearer_triangle_wins_whatever_the_order() {
        let far = [[0.0, 0.0, 2.0], [20.0, 0.0, 2.0], [0.0, 20.0, 2.0]];
        let near = [[0.0, 0.0, 1.0], [0.0, 20.0, 1.0], [20.0, 0.0, 1.0]];
        let mut a = Canvas::new(20, 20, WHITE);
        a.triangle(far, RED);
        a.triangle(near, BLUE);
        let mut b = Canvas::new(20, 20, WHITE);
        b.triangle(near, BLUE);
        b.triangle(far, RED);
        assert_eq!(a, b);
        assert_eq!(a.get(3, 3), BLUE);
        assert_eq!(a.get(18, 18), WHITE);
    }

    #[test]
    fn text_and_blits_land_where_asked() {
        let mut c = Canvas::new(40, 12, WHITE);
        c.text(1, 1, "Hi", 1, RED);
        assert!(count(&c, RED) > 8);
        assert!((0..40).all(|x| c.get(x, 10) == WHITE), "below the line");
        let mut big = Canvas::new(60, 30, BLUE);
        big.blit(&c, 10, 5);
        assert_eq!(big.get(10, 5), WHITE);
        assert_eq!(big.get(9, 5), BLUE);
        assert_eq!(big.get(55, 25), BLUE);
    }
}
