//! A transformer stack as one candle op (see [`super`]).

use std::sync::{Arc, Mutex};
use std::time::Instant;

use candle_core::{bail, CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};

use super::{slice, tensor, with_data};
use crate::model::kernels::attention::{self, Mask};
use crate::model::kernels::norm::{self, NormSaved};
use crate::model::kernels::{self, add_into, dense, pool};
use crate::model::profile::{self, Block};

/// Sizes of a transformer stack (see [`crate::model::layers::Transformer`]).
#[derive(Clone, Copy, Debug)]
pub struct StackShape {
    /// Token width.
    pub dim: usize,
    /// Attention heads.
    pub heads: usize,
    /// Blocks.
    pub layers: usize,
}

impl StackShape {
    /// Lengths of the parameters in the flat order of [`crate::model::layers::Transformer`]: per block
    /// norm1 w, b; qkv w, b; out w, b; norm2 w, b; ff1 w, b; ff2 w, b; then the final norm w, b.
    pub fn param_lengths(&self) -> Vec<usize> {
        let d = self.dim;
        let block = [
            d,
            d,
            3 * d * d,
            3 * d,
            d * d,
            d,
            d,
            d,
            4 * d * d,
            4 * d,
            4 * d * d,
            d,
        ];
        let mut v: Vec<usize> = (0..self.layers).flat_map(|_| block).collect();
        v.extend([d, d]);
        v
    }
}

/// Splits `flat` into consecutive pieces of `lengths`.
fn split<'a>(mut flat: &'a [f32], lengths: &[usize]) -> Vec<&'a [f32]> {
    lengths
        .iter()
        .map(|&n| {
            let (a, b) = flat.split_at(n);
            flat = b;
            a
        })
        .collect()
}

fn split_mut<'a>(mut flat: &'a mut [f32], lengths: &[usize]) -> Vec<&'a mut [f32]> {
    lengths
        .iter()
        .map(|&n| {
            let (a, b) = std::mem::take(&mut flat).split_at_mut(n);
            flat = b;
            a
        })
        .collect()
}

/// The weight and bias gradients at the front of `d` (a weight's and its bias's slices).
fn pair<'a>(d: &'a mut [&mut [f32]]) -> (&'a mut [f32], &'a mut [f32]) {
    match d {
        [w, b, ..] => (w, b),
        _ => unreachable!("parameters come in weight, bias pairs"),
    }
}

/// Sequences from which [`StackOp::infer`] runs them a few at a time through all blocks (a
/// clip's 196 frames of joint tokens do; one clip's frames in the temporal transformer do not,
/// and keep the layer-wide kernels' spread over threads).
const STACKED_SEQUENCES: usize = 16;

/// Activations of one block kept for the backward pass.
struct BlockSaved {
    ln1: NormSaved,
    y1: Vec<f32>,
    qkv: Vec<f32>,
    probs: Vec<f32>,
    mixed: Vec<f32>,
    ln2: NormSaved,
    y2: Vec<f32>,
    f1: Vec<f32>,
    a1: Vec<f32>,
}

struct Saved {
    blocks: Vec<BlockSaved>,
    last: NormSaved,
}

impl Saved {
    /// Gives every buffer back to [`pool`].
    fn recycle(self) {
        for b in self.blocks {
            b.ln1.recycle();
            b.ln2.recycle();
            for v in [b.y1, b.qkv, b.probs, b.mixed, b.y2, b.f1, b.a1] {
                pool::recycle(v);
            }
        }
        self.last.recycle();
    }
}

/// A transformer stack `(batch, tokens, dim)` → same, with its parameters flattened into one
/// tensor (order of [`StackShape::param_lengths`]), `positions` `(tokens × dim)` added first.
pub fn transformer(
    x: &Tensor,
    params: &Tensor,
    shape: StackShape,
    positions: Arc<Vec<f32>>,
    mask: Mask,
) -> Result<Tensor> {
    let op = StackOp {
        shape,
        positions,
        mask,
        saved: Mutex::new(None),
        block: profile::current(),
    };
    x.contiguous()?.apply_op2(params, op)
}

struct StackOp {
    shape: StackShape,
    positions: Arc<Vec<f32>>,
    mask: Mask,
    saved: Mutex<Option<Saved>>,
    block: Block,
}

impl StackOp {
    fn attention_shape(&self, rows: usize) -> attention::Shape {
        let tokens = self.positions.len() / self.shape.dim;
        attention::Shape {
            batch: rows / tokens,
            tokens,
            heads: self.shape.heads,
            head_dim: self.shape.dim / self.shape.heads,
        }
    }

