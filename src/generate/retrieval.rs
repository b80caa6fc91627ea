//! Retrieval from a checkpoint's motion libraries (paper §3.2, "Inference"): the human motions
//! (E_h latents) or animal training motions (E_a latents) whose captions best match a prompt's
//! human version.

use crate::model::autoencoder::POOL;
use crate::text::cues::{cues, Action, Cues, Side};

pub use super::library::Library;

/// How many of the best matches a seed chooses among.
pub const TOP_K: usize = 4;

/// Below this cosine similarity no library motion fits the prompt, and generation falls back to
/// the text-only rollout. With all-MiniLM-L6-v2, "a person jumps" scores 0.53 against the best
/// caption of the Bandai library ("a human kicks forward"), "a person walks slowly and sniffs
/// the ground" 0.55 against "a person walks ahead wearily".
pub const MIN_SIMILARITY: f32 = 0.55;

/// Most a seed past the first rounds of close matches slows its window (a fraction of its
/// rate): a take at a different pace is another take of the same action.
pub const SLOWER: f64 = 0.15;

/// Matches further than this below the best are not among the seed's choices.
pub const CLOSE: f32 = 0.1;

/// Score added when a caption names an action the prompt names ([`crate::text::cues`]); it
/// counts toward [`MIN_SIMILARITY`]: "lowers its head" scores 0.43 against "bows down".
pub const AGREE: f32 = 0.15;

/// Score taken off per action the prompt names and a caption does not: with the agreement it
/// forgoes, a caption that misses ranks 0.3 below one that agrees, far beyond [`CLOSE`]. It
/// ranks, and never sends a prompt to the text-only rollout.
pub const MISS: f32 = 0.15;

/// Score taken off per action a caption names and the prompt does not (when the prompt names
/// any): a plain walk is a better "walks" than "walks, stands still, then turns right".
pub const EXTRA: f32 = 0.1;

/// Score taken off a caption that names the other side (or whose motion shows it, see
/// [`Library::rank`]): the window is used mirrored, and one on the asked side is preferred.
pub const MIRRORED: f32 = 0.05;

/// Heading change (radians) over which a window's motion shows a turn's side.
pub const TURNED: f32 = 0.5;

/// Travel across the first heading (metres) over which a window shows a sideways walk's side.
pub const SIDESTEP: f32 = 0.2;

/// Rise of a limb end (÷ standing height) over which a window shows a raised or kicking side.
pub const LIMB_RISE: f32 = 0.3;

/// Travel backward along its first heading (÷ its median root height) a window must show for
/// its caption's "backs up" to count (the semantic suite's bar for walking backwards): the dog
/// captures captioned so mostly step back a little (0.2–0.3 standing heights over 6 s) and then
/// stand or turn, where a person's walk back covers several.
pub const BACKSTEP: f32 = 1.0;

/// Height of both front limb ends over the lower hind one (÷ standing height) a window must show
/// for its caption's "rears up" to count (the semantic suite asks 0.4 of shoulder height).
pub const REAR_RISE: f32 = 0.4;

/// Frames (20 fps) the rise of [`REAR_RISE`] must last: 0.3 s.
pub const REAR_FRAMES: usize = 6;

/// Mean root speed over half-second spans, in median root heights per second, under which a
/// window stands still: a hip a metre high moving 5 cm/s. Standing windows where the animal
/// shuffles its feet and drifts go faster (one replayed on the horse: 0.058).
pub const STILL: f32 = 0.05;

/// The actions whose captions [`Library::rank`] holds to the window's motion
/// ([`Library::shows`]).
pub const SHOWN: [Action; 4] = [Action::Backward, Action::Rear, Action::Stand, Action::Turn];

/// Heading change (radians, about 46°; mean headings over the first and last tenth of the
/// window) a window must show for its caption's "turns" to count, when the prompt asks for a
/// turn while walking or running and nothing else (the semantic suite's bar for a turn is 45°):
/// a few dog captures captioned as turning swing back from their turn and end less than 40° off
/// their first heading.
pub const TURN: f32 = 0.8;

/// What a library is searched with: the prompt's human version as embedded, and its action cues.
#[derive(Clone, Copy, Debug)]
pub struct Query<'a> {
    /// The embedding, a unit vector.
    pub embedding: &'a [f32],
    /// The prompt's cues.
    pub cues: Cues,
}

