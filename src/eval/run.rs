//! Whole evaluations as `omg eval` runs them, for library users too: the protocols, the systems
//! (built-in ones and further checkpoints), every row, and the report; and the semantic suite
//! with its calibration on real motion.

use std::path::Path;
use std::time::Instant;

use crate::data::split::Split;
use crate::data::store::{Dataset, DomainKind};
use crate::error::{Error, Result};
use crate::generate::checkpoint::Checkpoint;
use crate::io::atomic::write_atomic;

use super::composed;
use super::evaluator::Evaluator;
use super::joins;
use super::protocol::{self, Settings, System};
use super::report::Report;
use super::semantics::sequences::{self, SequenceOutcome, Variety};
use super::semantics::{self, calibration, Outcome};
use super::sources::Sources;
use super::Embed;

/// A system `omg eval --systems` can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SystemKind {
    /// The real motion of the protocol's prompts.
    Real,
    /// Nearest-neighbour retrieval of animal training motion by caption.
    Retrieval,
    /// The library's human motion before translation (a diagnostic).
    HumanSource,
    /// The model as `omg generate` runs it.
    Full,
    /// The model with its human library cut to the training clips, so that no prompt's own
    /// human test clip can be its source.
    FullTrainHumans,
    /// The model without the foot-skate cleanup.
    FullRaw,
    /// The model's text-only rollout.
    TextOnly,
}

impl SystemKind {
    /// Every system, in the default order.
    pub const ALL: [SystemKind; 7] = [
        SystemKind::Real,
        SystemKind::Retrieval,
        SystemKind::HumanSource,
        SystemKind::Full,
        SystemKind::FullTrainHumans,
        SystemKind::FullRaw,
        SystemKind::TextOnly,
    ];

    /// Its key on the command line and in the JSON report.
    pub fn key(self) -> &'static str {
        match self {
            SystemKind::Real => "real",
            SystemKind::Retrieval => "retrieval",
            SystemKind::HumanSource => "human-source",
            SystemKind::Full => "full",
            SystemKind::FullTrainHumans => "full-train-humans",
            SystemKind::FullRaw => "full-raw",
            SystemKind::TextOnly => "text-only",
        }
    }

    /// The system with `key`, or an error listing the keys.
    pub fn of_key(key: &str) -> Result<SystemKind> {
        SystemKind::ALL
            .into_iter()
            .find(|s| s.key() == key)
            .ok_or_else(|| {
                let keys: Vec<&str> = SystemKind::ALL.iter().map(|s| s.key()).collect();
                Error::Argument(format!(
                    "unknown system {key:?} (expected {})",
                    keys.join(", ")
                ))
            })
    }

    /// The protocol system scoring `checkpoint` this way.
    fn system(self, checkpoint: &Checkpoint) -> System<'_> {
        let model = |name: &str, text_only, clean_feet| System::Model {
            key: self.key().into(),
            name: name.into(),
            checkpoint,
            text_only,
            clean_feet,
        };
        match self {
            SystemKind::Real => System::Real,
            SystemKind::Retrieval => System::Retrieval,
            SystemKind::HumanSource => System::HumanSource(checkpoint),
            SystemKind::Full => model("omg (full model)", false, true),
            SystemKind::FullTrainHumans => {
                model("omg, human library without the test split", false, true)
            }
            SystemKind::FullRaw => model("omg, --no-clean-feet", false, false),
            SystemKind::TextOnly => model("omg, text-only rollout", true, true),
        }
    }
}

/// `checkpoint` loaded again with its human library cut to `dataset`'s human training clips.
fn train_humans_only(checkpoint: &Checkpoint, dataset: &Dataset) -> Result<Checkpoint> {
    let dir = (checkpoint.name != "default").then(|| Path::new(&checkpoint.name));
    let mut ck = Checkpoint::load(dir)?;
    let (index, _) = dataset.domain(DomainKind::Human);
    let test: std::collections::HashSet<&str> = (index.clips.iter())
        .filter(|c| c.split == Split::Test)
        .map(|c| c.name.as_str())
        .collect();
    // Window ids are `human/<clip>/<start>`.
    ck.library.retain(|e| {
        !e.id
            .split('/')
            .nth(1)
            .is_some_and(|clip| test.contains(clip))
    });
    Ok(ck)
}

/// The baseline and ablations of the paper (each `pipelines/train-NAME.toml`), with what they
/// change.
pub const ABLATIONS: [(&str, &str); 4] = [
    ("animal-only", "animal data only, text-only rollout"),
    ("no-ee", "λ5 L_ee = 0"),
    ("no-cons", "λ3 L_cons = 0"),
    ("mlp-head", "MLP latent head"),
];

/// A further checkpoint scored under its own key (an ablation, another seed, a candidate).
pub struct Ablation {
    /// Its key in the report (`no-ee`, or any name).
    pub key: String,
    /// The checkpoint.
    pub checkpoint: Checkpoint,
    /// The optimizer steps it was trained for, when known ([`trained_steps`]).
    pub steps: Option<u64>,
}

