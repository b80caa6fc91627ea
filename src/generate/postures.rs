//! The captured animal frames as a database of postures: every frame of every captured clip of
//! the animal library labelled standing, seated or lying (or between), and the places where a
//! capture goes from one posture to another or holds one. A transition prompt ("sits down") is
//! played from such a place, so it starts in the posture before and ends in the new one.
//!
//! Labels come from two heights measured after forward kinematics on the library's skeleton:
//! the hips over the floor ÷ the standing height, and the chest ÷ its rest height. The bars
//! are generation's own ([`BARS`]); the semantic suite judges with its own.

use glam::DVec3;

use crate::data::canonical;
use crate::error::Result;
use crate::motion::{fk, Clip, Skeleton};
use crate::rng::Rng;
use crate::species::shoulder_height;
use crate::text::posture::Posture;

use super::library::Library;

/// Heights (÷ their rest heights) that label a frame's posture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bars {
    /// Standing: hips and chest both at least this high.
    pub standing: f64,
    /// Seated or lying: hips at most this high.
    pub low_hips: f64,
    /// Seated: chest at least this high (with low hips).
    pub seated_chest: f64,
    /// Seated: chest at most this high (higher is begging, up on the hind legs).
    pub begging_chest: f64,
    /// Lying: chest at most this high (with low hips).
    pub lying_chest: f64,
}

/// The bars generation labels captured frames with.
pub const BARS: Bars = Bars {
    standing: 0.75,
    low_hips: 0.6,
    seated_chest: 0.45,
    begging_chest: 0.9,
    lying_chest: 0.4,
};

/// Shortest run of one posture that counts (20 fps frames: 0.5 s).
pub const MIN_RUN: usize = 10;

/// Longest time between leaving one posture and arriving in the next that counts as one
/// change (20 fps frames: 3 s).
pub const MAX_CHANGE: usize = 60;

/// How many of the best places a seed picks among (then mirrored, then from seeded starts).
pub const TOP_K: usize = 4;

/// One captured clip of the database.
#[derive(Clone, Debug)]
struct Capture {
    id: String,
    row: usize,
    /// Each frame's posture, `None` between postures.
    labels: Vec<Option<Posture>>,
}

/// A run of frames of one posture within a capture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Run {
    posture: Option<Posture>,
    start: usize,
    len: usize,
}

/// The posture database of an animal library.
#[derive(Clone, Debug, Default)]
pub struct Postures {
    captures: Vec<Capture>,
}

/// A span of captured frames chosen for a segment.
#[derive(Clone, Debug, PartialEq)]
pub struct Span {
    /// The capture's id.
    pub id: String,
    /// First row of the library's captured motion table.
    pub row: usize,
    /// First frame within the capture (20 fps).
    pub start: usize,
    /// Frames (20 fps) available from `start`, at most those asked for.
    pub frames: usize,
    /// Frame (from `start`) where the new posture is reached, for a change.
    pub arrives: Option<usize>,
    /// Used mirrored left to right.
    pub mirrored: bool,
}

impl Postures {
    /// The database of `library`'s captured motion on `skeleton` (the library's own animal).
    pub fn of(library: &Library, skeleton: &Skeleton) -> Result<Postures> {
        let h = canonical::standing_height(skeleton);
        let s = shoulder_height(skeleton).max(1e-3);
        let chest = skeleton.roles().map_or(0, |r| r.primal[6].0);
        let mut captures = Vec::new();
        for (id, row, frames) in library.captured_clips() {
            let clip = library.captured_rows(row, frames, skeleton)?;
            let labels = labels(skeleton, &clip, h, s, chest);
            captures.push(Capture { id, row, labels });
        }
        Ok(Postures { captures })
    }

    /// Frames of each posture over the database: (standing, seated, lying, between).
    pub fn counts(&self) -> [usize; 4] {
        let mut out = [0; 4];
        for l in self.captures.iter().flat_map(|c| &c.labels) {
            out[match l {
                Some(Posture::Standing) => 0,
                Some(Posture::Seated) => 1,
                Some(Posture::Lying) => 2,
                None => 3,
            }] += 1;
        }
        out
    }

