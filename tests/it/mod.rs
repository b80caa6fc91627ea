//! Topic modules of the integration tests.

mod bad_input;
mod batch;
mod cli;
mod data;
mod eval;
mod farm;
mod fixtures;
mod floor;
mod golden;
mod import;
mod model;
mod preview;
mod prompt;
mod properties;
mod real_data;
mod rig;
mod roundtrip;
mod semantics;
mod text;
mod timeline;
mod train;
pub mod util;
