//! Matrix products with a narrow second operand (at most [`MAX_WIDTH`] columns, a multiple of
//! [`TILE`]), as the joint transformers' 16-wide layers have them, without packing the long
//! operand.
//!
//! `matrixmultiply` packs both operands of every product into its own layout; with sums only
//! 16 deep, packing costs about as much as the products (issue 15). Here the narrow operand,
//! a few kilobytes, is laid out once per call in tiles of [`TILE`] columns and the long one is
//! read in place: each tile of 4 rows × 16 columns is summed in eight AVX registers with fused
//! multiply-adds. The AVX2/FMA code comes from [`pulp`]'s safe wrappers, chosen at run time
//! ([`available`]); without AVX2 the callers keep `matrixmultiply`.
//!
//! Sums run along `k` in order for each output element, so results depend on the shapes alone.

use pulp::x86::V3;
use pulp::{cast, f32x8, NullaryFnOnce};

/// Columns per tile: two 8-lane vectors.
pub const TILE: usize = 16;

/// The widest second operand these products take (columns).
pub const MAX_WIDTH: usize = 64;

/// Output rows per tile.
const ROWS: usize = 6;

/// Whether this CPU runs the kernels (AVX2 and FMA).
pub fn available() -> bool {
    V3::try_new().is_some()
}

/// Whether a product whose output has `n` columns goes through this module.
pub fn fits(n: usize) -> bool {
    n > 0 && n <= MAX_WIDTH && n % TILE == 0 && available()
}

/// A `k × n` second operand, read by `at(row, column)`, as `n / TILE` column tiles, each `k`
/// rows of two vectors.
fn tiles(k: usize, n: usize, at: impl Fn(usize, usize) -> f32) -> Vec<[f32x8; 2]> {
    let mut out = Vec::with_capacity(k * n / 8);
    for t in 0..n / TILE {
        for row in 0..k {
            let lo: [f32; 8] = std::array::from_fn(|j| at(row, t * TILE + j));
            let hi: [f32; 8] = std::array::from_fn(|j| at(row, t * TILE + 8 + j));
            out.push([cast(lo), cast(hi)]);
        }
    }
    out
}

/// `c (m × n) = a (m × k) · b (k × n)`, or `c += a · b` with `accumulate`; all row-major, `n` a
/// multiple of [`TILE`] (see [`fits`]). Panics without AVX2 ([`available`]).
pub fn matmul(a: &[f32], b: &[f32], n: usize, c: &mut [f32], accumulate: bool) {
    let k = b.len() / n;
    rows(a, k, &tiles(k, n, |r, j| b[r * n + j]), n, c, accumulate);
}

/// [`matmul`] with the second operand given transposed: `c (m × n) (+)= a (m × k) · wᵀ` for `w`
/// `(n × k)`, a dense layer's weights in candle's `(out, in)` layout.
pub fn matmul_wt(a: &[f32], w: &[f32], n: usize, c: &mut [f32], accumulate: bool) {
    let k = w.len() / n;
    rows(a, k, &tiles(k, n, |r, j| w[j * k + r]), n, c, accumulate);
}

/// The products of [`matmul`] once the second operand is in tiles.
fn rows(a: &[f32], k: usize, tiles: &[[f32x8; 2]], n: usize, c: &mut [f32], accumulate: bool) {
    let simd = V3::try_new().expect("small products need AVX2 and FMA (see small::available)");
    assert_eq!(a.len() / k.max(1) * n, c.len(), "a, b and c disagree");
    simd.vectorize(Rows {
        simd,
        a,
        k,
        tiles,
        n,
        c,
        accumulate,
    });
}

struct Rows<'a> {
    simd: V3,
    a: &'a [f32],
    k: usize,
    tiles: &'a [[f32x8; 2]],
    n: usize,
    c: &'a mut [f32],
    accumulate: bool,
}

impl NullaryFnOnce for Rows<'_> {
    type Output = ();

    #[inline(always)]
    fn call(self) -> Self::Output {
        let Rows {
            simd,
            a,
            k,
            tiles,
            n,
            c,
            accumulate,
        } = self;
        let mut ab = a.chunks_exact(ROWS * k);
        let mut cb = c.chunks_exact_mut(ROWS * n);
        for (ablk, cblk) in (&mut ab).zip(&mut cb) {
            rows_tile::<ROWS>(simd, ablk, k, tiles, n, cblk, accumulate);
        }
        let (ar, cr) = (ab.remainder(), cb.into_remainder());
        for (arow, crow) in ar.chunks_exact(k).zip(cr.chunks_exact_mut(n)) {
            rows_tile::<1>(simd, arow, k, tiles, n, crow, accumulate);
        }
    }
}

