//! The semantic suite (`omg eval semantics`): does the motion do what the prompt says?
//!
//! Each case is a prompt, a species and a kinematic check a person would agree with ("sits down"
//! → hips end low; "turns left" → heading changes 45° or more to the left; "waves its right front
//! paw" → that paw rises while the other stays down). Prompts are phrased the way people write
//! them, over many species; every case runs with several seeds at the defaults of `omg generate`
//! (6 s, 30 fps, library source). The report lists every failure with the numbers that decided it.
//!
//! - [`checks`]: the measures and the pass rules.
//! - [`calibration`]: the checks on real labelled motion, to show they measure what they claim.
//! - [`sequences`]: composed prompts judged part by part over time (a held-out slice reported
//!   apart), and the variety of each single case over seeds.

pub mod calibration;
pub mod checks;
pub mod sequences;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::generate::checkpoint::Checkpoint;
use crate::generate::{self, Motion, Request};
use crate::species::{self, Species};

use super::Embed;
use checks::{judge, measure, Expect, Measures, Side};

/// One prompt of the suite.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Case {
    /// The prompt as a user writes it.
    pub prompt: &'static str,
    /// The species to animate.
    pub species: &'static str,
    /// What the motion must show.
    pub expect: Expect,
}

const fn case(prompt: &'static str, species: &'static str, expect: Expect) -> Case {
    Case {
        prompt,
        species,
        expect,
    }
}

use Expect::*;
use Side::{Left, Right};

/// The suite: 48 prompts over 14 species.
pub const CASES: [Case; 48] = [
    case("a dog sits down", "dog", Sit),
    case("a puppy plops down on its rear", "dog", Sit),
    case("the cat sits", "cat", Sit),
    case("a fox sits on the ground", "fox", Sit),
    case("a leopard sits down and stays", "leopard", Sit),
    case("a wolf lies down", "wolf", LieDown),
    case("a dog lies down on the floor", "dog", LieDown),
    case("the cow lies down to rest", "cow", LieDown),
    case("a lion lies down", "lion", LieDown),
    case("a dog turns left while walking", "dog", Turn(Left)),
    case("a horse turns to the right", "horse", Turn(Right)),
    case("the bear turns left", "bear", Turn(Left)),
    case("a fox walks and turns right", "fox", Turn(Right)),
    case("a cat makes a left turn", "cat", Turn(Left)),
    case("a dog walks backwards", "dog", Backwards),
    case("the horse backs up", "horse", Backwards),
    case("a dog walks to the right", "dog", Sideways(Right)),
    case("a pig steps to the left", "pig", Sideways(Left)),
    case("a dog stands still", "dog", StandStill),
    case("the horse stands in place", "horse", StandStill),
    case("a cat stays still", "cat", StandStill),
    case("a deer waits without moving", "deer", StandStill),
    case("a dog walks forward", "dog", Walk),
    case("a bear walks slowly", "bear", Walk),
    case("the cow walks ahead", "cow", Walk),
    case("a tiger strolls along", "tiger", Walk),
    case("a dog runs", "dog", Run),
    case("a horse gallops", "horse", Run),
    case("a wolf runs fast", "wolf", Run),
    case("a tiger sprints forward", "tiger", Run),
    case("a dog jumps", "dog", Jump),
    case("a deer leaps forward", "deer", Jump),
    case("a cat jumps up", "cat", Jump),
    case("a dog begs on its hind legs", "dog", RearUp),
    case("the horse rears up", "horse", RearUp),
    case("a bear stands up on its hind legs", "bear", RearUp),
    case("a dog raises both front paws", "dog", RearUp),
    case("a cat lifts both front paws up", "cat", RearUp),
    case("a dog waves its right front paw", "dog", RaisePaw(Right)),
    case("a bear raises its right paw", "bear", RaisePaw(Right)),
    case("a fox lifts its left front paw", "fox", RaisePaw(Left)),
    case("a cat waves its left paw", "cat", RaisePaw(Left)),
    case("a horse kicks with its left hind leg", "horse", Kick(Left)),
    case("a dog kicks with its right hind leg", "dog", Kick(Right)),
    case("a dog lowers its head", "dog", LowerHead),
    case("the horse bows its head", "horse", LowerHead),
    case("a deer bends down to sniff the ground", "deer", LowerHead),
    case("a goat lowers its head to graze", "goat", LowerHead),
];

/// The cases of the quick suite (CI): every fourth.
pub fn quick() -> Vec<Case> {
    CASES.iter().step_by(4).copied().collect()
}

/// One case run with one seed.
#[derive(Clone, Debug, Serialize)]
pub struct Outcome {
    /// The case.
    pub case: Case,
    /// The seed.
    pub seed: u64,
    /// Whether the check passed.
    pub pass: bool,
    /// The numbers that decided it, with the thresholds.
    pub detail: String,
    /// Where the motion came from (`human <id>`, `animal <id>` or `text-only`).
    pub source: String,
    /// Everything measured.
    pub measures: Measures,
}

/// Clip length of every case, seconds (the `omg generate` default).
pub const SECONDS: f64 = 6.0;

/// Frame rate of every case (the `omg generate` default).
pub const FPS: f64 = 30.0;