impl Ablation {
    /// The checkpoint folder `dir` under `key`.
    pub fn load(key: &str, dir: &Path) -> Result<Ablation> {
        Ok(Ablation {
            key: key.to_string(),
            checkpoint: Checkpoint::load(Some(dir))?,
            steps: trained_steps(dir),
        })
    }
}

/// The optimizer steps a checkpoint folder was trained for, from the `state.json` that
/// `omg train` writes next to it (`None` when it is missing or unreadable).
pub fn trained_steps(dir: &Path) -> Option<u64> {
    let bytes = std::fs::read(dir.join("state.json")).ok()?;
    serde_json::from_slice::<serde_json::Value>(&bytes).ok()?["step"].as_u64()
}

/// What one evaluation scores.
pub struct Plan<'a> {
    /// The dataset (its test split and captions).
    pub dataset: &'a Dataset,
    /// The independent evaluator.
    pub evaluator: &'a Evaluator,
    /// The main checkpoint.
    pub checkpoint: &'a Checkpoint,
    /// The systems scored on it.
    pub systems: &'a [SystemKind],
    /// Further checkpoints.
    pub ablations: &'a [Ablation],
    /// 3 repetitions and at most 64 prompts per protocol (CI) instead of 20 and all.
    pub quick: bool,
    /// The command line, for the report.
    pub command: String,
}

/// The evaluation settings of a full or a quick run.
pub fn settings(quick: bool) -> Settings {
    Settings {
        repetitions: if quick { 3 } else { 20 },
        batch: 32,
        diversity_pairs: 300,
        mm_texts: if quick { 4 } else { 10 },
        mm_seeds: if quick { 3 } else { 5 },
        max_items: if quick { 64 } else { 100_000 },
    }
}

/// Scores every system of `plan` on both protocols; `progress` hears (protocol, system, seconds)
/// after each row.
pub fn evaluate(
    plan: &Plan,
    embed: &mut Embed,
    progress: &mut dyn FnMut(&str, &str, f64),
) -> Result<Report> {
    let start = Instant::now();
    let registry = crate::species::builtin()?;
    let dog = crate::species::find("dog")?;
    let dog_skeleton = dog.skeleton()?;
    let settings = settings(plan.quick);
    let protocols = protocol::protocols(plan.dataset, &registry, settings.max_items, embed)?;
    let sources = Sources::new(plan.dataset, embed)?;
    let main = plan.checkpoint;
    let train_humans = match plan.systems.contains(&SystemKind::FullTrainHumans) {
        true => Some(train_humans_only(main, plan.dataset)?),
        false => None,
    };
    let mut systems: Vec<System> = plan
        .systems
        .iter()
        .map(|s| match (s, &train_humans) {
            (SystemKind::FullTrainHumans, Some(ck)) => s.system(ck),
            _ => s.system(main),
        })
        .collect();
    for a in plan.ablations {
        let mut name = ABLATIONS
            .iter()
            .find(|(k, _)| *k == a.key)
            .map_or_else(|| a.key.clone(), |(k, what)| format!("{k}: {what}"));
        if let Some(n) = a.steps {
            name.push_str(&format!(", {n} steps"));
        }
        let ck = &a.checkpoint;
        if ck.config.seed != main.config.seed {
            name.push_str(&format!(", seed {}", ck.config.seed));
        }
        systems.push(System::Model {
            key: a.key.clone(),
            name,
            checkpoint: ck,
            // A model trained without human data has no human latent to translate.
            text_only: ck.config.model.animal_only,
            // As the main row: what `omg generate` gives by default.
            clean_feet: true,
        });
    }
    let missing = ABLATIONS
        .iter()
        .filter(|(name, _)| !plan.ablations.iter().any(|a| a.key == *name))
        .map(|(name, _)| {
            (
                name.to_string(),
                format!(
                    "no checkpoint given (train it with `omg train --config \
                     pipelines/train-{name}.toml --out runs/{name}`, then pass --ablation \
                     {name}=runs/{name})"
                ),
            )
        })
        .collect();
    let mut tables = Vec::new();
    for p in &protocols {
        let mut rows = Vec::new();
        for s in &systems {
            if matches!(s, System::Real) && p.items.iter().all(|i| i.real.is_none()) {
                continue;
            }
            let t = Instant::now();
            let row = protocol::evaluate(
                s,
                p,
                &sources,
                plan.evaluator,
                (&dog, &dog_skeleton),
                &settings,
            )?;
            progress(&p.name, &row.system, t.elapsed().as_secs_f64());
            rows.push(row);
        }
        tables.push((p.name.clone(), rows));
    }
    // Timelines of out-of-distribution captions, on the model as `omg generate` runs it.
    let ood = protocols.iter().find(|p| p.name == "out-of-distribution");
    let composed = match (plan.systems.contains(&SystemKind::Full), ood) {
        (true, Some(p)) => {
            let t = Instant::now();
            let count = match plan.quick {
                true => composed::QUICK_TIMELINES,
                false => composed::TIMELINES,
            };
            let c = composed::build(p, count, &dog, &registry, embed)?;
            let dog = (&dog, &dog_skeleton);
            let summary = composed::evaluate(main, &c, p, plan.evaluator, dog, &settings)?;
            progress("composed", "full", t.elapsed().as_secs_f64());
            Some(summary)
        }
        _ => None,
    };
    Ok(Report {
        omg_version: env!("CARGO_PKG_VERSION").into(),
        command: plan.command.clone(),
        seconds: start.elapsed().as_secs_f64(),
        checkpoint: format!("{} ({})", main.name, &main.sha256[..12]),
        evaluator: serde_json::to_value(&plan.evaluator.cfg).expect("config serialises"),
        settings,
        items: protocols
            .iter()
            .map(|p| (p.name.clone(), p.items.len()))
            .collect(),
        protocols: tables,
        missing,
        composed,
    })
}

