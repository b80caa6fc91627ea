//! Job files (`omg batch JOBS.toml`): a `[defaults]` table and `[[job]]` entries whose prompts ×
//! species × seeds are the tasks. The whole file is checked before anything loads; every error
//! names the file, line and column.
//!
//! ```toml
//! [defaults]
//! fps = 30                      # frames per second of the output
//! seconds = 6                   # duration; frames = round(seconds × fps)
//! formats = ["bvh", "glb", "usda"]
//! seeds = [0]
//! out = "out/quickstart"        # relative to this file's folder; `--out` overrides
//! in_place = false              # remove the root's horizontal motion
//! clean_feet = true             # foot-skate cleanup during paw contacts (the default)
//! previews = false              # a contact sheet (.png) and a moving thumbnail (.gif) per task
//! checkpoint = "default"        # or a folder `omg train` wrote (relative to this file)
//!
//! [[job]]
//! name = "walks"
//! prompts = ["a dog walks forward", "a dog trots in a circle"]
//! species = ["dog", "fox"]
//! seeds = [1, 2]                # any default can be overridden here, e.g. seconds = 4
//! ```
//!
//! A job may also set `human_motion = "capture.bvh"` (a human motion file driving every task of
//! the job, relative to this file) or `text_only = true` (no human motion: the text-only rollout).

use std::collections::{BTreeSet, HashSet};
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::error::{Error, Result};
use crate::io::Format;
use crate::species::{self, Species};

use super::slug;

/// Settings a job inherits from `[defaults]` and may override.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Settings {
    fps: Option<Spanned<f64>>,
    seconds: Option<Spanned<f64>>,
    formats: Option<Spanned<Vec<Spanned<String>>>>,
    seeds: Option<Spanned<Vec<Spanned<u64>>>>,
    in_place: Option<Spanned<bool>>,
    clean_feet: Option<Spanned<bool>>,
    previews: Option<Spanned<bool>>,
    checkpoint: Option<Spanned<String>>,
    human_motion: Option<Spanned<String>>,
    text_only: Option<Spanned<bool>>,
    out: Option<Spanned<String>>,
}

/// A `[[job]]` entry. It repeats [`Settings`]' fields (less `out`) instead of flattening them:
/// serde's `flatten` cannot be combined with `deny_unknown_fields`, and unknown keys must fail.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JobToml {
    name: Spanned<String>,
    prompts: Spanned<Vec<Spanned<String>>>,
    species: Spanned<Vec<Spanned<String>>>,
    fps: Option<Spanned<f64>>,
    seconds: Option<Spanned<f64>>,
    formats: Option<Spanned<Vec<Spanned<String>>>>,
    seeds: Option<Spanned<Vec<Spanned<u64>>>>,
    in_place: Option<Spanned<bool>>,
    clean_feet: Option<Spanned<bool>>,
    previews: Option<Spanned<bool>>,
    checkpoint: Option<Spanned<String>>,
    human_motion: Option<Spanned<String>>,
    text_only: Option<Spanned<bool>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileToml {
    defaults: Option<Settings>,
    job: Option<Vec<Spanned<JobToml>>>,
}

/// Where a task's human motion comes from.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MotionSpec {
    /// The checkpoint's library.
    Library,
    /// The text-only rollout.
    TextOnly,
    /// A human motion file.
    File(PathBuf),
}

/// One task: a prompt on a species with a seed.
#[derive(Clone, Debug)]
pub struct Task {
    /// Position in the job file's task order (job, prompt, species, seed).
    pub index: usize,
    /// `<job>/<species>/<slug>-s<seed>`, the output path without extension.
    pub id: String,
    /// The job's name.
    pub job: String,
    /// The prompt as written.
    pub prompt: String,
    /// The species.
    pub species: Species,
    /// The seed.
    pub seed: u64,
    /// Duration, seconds.
    pub seconds: f64,
    /// Frames per second.
    pub fps: f64,
    /// Output formats, in the order given.
    pub formats: Vec<Format>,
    /// Root motion removed.
    pub in_place: bool,
    /// Foot-skate cleanup.
    pub clean_feet: bool,
    /// Write a contact sheet and a moving thumbnail beside the task's files.
    pub previews: bool,
    /// `None` for the compiled-in checkpoint.
    pub checkpoint: Option<PathBuf>,
    /// The human motion source.
    pub motion: MotionSpec,
}

