//! The semantic suite's composed prompts and its variety check.
//!
//! - **Sequences and changes of posture**: each case is a prompt whose parts must happen in
//!   order, each judged by the suite's own checks ([`super::checks`]) on its span of the clip
//!   ("the first half walks, the whole clip starts standing and ends seated"). Cases marked
//!   `held_out` are never looked at while generation is changed: they are reported apart, as a
//!   measure of prompts generation was not tuned on.
//! - **Variety**: each single-action case generated with six seeds; how many of them differ from
//!   every other kept take by at least [`DISTINCT`] metres RMS in root-relative joint positions
//!   (the bar: five of six).

use glam::DVec3;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::generate::checkpoint::Checkpoint;
use crate::motion::{fk, Clip, Skeleton};
use crate::species;

use super::checks::{judge, measure, Expect, Side};
use super::{generate_as_omg, walk_speed, Case, Embed, FPS};
use crate::eval::joins::{self, Real, Transition};

/// Clip length of a sequence case, seconds (more than a single case: several things happen).
pub const SECONDS: f64 = 8.0;

/// RMS difference (metres) of root-relative joint positions over which two takes differ.
pub const DISTINCT: f64 = 0.02;

/// Seeds of the variety check.
pub const VARIETY_SEEDS: u64 = 6;

/// One part of a sequence case: what must hold over a span of the clip.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Part {
    /// The check.
    pub expect: Expect,
    /// Start of its span, a fraction of the clip.
    pub from: f64,
    /// End of its span, a fraction of the clip.
    pub to: f64,
}

/// A composed prompt and what must happen, in order.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Sequence {
    /// The prompt as a user writes it.
    pub prompt: &'static str,
    /// The species.
    pub species: &'static str,
    /// The parts, each on its span.
    pub parts: &'static [Part],
    /// Never tuned on: reported apart.
    pub held_out: bool,
}

const fn part(expect: Expect, from: f64, to: f64) -> Part {
    Part { expect, from, to }
}

use Expect::*;

