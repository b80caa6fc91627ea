//! Datasets from real motion capture: rigs, canonical clips, windows, captions, splits, storage.
//!
//! Nothing here trains or runs a network; the model reads what this module writes.

pub mod rig;
