//! The evaluation protocols and the systems compared.
//!
//! - In-distribution: every (window, caption) of the animal test split; FID against the animal
//!   test split.
//! - Out-of-distribution: every caption of the human test split with its subject swapped to
//!   "dog" and body words mapped; FID-OOD against all real animal motion (train and test).
//!
//! Each repetition `r` generates with seed `r` and reshuffles the R-precision batches and the
//! Diversity pairs with seed `r`.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::Serialize;

use crate::data::canonical;
use crate::data::split::Split;
use crate::data::store::{Dataset, DomainKind};
use crate::error::ce;
use crate::error::Result;
use crate::generate::checkpoint::Checkpoint;
use crate::generate::retrieval::Query;
use crate::generate::{self, Motion, Request};
use crate::motion::{Clip, Skeleton};
use crate::rng::Rng;
use crate::species::Species;
use crate::text::prompt;

use super::evaluator::Evaluator;
use super::features::{motion_features, physical, Physical};
use super::metrics::{self, Metric};
use super::prompts::PromptScore;
use super::sources::{windows, Sources};
use super::Embed;

/// A system under evaluation.
pub enum System<'a> {
    /// The real motion of each prompt (in-distribution only).
    Real,
    /// The animal training window whose caption is nearest to the prompt (cosine).
    Retrieval,
    /// A diagnostic: the human motion the checkpoint's library gives each prompt, before D_t
    /// translates it, scored against the prompt's human version.
    HumanSource(&'a Checkpoint),
    /// A checkpoint, driven by library human motion (the method) or by its text-only rollout.
    Model {
        /// Its short key (`full`, `text-only`, `animal-only`, an ablation's name).
        key: String,
        /// Its name in the report.
        name: String,
        /// The checkpoint.
        checkpoint: &'a Checkpoint,
        /// Use the text-only rollout instead of human motion.
        text_only: bool,
        /// Apply the foot-skate cleanup.
        clean_feet: bool,
    },
}

impl System<'_> {
    /// Its short key in the JSON report: `real`, `retrieval`, or the model's key.
    pub fn key(&self) -> String {
        match self {
            System::Real => "real".into(),
            System::Retrieval => "retrieval".into(),
            System::HumanSource(_) => "human-source".into(),
            System::Model { key, .. } => key.clone(),
        }
    }

    /// Its name in the report.
    pub fn name(&self) -> String {
        match self {
            System::Real => "real motion".into(),
            System::Retrieval => "nearest-neighbour retrieval".into(),
            System::HumanSource(_) => "its human library motion, before translation".into(),
            System::Model { name, .. } => name.clone(),
        }
    }
}

/// One prompt of a protocol.
#[derive(Clone, Debug)]
pub struct Item {
    /// The prompt.
    pub text: String,
    /// Its sentence embedding.
    pub embedding: Vec<f32>,
    /// The embedding of its human version (to retrieve human motion by).
    pub human_embedding: Vec<f32>,
    /// Frames at 20 fps.
    pub frames: usize,
    /// The real motion, if the protocol has one.
    pub real: Option<usize>,
}

/// A protocol's prompts and reference motion.
pub struct Protocol {
    /// `in-distribution` or `out-of-distribution`.
    pub name: String,
    /// The prompts.
    pub items: Vec<Item>,
    /// Evaluator features of real motions referenced by [`Item::real`].
    pub real: Vec<Vec<[f32; super::features::DIM]>>,
    /// Physical checks of those real motions.
    pub real_physical: Vec<Physical>,
    /// Indices into `real` of the FID reference set.
    pub reference: Vec<usize>,
}

/// Mean and 95 % half-width of one metric.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Stat {
    /// Mean over repetitions.
    pub mean: f64,
    /// Half-width of the 95 % confidence interval.
    pub ci: f64,
}

/// One system's numbers on one protocol.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The system's key ([`System::key`]).
    pub key: String,
    /// The system's name.
    pub system: String,
    /// Metric → value.
    pub metrics: BTreeMap<Metric, Stat>,
    /// Each prompt's mean distance to its text, in the protocol's order (written to
    /// `eval-prompts.md`, not to the JSON report).
    #[serde(skip)]
    pub prompts: Vec<PromptScore>,
}

