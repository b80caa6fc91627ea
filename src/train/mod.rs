//! `omg train`: a plain training loop with explicit seeds (no trainer framework).
//!
//! Seeded initialisation (candle's CPU generator cannot be seeded), seeded batch sampling, Adam with
//! saved moments, an EMA of the weights (the exported checkpoint), a JSONL log, an SVG loss plot,
//! checkpoints every N steps and on Ctrl-C, and `--resume` that continues bit for bit.

pub mod adam;
pub mod batch;
pub mod checkpoint;
pub mod config;
pub mod evaluate;

use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use candle_core::Tensor;

use crate::data::split::Split;
use crate::data::store::{self, Dataset, DomainKind};
use crate::error::{ce, Error, Result};
use crate::model::features::offsets_of;
use crate::model::network::{Batch, PostureTarget, Terms};
use crate::model::weights::{build_network, sorted_vars};
use crate::rng::Rng;
use crate::species;
use crate::text::cache::{self as text_cache, CachedEncoder};
use crate::text::encoder::{self, TextEncoder};
use crate::text::prompt;

use adam::{Adam, AdamConfig};
use batch::{kinematic, sample, windows, Windows};
use config::TrainConfig;

/// Everything a run holds in memory besides the weights.
pub struct Prepared {
    /// The dataset.
    pub dataset: Dataset,
    /// Human training windows.
    pub human: Windows,
    /// Animal training windows.
    pub animal: Windows,
    /// Embeddings of every text `(texts, 384)`.
    pub embeddings: Tensor,
    /// Row of the swapped version of each human caption row, per species.
    pub swapped: HashMap<usize, Vec<usize>>,
    /// Species skeletons with their FK descriptions and offsets.
    pub species: Vec<(String, crate::model::network::Kinematic, Vec<f32>)>,
    /// FK description of the human skeleton.
    pub human_fk: crate::model::network::Kinematic,
    /// Each domain's (human, animal) actions with the windows that name them, most frequent
    /// first ([`Windows::balance`]).
    pub action_counts: [Vec<(String, usize)>; 2],
    /// Which human windows walk ([`Windows::walking`]).
    pub human_walking: Vec<bool>,
    /// The animal windows' mean walking pose, normalised features `(slots, 6)`
    /// ([`Windows::mean_pose`]).
    pub walk_pose: Tensor,
}

/// Loads the dataset and embeds every caption and subject-swapped caption (through the cache).
pub fn prepare(cfg: &TrainConfig, text_model: Option<&Path>) -> Result<Prepared> {
    if !cfg.dataset.join("index.json").is_file() {
        return Err(Error::invalid(
            &cfg.dataset,
            "no dataset here (build one with `omg data build --animal DIR --human DIR --out DIR`)",
        ));
    }
    let dataset = store::read(&cfg.dataset)?;
    let animal_skel = dataset.domains.animal.skeleton.skeleton.name().to_string();
    let registry = species::builtin()?;
    let mut species_kin = Vec::new();
    let dev = crate::model::device();
    for s in &registry {
        if s.skeleton != animal_skel {
            return Err(Error::invalid(
                &cfg.dataset,
                format!(
                    "the dataset's animal skeleton is '{}' but species '{}' uses '{}'; build the dataset on '{}'",
                    animal_skel, s.name, s.skeleton, s.skeleton
                ),
            ));
        }
        let skel = s.skeleton()?;
        let d = &dataset.domains.animal;
        species_kin.push((
            s.name.clone(),
            kinematic(&skel, &d.mean, &d.std, &dev)?,
            offsets_of(&skel),
        ));
    }
    let mut texts = Vec::new();
    let mut human = windows(
        &dataset,
        DomainKind::Human,
        Split::Train,
        cfg.mirror,
        &mut texts,
    )?;
    let mut animal = windows(
        &dataset,
        DomainKind::Animal,
        Split::Train,
        cfg.mirror,
        &mut texts,
    )?;
    let action_counts = [
        human.balance(&texts, cfg.balance),
        animal.balance(&texts, cfg.balance),
    ];
    let human_walking = human.walking(&texts);
    let walk_pose = Tensor::from_vec(
        animal.mean_pose(&animal.walking(&texts)),
        (animal.slots, 6),
        &dev,
    )
    .map_err(ce)?;
    let mut swapped = HashMap::new();
    for caps in &human.captions {
        for &row in caps {
            let original = texts[row].clone();
            let rows = registry
                .iter()
                .map(|s| {
                    texts.push(prompt::to_animal(&original, &s.name, &registry));
                    texts.len() - 1
                })
                .collect();
            swapped.insert(row, rows);
        }
    }
    let model = TextEncoder::load(&encoder::locate(text_model)?)?;
    let mut cached = CachedEncoder::new(&model, text_cache::default_dir());
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let vectors = cached.embed(&refs)?;
    let flat: Vec<f32> = vectors.into_iter().flatten().collect();
    let embeddings = Tensor::from_vec(flat, (texts.len(), encoder::DIM), &dev).map_err(ce)?;
    let hd = &dataset.domains.human;
    let human_fk = kinematic(&hd.skeleton.skeleton, &hd.mean, &hd.std, &dev)?;
    Ok(Prepared {
        dataset,
        human,
        animal,
        embeddings,
        swapped,
        species: species_kin,
        human_fk,
        action_counts,
        human_walking,
        walk_pose,
    })
}