    /// The span for a change from `from` to `to` lasting `frames` (20 fps), of which about
    /// `lead` come before the body leaves `from`, ending no later than the capture stays in
    /// `to`; `seed` picks among the places the captures make that change (those that fill the
    /// most of `frames` first, then the quickest). `None` when no capture makes it.
    pub fn change(
        &self,
        from: Posture,
        to: Posture,
        frames: usize,
        lead: usize,
        seed: u64,
    ) -> Option<Span> {
        // (capture, leave, arrive, room, end of the new posture)
        let mut places: Vec<(usize, usize, usize, usize, usize)> = Vec::new();
        for (c, cap) in self.captures.iter().enumerate() {
            let runs = runs(&cap.labels);
            for (i, r) in runs.iter().enumerate() {
                if r.posture != Some(from) || r.len < MIN_RUN {
                    continue;
                }
                let leave = r.start + r.len;
                let next = runs[i + 1..]
                    .iter()
                    .find(|n| n.posture.is_some() && n.len >= MIN_RUN);
                if let Some(n) = next.filter(|n| n.posture == Some(to)) {
                    if n.start - leave <= MAX_CHANGE {
                        // Frames it can play, up to the end of the new posture's run.
                        let room = (r.len.min(lead) + n.start - leave + n.len).min(frames);
                        places.push((c, leave, n.start, room, n.start + n.len));
                    }
                }
            }
        }
        // Places that fill the segment first, then the quickest changes.
        places.sort_by_key(|&(c, leave, arrive, room, _)| (usize::MAX - room, arrive - leave, c));
        let (k, mirrored, start_seed) = pick(places.len(), seed)?;
        let (c, leave, arrive, _, settled) = places[k];
        let cap = &self.captures[c];
        let before = runs(&cap.labels)
            .into_iter()
            .find(|r| r.start + r.len == leave)
            .map_or(0, |r| r.len);
        let mut lead = lead.min(before);
        if let Some(s) = start_seed {
            lead = Rng(s).below(lead + 1).max(lead / 2);
        }
        let start = leave - lead;
        // Never past the new posture's run: the capture may get up again after it.
        let available = settled - start;
        Some(Span {
            id: cap.id.clone(),
            row: cap.row,
            start,
            frames: frames.min(available),
            arrives: Some(arrive - start),
            mirrored,
        })
    }

    /// The span for holding `posture` for `frames` (20 fps): the longest runs first, `seed`
    /// picking among them. `None` when no capture holds it for [`MIN_RUN`] frames.
    pub fn hold(&self, posture: Posture, frames: usize, seed: u64) -> Option<Span> {
        let mut places: Vec<(usize, Run)> = self
            .captures
            .iter()
            .enumerate()
            .flat_map(|(c, cap)| runs(&cap.labels).into_iter().map(move |r| (c, r)))
            .filter(|(_, r)| r.posture == Some(posture) && r.len >= MIN_RUN)
            .collect();
        places.sort_by_key(|&(c, r)| (usize::MAX - r.len.min(frames), c, r.start));
        let (k, mirrored, start_seed) = pick(places.len(), seed)?;
        let (c, r) = places[k];
        let slack = r.len.saturating_sub(frames);
        let offset = start_seed.map_or(0, |s| Rng(s).below(slack + 1));
        let cap = &self.captures[c];
        Some(Span {
            id: cap.id.clone(),
            row: cap.row,
            start: r.start + offset,
            frames: frames.min(r.len - offset),
            arrives: None,
            mirrored,
        })
    }
}

