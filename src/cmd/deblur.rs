//! `ipsf deblur`: from a photograph to a sharp image.
//!
//! ```text
//! ipsf deblur IN (--kernel K.npy | --radius R [--focus-offset F] [--mu M --angle A]
//!                 | --camera CAMERA.toml [--depth-mm D] [--camera-crop X,Y,W,H])
//!                [--velocity-px-per-s VX,VY [--exposure-s T] | --mu-map MU.npy --angle-map A.npy
//!                 | --velocity-mm-per-s VX,VY,VZ]
//!                [--method wiener|hyper-laplacian|tv|richardson-lucy|bm3d]
//!                [--nsr X | --noise-sigma S | --full-well E --read-noise S] [--iterations N] [--boundary unknown|reflect|periodic]
//!                [--noise-weights] [--transfer T] [--out-transfer T] [--saturation LEVEL|none] [--json]
//!                --out OUT
//! ```
//!
//! Argument parsing around [`ipsf::pipeline`], which does the work (the
//! Python package's `ipsf.deblur` calls the same pipeline). What it did is
//! printed on standard error, one line each (with `--json`, one JSON object
//! on standard output as well).

use std::path::PathBuf;

use anyhow::Context;
use ipsf::core::io::{ImageFormat, WriteOptions, ensure_distinct, write_image};
use ipsf::core::{Limits, Transfer};
use ipsf::pipeline::params::{DEBLUR_PARAMETERS, deblur_method, flag_message, sensor_noise};
use ipsf::pipeline::{
    DeblurRequest, KernelParams, KernelSource, MotionParams, MotionSource, Photo, Saturation,
    deblur_photo, read_motion_map,
};
use ipsf::restore::{Boundary, MethodKind};