/// One logged step.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct LogLine {
    /// Step number (1-based).
    pub step: usize,
    /// Steps per second over the last interval.
    pub steps_per_s: f64,
    /// Loss terms.
    pub terms: Terms,
}

/// Builds one batch: human and animal windows, a random species for the cross terms.
fn next_batch(p: &Prepared, cfg: &TrainConfig, rng: &mut Rng) -> Result<Batch> {
    let dev = p.embeddings.device().clone();
    let (human, caps) = sample(
        &p.human,
        cfg.batch,
        cfg.crop_frames,
        rng,
        &p.embeddings,
        &dev,
    )
    .map_err(ce)?;
    let (animal, _) = sample(
        &p.animal,
        cfg.batch,
        cfg.crop_frames,
        rng,
        &p.embeddings,
        &dev,
    )
    .map_err(ce)?;
    let s = rng.below(p.species.len());
    let rows: Vec<u32> = caps
        .iter()
        .map(|&(w, c)| p.swapped[&p.human.captions[w][c]][s] as u32)
        .collect();
    let idx = Tensor::from_vec(rows, cfg.batch, &dev).map_err(ce)?;
    let swapped_text = p.embeddings.index_select(&idx, 0).map_err(ce)?;
    let (_, kin, offsets) = &p.species[s];
    let slots = p.animal.slots;
    let species_offsets = Tensor::from_vec(offsets.clone(), (1, slots, 3), &dev)
        .and_then(|t| t.repeat((cfg.batch, 1, 1)))
        .map_err(ce)?;
    let posture = if cfg.model.lambda_posture > 0.0 {
        let walking: Vec<f32> = caps
            .iter()
            .map(|&(w, _)| f32::from(u8::from(p.human_walking[w])))
            .collect();
        Some(PostureTarget {
            walking: Tensor::from_vec(walking, cfg.batch, &dev).map_err(ce)?,
            pose: p.walk_pose.clone(),
        })
    } else {
        None
    };
    Ok(Batch {
        human,
        animal,
        swapped_text,
        species_offsets,
        human_fk: p.human_fk.clone(),
        species_fk: kin.clone(),
        posture,
    })
}

/// What a finished (or interrupted) run reports.
pub struct Summary {
    /// Steps done.
    pub steps: usize,
    /// The last logged terms.
    pub last: Option<Terms>,
    /// Whether Ctrl-C stopped it.
    pub interrupted: bool,
    /// Training windows sampled from (human, animal), mirror images included.
    pub windows: [usize; 2],
    /// The (human, animal) actions with their window counts ([`Prepared::action_counts`]).
    pub action_counts: [Vec<(String, usize)>; 2],
}

