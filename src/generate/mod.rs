//! Text → animal motion with a trained checkpoint (paper §3.2, "Inference").
//!
//! A human motion that fits the prompt (retrieved from the checkpoint's library by the prompt's
//! human version, or the user's own) is encoded by E_h, translated by the animal D_t under the
//! animal prompt, and decoded by the animal decoder on the species' bone offsets. Without a
//! fitting human motion the animal D_t rolls out from the text alone. Then post-processing:
//! exact length, feet on the floor, optional in-place root, output frame rate.
//!
//! - [`checkpoint`]: the network, statistics, skeletons and library of a checkpoint.
//! - [`retrieval`]: ranking the human motion library against a prompt.
//! - [`human`]: a user's human motion file onto the checkpoint's human skeleton.
//! - [`post`]: the steps after the network.
//! - [`root`]: the source's heading put on the animal.
//! - [`limbs`]: the source's raised hand or foot put on the matching paw.
//! - [`head`]: the source's bow put on the animal's neck.

pub mod checkpoint;
pub mod head;
pub mod human;
pub mod limbs;
pub mod post;
pub mod retrieval;
pub mod root;

use std::sync::Arc;

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::data::{canonical, tracks};
use crate::error::ce;
use crate::error::{Error, Result};
use crate::model::autoencoder::POOL;
use crate::model::features::unpack;
use crate::model::features::{normalised, offsets_of};
use crate::motion::{mirror, Clip, Skeleton};
use crate::rng::Rng;
use crate::species::{shoulder_height, Species};
use crate::text::prompt;

use crate::motion::skeleton::PRIMAL_SLOTS;
use checkpoint::Checkpoint;
use retrieval::Query;

/// Shortest allowed clip, seconds.
pub const MIN_SECONDS: f64 = 0.1;

/// Longest allowed clip, seconds.
pub const MAX_SECONDS: f64 = 600.0;

/// Lowest allowed frame rate.
pub const MIN_FPS: f64 = 1.0;

/// Highest allowed frame rate.
pub const MAX_FPS: f64 = 240.0;

/// Frames of a clip of `seconds` at `fps`: `round(seconds × fps)`, at least 1.
pub fn frames(seconds: f64, fps: f64) -> usize {
    ((seconds * fps).round() as usize).max(1)
}

/// Where the human motion comes from.
#[derive(Clone, Debug)]
pub enum Motion {
    /// The best matches in the checkpoint's library, one picked among the top
    /// [`retrieval::TOP_K`] with the seed.
    Library,
    /// The animal D_t rolled out from text alone.
    TextOnly,
    /// The user's motion (a canonical 20 fps clip on the checkpoint's human skeleton) and the
    /// path it came from.
    Clip(Arc<Clip>, String),
}

/// One generation.
#[derive(Clone, Debug)]
pub struct Request {
    /// The prompt as given.
    pub prompt: String,
    /// The species to animate.
    pub species: Species,
    /// Seed of the choice among the best matching human motions.
    pub seed: u64,
    /// Duration, seconds; the clip has `round(seconds × fps)` frames.
    pub seconds: f64,
    /// Output frame rate.
    pub fps: f64,
    /// Remove the root's horizontal motion.
    pub in_place: bool,
    /// Foot-skate cleanup ([`post::clean_feet`]).
    pub clean_feet: bool,
    /// The human motion source.
    pub motion: Motion,
}

impl Request {
    /// Frames of the output clip.
    pub fn frames(&self) -> usize {
        frames(self.seconds, self.fps)
    }
}

/// The texts a request embeds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Texts {
    /// The prompt as used for the species (its subject rewritten to the species).
    pub animal: String,
    /// Its human version, to retrieve human motion by.
    pub human: String,
}

/// The prompt for `species` and its human version.
pub fn texts(prompt_text: &str, species: &Species, registry: &[Species]) -> Texts {
    let animal = prompt::for_species(prompt_text, species, registry);
    let human = prompt::to_human(&animal, "person", registry);
    Texts { animal, human }
}