/// Arguments of `ipsf deblur`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input image (.png 8/16-bit, .tif/.tiff 8/16-bit or f32, .npy, .jpg,
    /// .dng).
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// Kernel (.npy, odd N x N, sums to 1; normalised with a warning
    /// otherwise).
    #[arg(long, value_name = "K.npy")]
    pub kernel: Option<PathBuf>,
    /// Deblur with the closed-form IPSF of blur radius R = s_b T / 2 (px),
    /// exactly the kernel `ipsf kernel --radius R` computes.
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub radius: Option<f64>,
    /// With --radius: the focus time as a fraction of the half exposure, in
    /// [-1, 1]. By default, 0.
    #[arg(long, value_name = "F", allow_negative_numbers = true)]
    pub focus_offset: Option<f64>,
    /// With --radius: the speed ratio of linear motion (>= 0). By default, 0.
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub mu: Option<f64>,
    /// With --radius and --mu: direction of motion, degrees counter-clockwise
    /// on screen (90 = up). By default, 0.
    #[arg(long, value_name = "A", allow_negative_numbers = true)]
    pub angle: Option<f64>,
    /// Deblur with the kernel(s) of this camera file: one IPSF for a
    /// telecentric lens, a kernel field over the frame for a perspective
    /// lens.
    #[arg(long, value_name = "CAMERA.toml")]
    pub camera: Option<PathBuf>,
    /// With --camera: the object depth, mm. By default, the camera's focus
    /// distance.
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub depth_mm: Option<f64>,
    /// With --camera: the region of the sensor the image shows, X,Y,W,H in
    /// sensor px. By default, the whole sensor.
    #[arg(long, value_name = "X,Y,W,H")]
    pub camera_crop: Option<String>,
    /// Known motion: one image velocity VX,VY in sensor px/s (x right, y
    /// down), so mu = |V| / s_b with s_b = 2 R / T (--radius; T from
    /// --exposure-s) or the camera's (--camera, its own radial image motion
    /// added per pixel). Negative values: --velocity-px-per-s -3,4 or
    /// --velocity-px-per-s=-3,4.
    #[arg(long, value_name = "VX,VY", allow_hyphen_values = true)]
    pub velocity_px_per_s: Option<String>,
    /// With --velocity-px-per-s and --radius: the exposure T, s. By
    /// default, 1.
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub exposure_s: Option<f64>,
    /// Known motion per pixel: the speed ratio map (.npy, the image's
    /// height x width; `ipsf simulate` writes one), with --angle-map.
    #[arg(long, value_name = "MU.npy")]
    pub mu_map: Option<PathBuf>,
    /// With --mu-map: the direction map, degrees counter-clockwise on
    /// screen (.npy, same shape).
    #[arg(long, value_name = "A.npy")]
    pub angle_map: Option<PathBuf>,
    /// Known motion with --camera: an object translating at VX,VY,VZ mm/s
    /// (x right, y down, z away from the camera) at the camera's depth.
    #[arg(long, value_name = "VX,VY,VZ", allow_hyphen_values = true)]
    pub velocity_mm_per_s: Option<String>,
    /// Method: wiener, hyper-laplacian, tv, richardson-lucy or bm3d
    /// (regularised inversion + BM3D collaborative filtering: best quality,
    /// 5x the time of hyper-laplacian at 256^2, 14x at 1024^2; one kernel only). By default,
    /// hyper-laplacian (sparse gradient prior, weight set from the noise),
    /// or wiener when `--nsr` is given.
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
    /// Noise standard deviation on the linear [0, 1] scale (>= 0). By
    /// default, fitted per channel (Poisson-Gaussian: shot and read noise).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub noise_sigma: Option<f64>,
    /// The sensor's full well, electrons (> 0), instead of fitting the
    /// noise: shot noise of variance v / E at a value v on the raw [0, 1]
    /// scale, before white balance (a DNG's white balance and demosaicing
    /// carry it to each channel). With --read-noise.
    #[arg(long, value_name = "E", allow_negative_numbers = true)]
    pub full_well: Option<f64>,
    /// The sensor's read noise on the raw [0, 1] scale (>= 0), with
    /// --full-well.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub read_noise: Option<f64>,
    /// With the noise fitted: weight each pixel's data by its own noise
    /// level (shot noise grows with the signal) instead of one RMS sigma per
    /// channel. Sparse-prior methods only; slower (five conjugate-gradient
    /// steps per iteration), +0.1 to 0.2 dB on shot-noise captures.
    #[arg(long)]
    pub noise_weights: bool,
    /// Keep values outside [0, 1] in the output (a float .npy or .tif keeps
    /// them; 8/16-bit files clip when written). By default the result is
    /// clipped to [0, 1] and the count reported.
    #[arg(long)]
    pub no_clip: bool,
    /// Richardson-Lucy iterations (>= 1). By default, 30.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub iterations: Option<i64>,
    /// What lies beyond the frame: unknown (the scene goes on; those pixels
    /// are unknowns of the solve, seen by no data term), reflect (mirror +
    /// fade, taken as data) or periodic. By default, unknown (Wiener:
    /// reflect, its closed form; unknown makes it a least-squares solve).
    #[arg(long, value_name = "B")]
    pub boundary: Option<Boundary>,
    /// How the input's values encode light: linear (default), srgb or
    /// gamma:G. Deblurring works on linear values.
    #[arg(long, value_name = "T")]
    pub transfer: Option<String>,
    /// How to encode the output. By default, as the input (--transfer).
    #[arg(long, value_name = "T")]
    pub out_transfer: Option<String>,
    /// Stored values at or above this level (on the file's [0, 1] scale)
    /// are saturated: unknown, not data. `none` turns this off. By default,
    /// 1 (the format's maximum).
    #[arg(long, value_name = "LEVEL|none")]
    pub saturation: Option<String>,
    /// Also print what was done as one JSON object on standard output.
    #[arg(long)]
    pub json: bool,
    /// Output image (.png: 16-bit; .tif/.tiff: 16-bit; .npy: f32).
    #[arg(long, value_name = "OUT")]
    pub out: PathBuf,
}

/// The one kernel source the flags name ([`KernelParams::check`]), with
/// its file read ([`ipsf::pipeline::KernelSpec::load`]; neither file may
/// be the output).
fn kernel_source(a: &Args, limits: &Limits) -> anyhow::Result<KernelSource> {
    let params = KernelParams {
        kernel_file: a.kernel.clone(),
        radius: a.radius,
        mu: a.mu,
        angle: a.angle,
        focus_offset: a.focus_offset,
        camera: a.camera.clone(),
        depth_mm: a.depth_mm,
        camera_crop: a.camera_crop.clone(),
        ..KernelParams::default()
    };
    let spec = params.check().map_err(flag_names)?;
    Ok(spec.load(limits, |path| ensure_distinct(path, &a.out))?)
}

/// `VX,VY[,VZ]`: `N` finite numbers separated by commas.
fn parse_numbers<const N: usize>(flag: &str, s: &str) -> anyhow::Result<[f64; N]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .unwrap_or_default();
    match <[f64; N]>::try_from(v) {
        Ok(a) if a.iter().all(|x| x.is_finite()) => Ok(a),
        _ => crate::usage!("--{flag}: expected {N} finite numbers separated by commas, got '{s}'"),
    }
}

