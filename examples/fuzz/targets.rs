//! What the fuzzer runs: the seed files of each input kind, and each kind's library entry point
//! with the checks on what it accepts.

use std::path::{Path, PathBuf};

use glam::DVec3;
use omg::batch::{jobs, settings::Layer};
use omg::io::{self, bvh, glb_read, npy, usda_read, ExportOptions, Format};
use omg::motion::{fk, skeleton_file, Clip, Skeleton};
use omg::species::{self, Species};
use omg::train::config::TrainConfig;

/// The kinds of input fuzzed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A BVH capture.
    Bvh,
    /// A batch job file.
    Jobs,
    /// A human motion `.npy` `(T, 22, 3)`.
    Npy,
    /// A skeleton TOML file.
    Skeleton,
    /// A species TOML file.
    Species,
    /// A training config.
    Train,
}

impl Kind {
    /// Every kind, in report order.
    pub const ALL: [Kind; 6] = [
        Kind::Bvh,
        Kind::Jobs,
        Kind::Npy,
        Kind::Skeleton,
        Kind::Species,
        Kind::Train,
    ];

    /// Its name in the report.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Bvh => "bvh",
            Kind::Jobs => "jobs",
            Kind::Npy => "npy",
            Kind::Skeleton => "skeleton",
            Kind::Species => "species",
            Kind::Train => "train",
        }
    }

    /// The file extension its inputs are saved with.
    pub fn extension(self) -> &'static str {
        match self {
            Kind::Bvh => "bvh",
            Kind::Npy => "npy",
            _ => "toml",
        }
    }
}

/// One seed file.
pub struct Seed {
    /// Its kind.
    pub kind: Kind,
    /// Where it came from, for the report.
    pub name: String,
    /// Its bytes.
    pub bytes: Vec<u8>,
}

/// The first `frames` frames of a BVH file's text (the hierarchy whole).
fn first_frames(text: &str, frames: usize) -> String {
    let Some(at) = text.find("Frame Time") else {
        return text.to_string();
    };
    let head = &text[..at];
    let mut lines = text[at..].lines();
    let time = lines.next().unwrap_or("Frame Time: 0.0333333");
    let head = match head.rfind("Frames:") {
        Some(f) => format!("{}Frames: {frames}\n", &head[..f]),
        None => head.to_string(),
    };
    let body: Vec<&str> = lines.take(frames).collect();
    format!("{head}{time}\n{}\n", body.join("\n"))
}

/// Every seed: the project's own files, and the first frames of real captures when the data is
/// present.
pub fn seeds() -> Result<Vec<Seed>, String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    let mut add = |kind: Kind, path: PathBuf| -> Result<(), String> {
        let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        out.push(Seed { kind, name, bytes });
        Ok(())
    };
    for f in [
        "fixtures/tiny.bvh",
        "fixtures/walker.bvh",
        "fixtures/golden/tiny.bvh",
    ] {
        add(Kind::Bvh, root.join(f))?;
    }
    for f in ["quickstart.toml", "contact-sheets.toml", "farm.toml"] {
        add(Kind::Jobs, root.join("pipelines").join(f))?;
    }
    for f in ["train-default.toml", "train-smoke.toml", "train-gait.toml"] {
        add(Kind::Train, root.join("pipelines").join(f))?;
    }
    for f in [
        "smpl22.toml",
        "smal35.toml",
        "human-bandai.toml",
        "dog-mann.toml",
    ] {
        add(Kind::Skeleton, root.join("skeletons").join(f))?;
    }
    for f in ["dog.toml", "horse.toml", "cat.toml"] {
        add(Kind::Species, root.join("species").join(f))?;
    }
    let data = std::env::var_os("OMG_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("../shared/data"));
    for (dir, file) in [
        ("dog-mann", "D1_001_KAN01_001.bvh"),
        ("human-bandai/set1", "dataset-1_bow_active_001.bvh"),
    ] {
        let path = data.join(dir).join(file);
        if let Ok(text) = std::fs::read_to_string(&path) {
            out.push(Seed {
                kind: Kind::Bvh,
                name: file.to_string(),
                bytes: first_frames(&text, 40).into_bytes(),
            });
        }
    }
    // A 12-frame SMPL motion: the rest pose drifting forward.
    let smpl = skeleton_file::builtin("smpl22").map_err(|e| e.to_string())?;
    let rest = smpl.skeleton.rest_positions();
    let data: Vec<f32> = (0..12)
        .flat_map(|f| {
            rest.iter()
                .map(move |p| *p + DVec3::new(0.0, 0.0, 0.05 * f as f64))
        })
        .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    out.push(Seed {
        kind: Kind::Npy,
        name: "smpl-drift.npy".into(),
        bytes: npy::encode_f32(&[12, 22, 3], &data),
    });
    Ok(out)
}