/// The human motion a generation used, as the manifest records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Source {
    /// A human library window, translated by the animal D_t.
    Library {
        /// Its dataset window id.
        id: String,
        /// Its caption that matched best.
        caption: String,
        /// Cosine similarity of that caption to the prompt's human version.
        similarity: f32,
        /// Its place among the matches (0 = best), chosen by the seed.
        rank: usize,
        /// First frame used (20 fps).
        start_frame: usize,
        /// Used mirrored left to right: the window shows the other side than the prompt names.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        mirrored: bool,
    },
    /// An animal training window (real animal motion, decoded on the species).
    AnimalLibrary {
        /// Its dataset window id.
        id: String,
        /// Its caption that matched best.
        caption: String,
        /// Cosine similarity of that caption's human version to the prompt's human version.
        similarity: f32,
        /// Its place among the matches (0 = best), chosen by the seed.
        rank: usize,
        /// First frame used (20 fps).
        start_frame: usize,
        /// Used mirrored left to right: the window shows the other side than the prompt names.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        mirrored: bool,
    },
    /// The user's file.
    File {
        /// Its path as given.
        path: String,
    },
    /// No human motion: D_t rolled out from the text.
    TextOnly {
        /// Why.
        reason: String,
    },
}

impl Source {
    /// Whether the source motion was used mirrored left to right.
    pub fn mirrored(&self) -> bool {
        match self {
            Source::Library { mirrored, .. } | Source::AnimalLibrary { mirrored, .. } => *mirrored,
            Source::File { .. } | Source::TextOnly { .. } => false,
        }
    }
}

/// A generated clip on a species' skeleton.
pub struct Generated {
    /// The species' skeleton.
    pub skeleton: Skeleton,
    /// The clip, at the requested fps and length.
    pub clip: Clip,
    /// The human motion used.
    pub source: Source,
    /// Times the model's motion was repeated to reach the duration.
    pub repeats: usize,
}

/// Checks a request's numbers.
pub fn check(seconds: f64, fps: f64) -> Result<()> {
    if !(seconds.is_finite() && (MIN_SECONDS..=MAX_SECONDS).contains(&seconds)) {
        return Err(Error::Argument(format!(
            "seconds {seconds} is out of range (expected {MIN_SECONDS} to {MAX_SECONDS})"
        )));
    }
    if !(fps.is_finite() && (MIN_FPS..=MAX_FPS).contains(&fps)) {
        return Err(Error::Argument(format!(
            "fps {fps} is out of range (expected {MIN_FPS} to {MAX_FPS})"
        )));
    }
    Ok(())
}

/// Generates `req` with `ck`; `animal_text` and `human_text` are the embeddings of
/// [`texts`]' two strings.
pub fn generate(
    ck: &Checkpoint,
    req: &Request,
    animal_text: &[f32],
    human_text: &[f32],
) -> Result<Generated> {
    check(req.seconds, req.fps)?;
    let skeleton = req.species.skeleton()?;
    if skeleton.len() != ck.animal.skeleton.len() {
        return Err(Error::Argument(format!(
            "species '{}' has {} joints but the checkpoint's animal skeleton has {}",
            req.species.name,
            skeleton.len(),
            ck.animal.skeleton.len()
        )));
    }
    let out_frames = req.frames();
    let need = post::frames_needed(out_frames, req.fps, canonical::FPS);
    let max = ck.config.model.max_frames / POOL * POOL;
    let want = need.min(max);
    let dev = Device::Cpu;
    let text = Tensor::from_vec(animal_text.to_vec(), (1, animal_text.len()), &dev).map_err(ce)?;
    let text_only = |reason: String| -> Result<Sourced> {
        let z = rollout(ck, &text, want.div_ceil(POOL), req.seed)?;
        Ok(Sourced {
            body: Body::Latent(z),
            frames: want,
            source: Source::TextOnly { reason },
            transfer: Transfer::None,
        })
    };
    let sourced = match &req.motion {
        Motion::TextOnly => text_only("text-only requested".into())?,
        Motion::Library => {
            let query = Query::new(human_text, &req.prompt);
            match libraries(ck, &query, want, req.seed) {
                Ok((which, c)) => from_library(ck, &text, which, c, want)?,
                Err(best) => text_only(match best {
                    Some(b) => format!(
                        "no library motion fits (best fit {b:.3} < {})",
                        retrieval::MIN_SIMILARITY
                    ),
                    None => "the library is empty".into(),
                })?,
            }
        }
        Motion::Clip(clip, path) => from_file(ck, &text, clip, path, want)?,
    };
    let Sourced {
        body,
        frames,
        source,
        transfer,
    } = sourced;
    let mut clip = match body {
        Body::Latent(z) => post::smooth_rotations(&decode(ck, &skeleton, &z, frames)?)?,
        // Captured on the dataset's animal: the species' own bone lengths, its path scaled by
        // the two standing heights.
        Body::Captured(c) => c.scaled(
            canonical::standing_height(&skeleton) / canonical::standing_height(&ck.animal.skeleton),
        ),
    };
    if source.mirrored() {
        clip = mirror::mirror(&skeleton, &clip)?;
    }
    let clip = transfer.apply(ck, &skeleton, &clip, frames)?;
    let (clip, repeats) = post::fit_length(&skeleton, &clip, need)?;
    let clip = post::resample_exact(&clip, req.fps, out_frames)?;
    let mut clip = post::ground(&skeleton, &clip);
    if req.clean_feet {
        clip = post::clean_feet(&skeleton, &clip);
    }
    if req.in_place {
        clip = post::in_place(&clip);
    }
    Ok(Generated {
        skeleton,
        clip,
        source,
        repeats,
    })
}

