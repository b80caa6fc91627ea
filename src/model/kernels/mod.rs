//! Hand-written forward and backward passes on row-major `f32` slices, for the network's hot
//! path (see [`super::fused`], which wraps them as candle ops).
//!
//! candle builds layer norm, softmax and GELU from primitive ops and accumulates every gradient
//! out of place; on this network that made a training step 5× slower than PyTorch's (issue 15).
//! These kernels do each layer in one pass per direction, write into buffers the caller owns, and
//! split rows over rayon in chunks sized by the row count alone, so results do not depend on the
//! thread count.
//!
//! - [`dense`]: `y = x·wᵀ + b` and its gradients (matrix products by `matrixmultiply`).
//! - [`norm`]: layer norm and GELU.
//! - [`attention`]: multi-head scaled dot-product attention with key-padding and causal masks.
//! - [`kinematics`]: forward kinematics of 6D rotations (the end-effector loss).
//! - [`stack`]: a whole transformer stack's forward pass over many short sequences, for
//!   inference.
//! - [`pool`]: buffers kept from one training step for the next.
//! - [`small`]: products with a narrow second operand, without packing (AVX2/FMA).

pub mod attention;
pub mod dense;
pub mod kinematics;
pub mod norm;
pub mod pool;
#[cfg(target_arch = "x86_64")]
pub mod small;
#[cfg(not(target_arch = "x86_64"))]
#[path = "small_none.rs"]
pub mod small;
pub mod stack;

/// Rows per parallel work item of a row-wise kernel over `rows` rows: about 16 items, 8 to 256
/// rows each. Rows are independent, so this only spreads the work.
pub fn row_chunk(rows: usize) -> usize {
    rows.div_ceil(16).clamp(8, 256)
}

/// Rows per partial sum of a reduction over `rows` rows (weight and bias gradients): at most 8
/// partial sums, added in order. It depends on the rows alone, so the sums do not depend on
/// the number of threads.
pub fn reduce_chunk(rows: usize) -> usize {
    rows.div_ceil(8).max(64)
}

/// `acc += v`, elementwise.
pub fn add_into(acc: &mut [f32], v: &[f32]) {
    for (a, b) in acc.iter_mut().zip(v) {
        *a += b;
    }
}

/// `eˣ` to within 4e-7 relative for `x ≥ −87`, and exactly 0 below (no subnormal results, which
/// would slow every product they enter), written without library calls so that loops over it
/// vectorise.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2²³: adding it rounds to an integer n …
    const ROUND_BITS: u32 = 0x4B40_0000; // … kept in the low bits of the sum's pattern
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    let tiny = x < -87.0;
    let x = x.clamp(-87.0, 88.0);
    let t = x * std::f32::consts::LOG2_E + ROUND;
    let n = t - ROUND;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // 2ⁿ from the integer bits of t, without a float-to-int conversion.
    let two_n = f32::from_bits(t.to_bits().wrapping_sub(ROUND_BITS).wrapping_add(127) << 23);
    if tiny {
        0.0
    } else {
        p * two_n
    }
}

/// `len` deterministic test values spread over `[−scale, scale)`, different for each `seed`.
#[cfg(test)]
pub(crate) fn test_values(len: usize, seed: usize, scale: f32) -> Vec<f32> {
    (0..len)
        .map(|k| (((k * 7919 + seed * 104_729) % 1000) as f32 / 500.0 - 1.0) * scale)
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn exp_is_within_4e_7_relative() {
        for k in -8700..8800 {
            let x = k as f32 / 100.0;
            let (a, e) = (super::exp(x) as f64, (x as f64).exp());
            assert!(((a - e) / e).abs() < 4e-7, "exp({x}) = {a}, not {e}");
        }
        assert_eq!(super::exp(-1e9), 0.0);
        assert_eq!(super::exp(-87.5), 0.0);
    }
}
