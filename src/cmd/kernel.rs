//! `ipsf kernel`: write a pixel-integrated kernel (IPSF, pill box or Levin)
//! as `.npy` (f64), `.png` (a rendering) or `.csv`.
//!
//! ```text
//! ipsf kernel --radius R [--mu M --angle A] [--focus-offset F] [--size N] [--method analytic|numeric] --out K.npy|K.png|K.csv
//! ipsf kernel --levin --max-speed S [--object-speed V] [--radius-static B] [--size N] --out K.npy
//! ipsf kernel --pillbox --radius R [--size N] --out K.npy
//! ```
//!
//! A size that cuts part of the support gives a kernel renormalised to sum 1,
//! and the fraction of the mass that was cut is printed on standard error.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use ipsf::core::{Error, Image, Kernel, Limits};
use ipsf::pipeline::params::{flag_message, kernel_sizing};
use ipsf::psf::{Levin, LinearMotion, NumericOptions, Sizing};

/// How the IPSF of linear motion is computed.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The closed form (the paper's Eq. 12-15 with a focus offset), exactly
    /// pixel-integrated: the more accurate one, and the default.
    Analytic,
    /// Time integration of exact pixel-integrated pill boxes.
    Numeric,
}

/// Arguments of `ipsf kernel`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Blur radius R = s_b T / 2 at the ends of the exposure, px (IPSF and
    /// --pillbox).
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub radius: Option<f64>,
    /// Speed ratio mu = s_m / s_b of linear motion (>= 0). By default, 0.
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub mu: Option<f64>,
    /// Direction of motion, degrees counter-clockwise on screen (90 = up).
    /// By default, 0.
    #[arg(long, value_name = "A", allow_negative_numbers = true)]
    pub angle: Option<f64>,
    /// Focus time as a fraction of the half exposure, in [-1, 1] (0: in
    /// focus at mid-exposure). By default, 0.
    #[arg(long, value_name = "F", allow_negative_numbers = true)]
    pub focus_offset: Option<f64>,
    /// Odd kernel side N. By default, the smallest odd size that holds the
    /// whole support.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub size: Option<i64>,
    /// IPSF method. By default, analytic (the more accurate for linear
    /// motion).
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// Levin et al. 2008 parabolic camera motion instead of a focus sweep.
    #[arg(long)]
    pub levin: bool,
    /// Levin: largest object speed covered, px per exposure (> 0).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub max_speed: Option<f64>,
    /// Levin: the object's horizontal speed along +x, px per exposure. By
    /// default, 0.
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub object_speed: Option<f64>,
    /// Levin: radius of a static depth pill box, px. By default, 0 (none).
    #[arg(long, value_name = "B", allow_negative_numbers = true)]
    pub radius_static: Option<f64>,
    /// A single pill box (uniform disc) of radius R instead of an IPSF.
    #[arg(long, conflicts_with = "levin")]
    pub pillbox: bool,
    /// Output file: .npy (f64, exact), .png (16-bit rendering: value / max,
    /// then gamma 1/3) or .csv (N rows of N values).
    #[arg(long, value_name = "K.npy|K.png|K.csv")]
    pub out: PathBuf,
}

/// Output format, from the extension of `--out`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum OutFormat {
    Npy,
    Png,
    Csv,
}

/// Gamma of the PNG rendering: `(k / max)^(1/3)`, so the faint tails of a
/// `1/r` kernel stay visible next to its peak (at `r = R/2` a static kernel
/// is about `1 / (3.5 R)` of its centre pixel: 0.03 at R = 10 px, shown at
/// 0.31).
const PNG_GAMMA: f64 = 1.0 / 3.0;

fn out_format(path: &Path) -> anyhow::Result<OutFormat> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    Ok(match ext.as_deref() {
        Some("npy") => OutFormat::Npy,
        Some("png") => OutFormat::Png,
        Some("csv") => OutFormat::Csv,
        _ => crate::usage!(
            "--out {}: use a .npy, .png or .csv file name",
            path.display()
        ),
    })
}

/// What to compute, validated.
#[derive(Debug)]
enum Request {
    Ipsf(LinearMotion, Method),
    Levin(Levin),
    Pillbox(f64),
}

fn finite(name: &str, v: f64) -> anyhow::Result<f64> {
    if !v.is_finite() {
        crate::usage!("--{name} must be a finite number, got {v:?}");
    }
    Ok(v)
}

