//! The network's steps at inference: a human clip encoded by E_h, its latent translated by the
//! animal D_t, the text-only rollout, and an animal latent decoded on a species' offsets.

use candle_core::Tensor;

use crate::error::{ce, Result};
use crate::model::autoencoder::POOL;
use crate::model::features::{normalised, offsets_of, unpack};
use crate::motion::skeleton::PRIMAL_SLOTS;
use crate::motion::{Clip, Skeleton};
use crate::rng::Rng;

use super::checkpoint::Checkpoint;

/// The human latent `(1, L, 7, f_z)` of the first `frames` frames of `clip` (canonical, 20 fps,
/// on the checkpoint's human skeleton), encoded by E_h.
pub fn encode_human(ck: &Checkpoint, clip: &Clip, frames: usize) -> Result<Tensor> {
    let dev = ck.net.device();
    let t = frames.div_ceil(POOL) * POOL;
    let slots = ck.human.skeleton.len() + 1;
    let mut x = normalised(clip, &ck.human_stats.mean, &ck.human_stats.std);
    x.truncate(frames * slots * 6);
    x.resize(t * slots * 6, 0.0);
    let mut mask = vec![0f32; t];
    mask[..frames].iter_mut().for_each(|m| *m = 1.0);
    let xt = Tensor::from_vec(x, (1, t, slots, 6), dev).map_err(ce)?;
    let mt = Tensor::from_vec(mask, (1, t), dev).map_err(ce)?;
    let offsets =
        Tensor::from_vec(offsets_of(&ck.human.skeleton), (1, slots, 3), dev).map_err(ce)?;
    let c = ck.net.human.ae.encode_offsets(&offsets).map_err(ce)?;
    let (z_h, _) = ck.net.human.ae.encode(&xt, &c, &mt).map_err(ce)?;
    Ok(z_h)
}

/// Relative size of the seeded noise in a text-only rollout (seed 0 adds none).
pub const ROLLOUT_NOISE: f64 = 0.1;

/// The text-only rollout of `l` latent frames; seeds other than 0 add Gaussian noise of
/// [`ROLLOUT_NOISE`] × each frame's own RMS to the frame before it is fed back. (The frame's
/// scale, not the human library's: a model trained on animal data alone has an untrained human
/// encoder, so its library says nothing about the animal latent's scale.)
pub fn rollout(ck: &Checkpoint, text: &Tensor, l: usize, seed: u64) -> Result<Tensor> {
    let width = PRIMAL_SLOTS * ck.config.model.latent_dim;
    let rng = std::cell::RefCell::new(Rng(seed));
    let noise = |_k: usize, frame: &Tensor| -> candle_core::Result<Option<Tensor>> {
        if seed == 0 {
            return Ok(None);
        }
        let rms = frame.sqr()?.mean_all()?.sqrt()?.to_scalar::<f32>()? as f64;
        let scale = ROLLOUT_NOISE * rms;
        let mut r = rng.borrow_mut();
        let values: Vec<f32> = (0..width).map(|_| (r.gaussian() * scale) as f32).collect();
        Tensor::from_vec(values, (1, 1, width), frame.device()).map(Some)
    };
    let z = ck
        .net
        .animal
        .text
        .rollout_noisy(text, l, noise)
        .map_err(ce)?;
    let fz = ck.config.model.latent_dim;
    z.reshape((1, l, PRIMAL_SLOTS, fz)).map_err(ce)
}

/// The animal latent of human latent `z_h` `(1, L, 7, f_z)` under `text` `(1, 384)`.
pub fn translate(ck: &Checkpoint, text: &Tensor, z_h: &Tensor) -> Result<Tensor> {
    let l = z_h.dim(1).map_err(ce)?;
    let mask = Tensor::ones((1, l), candle_core::DType::F32, z_h.device()).map_err(ce)?;
    ck.net.animal.text.forward(text, z_h, &mask).map_err(ce)
}

/// The first `frames` frames of animal latent `z` decoded on `skeleton`'s offsets, at 20 fps.
pub fn decode(ck: &Checkpoint, skeleton: &Skeleton, z: &Tensor, frames: usize) -> Result<Clip> {
    let dev = z.device();
    let l = z.dim(1).map_err(ce)?;
    let t = l * POOL;
    let slots = skeleton.len() + 1;
    let offsets = Tensor::from_vec(offsets_of(skeleton), (1, slots, 3), dev).map_err(ce)?;
    let ae = &ck.net.animal.ae;
    let c = ae.encode_offsets(&offsets).map_err(ce)?;
    let mut mask = vec![0f32; t];
    mask[..frames.min(t)].iter_mut().for_each(|m| *m = 1.0);
    let mt = Tensor::from_vec(mask, (1, t), dev).map_err(ce)?;
    let y = ae.decode(z, &c, &mt).map_err(ce)?.squeeze(0).map_err(ce)?;
    let y: Vec<Vec<Vec<f32>>> = y.to_vec3().map_err(ce)?;
    let s = &ck.animal_stats;
    unpack(&y[..frames.min(t)], &s.mean, &s.std)
}
