//! `omg eval`: score the shipped checkpoint and baselines with the independent evaluator, and
//! `omg eval train-evaluator` to train that evaluator.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};

use omg::data::store;
use omg::eval::evaluator::{Evaluator, EvaluatorConfig};
use omg::eval::protocol::{self, Settings, System};
use omg::eval::report::Report;
use omg::eval::sources::Sources;
use omg::generate::checkpoint::Checkpoint;
use omg::io::atomic::write_atomic;
use omg::text::cache::{self as text_cache, CachedEncoder};
use omg::text::encoder::{self, TextEncoder};

/// Arguments of `omg eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(subcommand)]
    command: Option<EvalCommand>,
    /// The checkpoint to score (default: the shipped one, built in).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// The dataset (built by `omg data build`).
    #[arg(long, default_value = "data/omg")]
    data: PathBuf,
    /// The evaluator folder (written by `omg eval train-evaluator`).
    #[arg(long, default_value = "models/evaluator")]
    evaluator: PathBuf,
    /// Systems, comma-separated: real, retrieval, human-source (the library's human motion
    /// before translation, a diagnostic), full (as `omg generate` runs), full-raw (without the
    /// foot-skate cleanup), text-only.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "real,retrieval,human-source,full,full-raw,text-only"
    )]
    systems: Vec<String>,
    /// A further checkpoint to score as NAME=DIR (animal-only, no-ee, no-cons, mlp-head, or
    /// any name; one trained with `animal_only` is scored by its text-only rollout). Repeatable.
    #[arg(long, value_name = "NAME=DIR")]
    ablation: Vec<String>,
    /// A smaller evaluation for CI: 3 repetitions, at most 64 prompts per protocol.
    #[arg(long)]
    quick: bool,
    /// The text model folder (default: OMG_TEXT_MODEL, then where scripts/setup.sh installs it).
    #[arg(long)]
    text_model: Option<PathBuf>,
    /// Folder for eval.md and eval.json.
    #[arg(long, default_value = "reports")]
    out: PathBuf,
}

#[derive(Debug, Subcommand)]
enum EvalCommand {
    /// The semantic suite: does each prompt's motion do what it says (kinematic checks)?
    Semantics {
        /// The checkpoint (default: the shipped one, built in).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// Every fourth case with one seed (CI).
        #[arg(long)]
        quick: bool,
        /// Generate without the foot-skate cleanup (`omg generate --no-clean-feet`).
        #[arg(long)]
        no_clean_feet: bool,
        /// Seeds each case runs with, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
        seeds: Vec<u64>,
        /// The dataset, to run the checks on real labelled motion too (default: data/omg when
        /// it exists).
        #[arg(long)]
        data: Option<PathBuf>,
        /// The text model folder.
        #[arg(long)]
        text_model: Option<PathBuf>,
        /// Folder for semantics.md and semantics.json.
        #[arg(long, default_value = "reports")]
        out: PathBuf,
    },
    /// Train the evaluator on the dataset's training split and measure its retrieval quality.
    TrainEvaluator {
        /// The dataset.
        #[arg(long, default_value = "data/omg")]
        data: PathBuf,
        /// Where to write it.
        #[arg(long, default_value = "models/evaluator")]
        out: PathBuf,
        /// Optimizer steps.
        #[arg(long)]
        steps: Option<usize>,
        /// The text model folder.
        #[arg(long)]
        text_model: Option<PathBuf>,
    },
}

/// The systems scored on the main checkpoint: key, report name, text-only, clean feet.
const MODELS: [(&str, &str, bool, bool); 3] = [
    ("full", "omg (full model)", false, true),
    ("full-raw", "omg, --no-clean-feet", false, false),
    ("text-only", "omg, text-only rollout", true, true),
];

/// The baseline and ablations the issue asks for (each `pipelines/train-NAME.toml`), with what
/// they change.
const ABLATIONS: [(&str, &str); 4] = [
    ("animal-only", "animal data only, text-only rollout"),
    ("no-ee", "λ5 L_ee = 0"),
    ("no-cons", "λ3 L_cons = 0"),
    ("mlp-head", "MLP latent head"),
];

/// The optimizer steps a checkpoint folder was trained for, from the `state.json` that
/// `omg train` writes next to it (`None` when it is missing or unreadable).
fn trained_steps(dir: &std::path::Path) -> Option<u64> {
    let bytes = std::fs::read(dir.join("state.json")).ok()?;
    serde_json::from_slice::<serde_json::Value>(&bytes).ok()?["step"].as_u64()
}

