//! `ipsf deblur`: non-blind deconvolution of an image with a kernel.
//!
//! ```text
//! ipsf deblur IN --kernel K.npy [--method wiener|hyper-laplacian|tv|richardson-lucy]
//!                [--nsr X | --noise-sigma S] [--iterations N] [--boundary reflect|circular]
//!                --out OUT
//! ```
//!
//! With neither `--nsr` nor `--noise-sigma` the noise sigma is estimated per
//! channel and printed on standard error. A kernel that does not sum to 1 is
//! normalised (with a warning). The result is clipped to `[0, 1]`; the
//! number of clipped values is printed on standard error.

use std::path::PathBuf;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use ipsf::core::io::{WriteOptions, ensure_distinct, read_image, read_kernel, write_image};
use ipsf::core::{Image, Limits};
use ipsf::restore::{
    Boundary, DeblurOptions, Kernel, Method, MethodKind, Noise, WienerNsr, deblur_with_progress,
};

/// Arguments of `ipsf deblur`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input image (.png 8/16-bit, .tif/.tiff 8/16-bit or f32, .npy).
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// Kernel (.npy, odd N x N, sums to 1; normalised with a warning otherwise).
    #[arg(long, value_name = "K.npy")]
    pub kernel: PathBuf,
    /// Method. By default, hyper-laplacian (sparse gradient prior, weight
    /// set from the noise sigma), or wiener when `--nsr` is given.
    #[arg(long, value_name = "METHOD")]
    pub method: Option<MethodKind>,
    /// Constant Wiener noise-to-signal ratio (>= 0; selects wiener when no
    /// method is given; refused with another method).
    #[arg(
        long,
        value_name = "X",
        allow_negative_numbers = true,
        conflicts_with = "noise_sigma"
    )]
    pub nsr: Option<f64>,
    /// Noise standard deviation on the [0, 1] scale (>= 0). By default,
    /// estimated from the image.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub noise_sigma: Option<f64>,
    /// Richardson-Lucy iterations (>= 1). By default, 30.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub iterations: Option<i64>,
    /// Boundary handling: reflect (mirror + fade, default) or circular.
    #[arg(long, value_name = "B")]
    pub boundary: Option<Boundary>,
    /// Output image (.png: 16-bit; .tif/.tiff: 16-bit; .npy: f32).
    #[arg(long, value_name = "OUT")]
    pub out: PathBuf,
}

/// Runs `ipsf deblur`.
pub fn run(args: Args) -> anyhow::Result<()> {
    // `--nsr` is the Wiener filter's parameter: without an explicit method it
    // selects Wiener, so `ipsf deblur IN --kernel K --nsr X --out OUT` is the
    // paper's method.
    let kind = match (args.method, args.nsr) {
        (Some(m), _) => m,
        (None, Some(_)) => MethodKind::Wiener,
        (None, None) => MethodKind::default(),
    };
    let noise = match args.noise_sigma {
        Some(s) if !(s.is_finite() && s >= 0.0) => {
            crate::usage!("--noise-sigma must be a finite number >= 0, got {s}")
        }
        Some(s) => Noise::Sigma(s),
        None => Noise::Estimate,
    };
    let iterations = match args.iterations {
        None => 30,
        Some(n) if n >= 1 => n as usize,
        Some(n) => crate::usage!("--iterations must be at least 1, got {n}"),
    };
    let method = match args.nsr {
        Some(x) if !(x.is_finite() && x >= 0.0) => {
            crate::usage!("--nsr must be a finite number >= 0, got {x}")
        }
        Some(_) if kind != MethodKind::Wiener => {
            crate::usage!("--nsr applies to --method wiener only; use --noise-sigma")
        }
        Some(x) => Method::Wiener {
            nsr: WienerNsr::Constant(x),
        },
        None => kind.with_noise(noise, iterations),
    };
    // Fail on bad output paths before the work.
    ipsf::core::io::ImageFormat::from_path(&args.out)?;
    ensure_distinct(&args.input, &args.out)?;
    ensure_distinct(&args.kernel, &args.out)?;

    let limits = Limits::default();
    let image = read_image(&args.input, &limits)?;
    let array = read_kernel(&args.kernel, &limits)?;
    // Checked once, here, so the error names the kernel file; a kernel whose
    // sum cannot be normalised is bad data (exit 1).
    let kernel = if (array.sum() - 1.0).abs() <= 1e-6 {
        Kernel::new(array).with_context(|| format!("{}", args.kernel.display()))?
    } else {
        let (k, s) = Kernel::normalized(array)
            .map_err(|e| anyhow::anyhow!("{}: {e}", args.kernel.display()))?;
        eprintln!(
            "ipsf: warning: {}: kernel sums to {s}; normalised to 1",
            args.kernel.display()
        );
        k
    };
    kernel
        .check_fits(image.dim())
        .with_context(|| format!("{}", args.kernel.display()))?;
    let opts = DeblurOptions {
        method,
        boundary: args.boundary.unwrap_or_default(),
        ..Default::default()
    };

    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr())
        && method.kind() != MethodKind::Wiener
    {
        let b = ProgressBar::new(0);
        b.set_style(
            ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len}").expect("valid template"),
        );
        b.set_message("deblurring");
        Some(b)
    } else {
        None
    };
    let progress = |done: usize, total: usize| {
        if let Some(b) = &bar {
            b.set_length(total as u64);
            b.set_position(done as u64);
        }
    };
    let (out, report) = deblur_with_progress(&image, &kernel, &opts, &progress)
        .with_context(|| format!("deblurring {}", args.input.display()))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    drop(image);
    if report.estimated && !report.noise_sigma.is_empty() {
        let s: Vec<String> = report
            .noise_sigma
            .iter()
            .map(|s| format!("{s:.5}"))
            .collect();
        eprintln!("ipsf: estimated noise sigma: {}", s.join(", "));
    }
    if report.tiles > 1 {
        eprintln!(
            "ipsf: processed in {} tiles per channel (overlap {} px)",
            report.tiles, report.reach_px
        );
    }
    // Intensities are [0, 1]: clip (all formats) and say how much.
    let mut clipped = 0u64;
    let planes: Vec<_> = out
        .into_planes()
        .into_iter()
        .map(|p| {
            p.mapv(|v| {
                if !(0.0..=1.0).contains(&v) {
                    clipped += 1;
                }
                v.clamp(0.0, 1.0)
            })
        })
        .collect();
    let out = Image::from_planes(planes);
    if clipped > 0 {
        let total = (out.height() * out.width() * out.channels()) as u64;
        eprintln!(
            "ipsf: {}: clipped {clipped} of {total} values ({:.2}%) to [0, 1]",
            args.out.display(),
            100.0 * clipped as f64 / total.max(1) as f64
        );
    }
    let _ = write_image(&args.out, &out, &WriteOptions::default())?;
    Ok(())
}