/// (place index, mirrored, a seed for the start within it) for `seed` over `n` ranked places:
/// seeds 0..k take the k best in order, the next k the same mirrored, later seeds a seeded
/// place and start.
fn pick(n: usize, seed: u64) -> Option<(usize, bool, Option<u64>)> {
    if n == 0 {
        return None;
    }
    let k = n.min(TOP_K) as u64;
    Some(match seed {
        s if s < 2 * k => ((s % k) as usize, s >= k, None),
        s => {
            let mut rng = Rng(s);
            (rng.below(n), rng.below(2) == 1, Some(s))
        }
    })
}

/// The posture of frame `frame` of `clip` on `skeleton` (by [`BARS`]).
pub fn at(skeleton: &Skeleton, clip: &Clip, frame: usize) -> Option<Posture> {
    let chest = skeleton.roles().map_or(0, |r| r.primal[6].0);
    let mut pose = Vec::new();
    fk::pose_world(
        skeleton,
        clip,
        frame.min(clip.frames().saturating_sub(1)),
        &mut pose,
    );
    let h = canonical::standing_height(skeleton);
    let s = shoulder_height(skeleton).max(1e-3);
    label(
        pose[0].translation.y / h,
        pose[chest].translation.y / s,
        &BARS,
    )
}

/// Each frame's posture on `clip` (`h` standing height, `s` shoulder height, `chest` joint).
fn labels(skeleton: &Skeleton, clip: &Clip, h: f64, s: f64, chest: usize) -> Vec<Option<Posture>> {
    let joints = skeleton.len();
    let positions: Vec<DVec3> = fk::positions(skeleton, clip);
    (0..clip.frames())
        .map(|f| {
            let p = &positions[f * joints..(f + 1) * joints];
            label(p[0].y / h, p[chest].y / s, &BARS)
        })
        .collect()
}

/// The posture of hips at `hips` and chest at `chest` (÷ their rest heights) by `bars`.
pub fn label(hips: f64, chest: f64, bars: &Bars) -> Option<Posture> {
    if hips >= bars.standing && chest >= bars.standing {
        Some(Posture::Standing)
    } else if hips <= bars.low_hips && (bars.seated_chest..=bars.begging_chest).contains(&chest) {
        Some(Posture::Seated)
    } else if hips <= bars.low_hips && chest <= bars.lying_chest {
        Some(Posture::Lying)
    } else {
        None
    }
}

/// `labels` as runs of one posture (or of frames between postures).
fn runs(labels: &[Option<Posture>]) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    for (f, &l) in labels.iter().enumerate() {
        match out.last_mut() {
            Some(r) if r.posture == l => r.len += 1,
            _ => out.push(Run {
                posture: l,
                start: f,
                len: 1,
            }),
        }
    }
    // Flicker (a run under a quarter second) belongs to the run before it.
    for i in 1..out.len() {
        if out[i].len < 5 {
            out[i].posture = out[i - 1].posture;
        }
    }
    let mut merged: Vec<Run> = Vec::new();
    for r in out {
        match merged.last_mut() {
            Some(m) if m.posture == r.posture => m.len += r.len,
            _ => merged.push(r),
        }
    }
    merged
}

#[cfg(test)]
mod tests {
    use super::*;
    use Posture::*;