/// Settings of an evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct Settings {
    /// Repetitions.
    pub repetitions: usize,
    /// R-precision batch size.
    pub batch: usize,
    /// Random pairs for Diversity.
    pub diversity_pairs: usize,
    /// Texts and seeds for MModality.
    pub mm_texts: usize,
    /// Generations per MModality text.
    pub mm_seeds: usize,
    /// Items used per protocol at most (all if larger than the protocol).
    pub max_items: usize,
}

/// The two protocols on `dataset`; `embed` gives sentence embeddings.
pub fn protocols(
    dataset: &Dataset,
    registry: &[Species],
    max_items: usize,
    embed: &mut Embed,
) -> Result<Vec<Protocol>> {
    let skel = &dataset.domains.animal.skeleton.skeleton;
    let test = windows(dataset, DomainKind::Animal, &[Split::Test])?;
    let all = windows(dataset, DomainKind::Animal, &[Split::Train, Split::Test])?;
    let feats = |w: &[(Clip, Vec<String>)]| -> Result<(Vec<_>, Vec<Physical>)> {
        let f = w
            .iter()
            .map(|(c, _)| motion_features(skel, c))
            .collect::<Result<_>>()?;
        Ok((f, w.iter().map(|(c, _)| physical(skel, c)).collect()))
    };
    let mut out = Vec::new();
    let (real, real_physical) = feats(&test)?;
    let mut texts = Vec::new();
    let mut items = Vec::new();
    for (i, (clip, caps)) in test.iter().enumerate() {
        for c in caps {
            texts.push(c.clone());
            items.push((c.clone(), clip.frames(), Some(i)));
        }
    }
    out.push((
        "in-distribution",
        items,
        real,
        real_physical,
        (0..test.len()).collect(),
    ));
    let (real, real_physical) = feats(&all)?;
    let mut items = Vec::new();
    for (clip, caps) in windows(dataset, DomainKind::Human, &[Split::Test])? {
        for c in caps {
            let swapped = prompt::to_animal(&c, "dog", registry);
            texts.push(swapped.clone());
            items.push((swapped, clip.frames(), None));
        }
    }
    out.push((
        "out-of-distribution",
        items,
        real,
        real_physical,
        (0..all.len()).collect(),
    ));
    let dog = crate::species::lookup("dog", registry).map_err(crate::error::Error::Argument)?;
    let human_of = |t: &str| generate::texts(t, &dog, registry).human;
    let humans: Vec<String> = texts.iter().map(|t| human_of(t)).collect();
    texts.extend(humans);
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let vectors = embed(&refs)?;
    let mut lookup: BTreeMap<&str, &Vec<f32>> = BTreeMap::new();
    for (t, v) in refs.iter().zip(&vectors) {
        lookup.insert(t, v);
    }
    Ok(out
        .into_iter()
        .map(|(name, items, real, real_physical, reference)| {
            // An even spread when the protocol has more items than wanted.
            let step = (items.len() as f64 / max_items.max(1) as f64).max(1.0);
            let items: Vec<Item> = (0..items.len().min(max_items))
                .map(|k| &items[(k as f64 * step) as usize])
                .map(|(text, frames, real)| Item {
                    embedding: lookup[text.as_str()].clone(),
                    human_embedding: lookup[human_of(text).as_str()].clone(),
                    text: text.clone(),
                    frames: *frames,
                    real: *real,
                })
                .collect();
            Protocol {
                name: name.into(),
                items,
                real,
                real_physical,
                reference,
            }
        })
        .collect())
}

/// One system's motion for one prompt, as the metrics see it.
struct Sampled {
    /// Evaluator features.
    features: Vec<[f32; super::features::DIM]>,
    /// Physical checks.
    physical: Physical,
    /// The model found no human motion for the prompt and rolled D_t out from the text alone.
    fell_back: bool,
    /// Where a model's motion came from ([`generate::Source::label`]).
    source: Option<String>,
}