impl<'a> Query<'a> {
    /// The query for `text` embedded as `embedding`.
    pub fn new(embedding: &'a [f32], text: &str) -> Query<'a> {
        Query {
            embedding,
            cues: cues(text),
        }
    }

    /// A query without cues (ranked by the embedding alone).
    pub fn dense(embedding: &'a [f32]) -> Query<'a> {
        Query {
            embedding,
            cues: Cues::default(),
        }
    }

    /// (the score a caption with `caption` cues and cosine `similarity` ranks by, the part that
    /// counts toward [`MIN_SIMILARITY`], whether the window is to be mirrored).
    fn score(&self, similarity: f32, caption: &Cues) -> (f32, f32, bool) {
        let p = &self.cues;
        let mirrored = p.side_conflicts(caption);
        let agree = if p.shared(caption) > 0 { AGREE } else { 0.0 };
        let miss = MISS * p.missing_from(caption) as f32;
        let extra = if p.actions().next().is_some() {
            EXTRA * caption.missing_from(p) as f32
        } else {
            0.0
        };
        let flip = if mirrored { MIRRORED } else { 0.0 };
        let fit = similarity + agree;
        (fit - miss - extra - flip, fit, mirrored)
    }
}

/// One library window ranked against a query.
#[derive(Clone, Debug, PartialEq)]
pub struct Match {
    /// Index into [`Library::entries`].
    pub entry: usize,
    /// Its best-matching caption.
    pub caption: String,
    /// Cosine similarity of that caption to the query.
    pub similarity: f32,
    /// The similarity with the cues' agreement ([`AGREE`]), held against [`MIN_SIMILARITY`].
    pub fit: f32,
    /// The score it ranks by: `fit` less the cues' disagreements ([`MISS`], [`EXTRA`],
    /// [`MIRRORED`]).
    pub score: f32,
    /// The window names (or shows) the other side than the prompt: use it mirrored.
    pub mirrored: bool,
}

/// The library window a prompt's seed picks, and the part of it used.
#[derive(Clone, Debug, PartialEq)]
pub struct Choice {
    /// The match picked.
    pub pick: Match,
    /// Its place among the close matches (0 = best).
    pub rank: usize,
    /// First latent frame used (a latent frame is 4 frames at 20 fps).
    pub start: usize,
    /// Latent frames used.
    pub latent_frames: usize,
    /// Ranking score of the best match (rank 0), to compare libraries by.
    pub best: f32,
    /// Playback rate of the window (1 = as captured; seeds past the first rounds play it up to
    /// [`SLOWER`] slower, for variety within the prompt's meaning).
    pub pace: f64,
}

impl Library {
    /// The window for `query`, wanting `frames` frames (20 fps; [`Library::rank`] prefers
    /// windows that long): seeds 0..k pick the k close matches (at most [`TOP_K`], each scoring
    /// within [`CLOSE`] of the best and fitting at least [`MIN_SIMILARITY`]) in order, seed 0 the
    /// best; when the query names no side, seeds k..2k the same matches mirrored; later seeds
    /// also start at a seeded latent frame when the window is long enough, play it up to
    /// [`SLOWER`] slower (and are mirrored every other round of k).
    /// `Err` carries the best fit when nothing fits (`None` for an empty library).
    pub fn choose(
        &self,
        query: &Query,
        frames: usize,
        seed: u64,
    ) -> std::result::Result<Choice, Option<f32>> {
        let ranked = self.rank(query, frames);
        let Some(first) = ranked.first() else {
            return Err(None);
        };
        let fits = |m: &&Match| m.fit >= MIN_SIMILARITY;
        let Some(top) = ranked.iter().find(fits) else {
            return Err(Some(ranked.iter().map(|m| m.fit).fold(first.fit, f32::max)));
        };
        let best = top.score;
        let close: Vec<&Match> = ranked
            .iter()
            .filter(fits)
            .take(TOP_K)
            .take_while(|m| m.score >= best - CLOSE)
            .collect();
        let k = close.len() as u64;
        let rank = (seed % k) as usize;
        let mut pick = close[rank].clone();
        // A prompt that names no side may be played either way round: the next k seeds take
        // the same matches mirrored.
        let sides = if query.cues.side.is_none() { 2 } else { 1 };
        if (seed / k) % sides == 1 {
            pick.mirrored = !pick.mirrored;
        }
        let available = self.entries[pick.entry].latent_frames;
        let used = available.min(frames.div_ceil(POOL));
        let (start, pace) = if seed >= k * sides {
            let start = crate::rng::Rng(seed).below(available - used + 1);
            let pace = 1.0 - SLOWER * crate::rng::Rng(seed.wrapping_mul(0x9e37_79b9)).unit();
            (start, pace)
        } else {
            (0, 1.0)
        };
        Ok(Choice {
            pick,
            rank,
            start,
            latent_frames: used,
            best,
            pace,
        })
    }

    /// Every entry ranked by the score of its best caption against `query` (cosine similarity
    /// with the cues weighed in, see [`Query`]; a caption that names no side takes the one its
    /// window's motion shows, see [`Library::motion_side`]), best first; ties keep library order. Entries
    /// shorter than `frames` (20 fps) lose 0.1 × the missing fraction, so long enough motions
    /// win over equally fitting short ones.
    pub fn rank(&self, query: &Query, frames: usize) -> Vec<Match> {
        let mut out: Vec<Match> = self
            .entries
            .iter()
            .enumerate()
            .filter_map(|(i, e)| {
                let short = frames.saturating_sub(e.frames) as f32 / frames.max(1) as f32;
                // A window whose motion does not show what the prompt asks and its caption
                // says (backing up, rearing, standing still) ranks as one whose caption
                // misses it.
                // "Stands in place, then strolls forward" asks for a sequence, whose window is
                // not still throughout.
                let moving = query.cues.actions().any(Action::moves);
                // "Sidesteps, sits and then turns left" asks for a sequence whose turn is one
                // part: its windows turn less, and their captions are taken at their word.
                let sequence = query
                    .cues
                    .actions()
                    .any(|b| !matches!(b, Action::Turn | Action::Walk | Action::Run));
                let unshown: Vec<Action> = SHOWN
                    .into_iter()
                    .filter(|&a| query.cues.has(a) && self.cues[i].iter().any(|c| c.has(a)))
                    .filter(|&a| !(a == Action::Stand && moving))
                    .filter(|&a| !(a == Action::Turn && sequence))
                    .filter(|&a| self.shows(i, a) == Some(false))
                    .collect();
                e.rows
                    .iter()
                    .zip(&e.captions)
                    .zip(&self.cues[i])
                    .map(|((&r, caption), c)| {
                        let similarity = self.similarity(r, query.embedding);
                        let (mut score, fit, mirrored) = query.score(similarity, c);
                        for &a in &unshown {
                            if c.has(a) {
                                score -= AGREE + MISS;
                            }
                        }
                        Match {
                            entry: i,
                            caption: caption.clone(),
                            similarity,
                            fit,
                            score: score - 0.1 * short,
                            mirrored,
                        }
                    })
                    .fold(None, |best: Option<Match>, m| match best {
                        Some(b) if b.score >= m.score => Some(b),
                        _ => Some(m),
                    })
            })
            .collect();
        out.sort_by(|a, b| b.score.total_cmp(&a.score));
        out
    }

    /// The side entry `i`'s motion shows for the actions `c` names, where its caption names
    /// none: the way it turns (a heading change over [`TURNED`] radians) for a turn, the way it
    /// travels (over [`SIDESTEP`] metres across its first heading) for a sideways walk, the
    /// foot (for a kick) or hand (for a raise) that rises over [`LIMB_RISE`] of standing height
    /// and twice the other one.
    pub fn motion_side(&self, i: usize, c: &Cues) -> Option<Side> {
        let side = |v: f32, over: f32| match v {
            v if v > over => Some(Side::Left),
            v if v < -over => Some(Side::Right),
            _ => None,
        };
        let track = self.track(i, 0).filter(|t| t.len() > 1);
        if c.has(Action::Turn) {
            let t = track?;
            return side(t[t.len() - 1][2] - t[0][2], TURNED);
        }
        if c.has(Action::Sideways) {
            let t = track?;
            let (a, b) = (t[0], t[t.len() - 1]);
            let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
            // Left of heading h (facing (sin h, cos h) in x, z) is (cos h, −sin h).
            return side(dx * a[2].cos() - dz * a[2].sin(), SIDESTEP);
        }
        if c.has(Action::Raise) || c.has(Action::Kick) {
            let limbs = self.limbs(i, 0).filter(|l| !l.is_empty())?;
            let rise = |k: usize| {
                let (lo, hi) = limbs
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), r| {
                        (lo.min(r[k]), hi.max(r[k]))
                    });
                hi - lo
            };
            // The feet tell a kick's side, the hands a raise's: a kicking person's arms swing
            // for balance as far as the other foot's hand rises.
            let (left, right) = if c.has(Action::Kick) {
                (rise(0), rise(1))
            } else {
                (rise(2), rise(3))
            };
            return match (left, right) {
                (l, r) if l > LIMB_RISE && l > 2.0 * r => Some(Side::Left),
                (l, r) if r > LIMB_RISE && r > 2.0 * l => Some(Side::Right),
                _ => None,
            };
        }
        None
    }

