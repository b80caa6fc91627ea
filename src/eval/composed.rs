//! The composed-prompt protocol: timelines of two out-of-distribution captions
//! (`caption A # seconds; caption B # seconds`, each as long as its human test clip), generated
//! as `omg generate` composes them. Each segment is cut out of the composed clip and scored by
//! the evaluator against its own caption, as a prompt of its own; the same captions generated
//! alone, at the same lengths and seeds, are the baseline. The bar: R@3 of the segments
//! at least [`BAR`] × R@3 alone. The joins between segments get the transition metrics of
//! [`super::joins`], held to the real captures' 95th percentiles at the same frame rate.

use rayon::prelude::*;
use serde::Serialize;

use crate::data::canonical;
use crate::error::{ce, Result};
use crate::generate::checkpoint::Checkpoint;
use crate::generate::{self, Embeddings, Motion, Request, Texts};
use crate::motion::Skeleton;
use crate::rng::Rng;
use crate::species::Species;

use super::evaluator::Evaluator;
use super::features::{motion_features, DIM};
use super::joins::{self, Real, Transition};
use super::metrics;
use super::protocol::{Item, Protocol, Settings, Stat};
use super::Embed;

/// Timelines of the full protocol.
pub const TIMELINES: usize = 48;

/// Timelines of the quick protocol (`omg eval --quick`).
pub const QUICK_TIMELINES: usize = 16;

/// The bar on a segment's R@3 as a share of the same caption's generated alone.
pub const BAR: f64 = 0.9;

/// One timeline: two captions of the protocol, what generation embeds for it and for each
/// caption alone.
pub struct Timeline {
    /// The timeline prompt.
    pub prompt: String,
    /// Indices of its captions in the protocol's items, in order.
    pub items: [usize; 2],
    texts: Texts,
    alone: [Texts; 2],
}

/// The protocol's timelines and the embeddings of every text they generate from.
pub struct Composed {
    /// The timelines.
    pub timelines: Vec<Timeline>,
    embeddings: Embeddings,
}

/// What the protocol measured.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Timelines.
    pub timelines: usize,
    /// R@3 of the segments cut from the composed clips, against their captions.
    pub r3_composed: Stat,
    /// R@3 of the same captions generated alone.
    pub r3_alone: Stat,
    /// `r3_composed ÷ r3_alone`.
    pub ratio: f64,
    /// Joins measured (one per timeline per repetition).
    pub joins: usize,
    /// Joins within the real captures' 95th percentile: (peak jerk, area under jerk, skate).
    pub within: [usize; 3],
    /// Mean of each metric over the joins.
    pub mean: Transition,
    /// The real captures' reference at the protocol's frame rate.
    pub real: Real,
    /// The first timelines' prompts, for the report.
    pub examples: Vec<String>,
}

/// `count` timelines of two different captions of `protocol` (drawn by a fixed shuffle; captions
/// holding a timeline's separators are left out), on `dog`.
pub fn build(
    protocol: &Protocol,
    count: usize,
    dog: &Species,
    registry: &[Species],
    embed: &mut Embed,
) -> Result<Composed> {
    let mut order: Vec<usize> = (0..protocol.items.len())
        .filter(|&i| !protocol.items[i].text.contains(['#', ';']))
        .collect();
    let mut rng = Rng(0xc0_4905ed);
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i + 1));
    }
    let seconds = |i: usize| protocol.items[i].frames as f64 / canonical::FPS;
    let mut timelines = Vec::with_capacity(count);
    for pair in order.chunks_exact(2) {
        let (a, b) = (pair[0], pair[1]);
        if timelines.len() == count {
            break;
        }
        let (ta, tb) = (&protocol.items[a].text, &protocol.items[b].text);
        if ta == tb {
            continue;
        }
        let prompt = format!("{ta} # {:.2}; {tb} # {:.2}", seconds(a), seconds(b));
        let texts = generate::texts(&prompt, dog, registry);
        timelines.push(Timeline {
            prompt,
            items: [a, b],
            texts,
            alone: [ta, tb].map(|t| generate::texts(t, dog, registry)),
        });
    }
    let mut all: Vec<&str> = Vec::new();
    for t in &timelines {
        all.extend(t.texts.all());
        all.extend(t.alone.iter().flat_map(Texts::all));
    }
    all.sort_unstable();
    all.dedup();
    let vectors = embed(&all)?;
    let embeddings = all.iter().map(|t| t.to_string()).zip(vectors).collect();
    Ok(Composed {
        timelines,
        embeddings,
    })
}

/// One timeline with one seed: each segment's features composed and alone, and the join.
struct Sampled {
    composed: [Vec<[f32; DIM]>; 2],
    alone: [Vec<[f32; DIM]>; 2],
    join: Transition,
}

