//! The restore crate's integration tests: one test binary (one link) with a
//! module per topic.

mod common;
mod noise_fit;
mod restore;
mod space_variant;
