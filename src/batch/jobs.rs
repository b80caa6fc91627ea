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
//! A job may give a timeline as a table instead of (or besides) prompts: each segment a text with
//! `seconds` (its duration) or `start` and `end` (seconds), in order, as `omg generate`'s
//! `text # start # end; …` form reads them (see `crate::text::sequence`):
//!
//! ```toml
//! [[job]]
//! name = "shot-12"
//! species = ["dog"]
//! seconds = 8
//! timeline = [
//!     { text = "a dog walks forward", seconds = 3 },
//!     { text = "sits down", start = 3, end = 8 },
//! ]
//! ```
//!
//! A job may also set `human_motion = "capture.bvh"` (a human motion file driving every task of
//! the job, relative to this file) or `text_only = true` (no human motion: the text-only rollout),
//! and `rig = "character.glb"` (with `rig_map = "map.toml"` when its joints need naming): the
//! motion is then written on that character, as the user's .glb with the animation added and a
//! BVH on its skeleton (see `omg retarget`).

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;
use toml::Spanned;

use crate::error::{Error, Result};
use crate::species::{self, Species};

use super::settings::{Given, Layer, Origin, TaskSettings};
use super::slug;

pub use super::settings::MotionSpec;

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
    rig: Option<Spanned<String>>,
    rig_map: Option<Spanned<String>>,
    out: Option<Spanned<String>>,
}

/// A `[[job]]` entry. It repeats [`Settings`]' fields (less `out`) instead of flattening them:
/// serde's `flatten` cannot be combined with `deny_unknown_fields`, and unknown keys must fail.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JobToml {
    name: Spanned<String>,
    prompts: Option<Spanned<Vec<Spanned<String>>>>,
    timeline: Option<Spanned<Vec<Spanned<SegmentToml>>>>,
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
    rig: Option<Spanned<String>>,
    rig_map: Option<Spanned<String>>,
}

/// One segment of a job's `timeline`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SegmentToml {
    text: Spanned<String>,
    seconds: Option<Spanned<f64>>,
    start: Option<Spanned<f64>>,
    end: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileToml {
    defaults: Option<Settings>,
    job: Option<Vec<Spanned<JobToml>>>,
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
    /// The job's settings (shared by its tasks).
    pub settings: Arc<TaskSettings>,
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

/// Most tasks a job file may expand to, unless `OMG_MAX_TASKS` says otherwise.
pub const MAX_TASKS: usize = 1_000_000;

/// The task limit: `OMG_MAX_TASKS` when it is a whole number, else [`MAX_TASKS`].
pub fn max_tasks() -> usize {
    std::env::var("OMG_MAX_TASKS")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(MAX_TASKS)
}

/// A spanned TOML value as a [`Given`] one.
fn given<T: Clone>(v: &Option<Spanned<T>>) -> Option<Given<T>> {
    v.as_ref()
        .map(|v| Given::new(v.get_ref().clone(), Origin::Offset(v.span().start)))
}

/// A spanned list as a [`Given`] list of [`Given`] items.
fn given_list<T: Clone>(v: &Option<Spanned<Vec<Spanned<T>>>>) -> Option<Given<Vec<Given<T>>>> {
    let item = |x: &Spanned<T>| Given::new(x.get_ref().clone(), Origin::Offset(x.span().start));
    v.as_ref().map(|list| {
        Given::new(
            list.get_ref().iter().map(item).collect(),
            Origin::Offset(list.span().start),
        )
    })
}

/// The settings [`Layer`] of a `[defaults]` or `[[job]]` table (they share these field names);
/// `$resolve` anchors paths at the job file's folder.
macro_rules! layer_of {
    ($t:expr, $resolve:expr) => {
        Layer {
            seconds: given(&$t.seconds),
            fps: given(&$t.fps),
            formats: given_list(&$t.formats),
            seeds: given_list(&$t.seeds),
            in_place: given(&$t.in_place),
            clean_feet: given(&$t.clean_feet),
            previews: given(&$t.previews),
            checkpoint: given(&$t.checkpoint).map(|c| Given {
                value: (c.value != "default").then(|| $resolve(&c.value)),
                at: c.at,
            }),
            human_motion: given(&$t.human_motion).map(|m| Given {
                value: $resolve(&m.value),
                at: m.at,
            }),
            text_only: given(&$t.text_only),
            rig: given(&$t.rig).map(|m| Given {
                value: $resolve(&m.value),
                at: m.at,
            }),
            rig_map: given(&$t.rig_map).map(|m| Given {
                value: $resolve(&m.value),
                at: m.at,
            }),
        }
    };
}

/// Reads and checks a job file against the species `registry`; `overrides` (the command line)
/// take precedence over every table of the file.
pub fn read(path: &Path, registry: &[Species], overrides: &Layer) -> Result<JobFile> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text, path, registry, overrides)
}

