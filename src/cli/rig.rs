//! `omg rig inspect CHARACTER`: the joint map omg finds on a user's rig.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use omg::rig::character::Character;
use omg::rig::map;

/// Arguments of `omg rig`.
#[derive(Debug, Args)]
pub struct RigArgs {
    #[command(subcommand)]
    command: RigCommand,
}

#[derive(Debug, Subcommand)]
enum RigCommand {
    /// Print the body parts found on a rig (hips, spine, neck, head, tail, four legs), how each
    /// leg's side was told, and the joints left unmapped with why.
    Inspect {
        /// The character: glTF (.glb or .gltf: its first skin in its rest pose), USD (.usda, or
        /// .usd/.usdc through usdcat: its first Skeleton's rest transforms) or a BVH file (its
        /// skeleton in its first frame).
        character: PathBuf,
        /// Print the map as JSON (joint names) instead.
        #[arg(long)]
        json: bool,
        /// A TOML joint map whose parts replace the automatic ones (see `omg retarget`).
        #[arg(long, value_name = "MAP.toml")]
        joint_map: Option<PathBuf>,
    },
}

/// Runs `omg rig`.
pub fn run(args: RigArgs) -> anyhow::Result<()> {
    match args.command {
        RigCommand::Inspect {
            character,
            json,
            joint_map,
        } => {
            let ch = Character::load_with(&character, joint_map.as_deref())?;
            let (rig, m) = (ch.rig(), &ch.map);
            if json {
                let name = |j: &usize| rig.joints[*j].name.clone();
                let names = |js: &[usize]| js.iter().map(name).collect::<Vec<_>>();
                let legs: Vec<serde_json::Value> = m
                    .legs
                    .iter()
                    .map(|l| {
                        serde_json::json!({
                            "side": l.side, "front": l.front,
                            "joints": names(&l.joints), "side_from": l.side_from,
                        })
                    })
                    .collect();
                let unmapped: Vec<serde_json::Value> = m
                    .unmapped
                    .iter()
                    .map(|(j, why)| serde_json::json!({"joint": name(j), "why": why}))
                    .collect();
                let out = serde_json::json!({
                    "file": character.display().to_string(),
                    "joints": rig.joints.len(),
                    "hips": name(&m.hips), "spine": names(&m.spine), "neck": names(&m.neck),
                    "head": name(&m.head), "tail": names(&m.tail), "legs": legs,
                    "unmapped": unmapped, "warnings": m.warnings,
                });
                println!("{}", serde_json::to_string_pretty(&out)?);
            } else {
                print!("{}: {}", character.display(), map::report(rig, m));
            }
            Ok(())
        }
    }
}
