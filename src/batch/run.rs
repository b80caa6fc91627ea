//! Running tasks: checkpoints and the text encoder load once, every text is embedded in one pass,
//! tasks run in parallel (rayon, `jobs` threads), each file is written atomically, finished tasks
//! go to the journal, and the manifest is written at the end. Tasks whose files are already there
//! with the recorded hashes (from the manifest or the journal of an earlier, maybe killed, run)
//! are skipped.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use rayon::prelude::*;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::generate::checkpoint::Checkpoint;
use crate::generate::{self, human, Motion, Request, Texts};
use crate::io::{self, atomic::write_atomic, ExportOptions};
use crate::motion::{Clip, Skeleton};
use crate::preview;
use crate::species::Species;
use crate::text::cache::{self as text_cache, CachedEncoder};
use crate::text::encoder::{self, TextEncoder};

use super::jobs::{JobFile, MotionSpec, Task};
use super::manifest::{
    files_intact, sha256, CheckpointRecord, FileRecord, Journal, Manifest, Status, TaskRecord,
};

/// The omg version written into manifests.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// How a run goes.
#[derive(Clone, Debug)]
pub struct Options {
    /// Output folder.
    pub out: PathBuf,
    /// Worker threads.
    pub jobs: usize,
    /// `(i, n)`: run the tasks whose index is `i − 1` modulo `n`.
    pub shard: Option<(usize, usize)>,
    /// Redo every task.
    pub force: bool,
    /// The text model folder, if not the default.
    pub text_model: Option<PathBuf>,
    /// The job file as given (recorded in the manifest).
    pub job_file: String,
    /// Joint names of human motion files, ours → theirs, if not a built-in rig's.
    pub joint_map: Option<std::collections::BTreeMap<String, String>>,
}

/// A progress event, one JSON line each with `--progress json`.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// The run begins.
    Started {
        /// Tasks in this run.
        tasks: usize,
        /// Of which already done.
        skipped: usize,
    },
    /// A task begins.
    TaskStarted {
        /// Its id.
        id: String,
        /// Its index in the job file.
        index: usize,
        /// Tasks in this run.
        total: usize,
    },
    /// A task wrote its files.
    TaskDone {
        /// Its id.
        id: String,
        /// Its index in the job file.
        index: usize,
        /// Tasks in this run.
        total: usize,
        /// Its files, relative to the output folder.
        files: Vec<String>,
    },
    /// A task failed.
    TaskFailed {
        /// Its id.
        id: String,
        /// Its index in the job file.
        index: usize,
        /// Tasks in this run.
        total: usize,
        /// Why.
        error: String,
    },
    /// The run is over.
    Finished {
        /// Tasks done in this run.
        done: usize,
        /// Tasks failed.
        failed: usize,
        /// Tasks skipped as already done.
        skipped: usize,
        /// The manifest written.
        manifest: PathBuf,
    },
}

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    /// Tasks done now.
    pub done: usize,
    /// Tasks failed.
    pub failed: usize,
    /// Tasks skipped as already done.
    pub skipped: usize,
    /// The manifest.
    pub manifest: PathBuf,
}

/// The tasks of `file` this run does: all, or the shard's.
pub fn selected(file: &JobFile, shard: Option<(usize, usize)>) -> Vec<&Task> {
    file.tasks
        .iter()
        .filter(|t| shard.is_none_or(|(i, n)| t.index % n == i - 1))
        .collect()
}

/// The manifest file of a run: `manifest.json`, or `manifest.shard-I-of-N.json`.
pub fn manifest_path(out: &Path, shard: Option<(usize, usize)>) -> PathBuf {
    match shard {
        None => out.join("manifest.json"),
        Some((i, n)) => out.join(format!("manifest.shard-{i}-of-{n}.json")),
    }
}

fn journal_path(out: &Path, shard: Option<(usize, usize)>) -> PathBuf {
    let tag = shard.map_or("all".to_string(), |(i, n)| format!("{i}-of-{n}"));
    out.join(".omg").join(format!("journal-{tag}.jsonl"))
}

