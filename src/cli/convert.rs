//! `omg convert`: BVH in, BVH / glTF / USD out, with the same world motion (times `--scale`).

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;
use rayon::prelude::*;

use omg::io::{ExportOptions, Format};
use omg::motion::EulerOrder;

use super::InputArgs;

/// Arguments of `omg convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    #[command(flatten)]
    input: InputArgs,
    /// Output file; the format follows the extension (.bvh, .glb, .usda). Repeat for several.
    #[arg(short, long = "output", value_name = "OUTPUT", required = true)]
    outputs: Vec<PathBuf>,
    /// Rotation channel order of the BVH output.
    #[arg(long, default_value_t = EulerOrder::Zxy)]
    order: EulerOrder,
    /// Leave out the skinned proxy mesh in glTF and USD outputs.
    #[arg(long)]
    no_mesh: bool,
}

/// Runs `omg convert`.
pub fn run(args: ConvertArgs) -> anyhow::Result<()> {
    // Check every output before reading anything, so a typo costs nothing.
    for out in &args.outputs {
        Format::of_path(out)?;
    }
    let loaded = args.input.load()?;
    let options = ExportOptions {
        order: args.order,
        mesh: !args.no_mesh,
        name: args.input.stem(),
    };
    args.outputs.par_iter().try_for_each(|out| {
        omg::io::write_file(out, &loaded.skeleton, &loaded.clip, &options)
            .with_context(|| format!("cannot write {}", out.display()))
    })?;
    for out in &args.outputs {
        println!(
            "wrote {} ({} joints, {} frames at {} fps)",
            out.display(),
            loaded.skeleton.len(),
            loaded.clip.frames(),
            loaded.clip.fps()
        );
    }
    Ok(())
}
