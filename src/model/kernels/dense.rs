//! Dense layers: `y = x·wᵀ + b` over the rows of `x`, with `w` in candle's `(out, in)` layout.

use ndarray::linalg::general_mat_mul;
use ndarray::{ArrayView2, ArrayViewMut2};
use rayon::prelude::*;

use super::{add_into, reduce_chunk, small};

/// Rows per parallel work item of a product with the weights: every item packs the whole weight
/// matrix again (`matrixmultiply`), so items are larger than for row-wise kernels.
fn gemm_chunk(rows: usize) -> usize {
    rows.div_ceil(8).clamp(128, 1024)
}

fn view(d: &[f32], rows: usize, cols: usize) -> ArrayView2<'_, f32> {
    ArrayView2::from_shape((rows, cols), d).expect("slice length is rows × cols")
}

fn view_mut(d: &mut [f32], rows: usize, cols: usize) -> ArrayViewMut2<'_, f32> {
    ArrayViewMut2::from_shape((rows, cols), d).expect("slice length is rows × cols")
}

/// `y (r × o) = x (r × i) · wᵀ + b`; `w` is `(o × i)`, `b` `(o)`. `y` is overwritten.
pub fn forward(x: &[f32], w: &[f32], b: &[f32], y: &mut [f32]) {
    let o = b.len();
    let i = w.len() / o;
    let rows = gemm_chunk(x.len() / i);
    y.par_chunks_mut(rows * o)
        .zip(x.par_chunks(rows * i))
        .for_each(|(yc, xc)| forward_serial(xc, w, b, yc));
}

/// [`forward`] on the calling thread alone.
pub fn forward_serial(x: &[f32], w: &[f32], b: &[f32], y: &mut [f32]) {
    let o = b.len();
    let i = w.len() / o;
    let r = x.len() / i;
    for row in y.chunks_mut(o) {
        row.copy_from_slice(b);
    }
    if small::fits(o) {
        small::matmul_wt(x, w, o, y, true);
        return;
    }
    let wt = view(w, o, i).reversed_axes();
    general_mat_mul(1.0, &view(x, r, i), &wt, 1.0, &mut view_mut(y, r, o));
}

/// `dx (r × i) = g (r × o) · w (o × i)`, overwritten.
pub fn backward_input(g: &[f32], w: &[f32], o: usize, dx: &mut [f32]) {
    let i = w.len() / o;
    let wv = view(w, o, i);
    let rows = gemm_chunk(g.len() / o);
    dx.par_chunks_mut(rows * i)
        .zip(g.par_chunks(rows * o))
        .for_each(|(dxc, gc)| {
            if small::fits(i) {
                small::matmul(gc, w, i, dxc, false);
                return;
            }
            let r = gc.len() / o;
            general_mat_mul(1.0, &view(gc, r, o), &wv, 0.0, &mut view_mut(dxc, r, i));
        });
}

/// `dw (o × i) += gᵀ · x` and `db (o) += Σ_rows g`, for `x` `(r × i)` and `g` `(r × o)`. Partial
/// sums over fixed blocks of rows are added in block order.
pub fn backward_params(x: &[f32], g: &[f32], dw: &mut [f32], db: &mut [f32]) {
    let o = db.len();
    let i = dw.len() / o;
    let rows = reduce_chunk(g.len() / o);
    let parts: Vec<(Vec<f32>, Vec<f32>)> = g
        .par_chunks(rows * o)
        .zip(x.par_chunks(rows * i))
        .map(|(gc, xc)| {
            let r = gc.len() / o;
            let mut pw = vec![0f32; o * i];
            if small::fits(i) {
                small::matmul_at(gc, xc, o, i, &mut pw);
            } else {
                general_mat_mul(
                    1.0,
                    &view(gc, r, o).t(),
                    &view(xc, r, i),
                    0.0,
                    &mut view_mut(&mut pw, o, i),
                );
            }
            let mut pb = vec![0f32; o];
            for row in gc.chunks(o) {
                add_into(&mut pb, row);
            }
            (pw, pb)
        })
        .collect();
    for (pw, pb) in parts {
        add_into(dw, &pw);
        add_into(db, &pb);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_and_gradients_match_loops() {
        let (r, i, o) = (600, 5, 3);
        let x: Vec<f32> = (0..r * i)
            .map(|k| ((k * 7 % 13) as f32 - 6.0) / 5.0)
            .collect();
        let w: Vec<f32> = (0..o * i).map(|k| (k as f32 - 7.0) / 9.0).collect();
        let b = vec![0.5, -1.0, 2.0];
        let mut y = vec![0f32; r * o];
        forward(&x, &w, &b, &mut y);
        for row in [0, 299, 599] {
            for c in 0..o {
                let e: f32 = b[c] + (0..i).map(|k| x[row * i + k] * w[c * i + k]).sum::<f32>();
                assert!((y[row * o + c] - e).abs() < 1e-5);
            }
        }
        let g: Vec<f32> = (0..r * o).map(|k| ((k % 5) as f32 - 2.0) / 3.0).collect();
        let mut dx = vec![0f32; r * i];
        backward_input(&g, &w, o, &mut dx);
        let e: f32 = (0..o).map(|c| g[10 * o + c] * w[c * i + 2]).sum();
        assert!((dx[10 * i + 2] - e).abs() < 1e-5);
        let (mut dw, mut db) = (vec![1f32; o * i], vec![0f32; o]);
        backward_params(&x, &g, &mut dw, &mut db);
        let e: f32 = 1.0 + (0..r).map(|k| g[k * o + 1] * x[k * i + 4]).sum::<f32>();
        assert!((dw[i + 4] - e).abs() < 1e-3 * e.abs().max(1.0));
        let e: f32 = (0..r).map(|k| g[k * o + 2]).sum();
        assert!((db[2] - e).abs() < 1e-3);
    }
}
