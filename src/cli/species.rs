//! `omg species`: the species omg can animate.

use clap::Args;
use serde::Serialize;

/// Arguments of `omg species`.
#[derive(Debug, Args)]
pub struct SpeciesArgs {
    /// Print JSON: `[{"name", "description", "skeleton", "joints", "shoulder_height_m", "synonyms"}]`.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Line {
    name: String,
    description: String,
    skeleton: String,
    joints: usize,
    shoulder_height_m: f64,
    synonyms: Vec<String>,
}

/// Runs `omg species`.
pub fn run(args: SpeciesArgs) -> anyhow::Result<()> {
    let mut lines = Vec::new();
    for s in omg::species::builtin()? {
        let skeleton = s.skeleton()?;
        lines.push(Line {
            shoulder_height_m: (omg::species::shoulder_height(&skeleton) * 1000.0).round() / 1000.0,
            joints: skeleton.len(),
            name: s.name,
            description: s.description,
            skeleton: s.skeleton,
            synonyms: s.synonyms,
        });
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&lines)?);
        return Ok(());
    }
    for l in &lines {
        println!(
            "{:<10} {:>5.2} m  {} ({} joints)  also: {}",
            l.name,
            l.shoulder_height_m,
            l.skeleton,
            l.joints,
            l.synonyms
                .iter()
                .filter(|s| **s != l.name)
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(())
}
