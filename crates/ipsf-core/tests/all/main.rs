//! The core crate's integration tests: one test binary (one link) with a
//! module per topic.

mod demosaic;
#[cfg(feature = "dng")]
mod dng;
mod fuzz_readers;
mod interrupt;
mod io;
mod jpeg;
mod transfer;