/// The output path of `task`'s file in `format`, relative to the output folder.
pub fn file_path(task: &Task, format: io::Format) -> String {
    format!("{}.{}", task.id, format.extension())
}

/// What a task's output depends on, hashed.
fn key(task: &Task, texts: &Texts, checkpoint: &str, motion_hash: &str) -> String {
    let formats: Vec<&str> = task
        .settings
        .formats
        .iter()
        .map(|f| f.extension())
        .collect();
    let mut value = serde_json::json!({
        "omg": VERSION, "checkpoint": checkpoint, "prompt": texts.animal, "human": texts.human,
        "species": task.species.name, "seed": task.seed, "seconds": task.settings.seconds, "fps": task.settings.fps,
        "formats": formats, "in_place": task.settings.in_place, "clean_feet": task.settings.clean_feet,
        "motion": motion_hash,
    });
    // Only when on, so the keys of runs without previews stay what they were.
    if task.settings.previews {
        value["previews"] = serde_json::json!(true);
    }
    sha256(value.to_string().as_bytes())
}

/// Runs the tasks of `file` (its shard) into `opts.out`, reporting each [`Event`] to `report`.
pub fn run(
    file: &JobFile,
    registry: &[Species],
    opts: &Options,
    report: &(dyn Fn(&Event) + Sync),
) -> Result<Summary> {
    let tasks = selected(file, opts.shard);
    let manifest = manifest_path(&opts.out, opts.shard);
    let journal = journal_path(&opts.out, opts.shard);
    let mut previous: HashMap<String, TaskRecord> = HashMap::new();
    if !opts.force {
        if manifest.is_file() {
            for t in Manifest::read(&manifest)?.tasks {
                previous.insert(t.id.clone(), t);
            }
        }
        for t in Journal::read(&journal) {
            previous.insert(t.id.clone(), t);
        }
    }
    let mut checkpoints: BTreeMap<Option<PathBuf>, Checkpoint> = BTreeMap::new();
    for t in &tasks {
        if !checkpoints.contains_key(&t.settings.checkpoint) {
            let ck = Checkpoint::load(t.settings.checkpoint.as_deref())?;
            checkpoints.insert(t.settings.checkpoint.clone(), ck);
        }
    }
    let mut motion_hash: BTreeMap<&MotionSpec, String> = BTreeMap::new();
    for t in &tasks {
        if !motion_hash.contains_key(&t.settings.motion) {
            let h = match &t.settings.motion {
                MotionSpec::File(p) => sha256(&std::fs::read(p).map_err(|e| Error::io(p, e))?),
                MotionSpec::Library => "library".into(),
                MotionSpec::TextOnly => "text-only".into(),
            };
            motion_hash.insert(&t.settings.motion, h);
        }
    }
    let texts: Vec<Texts> = tasks
        .iter()
        .map(|t| generate::texts(&t.prompt, &t.species, registry))
        .collect();
    let keys: Vec<String> = tasks
        .iter()
        .zip(&texts)
        .map(|(t, x)| {
            key(
                t,
                x,
                &checkpoints[&t.settings.checkpoint].sha256,
                &motion_hash[&t.settings.motion],
            )
        })
        .collect();
    let mut records: BTreeMap<usize, TaskRecord> = BTreeMap::new();
    let mut pending = Vec::new();
    for (i, t) in tasks.iter().enumerate() {
        match previous.get(&t.id) {
            Some(r) if r.key == keys[i] && files_intact(&opts.out, r) => {
                records.insert(
                    t.index,
                    TaskRecord {
                        index: t.index,
                        ..r.clone()
                    },
                );
            }
            _ => pending.push(i),
        }
    }
    let skipped = records.len();
    report(&Event::Started {
        tasks: tasks.len(),
        skipped,
    });
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    let mut embeddings: HashMap<String, Vec<f32>> = HashMap::new();
    if !pending.is_empty() {
        let unique: BTreeSet<&str> = pending
            .iter()
            .flat_map(|&i| [texts[i].animal.as_str(), texts[i].human.as_str()])
            .collect();
        let unique: Vec<&str> = unique.into_iter().collect();
        let model = TextEncoder::load(&encoder::locate(opts.text_model.as_deref())?)?;
        let mut cached = CachedEncoder::new(&model, text_cache::default_dir());
        for (text, v) in unique.iter().zip(cached.embed(&unique)?) {
            embeddings.insert(text.to_string(), v);
        }
    }
    let mut clips: BTreeMap<&Path, std::result::Result<Arc<crate::motion::Clip>, String>> =
        BTreeMap::new();
    for &i in &pending {
        if let MotionSpec::File(p) = &tasks[i].settings.motion {
            if !clips.contains_key(p.as_path()) {
                let ck = &checkpoints[&tasks[i].settings.checkpoint];
                let clip = human::load(p, &ck.human.skeleton, opts.joint_map.as_ref())
                    .map(Arc::new)
                    .map_err(|e| e.to_string());
                clips.insert(p, clip);
            }
        }
    }
    let journal = Mutex::new(Journal::open(&journal)?);
    let total = tasks.len();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .build()
        .map_err(|e| Error::Argument(format!("cannot start {} threads: {e}", opts.jobs)))?;
    let done: Vec<TaskRecord> = pool.install(|| {
        pending
            .par_iter()
            .map(|&i| {
                let t = tasks[i];
                report(&Event::TaskStarted {
                    id: t.id.clone(),
                    index: t.index,
                    total,
                });
                let ck = &checkpoints[&t.settings.checkpoint];
                let motion = match &t.settings.motion {
                    MotionSpec::Library => Ok(Motion::Library),
                    MotionSpec::TextOnly => Ok(Motion::TextOnly),
                    MotionSpec::File(p) => clips[p.as_path()]
                        .clone()
                        .map(|c| Motion::Clip(c, p.display().to_string())),
                };
                let mut record = TaskRecord {
                    index: t.index,
                    id: t.id.clone(),
                    job: t.job.clone(),
                    prompt: t.prompt.clone(),
                    prompt_used: texts[i].animal.clone(),
                    human_prompt: texts[i].human.clone(),
                    species: t.species.name.clone(),
                    seed: t.seed,
                    seconds: t.settings.seconds,
                    fps: t.settings.fps,
                    frames: t.settings.frames(),
                    in_place: t.settings.in_place,
                    clean_feet: t.settings.clean_feet,
                    checkpoint: CheckpointRecord {
                        name: ck.name.clone(),
                        sha256: ck.sha256.clone(),
                    },
                    omg_version: VERSION.to_string(),
                    human_motion: None,
                    repeats: 0,
                    status: Status::Done,
                    error: None,
                    key: keys[i].clone(),
                    files: Vec::new(),
                };
                let result = motion.map_err(Error::Argument).and_then(|motion| {
                    run_task(
                        t,
                        &texts[i],
                        motion,
                        ck,
                        &embeddings,
                        &opts.out,
                        &mut record,
                    )
                });
                if let Err(e) = result {
                    record.status = Status::Failed;
                    record.error = Some(e.to_string());
                    record.files.clear();
                }
                let logged = journal.lock().expect("journal lock").append(&record);
                match (&record.status, logged) {
                    (Status::Done, Ok(())) => report(&Event::TaskDone {
                        id: t.id.clone(),
                        index: t.index,
                        total,
                        files: record.files.iter().map(|f| f.path.clone()).collect(),
                    }),
                    (_, logged) => {
                        let error = match logged {
                            Err(e) => e.to_string(),
                            Ok(()) => record.error.clone().unwrap_or_default(),
                        };
                        report(&Event::TaskFailed {
                            id: t.id.clone(),
                            index: t.index,
                            total,
                            error,
                        })
                    }
                }
                record
            })
            .collect()
    });
    let failed = done.iter().filter(|r| r.status == Status::Failed).count();
    let summary = Summary {
        done: done.len() - failed,
        failed,
        skipped,
        manifest: manifest.clone(),
    };
    for r in done {
        records.insert(r.index, r);
    }
    Manifest {
        omg_version: VERSION.to_string(),
        job_file: opts.job_file.clone(),
        tasks_total: file.tasks.len(),
        shard: opts.shard.map(|(i, n)| format!("{i}/{n}")),
        tasks: records.into_values().collect(),
    }
    .write(&manifest)?;
    // A shard's page would overwrite its siblings' on shared storage: shards get theirs from
    // `omg report` once merged.
    if opts.shard.is_none() && tasks.iter().any(|t| t.settings.previews) {
        super::dailies::write(&opts.out)?;
    }
    drop(journal);
    let _ = std::fs::remove_file(journal_path(&opts.out, opts.shard));
    let _ = std::fs::remove_dir(opts.out.join(".omg"));
    report(&Event::Finished {
        done: summary.done,
        failed: summary.failed,
        skipped: summary.skipped,
        manifest: manifest.clone(),
    });
    Ok(summary)
}

