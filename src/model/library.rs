//! The motion libraries shipped with a checkpoint, so generation can retrieve the motions whose
//! captions best match a prompt and feed their latents to the animal D_t:
//! - the human library: every human window of the dataset (all splits), encoded by E_h;
//! - the animal library: the animal *training* windows, encoded by E_a (test windows stay out, so
//!   the in-distribution evaluation never retrieves the motion it is scored against).
//!
//! Animal captions are embedded in their human version (subject → "person"), the same query
//! generation ranks the human library with, so the two libraries' similarities compare.
//!
//! Files per domain `d`: `d-library.safetensors` (`latents` f32 `[latent frames, 7, f_z]`,
//! `embeddings` f32 `[captions, 384]`, `tracks` f32 `[frames, 4]`: each frame's root x, z,
//! unwrapped heading and height, see [`tracks::track`]; `limbs` f32 `[frames, 4]`: the four limb ends'
//! heights ÷ standing height, see [`tracks::limb_heights`]; `heads` f32 `[frames]`: the head's
//! height ÷ standing height, see [`tracks::head_heights`]; in the animal library also `motion`
//! f32 `[frames, 3 + 4 × joints]`: the captured clips the windows were cut from, once each, at
//! 20 fps, per frame the root position (metres) and every joint's local rotation (x, y, z, w))
//! and `d-library.json` (per window: id, frames, first latent frame, latent frames, captions and
//! their embedding rows, first track row, first motion row).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::data::split::Split;
use crate::data::store::{Dataset, DomainKind};
use crate::data::{canonical, tracks};
use crate::error::{ce, Error, Result};
use crate::io::atomic::write_atomic;
use crate::text::cache::CachedEncoder;

use candle_core::Tensor;

use super::autoencoder::POOL;
use super::features::{normalised, offsets_of};
use super::fused;
use super::network::Network;
use crate::motion::skeleton::PRIMAL_SLOTS;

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
    /// First row of the window's root track in `tracks` and of its limb heights in `limbs`
    /// (`frames` rows each); `None` in libraries written before tracks existed.
    #[serde(default)]
    pub track: Option<usize>,
    /// First row of the window's captured motion in `motion` (`frames` rows; rows of the same
    /// clip are shared by its overlapping windows); `None` in the human library and in
    /// libraries written before captured motion was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<usize>,
}

/// Floats per row of a library's `motion` table for a skeleton of `joints` joints.
pub fn motion_width(joints: usize) -> usize {
    3 + 4 * joints
}

/// The splits each domain's library holds.
pub fn splits(domain: DomainKind) -> &'static [Split] {
    match domain {
        DomainKind::Human => &[Split::Train, Split::Test],
        DomainKind::Animal => &[Split::Train],
    }
}