/// The motion a generation starts from, before post-processing.
enum Body {
    /// An animal latent `(1, L, 7, f_z)`, decoded on the species.
    Latent(Tensor),
    /// Captured animal motion (20 fps, on the checkpoint's animal skeleton's joints).
    Captured(Clip),
}

/// What a source gives generation: the motion, its valid frames (20 fps), what the manifest
/// records, and what goes back onto the decoded clip.
struct Sourced {
    body: Body,
    frames: usize,
    source: Source,
    transfer: Transfer,
}

/// The library window `c` picked from library `which`, wanting `want` frames (20 fps): an animal
/// window's captured motion (its E_a latent decoded where the library keeps none), or a human
/// window's E_h latent translated under `text`, with its tracks (mirrored when the pick is).
fn from_library(
    ck: &Checkpoint,
    text: &Tensor,
    which: Which,
    c: retrieval::Choice,
    want: usize,
) -> Result<Sourced> {
    let from_animal = which == Which::Animal;
    let lib = if from_animal {
        &ck.animal_library
    } else {
        &ck.library
    };
    let fz = ck.config.model.latent_dim;
    let (start, l) = (c.start, c.latent_frames);
    let entry = &lib.entries[c.pick.entry];
    let valid = entry
        .frames
        .saturating_sub(start * POOL)
        .min(l * POOL)
        .min(want)
        .max(1);
    // A window on the other side than the prompt asks is used mirrored: its tracks here, the
    // clip once decoded.
    let mirrored = c.pick.mirrored;
    let side = |t: Option<Vec<[f32; 4]>>, f: fn([f32; 4]) -> [f32; 4]| match mirrored {
        true => t.map(|t| t.into_iter().map(f).collect()),
        false => t,
    };
    let track = side(lib.track(c.pick.entry, start * POOL), mirror::mirror_track);
    let latent = || {
        let z = lib.latent(c.pick.entry)
            [start * PRIMAL_SLOTS * fz..(start + l) * PRIMAL_SLOTS * fz]
            .to_vec();
        Tensor::from_vec(z, (1, l, PRIMAL_SLOTS, fz), &Device::Cpu).map_err(ce)
    };
    let captured = from_animal
        .then(|| lib.captured(c.pick.entry, start * POOL, valid, &ck.animal.skeleton))
        .flatten()
        .transpose()?;
    let (body, transfer) = match captured {
        Some(clip) => (Body::Captured(clip), Transfer::None),
        None if from_animal => (Body::Latent(latent()?), Transfer::Animal { track }),
        None => {
            let limbs = side(lib.limbs(c.pick.entry, start * POOL), mirror::mirror_limbs);
            let heads = lib.heads(c.pick.entry, start * POOL);
            let z = translate(ck, text, &latent()?)?;
            (
                Body::Latent(z),
                Transfer::Human {
                    track,
                    limbs,
                    heads,
                },
            )
        }
    };
    let (id, caption, similarity, rank) =
        (entry.id.clone(), c.pick.caption, c.pick.similarity, c.rank);
    let start_frame = start * POOL;
    let source = if from_animal {
        Source::AnimalLibrary {
            id,
            caption,
            similarity,
            rank,
            start_frame,
            mirrored,
        }
    } else {
        Source::Library {
            id,
            caption,
            similarity,
            rank,
            start_frame,
            mirrored,
        }
    };
    Ok(Sourced {
        body,
        frames: valid,
        source,
        transfer,
    })
}