/// What a case did.
pub enum Outcome {
    /// The input was refused with an error (as bad input should be).
    Rejected,
    /// The input was accepted and everything made of it checked out; `kept` when its files
    /// were saved for the real validators.
    Accepted { kept: bool },
    /// A bug: what went wrong.
    Failed(String),
}

/// What every case shares.
pub struct Context {
    work: PathBuf,
    registry: Vec<Species>,
    human: Skeleton,
}

impl Context {
    /// The species registry, the human skeleton of `.npy` motion, and `work` for files a
    /// reader wants on disk.
    pub fn new(work: &Path) -> Result<Context, String> {
        Ok(Context {
            work: work.to_path_buf(),
            registry: species::builtin().map_err(|e| e.to_string())?,
            human: skeleton_file::builtin("human-bandai")
                .map_err(|e| e.to_string())?
                .skeleton,
        })
    }
}

/// Runs one `input` of `kind`; `keep` is a folder for the files of an accepted BVH input.
pub fn run(kind: Kind, input: &[u8], ctx: &Context, keep: Option<&Path>) -> Outcome {
    let path = ctx.work.join(format!("input.{}", kind.extension()));
    if std::fs::write(&path, input).is_err() {
        return Outcome::Failed(format!("cannot write {}", path.display()));
    }
    // `None`: rejected with an error.
    let checked: Option<Check> = match kind {
        Kind::Bvh => bvh_case(&path, keep),
        Kind::Jobs => std::str::from_utf8(input).ok().and_then(|text| {
            jobs::parse(text, &path, &ctx.registry, &Layer::default())
                .ok()
                .map(|f| check_tasks(&f))
        }),
        Kind::Npy => omg::generate::human::load(&path, &ctx.human, None)
            .ok()
            .map(|clip| finite_motion(&ctx.human, &clip)),
        Kind::Skeleton => skeleton_file::load(&path)
            .ok()
            .map(|f| rest_files(&f.skeleton, &path)),
        Kind::Species => std::str::from_utf8(input).ok().and_then(|text| {
            Species::parse(text, &path)
                .and_then(|s| s.skeleton())
                .ok()
                .map(|s| rest_files(&s, &path))
        }),
        Kind::Train => TrainConfig::load(&path).ok().map(|cfg| {
            let gb = cfg.memory_estimate();
            if gb.is_finite() && gb > 0.0 {
                Ok(false)
            } else {
                Err(format!("memory estimate {gb} GB"))
            }
        }),
    };
    match checked {
        None => Outcome::Rejected,
        Some(Ok(kept)) => Outcome::Accepted { kept },
        Some(Err(why)) => Outcome::Failed(why),
    }
}

/// The check of an accepted case: `Ok(kept)` or what went wrong.
type Check = Result<bool, String>;

