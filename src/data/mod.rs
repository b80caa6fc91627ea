//! Datasets from real motion capture: rigs, canonical clips, windows, captions, splits, storage.
//!
//! Nothing here trains or runs a network; the model reads what this module writes.

pub mod build;
pub mod canonical;
pub mod caption;
pub mod detect;
pub mod features;
pub mod import;
pub mod rig;
pub mod source;
pub mod split;
pub mod store;
pub mod tracks;
