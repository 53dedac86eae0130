//! `ipsf target`: write a printable calibration target.
//!
//! ```text
//! ipsf target --out TARGET.png [--size WxH] [--seed N]
//! ```
//!
//! Each pixel of the PNG is one cell of the target (0 black, 1 white): see
//! [`ipsf::calib::target`] for the layout. The same size and seed give the
//! same file.

use std::path::PathBuf;

use ipsf::calib::Target;
use ipsf::calib::target::DEFAULT_SIZE_CELLS;
use ipsf::core::io::{ImageFormat, SampleFormat, WriteOptions, write_image};

/// Arguments of `ipsf target`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output PNG; one pixel per cell.
    #[arg(long, value_name = "TARGET.png")]
    pub out: PathBuf,
    /// Cells across and down, `WxH` (or `N` for a square), 72 to 16384 a
    /// side. By default, 1024x768.
    #[arg(long, value_name = "WxH", allow_hyphen_values = true)]
    pub size: Option<String>,
    /// Seed of the random cells. By default, 1.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub seed: Option<i64>,
}

/// Runs `ipsf target`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (w, h) = match &args.size {
        Some(s) => match crate::cmd::simulate::parse_size(s) {
            Some(v) => v,
            None => crate::usage!("--size: expected WxH or N with positive integers, got '{s}'"),
        },
        None => DEFAULT_SIZE_CELLS,
    };
    let seed = match args.seed {
        Some(s) if s < 0 => crate::usage!("--seed: must be >= 0, got {s}"),
        Some(s) => s as u64,
        None => 1,
    };
    if ImageFormat::from_path(&args.out)? != ImageFormat::Png {
        crate::usage!(
            "--out {}: the target is written as a .png",
            args.out.display()
        );
    }
    let target = match Target::generate(w, h, seed) {
        Ok(t) => t,
        Err(e) => crate::usage!("--size: {e}"),
    };
    let report = write_image(
        &args.out,
        &target.to_image(),
        &WriteOptions::with_sample_format(SampleFormat::U8),
    )?;
    debug_assert_eq!(report.clipped, 0);
    eprintln!(
        "ipsf: {}: {w} x {h} cells, seed {seed}; print it so that each cell is 1 to 4 sensor pixels in the shot",
        args.out.display()
    );
    Ok(())
}
