//! Per-frame rows plus per-sequence rows: `y[b, t, s] = u[b, s] + frames[b, t / pool, map[s]]`
//! (nothing from `frames` where `map[s]` is `None`). The autoencoder's input layers on
//! `[x | c]`, with `c` the same for every frame, become a dense layer on `x` plus `W_c·c + b`
//! spread over the frames; its decoder's unpooling (latent frames repeated `pool` times, primal
//! slots filled, the rest zero) is the same op.

use std::time::Instant;

use candle_core::{bail, CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

use super::{slice, tensor, with_data};
use crate::model::profile::{self, Block};

/// `frames` `(b, L, K, f)`, `per_sequence` `(b, S, f)` → `(b, L·pool, S, f)`; `map` has `S`
/// entries, each a slot `< K` of `frames` or `None`.
pub fn spread(
    frames: &Tensor,
    per_sequence: &Tensor,
    map: &[Option<usize>],
    pool: usize,
) -> Result<Tensor> {
    let op = SpreadOp {
        map: map.to_vec(),
        pool,
        block: profile::current(),
    };
    frames
        .contiguous()?
        .apply_op2(&per_sequence.contiguous()?, op)
}

struct SpreadOp {
    map: Vec<Option<usize>>,
    pool: usize,
    block: Block,
}

impl SpreadOp {
    /// `(b, L, K, f)` of the frames argument.
    fn frame_dims(dims: &[usize]) -> Result<(usize, usize, usize, usize)> {
        match *dims {
            [b, l, k, f] => Ok((b, l, k, f)),
            _ => bail!("spread: frames {dims:?} are not (batch, frames, slots, features)"),
        }
    }
}

impl CustomOp2 for SpreadOp {
    fn name(&self) -> &'static str {
        "spread"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (b, l, k, f) = Self::frame_dims(l1.dims())?;
        let s = self.map.len();
        if l2.dims() != [b, s, f] || self.map.iter().flatten().any(|&m| m >= k) {
            bail!(
                "spread: per-sequence rows {:?} do not fit frames {:?}",
                l2.dims(),
                l1.dims()
            );
        }
        let (frames, u) = (slice(s1, l1)?, slice(s2, l2)?);
        let t = l * self.pool;
        let mut y = vec![0f32; b * t * s * f];
        y.par_chunks_mut(t * s * f)
            .zip(frames.par_chunks(l * k * f))
            .zip(u.par_chunks(s * f))
            .for_each(|((yb, fb), ub)| {
                for (ti, yt) in yb.chunks_mut(s * f).enumerate() {
                    let src = &fb[ti / self.pool * k * f..][..k * f];
                    for ((slot, row), us) in yt.chunks_mut(f).enumerate().zip(ub.chunks(f)) {
                        row.copy_from_slice(us);
                        if let Some(m) = self.map[slot] {
                            for (a, v) in row.iter_mut().zip(&src[m * f..][..f]) {
                                *a += v;
                            }
                        }
                    }
                }
            });
        Ok((CpuStorage::F32(y), Shape::from((b, t, s, f))))
    }

    fn bwd(
        &self,
        frames: &Tensor,
        per_sequence: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let start = Instant::now();
        let (b, l, k, f) = Self::frame_dims(frames.dims())?;
        let (s, t) = (self.map.len(), l * self.pool);
        let (df, du) = with_data(grad, |g| {
            let mut df = vec![0f32; b * l * k * f];
            let mut du = vec![0f32; b * s * f];
            df.par_chunks_mut(l * k * f)
                .zip(du.par_chunks_mut(s * f))
                .zip(g.par_chunks(t * s * f))
                .for_each(|((dfb, dub), gb)| {
                    for (ti, gt) in gb.chunks(s * f).enumerate() {
                        let dst = &mut dfb[ti / self.pool * k * f..][..k * f];
                        for ((slot, row), du) in gt.chunks(f).enumerate().zip(dub.chunks_mut(f)) {
                            for (a, v) in du.iter_mut().zip(row) {
                                *a += v;
                            }
                            if let Some(m) = self.map[slot] {
                                for (a, v) in dst[m * f..][..f].iter_mut().zip(row) {
                                    *a += v;
                                }
                            }
                        }
                    }
                });
            (df, du)
        })?;
        profile::backward(self.block, start);
        Ok((Some(tensor(df, frames)?), Some(tensor(du, per_sequence)?)))
    }
}