/// Generates `prompt` on `species` with `seed` and measures it.
fn generated(
    ck: &Checkpoint,
    registry: &[Species],
    species: &Species,
    prompt: &str,
    seed: u64,
    clean_feet: bool,
    embed: &mut Embed,
) -> Result<(Measures, String)> {
    let g = generate_as_omg(
        ck,
        registry,
        (species, prompt, seed),
        (SECONDS, clean_feet),
        embed,
    )?;
    let source = match g.segments.len() {
        0 => g.source.label(),
        _ => g
            .segments
            .iter()
            .map(|p| p.source.label())
            .collect::<Vec<_>>()
            .join(" + "),
    };
    Ok((measure(&g.skeleton, &g.clip), source))
}

/// `prompt` on `species` with `seed`, `seconds` long at [`FPS`], generated as `omg generate`
/// does (with its foot-skate cleanup when `clean_feet`).
pub(crate) fn generate_as_omg(
    ck: &Checkpoint,
    registry: &[Species],
    (species, prompt, seed): (&Species, &str, u64),
    (seconds, clean_feet): (f64, bool),
    embed: &mut Embed,
) -> Result<generate::Generated> {
    let texts = generate::texts(prompt, species, registry);
    let all = texts.all();
    let embeddings = all
        .iter()
        .map(|t| t.to_string())
        .zip(embed(&all)?)
        .collect();
    let req = Request {
        prompt: prompt.to_string(),
        species: species.clone(),
        seed,
        seconds,
        fps: FPS,
        in_place: false,
        clean_feet,
        motion: Motion::Library,
    };
    generate::generate_texts(ck, &req, &texts, &embeddings)
}

/// The speed (m/s) of `species`' walk with `seed` over `seconds` (cleaned up when
/// `clean_feet`), for [`Expect::Run`]'s check; `None` when `expect` is false.
pub(crate) fn walk_speed(
    ck: &Checkpoint,
    registry: &[Species],
    (species, seed, seconds, clean_feet): (&Species, u64, f64, bool),
    expect: bool,
    embed: &mut Embed,
) -> Result<Option<f64>> {
    if !expect {
        return Ok(None);
    }
    let w = format!("a {} walks forward", species.name);
    let g = generate_as_omg(
        ck,
        registry,
        (species, &w, seed),
        (seconds, clean_feet),
        embed,
    )?;
    Ok(Some(measure(&g.skeleton, &g.clip).speed))
}

/// Runs `cases` with each of `seeds` on `ck` (with `omg generate`'s foot-skate cleanup when
/// `clean_feet`).
pub fn run(
    ck: &Checkpoint,
    cases: &[Case],
    seeds: &[u64],
    clean_feet: bool,
    embed: &mut Embed,
) -> Result<Vec<Outcome>> {
    let registry = species::builtin()?;
    let mut out = Vec::new();
    for c in cases {
        let sp = species::lookup(c.species, &registry)
            .map_err(|e| Error::Argument(format!("semantic case {:?}: {e}", c.prompt)))?;
        for &seed in seeds {
            let (m, source) = generated(ck, &registry, &sp, c.prompt, seed, clean_feet, embed)?;
            let walk = walk_speed(
                ck,
                &registry,
                (&sp, seed, SECONDS, clean_feet),
                c.expect == Run,
                embed,
            )?;
            let (pass, detail) = judge(c.expect, &m, walk);
            out.push(Outcome {
                case: *c,
                seed,
                pass,
                detail,
                source,
                measures: m,
            });
        }
    }
    Ok(out)
}

/// Fraction of `outcomes` that passed.
pub fn pass_rate(outcomes: &[Outcome]) -> f64 {
    outcomes.iter().filter(|o| o.pass).count() as f64 / outcomes.len().max(1) as f64
}

/// The Markdown report: the pass rate overall and per check, then every outcome, failures first.
pub fn markdown(outcomes: &[Outcome], heading: &str) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let passed = outcomes.iter().filter(|o| o.pass).count();
    let _ = writeln!(s, "{heading}\n");
    let _ = writeln!(
        s,
        "**{passed} of {} pass ({:.0} %).** {} s at {} fps per clip, the library source as `omg generate` uses it.\n",
        outcomes.len(),
        100.0 * pass_rate(outcomes),
        SECONDS,
        FPS
    );
    let mut kinds: Vec<String> = Vec::new();
    for o in outcomes {
        let k = o.case.expect.name();
        if !kinds.contains(&k) {
            kinds.push(k);
        }
    }
    let _ = writeln!(s, "| check | pass | of |\n|---|---:|---:|");
    for k in &kinds {
        let of: Vec<&Outcome> = outcomes
            .iter()
            .filter(|o| &o.case.expect.name() == k)
            .collect();
        let p = of.iter().filter(|o| o.pass).count();
        let _ = writeln!(s, "| {k} | {p} | {} |", of.len());
    }
    let _ = writeln!(
        s,
        "\n| prompt | species | seed | check | verdict | measured | source |\n|---|---|---:|---|---|---|---|"
    );
    let mut sorted: Vec<&Outcome> = outcomes.iter().collect();
    sorted.sort_by_key(|o| o.pass);
    for o in sorted {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            o.case.prompt,
            o.case.species,
            o.seed,
            o.case.expect.name(),
            if o.pass { "pass" } else { "**fail**" },
            o.detail,
            o.source
        );
    }
    s
}