/// The sequence cases: twelve tuned on, ten held out.
pub const SEQUENCES: [Sequence; 22] = [
    seq(
        "a dog walks forward, then sits down",
        "dog",
        &[part(Walk, 0.0, 0.45), part(SitDown, 0.0, 1.0)],
        false,
    ),
    seq("a dog sits down", "dog", &[part(SitDown, 0.0, 1.0)], false),
    seq(
        "a wolf lies down",
        "wolf",
        &[part(LieDownFromStanding, 0.0, 1.0)],
        false,
    ),
    seq("a dog stands up", "dog", &[part(StandUp, 0.0, 1.0)], false),
    seq(
        "a horse trots, then lies down",
        "horse",
        &[part(Walk, 0.0, 0.45), part(LieDownFromStanding, 0.0, 1.0)],
        false,
    ),
    seq(
        "a fox walks, then turns left",
        "fox",
        &[part(Walk, 0.0, 0.45), part(Turn(Side::Left), 0.5, 1.0)],
        false,
    ),
    seq(
        "a dog jumps twice",
        "dog",
        &[part(Jump, 0.0, 0.5), part(Jump, 0.5, 1.0)],
        false,
    ),
    seq(
        "a cat sits down, then stands up",
        "cat",
        &[part(SitDown, 0.0, 0.5), part(StandUp, 0.5, 1.0)],
        false,
    ),
    seq(
        "a dog lies down # 0 # 4; stands up # 4 # 8",
        "dog",
        &[part(LieDownFromStanding, 0.0, 0.5), part(StandUp, 0.5, 1.0)],
        false,
    ),
    seq(
        "a bear walks forward, then stands still",
        "bear",
        &[part(Walk, 0.0, 0.45), part(StandStill, 0.6, 1.0)],
        false,
    ),
    seq(
        "a dog runs in a circle",
        "dog",
        &[part(Circle, 0.0, 1.0)],
        false,
    ),
    seq(
        "a horse trots in a circle, then stands still",
        "horse",
        &[part(Circle, 0.0, 0.5), part(StandStill, 0.6, 1.0)],
        false,
    ),
    seq(
        "the goat walks ahead and then lies down",
        "goat",
        &[part(Walk, 0.0, 0.45), part(LieDownFromStanding, 0.0, 1.0)],
        true,
    ),
    seq(
        "a leopard sits down, then gets up and walks",
        "leopard",
        &[
            part(SitDown, 0.0, 0.33),
            part(StandUp, 0.33, 0.67),
            part(Walk, 0.7, 1.0),
        ],
        true,
    ),
    seq(
        "a wolf runs, then turns right",
        "wolf",
        &[part(Walk, 0.0, 0.45), part(Turn(Side::Right), 0.5, 1.0)],
        true,
    ),
    seq(
        "a pig jumps three times",
        "pig",
        &[
            part(Jump, 0.0, 0.33),
            part(Jump, 0.33, 0.67),
            part(Jump, 0.67, 1.0),
        ],
        true,
    ),
    seq(
        "after walking backwards, a deer sits down",
        "deer",
        &[part(Backwards, 0.0, 0.5), part(SitDown, 0.5, 1.0)],
        true,
    ),
    seq(
        "a tiger lies down; then it stands up",
        "tiger",
        &[part(LieDownFromStanding, 0.0, 0.5), part(StandUp, 0.5, 1.0)],
        true,
    ),
    seq(
        "a cat walks in a circle",
        "cat",
        &[part(Circle, 0.0, 1.0)],
        true,
    ),
    seq(
        "the wolf trots around in a circle to the left, then sits down",
        "wolf",
        &[part(Circle, 0.0, 0.5), part(SitDown, 0.5, 1.0)],
        true,
    ),
    seq(
        "a deer gallops in circles",
        "deer",
        &[part(Circle, 0.0, 0.5), part(Circle, 0.5, 1.0)],
        true,
    ),
    seq(
        "the pig trots in a circle clockwise, then lies down",
        "pig",
        &[part(Circle, 0.0, 0.5), part(LieDownFromStanding, 0.5, 1.0)],
        true,
    ),
];

const fn seq(
    prompt: &'static str,
    species: &'static str,
    parts: &'static [Part],
    held_out: bool,
) -> Sequence {
    Sequence {
        prompt,
        species,
        parts,
        held_out,
    }
}

/// One sequence case run with one seed.
#[derive(Clone, Debug, Serialize)]
pub struct SequenceOutcome {
    /// The case.
    pub case: Sequence,
    /// The seed.
    pub seed: u64,
    /// Whether every part passed.
    pub pass: bool,
    /// Each part's verdict and numbers.
    pub parts: Vec<(bool, String)>,
    /// The steps the clip was made of (`change captured …`).
    pub steps: String,
    /// The transition metrics at each join between steps.
    pub joins: Vec<Transition>,
}

/// One single-action case's variety over [`VARIETY_SEEDS`] seeds.
#[derive(Clone, Debug, Serialize)]
pub struct Variety {
    /// The prompt.
    pub prompt: &'static str,
    /// The species.
    pub species: &'static str,
    /// Takes that differ from every other kept take by [`DISTINCT`] or more.
    pub distinct: usize,
    /// Smallest RMS difference (metres) between two seeds' takes.
    pub closest: f64,
    /// Takes that pass the case's check.
    pub passing: usize,
}

/// Frames `from..to` (fractions) of `clip` as a clip of their own.
fn span(clip: &Clip, from: f64, to: f64) -> Clip {
    let n = clip.frames() as f64;
    clip.frames_in((from * n).round() as usize..(to * n).round() as usize)
}

