//! Layer normalisation over the last dimension, and the exact (erf) GELU.

use rayon::prelude::*;

use super::{add_into, exp, pool, reduce_chunk, row_chunk};

/// Added to the variance before the square root (as in [`crate::model::layers::LayerNorm`]).
pub const EPS: f32 = 1e-5;

/// What the backward pass of a layer norm needs: the normalised rows `x̂` `(r × d)` and each
/// row's `1/σ` `(r)`.
#[derive(Clone, Debug, Default)]
pub struct NormSaved {
    /// `(x − mean) / σ`, `(r × d)`.
    pub xhat: Vec<f32>,
    /// `1 / √(var + EPS)` per row.
    pub rstd: Vec<f32>,
}

impl NormSaved {
    /// Gives the buffers back to [`pool`].
    pub fn recycle(self) {
        pool::recycle(self.xhat);
        pool::recycle(self.rstd);
    }
}

/// `y = x̂·w + b` per row of `x` `(r × d)`, `d = w.len()`; `y` is overwritten.
pub fn layer_norm(x: &[f32], w: &[f32], b: &[f32], y: &mut [f32]) -> NormSaved {
    let d = w.len();
    let rows = x.len() / d;
    let mut saved = NormSaved {
        xhat: pool::scratch(x.len()),
        rstd: pool::scratch(rows),
    };
    let chunk = row_chunk(rows);
    y.par_chunks_mut(chunk * d)
        .zip(saved.xhat.par_chunks_mut(chunk * d))
        .zip(saved.rstd.par_chunks_mut(chunk))
        .zip(x.par_chunks(chunk * d))
        .for_each(|(((yc, hc), rc), xc)| {
            for (((yr, hr), r), xr) in yc
                .chunks_mut(d)
                .zip(hc.chunks_mut(d))
                .zip(rc.iter_mut())
                .zip(xc.chunks(d))
            {
                *r = normalise(xr, w, b, yr, Some(hr));
            }
        });
    saved
}

/// One row of [`layer_norm`]: `y = x̂·w + b`, `x̂` into `xhat` when given; returns `1/σ`.
#[inline]
pub fn normalise(x: &[f32], w: &[f32], b: &[f32], y: &mut [f32], xhat: Option<&mut [f32]>) -> f32 {
    let d = w.len();
    let mean = x.iter().sum::<f32>() / d as f32;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / d as f32;
    let s = 1.0 / (var + EPS).sqrt();
    match xhat {
        Some(hr) => {
            for k in 0..d {
                let h = (x[k] - mean) * s;
                hr[k] = h;
                y[k] = h * w[k] + b[k];
            }
        }
        None => {
            for k in 0..d {
                y[k] = (x[k] - mean) * s * w[k] + b[k];
            }
        }
    }
    s
}

/// Gradient of [`layer_norm`]: `dx` `(r × d)` overwritten from the output gradient `g`;
/// `dw`, `db` `(d)` accumulated.
pub fn layer_norm_backward(
    g: &[f32],
    saved: &NormSaved,
    w: &[f32],
    dx: &mut [f32],
    dw: &mut [f32],
    db: &mut [f32],
) {
    let d = w.len();
    let chunk = row_chunk(saved.rstd.len());
    dx.par_chunks_mut(chunk * d)
        .zip(g.par_chunks(chunk * d))
        .zip(saved.xhat.par_chunks(chunk * d))
        .zip(saved.rstd.par_chunks(chunk))
        .for_each(|(((dc, gc), hc), rc)| {
            for (((dr, gr), hr), &s) in dc
                .chunks_mut(d)
                .zip(gc.chunks(d))
                .zip(hc.chunks(d))
                .zip(rc.iter())
            {
                let (mut m1, mut m2) = (0f32, 0f32);
                for k in 0..d {
                    let dh = gr[k] * w[k];
                    m1 += dh;
                    m2 += dh * hr[k];
                }
                m1 /= d as f32;
                m2 /= d as f32;
                for k in 0..d {
                    dr[k] = s * (gr[k] * w[k] - m1 - hr[k] * m2);
                }
            }
        });
    let chunk = reduce_chunk(saved.rstd.len());
    let parts: Vec<(Vec<f32>, Vec<f32>)> = g
        .par_chunks(chunk * d)
        .zip(saved.xhat.par_chunks(chunk * d))
        .map(|(gc, hc)| {
            let (mut pw, mut pb) = (vec![0f32; d], vec![0f32; d]);
            for (gr, hr) in gc.chunks(d).zip(hc.chunks(d)) {
                for k in 0..d {
                    pw[k] += gr[k] * hr[k];
                    pb[k] += gr[k];
                }
            }
            (pw, pb)
        })
        .collect();
    for (pw, pb) in parts {
        add_into(dw, &pw);
        add_into(db, &pb);
    }
}

