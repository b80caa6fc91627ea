//! Composed prompts: a sequence ("walks forward, then sits down"), an explicit timeline, or a
//! change of posture ("sits down"), generated segment by segment and joined.
//!
//! A prompt is read into a [`Timeline`] ([`crate::text::sequence`]) and each segment's posture
//! [`Intent`] ([`crate::text::posture`]) is followed from the posture before it. Each segment
//! becomes steps:
//! - an **action** in the posture it needs: generated as a single prompt of its own
//!   ([`super::generate`]'s stages up to the output rate), with its own seed;
//! - a **change** of posture: played from a place where a capture makes it
//!   ([`super::postures`]), starting in the posture before; a segment that needs another
//!   posture than the one before (walking after sitting) starts with the change it implies;
//! - a **hold** of a resting posture no action names ("falls asleep" after lying down): played
//!   from a capture holding it.
//!
//! The steps are joined end to end ([`super::join`]) and the whole clip is finished once (floor,
//! foot-skate cleanup, tails and heads, in place), so the feet stay planted across joins.

use serde::{Deserialize, Serialize};

use crate::data::canonical;
use crate::error::{Error, Result};
use crate::motion::{mirror, Clip, Skeleton};
use crate::species::Species;
use crate::text::posture::{intent, Intent, Posture};
use crate::text::sequence::{self, Timeline};

use super::checkpoint::Checkpoint;
use super::postures::{self, Span};
use super::{embedding, finish, join, post, segment, species_skeleton};
use super::{Embeddings, Generated, Request, Source, Texts};

/// Longest take of one action, seconds: a longer action is played as several takes (different
/// seeds: other windows, mirrored, paced) joined like segments, so a long clip never loops one
/// window.
pub const TAKE_SECONDS: f64 = 8.0;

/// Clips longer than this, seconds, are composed even for a single action (as takes).
pub const LONG_SECONDS: f64 = 12.0;

/// Longest time a change of posture implied by the next action takes, seconds (or half its
/// segment, when shorter).
pub const IMPLIED_CHANGE: f64 = 2.0;

/// Time before the body leaves its posture in a change, as a share of the change's span (at
/// most [`MAX_LEAD`]).
pub const LEAD: f64 = 0.25;

/// Most time before the body leaves its posture in a change, seconds.
pub const MAX_LEAD: f64 = 1.5;

/// Takes of an action tried for one that starts in the posture before it.
pub const TAKES: u64 = 4;

/// Seed step between those takes (seeds from the library's close matches on pick seeded
/// starts, see [`super::retrieval::Library::choose`]).
pub const TAKE_STRIDE: u64 = 1;

/// One step of a composed clip, as the manifest records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// The segment's text as used for the species.
    pub text: String,
    /// `action`, `change` or `hold`.
    pub step: String,
    /// The posture it starts in.
    pub from: Posture,
    /// The posture it ends in.
    pub to: Posture,
    /// First frame in the output clip.
    pub start_frame: usize,
    /// Frames in the output clip.
    pub frames: usize,
    /// Where its motion came from.
    pub source: Source,
}

/// The timeline of `prompt` when it is composed: several segments, or one that changes
/// posture. `None` for a single action (or an explicit timeline that does not read, which the
/// job file's checks report).
pub fn composed(prompt: &str, registry: &[Species]) -> Option<Timeline> {
    let t = sequence::read(prompt, registry).ok()?;
    let changes = |text: &str| matches!(intent(text), Intent::Change { .. });
    (!t.is_single() || changes(&t.segments[0].text)).then_some(t)
}

/// What is wrong with `prompt` as a timeline over a clip of `seconds`, if anything (bad times
/// of an explicit timeline, too many segments, a timeline longer than the clip).
pub fn check(prompt: &str, registry: &[Species], seconds: f64) -> Option<String> {
    match sequence::read(prompt, registry) {
        Ok(t) => t.layout(seconds).err(),
        Err(e) => Some(e),
    }
}

/// What one step plays.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Step {
    /// Segment `i`'s text as one action.
    Action(usize),
    /// A change of posture.
    Change(Posture, Posture),
    /// A resting posture held.
    Hold(Posture),
}

/// A step with its segment and output frames.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Planned {
    segment: usize,
    step: Step,
    frames: usize,
    /// Which take of its segment's action it is (long actions are played as several).
    take: usize,
}