/// Checks the flags that belong to one kind of kernel and not another, and
/// every value, and returns the request.
fn request(a: &Args) -> anyhow::Result<Request> {
    let ipsf_flags = [
        ("mu", a.mu.is_some()),
        ("angle", a.angle.is_some()),
        ("focus-offset", a.focus_offset.is_some()),
        ("method", a.method.is_some()),
    ];
    let levin_flags = [
        ("max-speed", a.max_speed.is_some()),
        ("object-speed", a.object_speed.is_some()),
        ("radius-static", a.radius_static.is_some()),
    ];
    if a.levin {
        if let Some((f, _)) = ipsf_flags
            .iter()
            .chain([("radius", a.radius.is_some())].iter())
            .find(|(_, s)| *s)
        {
            crate::usage!(
                "--{f} does not apply to --levin (use --max-speed, --object-speed, --radius-static)"
            );
        }
        let Some(s) = a.max_speed else {
            crate::usage!("--levin needs --max-speed S (px per exposure)");
        };
        let s = finite("max-speed", s)?;
        if s <= 0.0 {
            crate::usage!("--max-speed must be > 0 px per exposure, got {s:?}");
        }
        let v = finite("object-speed", a.object_speed.unwrap_or(0.0))?;
        let b = finite("radius-static", a.radius_static.unwrap_or(0.0))?;
        if b < 0.0 {
            crate::usage!("--radius-static must be >= 0 px, got {b:?}");
        }
        return Ok(Request::Levin(Levin {
            max_speed_px: s,
            object_speed_px: v,
            static_radius_px: b,
        }));
    }
    if let Some((f, _)) = levin_flags.iter().find(|(_, s)| *s) {
        crate::usage!("--{f} applies only with --levin");
    }
    let Some(r) = a.radius else {
        crate::usage!("give --radius R (px), or --levin --max-speed S");
    };
    let r = finite("radius", r)?;
    if r <= 0.0 {
        crate::usage!("--radius must be > 0 px, got {r:?}");
    }
    if a.pillbox {
        if let Some((f, _)) = ipsf_flags.iter().find(|(_, s)| *s) {
            crate::usage!("--{f} does not apply to --pillbox");
        }
        return Ok(Request::Pillbox(r));
    }
    let mu = finite("mu", a.mu.unwrap_or(0.0))?;
    if mu < 0.0 {
        crate::usage!("--mu must be >= 0 (reverse the motion with --angle), got {mu:?}");
    }
    if mu > 1.0 {
        // The design condition mu <= 1: above it the moving point's IPSF
        // departs from the static one, so one kernel cannot deblur it well.
        eprintln!(
            "ipsf: warning: mu = {mu} > 1: the blur centre leaves the blur disc; a capture with this motion cannot be deblurred well with the static kernel"
        );
    }
    let angle = finite("angle", a.angle.unwrap_or(0.0))?;
    let f = finite("focus-offset", a.focus_offset.unwrap_or(0.0))?;
    if !(-1.0..=1.0).contains(&f) {
        crate::usage!("--focus-offset must be in [-1, 1], got {f:?}");
    }
    let motion = LinearMotion {
        radius_px: r,
        mu,
        angle_deg: angle,
        focus_offset: f,
    };
    Ok(Request::Ipsf(motion, a.method.unwrap_or(Method::Analytic)))
}

/// The parameters of `ipsf kernel` that the library's messages name, in
/// the library's snake case.
const PARAMETERS: [&str; 8] = [
    "radius",
    "mu",
    "angle",
    "focus_offset",
    "size",
    "max_speed",
    "object_speed",
    "radius_static",
];

/// A parameter error of the library as a usage error naming the flag
/// ([`flag_message`]); other errors are left as they are.
fn flag_names(e: Error) -> anyhow::Error {
    match flag_message(&e, &PARAMETERS) {
        Some(text) => anyhow::Error::new(crate::cmd::UsageError(text)),
        None => e.into(),
    }
}

/// The sizing of `--size` ([`kernel_sizing`]).
fn sizing(size: Option<i64>, limits: Limits) -> anyhow::Result<Sizing> {
    kernel_sizing(size, limits).map_err(flag_names)
}

