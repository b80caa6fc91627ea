//! Multi-head scaled dot-product attention over sequences of tokens whose query, key and value
//! rows come from one `qkv` projection (per token `[q | k | v]`, each `heads × dh`, as the
//! `(batch, tokens, 3, heads, dh)` reshape of [`crate::model::layers::Attention`]).

use rayon::prelude::*;

use super::exp;

/// The additive score of a masked key, as in [`crate::model::layers::padding_bias`].
const MASKED: f32 = -1e9;

/// Which keys each query may see.
#[derive(Clone, Debug, Default)]
pub struct Mask {
    /// Key validity `(batch × tokens)`, 1 valid and 0 padding; `None`: every key is valid.
    pub keys: Option<Vec<f32>>,
    /// Token `i` sees tokens `0..=i` only.
    pub causal: bool,
}

/// Sizes of one attention call.
#[derive(Clone, Copy, Debug)]
pub struct Shape {
    /// Sequences.
    pub batch: usize,
    /// Tokens per sequence.
    pub tokens: usize,
    /// Heads.
    pub heads: usize,
    /// Features per head.
    pub head_dim: usize,
}

impl Shape {
    fn dim(&self) -> usize {
        self.heads * self.head_dim
    }
}

/// One head of one sequence, each matrix in both layouts so that every inner loop runs along
/// the queries: `q`, `k`, `v` `(tokens × dh)` and `qt` `(dh × tokens)`.
struct Head {
    qt: Vec<f32>,
    k: Vec<f32>,
    v: Vec<f32>,
}

impl Head {
    fn gather(x: &[f32], sh: Shape, h: usize) -> Head {
        let (n, dh, d) = (sh.tokens, sh.head_dim, sh.dim());
        let mut head = Head {
            qt: vec![0.0; n * dh],
            k: vec![0.0; n * dh],
            v: vec![0.0; n * dh],
        };
        for j in 0..n {
            let row = &x[j * 3 * d..][..3 * d];
            for c in 0..dh {
                head.qt[c * n + j] = row[h * dh + c];
            }
            head.k[j * dh..][..dh].copy_from_slice(&row[d + h * dh..][..dh]);
            head.v[j * dh..][..dh].copy_from_slice(&row[2 * d + h * dh..][..dh]);
        }
        head
    }
}

/// `acc += a·x`, elementwise.
#[inline(always)]
fn axpy(acc: &mut [f32], a: f32, x: &[f32]) {
    for (s, v) in acc.iter_mut().zip(x) {
        *s += a * v;
    }
}

/// `Σ a·b` with eight partial sums, so that it vectorises.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ac, bc) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ar, br) = (ac.remainder(), bc.remainder());
    for (x, y) in ac.zip(bc) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f32 = ar.iter().zip(br).map(|(x, y)| x * y).sum();
    acc.iter().sum::<f32>() + tail
}

