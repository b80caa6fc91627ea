//! The batch pipeline (`omg batch JOBS.toml`, also behind `omg generate`): job files, output
//! names, running tasks in parallel with resume and shards, and the manifest.
//!
//! - [`settings`]: task settings resolved from defaults, job file and command line.
//! - [`jobs`]: the job file schema and its checks.
//! - [`slug`]: safe file names from prompts.
//! - [`run`]: running the tasks.
//! - [`task`]: one task's key, record, generation and files.
//! - [`shard`]: `--shard I/N`.
//! - [`manifest`]: the manifest, the resume journal and shard merging.
//! - [`lock`]: one live run per shard of an output folder.
//! - [`dailies`]: the `index.html` review page of a run's previews.

pub mod dailies;
pub mod jobs;
pub mod lock;
pub mod manifest;
pub mod run;
pub mod settings;
pub mod shard;
pub mod slug;
pub mod task;