/// `erf(x)` to within 1.5e-7 (Abramowitz & Stegun 7.1.26), and `exp(−x²)` from the same pass.
fn erf_and_gauss(x: f32) -> (f32, f32) {
    let a = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * a);
    let poly = t
        * (0.254_829_6
            + t * (-0.284_496_74 + t * (1.421_413_7 + t * (-1.453_152 + t * 1.061_405_4))));
    let g = exp(-a * a);
    let e = 1.0 - poly * g;
    (if x < 0.0 { -e } else { e }, g)
}

/// Elements per parallel work item of an elementwise kernel over `n` elements.
fn elementwise_chunk(n: usize) -> usize {
    n.div_ceil(16).clamp(1024, 65536)
}

const FRAC_1_SQRT_2: f32 = std::f32::consts::FRAC_1_SQRT_2;
/// `1 / √(2π)`.
const FRAC_1_SQRT_2PI: f32 = 0.398_942_3;

/// `y = x·Φ(x) = ½·x·(1 + erf(x/√2))`, elementwise; `y` is overwritten.
pub fn gelu(x: &[f32], y: &mut [f32]) {
    let chunk = elementwise_chunk(x.len());
    y.par_chunks_mut(chunk)
        .zip(x.par_chunks(chunk))
        .for_each(|(yc, xc)| {
            for (y, &x) in yc.iter_mut().zip(xc) {
                *y = gelu_one(x);
            }
        });
}

/// [`gelu`] of one value.
#[inline]
pub fn gelu_one(x: f32) -> f32 {
    let (e, _) = erf_and_gauss(x * FRAC_1_SQRT_2);
    0.5 * x * (1.0 + e)
}

/// Gradient of [`gelu`] at `x`: `dx = g·(Φ(x) + x·φ(x))`, overwritten.
pub fn gelu_backward(x: &[f32], g: &[f32], dx: &mut [f32]) {
    let chunk = elementwise_chunk(x.len());
    dx.par_chunks_mut(chunk)
        .zip(x.par_chunks(chunk))
        .zip(g.par_chunks(chunk))
        .for_each(|((dc, xc), gc)| {
            for ((d, &x), &g) in dc.iter_mut().zip(xc).zip(gc) {
                let (e, gauss) = erf_and_gauss(x * FRAC_1_SQRT_2);
                *d = g * (0.5 * (1.0 + e) + x * FRAC_1_SQRT_2PI * gauss);
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_known_values() {
        for (x, e) in [
            (0.0f32, 0.0f32),
            (0.5, 0.520_499_9),
            (1.0, 0.842_700_8),
            (-2.0, -0.995_322_3),
        ] {
            assert!((erf_and_gauss(x).0 - e).abs() < 3e-7, "erf({x})");
        }
    }

    #[test]
    fn gelu_gradient_matches_finite_differences() {
        let x: Vec<f32> = (-40..40).map(|k| k as f32 / 10.0).collect();
        let mut d = vec![0f32; x.len()];
        gelu_backward(&x, &vec![1.0; x.len()], &mut d);
        for (k, &v) in x.iter().enumerate() {
            let h = 1e-2f32;
            let (mut a, mut b) = ([0f32], [0f32]);
            gelu(&[v + h], &mut a);
            gelu(&[v - h], &mut b);
            assert!((d[k] - (a[0] - b[0]) / (2.0 * h)).abs() < 1e-3, "x = {v}");
        }
    }

    #[test]
    fn layer_norm_rows_are_standardised_and_gradient_sums_to_zero() {
        let d = 6;
        let x: Vec<f32> = (0..3 * d).map(|k| (k * k % 11) as f32).collect();
        let (w, b) = (vec![1.0; d], vec![0.0; d]);
        let mut y = vec![0f32; x.len()];
        let saved = layer_norm(&x, &w, &b, &mut y);
        for r in y.chunks(d) {
            let mean: f32 = r.iter().sum::<f32>() / d as f32;
            let var: f32 = r.iter().map(|v| v * v).sum::<f32>() / d as f32;
            assert!(mean.abs() < 1e-5 && (var - 1.0).abs() < 1e-3);
        }
        let g: Vec<f32> = (0..x.len()).map(|k| (k % 4) as f32).collect();
        let (mut dx, mut dw, mut db) = (vec![0f32; x.len()], vec![0f32; d], vec![0f32; d]);
        layer_norm_backward(&g, &saved, &w, &mut dx, &mut dw, &mut db);
        for r in dx.chunks(d) {
            assert!(
                r.iter().sum::<f32>().abs() < 1e-4,
                "shifting a row changes nothing"
            );
        }
    }
}