/// Attention of `qkv` `(batch × tokens × 3·dim)` into `mixed` `(batch × tokens × dim)`
/// (heads side by side, overwritten). Returns the attention weights, transposed: `(batch ×
/// heads × key × query)`, which [`backward`] needs.
pub fn forward(qkv: &[f32], sh: Shape, mask: &Mask, mixed: &mut [f32]) -> Vec<f32> {
    let (n, dh, d) = (sh.tokens, sh.head_dim, sh.dim());
    let scale = 1.0 / (dh as f32).sqrt();
    let mut probs = vec![0f32; sh.batch * sh.heads * n * n];
    probs
        .par_chunks_mut(sh.heads * n * n)
        .zip(mixed.par_chunks_mut(n * d))
        .zip(qkv.par_chunks(n * 3 * d))
        .enumerate()
        .for_each(|(s, ((ps, out), x))| {
            let keys = mask.keys.as_ref().map(|k| &k[s * n..][..n]);
            let (mut max, mut sum, mut ot) = (vec![0f32; n], vec![0f32; n], vec![0f32; n * dh]);
            for h in 0..sh.heads {
                let hd = Head::gather(x, sh, h);
                let pt = &mut ps[h * n * n..][..n * n];
                // Scores, key j's row over the queries i.
                for (j, row) in pt.chunks_mut(n).enumerate() {
                    let bias = match keys {
                        Some(k) if k[j] == 0.0 => MASKED,
                        _ => 0.0,
                    };
                    row.fill(bias);
                    if mask.causal {
                        row[..j].iter_mut().for_each(|r| *r += MASKED);
                    }
                    for c in 0..dh {
                        axpy(row, hd.k[j * dh + c] * scale, &hd.qt[c * n..][..n]);
                    }
                }
                // Softmax over the keys, for every query at once.
                max.fill(f32::NEG_INFINITY);
                for row in pt.chunks(n) {
                    for (m, &v) in max.iter_mut().zip(row) {
                        *m = m.max(v);
                    }
                }
                sum.fill(0.0);
                for row in pt.chunks_mut(n) {
                    for ((r, m), t) in row.iter_mut().zip(&max).zip(sum.iter_mut()) {
                        *r = exp(*r - m);
                        *t += *r;
                    }
                }
                sum.iter_mut().for_each(|t| *t = 1.0 / *t);
                ot.fill(0.0);
                for (j, row) in pt.chunks_mut(n).enumerate() {
                    for (r, t) in row.iter_mut().zip(&sum) {
                        *r *= t;
                    }
                    for c in 0..dh {
                        axpy(&mut ot[c * n..][..n], hd.v[j * dh + c], row);
                    }
                }
                for i in 0..n {
                    for c in 0..dh {
                        out[i * d + h * dh + c] = ot[c * n + i];
                    }
                }
            }
        });
    probs
}

/// Gradient of [`forward`]: `dqkv` `(batch × tokens × 3·dim)` overwritten from the gradient of
/// `mixed`, with the `qkv` and the (transposed) weights of the forward pass.
pub fn backward(dmixed: &[f32], qkv: &[f32], probs: &[f32], sh: Shape, dqkv: &mut [f32]) {
    let (n, dh, d) = (sh.tokens, sh.head_dim, sh.dim());
    let scale = 1.0 / (dh as f32).sqrt();
    dqkv.par_chunks_mut(n * 3 * d)
        .zip(qkv.par_chunks(n * 3 * d))
        .zip(probs.par_chunks(sh.heads * n * n))
        .zip(dmixed.par_chunks(n * d))
        .for_each(|(((dx, x), ps), dout)| {
            let (mut dot_, mut ds) = (vec![0f32; n * dh], vec![0f32; n * n]);
            let (mut rowdot, mut dqt) = (vec![0f32; n], vec![0f32; n * dh]);
            for h in 0..sh.heads {
                let hd = Head::gather(x, sh, h);
                let pt = &ps[h * n * n..][..n * n];
                for i in 0..n {
                    for c in 0..dh {
                        dot_[c * n + i] = dout[i * d + h * dh + c];
                    }
                }
                // dP (key j over the queries), and Σ_j P·dP per query.
                rowdot.fill(0.0);
                for (j, (dsr, pr)) in ds.chunks_mut(n).zip(pt.chunks(n)).enumerate() {
                    dsr.fill(0.0);
                    for c in 0..dh {
                        axpy(dsr, hd.v[j * dh + c], &dot_[c * n..][..n]);
                    }
                    for ((t, a), b) in rowdot.iter_mut().zip(pr).zip(dsr.iter()) {
                        *t += a * b;
                    }
                }
                dqt.fill(0.0);
                for (j, (dsr, pr)) in ds.chunks_mut(n).zip(pt.chunks(n)).enumerate() {
                    for ((a, p), t) in dsr.iter_mut().zip(pr).zip(&rowdot) {
                        *a = p * (*a - t) * scale;
                    }
                    for c in 0..dh {
                        axpy(&mut dqt[c * n..][..n], hd.k[j * dh + c], dsr);
                    }
                    let row = &mut dx[j * 3 * d..][..3 * d];
                    for c in 0..dh {
                        row[d + h * dh + c] = dot(dsr, &hd.qt[c * n..][..n]);
                        row[2 * d + h * dh + c] = dot(pr, &dot_[c * n..][..n]);
                    }
                }
                for i in 0..n {
                    for c in 0..dh {
                        dx[i * 3 * d + h * dh + c] = dqt[c * n + i];
                    }
                }
            }
        });
}