/// A checked job file.
#[derive(Clone, Debug)]
pub struct JobFile {
    /// The file.
    pub path: PathBuf,
    /// Its `out` (resolved against the file's folder), if set.
    pub out: Option<PathBuf>,
    /// Every task, in order.
    pub tasks: Vec<Task>,
}

/// Reads and checks a job file against the species `registry`.
pub fn read(path: &Path, registry: &[Species]) -> Result<JobFile> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text, path, registry)
}

/// Parses and checks job file `text`; `path` names it in errors and anchors relative paths.
pub fn parse(text: &str, path: &Path, registry: &[Species]) -> Result<JobFile> {
    let at = |offset: usize, msg: String| Error::at(path, text, offset, msg);
    let file: FileToml = toml::from_str(text).map_err(|e| {
        let message = e.message().trim().to_lowercase().replace('\n', " ");
        at(e.span().map_or(0, |s| s.start), message)
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    let resolve = |p: &str| -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            base.join(p)
        }
    };
    let defaults = file.defaults.unwrap_or_default();
    let jobs = file.job.unwrap_or_default();
    if jobs.is_empty() {
        return Err(Error::invalid(
            path,
            "has no [[job]] entries (each needs name, prompts and species)",
        ));
    }
    let out = defaults.out.as_ref().map(|o| resolve(o.get_ref()));
    let mut tasks = Vec::new();
    let mut names = HashSet::new();
    for job in &jobs {
        let j = job.get_ref();
        let name = j.name.get_ref();
        if !slug::is_name(name) {
            return Err(at(
                j.name.span().start,
                format!(
                    "job name {name:?} is not a plain folder name (use 1 to 64 letters, digits, \
                     '-', '_' or '.', not starting with '.')"
                ),
            ));
        }
        if !names.insert(name.clone()) {
            return Err(at(
                j.name.span().start,
                format!("job name '{name}' is used twice"),
            ));
        }
        let pick = |own: &Option<Spanned<f64>>, def: &Option<Spanned<f64>>, fallback: f64| {
            own.as_ref()
                .or(def.as_ref())
                .map_or((fallback, 0), |v| (*v.get_ref(), v.span().start))
        };
        let (seconds, s_at) = pick(&j.seconds, &defaults.seconds, 6.0);
        let (fps, f_at) = pick(&j.fps, &defaults.fps, 30.0);
        if !(seconds.is_finite() && seconds > 0.0 && seconds <= crate::generate::MAX_SECONDS) {
            return Err(at(
                s_at,
                format!(
                    "seconds = {seconds} (expected more than 0 and at most {})",
                    crate::generate::MAX_SECONDS
                ),
            ));
        }
        if !(fps.is_finite() && (1.0..=crate::generate::MAX_FPS).contains(&fps)) {
            return Err(at(
                f_at,
                format!("fps = {fps} (expected 1 to {})", crate::generate::MAX_FPS),
            ));
        }
        let formats = match j.formats.as_ref().or(defaults.formats.as_ref()) {
            None => vec![Format::Bvh, Format::Glb, Format::Usda],
            Some(list) => {
                if list.get_ref().is_empty() {
                    return Err(at(
                        list.span().start,
                        "formats is empty (expected some of \"bvh\", \"glb\", \"usda\")".into(),
                    ));
                }
                let mut out = Vec::new();
                for f in list.get_ref() {
                    let format = Format::of_name(f.get_ref()).ok_or_else(|| {
                        at(
                            f.span().start,
                            format!(
                                "unknown format {:?} (expected \"bvh\", \"glb\" or \"usda\")",
                                f.get_ref()
                            ),
                        )
                    })?;
                    if !out.contains(&format) {
                        out.push(format);
                    }
                }
                out
            }
        };
        let seeds: Vec<u64> = match j.seeds.as_ref().or(defaults.seeds.as_ref()) {
            None => vec![0],
            Some(list) => {
                if list.get_ref().is_empty() {
                    return Err(at(
                        list.span().start,
                        "seeds is empty (expected a list of whole numbers ≥ 0)".into(),
                    ));
                }
                let mut seen = BTreeSet::new();
                let mut out = Vec::new();
                for s in list.get_ref() {
                    if !seen.insert(*s.get_ref()) {
                        return Err(at(
                            s.span().start,
                            format!("seed {} is listed twice", s.get_ref()),
                        ));
                    }
                    out.push(*s.get_ref());
                }
                out
            }
        };
        let in_place = j
            .in_place
            .as_ref()
            .or(defaults.in_place.as_ref())
            .is_some_and(|v| *v.get_ref());
        let clean_feet = j
            .clean_feet
            .as_ref()
            .or(defaults.clean_feet.as_ref())
            .is_none_or(|v| *v.get_ref());
        let previews = j
            .previews
            .as_ref()
            .or(defaults.previews.as_ref())
            .is_some_and(|v| *v.get_ref());
        let checkpoint = match j.checkpoint.as_ref().or(defaults.checkpoint.as_ref()) {
            Some(c) if c.get_ref() != "default" => {
                let dir = resolve(c.get_ref());
                if !dir.join("model.safetensors").is_file() {
                    return Err(at(
                        c.span().start,
                        format!(
                            "checkpoint {:?}: {} holds no model.safetensors (expected \"default\" \
                             or a folder `omg train` wrote)",
                            c.get_ref(),
                            dir.display()
                        ),
                    ));
                }
                Some(dir)
            }
            _ => None,
        };
        let text_only = j
            .text_only
            .as_ref()
            .or(defaults.text_only.as_ref())
            .is_some_and(|v| *v.get_ref());
        let motion = match j.human_motion.as_ref().or(defaults.human_motion.as_ref()) {
            Some(m) if text_only => {
                return Err(at(
                    m.span().start,
                    "human_motion and text_only = true exclude each other".into(),
                ))
            }
            Some(m) => {
                let file = resolve(m.get_ref());
                if !file.is_file() {
                    return Err(at(
                        m.span().start,
                        format!(
                            "human_motion {:?}: no file at {} (expected a .bvh or .npy file)",
                            m.get_ref(),
                            file.display()
                        ),
                    ));
                }
                MotionSpec::File(file)
            }
            None if text_only => MotionSpec::TextOnly,
            None => MotionSpec::Library,
        };
        if j.prompts.get_ref().is_empty() {
            return Err(at(
                j.prompts.span().start,
                format!("job '{name}' has no prompts"),
            ));
        }
        if j.species.get_ref().is_empty() {
            return Err(at(
                j.species.span().start,
                format!("job '{name}' has no species"),
            ));
        }
        let mut species = Vec::new();
        for s in j.species.get_ref() {
            let found =
                species::lookup(s.get_ref(), registry).map_err(|m| at(s.span().start, m))?;
            if species.iter().any(|x: &Species| x.name == found.name) {
                return Err(at(
                    s.span().start,
                    format!("species '{}' is listed twice", found.name),
                ));
            }
            species.push(found);
        }
        let mut prompts = Vec::new();
        for p in j.prompts.get_ref() {
            let prompt = p.get_ref();
            if let Some(bad) = crate::text::prompt::check(prompt) {
                return Err(at(p.span().start, bad));
            }
            prompts.push(prompt.clone());
        }
        let slugs =
            slug::slugs(&prompts).map_err(|(i, m)| at(j.prompts.get_ref()[i].span().start, m))?;
        for (prompt, slug) in prompts.iter().zip(&slugs) {
            for s in &species {
                for &seed in &seeds {
                    tasks.push(Task {
                        index: tasks.len(),
                        id: format!("{name}/{}/{slug}-s{seed}", s.name),
                        job: name.clone(),
                        prompt: prompt.clone(),
                        species: s.clone(),
                        seed,
                        seconds,
                        fps,
                        formats: formats.clone(),
                        in_place,
                        clean_feet,
                        previews,
                        checkpoint: checkpoint.clone(),
                        motion: motion.clone(),
                    });
                }
            }
        }
    }
    Ok(JobFile {
        path: path.to_path_buf(),
        out,
        tasks,
    })
}
