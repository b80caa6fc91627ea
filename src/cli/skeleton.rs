//! `omg skeleton`: skeleton files from captures, and the built-in skeletons.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use omg::motion::skeleton_file;

/// Arguments of `omg skeleton`.
#[derive(Debug, Args)]
pub struct SkeletonArgs {
    #[command(subcommand)]
    command: SkeletonCommand,
}

#[derive(Debug, Subcommand)]
enum SkeletonCommand {
    /// Derive a skeleton file from a BVH capture, re-posed so its rest pose is one frame of the
    /// capture turned to face +Z; other clips of the same rig then import exactly.
    FromBvh(FromBvhArgs),
    /// List the built-in skeletons.
    List,
}

#[derive(Debug, Args)]
struct FromBvhArgs {
    /// The BVH capture.
    input: PathBuf,
    /// Name of the skeleton (lowercase letters, digits and '-').
    #[arg(long)]
    name: String,
    /// Multiply lengths by this factor (0.01 for centimetres).
    #[arg(long, default_value_t = 1.0)]
    scale: f64,
    /// The frame whose pose becomes the rest pose (a standing frame).
    #[arg(long, default_value_t = 0)]
    frame: usize,
    /// Copy roles (primal joints, end effectors, across, contacts) by name from this skeleton file;
    /// if its root is a child of the capture's root, the capture's dummy root is dropped.
    #[arg(long, value_name = "TOML")]
    roles_from: Option<PathBuf>,
    /// One sentence describing the skeleton.
    #[arg(long, default_value = "")]
    description: String,
    /// Write the skeleton file here instead of standard output.
    #[arg(short, long = "output")]
    output: Option<PathBuf>,
}

/// Runs `omg skeleton`.
pub fn run(args: SkeletonArgs) -> anyhow::Result<()> {
    match args.command {
        SkeletonCommand::List => {
            for (name, _) in skeleton_file::BUILTIN {
                let file = skeleton_file::builtin(name)?;
                println!(
                    "{name:<14} {:>3} joints  {}",
                    file.skeleton.len(),
                    file.description
                );
            }
            Ok(())
        }
        SkeletonCommand::FromBvh(a) => {
            let valid = !a.name.is_empty()
                && a.name
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
            if !valid {
                anyhow::bail!("--name '{}': use lowercase letters, digits and '-'", a.name);
            }
            let template = a
                .roles_from
                .as_deref()
                .map(skeleton_file::load)
                .transpose()?;
            let options = omg::io::bvh::ReadOptions {
                keep_translations: true,
            };
            let bvh = omg::io::bvh::read(&a.input, options)?;
            let file = omg::data::rig::derive(
                &bvh,
                a.scale,
                a.frame,
                &a.name,
                &a.description,
                template.as_ref().map(|t| &t.skeleton),
            )?;
            let header = format!(
                "# Derived by `omg skeleton from-bvh` from {} (frame {}, scale {}).\n",
                a.input.file_name().unwrap_or_default().to_string_lossy(),
                a.frame,
                a.scale
            );
            let text = header + &skeleton_file::to_toml(&file);
            match &a.output {
                Some(path) => omg::io::atomic::write_atomic(path, text.as_bytes())?,
                None => print!("{text}"),
            }
            Ok(())
        }
    }
}