    #[test]
    #[ignore = "prints the shipped checkpoint's posture runs"]
    fn print_the_shipped_postures() {
        let ck = crate::generate::checkpoint::Checkpoint::load(None).expect("checkpoint");
        let db = ck.postures();
        println!("counts {:?}", db.counts());
        for c in &db.captures {
            let r: Vec<String> = runs(&c.labels)
                .iter()
                .map(|r| {
                    format!(
                        "{}:{}+{}",
                        r.posture.map_or("-", |p| p.name()),
                        r.start,
                        r.len
                    )
                })
                .collect();
            println!("{} {}", c.id, r.join(" "));
        }
        let skeleton = &ck.animal.skeleton;
        let h = canonical::standing_height(skeleton);
        let s = shoulder_height(skeleton);
        let chest = skeleton.roles().map_or(0, |r| r.primal[6].0);
        let head = skeleton.roles().map_or(0, |r| r.primal[3].0);
        let hh = canonical::rest_height(skeleton, crate::motion::skeleton::JointId(head));
        for (id, row, frames) in ck.animal_library.captured_clips() {
            if ![
                "D1_003",
                "D1_005",
                "D1_006_KAN01_001",
                "D1_013",
                "D1_ex02",
                "D1_045",
                "D1_001",
            ]
            .iter()
            .any(|k| id.contains(k))
            {
                continue;
            }
            let clip = ck
                .animal_library
                .captured_rows(row, frames, skeleton)
                .expect("clip");
            let p = fk::positions(skeleton, &clip);
            let j = skeleton.len();
            let v: Vec<String> = (0..clip.frames())
                .step_by(20)
                .map(|f| {
                    format!(
                        "{:.2}/{:.2}/{:.2}",
                        p[f * j].y / h,
                        p[f * j + chest].y / s,
                        p[f * j + head].y / hh
                    )
                })
                .collect();
            println!("{id}: {}", v.join(" "));
        }
    }

    fn db(labels: Vec<Option<Posture>>) -> Postures {
        Postures {
            captures: vec![Capture {
                id: "animal/test".into(),
                row: 100,
                labels,
            }],
        }
    }

    fn frames(parts: &[(Option<Posture>, usize)]) -> Vec<Option<Posture>> {
        parts
            .iter()
            .flat_map(|&(p, n)| std::iter::repeat_n(p, n))
            .collect()
    }

    #[test]
    fn labels_follow_the_two_heights() {
        assert_eq!(label(0.95, 0.97, &BARS), Some(Standing));
        // The dog captures: seated hips 0.14–0.35 with the chest at 0.55–0.73, lying hips
        // 0.33–0.42 with the chest at 0.2–0.3.
        assert_eq!(label(0.15, 0.59, &BARS), Some(Seated));
        assert_eq!(label(0.38, 0.22, &BARS), Some(Lying));
        assert_eq!(label(0.3, 1.1, &BARS), None, "begging");
        assert_eq!(label(0.68, 0.9, &BARS), None);
    }

    #[test]
    fn a_change_starts_before_the_body_leaves_and_ends_arrived() {
        let d = db(frames(&[
            (Some(Standing), 40),
            (None, 12),
            (Some(Seated), 80),
        ]));
        let s = d.change(Standing, Seated, 60, 20, 0).expect("a change");
        assert_eq!((s.start, s.frames, s.arrives), (20, 60, Some(32)));
        // A long change ends where the seated run ends.
        let s = d.change(Standing, Seated, 200, 20, 0).expect("a change");
        assert_eq!((s.start, s.frames), (20, 112));
        assert!(d.change(Seated, Standing, 60, 20, 0).is_none());
        assert!(d.change(Standing, Lying, 60, 20, 0).is_none());
        // Flicker shorter than a quarter second does not break the seated run.
        let flicker = db(frames(&[
            (Some(Standing), 30),
            (None, 10),
            (Some(Seated), 30),
            (Some(Standing), 3),
            (Some(Seated), 30),
        ]));
        assert!(flicker.change(Standing, Seated, 40, 10, 0).is_some());
        assert_eq!(flicker.hold(Seated, 90, 0).map(|s| s.start), Some(40));
    }

    #[test]
    fn seeds_pick_other_places_and_mirror() {
        let d = db(frames(&[
            (Some(Standing), 40),
            (None, 10),
            (Some(Seated), 60),
            (Some(Standing), 40),
            (None, 20),
            (Some(Seated), 60),
        ]));
        let a = d.change(Standing, Seated, 40, 10, 0).expect("first");
        let b = d.change(Standing, Seated, 40, 10, 1).expect("second");
        let c = d.change(Standing, Seated, 40, 10, 2).expect("mirrored");
        assert_ne!(a.start, b.start);
        assert!(!a.mirrored && !b.mirrored && c.mirrored);
        assert_eq!(c.start, a.start);
    }
}