    /// The forward pass of `x` `(rows × dim)`: the output and the activations. Every buffer
    /// but the output comes from [`pool`] (each kernel overwrites its output in full).
    fn run(&self, x: &[f32], params: &[f32]) -> (Vec<f32>, Saved) {
        let d = self.shape.dim;
        let rows = x.len() / d;
        let p = split(params, &self.shape.param_lengths());
        let sh = self.attention_shape(rows);
        let mut h = pool::scratch(x.len());
        h.copy_from_slice(x);
        for row in h.chunks_mut(self.positions.len()) {
            add_into(row, &self.positions);
        }
        let mut ao = pool::scratch(rows * d);
        let mut blocks = Vec::with_capacity(self.shape.layers);
        for l in 0..self.shape.layers {
            let q = &p[12 * l..12 * l + 12];
            let mut y1 = pool::scratch(rows * d);
            let ln1 = norm::layer_norm(&h, q[0], q[1], &mut y1);
            let mut qkv = pool::scratch(rows * 3 * d);
            dense::forward(&y1, q[2], q[3], &mut qkv);
            let mut mixed = pool::scratch(rows * d);
            let probs = attention::forward(&qkv, sh, &self.mask, &mut mixed);
            dense::forward(&mixed, q[4], q[5], &mut ao);
            add_into(&mut h, &ao);
            let mut y2 = pool::scratch(rows * d);
            let ln2 = norm::layer_norm(&h, q[6], q[7], &mut y2);
            let mut f1 = pool::scratch(rows * 4 * d);
            dense::forward(&y2, q[8], q[9], &mut f1);
            let mut a1 = pool::scratch(rows * 4 * d);
            norm::gelu(&f1, &mut a1);
            dense::forward(&a1, q[10], q[11], &mut ao);
            add_into(&mut h, &ao);
            blocks.push(BlockSaved {
                ln1,
                y1,
                qkv,
                probs,
                mixed,
                ln2,
                y2,
                f1,
                a1,
            });
        }
        let n = p.len();
        let mut y = vec![0f32; rows * d];
        let last = norm::layer_norm(&h, p[n - 2], p[n - 1], &mut y);
        pool::recycle(h);
        pool::recycle(ao);
        (y, Saved { blocks, last })
    }

    /// The forward pass of `x` `(rows × dim)` alone: many short sequences a few at a time
    /// through every block ([`kernels::stack`]), fewer layer by layer over all rows.
    fn infer(&self, x: &[f32], params: &[f32]) -> Vec<f32> {
        let sh = self.attention_shape(x.len() / self.shape.dim);
        if sh.batch < STACKED_SEQUENCES {
            let (y, saved) = self.run(x, params);
            saved.recycle();
            return y;
        }
        let p = split(params, &self.shape.param_lengths());
        let mut y = vec![0f32; x.len()];
        kernels::stack::forward(x, &p, sh, &self.positions, &self.mask, &mut y);
        y
    }

    /// The backward pass: gradients of the input and of the flat parameters.
    fn back(&self, g: &[f32], params: &[f32], saved: &Saved) -> (Vec<f32>, Vec<f32>) {
        let d = self.shape.dim;
        let rows = g.len() / d;
        let lengths = self.shape.param_lengths();
        let p = split(params, &lengths);
        let mut dflat = vec![0f32; params.len()];
        let mut dp = split_mut(&mut dflat, &lengths);
        let sh = self.attention_shape(rows);
        let n = p.len();
        let mut dh = vec![0f32; rows * d];
        let (dw, db) = pair(&mut dp[n - 2..]);
        norm::layer_norm_backward(g, &saved.last, p[n - 2], &mut dh, dw, db);
        // Every kernel below overwrites its output, so one set of buffers serves all layers.
        let mut tmp = pool::scratch(rows * d);
        let (mut da1, mut df1) = (pool::scratch(rows * 4 * d), pool::scratch(rows * 4 * d));
        let (mut dy, mut dmixed) = (pool::scratch(rows * d), pool::scratch(rows * d));
        let mut dqkv = pool::scratch(rows * 3 * d);
        for l in (0..self.shape.layers).rev() {
            let s = &saved.blocks[l];
            let q = &p[12 * l..12 * l + 12];
            let dq = &mut dp[12 * l..12 * l + 12];
            // h = h_mid + ff2(gelu(ff1(ln2(h_mid))))
            dense::backward_input(&dh, q[10], d, &mut da1);
            let (a, b) = pair(&mut dq[10..12]);
            dense::backward_params(&s.a1, &dh, a, b);
            norm::gelu_backward(&s.f1, &da1, &mut df1);
            dense::backward_input(&df1, q[8], 4 * d, &mut dy);
            let (a, b) = pair(&mut dq[8..10]);
            dense::backward_params(&s.y2, &df1, a, b);
            let (a, b) = pair(&mut dq[6..8]);
            norm::layer_norm_backward(&dy, &s.ln2, q[6], &mut tmp, a, b);
            add_into(&mut dh, &tmp);
            // h_mid = h_in + out(attention(qkv(ln1(h_in))))
            dense::backward_input(&dh, q[4], d, &mut dmixed);
            let (a, b) = pair(&mut dq[4..6]);
            dense::backward_params(&s.mixed, &dh, a, b);
            attention::backward(&dmixed, &s.qkv, &s.probs, sh, &mut dqkv);
            dense::backward_input(&dqkv, q[2], 3 * d, &mut dy);
            let (a, b) = pair(&mut dq[2..4]);
            dense::backward_params(&s.y1, &dqkv, a, b);
            let (a, b) = pair(&mut dq[0..2]);
            norm::layer_norm_backward(&dy, &s.ln1, q[0], &mut tmp, a, b);
            add_into(&mut dh, &tmp);
        }
        for v in [tmp, da1, df1, dy, dmixed, dqkv] {
            pool::recycle(v);
        }
        (dh, dflat)
    }
}

