//! `manifest.json`: every task of a run with what it used and the SHA-256 of each file it wrote;
//! the journal that lets a killed run resume; and the merge of shard manifests.
//!
//! The manifest holds no times or host names, so the same job file, seeds and checkpoint give the
//! same bytes. Paths in it are relative to its own folder.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::generate::compose::Part;
use crate::generate::Source;
use crate::io::atomic::write_atomic;

/// What a written file is: a motion format, or a preview.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FileFormat {
    /// Biovision hierarchy.
    Bvh,
    /// glTF 2.0 binary.
    Glb,
    /// USD ASCII.
    Usda,
    /// A contact sheet.
    Png,
    /// A moving thumbnail.
    Gif,
}

impl FileFormat {
    /// The file name extension, also its name in the manifest.
    pub fn extension(self) -> &'static str {
        match self {
            FileFormat::Bvh => "bvh",
            FileFormat::Glb => "glb",
            FileFormat::Usda => "usda",
            FileFormat::Png => "png",
            FileFormat::Gif => "gif",
        }
    }

    /// The motion format, unless it is a preview.
    pub fn motion(self) -> Option<crate::io::Format> {
        match self {
            FileFormat::Bvh => Some(crate::io::Format::Bvh),
            FileFormat::Glb => Some(crate::io::Format::Glb),
            FileFormat::Usda => Some(crate::io::Format::Usda),
            FileFormat::Png | FileFormat::Gif => None,
        }
    }
}

impl From<crate::io::Format> for FileFormat {
    fn from(f: crate::io::Format) -> FileFormat {
        match f {
            crate::io::Format::Bvh => FileFormat::Bvh,
            crate::io::Format::Glb => FileFormat::Glb,
            crate::io::Format::Usda => FileFormat::Usda,
        }
    }
}

/// One written file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FileRecord {
    /// What it is.
    pub format: FileFormat,
    /// Path relative to the manifest's folder, `/`-separated.
    pub path: String,
    /// SHA-256 of the file's bytes, hex.
    pub sha256: String,
    /// Size in bytes.
    pub bytes: u64,
}

/// The checkpoint a task used.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CheckpointRecord {
    /// `default` (compiled in) or the folder.
    pub name: String,
    /// SHA-256 over its files.
    pub sha256: String,
}

/// How a task ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Every file written.
    Done,
    /// It failed; `error` says why.
    Failed,
}

/// One task of the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskRecord {
    /// Position in the job file's task order.
    pub index: usize,
    /// `<job>/<species>/<slug>-s<seed>` (or `<slug>-s<seed>` for `omg generate`).
    pub id: String,
    /// The job's name.
    pub job: String,
    /// The prompt as given.
    pub prompt: String,
    /// The prompt as embedded for the species.
    pub prompt_used: String,
    /// Its human version, used to find the human motion.
    pub human_prompt: String,
    /// The species.
    pub species: String,
    /// The seed.
    pub seed: u64,
    /// Duration, seconds.
    pub seconds: f64,
    /// Frames per second.
    pub fps: f64,
    /// Frames of every file (`round(seconds × fps)`).
    pub frames: usize,
    /// Root motion removed.
    pub in_place: bool,
    /// Foot-skate cleanup applied.
    pub clean_feet: bool,
    /// The checkpoint.
    pub checkpoint: CheckpointRecord,
    /// The omg version that wrote it.
    pub omg_version: String,
    /// The human motion used (absent if the task failed before choosing one).
    pub human_motion: Option<Source>,
    /// Times the model's motion was repeated to reach the duration.
    pub repeats: usize,
    /// A composed prompt's segments in time order, each with its frames and source (absent for
    /// a single action).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub segments: Vec<Part>,
    /// How the task ended.
    pub status: Status,
    /// Why it failed.
    pub error: Option<String>,
    /// SHA-256 of everything the output depends on: a re-run skips the task only if it matches.
    pub key: String,
    /// The files, in the order of the task's formats.
    pub files: Vec<FileRecord>,
}

