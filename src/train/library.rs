//! The human motion library shipped with a checkpoint: every human window of the dataset, encoded
//! by the checkpoint's human encoder E_h, with its captions and their embeddings, so generation can
//! retrieve the human motions that best match a prompt's human version and feed their latents to
//! the animal D_t.
//!
//! Files: `human-library.safetensors` (`latents` f32 `[latent frames, 7, f_z]`, `embeddings` f32
//! `[captions, 384]`) and `human-library.json` (per window: id, frames, first latent frame, latent
//! frames, captions and their embedding rows).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::data::store::Dataset;
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::text::cache::CachedEncoder;

use candle_core::{Device, Tensor};

use crate::model::network::Network;

use super::batch::{offsets_of, windows};
use super::ce;

/// One library entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// The dataset window id.
    pub id: String,
    /// Frames of the window (20 fps).
    pub frames: usize,
    /// First latent frame in `latents`.
    pub offset: usize,
    /// Latent frames (`frames / 4`, rounded up).
    pub latent_frames: usize,
    /// Captions.
    pub captions: Vec<String>,
    /// Rows of the captions in `embeddings`.
    pub rows: Vec<usize>,
}

/// Writes the library of `dataset`'s human windows (all splits), encoded by `net`, into `dir`.
pub fn write(
    dataset: &Dataset,
    net: &Network,
    encoder: &mut CachedEncoder,
    dir: &Path,
) -> Result<usize> {
    let mut texts = Vec::new();
    let mut entries = Vec::new();
    let mut latents: Vec<f32> = Vec::new();
    let skeleton = &dataset.domains["human"].skeleton.skeleton;
    let slots = skeleton.len() + 1;
    let dev = Device::Cpu;
    let offsets = Tensor::from_vec(offsets_of(skeleton), (1, slots, 3), &dev).map_err(ce)?;
    let c = net.human.ae.encode_offsets(&offsets).map_err(ce)?;
    let fz = net.cfg.latent_dim;
    let index = &dataset.index.domains["human"];
    let mut ids = Vec::new();
    for split in ["train", "test"] {
        ids.extend(
            index
                .windows
                .iter()
                .filter(|w| index.clips[w.clip].split == split)
                .map(|w| w.id.clone()),
        );
        let before = texts.len();
        let w = windows(dataset, "human", split, &mut texts)?;
        for (i, f) in w.features.iter().enumerate() {
            let t = w.lengths[i].div_ceil(4) * 4;
            let mut x = f.clone();
            x.resize(t * slots * 6, 0.0);
            let mut mask = vec![0f32; t];
            mask[..w.lengths[i]].iter_mut().for_each(|m| *m = 1.0);
            let xt = Tensor::from_vec(x, (1, t, slots, 6), &dev).map_err(ce)?;
            let mt = Tensor::from_vec(mask, (1, t), &dev).map_err(ce)?;
            let (z, _) = net.human.ae.encode(&xt, &c, &mt).map_err(ce)?;
            let z: Vec<f32> = z.flatten_all().and_then(|z| z.to_vec1()).map_err(ce)?;
            entries.push(Entry {
                id: String::new(),
                frames: w.lengths[i],
                offset: latents.len() / (7 * fz),
                latent_frames: t / 4,
                captions: w.captions[i].iter().map(|&r| texts[r].clone()).collect(),
                rows: w.captions[i].clone(),
            });
            latents.extend(z);
        }
        debug_assert!(texts.len() >= before);
    }
    for (e, id) in entries.iter_mut().zip(ids) {
        e.id = id;
    }
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let vectors = encoder.embed(&refs)?;
    let frames = latents.len() / (7 * fz);
    let emb: Vec<u8> = vectors
        .iter()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let feat: Vec<u8> = latents.iter().flat_map(|v| v.to_le_bytes()).collect();
    fn view(shape: Vec<usize>, data: &[u8]) -> safetensors::tensor::TensorView<'_> {
        safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape, data)
            .expect("shape matches")
    }
    let bytes = safetensors::serialize(
        vec![
            (
                "embeddings".to_string(),
                view(vec![texts.len(), vectors.first().map_or(0, Vec::len)], &emb),
            ),
            ("latents".to_string(), view(vec![frames, 7, fz], &feat)),
        ],
        None,
    )
    .map_err(|e| Error::Argument(format!("cannot serialise the library: {e}")))?;
    write_atomic(&dir.join("human-library.safetensors"), &bytes)?;
    write_atomic(
        &dir.join("human-library.json"),
        &serde_json::to_vec_pretty(&entries).expect("entries"),
    )?;
    Ok(entries.len())
}
