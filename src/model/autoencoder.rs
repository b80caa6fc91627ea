//! The joint-aware motion autoencoder (paper §3.1, Fig. 3), one instance per skeleton topology.
//!
//! Encoder: static offsets → offset features `c` `(batch, J+1, f_j)`, fed to every stage; per frame a
//! joint transformer over the J+1 tokens (6D rotations and the root-translation slot, each with its
//! `c`); a temporal transformer over frames (key-padding masked); average pooling over groups of 4
//! frames (masked); primal joint pooling keeps the 7 primal slots: `Z` `(batch, frames/4, 7, f_z)`.
//! Decoder: repeat each latent frame 4×, zero-fill non-primal slots, add `c` of the skeleton to
//! decode on, temporal then joint transformers, a linear head back to 6 numbers per slot.

use candle_core::{DType, Result, Tensor};
use candle_nn::VarBuilder;

use super::layers::{linear, AttentionMask, Linear, Transformer};
use super::profile::{scope, Block};
use super::ModelConfig;
use crate::motion::skeleton::PRIMAL_SLOTS;

/// Frames per latent frame.
pub const POOL: usize = 4;

/// The autoencoder of one topology.
pub struct MotionAutoencoder {
    slots: usize,
    cfg: ModelConfig,
    offset_in: Linear,
    offset_tf: Transformer,
    joint_in: Linear,
    joint_tf: Transformer,
    temp_in: Linear,
    temp_tf: Transformer,
    temp_out: Linear,
    to_latent: Linear,
    dec_in: Linear,
    dec_temp_in: Linear,
    dec_temp_tf: Transformer,
    dec_temp_out: Linear,
    dec_joint_tf: Transformer,
    head: Linear,
    primal: Tensor,
    /// Each slot itself: the encoder's input layer on `[x | c]`.
    slots_map: Vec<Option<usize>>,
    /// The primal index of each slot (none for the others): the decoder's unpooling.
    unpool: Vec<Option<usize>>,
}

impl MotionAutoencoder {
    /// An autoencoder for skeletons with `joints` joints whose primal joints are `primal`.
    pub fn new(
        joints: usize,
        primal: [usize; PRIMAL_SLOTS],
        cfg: &ModelConfig,
        vb: VarBuilder,
    ) -> Result<Self> {
        let slots = joints + 1;
        let (fj, dt, fz) = (cfg.joint_dim, cfg.temporal_dim, cfg.latent_dim);
        let dev = vb.device().clone();
        let mut unpool = vec![None; slots];
        for (k, &j) in primal.iter().enumerate() {
            unpool[j] = Some(k);
        }
        let tf = |dim, heads, name: &str| Transformer::new(dim, heads, cfg.layers, vb.pp(name));
        Ok(MotionAutoencoder {
            slots,
            cfg: cfg.clone(),
            offset_in: linear(3, fj, vb.pp("offset_in"))?,
            offset_tf: tf(fj, cfg.joint_heads, "offset_tf")?,
            joint_in: linear(6 + fj, fj, vb.pp("joint_in"))?,
            joint_tf: tf(fj, cfg.joint_heads, "joint_tf")?,
            temp_in: linear(slots * fj, dt, vb.pp("temp_in"))?,
            temp_tf: tf(dt, cfg.temporal_heads, "temp_tf")?,
            temp_out: linear(dt, slots * fj, vb.pp("temp_out"))?,
            to_latent: linear(fj, fz, vb.pp("to_latent"))?,
            dec_in: linear(fz + fj, fj, vb.pp("dec_in"))?,
            dec_temp_in: linear(slots * fj, dt, vb.pp("dec_temp_in"))?,
            dec_temp_tf: tf(dt, cfg.temporal_heads, "dec_temp_tf")?,
            dec_temp_out: linear(dt, slots * fj, vb.pp("dec_temp_out"))?,
            dec_joint_tf: tf(fj, cfg.joint_heads, "dec_joint_tf")?,
            head: linear(fj, 6, vb.pp("head"))?,
            primal: Tensor::from_vec(primal.map(|p| p as u32).to_vec(), PRIMAL_SLOTS, &dev)?,
            slots_map: (0..slots).map(Some).collect(),
            unpool,
        })
    }