/// Generates one task and writes its files, filling `record`.
fn run_task(
    t: &Task,
    texts: &Texts,
    motion: Motion,
    ck: &Checkpoint,
    embeddings: &HashMap<String, Vec<f32>>,
    out: &Path,
    record: &mut TaskRecord,
) -> Result<()> {
    let req = Request {
        prompt: t.prompt.clone(),
        species: t.species.clone(),
        seed: t.seed,
        seconds: t.settings.seconds,
        fps: t.settings.fps,
        in_place: t.settings.in_place,
        clean_feet: t.settings.clean_feet,
        motion,
    };
    let g = generate::generate(
        ck,
        &req,
        &embeddings[&texts.animal],
        &embeddings[&texts.human],
    )?;
    record.human_motion = Some(g.source);
    record.repeats = g.repeats;
    let stem = t.id.rsplit('/').next().unwrap_or(&t.id);
    let options = ExportOptions {
        name: format!("{}_{}", t.species.name, stem.replace('-', "_")),
        ..ExportOptions::default()
    };
    for &format in &t.settings.formats {
        let bytes = io::encode(format, &g.skeleton, &g.clip, &options)?;
        let rel = file_path(t, format);
        let path = out.join(&rel);
        if !path.starts_with(out) {
            return Err(Error::Argument(format!(
                "output path {rel} leaves the output folder"
            )));
        }
        write_atomic(&path, &bytes)?;
        record.files.push(FileRecord {
            format: format.extension().to_string(),
            path: rel,
            sha256: sha256(&bytes),
            bytes: bytes.len() as u64,
        });
    }
    if t.settings.previews {
        for (ext, bytes) in previews(&g.skeleton, &g.clip, &t.prompt)? {
            let rel = format!("{}.{ext}", t.id);
            write_atomic(&out.join(&rel), &bytes)?;
            record.files.push(FileRecord {
                format: ext.to_string(),
                path: rel,
                sha256: sha256(&bytes),
                bytes: bytes.len() as u64,
            });
        }
    }
    Ok(())
}