/// The one motion source the flags name ([`MotionParams::check`]), with
/// its maps read ([`read_motion_map`]; neither may be the output).
fn motion_source(a: &Args, limits: &Limits) -> anyhow::Result<Option<MotionSource>> {
    let read_map = |p: &Option<PathBuf>| -> anyhow::Result<Option<ndarray::Array2<f64>>> {
        match p {
            None => Ok(None),
            Some(path) => {
                ensure_distinct(path, &a.out)?;
                Ok(Some(read_motion_map(path, limits)?))
            }
        }
    };
    let params = MotionParams {
        velocity_px_per_s: match &a.velocity_px_per_s {
            Some(s) => Some(parse_numbers::<2>("velocity-px-per-s", s)?),
            None => None,
        },
        exposure_s: a.exposure_s,
        mu_map: read_map(&a.mu_map)?,
        angle_map: read_map(&a.angle_map)?,
        velocity_mm_per_s: match &a.velocity_mm_per_s {
            Some(s) => Some(parse_numbers::<3>("velocity-mm-per-s", s)?),
            None => None,
        },
    };
    params.check().map_err(flag_names)
}

/// A parameter error of the library as a usage error naming the flag
/// ([`flag_message`]); errors that name no parameter (a file, the kernel
/// field) are left as they are.
fn flag_names(e: ipsf::core::Error) -> anyhow::Error {
    match flag_message(&e, &DEBLUR_PARAMETERS) {
        Some(text) => anyhow::Error::new(crate::cmd::UsageError(text)),
        None => e.into(),
    }
}

fn transfer_flag(name: &str, v: &Option<String>) -> anyhow::Result<Option<Transfer>> {
    match v {
        None => Ok(None),
        Some(s) => match s.parse::<Transfer>() {
            Ok(t) => Ok(Some(t)),
            Err(ipsf::core::Error::Invalid { message, .. }) => {
                crate::usage!("--{name}: {message}")
            }
            Err(e) => Err(e.into()),
        },
    }
}

/// Runs `ipsf deblur`.
pub fn run(args: Args) -> anyhow::Result<()> {
    // The library names the parameter; the command line names its flag.
    let method = deblur_method(
        args.method,
        args.nsr,
        args.noise_sigma,
        args.iterations,
        args.noise_weights,
    )
    .map_err(flag_names)?;
    let transfer = transfer_flag("transfer", &args.transfer)?.unwrap_or_default();
    let out_transfer = transfer_flag("out-transfer", &args.out_transfer)?;
    let saturation = match &args.saturation {
        None => Saturation::default(),
        Some(s) => match s.parse::<Saturation>() {
            Ok(v) => v,
            Err(e) => crate::usage!("--saturation: {e}"),
        },
    };
    // Fail on bad output paths before the work.
    if !ImageFormat::from_path(&args.out)?.is_writable() {
        crate::usage!(
            "--out {}: JPEG and DNG are inputs only; write .png, .tif or .npy",
            args.out.display()
        );
    }
    let sensor_noise = sensor_noise(args.full_well, args.read_noise, args.noise_sigma, args.nsr)
        .map_err(flag_names)?;
    ensure_distinct(&args.input, &args.out)?;
    let limits = Limits::default();
    let source = kernel_source(&args, &limits)?;
    let motion = motion_source(&args, &limits)?;
    let photo = Photo::read(&args.input, transfer, saturation, &limits)?;
    let req = DeblurRequest {
        kernel: source,
        motion,
        method,
        boundary: args.boundary,
        out_transfer,
        noise_weights: args.noise_weights,
        clip: !args.no_clip,
        sensor_noise,
    };
    let bar = (method.kind() != MethodKind::Wiener)
        .then(|| crate::cmd::progress::bar(0, "deblurring [{bar:30}] {pos}/{len} {elapsed}"));
    let progress = |done: usize, total: usize| {
        if let Some(b) = &bar {
            b.set_length(total as u64);
            b.set_position(done as u64);
        }
    };
    let result = deblur_photo(&photo, &req, &progress)
        .map_err(flag_names)
        .with_context(|| format!("deblurring {}", args.input.display()));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let (out, report) = result?;
    drop(photo);
    for line in report.lines() {
        eprintln!("ipsf: {line}");
    }
    let _ = write_image(&args.out, &out, &WriteOptions::default())?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    }
    Ok(())
}
