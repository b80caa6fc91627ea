//! [`super::small`] on CPUs other than x86-64: no narrow products, so the dense layers keep
//! `matrixmultiply` ([`fits`] is always false).

/// Columns per tile (as on x86-64).
pub const TILE: usize = 16;

/// The widest second operand (as on x86-64).
pub const MAX_WIDTH: usize = 64;

/// Never: these kernels exist for x86-64 (AVX2 and FMA) only.
pub fn available() -> bool {
    false
}

/// Never (see [`available`]).
pub fn fits(_n: usize) -> bool {
    false
}

/// Not on this CPU: callers check [`fits`] first.
pub fn matmul(_a: &[f32], _b: &[f32], _n: usize, _c: &mut [f32], _accumulate: bool) {
    unreachable!("small::matmul called where small::fits is false")
}

/// Not on this CPU: callers check [`fits`] first.
pub fn matmul_wt(_a: &[f32], _w: &[f32], _n: usize, _c: &mut [f32], _accumulate: bool) {
    unreachable!("small::matmul_wt called where small::fits is false")
}

/// Not on this CPU: callers check [`fits`] first.
pub fn matmul_at(_a: &[f32], _b: &[f32], _m: usize, _n: usize, _c: &mut [f32]) {
    unreachable!("small::matmul_at called where small::fits is false")
}