/// `R` rows of `a` (`R × k`) times every column tile into `c` (`R × n`).
#[inline(always)]
fn rows_tile<const R: usize>(
    simd: V3,
    a: &[f32],
    k: usize,
    tiles: &[[f32x8; 2]],
    n: usize,
    c: &mut [f32],
    accumulate: bool,
) {
    let a: [&[f32]; R] = std::array::from_fn(|r| &a[r * k..(r + 1) * k]);
    for (t, tile) in tiles.chunks_exact(k).enumerate() {
        let col = t * TILE;
        let mut acc = [[simd.splat_f32x8(0.0); 2]; R];
        if accumulate {
            for (r, acc) in acc.iter_mut().enumerate() {
                *acc = load(&c[r * n + col..r * n + col + TILE]);
            }
        }
        for (kk, b) in tile.iter().enumerate() {
            for r in 0..R {
                let x = simd.splat_f32x8(a[r][kk]);
                acc[r][0] = simd.mul_add_f32x8(x, b[0], acc[r][0]);
                acc[r][1] = simd.mul_add_f32x8(x, b[1], acc[r][1]);
            }
        }
        for (r, acc) in acc.iter().enumerate() {
            store(&mut c[r * n + col..r * n + col + TILE], acc);
        }
    }
}

/// `c (m × n) += aᵀ · b` for `a` (`rows × m`) and `b` (`rows × n`), row-major, `n` a multiple
/// of [`TILE`] (see [`fits`]): the weight gradient of a dense layer. Panics without AVX2.
pub fn matmul_at(a: &[f32], b: &[f32], m: usize, n: usize, c: &mut [f32]) {
    let simd = V3::try_new().expect("small::matmul_at needs AVX2 and FMA (see small::available)");
    assert_eq!(
        a.len() / m,
        b.len() / n,
        "a and b have different row counts"
    );
    assert_eq!(c.len(), m * n, "c is not m × n");
    simd.vectorize(Outer {
        simd,
        a,
        b,
        m,
        n,
        c,
    });
}

/// Rows of `a` and `b` summed per pass over the output tiles: small enough that the block of
/// both stays in the cache across the passes.
const BLOCK: usize = 128;

struct Outer<'a> {
    simd: V3,
    a: &'a [f32],
    b: &'a [f32],
    m: usize,
    n: usize,
    c: &'a mut [f32],
}

impl NullaryFnOnce for Outer<'_> {
    type Output = ();

    #[inline(always)]
    fn call(self) -> Self::Output {
        let Outer {
            simd,
            a,
            b,
            m,
            n,
            c,
        } = self;
        for (ablk, bblk) in a.chunks(BLOCK * m).zip(b.chunks(BLOCK * n)) {
            let whole = m / ROWS * ROWS;
            for row in (0..whole).step_by(ROWS) {
                outer_tile::<ROWS>(simd, ablk, bblk, m, n, row, c);
            }
            for row in whole..m {
                outer_tile::<1>(simd, ablk, bblk, m, n, row, c);
            }
        }
    }
}

/// Output rows `row..row + R` of `c += aᵀ · b` over the rows of the blocks `a`, `b`.
#[inline(always)]
fn outer_tile<const R: usize>(
    simd: V3,
    a: &[f32],
    b: &[f32],
    m: usize,
    n: usize,
    row: usize,
    c: &mut [f32],
) {
    for col in (0..n).step_by(TILE) {
        let mut acc = [[simd.splat_f32x8(0.0); 2]; R];
        for (r, acc) in acc.iter_mut().enumerate() {
            let at = (row + r) * n + col;
            *acc = load(&c[at..at + TILE]);
        }
        for (ar, br) in a.chunks_exact(m).zip(b.chunks_exact(n)) {
            let bv = load(&br[col..col + TILE]);
            let ar = &ar[row..row + R];
            for r in 0..R {
                let x = simd.splat_f32x8(ar[r]);
                acc[r][0] = simd.mul_add_f32x8(x, bv[0], acc[r][0]);
                acc[r][1] = simd.mul_add_f32x8(x, bv[1], acc[r][1]);
            }
        }
        for (r, acc) in acc.iter().enumerate() {
            let at = (row + r) * n + col;
            store(&mut c[at..at + TILE], acc);
        }
    }
}