    /// Number of slots per frame (joints + 1).
    pub fn slots(&self) -> usize {
        self.slots
    }

    /// Offset features: `offsets` `(batch, J+1, 3)` (the root slot zero) → `(batch, J+1, f_j)`.
    pub fn encode_offsets(&self, offsets: &Tensor) -> Result<Tensor> {
        let _block = scope(Block::JointEncoder);
        let x = self.offset_in.forward(&offsets.contiguous()?)?;
        self.offset_tf.forward(&x, &AttentionMask::ALL)
    }

    /// Per-frame joint transformer with offset features: `(b, t, J+1, f)` → `(b, t, J+1, f_j)`.
    fn joints(&self, tokens: &Tensor, tf: &Transformer) -> Result<Tensor> {
        let (b, t, s, f) = tokens.dims4()?;
        let x = tokens.reshape((b * t, s, f))?;
        tf.forward(&x, &AttentionMask::ALL)?.reshape((b, t, s, f))
    }

    /// Temporal transformer over flattened slots, with key padding: `(b, t, J+1, f_j)` → same.
    fn temporal(
        &self,
        x: &Tensor,
        mask: &Tensor,
        inp: &Linear,
        tf: &Transformer,
        out: &Linear,
    ) -> Result<Tensor> {
        let (b, t, s, f) = x.dims4()?;
        let h = inp.forward(&x.contiguous()?.reshape((b, t, s * f))?)?;
        let h = tf.forward(&h, &AttentionMask::padding(mask))?;
        out.forward(&h)?.reshape((b, t, s, f))
    }

    /// Encodes motion `x` `(batch, frames, J+1, 6)` (frames a multiple of 4) with offset features
    /// `c` and frame mask `mask` `(batch, frames)` (1 valid, 0 padding) into the latent
    /// `(batch, frames/4, 7, f_z)` and its mask `(batch, frames/4)`.
    pub fn encode(&self, x: &Tensor, c: &Tensor, mask: &Tensor) -> Result<(Tensor, Tensor)> {
        let (b, t, s, _) = x.dims4()?;
        let fj = self.cfg.joint_dim;
        let block = scope(Block::JointEncoder);
        let tokens = self.joint_in.forward_spread(x, c, &self.slots_map, 1)?;
        let h = self.joints(&tokens, &self.joint_tf)?;
        drop(block);
        let block = scope(Block::TemporalEncoder);
        let h = self.temporal(&h, mask, &self.temp_in, &self.temp_tf, &self.temp_out)?;
        drop(block);
        let _block = scope(Block::Pooling);
        // Masked average over groups of POOL frames.
        let l = t / POOL;
        let m = mask.to_dtype(DType::F32)?;
        let weighted = h.broadcast_mul(&m.reshape((b, t, 1, 1))?)?;
        let sums = weighted.reshape((b, l, POOL, s, fj))?.sum(2)?;
        let counts = m.reshape((b, l, POOL))?.sum(2)?;
        let pooled = sums.broadcast_div(&counts.clamp(1.0, f64::MAX)?.reshape((b, l, 1, 1))?)?;
        let primal = pooled.index_select(&self.primal, 2)?;
        let latent_mask = counts.gt(0.0)?.to_dtype(DType::F32)?;
        let z = self.to_latent.forward(&primal.contiguous()?)?;
        let z = z.broadcast_mul(&latent_mask.reshape((b, l, 1, 1))?)?;
        Ok((z, latent_mask))
    }

    /// Decodes latent `z` `(batch, L, 7, f_z)` on offset features `c` into motion
    /// `(batch, 4L, J+1, 6)`; `mask` `(batch, 4L)` marks the valid frames.
    pub fn decode(&self, z: &Tensor, c: &Tensor, mask: &Tensor) -> Result<Tensor> {
        let _block = scope(Block::Decoder);
        let h = self.dec_in.forward_spread(z, c, &self.unpool, POOL)?;
        let h = self.temporal(
            &h,
            mask,
            &self.dec_temp_in,
            &self.dec_temp_tf,
            &self.dec_temp_out,
        )?;
        let h = self.joints(&h, &self.dec_joint_tf)?;
        self.head.forward(&h.contiguous()?)
    }
}
