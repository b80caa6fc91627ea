//! `omg eval`: an independent evaluator, the paper's metrics, baselines and ablations.
//!
//! - [`features`]: skeleton-agnostic motion features and physical checks.
//! - [`evaluator`]: the contrastive text–motion evaluator (never shares weights with the model).
//! - [`metrics`]: R-precision, FID, MM-Dist, Diversity, MModality, confidence intervals.
//! - [`protocol`]: in- and out-of-distribution protocols and the systems compared.
//! - [`composed`]: timelines of two captions, each segment scored as a prompt of its own.
//! - [`sources`]: the motion the baselines and the human-source diagnostic draw on.
//! - [`report`]: the Markdown and JSON reports.
//! - [`prompts`]: the full model against retrieval prompt by prompt (`eval-prompts.md`).
//! - [`run`]: whole evaluations and the semantic suite, start to end, as `omg eval` runs them.
//! - [`semantics`]: the semantic suite, kinematic checks that the motion does what the prompt says.

pub mod composed;
pub mod evaluator;
pub mod features;
pub mod joins;
pub mod metrics;
pub mod prompts;
pub mod protocol;
pub mod report;
pub mod run;
pub mod semantics;
pub mod sources;

use crate::data::split::Split;
use crate::data::store::{Dataset, DomainKind};
use crate::error::ce;
use crate::error::Result;

use evaluator::{Evaluator, EvaluatorConfig, Sample};

/// A sentence embedder: texts → one 384-d unit vector each.
pub type Embed<'a> = dyn FnMut(&[&str]) -> Result<Vec<Vec<f32>>> + 'a;
use features::motion_features;

/// The samples of `split` (both domains): features and caption embeddings.
pub fn samples(
    dataset: &Dataset,
    split: Split,
    embed: &mut Embed,
) -> Result<Vec<(DomainKind, Sample)>> {
    let mut out = Vec::new();
    for domain in DomainKind::ALL {
        let skel = &dataset.domains[domain].skeleton.skeleton;
        let windows = sources::windows(dataset, domain, &[split])?;
        let mut texts = Vec::new();
        let mut motions = Vec::new();
        for (clip, captions) in &windows {
            motions.push((motion_features(skel, clip)?, captions.len()));
            texts.extend(captions.iter().map(String::as_str));
        }
        let vectors = embed(&texts)?;
        let mut at = 0;
        for (motion, n) in motions {
            out.push((
                domain,
                Sample {
                    motion,
                    texts: vectors[at..at + n].to_vec(),
                },
            ));
            at += n;
        }
    }
    Ok(out)
}

/// Text → motion retrieval top-1 and top-3 (fractions) of `evaluator` within each domain's
/// `samples`: each sample's first caption ranks all motions of its domain.
pub fn retrieval_quality(
    evaluator: &Evaluator,
    samples: &[(DomainKind, Sample)],
) -> Result<serde_json::Value> {
    let mut out = serde_json::Map::new();
    let domains: std::collections::BTreeSet<DomainKind> = samples.iter().map(|s| s.0).collect();
    for domain in domains {
        let mine: Vec<&Sample> = samples
            .iter()
            .filter(|s| s.0 == domain)
            .map(|s| &s.1)
            .collect();
        let motions: Vec<&[[f32; features::DIM]]> =
            mine.iter().map(|s| s.motion.as_slice()).collect();
        let texts: Vec<&[f32]> = mine.iter().map(|s| s.texts[0].as_slice()).collect();
        let m: Vec<Vec<f32>> = evaluator.embed_motions(&motions)?.to_vec2().map_err(ce)?;
        let t: Vec<Vec<f32>> = evaluator.embed_texts(&texts)?.to_vec2().map_err(ce)?;
        let (mut top1, mut top3) = (0, 0);
        for (i, ti) in t.iter().enumerate() {
            let own = metrics::distance(ti, &m[i]);
            let better = m
                .iter()
                .filter(|mj| metrics::distance(ti, mj) < own)
                .count();
            top1 += usize::from(better < 1);
            top3 += usize::from(better < 3);
        }
        let n = mine.len().max(1) as f64;
        out.insert(
            domain.name().to_string(),
            serde_json::json!({
                "motions": mine.len(),
                "top1": top1 as f64 / n,
                "top3": top3 as f64 / n,
                "chance_top1": 1.0 / n,
            }),
        );
    }
    Ok(serde_json::Value::Object(out))
}

/// Trains an evaluator on the training split of `dataset` and measures it on the test split.
pub fn train_evaluator(
    dataset: &Dataset,
    cfg: EvaluatorConfig,
    embed: &mut Embed,
    report: impl FnMut(usize, f32),
) -> Result<Evaluator> {
    let train = samples(dataset, Split::Train, embed)?;
    let test = samples(dataset, Split::Test, embed)?;
    let mut e = Evaluator::new(cfg)?;
    let plain: Vec<Sample> = train.into_iter().map(|s| s.1).collect();
    e.train(&plain, report)?;
    e.cfg.quality = retrieval_quality(&e, &test)?;
    Ok(e)
}
