//! Command-line interface: clap structs (their doc comments are `--help`) and dispatch.

mod batch;
mod convert;
mod data;
mod embed;
mod eval;
mod farm;
mod generate;
mod inspect;
mod manifest;
mod preview;
mod report;
mod retarget;
mod rig;
mod settings;
mod skeleton;
mod species;
mod train;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

/// omg: text to skeletal animal animation, and the motion file tools around it.
#[derive(Debug, Parser)]
#[command(name = "omg", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Generate an animal motion from a prompt: BVH, glTF and USD files plus a manifest.
    Generate(generate::GenerateArgs),
    /// Run a job file (prompts × species × seeds) into an output folder with a manifest.
    Batch(batch::BatchArgs),
    /// Write the files a render farm runs a job file with (Slurm, Open Job Description).
    Farm(farm::FarmArgs),
    /// Merge the manifests of a sharded batch.
    Manifest(manifest::ManifestArgs),
    /// Score generated motion with the independent evaluator (and train that evaluator).
    Eval(eval::EvalArgs),
    /// Convert a BVH clip to BVH, glTF binary (.glb) and/or USD (.usda).
    Convert(convert::ConvertArgs),
    /// Print a BVH file's joints, frames, fps, duration, bounding box and folded channels.
    Inspect(inspect::InspectArgs),
    /// Draw a motion: a contact sheet (PNG) or an animation (GIF, MP4) of a BVH or batch task.
    Preview(preview::PreviewArgs),
    /// Rebuild a batch's dailies page (index.html) from its (merged) manifest.
    Report(report::ReportArgs),
    /// Inspect a user's character rig: the joint map omg finds on it.
    Rig(rig::RigArgs),
    /// Move a motion (omg's output, a capture) onto a user's quadruped character (.glb, .bvh).
    Retarget(retarget::RetargetArgs),
    /// Train the model from a config file.
    Train(train::TrainArgs),
    /// Print sentence embeddings of texts (the model's text space, 384-d).
    Embed(embed::EmbedArgs),
    /// List the species omg can animate (`--json` for tools).
    Species(species::SpeciesArgs),
    /// Print the task settings' defaults and limits (`--json` for tools).
    Settings(settings::SettingsArgs),
    /// Build and inspect training datasets from motion capture.
    Data(data::DataArgs),
    /// Derive skeleton files from captures; list the built-in skeletons.
    Skeleton(skeleton::SkeletonArgs),
}

/// How a BVH input is read and adjusted; shared by `convert` and `inspect`.
#[derive(Debug, Args)]
pub struct InputArgs {
    /// The input BVH file.
    input: PathBuf,
    /// Multiply every length by this factor (0.01 turns centimetres into metres).
    #[arg(long, default_value_t = 1.0)]
    scale: f64,
    /// Resample to this frame rate (slerp of rotations); default: keep the file's rate.
    #[arg(long)]
    fps: Option<f64>,
    /// Keep moving position channels of non-root joints as animated offsets instead of failing.
    /// They are exported as translation channels (BVH: 6 channels on that joint; glTF:
    /// a translation sampler; USD: per-frame joint translations).
    #[arg(long)]
    keep_translations: bool,
}

/// A clip read from disk, scaled and resampled as the arguments ask.
pub struct Loaded {
    /// The BVH as read (file units, file fps).
    pub file: omg::io::bvh::BvhFile,
    /// The skeleton after scaling.
    pub skeleton: omg::Skeleton,
    /// The clip after scaling and resampling.
    pub clip: omg::Clip,
}

impl InputArgs {
    /// Reads, scales and resamples the input.
    pub fn load(&self) -> anyhow::Result<Loaded> {
        if !(self.scale.is_finite() && self.scale > 0.0) {
            anyhow::bail!("--scale {}: expected a positive number", self.scale);
        }
        if let Some(fps) = self.fps {
            if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
                anyhow::bail!("--fps {fps}: expected a number of frames per second in (0, 1000]");
            }
        }
        let options = omg::io::bvh::ReadOptions {
            keep_translations: self.keep_translations,
        };
        let file = omg::io::bvh::read(&self.input, options)?;
        let skeleton = file.skeleton.scaled(self.scale);
        let mut clip = file.clip.scaled(self.scale);
        if let Some(fps) = self.fps {
            clip = omg::motion::resample::resample(&clip, fps)?;
        }
        Ok(Loaded {
            file,
            skeleton,
            clip,
        })
    }

    /// The input's file stem, used to name the exported animation.
    pub fn stem(&self) -> String {
        self.input
            .file_stem()
            .map_or_else(|| "omg".into(), |s| s.to_string_lossy().into_owned())
    }
}

/// Runs the parsed command line; the exit status is 0, or 1 when batch tasks failed.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let done = |r: anyhow::Result<()>| r.map(|()| ExitCode::SUCCESS);
    match cli.command {
        Command::Generate(args) => generate::run(args),
        Command::Batch(args) => batch::run(args),
        Command::Farm(args) => done(farm::run(args)),
        Command::Manifest(args) => done(manifest::run(args)),
        Command::Eval(args) => done(eval::run(args)),
        Command::Convert(args) => done(convert::run(args)),
        Command::Inspect(args) => done(inspect::run(args)),
        Command::Preview(args) => done(preview::run(args)),
        Command::Report(args) => done(report::run(args)),
        Command::Rig(args) => done(rig::run(args)),
        Command::Retarget(args) => done(retarget::run(args)),
        Command::Skeleton(args) => done(skeleton::run(args)),
        Command::Data(args) => done(data::run(args)),
        Command::Species(args) => done(species::run(args)),
        Command::Settings(args) => done(settings::run(args)),
        Command::Embed(args) => done(embed::run(args)),
        Command::Train(args) => done(train::run(args)),
    }
}