    /// Whether entry `i`'s motion shows action `a` as a caption may say, for the actions a
    /// window's tracks can tell: [`Action::Backward`], travel of at least [`BACKSTEP`] median
    /// root heights behind its first heading by its end; [`Action::Rear`], both front limb ends
    /// [`REAR_RISE`] standing heights over the lower hind one for [`REAR_FRAMES`] frames on end;
    /// [`Action::Stand`], a mean root speed over half-second spans under [`STILL`] median root
    /// heights per second; [`Action::Turn`], a heading change of at least [`TURN`] either way.
    /// `None` for other actions, or when the library keeps no track for the entry.
    pub fn shows(&self, i: usize, a: Action) -> Option<bool> {
        match a {
            Action::Stand => {
                const SPAN: usize = 10; // half a second at 20 fps
                let t = self.track(i, 0).filter(|t| t.len() > SPAN)?;
                let height = median_height(&t);
                let spans: Vec<f32> = (0..t.len() - SPAN)
                    .step_by(SPAN)
                    .map(|f| (t[f + SPAN][0] - t[f][0]).hypot(t[f + SPAN][1] - t[f][1]) * 2.0)
                    .collect();
                let speed = spans.iter().sum::<f32>() / spans.len() as f32;
                Some(speed < STILL * height)
            }
            Action::Backward => {
                let t = self.track(i, 0).filter(|t| t.len() > 1)?;
                let (a, b) = (t[0], t[t.len() - 1]);
                let height = median_height(&t);
                // Facing (sin h, cos h) in x, z.
                let forward = (b[0] - a[0]) * a[2].sin() + (b[1] - a[1]) * a[2].cos();
                Some(forward <= -BACKSTEP * height)
            }
            Action::Turn => {
                // Mean headings over the first and last tenth: a window that turns and is
                // still swinging back at its end shows the turn it settles on.
                let t = self.track(i, 0).filter(|t| t.len() > 1)?;
                let tenth = (t.len() / 10).max(1);
                let mean = |r: &[[f32; 4]]| r.iter().map(|x| x[2]).sum::<f32>() / r.len() as f32;
                let change = mean(&t[t.len() - tenth..]) - mean(&t[..tenth]);
                Some(change.abs() >= TURN)
            }
            Action::Rear => {
                // Over the lower hind limb end rather than the floor: some captures stand on a
                // raised floor, where a paw's height above y = 0 says little.
                let limbs = self.limbs(i, 0).filter(|l| !l.is_empty())?;
                let mut run = 0;
                let longest = limbs.iter().fold(0, |best, r| {
                    let up = r[2].min(r[3]) - r[0].min(r[1]) >= REAR_RISE;
                    run = if up { run + 1 } else { 0 };
                    best.max(run)
                });
                Some(longest >= REAR_FRAMES)
            }
            _ => None,
        }
    }

