//! What the systems that are not the model draw their motion from: the animal training windows
//! for nearest-neighbour retrieval, and the human windows the model's library points at.

use std::collections::BTreeMap;

use crate::data::canonical;
use crate::data::split::Split;
use crate::data::store::{Dataset, DomainKind};
use crate::error::{Error, Result};
use crate::generate::checkpoint::Checkpoint;
use crate::generate::retrieval::Query;
use crate::model::autoencoder::POOL;

use super::features::{motion_features, physical, Physical, DIM};
use super::Embed;

/// Windows of `domain` in `splits` as (canonical clip, captions).
pub fn windows(
    dataset: &Dataset,
    domain: DomainKind,
    splits: &[Split],
) -> Result<Vec<(crate::motion::Clip, Vec<String>)>> {
    let index = &dataset.index.domains[domain];
    let d = &dataset.domains[domain];
    let mut out = Vec::new();
    for w in &index.windows {
        if splits.contains(&index.clips[w.clip].split) {
            let clip = canonical::window(&d.skeleton.skeleton, &d.clips[w.clip], w.start, w.len)?;
            out.push((clip, w.captions.clone()));
        }
    }
    Ok(out)
}

/// The motion sources of the baselines, over one dataset.
pub struct Sources<'a> {
    dataset: &'a Dataset,
    /// Evaluator features of each animal training window.
    features: Vec<Vec<[f32; DIM]>>,
    /// Physical checks of each animal training window.
    physical: Vec<Physical>,
    /// (window, caption embedding) of every animal training caption.
    captions: Vec<(usize, Vec<f32>)>,
    /// Human window id → its index in the dataset's human windows.
    human: BTreeMap<&'a str, usize>,
}

impl<'a> Sources<'a> {
    /// The sources of `dataset`; `embed` embeds the animal training captions.
    pub fn new(dataset: &'a Dataset, embed: &mut Embed) -> Result<Sources<'a>> {
        let skel = &dataset.domains.animal.skeleton.skeleton;
        let train = windows(dataset, DomainKind::Animal, &[Split::Train])?;
        let mut texts = Vec::new();
        let mut owner = Vec::new();
        for (i, (_, caps)) in train.iter().enumerate() {
            for c in caps {
                texts.push(c.as_str());
                owner.push(i);
            }
        }
        let vectors = embed(&texts)?;
        let human = dataset
            .index
            .domains
            .human
            .windows
            .iter()
            .enumerate()
            .map(|(i, w)| (w.id.as_str(), i))
            .collect();
        Ok(Sources {
            dataset,
            features: train
                .iter()
                .map(|(c, _)| motion_features(skel, c))
                .collect::<Result<_>>()?,
            physical: train.iter().map(|(c, _)| physical(skel, c)).collect(),
            captions: owner.into_iter().zip(vectors).collect(),
            human,
        })
    }

    /// Features and physical checks of the animal training window whose caption is nearest
    /// (cosine) to `query`.
    pub fn nearest(&self, query: &[f32]) -> (&[[f32; DIM]], Physical) {
        let score = |v: &[f32]| v.iter().zip(query).map(|(a, b)| a * b).sum::<f32>();
        let i = self
            .captions
            .iter()
            .max_by(|a, b| score(&a.1).total_cmp(&score(&b.1)))
            .map_or(0, |c| c.0);
        (&self.features[i], self.physical[i])
    }

    /// Evaluator features of the human motion `ck`'s library gives `query` (a prompt's human
    /// version), for `frames` frames (20 fps) under `seed`: the part of the window that
    /// generation translates. When no window fits well enough (generation falls back to the
    /// text-only rollout) the best-ranked window from its start, and `true`.
    pub fn human_motion(
        &self,
        ck: &Checkpoint,
        query: &Query,
        frames: usize,
        seed: u64,
    ) -> Result<(Vec<[f32; DIM]>, bool)> {
        let library = &ck.library;
        let (entry, start, fell_back) = match library.choose(query, frames, seed) {
            Ok(c) => (c.pick.entry, c.start * POOL, false),
            Err(_) => match library.rank(query, frames).first() {
                Some(m) => (m.entry, 0, true),
                None => return Err(Error::Argument("the human library is empty".into())),
            },
        };
        let id = &library.entries[entry].id;
        let &w = self.human.get(id.as_str()).ok_or_else(|| {
            Error::Argument(format!(
                "library window '{id}' is not in the dataset (was the checkpoint trained on it?)"
            ))
        })?;
        let d = &self.dataset.domains.human;
        let win = &self.dataset.index.domains.human.windows[w];
        let len = frames.min(win.len - start.min(win.len - 1));
        let skel = &d.skeleton.skeleton;
        let clip = canonical::window(skel, &d.clips[win.clip], win.start + start, len)?;
        Ok((motion_features(skel, &clip)?, fell_back))
    }
}
