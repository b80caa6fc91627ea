//! `omg eval`: score the shipped checkpoint and baselines with the independent evaluator, and
//! `omg eval train-evaluator` to train that evaluator.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};

use omg::data::store;
use omg::eval::evaluator::{Evaluator, EvaluatorConfig};
use omg::eval::run::{self, Ablation, Plan, SystemKind};
use omg::generate::checkpoint::Checkpoint;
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
    /// before translation, a diagnostic), full (as `omg generate` runs), full-train-humans (the
    /// same with the human test clips out of its library), full-raw (without the foot-skate
    /// cleanup), text-only.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "real,retrieval,human-source,full,full-train-humans,full-raw,text-only"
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

/// The command line as run, with `omg` for argv[0] whatever path the binary ran from.
fn command_line() -> String {
    std::iter::once("omg".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Runs `omg eval semantics`.
fn semantics(
    checkpoint: Option<&Path>,
    quick: bool,
    clean_feet: bool,
    seeds: &[u64],
    data: Option<&Path>,
    text_model: Option<&Path>,
    out: &Path,
) -> anyhow::Result<()> {
    let ck = Checkpoint::load(checkpoint)?;
    let model = TextEncoder::load(&encoder::locate(text_model)?)?;
    let mut cached = CachedEncoder::new(&model, text_cache::default_dir());
    let mut embed = |t: &[&str]| cached.embed(t);
    let default_data = Path::new("data/omg");
    let data = data.or_else(|| {
        default_data
            .join("index.json")
            .is_file()
            .then_some(default_data)
    });
    let dataset = data
        .map(|d| store::read(d).with_context(|| format!("dataset {}", d.display())))
        .transpose()?;
    let report = run::semantic_suite(
        &ck,
        quick,
        clean_feet,
        seeds,
        dataset.as_ref(),
        command_line(),
        &mut embed,
    )?;
    report.write(out)?;
    let (pass, all) = report.passed();
    let seq = |held: bool| {
        let of: Vec<_> = (report.sequences.iter())
            .filter(|o| o.case.held_out == held)
            .collect();
        (of.iter().filter(|o| o.pass).count(), of.len())
    };
    let ((t, tn), (h, hn)) = (seq(false), seq(true));
    eprintln!(
        "{pass} of {all} pass ({:.0} %); sequences {t} of {tn}, held out {h} of {hn}; wrote {}",
        100.0 * pass as f64 / all.max(1) as f64,
        out.join("semantics.md").display()
    );
    Ok(())
}

/// Runs `omg eval train-evaluator`.
fn train_evaluator(
    data: &Path,
    out: &Path,
    steps: Option<usize>,
    text_model: Option<&Path>,
) -> anyhow::Result<()> {
    let dataset = store::read(data).with_context(|| format!("dataset {}", data.display()))?;
    let model = TextEncoder::load(&encoder::locate(text_model)?)?;
    let mut cached = CachedEncoder::new(&model, text_cache::default_dir());
    let mut embed = |t: &[&str]| cached.embed(t);
    let mut cfg = EvaluatorConfig::default();
    if let Some(s) = steps {
        cfg.steps = s;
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
    Ok(())
}

/// Runs `omg eval`.
pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    match &args.command {
        Some(EvalCommand::Semantics {
            checkpoint,
            quick,
            no_clean_feet,
            seeds,
            data,
            text_model,
            out,
        }) => {
            return semantics(
                checkpoint.as_deref(),
                *quick,
                !*no_clean_feet,
                seeds,
                data.as_deref(),
                text_model.as_deref(),
                out,
            )
        }
        Some(EvalCommand::TrainEvaluator {
            data,
            out,
            steps,
            text_model,
        }) => return train_evaluator(data, out, *steps, text_model.as_deref()),
        None => {}
    }
    let systems = args
        .systems
        .iter()
        .map(|s| SystemKind::of_key(s.trim()).map_err(|e| anyhow::anyhow!("--systems: {e}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut ablations = Vec::new();
    for a in &args.ablation {
        let Some((name, dir)) = a.split_once('=') else {
            bail!("--ablation {a:?}: expected NAME=DIR");
        };
        ablations.push(Ablation::load(name, Path::new(dir))?);
    }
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
    let model = TextEncoder::load(&encoder::locate(args.text_model.as_deref())?)?;
    let mut cached = CachedEncoder::new(&model, text_cache::default_dir());
    let mut embed = |t: &[&str]| cached.embed(t);
    let main = Checkpoint::load(args.checkpoint.as_deref())?;
    let plan = Plan {
        dataset: &dataset,
        evaluator: &evaluator,
        checkpoint: &main,
        systems: &systems,
        ablations: &ablations,
        quick: args.quick,
        command: command_line(),
    };
    let report = run::evaluate(&plan, &mut embed, &mut |protocol, system, seconds| {
        eprintln!("{protocol}: {system} in {seconds:.1} s");
    })?;
    report.write(&args.out)?;
    eprintln!(
        "wrote {} and eval.json in {:.0} s",
        args.out.join("eval.md").display(),
        report.seconds
    );
    Ok(())
}