/// Runs the sequence `cases` with each of `seeds` on `ck`; `level` is the real captures' median
/// jerk ([`joins::Real`]), for the joins' Area Under Jerk.
pub fn run(
    ck: &Checkpoint,
    cases: &[Sequence],
    seeds: &[u64],
    level: f64,
    embed: &mut Embed,
) -> Result<Vec<SequenceOutcome>> {
    let registry = species::builtin()?;
    let mut out = Vec::new();
    for c in cases {
        let sp = species::lookup(c.species, &registry)
            .map_err(|e| Error::Argument(format!("sequence case {:?}: {e}", c.prompt)))?;
        for &seed in seeds {
            let g = generate_as_omg(ck, &registry, (&sp, c.prompt, seed), (SECONDS, true), embed)?;
            let runs = c.parts.iter().any(|p| p.expect == Run);
            let walk = walk_speed(ck, &registry, (&sp, seed, SECONDS, true), runs, embed)?;
            let mut parts = Vec::new();
            for p in c.parts {
                let m = measure(&g.skeleton, &span(&g.clip, p.from, p.to));
                parts.push(judge(p.expect, &m, walk));
            }
            let steps = g
                .segments
                .iter()
                .map(|s| format!("{} {}", s.step, s.source.label()))
                .collect::<Vec<_>>()
                .join(" + ");
            let j = joins::jerk(&g.skeleton, &g.clip);
            let joins = g
                .segments
                .iter()
                .skip(1)
                .map(|s| joins::around(&g.skeleton, &g.clip, &j, s.start_frame, level))
                .collect::<Result<Vec<_>>>()?;
            out.push(SequenceOutcome {
                case: *c,
                seed,
                pass: parts.iter().all(|p| p.0),
                parts,
                steps,
                joins,
            });
        }
    }
    Ok(out)
}

/// Root-relative joint positions of `clip` on `skeleton`, frame-major.
fn relative(skeleton: &Skeleton, clip: &Clip) -> Vec<DVec3> {
    let j = skeleton.len();
    let mut p = fk::positions(skeleton, clip);
    for f in 0..clip.frames() {
        let root = p[f * j];
        for q in &mut p[f * j..(f + 1) * j] {
            *q -= root;
        }
    }
    p
}

/// RMS distance (metres) between two equally long position sets.
fn rms(a: &[DVec3], b: &[DVec3]) -> f64 {
    let n = a.len().min(b.len()).max(1);
    (a.iter()
        .zip(b)
        .map(|(x, y)| x.distance_squared(*y))
        .sum::<f64>()
        / n as f64)
        .sqrt()
}

/// The variety of each of `cases` over seeds `0..VARIETY_SEEDS` on `ck`.
pub fn variety(ck: &Checkpoint, cases: &[Case], embed: &mut Embed) -> Result<Vec<Variety>> {
    let registry = species::builtin()?;
    let mut out = Vec::new();
    for c in cases {
        let sp = species::lookup(c.species, &registry)
            .map_err(|e| Error::Argument(format!("semantic case {:?}: {e}", c.prompt)))?;
        let mut takes = Vec::new();
        let mut passing = 0;
        for seed in 0..VARIETY_SEEDS {
            let g = generate_as_omg(
                ck,
                &registry,
                (&sp, c.prompt, seed),
                (super::SECONDS, true),
                embed,
            )?;
            let runs = c.expect == Run;
            let walk = walk_speed(
                ck,
                &registry,
                (&sp, seed, super::SECONDS, true),
                runs,
                embed,
            )?;
            passing += usize::from(judge(c.expect, &measure(&g.skeleton, &g.clip), walk).0);
            takes.push(relative(&g.skeleton, &g.clip));
        }
        let mut kept: Vec<&Vec<DVec3>> = Vec::new();
        let mut closest = f64::INFINITY;
        for (i, t) in takes.iter().enumerate() {
            for u in &takes[..i] {
                closest = closest.min(rms(t, u));
            }
            if kept.iter().all(|k| rms(t, k) >= DISTINCT) {
                kept.push(t);
            }
        }
        out.push(Variety {
            prompt: c.prompt,
            species: c.species,
            distinct: kept.len(),
            closest,
            passing,
        });
    }
    Ok(out)
}