/// Runs `omg eval semantics`.
fn semantics(
    checkpoint: Option<&std::path::Path>,
    quick: bool,
    clean_feet: bool,
    seeds: &[u64],
    data: Option<&std::path::Path>,
    text_model: Option<&std::path::Path>,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    use omg::eval::semantics;
    let start = Instant::now();
    let ck = Checkpoint::load(checkpoint)?;
    let model = TextEncoder::load(&encoder::locate(text_model)?)?;
    let mut cached = CachedEncoder::new(&model, text_cache::default_dir());
    let mut embed = |t: &[&str]| cached.embed(t);
    let (cases, seeds) = if quick {
        (semantics::quick(), &seeds[..1.min(seeds.len())])
    } else {
        (semantics::CASES.to_vec(), seeds)
    };
    if seeds.is_empty() {
        bail!("--seeds: expected at least one seed");
    }
    let outcomes = semantics::run(&ck, &cases, seeds, clean_feet, &mut embed)?;
    let default_data = std::path::Path::new("data/omg");
    let data = data.or_else(|| {
        default_data
            .join("index.json")
            .is_file()
            .then_some(default_data)
    });
    let calibration = match data {
        Some(d) => {
            let dataset = store::read(d).with_context(|| format!("dataset {}", d.display()))?;
            Some(semantics::calibration::calibrate(&dataset)?)
        }
        None => None,
    };
    let command = std::iter::once("omg".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let heading = format!(
        "# omg semantic suite\n\n`{command}` — omg {}, checkpoint {} ({}), {:.0} s.",
        env!("CARGO_PKG_VERSION"),
        ck.name,
        &ck.sha256[..12],
        start.elapsed().as_secs_f64()
    );
    std::fs::create_dir_all(out)?;
    let mut md = semantics::markdown(&outcomes, &heading);
    if let Some(c) = &calibration {
        md.push_str("\n## The checks on real motion\n\n");
        md.push_str(&semantics::calibration::markdown(c));
    }
    write_atomic(&out.join("semantics.md"), md.as_bytes())?;
    let mut json = serde_json::to_vec_pretty(&serde_json::json!({
        "checkpoint": format!("{} ({})", ck.name, &ck.sha256[..12]),
        "pass_rate": semantics::pass_rate(&outcomes),
        "outcomes": outcomes,
        "calibration": calibration,
    }))?;
    json.push(b'\n');
    write_atomic(&out.join("semantics.json"), &json)?;
    eprintln!(
        "{} of {} pass ({:.0} %); wrote {}",
        outcomes.iter().filter(|o| o.pass).count(),
        outcomes.len(),
        100.0 * semantics::pass_rate(&outcomes),
        out.join("semantics.md").display()
    );
    Ok(())
}

/// Runs `omg eval`.
pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    if let Some(EvalCommand::Semantics {
        checkpoint,
        quick,
        no_clean_feet,
        seeds,
        data,
        text_model,
        out,
    }) = &args.command
    {
        return semantics(
            checkpoint.as_deref(),
            *quick,
            !*no_clean_feet,
            seeds,
            data.as_deref(),
            text_model.as_deref(),
            out,
        );
    }
    if let Some(EvalCommand::TrainEvaluator {
        data,
        out,
        steps,
        text_model,
    }) = &args.command
    {
        let dataset = store::read(data).with_context(|| format!("dataset {}", data.display()))?;
        let model = TextEncoder::load(&encoder::locate(text_model.as_deref())?)?;
        let mut cached = CachedEncoder::new(&model, text_cache::default_dir());
        let mut embed = |t: &[&str]| cached.embed(t);
        let mut cfg = EvaluatorConfig::default();
        if let Some(s) = steps {
            cfg.steps = *s;
        }
        let start = Instant::now();
        let e = omg::eval::train_evaluator(&dataset, cfg, &mut embed, |step, loss| {
            eprintln!("step {step} loss {loss:.4}");
        })?;
        e.save(out)?;
        eprintln!(
            "wrote {} in {:.0} s; test retrieval {}",
            out.display(),
            start.elapsed().as_secs_f64(),
            e.cfg.quality
        );
        return Ok(());
    }
    let start = Instant::now();
    let dataset = store::read(&args.data).with_context(|| {
        format!(
            "dataset {} (build it with `omg data build`)",
            args.data.display()
        )
    })?;
    let evaluator = Evaluator::load(&args.evaluator).with_context(|| {
        format!(
            "evaluator {} (train one with `omg eval train-evaluator`)",
            args.evaluator.display()
        )
    })?;
    for s in &args.systems {
        if !["real", "retrieval", "human-source"].contains(&s.as_str())
            && !MODELS.iter().any(|m| m.0 == s)
        {
            bail!(
                "--systems: unknown system {s:?} (expected real, retrieval, human-source, full, \
                 full-raw, text-only)"
            );
        }
    }
    let registry = omg::species::builtin()?;
    let dog = omg::species::find("dog")?;
    let dog_skeleton = dog.skeleton()?;
    let model = TextEncoder::load(&encoder::locate(args.text_model.as_deref())?)?;
    let mut cached = CachedEncoder::new(&model, text_cache::default_dir());
    let mut embed = |t: &[&str]| cached.embed(t);
    let settings = Settings {
        repetitions: if args.quick { 3 } else { 20 },
        batch: 32,
        diversity_pairs: 300,
        mm_texts: if args.quick { 4 } else { 10 },
        mm_seeds: if args.quick { 3 } else { 5 },
        max_items: if args.quick { 64 } else { 100_000 },
    };
    let protocols = protocol::protocols(&dataset, &registry, settings.max_items, &mut embed)?;
    let sources = Sources::new(&dataset, &mut embed)?;
    let main = Checkpoint::load(args.checkpoint.as_deref())?;
    let mut ablations = Vec::new();
    for a in &args.ablation {
        let Some((name, dir)) = a.split_once('=') else {
            bail!("--ablation {a:?}: expected NAME=DIR");
        };
        ablations.push((
            name.to_string(),
            Checkpoint::load(Some(dir.as_ref()))?,
            trained_steps(dir.as_ref()),
        ));
    }
    let mut systems: Vec<System> = Vec::new();
    for s in &args.systems {
        systems.push(match s.as_str() {
            "real" => System::Real,
            "retrieval" => System::Retrieval,
            "human-source" => System::HumanSource(&main),
            key => {
                let &(_, name, text_only, clean_feet) =
                    MODELS.iter().find(|m| m.0 == key).expect("checked above");
                System::Model {
                    key: key.into(),
                    name: name.into(),
                    checkpoint: &main,
                    text_only,
                    clean_feet,
                }
            }
        });
    }
    for (key, ck, steps) in &ablations {
        let mut name = ABLATIONS
            .iter()
            .find(|a| a.0 == key)
            .map_or_else(|| key.clone(), |a| format!("{key}: {}", a.1));
        if let Some(n) = steps {
            name.push_str(&format!(", {n} steps"));
        }
        if ck.config.seed != main.config.seed {
            name.push_str(&format!(", seed {}", ck.config.seed));
        }
        systems.push(System::Model {
            key: key.clone(),
            name,
            checkpoint: ck,
            // A model trained without human data has no human latent to translate.
            text_only: ck.config.model.animal_only,
            // As the main row: what `omg generate` gives by default.
            clean_feet: true,
        });
    }
    let mut missing = Vec::new();
    for (name, _) in ABLATIONS {
        if !ablations.iter().any(|(n, _, _)| n == name) {
            missing.push((
                name.to_string(),
                format!(
                    "no checkpoint given (train it with `omg train --config pipelines/train-{name}.toml --out runs/{name}`, then pass --ablation {name}=runs/{name})"
                ),
            ));
        }
    }
    let mut tables = Vec::new();
    for p in &protocols {
        let mut rows = Vec::new();
        for s in &systems {
            if matches!(s, System::Real) && p.items.iter().all(|i| i.real.is_none()) {
                continue;
            }
            let t = Instant::now();
            let row =
                protocol::evaluate(s, p, &sources, &evaluator, (&dog, &dog_skeleton), &settings)?;
            eprintln!(
                "{}: {} in {:.1} s",
                p.name,
                row.system,
                t.elapsed().as_secs_f64()
            );
            rows.push(row);
        }
        tables.push((p.name.clone(), rows));
    }
    let report = Report {
        omg_version: env!("CARGO_PKG_VERSION").into(),
        // `omg` for argv[0], whatever path the binary ran from.
        command: std::iter::once("omg".to_string())
            .chain(std::env::args().skip(1))
            .collect::<Vec<_>>()
            .join(" "),
        seconds: start.elapsed().as_secs_f64(),
        checkpoint: format!("{} ({})", main.name, &main.sha256[..12]),
        evaluator: serde_json::to_value(&evaluator.cfg)?,
        settings,
        items: protocols
            .iter()
            .map(|p| (p.name.clone(), p.items.len()))
            .collect(),
        protocols: tables,
        missing,
    };
    std::fs::create_dir_all(&args.out)?;
    write_atomic(&args.out.join("eval.md"), report.markdown().as_bytes())?;
    let mut json = serde_json::to_vec_pretty(&report)?;
    json.push(b'\n');
    write_atomic(&args.out.join("eval.json"), &json)?;
    eprintln!(
        "wrote {} and eval.json in {:.0} s",
        args.out.join("eval.md").display(),
        report.seconds
    );
    Ok(())
}
