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
use crate::generate::{self, human, Motion, Texts};
use crate::io;
use crate::motion::Clip;
use crate::species::Species;
use crate::text::cache::{self as text_cache, CachedEncoder};
use crate::text::encoder::{self, TextEncoder};

use super::jobs::{JobFile, MotionSpec, Task};
use super::lock::{Holder, Lock};
use super::manifest::{files_intact, sha256, Journal, Manifest, Status, TaskRecord};
use super::settings::RigSpec;
use super::shard::{selected, Shard};
use super::task::{self, key};
use crate::rig::character::Character;

pub use super::task::file_path;

/// The omg version written into manifests.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// How a run goes.
#[derive(Clone, Debug)]
pub struct Options {
    /// Output folder.
    pub out: PathBuf,
    /// Worker threads.
    pub jobs: usize,
    /// Run only this shard's tasks.
    pub shard: Option<Shard>,
    /// Redo every task.
    pub force: bool,
    /// The text model folder, if not the default.
    pub text_model: Option<PathBuf>,
    /// The job file as given (recorded in the manifest).
    pub job_file: String,
    /// Joint names of human motion files, ours → theirs, if not a built-in rig's.
    pub joint_map: Option<std::collections::BTreeMap<String, String>>,
    /// Write through symbolic links found inside `out` (refused otherwise: they could send
    /// files outside it).
    pub allow_symlinks: bool,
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

/// The manifest file of a run: `manifest.json`, or `manifest.shard-I-of-N.json`.
pub fn manifest_path(out: &Path, shard: Option<Shard>) -> PathBuf {
    match shard {
        None => out.join("manifest.json"),
        Some(s) => out.join(format!("manifest.shard-{}.json", s.tag())),
    }
}

fn journal_path(out: &Path, shard: Option<Shard>) -> PathBuf {
    let tag = shard.map_or("all".to_string(), Shard::tag);
    out.join(".omg").join(format!("journal-{tag}.jsonl"))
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
    // Every input is checked before anything is written, the lock included.
    let inputs = Inputs::load(&tasks, registry)?;
    let clips = human_clips(&tasks, &inputs, opts)?;
    if !opts.allow_symlinks {
        refuse_links(&opts.out)?;
    }
    let tag = opts.shard.map_or("all".to_string(), Shard::tag);
    let me = Holder::this(&|name| std::env::var(name).ok());
    let lock = Lock::acquire(&opts.out, &format!("running-{tag}.json"), &me)?;
    let previous = if opts.force {
        HashMap::new()
    } else {
        previous_records(&manifest, &journal)?
    };
    let mut records: BTreeMap<usize, TaskRecord> = BTreeMap::new();
    let mut pending = Vec::new();
    for (i, t) in tasks.iter().enumerate() {
        match previous.get(&t.id) {
            Some(r) if r.key == inputs.keys[i] && files_intact(&opts.out, r) => {
                let r = TaskRecord {
                    index: t.index,
                    ..r.clone()
                };
                records.insert(t.index, r);
            }
            _ => pending.push(i),
        }
    }
    let skipped = records.len();
    report(&Event::Started {
        tasks: tasks.len(),
        skipped,
    });
    // Temporary files of an earlier run that was killed mid-write (the lock made `opts.out`).
    io::atomic::remove_stale(&opts.out);
    let running = Running {
        tasks: &tasks,
        embeddings: embed_texts(&pending, &inputs.texts, opts)?,
        clips,
        inputs: &inputs,
        journal: Mutex::new(Journal::open(&journal)?),
        out: &opts.out,
        report,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .build()
        .map_err(|e| Error::Argument(format!("cannot start {} threads: {e}", opts.jobs)))?;
    let done: Vec<TaskRecord> =
        pool.install(|| pending.par_iter().map(|&i| running.one(i)).collect());
    drop(running);
    let failed = done.iter().filter(|r| r.status == Status::Failed).count();
    let summary = Summary {
        done: done.len() - failed,
        failed,
        skipped,
        manifest: manifest.clone(),
    };
    records.extend(done.into_iter().map(|r| (r.index, r)));
    Manifest {
        omg_version: VERSION.to_string(),
        job_file: opts.job_file.clone(),
        tasks_total: file.tasks.len(),
        shard: opts.shard.map(|s| s.to_string()),
        tasks: records.into_values().collect(),
    }
    .write(&manifest)?;
    // A shard's page would overwrite its siblings' on shared storage: shards get theirs from
    // `omg report` once merged.
    if opts.shard.is_none() && tasks.iter().any(|t| t.settings.previews) {
        super::dailies::write(&opts.out)?;
    }
    let _ = std::fs::remove_file(&journal);
    drop(lock);
    let _ = std::fs::remove_dir(opts.out.join(".omg"));
    report(&Event::Finished {
        done: summary.done,
        failed: summary.failed,
        skipped: summary.skipped,
        manifest,
    });
    Ok(summary)
}

/// An error naming the first symbolic link found anywhere inside `out` (`out` itself may be
/// one: a farm's mount point often is).
fn refuse_links(out: &Path) -> Result<()> {
    let Some((path, _)) = io::atomic::tree(out)
        .into_iter()
        .find(|(_, kind)| kind.is_symlink())
    else {
        return Ok(());
    };
    let target = std::fs::read_link(&path).map_or_else(|_| "?".into(), |t| t.display().to_string());
    Err(Error::Argument(format!(
        "{} is a symbolic link (to {target}) inside the output folder: files written through it \
         could land outside {}; remove it, or pass --allow-symlinks",
        path.display(),
        out.display()
    )))
}

/// The records of an earlier run into the same folder: its manifest, then its journal (a killed
/// run's finished tasks).
fn previous_records(manifest: &Path, journal: &Path) -> Result<HashMap<String, TaskRecord>> {
    let mut previous = HashMap::new();
    if manifest.is_file() {
        for t in Manifest::read(manifest)?.tasks {
            previous.insert(t.id.clone(), t);
        }
    }
    for t in Journal::read(journal) {
        previous.insert(t.id.clone(), t);
    }
    Ok(previous)
}

/// What the selected tasks share, loaded once: checkpoints, human motion hashes, each task's
/// texts and its key.
struct Inputs {
    checkpoints: BTreeMap<Option<PathBuf>, Checkpoint>,
    characters: BTreeMap<RigSpec, Character>,
    texts: Vec<Texts>,
    keys: Vec<String>,
}

impl Inputs {
    fn load(tasks: &[&Task], registry: &[Species]) -> Result<Inputs> {
        let mut checkpoints = BTreeMap::new();
        let mut motion_hash: BTreeMap<&MotionSpec, String> = BTreeMap::new();
        let mut characters = BTreeMap::new();
        let mut rig_hash: BTreeMap<&RigSpec, String> = BTreeMap::new();
        for t in tasks {
            let s = &t.settings;
            if let Some(r) = s.rig.as_ref().filter(|r| !characters.contains_key(*r)) {
                let ch = Character::load_with(&r.path, r.map.as_deref())?;
                let mut bytes = std::fs::read(&r.path).map_err(|e| Error::io(&r.path, e))?;
                if let Some(m) = &r.map {
                    bytes.extend(std::fs::read(m).map_err(|e| Error::io(m, e))?);
                }
                rig_hash.insert(r, sha256(&bytes));
                characters.insert(r.clone(), ch);
            }
            if !checkpoints.contains_key(&s.checkpoint) {
                let ck = Checkpoint::load(s.checkpoint.as_deref())?;
                checkpoints.insert(s.checkpoint.clone(), ck);
            }
            if !motion_hash.contains_key(&s.motion) {
                let h = match &s.motion {
                    MotionSpec::File(p) => sha256(&std::fs::read(p).map_err(|e| Error::io(p, e))?),
                    MotionSpec::Library => "library".into(),
                    MotionSpec::TextOnly => "text-only".into(),
                };
                motion_hash.insert(&s.motion, h);
            }
        }
        let texts: Vec<Texts> = tasks
            .iter()
            .map(|t| generate::texts(&t.prompt, &t.species, registry))
            .collect();
        let keys = tasks
            .iter()
            .zip(&texts)
            .map(|(t, x)| {
                let ck = &checkpoints[&t.settings.checkpoint];
                let rig = t.settings.rig.as_ref().map(|r| rig_hash[r].as_str());
                key(t, x, &ck.sha256, &motion_hash[&t.settings.motion], rig)
            })
            .collect();
        Ok(Inputs {
            checkpoints,
            characters,
            texts,
            keys,
        })
    }
}

/// Embeddings of every text the `pending` tasks need, in one pass of the text model (none
/// loaded when nothing is pending).
fn embed_texts(
    pending: &[usize],
    texts: &[Texts],
    opts: &Options,
) -> Result<HashMap<String, Vec<f32>>> {
    let mut embeddings = HashMap::new();
    if pending.is_empty() {
        return Ok(embeddings);
    }
    let unique: BTreeSet<&str> = pending.iter().flat_map(|&i| texts[i].all()).collect();
    let unique: Vec<&str> = unique.into_iter().collect();
    let model = TextEncoder::load(&encoder::locate(opts.text_model.as_deref())?)?;
    let mut cached = CachedEncoder::new(&model, text_cache::default_dir());
    for (text, v) in unique.iter().zip(cached.embed(&unique)?) {
        embeddings.insert(text.to_string(), v);
    }
    Ok(embeddings)
}

/// Every human motion file of the selected tasks, each read and checked once, before any task
/// runs: a bad one is bad input (the run stops, nothing written).
fn human_clips<'a>(
    tasks: &[&'a Task],
    inputs: &Inputs,
    opts: &Options,
) -> Result<BTreeMap<&'a Path, Arc<Clip>>> {
    let mut clips = BTreeMap::new();
    for t in tasks {
        let s = &t.settings;
        if let MotionSpec::File(p) = &s.motion {
            if !clips.contains_key(p.as_path()) {
                let ck = &inputs.checkpoints[&s.checkpoint];
                let clip = human::load(p, &ck.human.skeleton, opts.joint_map.as_ref())?;
                clips.insert(p.as_path(), Arc::new(clip));
            }
        }
    }
    Ok(clips)
}

/// The state the parallel tasks of a run share.
struct Running<'a> {
    tasks: &'a [&'a Task],
    inputs: &'a Inputs,
    embeddings: HashMap<String, Vec<f32>>,
    clips: BTreeMap<&'a Path, Arc<Clip>>,
    journal: Mutex<Journal>,
    out: &'a Path,
    report: &'a (dyn Fn(&Event) + Sync),
}