/// A run's manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The omg version that wrote it.
    pub omg_version: String,
    /// The job file, as given on the command line.
    pub job_file: String,
    /// Tasks in the whole job file (all shards).
    pub tasks_total: usize,
    /// `I/N` for a shard's manifest, absent for a full or merged one.
    pub shard: Option<String>,
    /// The tasks of this manifest, by index.
    pub tasks: Vec<TaskRecord>,
}

/// SHA-256 of `bytes`, hex.
pub fn sha256(bytes: &[u8]) -> String {
    format!("{:x}", Sha256::digest(bytes))
}

impl Manifest {
    /// Reads a manifest file.
    pub fn read(path: &Path) -> Result<Manifest> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        serde_json::from_slice(&bytes).map_err(|e| {
            Error::parse(
                path,
                e.line(),
                format!("not an omg manifest: {}", e.to_string().to_lowercase()),
            )
        })
    }

    /// Writes it atomically (pretty JSON, a final newline).
    pub fn write(&self, path: &Path) -> Result<()> {
        let mut bytes = serde_json::to_vec_pretty(self).expect("manifest serialises");
        bytes.push(b'\n');
        write_atomic(path, &bytes)
    }

    /// The manifest of all `shards` together, as one full run would have written it. Errors if
    /// they come from different job files or versions, or overlap.
    pub fn merge(shards: &[(PathBuf, Manifest)]) -> Result<Manifest> {
        let Some((first_path, first)) = shards.first() else {
            return Err(Error::Argument("no manifests to merge".into()));
        };
        let mut tasks: BTreeMap<usize, TaskRecord> = BTreeMap::new();
        for (path, m) in shards {
            if m.job_file != first.job_file
                || m.tasks_total != first.tasks_total
                || m.omg_version != first.omg_version
            {
                return Err(Error::invalid(
                    path,
                    format!(
                        "is from another run than {} (job file {:?}, {} tasks, omg {} vs {:?}, {}, {})",
                        first_path.display(),
                        m.job_file,
                        m.tasks_total,
                        m.omg_version,
                        first.job_file,
                        first.tasks_total,
                        first.omg_version
                    ),
                ));
            }
            for t in &m.tasks {
                if let Some(old) = tasks.insert(t.index, t.clone()) {
                    if old != *t {
                        return Err(Error::invalid(
                            path,
                            format!(
                                "task {} ({}) differs from another manifest's",
                                t.index, t.id
                            ),
                        ));
                    }
                }
            }
        }
        Ok(Manifest {
            omg_version: first.omg_version.clone(),
            job_file: first.job_file.clone(),
            tasks_total: first.tasks_total,
            shard: None,
            tasks: tasks.into_values().collect(),
        })
    }
}

/// An append-only log of finished tasks, one JSON record per line, so a killed run can resume.
pub struct Journal {
    file: std::fs::File,
    path: PathBuf,
}

impl Journal {
    /// Opens (creating) the journal at `path` for appending.
    pub fn open(path: &Path) -> Result<Journal> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        Ok(Journal {
            file,
            path: path.to_path_buf(),
        })
    }

    /// Appends `record` as one line.
    pub fn append(&mut self, record: &TaskRecord) -> Result<()> {
        let mut line = serde_json::to_vec(record).expect("record serialises");
        line.push(b'\n');
        self.file
            .write_all(&line)
            .map_err(|e| Error::io(&self.path, e))
    }

    /// The records of the journal at `path` (none if it does not exist). A last line cut short
    /// by a kill is ignored.
    pub fn read(path: &Path) -> Vec<TaskRecord> {
        let Ok(text) = std::fs::read_to_string(path) else {
            return Vec::new();
        };
        text.lines()
            .filter_map(|l| serde_json::from_str(l).ok())
            .collect()
    }
}

/// Whether every file of `record` exists under `out` with its recorded hash.
pub fn files_intact(out: &Path, record: &TaskRecord) -> bool {
    record.status == Status::Done
        && record.files.iter().all(|f| {
            std::fs::read(out.join(&f.path))
                .is_ok_and(|b| b.len() as u64 == f.bytes && sha256(&b) == f.sha256)
        })
}