impl CustomOp2 for StackOp {
    fn name(&self) -> &'static str {
        "transformer"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (x, params) = (slice(s1, l1)?, slice(s2, l2)?);
        let d = self.shape.dim;
        let want: usize = self.shape.param_lengths().iter().sum();
        if l1.dims().len() != 3 || l1.dims()[2] != d || params.len() != want {
            bail!(
                "transformer: input {:?} or {} parameters do not fit {:?}",
                l1.dims(),
                params.len(),
                self.shape
            );
        }
        if l1.dims()[1] * d != self.positions.len() {
            bail!(
                "transformer: {} tokens but positions for {}",
                l1.dims()[1],
                self.positions.len() / d
            );
        }
        if super::is_inference() {
            return Ok((CpuStorage::F32(self.infer(x, params)), l1.shape().clone()));
        }
        let (y, saved) = self.run(x, params);
        *self.saved.lock().expect("saved activations") = Some(saved);
        Ok((CpuStorage::F32(y), l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        params: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let start = Instant::now();
        let saved = self.saved.lock().expect("saved activations").take();
        let saved = match saved {
            Some(s) => s,
            None => with_data(params, |ps| with_data(x, |xs| self.run(xs, ps).1))??,
        };
        let (dx, dp) = with_data(params, |ps| with_data(grad, |g| self.back(g, ps, &saved)))??;
        saved.recycle();
        profile::backward(self.block, start);
        Ok((Some(tensor(dx, x)?), Some(tensor(dp, params)?)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    fn values(len: usize, seed: usize) -> Vec<f32> {
        crate::model::kernels::test_values(len, seed, 0.5)
    }

    /// Inference mode runs many short sequences through all blocks a few at a time; it must
    /// give the layer-by-layer pass's output, and a backward pass through it still works.
    #[test]
    fn inference_mode_matches_the_layer_by_layer_pass() {
        let dev = Device::Cpu;
        for (tokens, causal) in [(23, false), (36, true)] {
            let shape = StackShape {
                dim: 16,
                heads: 4,
                layers: 2,
            };
            let batch = STACKED_SEQUENCES + 21;
            let n: usize = shape.param_lengths().iter().sum();
            let params = Var::from_vec(values(n, 1), n, &dev).unwrap();
            let x = Tensor::from_vec(values(batch * tokens * 16, 2), (batch, tokens, 16), &dev)
                .unwrap();
            let positions = Arc::new(values(tokens * 16, 3));
            let mut keys = vec![1f32; batch * tokens];
            keys[5 * tokens + 3] = 0.0;
            keys[(batch - 1) * tokens + tokens - 1] = 0.0;
            let mask = Mask {
                keys: Some(keys),
                causal,
            };
            let run = || {
                transformer(
                    &x,
                    params.as_tensor(),
                    shape,
                    positions.clone(),
                    mask.clone(),
                )
                .unwrap()
            };
            let kept = run();
            let fast = super::super::inference(run);
            let (a, b): (Vec<f32>, Vec<f32>) = (
                kept.flatten_all().unwrap().to_vec1().unwrap(),
                fast.flatten_all().unwrap().to_vec1().unwrap(),
            );
            let worst = a
                .iter()
                .zip(&b)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f32::max);
            assert!(worst < 1e-5, "{tokens} tokens: outputs differ by {worst}");
            let g_kept = kept.sum_all().unwrap().backward().unwrap();
            let g_fast = fast.sum_all().unwrap().backward().unwrap();
            let (ga, gb): (Vec<f32>, Vec<f32>) = (
                g_kept.get(params.as_tensor()).unwrap().to_vec1().unwrap(),
                g_fast.get(params.as_tensor()).unwrap().to_vec1().unwrap(),
            );
            assert_eq!(ga, gb, "the recomputed backward pass is the same");
        }
    }
}
