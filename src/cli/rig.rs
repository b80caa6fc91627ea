//! `omg rig inspect CHARACTER`: the joint map omg finds on a user's rig.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};

use omg::rig::{map, Rig, RigJoint};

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
        /// The character: a glTF binary (.glb, its first skin, in its rest pose) or a BVH file (its
        /// skeleton in its first frame).
        character: PathBuf,
        /// Print the map as JSON (joint names) instead.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `omg rig`.
pub fn run(args: RigArgs) -> anyhow::Result<()> {
    match args.command {
        RigCommand::Inspect { character, json } => {
            let rig = read(&character)?;
            let m = map::auto(&rig, &character)?;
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
                print!("{}: {}", character.display(), map::report(&rig, &m));
            }
            Ok(())
        }
    }
}

/// The rig in `path`, by its extension.
fn read(path: &std::path::Path) -> anyhow::Result<Rig> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "glb" => {
            let bytes = std::fs::read(path).with_context(|| format!("{}", path.display()))?;
            Ok(omg::rig::gltf::read(&bytes, path)?)
        }
        "bvh" => {
            // A BVH's offsets need not be a standing pose; its first frame is the one to map.
            let file = omg::io::bvh::read(path, omg::io::bvh::ReadOptions::default())?;
            let mut rest = Vec::new();
            omg::motion::fk::pose_world(&file.skeleton, &file.clip, 0, &mut rest);
            let sk = &file.skeleton;
            Ok(Rig {
                joints: sk
                    .joints()
                    .iter()
                    .enumerate()
                    .zip(rest)
                    .map(|((i, j), w)| RigJoint {
                        name: j.name.clone(),
                        parent: j.parent.map(|p| p.0),
                        rest: w.translation,
                        end: sk.is_leaf(omg::motion::skeleton::JointId(i)).then(|| {
                            w.translation
                                + w.rotation
                                    * sk.end_site_or_default(omg::motion::skeleton::JointId(i))
                        }),
                    })
                    .collect(),
            })
        }
        _ => anyhow::bail!(
            "{}: a rig is read from a .glb or .bvh file (USD and .gltf rigs are not read yet)",
            path.display()
        ),
    }
}