/// The protocol on `ck` over `settings.repetitions` seeds.
pub fn evaluate(
    ck: &Checkpoint,
    composed: &Composed,
    protocol: &Protocol,
    evaluator: &Evaluator,
    dog: (&Species, &Skeleton),
    settings: &Settings,
) -> Result<Summary> {
    let fps = canonical::FPS;
    let real = joins::real(ck, fps)?;
    let request = |prompt: &str, seconds: f64, seed: u64| Request {
        prompt: prompt.to_string(),
        species: dog.0.clone(),
        seed,
        seconds,
        fps,
        in_place: false,
        clean_feet: true,
        motion: Motion::Library,
    };
    let items: Vec<[&Item; 2]> = composed
        .timelines
        .iter()
        .map(|t| t.items.map(|i| &protocol.items[i]))
        .collect();
    let one = |t: &Timeline, pair: &[&Item; 2], seed: u64| -> Result<Sampled> {
        let secs = pair.map(|i| i.frames as f64 / fps);
        let req = request(&t.prompt, secs[0] + secs[1], seed);
        let g = generate::generate_texts(ck, &req, &t.texts, &composed.embeddings)?;
        // Each caption's own time (a caption that is a sequence is read as several segments
        // sharing it): the first caption's frames, then the rest.
        let at = (secs[0] * fps).round() as usize;
        let first = motion_features(dog.1, &g.clip.frames_in(0..at))?;
        let second = motion_features(dog.1, &g.clip.frames_in(at..g.clip.frames()))?;
        let j = joins::jerk(dog.1, &g.clip);
        let join = joins::around(dog.1, &g.clip, &j, at, real.median_jerk)?;
        let [a0, a1] = [0, 1].map(|k| -> Result<Vec<[f32; DIM]>> {
            let req = request(&pair[k].text, secs[k], seed);
            let g = generate::generate_texts(ck, &req, &t.alone[k], &composed.embeddings)?;
            motion_features(dog.1, &g.clip)
        });
        Ok(Sampled {
            composed: [first, second],
            alone: [a0?, a1?],
            join,
        })
    };
    let texts: Vec<&[f32]> = items
        .iter()
        .flat_map(|p| p.iter().map(|i| i.embedding.as_slice()))
        .collect();
    let text_emb: Vec<Vec<f32>> = evaluator.embed_texts(&texts)?.to_vec2().map_err(ce)?;
    let (mut r3c, mut r3a, mut all_joins) = (Vec::new(), Vec::new(), Vec::new());
    for rep in 0..settings.repetitions {
        let seed = rep as u64;
        // Each timeline depends on (prompt, seed) alone: the same numbers at any thread count.
        let sampled: Vec<Sampled> = composed
            .timelines
            .par_iter()
            .zip(&items)
            .map(|(t, pair)| one(t, pair, seed))
            .collect::<Result<_>>()?;
        let score = |which: &dyn Fn(&Sampled) -> &[Vec<[f32; DIM]>; 2]| -> Result<f64> {
            let refs: Vec<&[[f32; DIM]]> = sampled
                .iter()
                .flat_map(|s| which(s).iter().map(Vec::as_slice))
                .collect();
            let emb: Vec<Vec<f32>> = evaluator.embed_motions(&refs)?.to_vec2().map_err(ce)?;
            let mut rng = Rng(0x5eed ^ seed);
            Ok(metrics::r_precision(&emb, &text_emb, settings.batch, &mut rng)[2])
        };
        r3c.push(score(&|s| &s.composed)?);
        r3a.push(score(&|s| &s.alone)?);
        all_joins.extend(sampled.iter().map(|s| s.join));
    }
    let stat = |v: &[f64]| {
        let (mean, ci) = metrics::mean_ci(v);
        Stat { mean, ci }
    };
    let (r3_composed, r3_alone) = (stat(&r3c), stat(&r3a));
    let n = all_joins.len().max(1) as f64;
    let mean = |f: fn(&Transition) -> f64| all_joins.iter().map(f).sum::<f64>() / n;
    let within = [0, 1, 2].map(|k| all_joins.iter().filter(|t| t.within(&real)[k]).count());
    Ok(Summary {
        timelines: composed.timelines.len(),
        ratio: r3_composed.mean / r3_alone.mean.max(1e-9),
        r3_composed,
        r3_alone,
        joins: all_joins.len(),
        within,
        mean: Transition {
            peak_jerk: mean(|t| t.peak_jerk),
            area_under_jerk: mean(|t| t.area_under_jerk),
            skate: mean(|t| t.skate),
        },
        real,
        examples: composed
            .timelines
            .iter()
            .take(3)
            .map(|t| t.prompt.clone())
            .collect(),
    })
}
