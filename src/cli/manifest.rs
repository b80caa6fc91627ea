//! `omg manifest merge`: one manifest from the manifests of a sharded batch.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use omg::batch::manifest::Manifest;

/// Arguments of `omg manifest`.
#[derive(Debug, Args)]
pub struct ManifestArgs {
    #[command(subcommand)]
    command: ManifestCommand,
}

#[derive(Debug, Subcommand)]
enum ManifestCommand {
    /// Merge shard manifests (manifest.shard-I-of-N.json) into one, as a full run writes it.
    Merge {
        /// The shard manifests.
        #[arg(required = true)]
        manifests: Vec<PathBuf>,
        /// The merged manifest to write.
        #[arg(short, long)]
        out: PathBuf,
        /// Write it even if some tasks of the job file are in none of the inputs.
        #[arg(long)]
        allow_partial: bool,
    },
}

/// Runs `omg manifest`.
pub fn run(args: ManifestArgs) -> anyhow::Result<()> {
    match args.command {
        ManifestCommand::Merge {
            manifests,
            out,
            allow_partial,
        } => {
            let mut read = Vec::new();
            for p in manifests {
                let m = Manifest::read(&p)?;
                read.push((p, m));
            }
            let merged = Manifest::merge(&read)?;
            if merged.tasks.len() != merged.tasks_total && !allow_partial {
                anyhow::bail!(
                    "the manifests hold {} of the job file's {} tasks (a shard is missing; \
                     --allow-partial writes it anyway)",
                    merged.tasks.len(),
                    merged.tasks_total
                );
            }
            merged.write(&out)?;
            let failed = merged
                .tasks
                .iter()
                .filter(|t| t.status == omg::batch::manifest::Status::Failed)
                .count();
            eprintln!(
                "{}: {} tasks ({failed} failed)",
                out.display(),
                merged.tasks.len()
            );
            Ok(())
        }
    }
}