/// The steps of `intents` (one per segment) over `frames` output frames per segment at `fps`.
fn plan(intents: &[Intent], frames: &[usize], fps: f64) -> Vec<Planned> {
    let mut posture = intents.first().map_or(Posture::Standing, |i| i.first());
    let mut out = Vec::new();
    for (i, (&it, &n)) in intents.iter().zip(frames).enumerate() {
        let take = (TAKE_SECONDS * fps).round().max(1.0) as usize;
        let mut push = |step, frames: usize| {
            // A long action is several takes, each its own motion, joined like segments.
            let takes = match step {
                Step::Action(_) => frames.div_ceil(take).max(1),
                _ => 1,
            };
            for t in 0..takes {
                let n = frames * (t + 1) / takes - frames * t / takes;
                if n > 0 {
                    out.push(Planned {
                        segment: i,
                        step,
                        frames: n,
                        take: t,
                    })
                }
            }
        };
        let end = it.end(posture);
        match it {
            Intent::Change { to, .. } if to != posture => push(Step::Change(posture, to), n),
            Intent::Keep if posture != Posture::Standing => push(Step::Hold(posture), n),
            Intent::Hold(q) if q != posture => {
                let change = ((IMPLIED_CHANGE * fps).round() as usize).min(n / 2);
                push(Step::Change(posture, q), change);
                push(Step::Action(i), n - change);
            }
            Intent::Change { to, .. } if to != Posture::Standing => push(Step::Hold(to), n),
            _ => push(Step::Action(i), n),
        }
        posture = end;
    }
    out
}

/// Generates the composed prompt of `req` from its `texts` (with segments), each text embedded
/// in `embeddings`.
pub fn generate(
    ck: &Checkpoint,
    req: &Request,
    texts: &Texts,
    embeddings: &Embeddings,
) -> Result<Generated> {
    super::check(req.seconds, req.fps)?;
    let skeleton = species_skeleton(ck, &req.species)?;
    // Only the segments' times are read here (their texts, subjects included, are `texts`').
    let timeline = sequence::read(&req.prompt, &[])
        .ok()
        .filter(|t| t.segments.len() == texts.segments.len())
        .ok_or_else(|| {
            Error::Argument(format!(
                "prompt {:?} does not read as a timeline",
                req.prompt
            ))
        })?;
    let spans = timeline.layout(req.seconds).map_err(Error::Argument)?;
    let total = req.frames();
    let bounds: Vec<usize> = spans
        .iter()
        .map(|&(_, end)| ((end * req.fps).round() as usize).min(total))
        .collect();
    let frames: Vec<usize> = bounds
        .iter()
        .scan(0, |start, &end| {
            let n = end.saturating_sub(*start);
            *start = end.max(*start);
            Some(n)
        })
        .collect();
    let intents: Vec<Intent> = texts.segments.iter().map(|s| intent(&s.animal)).collect();
    let steps = plan(&intents, &frames, req.fps);
    let mut pieces = Vec::with_capacity(steps.len());
    let mut parts = Vec::with_capacity(steps.len());
    let mut posture = intents.first().map_or(Posture::Standing, |i| i.first());
    for (k, p) in steps.iter().enumerate() {
        let text = &texts.segments[p.segment];
        // A repeated segment ("jumps twice") replays its first take, so the repeats agree: a
        // short segment cut from a longer window can miss its action, and a second take from
        // another window missed it where the first did not.
        let same = |q: &Planned| match (q.step, p.step) {
            (Step::Action(_), Step::Action(_)) => q.take == p.take,
            (a, b) => a == b,
        };
        let first = steps[..k]
            .iter()
            .position(|q| same(q) && texts.segments[q.segment] == *text)
            .unwrap_or(k);
        let seed = req.seed.wrapping_add(first as u64);
        // An action starts in the posture it is done in: a take that starts elsewhere (a run
        // window that opens with the dog still seated) gives way to the next seed's.
        let action = || -> Result<(Clip, Source)> {
            let a = embedding(embeddings, &text.animal)?;
            let h = embedding(embeddings, &text.human)?;
            let mut first = None;
            for t in 0..TAKES {
                let sub = Request {
                    prompt: text.animal.clone(),
                    seconds: p.frames as f64 / req.fps,
                    seed: seed.wrapping_add(t * TAKE_STRIDE),
                    ..req.clone()
                };
                let piece = segment(ck, &sub, &skeleton, a, h, p.frames)?;
                let starts = postures::at(&skeleton, &piece.clip, 0);
                if starts.is_none_or(|q| q == posture) {
                    return Ok((piece.clip, piece.source));
                }
                first.get_or_insert((piece.clip, piece.source));
            }
            Ok(first.expect("at least one take"))
        };
        // A change or hold no capture shows is played as the segment's action.
        let (from, to, played) = match p.step {
            Step::Action(_) => (posture, intents[p.segment].end(posture), None),
            Step::Change(from, to) => {
                let c = captured(ck, &skeleton, req, p.frames, Some(from), to, seed)?;
                (from, to, c.map(|c| (c, "change")))
            }
            Step::Hold(q) => {
                let c = captured(ck, &skeleton, req, p.frames, None, q, seed)?;
                (q, q, c.map(|c| (c, "hold")))
            }
        };
        let ((clip, source), kind) = match played {
            Some(c) => c,
            None => (action()?, "action"),
        };
        posture = to;
        parts.push(Part {
            text: text.animal.clone(),
            step: kind.into(),
            from,
            to,
            start_frame: 0,
            frames: p.frames,
            source,
        });
        pieces.push(clip);
    }
    let (clip, starts) = join::chain(&skeleton, &pieces)?;
    for (part, start) in parts.iter_mut().zip(starts) {
        part.start_frame = start;
    }
    let clip = finish(&skeleton, &clip, req)?;
    Ok(Generated {
        skeleton,
        clip,
        source: parts[0].source.clone(),
        repeats: 0,
        segments: parts,
    })
}

