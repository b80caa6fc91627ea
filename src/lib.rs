//! omg: text to skeletal animal animation (OmniMotionGPT, CVPR 2024).
//!
//! A map of the code:
//! - [`motion`]: the data model. [`Skeleton`], [`Clip`], rotations, forward kinematics, resampling,
//!   skeleton files (`skeletons/*.toml`).
//! - [`io`]: file formats. BVH in and out, glTF binary and USD ASCII out, atomic writes.
//! - [`error`]: the library's [`Error`].
//!
//! The `omg` binary (`src/main.rs`, `src/cli/`) is the only place that uses `anyhow`.

#![deny(missing_docs)]

pub mod batch;
pub mod data;
pub mod error;
pub mod eval;
pub mod generate;
pub mod io;
pub mod model;
pub mod motion;
pub mod rng;
pub mod species;
pub mod text;
pub mod train;

pub use error::{Error, Result};
pub use motion::{Clip, Skeleton};
