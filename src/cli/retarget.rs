//! `omg retarget MOTION --rig CHARACTER -o OUT`: a motion omg reads (its own outputs included)
//! moved onto the user's quadruped character.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;

use omg::io::atomic::write_atomic;
use omg::rig::character::Character;

/// Arguments of `omg retarget`.
#[derive(Debug, Args)]
pub struct RetargetArgs {
    /// The motion: a .bvh, .glb or omg .usda of a quadruped (omg's outputs, a capture).
    motion: PathBuf,
    /// The character to animate: a .glb or .gltf with a skinned mesh (the output is that file,
    /// as a .glb, with the animation added), a USD character (.usda, or .usd/.usdc through
    /// usdcat; the output .usda is a layer over it) or a .bvh skeleton.
    #[arg(long, value_name = "CHARACTER")]
    rig: PathBuf,
    /// Where to write: a .glb, .usda or .bvh file, or a folder (then MOTION-STEM.glb and
    /// MOTION-STEM.usda for a .glb character, plus MOTION-STEM.bvh).
    #[arg(short, long, value_name = "OUT")]
    out: PathBuf,
    /// The animation's name in the .glb (default: the motion's file stem).
    #[arg(long)]
    name: Option<String>,
    /// A TOML file naming the character's joints for body parts (hips, spine, neck, head, tail,
    /// left_front, right_front, left_hind, right_hind), in place of the automatic map.
    #[arg(long, value_name = "MAP.toml")]
    joint_map: Option<PathBuf>,
}

/// Runs `omg retarget`.
pub fn run(args: RetargetArgs) -> anyhow::Result<()> {
    let stem = args
        .motion
        .file_stem()
        .map_or_else(|| "omg".into(), |s| s.to_string_lossy().into_owned());
    let outputs = outputs(&args.out, &stem, &args.rig)?;
    let character = Character::load_with(&args.rig, args.joint_map.as_deref())?;
    let (skeleton, clip) = omg::io::read_motion(&args.motion)?;
    let (moved, fit) = character.retarget(&skeleton, &clip, &args.motion)?;
    let name = args.name.clone().unwrap_or_else(|| stem.clone());
    for out in &outputs {
        let bytes = match out.extension().and_then(|e| e.to_str()) {
            Some("glb") => character.glb(
                &moved,
                &name,
                serde_json::json!({"omg": {
                    "version": env!("CARGO_PKG_VERSION"),
                    "source": args.motion.file_name().map(|n| n.to_string_lossy().into_owned()),
                    "contacts": character.contacts(&moved),
                }}),
            )?,
            Some("usda") => character.usda(&moved, &name, out)?.into_bytes(),
            _ => character.bvh(&moved, &name)?.into_bytes(),
        };
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        write_atomic(out, &bytes)?;
        println!(
            "wrote {} ({} joints of {}, {} frames at {} fps)",
            out.display(),
            moved.joints,
            args.rig.display(),
            moved.frames(),
            moved.fps
        );
    }
    let worst_paw = fit.paws.iter().map(|p| p.0).fold(0.0, f64::max);
    println!(
        "follows the source within {:.3} (root), {:.3} (paws), {:.3} (head) standing hip heights \
         on average; planted paws at most {:.3} over the floor; {} frames with a paw across the \
         body",
        fit.root.0, worst_paw, fit.head.0, fit.planted_lift, fit.side_swaps
    );
    Ok(())
}

/// The files `-o OUT` asks for: OUT itself when it names a .glb, .usda or .bvh, else files in
/// the folder OUT.
fn outputs(out: &Path, stem: &str, rig: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let kind = rig
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let gltf = matches!(kind.as_str(), "glb" | "gltf");
    let usd = gltf || matches!(kind.as_str(), "usda" | "usd" | "usdc");
    match ext.as_deref() {
        Some("glb") if !gltf => bail!(
            "{}: a .glb output needs a .glb or .gltf character (the mesh comes from it); {} is not one",
            out.display(),
            rig.display()
        ),
        Some("usda") if !usd => bail!(
            "{}: a .usda output needs a glTF or USD character (the mesh comes from it); {} is not one",
            out.display(),
            rig.display()
        ),
        Some("glb" | "usda" | "bvh") => Ok(vec![out.to_path_buf()]),
        Some(other) if !out.is_dir() => bail!(
            "{}: unknown output '.{other}' (expected a .glb, .usda or .bvh file, or a folder)",
            out.display()
        ),
        _ => {
            let mut files = Vec::new();
            if gltf {
                files.push(out.join(format!("{stem}.glb")));
            }
            if usd {
                files.push(out.join(format!("{stem}.usda")));
            }
            files.push(out.join(format!("{stem}.bvh")));
            Ok(files)
        }
    }
}