    fn similarity(&self, row: usize, query: &[f32]) -> f32 {
        let e = &self.embeddings[row * self.dim..(row + 1) * self.dim];
        e.iter().zip(query).map(|(a, b)| a * b).sum()
    }
}

/// The median root height of a root track (rows `[x, z, heading, height]`), at least 1 mm.
fn median_height(track: &[[f32; 4]]) -> f32 {
    let mut heights: Vec<f32> = track.iter().map(|r| r[3]).collect();
    heights.sort_by(f32::total_cmp);
    heights[heights.len() / 2].max(1e-3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::library::Entry;

    /// A library of one caption per window, with the given similarities to the query (1, 0)
    /// and lengths in frames.
    fn library(windows: &[(f32, usize)]) -> Library {
        captioned(windows, &[])
    }

    /// [`library`] with the first windows' captions given.
    fn captioned(windows: &[(f32, usize)], captions: &[&str]) -> Library {
        let mut embeddings = Vec::new();
        let mut entries = Vec::new();
        let mut offset = 0;
        for (i, &(sim, frames)) in windows.iter().enumerate() {
            embeddings.extend([sim, (1.0 - sim * sim).sqrt()]);
            let caption = captions
                .get(i)
                .map_or(format!("caption {i}"), |c| c.to_string());
            let latent_frames = frames.div_ceil(POOL);
            entries.push(Entry {
                id: format!("human/w{i}/0000"),
                frames,
                offset,
                latent_frames,
                captions: vec![caption],
                rows: vec![i],
                track: None,
                motion: None,
            });
            offset += latent_frames;
        }
        let cues = entries
            .iter()
            .map(|e| e.captions.iter().map(|c| cues(c)).collect())
            .collect();
        Library {
            entries,
            cues,
            embeddings,
            dim: 2,
            latents: vec![0.0; offset * 7],
            latent_dim: 1,
            tracks: Vec::new(),
            limbs: Vec::new(),
            heads: Vec::new(),
            motion: Vec::new(),
            motion_width: 0,
        }
    }

    const QUERY: Query = Query {
        embedding: &[1.0, 0.0],
        cues: Cues::NONE,
    };

    #[test]
    fn a_kicks_side_is_its_feet_and_a_raises_its_hands() {
        // A person kicking with the right foot (0.7 of their height) while the left arm swings
        // down for balance by 0.35: the arm alone would call the side a tie.
        let mut lib = library(&[(0.9, 40)]);
        lib.entries[0].track = Some(0);
        lib.limbs = (0..40)
            .flat_map(|f| {
                let kick = if (10..20).contains(&f) { 0.8 } else { 0.1 };
                let arm = if (10..20).contains(&f) { 0.55 } else { 0.9 };
                [0.1, kick, arm, 0.9]
            })
            .collect();
        assert_eq!(lib.motion_side(0, &cues("kicks")), Some(Side::Right));
        assert_eq!(lib.motion_side(0, &cues("raises a hand")), Some(Side::Left));
    }

    #[test]
    fn a_window_backs_up_only_if_its_track_goes_back_far_enough() {
        // Three 40-frame windows facing −X (heading −π/2), root 0.5 m up: one backs 1 m (+X),
        // one 0.1 m, one walks 1 m ahead; a fourth keeps no track.
        let mut lib = library(&[(0.9, 40), (0.9, 40), (0.9, 40), (0.9, 40)]);
        let h = -std::f32::consts::FRAC_PI_2;
        for (k, back) in [1.0f32, 0.1, -1.0].into_iter().enumerate() {
            lib.entries[k].track = Some(40 * k);
            lib.tracks
                .extend((0..40).flat_map(|f| [back * f as f32 / 39.0, 0.0, h, 0.5]));
        }
        let back = |i| lib.shows(i, Action::Backward);
        assert_eq!(
            [back(0), back(1), back(2), back(3)],
            [Some(true), Some(false), Some(false), None]
        );
        assert_eq!(lib.shows(0, Action::Walk), None);
        // Asked to back up, the window that only steps back ranks below the one that backs,
        // though its caption fits better, and below a plain walk; the one without a track is
        // taken at its word.
        for (e, caption) in
            lib.entries
                .iter_mut()
                .zip(["backs up", "backs up", "walks", "walks backwards"])
        {
            e.captions = vec![caption.into()];
        }
        lib.cues = lib
            .entries
            .iter()
            .map(|e| vec![cues(&e.captions[0])])
            .collect();
        lib.embeddings = vec![0.8, 0.6, 0.95, 0.31, 0.9, 0.44, 0.7, 0.71];
        let order: Vec<usize> = lib
            .rank(&Query::new(&[1.0, 0.0], "a dog backs up"), 40)
            .iter()
            .map(|m| m.entry)
            .collect();
        assert_eq!(order, [0, 2, 3, 1]);
    }

    #[test]
    fn a_window_turns_only_if_it_settles_off_its_first_heading_unless_the_turn_ends_a_sequence() {
        // Two 40-frame windows captioned as turning right: the first turns 90° and swings back
        // to 30°, the second turns 60° and holds it; the first's caption fits better.
        let mut lib = captioned(
            &[(0.95, 40), (0.9, 40)],
            &["turns to the right", "turns to the right"],
        );
        let paths: [fn(f32) -> f32; 2] = [
            |f| match f < 20.0 {
                true => -1.57 * f / 20.0,
                false => -1.57 + 1.05 * (f - 20.0) / 19.0,
            },
            |f| -1.05 * f / 39.0,
        ];
        for (k, path) in paths.into_iter().enumerate() {
            lib.entries[k].track = Some(40 * k);
            lib.tracks
                .extend((0..40).flat_map(|f| [0.0, 0.0, path(f as f32), 0.5]));
        }
        assert_eq!(lib.shows(0, Action::Turn), Some(false));
        assert_eq!(lib.shows(1, Action::Turn), Some(true));
        let first = |text: &str| lib.rank(&Query::new(&[1.0, 0.0], text), 40)[0].entry;
        assert_eq!(first("a dog turns to the right"), 1);
        // Asked for a sit and then the turn, the turn is one part of a sequence: the better
        // caption is taken at its word.
        assert_eq!(first("a dog sits, then turns to the right"), 0);
    }

    #[test]
    fn a_window_stands_still_only_if_it_does_not_shuffle_about() {
        // Root 0.5 m up, 40 frames (2 s): one sways 5 mm back and forth each half second, one
        // drifts 0.1 m/s (0.2 root heights a second), one shuffles 3 cm out and back every
        // half second (0.06 m/s, nothing net); a fourth keeps no track.
        let mut lib = library(&[(0.9, 40), (0.9, 40), (0.9, 40), (0.9, 40)]);
        type Path = fn(usize) -> f32;
        let paths: [Path; 3] = [
            |f| if f % 20 < 10 { 0.0 } else { 0.005 },
            |f| 0.1 * f as f32 / 20.0,
            |f| if f % 20 < 10 { 0.0 } else { 0.03 },
        ];
        for (k, path) in paths.into_iter().enumerate() {
            lib.entries[k].track = Some(40 * k);
            lib.tracks
                .extend((0..40).flat_map(|f| [path(f), 0.0, 0.0, 0.5]));
        }
        let still = |i| lib.shows(i, Action::Stand);
        assert_eq!(
            [still(0), still(1), still(2), still(3)],
            [Some(true), Some(false), Some(false), None]
        );
        // Asked to stand, the drifting window ranks below the still one though its caption fits
        // better; asked to stand and then walk, the caption decides again.
        for (e, caption) in lib.entries.iter_mut().zip([
            "stands still",
            "stands in place, then strolls forward",
            "stands still",
            "walks",
        ]) {
            e.captions = vec![caption.into()];
        }
        lib.cues = (lib.entries.iter())
            .map(|e| vec![cues(&e.captions[0])])
            .collect();
        lib.embeddings = vec![0.9, 0.44, 0.95, 0.31, 0.5, 0.87, 0.4, 0.92];
        let first = |text| lib.rank(&Query::new(&[1.0, 0.0], text), 40)[0].entry;
        assert_eq!(first("a dog stands still"), 0);
        assert_eq!(first("a pup stands in place, then strolls forward"), 1);
    }

    #[test]
    fn a_window_rears_only_if_both_front_paws_stay_up_long_enough() {
        // Window 0 lifts both front paws 0.5 over the hind ones for 8 frames; window 1 for 4;
        // window 2 one paw; window 3 stands on a floor 1.9 up, its front paws 0.4 lower for its
        // first frames.
        let mut lib = library(&[(0.9, 20), (0.9, 20), (0.9, 20), (0.9, 20)]);
        for (k, (frames, both)) in [(8, true), (4, true), (8, false)].into_iter().enumerate() {
            lib.entries[k].track = Some(20 * k);
            lib.limbs.extend((0..20).flat_map(|f| {
                let up = if (5..5 + frames).contains(&f) {
                    0.55
                } else {
                    0.05
                };
                [0.05, 0.05, up, if both { up } else { 0.05 }]
            }));
        }
        lib.entries[3].track = Some(60);
        lib.limbs.extend((0..20).flat_map(|f| {
            let front = if f < 3 { 1.45 } else { 1.86 };
            [1.94, 1.96, front, front]
        }));
        let rear = |i| lib.shows(i, Action::Rear);
        assert_eq!(
            [rear(0), rear(1), rear(2), rear(3)],
            [Some(true), Some(false), Some(false), Some(false)]
        );
    }

    #[test]
    fn seeds_cycle_through_the_close_matches_then_shift_the_start() {
        // Window 2 is more than CLOSE below the best, window 3 below MIN_SIMILARITY.
        let lib = library(&[(0.9, 120), (0.85, 120), (0.7, 120), (0.5, 120)]);
        let pick = |seed| lib.choose(&QUERY, 40, seed).unwrap();
        assert_eq!((pick(0).pick.entry, pick(0).rank), (0, 0));
        assert_eq!((pick(1).pick.entry, pick(1).rank), (1, 1));
        assert_eq!((pick(0).start, pick(1).start), (0, 0));
        assert_eq!(pick(0).latent_frames, 10);
        // Seeds k..2k (k = 2) take them mirrored, the query naming no side.
        assert_eq!((pick(2).pick.entry, pick(2).pick.mirrored), (0, true));
        assert_eq!((pick(3).pick.entry, pick(3).start), (1, 0));
        assert!(!pick(4).pick.mirrored);
        // From seed 2k on the matches repeat with seeded starts inside the window.
        let starts: Vec<usize> = (4..14).map(|s| pick(s).start).collect();
        assert!(starts.iter().all(|&s| s + 10 <= 30), "{starts:?}");
        assert!(starts.iter().any(|&s| s > 0), "{starts:?}");
        assert_eq!(pick(7).pick.entry, 1);
        assert_eq!(pick(7), pick(7));
    }

    #[test]
    fn nothing_fits_below_the_threshold_or_in_an_empty_library() {
        let lib = library(&[(0.5, 120), (0.3, 120)]);
        assert_eq!(lib.choose(&QUERY, 40, 0), Err(Some(0.5)));
        assert_eq!(library(&[]).choose(&QUERY, 40, 0), Err(None));
    }

    #[test]
    fn long_enough_windows_win_over_equally_fitting_short_ones() {
        let lib = library(&[(0.8, 40), (0.78, 160)]);
        let ranked = lib.rank(&QUERY, 160);
        assert_eq!(ranked[0].entry, 1);
        assert_eq!(lib.rank(&QUERY, 40)[0].entry, 0);
        // A short window uses all its latent frames.
        let c = lib.choose(&QUERY, 160, 0).unwrap();
        assert_eq!((c.pick.entry, c.latent_frames), (1, 40));
    }

    #[test]
    fn cues_rank_past_the_embedding_but_never_reject() {
        let lib = captioned(
            &[(0.85, 120), (0.82, 120), (0.7, 120)],
            &[
                "a dog turns to the right",
                "a dog turns to the left",
                "a dog walks along, then stays standing",
            ],
        );
        let query = |text| Query::new(&[1.0, 0.0], text);
        // The side decides between two turns; the other side's comes second, mirrored; a
        // caption missing the turn is no seed's choice.
        let left = query("a cat makes a left turn");
        let pick = |seed| lib.choose(&left, 40, seed).unwrap().pick;
        assert_eq!((pick(0).entry, pick(0).mirrored), (1, false));
        assert_eq!((pick(1).entry, pick(1).mirrored), (0, true));
        assert_eq!(pick(2).entry, 1);
        // Agreement lifts a caption the embedding alone leaves below the threshold.
        let low = captioned(
            &[(0.5, 120), (0.45, 120)],
            &["a dog walks", "a human bows down"],
        );
        let graze = query("a goat lowers its head to graze");
        assert_eq!(
            low.choose(&Query::dense(&[1.0, 0.0]), 40, 0),
            Err(Some(0.5))
        );
        let head = low.choose(&graze, 40, 0).unwrap();
        assert_eq!(head.pick.entry, 1);
        assert!((head.pick.fit - (0.45 + AGREE)).abs() < 1e-6);
        // Disagreement reorders but sends nothing to the text-only rollout.
        let sit = lib.choose(&query("a dog sits down"), 40, 0).unwrap();
        assert_eq!((sit.pick.entry, sit.pick.similarity), (0, 0.85));
        assert!(sit.pick.score < sit.pick.fit);
    }
}
