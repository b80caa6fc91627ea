//! `omg settings`: the task settings' defaults and limits (what a job file or `omg generate`
//! gets when it says nothing), for people and, with `--json`, for front ends such as the add-on.

use clap::Args;
use omg::batch::settings::Defaults;

/// Arguments of `omg settings`.
#[derive(Debug, Args)]
pub struct SettingsArgs {
    /// Print JSON: `{"seconds", "seconds_range", "fps", "fps_range", "formats", "seeds",
    /// "in_place", "clean_feet", "previews"}`.
    #[arg(long)]
    json: bool,
}

/// Runs `omg settings`.
pub fn run(args: SettingsArgs) -> anyhow::Result<()> {
    let d = Defaults::get();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&d)?);
        return Ok(());
    }
    let [s0, s1] = d.seconds_range;
    let [f0, f1] = d.fps_range;
    println!("seconds     {} ({s0} to {s1})", d.seconds);
    println!("fps         {} ({f0} to {f1})", d.fps);
    println!("formats     {}", d.formats.join(", "));
    println!("seeds       {:?}", d.seeds);
    println!("in_place    {}", d.in_place);
    println!("clean_feet  {}", d.clean_feet);
    println!("previews    {}", d.previews);
    Ok(())
}
