//! Text → animal motion with a trained checkpoint (paper §3.2, "Inference").
//!
//! A human motion that fits the prompt (retrieved from the checkpoint's library by the prompt's
//! human version, or the user's own) is encoded by E_h, translated by the animal D_t under the
//! animal prompt, and decoded by the animal decoder on the species' bone offsets. Without a
//! fitting human motion the animal D_t rolls out from the text alone. Then post-processing:
//! exact length, feet on the floor, optional in-place root, output frame rate.
//!
//! - [`checkpoint`]: the network, statistics, skeletons and library of a checkpoint.
//! - [`library`]: the motion libraries as stored.
//! - [`retrieval`]: ranking them against a prompt.
//! - [`latent`]: the network's steps (encode, translate, roll out, decode).
//! - [`human`]: a user's human motion file onto the checkpoint's human skeleton.
//! - [`post`]: the steps after the network.
//! - [`root`]: the source's heading put on the animal.
//! - [`limbs`]: the source's raised hand or foot put on the matching paw.
//! - [`head`]: the source's bow put on the animal's neck.
//! - [`floor`]: tails and heads kept above the floor.
//! - [`shape`]: a path bent to the shape the prompt names ("in a circle").
//! - [`compose`]: prompts of several segments (sequences, timelines, changes of posture), each
//!   segment generated on its own and joined ([`join`]); changes of posture played from the
//!   captures that make them ([`postures`]).

pub mod checkpoint;
pub mod compose;
pub mod floor;
pub mod head;
pub mod human;
pub mod join;
pub mod latent;
pub mod library;
pub mod limbs;
pub mod post;
pub mod postures;
pub mod retrieval;
pub mod root;
pub mod shape;
mod source;
pub mod steps;

pub use source::{Pick, Source};

use std::sync::Arc;

use candle_core::Tensor;

use crate::data::{canonical, tracks};
use crate::error::ce;
use crate::error::{Error, Result};
use crate::model::autoencoder::POOL;
use crate::model::fused;
use crate::motion::{mirror, Clip, Skeleton};
use crate::species::{shoulder_height, Species};
use crate::text::cues::{cues, Action};
use crate::text::prompt;
use crate::text::shape as text_shape;

use crate::motion::skeleton::PRIMAL_SLOTS;
use checkpoint::Checkpoint;
use retrieval::Query;

/// Revision of what generation does, part of every batch task's resume key: raise it with any
/// change that alters generated motion, so that `omg batch` regenerates what it wrote before
/// instead of keeping it (the crate version stays 0.1.0 across such changes).
pub const REVISION: u32 = 5;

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
    /// Foot-skate cleanup: planted paws and steps ([`steps::plant`]).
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
    /// Each segment's texts when the prompt is composed ([`compose::composed`]): a sequence,
    /// a timeline or a change of posture; empty for a single action.
    pub segments: Vec<Texts>,
}

impl Texts {
    /// Every text to embed: the prompt's two, then each segment's.
    pub fn all(&self) -> Vec<&str> {
        let mut out = vec![self.animal.as_str(), self.human.as_str()];
        for s in &self.segments {
            out.extend(s.all());
        }
        out
    }
}

/// The prompt for `species` and its human version, with its segments' when it is composed.
pub fn texts(prompt_text: &str, species: &Species, registry: &[Species]) -> Texts {
    let single = |text: &str| {
        let animal = prompt::for_species(text, species, registry);
        let human = prompt::to_human(&animal, "person", registry);
        Texts {
            animal,
            human,
            segments: Vec::new(),
        }
    };
    let mut out = single(prompt_text);
    if let Some(t) = compose::composed(prompt_text, registry) {
        out.segments = t.segments.iter().map(|s| single(&s.text)).collect();
    }
    out
}

