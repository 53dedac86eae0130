//! The optics crate's integration tests: one test binary (one link) with a
//! module per topic.

mod camera;
mod datasheet;
mod design;
mod fuzz_camera_toml;
