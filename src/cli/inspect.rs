//! `omg inspect`: joints, frames, fps, duration, bounding box, folded channels and a dropped
//! dummy root of a BVH file;
//! optionally the world joint positions of every frame as JSON.

use std::path::PathBuf;

use clap::Args;
use glam::DVec3;
use serde::Serialize;

use omg::motion::fk;

use super::InputArgs;

/// Arguments of `omg inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    #[command(flatten)]
    input: InputArgs,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// Write the world position of every joint at every frame (metres, Y up) to this JSON file:
    /// `{"fps", "frames", "joints", "parents", "positions": [frame][joint][xyz]}`.
    #[arg(long, value_name = "FILE")]
    positions: Option<PathBuf>,
}

#[derive(Serialize)]
struct Summary {
    file: String,
    joints: Vec<JointLine>,
    frames: usize,
    fps: f64,
    duration_s: f64,
    bounds_min: [f64; 3],
    bounds_max: [f64; 3],
    folded_position_channels: Vec<String>,
    kept_position_channels: Vec<String>,
    /// The file's translation-only dummy root, dropped (its child is the root here).
    dropped_root: Option<String>,
}

#[derive(Serialize)]
struct JointLine {
    name: String,
    parent: Option<String>,
    order: Option<String>,
}

#[derive(Serialize)]
struct Positions<'a> {
    fps: f64,
    frames: usize,
    joints: Vec<&'a str>,
    parents: Vec<i64>,
    positions: Vec<Vec<[f64; 3]>>,
}

/// Runs `omg inspect`.
pub fn run(args: InspectArgs) -> anyhow::Result<()> {
    let loaded = args.input.load()?;
    let (skeleton, clip) = (&loaded.skeleton, &loaded.clip);
    let world = fk::positions(skeleton, clip);
    let (lo, hi) = world
        .iter()
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        });
    let name_of = |ids: &[omg::motion::JointId]| -> Vec<String> {
        ids.iter()
            .map(|&j| skeleton.joint(j).name.clone())
            .collect()
    };
    let summary = Summary {
        file: args.input.input.display().to_string(),
        joints: skeleton
            .joints()
            .iter()
            .zip(&loaded.file.orders)
            .map(|(j, order)| JointLine {
                name: j.name.clone(),
                parent: j.parent.map(|p| skeleton.joint(p).name.clone()),
                order: order.map(|o| o.to_string()),
            })
            .collect(),
        frames: clip.frames(),
        fps: clip.fps(),
        duration_s: clip.duration(),
        bounds_min: lo.to_array(),
        bounds_max: hi.to_array(),
        folded_position_channels: name_of(&loaded.file.folded),
        kept_position_channels: name_of(&loaded.file.kept),
        dropped_root: loaded.file.dropped_root.clone(),
    };
    if let Some(path) = &args.positions {
        let n = skeleton.len();
        let doc = Positions {
            fps: clip.fps(),
            frames: clip.frames(),
            joints: skeleton.joints().iter().map(|j| j.name.as_str()).collect(),
            parents: skeleton.parent_indices(),
            positions: world
                .chunks(n)
                .map(|f| f.iter().map(|p| p.to_array()).collect())
                .collect(),
        };
        omg::io::atomic::write_atomic(path, &serde_json::to_vec(&doc)?)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
        return Ok(());
    }
    print_text(&summary);
    Ok(())
}

fn print_text(s: &Summary) {
    println!("{}", s.file);
    println!(
        "frames: {}  fps: {}  duration: {:.3} s",
        s.frames, s.fps, s.duration_s
    );
    let fmt = |v: [f64; 3]| format!("({:.4}, {:.4}, {:.4})", v[0], v[1], v[2]);
    println!("bounds: {} .. {}", fmt(s.bounds_min), fmt(s.bounds_max));
    println!("joints: {}", s.joints.len());
    for (i, j) in s.joints.iter().enumerate() {
        let parent = j.parent.as_deref().unwrap_or("-");
        let order = j.order.as_deref().unwrap_or("-");
        println!(
            "  {i:>3}  {:<24} parent {:<24} order {order}",
            j.name, parent
        );
    }
    let list = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    println!(
        "folded position channels: {}",
        list(&s.folded_position_channels)
    );
    if let (Some(dummy), Some(root)) = (&s.dropped_root, s.joints.first()) {
        println!(
            "dropped root: '{dummy}' (it never turns and its one child carries the motion; \
             '{}' is the root, with its translation added)",
            root.name
        );
    }
    if !s.kept_position_channels.is_empty() {
        println!(
            "kept position channels: {}",
            list(&s.kept_position_channels)
        );
    }
}