/// The user's human motion `clip` (from `path`), at most `want` frames, translated under `text`.
fn from_file(
    ck: &Checkpoint,
    text: &Tensor,
    clip: &Clip,
    path: &str,
    want: usize,
) -> Result<Sourced> {
    let dev = Device::Cpu;
    let frames = clip.frames().min(want);
    let t = frames.div_ceil(POOL) * POOL;
    let slots = ck.human.skeleton.len() + 1;
    let mut x = normalised(clip, &ck.human_stats.mean, &ck.human_stats.std);
    x.truncate(frames * slots * 6);
    x.resize(t * slots * 6, 0.0);
    let mut mask = vec![0f32; t];
    mask[..frames].iter_mut().for_each(|m| *m = 1.0);
    let xt = Tensor::from_vec(x, (1, t, slots, 6), &dev).map_err(ce)?;
    let mt = Tensor::from_vec(mask, (1, t), &dev).map_err(ce)?;
    let offsets =
        Tensor::from_vec(offsets_of(&ck.human.skeleton), (1, slots, 3), &dev).map_err(ce)?;
    let c = ck.net.human.ae.encode_offsets(&offsets).map_err(ce)?;
    let (z_h, _) = ck.net.human.ae.encode(&xt, &c, &mt).map_err(ce)?;
    let z = translate(ck, text, &z_h)?;
    let h = canonical::standing_height(&ck.human.skeleton);
    let transfer = Transfer::Human {
        track: tracks::track(&ck.human.skeleton, clip),
        limbs: Some(tracks::limb_heights(&ck.human.skeleton, clip, h)),
        heads: Some(tracks::head_heights(&ck.human.skeleton, clip, h)),
    };
    Ok(Sourced {
        body: Body::Latent(z),
        frames,
        source: Source::File { path: path.into() },
        transfer,
    })
}

/// What generation puts back on the decoded clip from its source (tracks at 20 fps, see
/// [`tracks`]).
enum Transfer {
    /// Nothing: the text-only rollout.
    None,
    /// Human motion: its heading, the lift of one raised hand or foot, and a bow.
    Human {
        /// Its root track.
        track: Option<Vec<[f32; 4]>>,
        /// Its limb-end heights.
        limbs: Option<Vec<[f32; 4]>>,
        /// Its head heights.
        heads: Option<Vec<f32>>,
    },
    /// The animal window the clip was decoded from: its real path, height and heading.
    Animal {
        /// Its root track.
        track: Option<Vec<[f32; 4]>>,
    },
}

impl Transfer {
    /// `clip` (the first `frames` decoded frames on `skeleton`) with the transfer applied.
    fn apply(
        self,
        ck: &Checkpoint,
        skeleton: &Skeleton,
        clip: &Clip,
        frames: usize,
    ) -> Result<Clip> {
        let nonempty = |t: Option<Vec<[f32; 4]>>| t.filter(|t| !t.is_empty());
        match self {
            Transfer::None => Ok(clip.clone()),
            Transfer::Human {
                track,
                limbs,
                heads,
            } => {
                let mut clip = clip.clone();
                if let Some(source) = nonempty(limbs) {
                    let n = source.len().min(frames);
                    let legs = [
                        canonical::standing_height(skeleton),
                        shoulder_height(skeleton),
                    ];
                    clip = limbs::raise(skeleton, &clip, &limbs::lifts(&source[..n], legs))?;
                }
                if let Some(source) = heads.filter(|h| !h.is_empty()) {
                    let n = source.len().min(frames);
                    let drops = head::drops(&source[..n], head::rest_height(skeleton));
                    clip = head::lower(skeleton, &clip, &drops)?;
                }
                match nonempty(track) {
                    Some(track) => root::follow_heading(skeleton, &clip, &track),
                    None => Ok(clip),
                }
            }
            Transfer::Animal { track } => match nonempty(track) {
                Some(track) => {
                    // The window's path, scaled from the captured animal's size to the species'.
                    let scale = canonical::standing_height(skeleton)
                        / canonical::standing_height(&ck.animal.skeleton);
                    root::follow_track(skeleton, clip, &track, scale)
                }
                None => Ok(clip.clone()),
            },
        }
    }
}