/// Runs `ipsf kernel`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let format = out_format(&args.out)?;
    let req = request(&args)?;
    let sizing = sizing(args.size, Limits::default())?;
    let (k, what) = match &req {
        Request::Ipsf(m, Method::Analytic) => {
            (ipsf::psf::ipsf_analytic(m, &sizing), "analytic IPSF")
        }
        Request::Ipsf(m, Method::Numeric) => (
            ipsf::psf::ipsf_numeric_linear(m, &sizing, &NumericOptions::default()),
            "numeric IPSF",
        ),
        Request::Levin(p) => (ipsf::psf::levin(p, &sizing), "Levin kernel"),
        Request::Pillbox(r) => (ipsf::psf::pillbox(*r, &sizing), "pill box"),
    };
    let k = match k {
        // A support too large for the limits is the parameters' fault.
        Err(Error::TooLarge { message, .. }) => crate::usage!("{message}"),
        other => other.map_err(flag_names)?,
    };
    write_kernel(&args.out, format, &k.kernel)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let n = k.kernel.nrows();
    if k.full_side > n {
        eprintln!(
            "ipsf kernel: --size {n} cuts {:.6} of the mass ({:.4}%); the whole support needs {} x {}; the kernel was renormalised to sum 1",
            k.cut_fraction,
            100.0 * k.cut_fraction,
            k.full_side,
            k.full_side
        );
    }
    println!(
        "{}: {n} x {n} {what} ({})",
        args.out.display(),
        describe(&req)
    );
    Ok(())
}

fn describe(req: &Request) -> String {
    match req {
        Request::Ipsf(m, _) => format!(
            "R = {} px, mu = {}, angle = {} deg, focus offset = {}",
            m.radius_px, m.mu, m.angle_deg, m.focus_offset
        ),
        Request::Levin(p) => format!(
            "max speed = {} px, object speed = {} px, static radius = {} px",
            p.max_speed_px, p.object_speed_px, p.static_radius_px
        ),
        Request::Pillbox(r) => format!("R = {r} px"),
    }
}

fn write_kernel(path: &Path, format: OutFormat, k: &Kernel) -> anyhow::Result<()> {
    match format {
        OutFormat::Npy => ipsf::core::io::write_kernel_npy(path, k)?,
        OutFormat::Csv => ipsf::core::io::write_bytes_atomic(path, csv(k).as_bytes())?,
        OutFormat::Png => {
            let report =
                ipsf::core::io::write_image(path, &Image::gray(rendering(k)), &Default::default())?;
            debug_assert_eq!(report.clipped, 0);
        }
    }
    Ok(())
}

/// `N` lines of `N` comma-separated values, each printed so it reads back
/// to the same `f64`. Numbers only, so no quoting: written by hand as the
/// experiments' tables are (the `csv` crate measured against them gave the
/// same bytes in the same time; see `ipsf-experiments`' `table.rs`).
fn csv(k: &Kernel) -> String {
    let mut s = String::with_capacity(k.len() * 24);
    for row in k.rows() {
        for (j, v) in row.iter().enumerate() {
            if j > 0 {
                s.push(',');
            }
            write!(s, "{v}").expect("writing to a String");
        }
        s.push('\n');
    }
    s
}

/// The PNG rendering: `(k / max k)^(1/3)` in `[0, 1]`.
pub(crate) fn rendering(k: &Kernel) -> ipsf::core::Plane {
    let max = k.iter().copied().fold(0.0, f64::max);
    k.mapv(|v| {
        if max > 0.0 {
            (v / max).clamp(0.0, 1.0).powf(PNG_GAMMA) as f32
        } else {
            0.0
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trips() {
        let k = Kernel::from_shape_vec(
            (3, 3),
            vec![
                0.1,
                1.0 / 3.0,
                0.0,
                1e-300,
                0.5,
                2.0f64.sqrt(),
                0.0,
                0.0,
                7.0,
            ],
        )
        .unwrap();
        let text = csv(&k);
        let back: Vec<f64> = text
            .lines()
            .flat_map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()))
            .collect();
        assert_eq!(text.lines().count(), 3);
        assert_eq!(back, k.iter().copied().collect::<Vec<_>>());
    }

    #[test]
    fn rendering_is_normalised_with_gamma() {
        let k = Kernel::from_shape_vec((1, 3), vec![0.0, 0.25, 1.0]).unwrap();
        let r = rendering(&k);
        assert_eq!(r[[0, 2]], 1.0);
        assert!((r[[0, 1]] as f64 - 0.25f64.powf(1.0 / 3.0)).abs() < 1e-6);
        assert_eq!(r[[0, 0]], 0.0);
    }
}
