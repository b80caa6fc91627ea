//! Topic modules of the integration tests.

mod bad_input;
mod cli;
mod data;
mod fixtures;
mod golden;
mod properties;
mod real_data;
mod roundtrip;
pub mod util;