/// Which library a generation draws on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    /// The human library: its E_h latent is translated by the animal D_t.
    Human,
    /// The animal library: its E_a latent is real animal motion, decoded on the species.
    Animal,
}

/// The library motion for `query`: the animal library's choice when its best caption scores at
/// least as well as the human library's (real animal motion beats translated human motion for
/// what the animal data shows), else the human one. `Err` carries the best fit of either when
/// neither fits ([`retrieval::MIN_SIMILARITY`]).
pub fn libraries(
    ck: &Checkpoint,
    query: &Query,
    frames: usize,
    seed: u64,
) -> std::result::Result<(Which, retrieval::Choice), Option<f32>> {
    let human = ck.library.choose(query, frames, seed);
    let animal = ck.animal_library.choose(query, frames, seed);
    match (human, animal) {
        (Ok(h), Ok(a)) if a.best >= h.best => Ok((Which::Animal, a)),
        (Ok(h), _) => Ok((Which::Human, h)),
        (Err(_), Ok(a)) => Ok((Which::Animal, a)),
        (Err(h), Err(a)) => Err(match (h, a) {
            (Some(h), Some(a)) => Some(h.max(a)),
            (h, a) => h.or(a),
        }),
    }
}

/// Relative size of the seeded noise in a text-only rollout (seed 0 adds none).
pub const ROLLOUT_NOISE: f64 = 0.1;

/// The text-only rollout of `l` latent frames; seeds other than 0 add Gaussian noise of
/// [`ROLLOUT_NOISE`] × each frame's own RMS to the frame before it is fed back. (The frame's
/// scale, not the human library's: a model trained on animal data alone has an untrained human
/// encoder, so its library says nothing about the animal latent's scale.)
fn rollout(ck: &Checkpoint, text: &Tensor, l: usize, seed: u64) -> Result<Tensor> {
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
        Tensor::from_vec(values, (1, 1, width), &Device::Cpu).map(Some)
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
fn translate(ck: &Checkpoint, text: &Tensor, z_h: &Tensor) -> Result<Tensor> {
    let l = z_h.dim(1).map_err(ce)?;
    let mask = Tensor::ones((1, l), candle_core::DType::F32, &Device::Cpu).map_err(ce)?;
    ck.net.animal.text.forward(text, z_h, &mask).map_err(ce)
}

/// The first `frames` frames of animal latent `z` decoded on `skeleton`'s offsets, at 20 fps.
fn decode(ck: &Checkpoint, skeleton: &Skeleton, z: &Tensor, frames: usize) -> Result<Clip> {
    let dev = Device::Cpu;
    let l = z.dim(1).map_err(ce)?;
    let t = l * POOL;
    let slots = skeleton.len() + 1;
    let offsets = Tensor::from_vec(offsets_of(skeleton), (1, slots, 3), &dev).map_err(ce)?;
    let ae = &ck.net.animal.ae;
    let c = ae.encode_offsets(&offsets).map_err(ce)?;
    let mut mask = vec![0f32; t];
    mask[..frames.min(t)].iter_mut().for_each(|m| *m = 1.0);
    let mt = Tensor::from_vec(mask, (1, t), &dev).map_err(ce)?;
    let y = ae.decode(z, &c, &mt).map_err(ce)?.squeeze(0).map_err(ce)?;
    let y: Vec<Vec<Vec<f32>>> = y.to_vec3().map_err(ce)?;
    let s = &ck.animal_stats;
    unpack(&y[..frames.min(t)], &s.mean, &s.std)
}