/// Generates `req` from its prompt's `texts` ([`texts`]), each embedded in `embeddings`: a
/// composed prompt segment by segment ([`compose`]), and so a single action longer than
/// [`compose::LONG_SECONDS`] (as takes); else as one action ([`generate`]). A user's human
/// motion file drives one action whatever the prompt.
pub fn generate_texts(
    ck: &Checkpoint,
    req: &Request,
    texts: &Texts,
    embeddings: &Embeddings,
) -> Result<Generated> {
    let single = texts.segments.is_empty();
    if matches!(req.motion, Motion::Clip(..)) || (single && req.seconds <= compose::LONG_SECONDS) {
        let a = embedding(embeddings, &texts.animal)?;
        return generate(ck, req, a, embedding(embeddings, &texts.human)?);
    }
    // A long single action is one segment, played as takes.
    let one = Texts {
        segments: vec![Texts {
            segments: Vec::new(),
            ..texts.clone()
        }],
        ..texts.clone()
    };
    let texts = if single { &one } else { texts };
    fused::inference(|| compose::generate(ck, req, texts, embeddings))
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
    /// The segments of a composed prompt, in time order (empty for a single action).
    pub segments: Vec<compose::Part>,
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
/// [`texts`]' two strings. The network runs in [`fused::inference`] mode.
pub fn generate(
    ck: &Checkpoint,
    req: &Request,
    animal_text: &[f32],
    human_text: &[f32],
) -> Result<Generated> {
    fused::inference(|| generate_in(ck, req, animal_text, human_text))
}

fn generate_in(
    ck: &Checkpoint,
    req: &Request,
    animal_text: &[f32],
    human_text: &[f32],
) -> Result<Generated> {
    check(req.seconds, req.fps)?;
    let skeleton = species_skeleton(ck, &req.species)?;
    let piece = segment(ck, req, &skeleton, animal_text, human_text, req.frames())?;
    Ok(Generated {
        clip: finish(&skeleton, &piece.clip, req)?,
        skeleton,
        source: piece.source,
        repeats: piece.repeats,
        segments: Vec::new(),
    })
}

/// The embedding of `text` in `embeddings`.
fn embedding<'a>(embeddings: &'a Embeddings, text: &str) -> Result<&'a [f32]> {
    embeddings
        .get(text)
        .map(Vec::as_slice)
        .ok_or_else(|| Error::Argument(format!("no embedding for the text {text:?}")))
}

/// Texts and their embeddings (unit vectors of the text model).
pub type Embeddings = std::collections::HashMap<String, Vec<f32>>;

/// `species`' skeleton, checked against the checkpoint's animal skeleton.
fn species_skeleton(ck: &Checkpoint, species: &Species) -> Result<Skeleton> {
    let skeleton = species.skeleton()?;
    if skeleton.len() != ck.animal.skeleton.len() {
        return Err(Error::Argument(format!(
            "species '{}' has {} joints but the checkpoint's animal skeleton has {}",
            species.name,
            skeleton.len(),
            ck.animal.skeleton.len()
        )));
    }
    Ok(skeleton)
}

/// The stages that finish a clip at its output rate and length: feet on the floor, the
/// foot-skate cleanup (when asked), tails and heads above the floor, the root in place (when
/// asked).
fn finish(skeleton: &Skeleton, clip: &Clip, req: &Request) -> Result<Clip> {
    let mut clip = post::ground(skeleton, clip);
    if req.clean_feet {
        clip = steps::plant(skeleton, &clip);
    }
    let mut clip = floor::clear(skeleton, &clip)?;
    if req.in_place {
        clip = post::in_place(&clip);
    }
    Ok(clip)
}

/// One segment's motion at the output rate, `out_frames` long, before [`finish`].
struct Piece {
    clip: Clip,
    source: Source,
    repeats: usize,
}