/// A change of posture (from `from`, when given) to `to`, or a hold of `to`, played from the
/// captures on `skeleton`: `frames` frames at `req.fps`, and its source. `None` when no capture
/// makes the change or holds the posture.
fn captured(
    ck: &Checkpoint,
    skeleton: &Skeleton,
    req: &Request,
    frames: usize,
    from: Option<Posture>,
    to: Posture,
    seed: u64,
) -> Result<Option<(Clip, Source)>> {
    let size =
        canonical::standing_height(skeleton) / canonical::standing_height(&ck.animal.skeleton);
    // A bigger species plays the capture slower (post::dynamic_timing): it needs fewer frames.
    let slow = size.max(1.0).sqrt();
    let need = (post::frames_needed(frames, req.fps, canonical::FPS) as f64 / slow).ceil() as usize;
    let db = ck.postures();
    let span: Option<Span> = match from {
        Some(from) => {
            let lead =
                ((need as f64 * LEAD).round() as usize).min((MAX_LEAD * canonical::FPS) as usize);
            db.change(from, to, need.max(1), lead, seed)
        }
        None => db.hold(to, need.max(1), seed),
    };
    let Some(span) = span else {
        return Ok(None);
    };
    let clip = ck
        .animal_library
        .captured_rows(span.row + span.start, span.frames, &ck.animal.skeleton)?
        .scaled(size);
    let clip = match span.mirrored {
        true => mirror::mirror(skeleton, &clip)?,
        false => clip,
    };
    let clip = post::dynamic_timing(&clip, size);
    // Past the capture's end the last pose holds (a change never loops back).
    let clip = post::resample_exact(&clip, req.fps, frames)?;
    let source = Source::Captured {
        id: span.id.clone(),
        start_frame: span.start,
        frames: span.frames,
        mirrored: span.mirrored,
    };
    Ok(Some((clip, source)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use Posture::*;

    #[test]
    fn steps_follow_the_posture_from_segment_to_segment() {
        let it = |t: &str| intent(t);
        let steps = |texts: &[&str], n: usize| -> Vec<Step> {
            let intents: Vec<Intent> = texts.iter().map(|t| it(t)).collect();
            plan(&intents, &vec![n; texts.len()], 30.0)
                .into_iter()
                .map(|p| p.step)
                .collect()
        };
        assert_eq!(
            steps(&["a dog walks forward", "a dog sits down"], 90),
            [Step::Action(0), Step::Change(Standing, Seated)]
        );
        assert_eq!(
            steps(&["a dog sits down"], 180),
            [Step::Change(Standing, Seated)]
        );
        assert_eq!(
            steps(&["a dog stands up"], 180),
            [Step::Change(Seated, Standing)]
        );
        // Walking after sitting gets up first; a rest after lying down holds it.
        assert_eq!(
            steps(&["a dog sits down", "a dog walks away"], 120),
            [
                Step::Change(Standing, Seated),
                Step::Change(Seated, Standing),
                Step::Action(1)
            ]
        );
        assert_eq!(
            steps(&["a bear lies down", "the bear falls asleep"], 90),
            [Step::Change(Standing, Lying), Step::Hold(Lying)]
        );
        // Sitting down while seated holds the seat.
        assert_eq!(
            steps(&["the cat sits", "the cat sits down"], 90),
            [Step::Action(0), Step::Hold(Seated)]
        );
    }

    #[test]
    fn single_actions_are_not_composed_and_changes_are() {
        let registry = crate::species::builtin().expect("species");
        assert!(composed("a dog walks forward", &registry).is_none());
        assert!(composed("the cat sits", &registry).is_none());
        assert!(composed("a dog sits down", &registry).is_some());
        assert_eq!(
            composed("a dog walks, then runs", &registry).map(|t| t.segments.len()),
            Some(2)
        );
    }
}