/// One system's motion for `item` with `seed`.
fn motion_of(
    system: &System,
    protocol: &Protocol,
    sources: &Sources,
    dog: (&Species, &Skeleton),
    item: &Item,
    seed: u64,
) -> Result<Sampled> {
    let stored = |features: &[[f32; super::features::DIM]], physical: Physical| Sampled {
        features: features.to_vec(),
        physical,
        fell_back: false,
        source: None,
    };
    match system {
        System::Real => {
            let i = item.real.expect("real motion exists for this protocol");
            Ok(stored(&protocol.real[i], protocol.real_physical[i]))
        }
        System::Retrieval => {
            let (f, p) = sources.nearest(&item.embedding);
            Ok(stored(f, p))
        }
        System::HumanSource(ck) => {
            let query = Query::new(&item.human_embedding, &item.text);
            let (features, fell_back) = sources.human_motion(ck, &query, item.frames, seed)?;
            Ok(Sampled {
                features,
                physical: Physical::default(),
                fell_back,
                source: None,
            })
        }
        System::Model {
            checkpoint,
            text_only,
            clean_feet,
            ..
        } => {
            let req = Request {
                prompt: item.text.clone(),
                species: dog.0.clone(),
                seed,
                seconds: item.frames as f64 / canonical::FPS,
                fps: canonical::FPS,
                in_place: false,
                clean_feet: *clean_feet,
                motion: if *text_only {
                    Motion::TextOnly
                } else {
                    Motion::Library
                },
            };
            let g = generate::generate(checkpoint, &req, &item.embedding, &item.human_embedding)?;
            Ok(Sampled {
                features: motion_features(dog.1, &g.clip)?,
                physical: physical(dog.1, &g.clip),
                fell_back: !*text_only && matches!(g.source, generate::Source::TextOnly { .. }),
                source: Some(g.source.label()),
            })
        }
    }
}

/// Every metric of `system` on `protocol` over the repetitions of `settings`.
pub fn evaluate(
    system: &System,
    protocol: &Protocol,
    sources: &Sources,
    evaluator: &Evaluator,
    dog: (&Species, &Skeleton),
    settings: &Settings,
) -> Result<Row> {
    // Human motion is scored against the prompt's human version, and has no animal FID or
    // physical checks on the animal's terms.
    let human = matches!(system, System::HumanSource(_));
    let texts: Vec<&[f32]> = protocol
        .items
        .iter()
        .map(|i| {
            if human {
                i.human_embedding.as_slice()
            } else {
                i.embedding.as_slice()
            }
        })
        .collect();
    let text_emb: Vec<Vec<f32>> = evaluator.embed_texts(&texts)?.to_vec2().map_err(ce)?;
    let reference: Vec<&[[f32; super::features::DIM]]> = protocol
        .reference
        .iter()
        .map(|&i| protocol.real[i].as_slice())
        .collect();
    let reference: Vec<Vec<f32>> = evaluator.embed_motions(&reference)?.to_vec2().map_err(ce)?;
    let seeded = matches!(system, System::Model { .. } | System::HumanSource(_));
    let library = matches!(
        system,
        System::Model {
            text_only: false,
            ..
        } | System::HumanSource(_)
    );
    // Each prompt's motion depends on (prompt, seed) alone, so generating them in parallel and
    // collecting in order gives the same numbers at any thread count.
    let sample = |items: &[&Item], seed: u64| -> Result<Vec<Sampled>> {
        items
            .par_iter()
            .map(|item| motion_of(system, protocol, sources, dog, item, seed))
            .collect()
    };
    let all: Vec<&Item> = protocol.items.iter().collect();
    let mut per: BTreeMap<Metric, Vec<f64>> = BTreeMap::new();
    let mut distances = vec![0.0; all.len()];
    let mut sources = vec![None; all.len()];
    for rep in 0..settings.repetitions {
        let seed = rep as u64;
        let sampled = sample(&all, seed)?;
        let phys: Vec<Physical> = sampled.iter().map(|s| s.physical).collect();
        let refs: Vec<&[[f32; super::features::DIM]]> =
            sampled.iter().map(|s| s.features.as_slice()).collect();
        let emb: Vec<Vec<f32>> = evaluator.embed_motions(&refs)?.to_vec2().map_err(ce)?;
        for (k, d) in distances.iter_mut().enumerate() {
            *d += metrics::distance(&emb[k], &text_emb[k]);
        }
        if rep == 0 {
            sources = sampled.iter().map(|s| s.source.clone()).collect();
        }
        let mut rng = Rng(0x5eed ^ seed);
        let r = metrics::r_precision(&emb, &text_emb, settings.batch, &mut rng);
        let mut put = |k: Metric, v: f64| per.entry(k).or_default().push(v);
        put(Metric::R1, r[0]);
        put(Metric::R2, r[1]);
        put(Metric::R3, r[2]);
        if !human {
            put(Metric::Fid, metrics::fid(&emb, &reference));
        }
        put(Metric::MmDist, metrics::mm_dist(&emb, &text_emb));
        put(
            Metric::Diversity,
            metrics::diversity(&emb, settings.diversity_pairs, &mut rng),
        );
        let n = phys.len().max(1) as f64;
        if !human {
            for (k, v) in physical_means(&phys) {
                put(k, v);
            }
        }
        if library {
            let fell_back = sampled.iter().filter(|s| s.fell_back).count();
            put(Metric::TextOnlyPercent, 100.0 * fell_back as f64 / n);
        }
        if seeded {
            let mm = multimodality(&all, rep, settings, evaluator, &sample)?;
            put(Metric::MModality, mm);
        }
    }
    Ok(Row {
        key: system.key(),
        system: system.name(),
        metrics: per
            .into_iter()
            .map(|(k, v)| {
                let (mean, ci) = metrics::mean_ci(&v);
                (k, Stat { mean, ci })
            })
            .collect(),
        prompts: (protocol.items.iter().zip(distances).zip(sources))
            .map(|((item, d), source)| PromptScore {
                text: item.text.clone(),
                distance: d / settings.repetitions.max(1) as f64,
                source,
            })
            .collect(),
    })
}