/// The motion for `req`'s prompt (embedded as `animal_text`, `human_text`) on `skeleton`,
/// `out_frames` frames at `req.fps`, before [`finish`].
fn segment(
    ck: &Checkpoint,
    req: &Request,
    skeleton: &Skeleton,
    animal_text: &[f32],
    human_text: &[f32],
    out_frames: usize,
) -> Result<Piece> {
    let need = post::frames_needed(out_frames, req.fps, canonical::FPS);
    let max = ck.config.model.max_frames / POOL * POOL;
    let want = need.min(max);
    let dev = ck.net.device();
    // A path shape ("in a circle") bends the path at the end; the rest of the text ranks.
    let shaped = text_shape::shape(&req.prompt);
    let cue_text = shaped
        .as_ref()
        .map_or(req.prompt.as_str(), |(_, rest)| rest);
    let text = Tensor::from_vec(animal_text.to_vec(), (1, animal_text.len()), dev).map_err(ce)?;
    let text_only = |reason: String| -> Result<Sourced> {
        let z = latent::rollout(ck, &text, want.div_ceil(POOL), req.seed)?;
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
            let query = Query::new(human_text, cue_text);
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
    let size =
        canonical::standing_height(skeleton) / canonical::standing_height(&ck.animal.skeleton);
    let captured = matches!(body, Body::Captured(_));
    let mut clip = match body {
        Body::Latent(z) => post::smooth_rotations(&latent::decode(ck, skeleton, &z, frames)?)?,
        // Captured on the dataset's animal: the species' own bone lengths, its path scaled by
        // the two standing heights.
        Body::Captured(c) => c.scaled(size),
    };
    if source.mirrored() {
        clip = mirror::mirror(skeleton, &clip)?;
    }
    let depth = head::depth(&cues(&req.prompt));
    let mut clip = transfer.apply(ck, skeleton, &clip, frames, depth)?;
    if captured {
        // Its timing too, for dynamic similarity on a bigger species.
        clip = post::dynamic_timing(&clip, size);
    }
    if let Some(pace) = source.pick().and_then(|p| p.pace) {
        clip = post::paced(&clip, pace);
    }
    let (clip, repeats) = post::fit_length(skeleton, &clip, need)?;
    let clip = post::resample_exact(&clip, req.fps, out_frames)?;
    let clip = match shaped {
        // A shape that names no side turns the way the seed says.
        Some((s, _)) => shape::bend(skeleton, &clip, s, req.seed % 2 == 0)?,
        None => clip,
    };
    Ok(Piece {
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
        Tensor::from_vec(z, (1, l, PRIMAL_SLOTS, fz), ck.net.device()).map_err(ce)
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
            let z = latent::translate(ck, text, &latent()?)?;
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
    let pick = Pick {
        id: entry.id.clone(),
        caption: c.pick.caption,
        similarity: c.pick.similarity,
        rank: c.rank,
        start_frame: start * POOL,
        mirrored,
        pace: (c.pace != 1.0).then_some(c.pace),
    };
    let source = if from_animal {
        Source::AnimalLibrary(pick)
    } else {
        Source::Library(pick)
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
    let frames = clip.frames().min(want);
    let z_h = latent::encode_human(ck, clip, frames)?;
    let z = latent::translate(ck, text, &z_h)?;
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
    /// Human motion: its heading and path, the lift of one raised hand or foot, and a bow.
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
    /// `clip` (the first `frames` decoded frames on `skeleton`) with the transfer applied;
    /// `depth`: how deep the prompt asks the head to go down, if it does (see [`head::drops`]).
    fn apply(
        self,
        ck: &Checkpoint,
        skeleton: &Skeleton,
        clip: &Clip,
        frames: usize,
        depth: Option<f64>,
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
                    let drops = head::drops(&source[..n], head::rest_height(skeleton), depth);
                    clip = head::lower(skeleton, &clip, &drops)?;
                }
                match nonempty(track) {
                    Some(track) => {
                        let scale = root::froude_scale(skeleton, &ck.human.skeleton);
                        let track = root::steady(&track, canonical::FPS);
                        root::follow_path(skeleton, &clip, &track, scale)
                    }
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
/// neither fits ([`retrieval::MIN_SIMILARITY`]). A prompt that asks to rear up draws on the
/// animal library whenever something there fits: a person is always up on their hind legs, so no
/// human motion shows rising onto them (a person raising both hands decodes into a dog lifting
/// one paw).
pub fn libraries(
    ck: &Checkpoint,
    query: &Query,
    frames: usize,
    seed: u64,
) -> std::result::Result<(Which, retrieval::Choice), Option<f32>> {
    let human = ck.library.choose(query, frames, seed);
    let animal = ck.animal_library.choose(query, frames, seed);
    match (human, animal) {
        (Ok(h), Ok(a)) if a.best >= h.best || query.cues.has(Action::Rear) => {
            Ok((Which::Animal, a))
        }
        (Ok(h), _) => Ok((Which::Human, h)),
        (Err(_), Ok(a)) => Ok((Which::Animal, a)),
        (Err(h), Err(a)) => Err(match (h, a) {
            (Some(h), Some(a)) => Some(h.max(a)),
            (h, a) => h.or(a),
        }),
    }
}
