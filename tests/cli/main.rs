//! The command line end to end: one test binary (one link, one build of
//! the harness) with a module per subcommand or concern.

#[path = "../../crates/ipsf-calib/tests/common/mod.rs"]
mod camera;
#[path = "../common/mod.rs"]
mod common;

mod bad_input;
mod calibrate;
mod deblur;
mod design;
mod interrupt;
mod kernel;
mod metrics;
mod raw_noise;
mod reproduce;
mod simulate;