/// Width and height of a batch task's moving thumbnail, pixels.
pub const THUMBNAIL: (usize, usize) = (240, 180);

/// Frame rate of a batch task's moving thumbnail.
pub const THUMBNAIL_FPS: f64 = 15.0;

/// A task's previews: a 6-frame contact sheet (`png`) and a moving thumbnail (`gif`,
/// [`THUMBNAIL`] at [`THUMBNAIL_FPS`]), captioned with the prompt.
fn previews(
    skeleton: &Skeleton,
    clip: &Clip,
    prompt: &str,
) -> Result<[(&'static str, Vec<u8>); 2]> {
    let sheet = preview::sheet(
        skeleton,
        clip,
        &preview::SheetOptions {
            frames: 6,
            columns: 6,
            cell: (160, 240),
            caption: Some(prompt.to_string()),
            ..preview::SheetOptions::default()
        },
    )?;
    let frames = preview::animation(
        skeleton,
        clip,
        &preview::AnimationOptions {
            fps: THUMBNAIL_FPS,
            size: THUMBNAIL,
            caption: Some(prompt.to_string()),
            ..preview::AnimationOptions::default()
        },
    )?;
    Ok([
        ("png", preview::encode::png(&sheet)?),
        ("gif", preview::encode::gif(&frames, THUMBNAIL_FPS)?),
    ])
}