/// Writes the library of `dataset`'s `domain` windows (the [`splits`] of that domain), encoded
/// by `net`'s encoder of that domain, into `dir` as `<domain>-library.*`; returns its windows.
pub fn write(
    dataset: &Dataset,
    net: &Network,
    domain: DomainKind,
    encoder: &mut CachedEncoder,
    dir: &Path,
) -> Result<usize> {
    let (index, data) = dataset.domain(domain);
    let ae = &net.domain(domain).ae;
    let skeleton = &data.skeleton.skeleton;
    let slots = skeleton.len() + 1;
    let dev = net.device();
    let offsets = Tensor::from_vec(offsets_of(skeleton), (1, slots, 3), dev).map_err(ce)?;
    let c = ae.encode_offsets(&offsets).map_err(ce)?;
    let fz = net.cfg.latent_dim;
    let (mut texts, mut entries, mut latents) =
        (Vec::<String>::new(), Vec::new(), Vec::<f32>::new());
    let mut roots: Vec<f32> = Vec::new();
    let mut limbs: Vec<f32> = Vec::new();
    let mut heads: Vec<f32> = Vec::new();
    // Captured motion, animal library only: each clip once, its windows pointing into it.
    let keep_motion = domain == DomainKind::Animal;
    let mut motion: Vec<f32> = Vec::new();
    let mut clip_rows: std::collections::BTreeMap<usize, usize> = Default::default();
    let width = motion_width(skeleton.len());
    let height = canonical::standing_height(skeleton);
    for split in splits(domain) {
        for w in index
            .windows
            .iter()
            .filter(|w| index.clips[w.clip].split == *split)
        {
            let clip = canonical::window(skeleton, &data.clips[w.clip], w.start, w.len)?;
            let t = w.len.div_ceil(POOL) * POOL;
            let mut x = normalised(&clip, &data.mean, &data.std);
            x.resize(t * slots * 6, 0.0);
            let mut mask = vec![0f32; t];
            mask[..w.len].iter_mut().for_each(|m| *m = 1.0);
            let xt = Tensor::from_vec(x, (1, t, slots, 6), dev).map_err(ce)?;
            let mt = Tensor::from_vec(mask, (1, t), dev).map_err(ce)?;
            let (z, _) = fused::inference(|| ae.encode(&xt, &c, &mt)).map_err(ce)?;
            let z: Vec<f32> = z.flatten_all().and_then(|z| z.to_vec1()).map_err(ce)?;
            let rows: Vec<usize> = (texts.len()..texts.len() + w.captions.len()).collect();
            let track = roots.len() / 4;
            let root_rows = tracks::track(skeleton, &clip).unwrap_or_else(|| vec![[0.0; 4]; w.len]);
            roots.extend(root_rows.iter().flatten());
            let mut limb_rows = tracks::limb_heights(skeleton, &clip, height);
            limb_rows.resize(w.len, [0.0; 4]);
            limbs.extend(limb_rows.iter().flatten());
            let mut head_rows = tracks::head_heights(skeleton, &clip, height);
            head_rows.resize(w.len, 0.0);
            heads.extend(head_rows);
            texts.extend(w.captions.iter().cloned());
            let motion_row = keep_motion.then(|| {
                let first = *clip_rows.entry(w.clip).or_insert_with(|| {
                    let row = motion.len() / width;
                    let c = &data.clips[w.clip];
                    for f in 0..c.frames() {
                        let t = c.root_translation()[f];
                        motion.extend([t.x as f32, t.y as f32, t.z as f32]);
                        for q in c.pose(f) {
                            motion.extend([q.x as f32, q.y as f32, q.z as f32, q.w as f32]);
                        }
                    }
                    row
                });
                first + w.start
            });
            entries.push(Entry {
                id: w.id.clone(),
                frames: w.len,
                offset: latents.len() / (PRIMAL_SLOTS * fz),
                latent_frames: t / POOL,
                captions: w.captions.clone(),
                rows,
                track: Some(track),
                motion: motion_row,
            });
            latents.extend(z);
        }
    }
    // Animal captions are embedded in their human version ("a pup sits down" → "a person sits
    // down"), the form generation queries both libraries with, so their similarities compare.
    if domain == DomainKind::Animal {
        let registry = crate::species::builtin()?;
        for t in &mut texts {
            *t = crate::text::prompt::to_human(t, "person", &registry);
        }
    }
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let vectors = encoder.embed(&refs)?;
    let frames = latents.len() / (PRIMAL_SLOTS * fz);
    let emb: Vec<u8> = vectors
        .iter()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let feat: Vec<u8> = latents.iter().flat_map(|v| v.to_le_bytes()).collect();
    let track_bytes: Vec<u8> = roots.iter().flat_map(|v| v.to_le_bytes()).collect();
    let limb_bytes: Vec<u8> = limbs.iter().flat_map(|v| v.to_le_bytes()).collect();
    let head_bytes: Vec<u8> = heads.iter().flat_map(|v| v.to_le_bytes()).collect();
    let motion_bytes: Vec<u8> = motion.iter().flat_map(|v| v.to_le_bytes()).collect();
    fn view(shape: Vec<usize>, data: &[u8]) -> safetensors::tensor::TensorView<'_> {
        safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape, data)
            .expect("shape matches")
    }
    let mut tensors = vec![
        (
            "embeddings".to_string(),
            view(vec![texts.len(), vectors.first().map_or(0, Vec::len)], &emb),
        ),
        (
            "latents".to_string(),
            view(vec![frames, PRIMAL_SLOTS, fz], &feat),
        ),
        (
            "tracks".to_string(),
            view(vec![roots.len() / 4, 4], &track_bytes),
        ),
        (
            "limbs".to_string(),
            view(vec![limbs.len() / 4, 4], &limb_bytes),
        ),
        ("heads".to_string(), view(vec![heads.len()], &head_bytes)),
    ];
    if keep_motion {
        tensors.push((
            "motion".to_string(),
            view(vec![motion.len() / width, width], &motion_bytes),
        ));
    }
    let bytes = safetensors::serialize(tensors, None)
        .map_err(|e| Error::Argument(format!("cannot serialise the library: {e}")))?;
    write_atomic(&dir.join(format!("{domain}-library.safetensors")), &bytes)?;
    write_atomic(
        &dir.join(format!("{domain}-library.json")),
        &serde_json::to_vec_pretty(&entries).expect("entries"),
    )?;
    Ok(entries.len())
}
