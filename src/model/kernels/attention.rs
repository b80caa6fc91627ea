//! Multi-head scaled dot-product attention over sequences of tokens whose query, key and value
//! rows come from one `qkv` projection (per token `[q | k | v]`, each `heads × dh`, as the
//! `(batch, tokens, 3, heads, dh)` reshape of [`crate::model::layers::Attention`]).

use ndarray::linalg::general_mat_mul;
use ndarray::{ArrayView2, ArrayViewMut2, ShapeBuilder};
use rayon::prelude::*;

use super::{exp, pool};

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

    /// Entries kept per key row of a head's weights: the tokens, rounded up to a multiple of
    /// [`LANES`] for short sequences so that every loop along the queries runs in whole vector
    /// registers (the padding queries are zero and their entries never read back).
    pub fn queries(&self) -> usize {
        if self.tokens < GEMM_TOKENS {
            self.tokens.next_multiple_of(LANES)
        } else {
            self.tokens
        }
    }

    /// Length of one sequence's attention weights `(heads × key × queries)`.
    pub fn weights_len(&self) -> usize {
        self.heads * self.tokens * self.queries()
    }
}

/// `f32` lanes of one AVX register: short sequences' query rows are padded to a multiple.
const LANES: usize = 8;

/// One head of one sequence, each matrix in both layouts so that every inner loop runs along
/// the queries: `k`, `v` `(tokens × dh)` and `qt` `(dh × queries)`, zero past the tokens.
struct Head {
    qt: Vec<f32>,
    k: Vec<f32>,
    v: Vec<f32>,
}