/// Skate, penetration and jitter averaged over `phys`, and the largest bone error.
fn physical_means(phys: &[Physical]) -> [(Metric, f64); 4] {
    let n = phys.len().max(1) as f64;
    let mean = |f: fn(&Physical) -> f64| phys.iter().map(f).sum::<f64>() / n;
    [
        (Metric::Skate, mean(|p| p.skate)),
        (Metric::PenetrationCm, mean(|p| p.penetration_cm)),
        (Metric::Jitter, mean(|p| p.jitter)),
        (
            Metric::BoneError,
            phys.iter().map(|p| p.bone_error).fold(0.0, f64::max),
        ),
    ]
}

/// Generates the given prompts with one seed.
type Sampler<'a> = dyn Fn(&[&Item], u64) -> Result<Vec<Sampled>> + 'a;

/// MModality of repetition `rep`: `settings.mm_texts` of the prompts `all`, each generated
/// with `settings.mm_seeds` seeds by `sample`.
fn multimodality(
    all: &[&Item],
    rep: usize,
    settings: &Settings,
    evaluator: &Evaluator,
    sample: &Sampler,
) -> Result<f64> {
    let step = (all.len() / settings.mm_texts.max(1)).max(1);
    let texts: Vec<&Item> = all
        .iter()
        .copied()
        .step_by(step)
        .take(settings.mm_texts)
        .collect();
    // Seed-major, so one parallel pass per seed.
    let mut per_seed = Vec::with_capacity(settings.mm_seeds);
    for s in 0..settings.mm_seeds {
        per_seed.push(sample(&texts, (rep * settings.mm_seeds + s) as u64)?);
    }
    let mut groups = Vec::with_capacity(texts.len());
    for t in 0..texts.len() {
        let refs: Vec<&[[f32; super::features::DIM]]> =
            per_seed.iter().map(|g| g[t].features.as_slice()).collect();
        groups.push(evaluator.embed_motions(&refs)?.to_vec2().map_err(ce)?);
    }
    Ok(metrics::multimodality(&groups))
}
