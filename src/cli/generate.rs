//! `omg generate PROMPT --species NAME -o DIR`: one task of the batch pipeline.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::bail;
use clap::Args;

use omg::batch::jobs::{JobFile, Task};
use omg::batch::run::{self, Options};
use omg::batch::settings::{Given, Layer, TaskSettings};
use omg::batch::slug;
use omg::error::Error;
use omg::generate::human;
use omg::species;
use omg::text::prompt;

use super::batch::{default_jobs, execute, exit_code, Progress};

/// Arguments of `omg generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// What the animal does, e.g. "a dog jumps over a log".
    prompt: String,
    /// The species to animate (`omg species` lists them); with --rig it may be left out when
    /// the character's file name names one (`Fox.glb` → fox).
    #[arg(long, required_unless_present = "rig")]
    species: Option<String>,
    /// Seed: different seeds pick different fitting human motions.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Duration in seconds (default 6, at least 0.1); the clip has round(seconds × fps) frames.
    #[arg(long)]
    seconds: Option<f64>,
    /// Frames per second of the output (default 30, 1 to 240).
    #[arg(long)]
    fps: Option<f64>,
    /// Output formats, comma-separated: bvh, glb, usda (default all three).
    #[arg(long, value_delimiter = ',')]
    formats: Option<Vec<String>>,
    /// Remove the root's horizontal motion (the animal stays on the spot).
    #[arg(long)]
    in_place: bool,
    /// Keep the foot-skate cleanup off (it is on by default: paws on the floor stay planted and
    /// step as the body travels on).
    #[arg(long, conflicts_with = "clean_feet")]
    no_clean_feet: bool,
    /// Also write a contact sheet (.png) and a moving thumbnail (.gif) of the clip.
    #[arg(long)]
    previews: bool,
    /// The foot-skate cleanup (the default; kept so existing scripts run).
    #[arg(long)]
    clean_feet: bool,
    /// Drive the animal with this human motion: a .bvh on a Bandai, CMU, Mixamo or SMPL-named
    /// rig, or a (T, 22, 3) .npy of joint positions (HumanML3D layout, 20 fps).
    #[arg(long, value_name = "FILE")]
    human_motion: Option<PathBuf>,
    /// A TOML file mapping the human skeleton's joints to the --human-motion file's joint names
    /// (`Hips = "pelvis"`), for rigs with other names.
    #[arg(long, value_name = "FILE", requires = "human_motion")]
    joint_map: Option<PathBuf>,
    /// Animate this character instead of the species' own skeleton: a .glb or .gltf with a
    /// skinned mesh (written back with the animation added), a USD character (.usda, .usd,
    /// .usdc: a layer over it) or a .bvh skeleton (see `omg retarget`).
    #[arg(long, value_name = "CHARACTER")]
    rig: Option<PathBuf>,
    /// A TOML file naming the --rig character's joints for body parts (see `omg retarget`).
    #[arg(long, value_name = "MAP.toml", requires = "rig")]
    rig_map: Option<PathBuf>,
    /// Use no human motion: the text-only autoregressive rollout.
    #[arg(long, conflicts_with = "human_motion")]
    text_only: bool,
    /// A checkpoint folder written by `omg train` (default: the shipped one, built in).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// The text model folder (default: OMG_TEXT_MODEL, then where scripts/setup.sh installs it).
    #[arg(long)]
    text_model: Option<PathBuf>,
    /// Progress: auto, json (one JSON event per line on stdout) or none.
    #[arg(long, value_enum, default_value_t = Progress::Auto)]
    progress: Progress,
    /// Output folder: <slug>-s<seed>.<ext> files and manifest.json.
    #[arg(short, long)]
    out: PathBuf,
    /// Redo the files even if they are already there.
    #[arg(long)]
    force: bool,
    /// Write through symbolic links inside the output folder (refused by default).
    #[arg(long)]
    allow_symlinks: bool,
}

/// Runs `omg generate`.
pub fn run(args: GenerateArgs) -> anyhow::Result<ExitCode> {
    let registry = species::builtin()?;
    if let Some(bad) = prompt::check(&args.prompt) {
        bail!("{bad}");
    }
    let name = match (&args.species, &args.rig) {
        (Some(s), _) => s.clone(),
        (None, Some(rig)) => species_of_file(rig, &registry)?,
        (None, None) => bail!("--species is needed"),
    };
    let species = species::lookup(&name, &registry).map_err(anyhow::Error::msg)?;
    let given = Layer {
        seconds: args.seconds.map(Given::flag),
        fps: args.fps.map(Given::flag),
        formats: (args.formats.as_ref())
            .map(|list| Given::flag(list.iter().cloned().map(Given::flag).collect())),
        seeds: Some(Given::flag(vec![Given::flag(args.seed)])),
        in_place: args.in_place.then(|| Given::flag(true)),
        clean_feet: args.no_clean_feet.then(|| Given::flag(false)),
        previews: args.previews.then(|| Given::flag(true)),
        checkpoint: args.checkpoint.clone().map(|c| Given::flag(Some(c))),
        human_motion: args.human_motion.clone().map(Given::flag),
        text_only: args.text_only.then(|| Given::flag(true)),
        rig: args.rig.clone().map(Given::flag),
        rig_map: args.rig_map.clone().map(Given::flag),
    };
    let settings = TaskSettings::resolve(&[&given], &|_, m| Error::Argument(m))?;
    if let Some(bad) = omg::generate::compose::check(&args.prompt, &registry, settings.seconds) {
        bail!("{bad}");
    }
    let joint_map = args
        .joint_map
        .as_deref()
        .map(human::read_joint_map)
        .transpose()?;
    let slug = slug::slugs(std::slice::from_ref(&args.prompt))
        .map_err(|(_, m)| anyhow::anyhow!(m))?
        .remove(0);
    let task = Task {
        index: 0,
        id: format!("{slug}-s{}", args.seed),
        job: "generate".into(),
        prompt: args.prompt.clone(),
        species,
        seed: args.seed,
        settings: Arc::new(settings),
    };
    let file = JobFile {
        path: PathBuf::from("<command line>"),
        out: Some(args.out.clone()),
        tasks: vec![task],
    };
    let opts = Options {
        out: args.out.clone(),
        jobs: default_jobs(),
        shard: None,
        force: args.force,
        text_model: args.text_model.clone(),
        job_file: "<command line>".into(),
        joint_map,
        allow_symlinks: args.allow_symlinks,
    };
    let summary = execute(&file, &registry, &opts, args.progress)?;
    if args.progress != Progress::Json {
        for f in &file.tasks[0].settings.formats {
            let path = args.out.join(run::file_path(&file.tasks[0], *f));
            if summary.failed == 0 {
                println!("{}", path.display());
            }
        }
    }
    Ok(exit_code(&summary))
}

/// The species a character's file name names (`Fox.glb`, `red_fox_rig.glb` → fox): a word of
/// the stem that is a species' name or alias.
fn species_of_file(rig: &std::path::Path, registry: &[species::Species]) -> anyhow::Result<String> {
    let stem = rig
        .file_stem()
        .map(|s| s.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    let words: Vec<&str> = stem
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|w| !w.is_empty())
        .collect();
    for w in &words {
        if let Ok(s) = species::lookup(w, registry) {
            return Ok(s.name);
        }
    }
    bail!(
        "{}: its name names no species ({}); give --species",
        rig.display(),
        registry
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    )
}
