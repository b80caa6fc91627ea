//! `omg train`: train the model from a config file (`pipelines/train-*.toml`).

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;

use omg::train::{self, config::TrainConfig};

/// Arguments of `omg train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Training config (a preset plus overrides), e.g. pipelines/train-default.toml.
    #[arg(long)]
    config: PathBuf,
    /// Output folder of the checkpoint.
    #[arg(long, default_value = "runs/train")]
    out: PathBuf,
    /// Override the number of steps.
    #[arg(long)]
    steps: Option<usize>,
    /// Continue from the checkpoint in this folder (bit for bit).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Fine-tune: start from the weights of the checkpoint in this folder (a run's or a shipped
    /// one, e.g. models/default) with a fresh optimizer and this config.
    #[arg(long, conflicts_with = "resume")]
    init: Option<PathBuf>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Override the dataset folder.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Directory of the text model (default: $OMG_TEXT_MODEL, then where scripts/setup.sh put it).
    #[arg(long)]
    text_model: Option<PathBuf>,
    /// Skip training: report the reconstruction error of the checkpoint in --out on the test split.
    #[arg(long)]
    evaluate_only: bool,
}

/// Runs `omg train`.
pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    let mut cfg = TrainConfig::load(&args.config)?;
    if let Some(s) = args.steps {
        cfg.steps = s;
    }
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if let Some(d) = args.data.clone() {
        cfg.dataset = d;
    }
    if let Err((key, message)) = cfg.check() {
        anyhow::bail!(
            "{}: {key} {message} (with the command line's overrides)",
            args.config.display()
        );
    }
    if !args.evaluate_only {
        train_run(&cfg, &args)?;
    }
    let dataset = omg::data::store::read(&cfg.dataset)?;
    let dir = omg::text::encoder::locate(args.text_model.as_deref())?;
    let model = omg::text::encoder::TextEncoder::load(&dir)?;
    let mut cached = omg::text::cache::CachedEncoder::new(&model, omg::text::cache::default_dir());
    let (errors, windows) = train::evaluate::complete(&cfg, &dataset, &args.out, &mut cached)?;
    for e in errors {
        println!(
            "{} autoencoder, {} split: mean joint position error {:.2} cm ({:.2} cm relative to the root)",
            e.domain, e.split, e.cm, e.root_relative_cm
        );
    }
    println!("human motion library: {} windows", windows[0]);
    println!("animal motion library: {} windows", windows[1]);
    Ok(())
}

fn train_run(cfg: &TrainConfig, args: &TrainArgs) -> anyhow::Result<()> {
    let tty = std::io::stderr().is_terminal();
    let start = std::time::Instant::now();
    let mut report = |line: &train::LogLine, total: usize| {
        let left = (total - line.step) as f64 / line.steps_per_s.max(1e-9);
        let terms: Vec<String> = line
            .terms
            .named()
            .iter()
            .map(|(k, v)| format!("{k} {v:.5}"))
            .collect();
        let msg = format!(
            "step {}/{} {:.2} steps/s eta {:.0} min | {}",
            line.step,
            total,
            line.steps_per_s,
            left / 60.0,
            terms.join(" ")
        );
        if tty {
            eprint!("\r{msg}");
        } else {
            eprintln!("{msg}");
        }
    };
    let summary = train::run(
        cfg,
        &args.out,
        match (&args.resume, &args.init) {
            (Some(dir), _) => train::Start::Resume(dir),
            (None, Some(dir)) => train::Start::Init(dir),
            (None, None) => train::Start::Fresh,
        },
        args.text_model.as_deref(),
        &mut report,
    )?;
    if tty {
        eprintln!();
    }
    println!(
        "{} after {} steps in {:.1} min; checkpoint in {}",
        if summary.interrupted {
            "stopped"
        } else {
            "done"
        },
        summary.steps,
        start.elapsed().as_secs_f64() / 60.0,
        args.out.display()
    );
    println!(
        "trained on {} human and {} animal windows{}",
        summary.windows[0],
        summary.windows[1],
        if cfg.mirror {
            " (each with its mirror image)"
        } else {
            ""
        }
    );
    if cfg.balance > 0.0 {
        for (domain, counts) in ["human", "animal"].iter().zip(&summary.action_counts) {
            let listed: Vec<String> = counts.iter().map(|(k, n)| format!("{k} {n}")).collect();
            println!(
                "{domain} windows drawn with weight n^-{} of their rarest of {} actions: {}",
                cfg.balance,
                counts.len(),
                listed.join(", ")
            );
        }
    }
    Ok(())
}
