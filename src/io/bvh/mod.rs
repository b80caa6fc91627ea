//! BVH (Biovision hierarchy): reading any channel layout and writing a clean, importable file.
//!
//! Conventions of the format: OFFSET is a translation only (no rest rotations), angles are degrees,
//! channel order is multiplication order (`Zrotation Xrotation Yrotation` → `R = Rz·Rx·Ry`).

mod read;
mod write;

pub use read::{parse, read, BvhFile, ReadOptions, CONSTANT_TOLERANCE};
pub use write::{write, WriteOptions};
