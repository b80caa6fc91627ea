//! A pre-norm transformer stack's forward pass over many short sequences without keeping its
//! activations (inference): each work item takes a few whole sequences through every block in
//! buffers of a few hundred rows, which stay in the cache, instead of running each layer over
//! all rows (an `(rows × 4·dim)` activation per layer, written and read back from memory, and a
//! hand-off between threads per layer). The joint transformers see 23–36 tokens a frame and 196
//! frames a clip, so a clip gives enough items to spread.

use rayon::prelude::*;

use super::attention::{self, Mask};
use super::{add_into, dense, norm};

/// Rows a work item aims at (its sequences together).
const ITEM_ROWS: usize = 512;

/// Sequences per work item for sequences of `tokens`: depends on the sizes alone, so the
/// results do not depend on the thread count.
pub fn sequences_per_item(tokens: usize) -> usize {
    (ITEM_ROWS / tokens.max(1)).max(1)
}

/// `y` `(batch × tokens × dim)` = the stack on `x` (same shape) plus `positions` `(tokens × dim)`,
/// with `sh` the sizes of one attention call over the whole batch (its `batch` the sequences).
/// `p` holds the parameters in the order of [`crate::model::fused::StackShape::param_lengths`]:
/// per block norm1 w, b; qkv w, b; out w, b; norm2 w, b; ff1 w, b; ff2 w, b; then the final
/// norm's w, b.
pub fn forward(
    x: &[f32],
    p: &[&[f32]],
    sh: attention::Shape,
    positions: &[f32],
    mask: &Mask,
    y: &mut [f32],
) {
    let (n, d) = (sh.tokens, sh.heads * sh.head_dim);
    let per = sequences_per_item(n);
    y.par_chunks_mut(per * n * d)
        .zip(x.par_chunks(per * n * d))
        .enumerate()
        .for_each(|(item, (yc, xc))| {
            let first = item * per;
            let keys = mask.keys.as_ref().map(|k| &k[first * n..][..xc.len() / d]);
            item_forward(xc, p, sh, positions, keys, mask.causal, yc);
        });
}

/// [`forward`] of one work item's sequences, on the calling thread; `keys` their key validity.
fn item_forward(
    x: &[f32],
    p: &[&[f32]],
    sh: attention::Shape,
    positions: &[f32],
    keys: Option<&[f32]>,
    causal: bool,
    y: &mut [f32],
) {
    let (n, d) = (sh.tokens, sh.heads * sh.head_dim);
    let rows = x.len() / d;
    let mut h = x.to_vec();
    for row in h.chunks_mut(positions.len()) {
        add_into(row, positions);
    }
    let mut normed = vec![0f32; rows * d];
    let mut qkv = vec![0f32; rows * 3 * d];
    let mut mixed = vec![0f32; rows * d];
    let mut back = vec![0f32; rows * d];
    let mut wide = vec![0f32; rows * 4 * d];
    let mut probs = vec![0f32; sh.weights_len()];
    let norm_rows = |from: &[f32], w: &[f32], b: &[f32], to: &mut [f32]| {
        for (xr, yr) in from.chunks(d).zip(to.chunks_mut(d)) {
            norm::normalise(xr, w, b, yr, None);
        }
    };
    for l in 0..(p.len() - 2) / 12 {
        let q = &p[12 * l..12 * l + 12];
        norm_rows(&h, q[0], q[1], &mut normed);
        dense::forward_serial(&normed, q[2], q[3], &mut qkv);
        for (s, (xs, out)) in qkv
            .chunks(n * 3 * d)
            .zip(mixed.chunks_mut(n * d))
            .enumerate()
        {
            let k = keys.map(|k| &k[s * n..][..n]);
            attention::sequence(xs, sh, k, causal, &mut probs, out);
        }
        dense::forward_serial(&mixed, q[4], q[5], &mut back);
        add_into(&mut h, &back);
        norm_rows(&h, q[6], q[7], &mut normed);
        dense::forward_serial(&normed, q[8], q[9], &mut wide);
        wide.iter_mut().for_each(|v| *v = norm::gelu_one(*v));
        dense::forward_serial(&wide, q[10], q[11], &mut back);
        add_into(&mut h, &back);
    }
    let last = p.len();
    norm_rows(&h, p[last - 2], p[last - 1], y);
}
