//! The human motion library shipped with a checkpoint: every human window of the dataset (its
//! normalised features and its captions with their embeddings), so generation can retrieve the
//! human motions that best match a prompt's human version.
//!
//! Files: `human-library.safetensors` (`features` f32 `[frames, J+1, 6]`, `embeddings` f32
//! `[captions, 384]`) and `human-library.json` (per window: id, first frame, frames, captions and
//! their embedding rows).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::data::store::Dataset;
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::text::cache::CachedEncoder;

use super::batch::windows;

/// One library entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// The dataset window id.
    pub id: String,
    /// First frame in `features`.
    pub offset: usize,
    /// Frames.
    pub frames: usize,
    /// Captions.
    pub captions: Vec<String>,
    /// Rows of the captions in `embeddings`.
    pub rows: Vec<usize>,
}

/// Writes the library of `dataset`'s human windows (all splits) into `dir`.
pub fn write(dataset: &Dataset, encoder: &mut CachedEncoder, dir: &Path) -> Result<usize> {
    let mut texts = Vec::new();
    let mut entries = Vec::new();
    let mut features: Vec<f32> = Vec::new();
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
        let slots = w.slots;
        for (i, f) in w.features.iter().enumerate() {
            entries.push(Entry {
                id: String::new(),
                offset: features.len() / (slots * 6),
                frames: w.lengths[i],
                captions: w.captions[i].iter().map(|&r| texts[r].clone()).collect(),
                rows: w.captions[i].clone(),
            });
            features.extend_from_slice(f);
        }
        debug_assert!(texts.len() >= before);
    }
    for (e, id) in entries.iter_mut().zip(ids) {
        e.id = id;
    }
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let vectors = encoder.embed(&refs)?;
    let slots = dataset.domains["human"].skeleton.skeleton.len() + 1;
    let frames = features.len() / (slots * 6);
    let emb: Vec<u8> = vectors
        .iter()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let feat: Vec<u8> = features.iter().flat_map(|v| v.to_le_bytes()).collect();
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
            ("features".to_string(), view(vec![frames, slots, 6], &feat)),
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
