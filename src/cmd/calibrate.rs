//! `ipsf calibrate`: measure the camera's own kernel from a shot of a target.
//!
//! ```text
//! ipsf calibrate SHOT --target TARGET.png --out K.npy [--size N] [--transfer T] [--json] [--png K.png]
//! ```
//!
//! The shot is decoded to linear values with `--transfer` (colour shots are
//! averaged over their channels: one kernel), saturated pixels (at the
//! format's maximum) are left out, and the stages of [`ipsf::calib`] run in
//! order. The report (terminal lines, or one JSON object with `--json`) gives
//! the best-fitting model IPSF, the L1 distance from it, the mass outside its
//! support, the fit residual and the coverage. Nothing is written on error.
//! The spinner is drawn only when standard error is a terminal.

use std::path::PathBuf;

use anyhow::Context;
use ipsf::calib::{
    CalibrateOptions, Calibration, CalibrationReport, Target, calibrate, linear_shot,
};
use ipsf::core::io::{ImageFormat, ensure_distinct, read_image, write_image, write_kernel_npy};
use ipsf::core::{Image, Limits, Transfer};

/// Arguments of `ipsf calibrate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The photograph of the target (PNG, TIFF, JPEG, DNG or .npy).
    #[arg(value_name = "SHOT")]
    pub shot: PathBuf,
    /// The target file that was printed (from `ipsf target`).
    #[arg(long, value_name = "TARGET.png")]
    pub target: PathBuf,
    /// Output kernel, f64 .npy.
    #[arg(long, value_name = "K.npy")]
    pub out: PathBuf,
    /// Odd kernel side N. By default, 41.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub size: Option<i64>,
    /// How the shot's values encode light: linear, srgb or gamma:G. By
    /// default, linear.
    #[arg(long, value_name = "T")]
    pub transfer: Option<String>,
    /// Print the report as one JSON object on standard output.
    #[arg(long)]
    pub json: bool,
    /// Also write a PNG rendering of the kernel ((k / max k)^(1/3)).
    #[arg(long, value_name = "K.png")]
    pub png: Option<PathBuf>,
}

/// Runs `ipsf calibrate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let limits = Limits::default();
    let size = match args.size {
        None => 41,
        Some(n) if n >= 3 && n % 2 == 1 && (n as u64) <= limits.max_kernel_side as u64 => {
            n as usize
        }
        Some(n) => crate::usage!(
            "--size must be an odd number of at least 3 and at most {}, got {n}",
            limits.max_kernel_side
        ),
    };
    let transfer: Transfer = match &args.transfer {
        Some(t) => t.parse()?,
        None => Transfer::Linear,
    };
    if ImageFormat::from_path(&args.out)? != ImageFormat::Npy {
        crate::usage!(
            "--out {}: the kernel is written as a .npy",
            args.out.display()
        );
    }
    if let Some(p) = &args.png {
        if ImageFormat::from_path(p)? != ImageFormat::Png {
            crate::usage!("--png {}: use a .png file name", p.display());
        }
        ensure_distinct(&args.shot, p)?;
        ensure_distinct(&args.target, p)?;
        ensure_distinct(&args.out, p)?;
    }
    ensure_distinct(&args.shot, &args.out)?;
    ensure_distinct(&args.target, &args.out)?;

    let target_name = args.target.display().to_string();
    let target_img = read_image(&args.target, &limits)?;
    let target = Target::from_image(&target_img, &target_name).map_err(|e| {
        anyhow::anyhow!("{e}; were the shot and --target swapped? (the shot comes first)")
    })?;
    let shot_img = read_image(&args.shot, &limits)?;
    if Target::from_image(&shot_img, "").is_ok() {
        anyhow::bail!(
            "{}: this is a target file, not a photograph of one (were the shot and --target swapped?)",
            args.shot.display()
        );
    }
    let shot = linear_shot(shot_img, transfer);
    let opts = CalibrateOptions {
        size,
        ..CalibrateOptions::default()
    };
    let bar = crate::cmd::progress::bar(0, "{spinner} calibrating: {msg}");
    let cal = calibrate(&shot, &target, &opts, &|stage| {
        bar.set_message(stage.to_string())
    })
    .with_context(|| args.shot.display().to_string());
    bar.finish_and_clear();
    let cal = cal?;
    write_kernel_npy(&args.out, &cal.kernel)?;
    if let Some(p) = &args.png {
        let plane = crate::cmd::kernel::rendering(&cal.kernel);
        if let Err(e) = write_image(p, &Image::gray(plane), &Default::default()) {
            let _ = std::fs::remove_file(&args.out);
            return Err(e.into());
        }
    }
    if cal.edge_mass > 0.01 {
        eprintln!(
            "ipsf: warning: {:.1} % of the kernel's mass is on the edge of the {size} x {size} array; the support may be cut (use a larger --size)",
            100.0 * cal.edge_mass
        );
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&CalibrationReport::new(&cal, size, transfer))?
        );
    } else {
        print_report(&cal, size, &args.out);
    }
    Ok(())
}

fn print_report(c: &Calibration, size: usize, out: &std::path::Path) {
    let r = &c.registration;
    let m = &c.model;
    println!("kernel            {} ({size} x {size})", out.display());
    println!(
        "target            {:.1} % of the frame, {:.2} px per cell, match {:.2}",
        100.0 * r.coverage,
        r.px_per_cell,
        r.match_score
    );
    println!(
        "model IPSF        R = {:.2} px, |focus offset| = {:.3}, centre ({:+.2}, {:+.2}) px",
        m.radius_px, m.focus_offset, m.centre_px.0, m.centre_px.1
    );
    println!("L1 from model     {:.4}", m.l1);
    println!("mass outside      {:.4}", m.mass_outside);
    println!(
        "fit residual      {:.4} (RMS, white-minus-black = 1), {} equations, {} saturated px left out",
        c.residual_rms, c.equations, c.saturated
    );
}
