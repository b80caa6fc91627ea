//! The text decoder D_t (paper §3.1–3.2): a causal transformer whose first token is the text
//! embedding and whose next tokens are latent frames. Output k predicts latent frame k from the
//! text and frames `0..k` of the input latent. Trained with teacher forcing; at inference it maps a
//! human latent to an animal latent in one pass, or rolls out autoregressively from text alone.

use candle_core::{Result, Tensor};
use candle_nn::VarBuilder;

use super::layers::{linear, positions, AttentionMask, Linear, Transformer};
use super::profile::{scope, Block};
use super::ModelConfig;
use crate::motion::skeleton::PRIMAL_SLOTS;

/// D_t for one target domain.
pub struct TextDecoder {
    text_in: Linear,
    z_in: Linear,
    tf: Transformer,
    out: Linear,
    dim: usize,
    frame: usize,
}

impl TextDecoder {
    /// A decoder for latents of 7 × `cfg.latent_dim` per frame and text embeddings of `text_dim`.
    pub fn new(cfg: &ModelConfig, text_dim: usize, vb: VarBuilder) -> Result<TextDecoder> {
        let frame = PRIMAL_SLOTS * cfg.latent_dim;
        let d = cfg.decoder_dim;
        Ok(TextDecoder {
            text_in: linear(text_dim, d, vb.pp("text_in"))?,
            z_in: linear(frame, d, vb.pp("z_in"))?,
            tf: Transformer::new(d, cfg.decoder_heads, cfg.decoder_layers, vb.pp("tf"))?,
            out: linear(d, frame, vb.pp("out"))?,
            dim: d,
            frame,
        })
    }

    /// Teacher-forced pass: `text` `(batch, text_dim)`, `z` `(batch, L, 7, f_z)`, `mask`
    /// `(batch, L)` → predicted latent `(batch, L, 7, f_z)`.
    pub fn forward(&self, text: &Tensor, z: &Tensor, mask: &Tensor) -> Result<Tensor> {
        let _block = scope(Block::TextDecoder);
        let (b, l, k, f) = z.dims4()?;
        let t = self.text_in.forward(text)?.unsqueeze(1)?;
        let prev = z
            .narrow(1, 0, l - 1)?
            .contiguous()?
            .reshape((b, l - 1, k * f))?;
        let tokens = Tensor::cat(&[&t, &self.z_in.forward(&prev)?], 1)?;
        let out = self.run(&tokens, Some(mask))?;
        out.reshape((b, l, k, f))
    }

    fn run(&self, tokens: &Tensor, keys: Option<&Tensor>) -> Result<Tensor> {
        let mask = AttentionMask { keys, causal: true };
        self.out.forward(&self.tf.forward(tokens, &mask)?)
    }

    /// Autoregressive rollout of `frames` latent frames from `text` `(batch, text_dim)` alone:
    /// `(batch, frames, 7, f_z)`.
    pub fn rollout(&self, text: &Tensor, frames: usize) -> Result<Tensor> {
        self.rollout_noisy(text, frames, |_, _| Ok(None))
    }

    /// [`TextDecoder::rollout`] where `noise(k, frame)` may give a tensor `(batch, 1, 7·f_z)`
    /// added to latent frame `k` (`frame`, the same shape) before it is fed back (seeded
    /// variation of a rollout). Each step runs only the new token, with the attention keys and
    /// values of the earlier ones cached.
    pub fn rollout_noisy(
        &self,
        text: &Tensor,
        frames: usize,
        noise: impl Fn(usize, &Tensor) -> Result<Option<Tensor>>,
    ) -> Result<Tensor> {
        let b = text.dim(0)?;
        let dev = text.device();
        let pos = positions(frames + 1, self.dim, dev)?;
        let mut caches = vec![None; self.tf.layers()];
        let mut token = self.text_in.forward(text)?.unsqueeze(1)?;
        let mut outs = Vec::with_capacity(frames);
        for k in 0..frames {
            let x = token.broadcast_add(&pos.narrow(0, k, 1)?)?;
            let mut next = self.out.forward(&self.tf.step(&x, &mut caches)?)?;
            if let Some(e) = noise(k, &next)? {
                next = next.broadcast_add(&e)?;
            }
            token = self.z_in.forward(&next)?;
            outs.push(next);
        }
        Tensor::cat(&outs, 1)?.reshape((b, frames, PRIMAL_SLOTS, self.frame / PRIMAL_SLOTS))
    }

    /// The rollout that re-runs the whole sequence at every step (no cache): the reference that
    /// [`TextDecoder::rollout`] is tested against.
    pub fn rollout_uncached(&self, text: &Tensor, frames: usize) -> Result<Tensor> {
        let b = text.dim(0)?;
        let mut tokens = self.text_in.forward(text)?.unsqueeze(1)?;
        let mut outs = Vec::with_capacity(frames);
        for _ in 0..frames {
            let n = tokens.dim(1)?;
            let next = self.run(&tokens, None)?.narrow(1, n - 1, 1)?;
            tokens = Tensor::cat(&[&tokens, &self.z_in.forward(&next.contiguous()?)?], 1)?;
            outs.push(next);
        }
        Tensor::cat(&outs, 1)?.reshape((b, frames, PRIMAL_SLOTS, self.frame / PRIMAL_SLOTS))
    }
}
