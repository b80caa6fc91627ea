//! `omg data`: build a training dataset from motion capture, print its statistics, show a window.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;

use clap::{Args, Subcommand};

use omg::data::build::{self, DomainSource};
use omg::data::detect;
use omg::data::split::Split;
use omg::data::store;
use omg::io::ExportOptions;
use omg::motion::skeleton_file;

/// Arguments of `omg data`.
#[derive(Debug, Args)]
pub struct DataArgs {
    #[command(subcommand)]
    command: DataCommand,
}

#[derive(Debug, Subcommand)]
enum DataCommand {
    /// Build the dataset: canonical clips, windows, captions, splits and statistics.
    Build(BuildArgs),
    /// Print counts: clips, windows, frames, captions, windows per action, per split.
    Stats {
        /// The dataset folder.
        dir: PathBuf,
    },
    /// Write one canonical window to BVH, glTF or USD for eyeballing.
    Show {
        /// The dataset folder.
        dir: PathBuf,
        /// Window id, e.g. `animal/D1_010_KAN01_002/0040` (see index.json).
        #[arg(long)]
        window: String,
        /// Output files (.bvh, .glb, .usda).
        #[arg(short, long = "output", required = true)]
        outputs: Vec<PathBuf>,
    },
}

#[derive(Debug, Args)]
struct BuildArgs {
    /// Folder of dog-rig BVH captures, optionally with labels.tsv.
    #[arg(long)]
    animal: PathBuf,
    /// Folder of human captures in the Bandai layout (set*/, cfg/).
    #[arg(long)]
    human: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Skeleton file of the animal captures (default: the built-in dog-mann).
    #[arg(long)]
    animal_skeleton: Option<PathBuf>,
    /// Skeleton file of the human captures (default: the built-in human-bandai).
    #[arg(long)]
    human_skeleton: Option<PathBuf>,
    /// Length factor of the captures to metres.
    #[arg(long, default_value_t = 0.01)]
    scale: f64,
    /// Warn about and skip files that fail, instead of stopping.
    #[arg(long)]
    skip_bad: bool,
}

/// Runs `omg data`.
pub fn run(args: DataArgs) -> anyhow::Result<()> {
    match args.command {
        DataCommand::Build(a) => run_build(a),
        DataCommand::Stats { dir } => run_stats(dir),
        DataCommand::Show {
            dir,
            window,
            outputs,
        } => {
            for o in &outputs {
                omg::io::Format::of_path(o)?;
            }
            let dataset = store::read(&dir)?;
            let (skeleton, clip, entry) = dataset.window(&window)?;
            let options = ExportOptions {
                name: window.replace('/', "_"),
                ..ExportOptions::default()
            };
            for o in &outputs {
                omg::io::write_file(o, skeleton, &clip, &options)?;
                println!(
                    "wrote {} ({} frames): {}",
                    o.display(),
                    clip.frames(),
                    entry.captions.join(" | ")
                );
            }
            Ok(())
        }
    }
}

fn run_build(a: BuildArgs) -> anyhow::Result<()> {
    if !(a.scale.is_finite() && a.scale > 0.0) {
        anyhow::bail!("--scale {}: expected a positive number", a.scale);
    }
    let load = |p: &Option<PathBuf>, builtin: &str| match p {
        Some(p) => skeleton_file::load(p),
        None => skeleton_file::builtin(builtin),
    };
    let animal = DomainSource::animal(
        a.animal.clone(),
        load(&a.animal_skeleton, "dog-mann")?,
        a.scale,
    );
    let human = DomainSource::human(
        a.human.clone(),
        load(&a.human_skeleton, "human-bandai")?,
        a.scale,
    );
    let tty = std::io::stderr().is_terminal();
    let progress = move |domain: &str, done: usize, total: usize| {
        if tty {
            eprint!("\r{domain}: {done}/{total} clips");
            if done == total {
                eprintln!();
            }
        } else if done == total || done % 50 == 0 {
            eprintln!("{domain}: {done}/{total} clips");
        }
    };
    let built = build::build(&animal, &human, a.skip_bad, &progress)?;
    for w in &built.warnings {
        eprintln!("omg: warning: {w}");
    }
    store::write(&built.dataset, &a.out)?;
    for (name, d) in built.dataset.index.domains.iter() {
        println!(
            "{name}: {} clips, {} windows, {} frames",
            d.clips.len(),
            d.windows.len(),
            d.frames
        );
    }
    if !built.too_short.is_empty() {
        println!(
            "{} clips are shorter than {} frames at 20 fps and give no windows",
            built.too_short.len(),
            omg::data::canonical::MIN_WINDOW
        );
    }
    if !built.warnings.is_empty() {
        println!(
            "{} problems skipped (see warnings above)",
            built.warnings.len()
        );
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

fn run_stats(dir: PathBuf) -> anyhow::Result<()> {
    let dataset = store::read(&dir)?;
    for (name, d) in dataset.index.domains.iter() {
        let captions: usize = d.windows.iter().map(|w| w.captions.len()).sum();
        println!(
            "{name} ({}): {} clips, {} windows, {} frames ({:.1} min at 20 fps), {captions} captions",
            d.skeleton,
            d.clips.len(),
            d.windows.len(),
            d.frames,
            d.frames as f64 / omg::data::canonical::FPS / 60.0
        );
        for split in [Split::Train, Split::Test] {
            let clips: Vec<usize> = (0..d.clips.len())
                .filter(|&i| d.clips[i].split == split)
                .collect();
            let windows = d.windows.iter().filter(|w| clips.contains(&w.clip)).count();
            println!("  {split}: {} clips, {windows} windows", clips.len());
        }
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        for w in &d.windows {
            for a in &w.actions {
                *counts.entry(a.clone()).or_default() += 1;
            }
        }
        println!("  windows per action:");
        let order: Vec<String> = detect::ALL.iter().map(|a| a.name().to_string()).collect();
        let mut keys: Vec<&String> = counts.keys().collect();
        keys.sort_by_key(|k| {
            (
                order.iter().position(|o| o == *k).unwrap_or(usize::MAX),
                (*k).clone(),
            )
        });
        for k in keys {
            println!("    {k:<22} {}", counts[k]);
        }
    }
    Ok(())
}