impl Running<'_> {
    /// Runs selected task `i`, journals its record and reports how it ended.
    fn one(&self, i: usize) -> TaskRecord {
        let t = self.tasks[i];
        let total = self.tasks.len();
        (self.report)(&Event::TaskStarted {
            id: t.id.clone(),
            index: t.index,
            total,
        });
        let ck = &self.inputs.checkpoints[&t.settings.checkpoint];
        let texts = &self.inputs.texts[i];
        let mut record = task::record(t, texts, ck, &self.inputs.keys[i]);
        let motion = match &t.settings.motion {
            MotionSpec::Library => Motion::Library,
            MotionSpec::TextOnly => Motion::TextOnly,
            MotionSpec::File(p) => {
                Motion::Clip(self.clips[p.as_path()].clone(), p.display().to_string())
            }
        };
        let character = t.settings.rig.as_ref().map(|r| &self.inputs.characters[r]);
        let result = task::run(
            t,
            motion,
            ck,
            character,
            (texts, &self.embeddings),
            self.out,
            &mut record,
        );
        if let Err(e) = result {
            record.status = Status::Failed;
            record.error = Some(e.to_string());
            record.files.clear();
        }
        let logged = self.journal.lock().expect("journal lock").append(&record);
        let event = match (&record.status, logged) {
            (Status::Done, Ok(())) => Event::TaskDone {
                id: t.id.clone(),
                index: t.index,
                total,
                files: record.files.iter().map(|f| f.path.clone()).collect(),
            },
            (_, logged) => Event::TaskFailed {
                id: t.id.clone(),
                index: t.index,
                total,
                error: match logged {
                    Err(e) => e.to_string(),
                    Ok(()) => record.error.clone().unwrap_or_default(),
                },
            },
        };
        (self.report)(&event);
        record
    }
}
