//! omg: text to skeletal animal animation (OmniMotionGPT, CVPR 2024).
//!
//! A map of the code, each layer using only the ones above it
//! (motion ← io ← {data, preview} ← species ← text ← model ← {train, generate} ← {batch, eval}
//! ← farm ← the binary's `cli`):
//! - [`motion`]: the data model. [`Skeleton`], [`Clip`], rotations, forward kinematics, resampling,
//!   skeleton files (`skeletons/*.toml`).
//! - [`io`]: file formats. BVH in and out, glTF binary and USD ASCII out, atomic writes.
//! - [`preview`]: contact sheets and animations of a clip (PNG, GIF, MP4), drawn on the CPU.
//! - [`data`]: datasets from real capture: rigs, canonical clips, windows, captions, splits,
//!   statistics, the per-frame tracks a library stores.
//! - [`species`]: the species registry (`species/*.toml`): proportions and prompt nouns.
//! - [`text`]: the sentence encoder (all-MiniLM-L6-v2 in candle), its cache, prompt rewriting.
//! - [`model`]: the OmniMotionGPT network, its features, weights and motion libraries; the
//!   training step's hot path as fused candle ops over hand-written kernels, with the composed
//!   reference beside them.
//! - [`train`]: the training loop, batches, Adam, checkpoints (`omg train`).
//! - [`generate`]: text → animal motion with a checkpoint: its libraries, retrieval, the
//!   network's inference steps, and the post-processing.
//! - [`batch`]: task settings, job files, tasks, manifests, resume, shards (`omg batch`).
//! - [`eval`]: the independent evaluator, metrics, protocols, the semantic suite, and whole
//!   evaluations as `omg eval` runs them ([`eval::run`]).
//! - [`farm`]: submission files for render-farm schedulers (Slurm, Open Job Description).
//! - [`rig`]: a user's character rig and the automatic map of its joints to body parts.
//! - [`rng`]: the seeded generator every stage shares.
//! - [`error`]: the library's [`Error`].
//!
//! The `omg` binary (`src/main.rs`, `src/cli/`) is the only place that uses `anyhow`.

#![deny(missing_docs)]

pub mod batch;
pub mod data;
pub mod error;
pub mod eval;
pub mod farm;
pub mod generate;
pub mod io;
pub mod model;
pub mod motion;
pub mod preview;
pub mod rig;
pub mod rng;
pub mod species;
pub mod text;
pub mod train;

pub use error::{Error, Result};
pub use motion::{Clip, Skeleton};