impl Report {
    /// Writes `eval.md`, `eval-prompts.md` ([`super::prompts`]) and `eval.json` into `out`
    /// (created if missing), each atomically.
    pub fn write(&self, out: &Path) -> Result<()> {
        std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
        write_atomic(&out.join("eval.md"), self.markdown().as_bytes())?;
        let prompts = super::prompts::markdown(&self.protocols);
        write_atomic(&out.join("eval-prompts.md"), prompts.as_bytes())?;
        let mut json = serde_json::to_vec_pretty(self).expect("report serialises");
        json.push(b'\n');
        write_atomic(&out.join("eval.json"), &json)
    }
}

/// A finished run of the semantic suite.
pub struct SemanticReport {
    /// Every case × seed.
    pub outcomes: Vec<Outcome>,
    /// Every sequence case × seed.
    pub sequences: Vec<SequenceOutcome>,
    /// The real captures' transition metrics the joins are held to.
    pub real: joins::Real,
    /// Each single case's variety over seeds (empty in the quick suite).
    pub variety: Vec<Variety>,
    /// The checks on real labelled motion, when a dataset was given.
    pub calibration: Option<Vec<calibration::Calibration>>,
    /// Checkpoint name and hash.
    pub checkpoint: String,
    /// The command line.
    pub command: String,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// Runs the semantic suite on `ck` (every case, or [`semantics::quick`]'s with the first seed),
/// and its checks on the real motion of `dataset` when given.
pub fn semantic_suite(
    ck: &Checkpoint,
    quick: bool,
    clean_feet: bool,
    seeds: &[u64],
    dataset: Option<&Dataset>,
    command: String,
    embed: &mut Embed,
) -> Result<SemanticReport> {
    let start = Instant::now();
    let (cases, seeds) = if quick {
        (semantics::quick(), &seeds[..1.min(seeds.len())])
    } else {
        (semantics::CASES.to_vec(), seeds)
    };
    let sequence_cases: Vec<_> = match quick {
        true => sequences::SEQUENCES.iter().step_by(4).copied().collect(),
        false => sequences::SEQUENCES.to_vec(),
    };
    if seeds.is_empty() {
        return Err(Error::Argument(
            "--seeds: expected at least one seed".into(),
        ));
    }
    let outcomes = semantics::run(ck, &cases, seeds, clean_feet, embed)?;
    let real = joins::real(ck, semantics::FPS)?;
    let sequences = sequences::run(ck, &sequence_cases, seeds, real.median_jerk, embed)?;
    let variety = match quick {
        true => Vec::new(),
        false => sequences::variety(ck, &cases, embed)?,
    };
    let calibration = dataset.map(calibration::calibrate).transpose()?;
    Ok(SemanticReport {
        outcomes,
        sequences,
        real,
        variety,
        calibration,
        checkpoint: format!("{} ({})", ck.name, &ck.sha256[..12]),
        command,
        seconds: start.elapsed().as_secs_f64(),
    })
}

impl SemanticReport {
    /// Cases that pass, and all of them.
    pub fn passed(&self) -> (usize, usize) {
        let pass = self.outcomes.iter().filter(|o| o.pass).count();
        (pass, self.outcomes.len())
    }

    /// Writes `semantics.md` and `semantics.json` into `out` (created if missing).
    pub fn write(&self, out: &Path) -> Result<()> {
        let heading = format!(
            "# omg semantic suite\n\n`{}` — omg {}, checkpoint {}, {:.0} s.",
            self.command,
            env!("CARGO_PKG_VERSION"),
            self.checkpoint,
            self.seconds
        );
        std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
        let mut md = semantics::markdown(&self.outcomes, &heading);
        md.push('\n');
        md.push_str(&sequences::markdown(
            &self.sequences,
            &self.real,
            &self.variety,
        ));
        if let Some(c) = &self.calibration {
            md.push_str("\n## The checks on real motion\n\n");
            md.push_str(&calibration::markdown(c));
        }
        write_atomic(&out.join("semantics.md"), md.as_bytes())?;
        let mut json = serde_json::to_vec_pretty(&serde_json::json!({
            "checkpoint": self.checkpoint,
            "pass_rate": semantics::pass_rate(&self.outcomes),
            "outcomes": self.outcomes,
            "sequences": self.sequences,
            "real_joins": self.real,
            "variety": self.variety,
            "calibration": self.calibration,
        }))
        .expect("report serialises");
        json.push(b'\n');
        write_atomic(&out.join("semantics.json"), &json)
    }
}