impl Head {
    fn gather(x: &[f32], sh: Shape, h: usize) -> Head {
        let (n, dh, d, m) = (sh.tokens, sh.head_dim, sh.dim(), sh.queries());
        let mut head = Head {
            qt: vec![0.0; m * dh],
            k: vec![0.0; n * dh],
            v: vec![0.0; n * dh],
        };
        for j in 0..n {
            let row = &x[j * 3 * d..][..3 * d];
            for c in 0..dh {
                head.qt[c * m + j] = row[h * dh + c];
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

/// Sequences at least this long go through `matrixmultiply`'s products (packing pays off for
/// them); shorter ones (the joint transformers' 23–36 tokens of 4 features a head) through the
/// loops below.
pub const GEMM_TOKENS: usize = 32;

/// `(rows × cols)` view of `d` with row stride `stride`.
fn strided(d: &[f32], rows: usize, cols: usize, stride: usize) -> ArrayView2<'_, f32> {
    ArrayView2::from_shape((rows, cols).strides((stride, 1)), d).expect("rows fit the slice")
}

fn strided_mut(d: &mut [f32], rows: usize, cols: usize, stride: usize) -> ArrayViewMut2<'_, f32> {
    ArrayViewMut2::from_shape((rows, cols).strides((stride, 1)), d).expect("rows fit the slice")
}

/// Sets the scores `pt` `(key × query)`, rows of `m`, to their masks: key `j` padded → every
/// entry of row `j` masked; causal → query `i` sees no key `j > i`.
fn fill_bias(pt: &mut [f32], m: usize, keys: Option<&[f32]>, causal: bool) {
    for (j, row) in pt.chunks_mut(m).enumerate() {
        let bias = match keys {
            Some(k) if k[j] == 0.0 => MASKED,
            _ => 0.0,
        };
        row.fill(bias);
        if causal {
            row[..j].iter_mut().for_each(|r| *r += MASKED);
        }
    }
}

/// Softmax over the keys of `pt` `(key × query)`, rows of `m`, for every query at once; `max`
/// and `sum` are scratch of `m`.
fn softmax_keys(pt: &mut [f32], m: usize, max: &mut [f32], sum: &mut [f32]) {
    max.fill(f32::NEG_INFINITY);
    for row in pt.chunks(m) {
        column_max(max, row);
    }
    exp_keys(pt, m, max, sum);
    for row in pt.chunks_mut(m) {
        scale_row(row, sum);
    }
}

/// `max = max(max, row)`, elementwise.
#[inline(always)]
fn column_max(max: &mut [f32], row: &[f32]) {
    for (t, &v) in max.iter_mut().zip(row) {
        *t = t.max(v);
    }
}

/// `row *= by`, elementwise.
#[inline(always)]
fn scale_row(row: &mut [f32], by: &[f32]) {
    for (r, t) in row.iter_mut().zip(by) {
        *r *= t;
    }
}

/// The exponentials of the scores `pt` (rows of `m`) less each query's `max`, in place, and
/// `inv` = one over each query's sum of them.
fn exp_keys(pt: &mut [f32], m: usize, max: &[f32], inv: &mut [f32]) {
    inv.fill(0.0);
    for row in pt.chunks_mut(m) {
        for ((r, top), t) in row.iter_mut().zip(max).zip(inv.iter_mut()) {
            *r = exp(*r - top);
            *t += *r;
        }
    }
    inv.iter_mut().for_each(|t| *t = 1.0 / *t);
}

/// Attention of `qkv` `(batch × tokens × 3·dim)` into `mixed` `(batch × tokens × dim)`
/// (heads side by side, overwritten). Returns the attention weights, transposed: `(batch ×
/// heads × key × queries)` ([`Shape::queries`]), which [`backward`] needs.
pub fn forward(qkv: &[f32], sh: Shape, mask: &Mask, mixed: &mut [f32]) -> Vec<f32> {
    let (n, d) = (sh.tokens, sh.dim());
    // Every entry is written: the masks first, then the weights.
    let mut probs = pool::scratch(sh.batch * sh.weights_len());
    probs
        .par_chunks_mut(sh.weights_len())
        .zip(mixed.par_chunks_mut(n * d))
        .zip(qkv.par_chunks(n * 3 * d))
        .enumerate()
        .for_each(|(s, ((ps, out), x))| {
            let keys = mask.keys.as_ref().map(|k| &k[s * n..][..n]);
            sequence(x, sh, keys, mask.causal, ps, out);
        });
    probs
}

/// [`forward`] of one sequence `x` `(tokens × 3·dim)` into `out` `(tokens × dim)`, its weights
/// into `ps` `(heads × key × queries)` ([`Shape::weights_len`]); `keys` its key validity.
pub fn sequence(
    x: &[f32],
    sh: Shape,
    keys: Option<&[f32]>,
    causal: bool,
    ps: &mut [f32],
    out: &mut [f32],
) {
    let (n, dh, d, m) = (sh.tokens, sh.head_dim, sh.dim(), sh.queries());
    let scale = 1.0 / (dh as f32).sqrt();
    let (mut max, mut sum) = (vec![0f32; m], vec![0f32; m]);
    let mut ot = vec![0f32; if n < GEMM_TOKENS { m * dh } else { 0 }];
    for h in 0..sh.heads {
        let pt = &mut ps[h * n * m..][..n * m];
        fill_bias(pt, m, keys, causal);
        if n >= GEMM_TOKENS {
            // Scores (key × query) = K·Qᵀ; the output (query × dh) = Pᵀ·V.
            let q = strided(&x[h * dh..], n, dh, 3 * d);
            let k = strided(&x[d + h * dh..], n, dh, 3 * d);
            let v = strided(&x[2 * d + h * dh..], n, dh, 3 * d);
            let mut st = ArrayViewMut2::from_shape((n, n), &mut *pt).expect("n × n");
            general_mat_mul(scale, &k, &q.t(), 1.0, &mut st);
            softmax_keys(pt, n, &mut max, &mut sum);
            let p = ArrayView2::from_shape((n, n), &*pt).expect("n × n");
            let mut o = strided_mut(&mut out[h * dh..], n, dh, d);
            general_mat_mul(1.0, &p.t(), &v, 0.0, &mut o);
            continue;
        }
        let hd = Head::gather(x, sh, h);
        // Scores, key j's row over the queries i, and each query's largest.
        max.fill(f32::NEG_INFINITY);
        for (j, row) in pt.chunks_mut(m).enumerate() {
            for c in 0..dh {
                axpy(row, hd.k[j * dh + c] * scale, &hd.qt[c * m..][..m]);
            }
            column_max(&mut max, row);
        }
        exp_keys(pt, m, &max, &mut sum);
        // Each row normalised while it is mixed into the output.
        ot.fill(0.0);
        for (j, row) in pt.chunks_mut(m).enumerate() {
            scale_row(row, &sum);
            for c in 0..dh {
                axpy(&mut ot[c * m..][..m], hd.v[j * dh + c], row);
            }
        }
        for i in 0..n {
            for c in 0..dh {
                out[i * d + h * dh + c] = ot[c * m + i];
            }
        }
    }
}

/// Gradient of [`forward`]: `dqkv` `(batch × tokens × 3·dim)` overwritten from the gradient of
/// `mixed`, with the `qkv` and the (transposed) weights of the forward pass.
pub fn backward(dmixed: &[f32], qkv: &[f32], probs: &[f32], sh: Shape, dqkv: &mut [f32]) {
    let n = sh.tokens;
    dqkv.par_chunks_mut(n * 3 * sh.dim())
        .zip(qkv.par_chunks(n * 3 * sh.dim()))
        .zip(probs.par_chunks(sh.weights_len()))
        .zip(dmixed.par_chunks(n * sh.dim()))
        .for_each(|(((dx, x), ps), dout)| match n >= GEMM_TOKENS {
            true => backward_gemm(dout, x, ps, sh, dx),
            false => backward_loops(dout, x, ps, sh, dx),
        });
}

/// [`backward`] of one sequence by matrix products.
fn backward_gemm(dout: &[f32], x: &[f32], ps: &[f32], sh: Shape, dx: &mut [f32]) {
    let (n, dh, d) = (sh.tokens, sh.head_dim, sh.dim());
    let scale = 1.0 / (dh as f32).sqrt();
    let (mut ds, mut rowdot) = (vec![0f32; n * n], vec![0f32; n]);
    for h in 0..sh.heads {
        let pt = &ps[h * n * n..][..n * n];
        let p = ArrayView2::from_shape((n, n), pt).expect("n × n");
        let q = strided(&x[h * dh..], n, dh, 3 * d);
        let k = strided(&x[d + h * dh..], n, dh, 3 * d);
        let v = strided(&x[2 * d + h * dh..], n, dh, 3 * d);
        let go = strided(&dout[h * dh..], n, dh, d);
        // dPᵀ (key × query) = V·dOᵀ, then dSᵀ = Pᵀ ⊙ (dPᵀ − Σ_keys P·dP) · scale.
        {
            let mut dst = ArrayViewMut2::from_shape((n, n), &mut ds[..]).expect("n × n");
            general_mat_mul(1.0, &v, &go.t(), 0.0, &mut dst);
        }
        rowdot.fill(0.0);
        for (dsr, pr) in ds.chunks(n).zip(pt.chunks(n)) {
            for ((t, a), b) in rowdot.iter_mut().zip(pr).zip(dsr) {
                *t += a * b;
            }
        }
        for (dsr, pr) in ds.chunks_mut(n).zip(pt.chunks(n)) {
            for ((a, p), t) in dsr.iter_mut().zip(pr).zip(&rowdot) {
                *a = p * (*a - t) * scale;
            }
        }
        let dst = ArrayView2::from_shape((n, n), &ds[..]).expect("n × n");
        // dQ = dS·K (query × dh), dK = dSᵀ·Q (key × dh), dV = P·dO (key × dh).
        general_mat_mul(
            1.0,
            &dst.t(),
            &k,
            0.0,
            &mut strided_mut(&mut dx[h * dh..], n, dh, 3 * d),
        );
        general_mat_mul(
            1.0,
            &dst,
            &q,
            0.0,
            &mut strided_mut(&mut dx[d + h * dh..], n, dh, 3 * d),
        );
        general_mat_mul(
            1.0,
            &p,
            &go,
            0.0,
            &mut strided_mut(&mut dx[2 * d + h * dh..], n, dh, 3 * d),
        );
    }
}

/// [`backward`] of one short sequence by loops along the queries.
fn backward_loops(dout: &[f32], x: &[f32], ps: &[f32], sh: Shape, dx: &mut [f32]) {
    let (n, dh, d, m) = (sh.tokens, sh.head_dim, sh.dim(), sh.queries());
    let scale = 1.0 / (dh as f32).sqrt();
    // The padding queries' entries of dOᵀ stay zero, so their dP and dS are zero too and add
    // nothing to dK and dV.
    let (mut dot_, mut ds) = (vec![0f32; m * dh], vec![0f32; n * m]);
    let (mut rowdot, mut dqt) = (vec![0f32; m], vec![0f32; m * dh]);
    for h in 0..sh.heads {
        let hd = Head::gather(x, sh, h);
        let pt = &ps[h * n * m..][..n * m];
        for i in 0..n {
            for c in 0..dh {
                dot_[c * m + i] = dout[i * d + h * dh + c];
            }
        }
        // dP (key j over the queries), and Σ_j P·dP per query.
        rowdot.fill(0.0);
        for (j, (dsr, pr)) in ds.chunks_mut(m).zip(pt.chunks(m)).enumerate() {
            dsr.fill(0.0);
            for c in 0..dh {
                axpy(dsr, hd.v[j * dh + c], &dot_[c * m..][..m]);
            }
            for ((t, a), b) in rowdot.iter_mut().zip(pr).zip(dsr.iter()) {
                *t += a * b;
            }
        }
        dqt.fill(0.0);
        for (j, (dsr, pr)) in ds.chunks_mut(m).zip(pt.chunks(m)).enumerate() {
            for ((a, p), t) in dsr.iter_mut().zip(pr).zip(&rowdot) {
                *a = p * (*a - t) * scale;
            }
            for c in 0..dh {
                axpy(&mut dqt[c * m..][..m], hd.k[j * dh + c], dsr);
            }
            let row = &mut dx[j * 3 * d..][..3 * d];
            for c in 0..dh {
                row[d + h * dh + c] = dot(dsr, &hd.qt[c * m..][..m]);
                row[2 * d + h * dh + c] = dot(pr, &dot_[c * m..][..m]);
            }
        }
        for i in 0..n {
            for c in 0..dh {
                dx[i * 3 * d + h * dh + c] = dqt[c * m + i];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(len: usize, seed: usize) -> Vec<f32> {
        super::super::test_values(len, seed, 1.5)
    }

    /// Attention by the definition, one query at a time.
    fn naive(qkv: &[f32], sh: Shape, mask: &Mask) -> Vec<f32> {
        let (n, dh, d) = (sh.tokens, sh.head_dim, sh.dim());
        let mut out = vec![0f32; sh.batch * n * d];
        for s in 0..sh.batch {
            let x = &qkv[s * n * 3 * d..];
            for h in 0..sh.heads {
                for i in 0..n {
                    let scores: Vec<f64> = (0..n)
                        .map(|j| {
                            let dotp: f64 = (0..dh)
                                .map(|c| {
                                    (x[i * 3 * d + h * dh + c] * x[j * 3 * d + d + h * dh + c])
                                        as f64
                                })
                                .sum();
                            let padded = mask.keys.as_ref().is_some_and(|k| k[s * n + j] == 0.0);
                            let hidden = padded || (mask.causal && j > i);
                            dotp / (dh as f64).sqrt() + if hidden { -1e9 } else { 0.0 }
                        })
                        .collect();
                    let m = scores.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                    let e: Vec<f64> = scores.iter().map(|v| (v - m).exp()).collect();
                    let z: f64 = e.iter().sum();
                    for c in 0..dh {
                        let v: f64 = (0..n)
                            .map(|j| e[j] / z * x[j * 3 * d + 2 * d + h * dh + c] as f64)
                            .sum();
                        out[(s * n + i) * d + h * dh + c] = v as f32;
                    }
                }
            }
        }
        out
    }

    fn case(tokens: usize, head_dim: usize, causal: bool) {
        let sh = Shape {
            batch: 2,
            tokens,
            heads: 3,
            head_dim,
        };
        let d = sh.dim();
        let qkv = values(sh.batch * tokens * 3 * d, tokens);
        let mut keys = vec![1f32; sh.batch * tokens];
        keys[tokens + tokens / 2] = 0.0;
        keys[2 * tokens - 1] = 0.0;
        let mask = Mask {
            keys: Some(keys),
            causal,
        };
        let mut mixed = vec![0f32; sh.batch * tokens * d];
        let probs = forward(&qkv, sh, &mask, &mut mixed);
        let want = naive(&qkv, sh, &mask);
        for (a, b) in mixed.iter().zip(&want) {
            assert!((a - b).abs() < 1e-4, "{tokens} tokens: {a} against {b}");
        }
        // Gradient of Σ mixed·w against central differences of the forward pass.
        let w = values(mixed.len(), 3);
        let loss = |q: &[f32]| -> f64 {
            let mut m = vec![0f32; mixed.len()];
            forward(q, sh, &mask, &mut m);
            m.iter().zip(&w).map(|(a, b)| (a * b) as f64).sum()
        };
        let mut dqkv = vec![0f32; qkv.len()];
        backward(&w, &qkv, &probs, sh, &mut dqkv);
        for k in (0..qkv.len()).step_by(qkv.len() / 37) {
            let eps = 1e-2;
            let (mut up, mut down) = (qkv.clone(), qkv.clone());
            up[k] += eps;
            down[k] -= eps;
            let fd = (loss(&up) - loss(&down)) / (2.0 * eps as f64);
            let g = dqkv[k] as f64;
            assert!(
                (g - fd).abs() < 2e-2 * fd.abs().max(1.0),
                "{tokens} tokens, entry {k}: {g} against {fd}"
            );
        }
    }

    #[test]
    fn short_sequences_match_the_definition_and_its_gradient() {
        case(GEMM_TOKENS - 9, 4, false);
        case(GEMM_TOKENS - 9, 4, true);
        // Seven padding queries in the last group of lanes.
        case(17, 4, true);
    }

    #[test]
    fn long_sequences_take_the_products_and_match_too() {
        case(GEMM_TOKENS + 8, 8, false);
        case(GEMM_TOKENS + 8, 8, true);
    }
}