/// A BVH input read both ways (moving child positions refused and kept); what either accepts
/// must write to every format and read back.
fn bvh_case(path: &Path, keep: Option<&Path>) -> Option<Check> {
    let mut any: Option<Check> = None;
    for keep_translations in [false, true] {
        let Ok(file) = bvh::read(path, bvh::ReadOptions { keep_translations }) else {
            continue;
        };
        // The files of the first reading that accepts are the ones kept.
        let keep = keep.filter(|_| any.is_none());
        let kept = written_files(&file.skeleton, &file.clip, path, keep);
        match (kept, &any) {
            (Err(why), _) => return Some(Err(why)),
            (Ok(k), None) => any = Some(Ok(k)),
            (Ok(_), Some(_)) => {}
        }
    }
    any
}

/// A 3-frame rest clip of `skeleton`, written and read back.
fn rest_files(skeleton: &Skeleton, path: &Path) -> Check {
    let root = skeleton.joints()[0].offset;
    match Clip::rest(skeleton, 30.0, 3, root) {
        Ok(clip) => written_files(skeleton, &clip, path, None),
        Err(e) => Err(format!("an accepted skeleton has no rest clip: {e}")),
    }
}

/// `clip` on `skeleton` encoded in every format; each file must read back with finite motion.
/// The glTF and USD files go to `keep` when given.
fn written_files(skeleton: &Skeleton, clip: &Clip, path: &Path, keep: Option<&Path>) -> Check {
    finite_motion(skeleton, clip)?;
    let options = ExportOptions::default();
    for format in Format::ALL {
        let bytes = io::encode(format, skeleton, clip, &options)
            .map_err(|e| format!("{format:?} writer refused an accepted input: {e}"))?;
        let back = match format {
            Format::Glb => glb_read::read(&bytes, path),
            Format::Usda => {
                let text = String::from_utf8_lossy(&bytes);
                if let Some(word) = non_finite_word(&text) {
                    return Err(format!("the .usda holds the number {word}"));
                }
                usda_read::read(&text, path)
            }
            Format::Bvh => bvh::parse(
                &String::from_utf8_lossy(&bytes),
                path,
                bvh::ReadOptions {
                    keep_translations: true,
                },
            )
            .map(|f| (f.skeleton, f.clip)),
        };
        let (s, c) = back.map_err(|e| format!("our {format:?} file does not read back: {e}"))?;
        finite_motion(&s, &c)?;
        if let Some(dir) = keep {
            if format != Format::Bvh {
                std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
                let file = dir.join(format!("out.{}", format.extension()));
                std::fs::write(file, &bytes).map_err(|e| e.to_string())?;
            }
        }
    }
    Ok(keep.is_some())
}

/// A `nan` or `inf` written as a number in USD text (outside quoted names).
fn non_finite_word(text: &str) -> Option<String> {
    let mut quoted = false;
    let mut word = String::new();
    for c in text.chars().chain(std::iter::once(' ')) {
        if c == '"' {
            quoted = !quoted;
        } else if !quoted && (c.is_ascii_alphanumeric() || c == '-' || c == '.') {
            word.push(c);
            continue;
        }
        let bare = word.trim_start_matches('-').to_ascii_lowercase();
        if matches!(bare.as_str(), "nan" | "inf" | "infinity") {
            return Some(word);
        }
        word.clear();
    }
    None
}

/// World positions of every frame finite.
fn finite_motion(skeleton: &Skeleton, clip: &Clip) -> Check {
    if fk::positions(skeleton, clip).iter().all(|p| p.is_finite()) {
        Ok(false)
    } else {
        Err("accepted motion has non-finite joint positions".into())
    }
}

/// A job file's tasks: ids distinct, within the limit.
fn check_tasks(file: &jobs::JobFile) -> Check {
    let mut ids: Vec<&str> = file.tasks.iter().map(|t| t.id.as_str()).collect();
    ids.sort_unstable();
    let n = ids.len();
    ids.dedup();
    if ids.len() != n {
        return Err("two tasks share an id".into());
    }
    if n > jobs::max_tasks() {
        return Err(format!("{n} tasks, over the limit {}", jobs::max_tasks()));
    }
    Ok(false)
}