/// Where a training run starts.
#[derive(Clone, Copy, Debug)]
pub enum Start<'a> {
    /// From the config's seeded initialisation.
    Fresh,
    /// Continuing the run whose checkpoint is in this folder, bit for bit (its config, but for
    /// the steps, must be this one).
    Resume(&'a Path),
    /// A fine-tune: the weights of the checkpoint in this folder (its `model.safetensors`, what
    /// generation loads; a shipped checkpoint keeps only those), a fresh optimizer and sampler,
    /// and this config, which may differ from the one it was trained with as long as the
    /// network's shapes agree.
    Init(&'a Path),
}

/// Trains `cfg` into `out` from `start`. `report` is called with each log line.
pub fn run(
    cfg: &TrainConfig,
    out: &Path,
    start: Start,
    text_model: Option<&Path>,
    report: &mut dyn FnMut(&LogLine, usize),
) -> Result<Summary> {
    let prepared = prepare(cfg, text_model)?;
    let (varmap, net) = build_network(
        &cfg.model,
        cfg.seed,
        &prepared.dataset.domains.human.skeleton.skeleton,
        &prepared.dataset.domains.animal.skeleton.skeleton,
    )?;
    let adam_cfg = AdamConfig {
        lr: cfg.lr,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
        weight_decay: cfg.weight_decay,
    };
    let mut adam = Adam::new(sorted_vars(&varmap), adam_cfg).map_err(ce)?;
    if let Start::Init(dir) = start {
        checkpoint::init(dir, &adam)?;
    }
    let mut ema: HashMap<String, Tensor> = HashMap::new();
    for (name, var) in adam.vars() {
        ema.insert(name.clone(), var.as_tensor().copy().map_err(ce)?);
    }
    let mut rng = Rng(cfg.seed ^ 0x5eed);
    let mut log: Vec<LogLine> = Vec::new();
    if let Start::Resume(dir) = start {
        let state = checkpoint::load(dir, cfg, &mut adam, &mut ema)?;
        rng = state.rng;
        log = state.log;
    }
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let mut last = None;
    let mut tick = Instant::now();
    let mut since = 0usize;
    let mut interrupted = false;
    while adam.step < cfg.steps {
        let terms = crate::model::on_pool(|| -> Result<Terms> {
            let batch = next_batch(&prepared, cfg, &mut rng)?;
            let (total, terms) = net.losses(&batch).map_err(ce)?;
            let grads = total.backward().map_err(ce)?;
            adam.step(&grads).map_err(ce)?;
            for (name, var) in adam.vars() {
                let e = &ema[name];
                // Detached, so the EMA does not keep every previous step's graph alive.
                let w = var.as_tensor().detach();
                let decayed = (e * cfg.ema_decay).and_then(|a| a + (w * (1.0 - cfg.ema_decay))?);
                ema.insert(name.clone(), decayed.map_err(ce)?.detach());
            }
            Ok(terms)
        })?;
        since += 1;
        let step = adam.step;
        if step % cfg.log_every == 0 || step == cfg.steps {
            let line = LogLine {
                step,
                steps_per_s: since as f64 / tick.elapsed().as_secs_f64().max(1e-9),
                terms: terms.clone(),
            };
            report(&line, cfg.steps);
            log.push(line);
            tick = Instant::now();
            since = 0;
        }
        last = Some(terms);
        let stopping = stop.load(Ordering::SeqCst);
        if step % cfg.checkpoint_every == 0 || step == cfg.steps || stopping {
            checkpoint::save(out, cfg, &prepared.dataset, &adam, &ema, &rng, &log)?;
        }
        if stopping {
            interrupted = true;
            break;
        }
    }
    Ok(Summary {
        steps: adam.step,
        last,
        interrupted,
        windows: [
            prepared.human.features.len(),
            prepared.animal.features.len(),
        ],
        action_counts: prepared.action_counts.clone(),
    })
}