/// The Markdown of the sequence outcomes (tuned and held-out apart), their joins against the
/// `real` captures, and the variety rows.
pub fn markdown(sequences: &[SequenceOutcome], real: &Real, variety: &[Variety]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "## Sequences and changes of posture\n");
    for (held, title) in [(false, "tuned on"), (true, "held out (never tuned on)")] {
        let of: Vec<&SequenceOutcome> = sequences
            .iter()
            .filter(|o| o.case.held_out == held)
            .collect();
        let pass = of.iter().filter(|o| o.pass).count();
        let _ = writeln!(s, "- {title}: **{pass} of {} pass**", of.len());
    }
    let _ = writeln!(
        s,
        "\n### Joins\n\n±{} s around each join, against {} windows of the real dog captures at {FPS} fps \
         (body heights; real median per-frame jerk {:.1} h/s³).\n\n\
         | cases | joins | Peak Jerk within real p95 ({:.0} h/s³) | mean | Area Under Jerk within real p95 ({:.1} h/s²) | mean | skate within real p95 ({:.3} h/s) | mean |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|",
        joins::WINDOW,
        real.windows,
        real.median_jerk,
        real.p95.peak_jerk,
        real.p95.area_under_jerk,
        real.p95.skate
    );
    for (held, title) in [(false, "tuned on"), (true, "held out")] {
        let joins: Vec<&Transition> = sequences
            .iter()
            .filter(|o| o.case.held_out == held)
            .flat_map(|o| &o.joins)
            .collect();
        let within = |k: usize| joins.iter().filter(|t| t.within(real)[k]).count();
        let mean = |f: fn(&Transition) -> f64| {
            joins.iter().map(|t| f(t)).sum::<f64>() / joins.len().max(1) as f64
        };
        let _ = writeln!(
            s,
            "| {title} | {} | {} | {:.0} | {} | {:.1} | {} | {:.3} |",
            joins.len(),
            within(0),
            mean(|t| t.peak_jerk),
            within(1),
            mean(|t| t.area_under_jerk),
            within(2),
            mean(|t| t.skate)
        );
    }
    let _ = writeln!(
        s,
        "\n{SECONDS} s at {FPS} fps per clip. Each part is judged on its span of the clip.\n\n| prompt | species | seed | verdict | parts | steps |\n|---|---|---:|---|---|---|"
    );
    let mut sorted: Vec<&SequenceOutcome> = sequences.iter().collect();
    sorted.sort_by_key(|o| (o.pass, o.case.held_out));
    for o in sorted {
        let parts = o
            .case
            .parts
            .iter()
            .zip(&o.parts)
            .map(|(p, (ok, d))| {
                let v = if *ok { "pass" } else { "**fail**" };
                format!("{} {:.2}–{:.2}: {v}, {d}", p.expect.name(), p.from, p.to)
            })
            .collect::<Vec<_>>()
            .join("; ");
        let held = if o.case.held_out { " (held out)" } else { "" };
        let _ = writeln!(
            s,
            "| {}{held} | {} | {} | {} | {parts} | {} |",
            o.case.prompt.replace('#', "\\#"),
            o.case.species,
            o.seed,
            if o.pass { "pass" } else { "**fail**" },
            o.steps
        );
    }
    if !variety.is_empty() {
        let five = variety.iter().filter(|v| v.distinct >= 5).count();
        let all = variety
            .iter()
            .filter(|v| v.passing as u64 == VARIETY_SEEDS)
            .count();
        let _ = writeln!(
            s,
            "\n## Variety\n\n**{five} of {} prompts have at least 5 of {VARIETY_SEEDS} seeds that differ** (each kept take ≥ {DISTINCT} m RMS in root-relative joint positions from every other kept one); **{all} pass their check with every seed**.\n\n| prompt | species | distinct takes | closest pair (m RMS) | seeds passing |\n|---|---|---:|---:|---:|",
            variety.len()
        );
        let mut sorted: Vec<&Variety> = variety.iter().collect();
        sorted.sort_by_key(|v| v.distinct);
        for v in sorted {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.3} | {} |",
                v.prompt, v.species, v.distinct, v.closest, v.passing
            );
        }
    }
    s
}
