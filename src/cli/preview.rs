//! `omg preview`: a contact sheet (PNG) or an animation (GIF, MP4) of a BVH file or of a batch
//! task, to see a motion without opening a 3-D package.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};

use omg::batch::manifest::Manifest;
use omg::io::atomic::write_atomic;
use omg::preview::{self, encode, scene::Style, AnimationOptions, SheetOptions};
use omg::{Clip, Skeleton};

/// Arguments of `omg preview`.
#[derive(Debug, Args)]
pub struct PreviewArgs {
    /// A BVH, glTF binary (.glb) or USD ASCII (.usda, as omg writes it) file, or a batch's
    /// `manifest.json` with `--task` (its BVH, else its .glb, else its .usda, is previewed).
    input: PathBuf,
    /// The task's id in the manifest (e.g. `a-dog-sits-down-dog-s0`).
    #[arg(long)]
    task: Option<String>,
    /// The picture to write: `.png` (contact sheet), `.gif` or `.mp4` (animation; MP4 needs
    /// ffmpeg on PATH).
    #[arg(short, long)]
    out: PathBuf,
    /// Frames on a contact sheet, evenly spaced from first to last.
    #[arg(long, default_value_t = 9)]
    frames: usize,
    /// Cells per row of a contact sheet (default: all frames in one row).
    #[arg(long)]
    columns: Option<usize>,
    /// Frame rate of an animation.
    #[arg(long, default_value_t = 20.0)]
    fps: f64,
    /// Size of an animation, or of one contact-sheet cell, as WxH pixels
    /// (default 320x240 for animations, 200x300 for cells).
    #[arg(long, value_parser = parse_size)]
    size: Option<(usize, usize)>,
    /// How the body is drawn.
    #[arg(long, value_enum, default_value_t = StyleArg::Body)]
    style: StyleArg,
    /// Caption text (default: the task's prompt for a manifest task, else none).
    #[arg(long)]
    caption: Option<String>,
    /// Multiply the BVH's lengths by this factor (0.01 turns centimetres into metres).
    #[arg(long, default_value_t = 1.0)]
    scale: f64,
}

/// `--style`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum StyleArg {
    /// The proxy body (the glTF / USD files' boxes), shaded.
    Body,
    /// A stick figure.
    Stick,
}

fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("'{s}' is not a size like 320x240");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(format!(
            "size {s} is out of range (1 to 8192 pixels a side)"
        ));
    }
    Ok((w, h))
}

/// Runs `omg preview`.
pub fn run(args: PreviewArgs) -> anyhow::Result<()> {
    if !(args.scale.is_finite() && args.scale > 0.0) {
        bail!("--scale {}: expected a positive number", args.scale);
    }
    let (path, task_caption) = input(&args)?;
    let (skeleton, clip) = read(&path)?;
    let skeleton = with_known_roles(skeleton.scaled(args.scale));
    let clip = clip.scaled(args.scale);
    let caption = args.caption.clone().or(task_caption);
    let style = match args.style {
        StyleArg::Body => Style::Body,
        StyleArg::Stick => Style::Stick,
    };
    let ext = args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("png") => {
            let opts = SheetOptions {
                frames: args.frames.max(1),
                columns: args.columns.unwrap_or(args.frames.max(1)),
                cell: args.size.unwrap_or((200, 300)),
                style,
                caption,
            };
            let sheet = preview::sheet(&skeleton, &clip, &opts)?;
            write_atomic(&args.out, &encode::png(&sheet)?)?;
        }
        Some(e @ ("gif" | "mp4")) => {
            let opts = AnimationOptions {
                fps: args.fps,
                size: args.size.unwrap_or((320, 240)),
                style,
                caption,
            };
            let frames = preview::animation(&skeleton, &clip, &opts)?;
            if e == "gif" {
                write_atomic(&args.out, &encode::gif(&frames, opts.fps)?)?;
            } else {
                encode::mp4(&frames, opts.fps, &args.out)?;
            }
        }
        _ => bail!(
            "{}: unknown preview format (expected .png for a contact sheet, .gif or .mp4 for an animation)",
            args.out.display()
        ),
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The BVH to preview and the caption its task gives: the input itself, or the BVH of the
/// manifest task `--task`.
fn input(args: &PreviewArgs) -> anyhow::Result<(PathBuf, Option<String>)> {
    let is_manifest = args.input.extension().is_some_and(|e| e == "json");
    let Some(id) = &args.task else {
        if is_manifest {
            bail!(
                "{}: a manifest needs --task ID to say which task to preview",
                args.input.display()
            );
        }
        return Ok((args.input.clone(), None));
    };
    let manifest = Manifest::read(&args.input)?;
    omg::batch::dailies::check_version(&manifest, &args.input)?;
    let task = manifest
        .tasks
        .iter()
        .find(|t| &t.id == id)
        .with_context(|| {
            let ids: Vec<&str> = manifest
                .tasks
                .iter()
                .take(5)
                .map(|t| t.id.as_str())
                .collect();
            format!(
                "{}: no task '{id}' (it has {} tasks, e.g. {})",
                args.input.display(),
                manifest.tasks.len(),
                ids.join(", ")
            )
        })?;
    let file = omg::io::Format::ALL
        .iter()
        .find_map(|fmt| task.files.iter().find(|f| f.format.motion() == Some(*fmt)))
        .with_context(|| {
            format!(
                "{}: task '{id}' wrote no .bvh, .glb or .usda file to preview",
                args.input.display()
            )
        })?;
    let dir = args.input.parent().unwrap_or(Path::new("."));
    Ok((dir.join(&file.path), Some(task.prompt.clone())))
}

/// The skeleton and clip of a BVH, .glb or omg .usda file.
fn read(path: &Path) -> anyhow::Result<(Skeleton, Clip)> {
    Ok(omg::io::read_motion(path)?)
}

/// `skeleton` with the roles (limb ends, facing) of the built-in skeleton whose joints have
/// the same names in the same order (every species' rig), so previews show paw trails and
/// frame the body by its heading; as it is otherwise.
fn with_known_roles(skeleton: Skeleton) -> Skeleton {
    for (name, _) in omg::motion::skeleton_file::BUILTIN {
        let Ok(file) = omg::motion::skeleton_file::builtin(name) else {
            continue;
        };
        let same = file.skeleton.len() == skeleton.len()
            && file
                .skeleton
                .joints()
                .iter()
                .zip(skeleton.joints())
                .all(|(a, b)| a.name == b.name);
        if let (true, Some(roles)) = (same, file.skeleton.roles()) {
            if let Ok(s) = skeleton.clone().with_roles(roles.clone()) {
                return s;
            }
        }
    }
    skeleton
}
