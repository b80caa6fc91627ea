//! `omg report DIR`: rebuilds a batch's dailies page (`DIR/index.html`) from `DIR/manifest.json`,
//! e.g. after `omg manifest` merged the shards of a farm run.

use std::path::PathBuf;

use clap::Args;

/// Arguments of `omg report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A batch's output folder holding manifest.json.
    dir: PathBuf,
}

/// Runs `omg report`.
pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    let page = omg::batch::dailies::write(&args.dir)?;
    println!("wrote {}", page.display());
    Ok(())
}