/// Parses and checks job file `text`; `path` names it in errors and anchors relative paths.
pub fn parse(text: &str, path: &Path, registry: &[Species], overrides: &Layer) -> Result<JobFile> {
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
    let defaults_layer = layer_of!(defaults, resolve);
    let mut tasks = Vec::new();
    let mut names = HashMap::new();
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
        // Folder names that differ only in case are one folder on macOS and Windows.
        if let Some(other) = names.insert(name.to_ascii_lowercase(), name.clone()) {
            let also = if &other == name {
                String::new()
            } else {
                format!(" (as '{other}'; folder names that differ only in case are one folder on macOS and Windows)")
            };
            return Err(at(
                j.name.span().start,
                format!("job name '{name}' is used twice{also}"),
            ));
        }
        let settings = Arc::new(TaskSettings::resolve(
            &[&defaults_layer, &layer_of!(j, resolve), overrides],
            &|o, m| match o {
                Origin::Offset(o) => at(o, m),
                Origin::Flag => Error::Argument(m),
            },
        )?);
        let species = job_species(j, registry, &at)?;
        // Each prompt with where it was written (a timeline table reads as one more prompt).
        let mut prompts = job_prompts(j, &at)?;
        if let Some(t) = &j.timeline {
            prompts.push((timeline_prompt(t, &at)?, t.span().start));
        }
        if prompts.is_empty() {
            let where_ = j
                .prompts
                .as_ref()
                .map_or(job.span().start, |p| p.span().start);
            return Err(at(
                where_,
                format!("job '{name}' has no prompts (give prompts or a timeline)"),
            ));
        }
        for (p, offset) in &prompts {
            if let Some(bad) = crate::generate::compose::check(p, registry, settings.seconds) {
                return Err(at(*offset, bad));
            }
        }
        let (prompts, offsets): (Vec<String>, Vec<usize>) = prompts.into_iter().unzip();
        let count = prompts.len() * species.len() * settings.seeds.len();
        if tasks.len() + count > max_tasks() {
            return Err(at(
                j.name.span().start,
                format!(
                    "job '{name}' brings the file to {} tasks, over the limit of {} (split the \
                     job file, or raise the limit with OMG_MAX_TASKS)",
                    tasks.len() + count,
                    max_tasks()
                ),
            ));
        }
        let slugs = slug::slugs(&prompts).map_err(|(i, m)| at(offsets[i], m))?;
        for (prompt, slug) in prompts.iter().zip(&slugs) {
            for s in &species {
                for &seed in &settings.seeds {
                    tasks.push(Task {
                        index: tasks.len(),
                        id: format!("{name}/{}/{slug}-s{seed}", s.name),
                        job: name.clone(),
                        prompt: prompt.clone(),
                        species: s.clone(),
                        seed,
                        settings: settings.clone(),
                    });
                }
            }
        }
    }
    // Unique by construction (job names, species, slugs and seeds each are); checked so that no
    // later change can make two tasks share a file, case-insensitively as on macOS and Windows.
    let mut ids = HashSet::with_capacity(tasks.len());
    for t in &tasks {
        if !ids.insert(t.id.to_ascii_lowercase()) {
            return Err(Error::invalid(
                path,
                format!(
                    "two tasks would write '{}' (rename a job or a species)",
                    t.id
                ),
            ));
        }
    }
    Ok(JobFile {
        path: path.to_path_buf(),
        out,
        tasks,
    })
}

/// A job's species, each once, checked against `registry`.
fn job_species(
    j: &JobToml,
    registry: &[Species],
    at: &dyn Fn(usize, String) -> Error,
) -> Result<Vec<Species>> {
    let name = j.name.get_ref();
    if j.species.get_ref().is_empty() {
        return Err(at(
            j.species.span().start,
            format!("job '{name}' has no species"),
        ));
    }
    let mut species: Vec<Species> = Vec::new();
    for s in j.species.get_ref() {
        let found = species::lookup(s.get_ref(), registry).map_err(|m| at(s.span().start, m))?;
        if species.iter().any(|x| x.name == found.name) {
            return Err(at(
                s.span().start,
                format!("species '{}' is listed twice", found.name),
            ));
        }
        species.push(found);
    }
    Ok(species)
}

/// A job's prompts, each checked ([`crate::text::prompt::check`]), with their offsets.
fn job_prompts(j: &JobToml, at: &dyn Fn(usize, String) -> Error) -> Result<Vec<(String, usize)>> {
    let mut prompts = Vec::new();
    for p in j.prompts.iter().flat_map(|p| p.get_ref()) {
        let prompt = p.get_ref();
        if let Some(bad) = crate::text::prompt::check(prompt) {
            return Err(at(p.span().start, bad));
        }
        prompts.push((prompt.clone(), p.span().start));
    }
    Ok(prompts)
}

/// A job's `timeline` table as the prompt that says it (`text # start # end; …` or
/// `text # seconds; …`), each segment checked where it is written.
fn timeline_prompt(
    t: &Spanned<Vec<Spanned<SegmentToml>>>,
    at: &dyn Fn(usize, String) -> Error,
) -> Result<String> {
    if t.get_ref().is_empty() {
        return Err(at(t.span().start, "the timeline has no segments".into()));
    }
    let mut parts = Vec::new();
    for seg in t.get_ref() {
        let s = seg.get_ref();
        let text = s.text.get_ref();
        if let Some(bad) = crate::text::prompt::check(text) {
            return Err(at(s.text.span().start, bad));
        }
        if text.contains(['#', ';']) {
            return Err(at(
                s.text.span().start,
                format!(
                    "segment text {text:?} holds '#' or ';', which separate a timeline's \
                     segments and times (give the times as seconds, or start and end)"
                ),
            ));
        }
        let time = |v: &Spanned<f64>| -> Result<String> {
            let x = *v.get_ref();
            match x.is_finite() && x >= 0.0 {
                true => Ok(x.to_string()),
                false => Err(at(
                    v.span().start,
                    format!("time {x} is not a number of seconds ≥ 0"),
                )),
            }
        };
        let part = match (&s.seconds, &s.start, &s.end) {
            (Some(d), None, None) => format!("{text} # {}", time(d)?),
            (None, Some(a), Some(b)) => format!("{text} # {} # {}", time(a)?, time(b)?),
            _ => {
                return Err(at(
                    seg.span().start,
                    format!(
                        "segment {text:?} needs either seconds (its duration) or start and end \
                         (seconds), not both and not one of start or end alone"
                    ),
                ))
            }
        };
        parts.push(part);
    }
    Ok(parts.join("; "))
}