/// Sixteen values as two vectors.
#[inline(always)]
fn load(s: &[f32]) -> [f32x8; 2] {
    let lo: [f32; 8] = s[..8].try_into().expect("16 values");
    let hi: [f32; 8] = s[8..TILE].try_into().expect("16 values");
    [cast(lo), cast(hi)]
}

/// Two vectors into sixteen values.
#[inline(always)]
fn store(s: &mut [f32], v: &[f32x8; 2]) {
    let lo: [f32; 8] = cast(v[0]);
    let hi: [f32; 8] = cast(v[1]);
    s[..8].copy_from_slice(&lo);
    s[8..TILE].copy_from_slice(&hi);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::kernels::test_values;

    fn naive(a: &[f32], b: &[f32], m: usize, k: usize, n: usize) -> Vec<f64> {
        let mut c = vec![0f64; m * n];
        for i in 0..m {
            for j in 0..n {
                c[i * n + j] = (0..k)
                    .map(|l| a[i * k + l] as f64 * b[l * n + j] as f64)
                    .sum();
            }
        }
        c
    }

    fn close(got: &[f32], want: &[f64]) {
        assert_eq!(got.len(), want.len());
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!(
                (*g as f64 - w).abs() <= 1e-5 * (1.0 + w.abs()),
                "element {i}: {g} against {w}"
            );
        }
    }

    #[test]
    fn products_match_sums_in_double_precision() {
        if !available() {
            eprintln!("skipped: this CPU has no AVX2/FMA, so small products are not used");
            return;
        }
        // Row counts that leave a remainder of 1–3 rows after the 4-row tiles.
        for (m, k, n) in [
            (7, 16, 48),
            (9, 64, 16),
            (4, 6, 16),
            (130, 16, 64),
            (1, 3, 32),
        ] {
            let a = test_values(m * k, 1, 1.0);
            let b = test_values(k * n, 2, 0.5);
            let mut c = vec![f32::NAN; m * n];
            matmul(&a, &b, n, &mut c, false);
            close(&c, &naive(&a, &b, m, k, n));
            // The same with b given transposed, as a layer's weights are.
            let bt: Vec<f32> = (0..n * k).map(|x| b[(x % k) * n + x / k]).collect();
            let mut ct = vec![f32::NAN; m * n];
            matmul_wt(&a, &bt, n, &mut ct, false);
            assert_eq!(ct, c);
            let start = test_values(m * n, 3, 2.0);
            let mut c = start.clone();
            matmul(&a, &b, n, &mut c, true);
            let want: Vec<f64> = naive(&a, &b, m, k, n)
                .iter()
                .zip(&start)
                .map(|(p, s)| p + *s as f64)
                .collect();
            close(&c, &want);
        }
    }

    #[test]
    fn transposed_products_accumulate_over_blocks_of_rows() {
        if !available() {
            eprintln!("skipped: this CPU has no AVX2/FMA, so small products are not used");
            return;
        }
        // More rows than one block, output rows not a multiple of the tile's 4.
        for (rows, m, n) in [(300, 6, 16), (129, 48, 16), (5, 16, 64), (BLOCK, 7, 32)] {
            let a = test_values(rows * m, 4, 1.0);
            let b = test_values(rows * n, 5, 1.0);
            let start = test_values(m * n, 6, 1.0);
            let mut c = start.clone();
            matmul_at(&a, &b, m, n, &mut c);
            let mut at = vec![0f32; m * rows];
            for r in 0..rows {
                for i in 0..m {
                    at[i * rows + r] = a[r * m + i];
                }
            }
            let want: Vec<f64> = naive(&at, &b, m, rows, n)
                .iter()
                .zip(&start)
                .map(|(p, s)| p + *s as f64)
                .collect();
            for (i, (g, w)) in c.iter().zip(&want).enumerate() {
                assert!(
                    (*g as f64 - w).abs() <= 1e-4 * (1.0 + w.abs()),
                    "{rows}×{m}×{n} element {i}: {g} against {w}"
                );
            }
        }
    }
}
