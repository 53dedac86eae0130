//! The simulator's integration tests: one test binary (one link) with a
//! module per topic.

mod cancel;
mod common;
mod fuzz_scene_toml;
mod physics;
