//! Photographs: the deblurring pipeline (`ipsf_pipeline`, the one the
//! command line's `ipsf deblur` calls), image files, the calibration target
//! and calibration (`ipsf_calib`, as `ipsf target` and `ipsf calibrate`),
//! and the Poisson-Gaussian noise fit the pipeline uses.
//!
//! Every argument is checked here, before the image array is copied: the
//! method flags ([`deblur_method`]), transfer functions, the
//! saturation level, and the kernel source with the command line's rules
//! (exactly one of a kernel, a radius, a camera file; the motion only with
//! a radius; the depth and crop only with a camera). Parameters are named
//! as Python spells them (`noise_sigma`, `camera_crop`).

use std::path::PathBuf;

use ipsf_calib::{CalibError, CalibrateOptions, CalibrationReport, Target, linear_shot};
use ipsf_core::io::{WriteOptions, read_image};
use ipsf_core::{Error, Image, Limits, Transfer};
use ipsf_pipeline::params::{deblur_method, sensor_noise};
use ipsf_pipeline::{
    DeblurRequest, KernelParams, KernelSource, KernelSpec, MotionParams, Photo, Saturation,
    deblur_photo, read_motion_map,
};
use ipsf_restore::{Boundary, Kernel, MethodKind};
use numpy::{IntoPyArray, PyArray2, PyArrayDyn, PyReadonlyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::{ArrayArg, ImageArg, array_of, not_a_folder, run, to_py};

/// Registers this module's functions in `ipsf._native`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(limits, m)?)?;
    m.add_function(wrap_pyfunction!(deblur, m)?)?;
    m.add_function(wrap_pyfunction!(read_image_file, m)?)?;
    m.add_function(wrap_pyfunction!(write_image_file, m)?)?;
    m.add_function(wrap_pyfunction!(target, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(fit_noise, m)?)?;
    Ok(())
}

/// The limits every call applies, `(max_pixels, max_kernel_side)`
/// ([`Limits::default`]), so the Python layer can refuse an array from
/// its shape before converting it.
#[pyfunction]
fn limits() -> (u64, usize) {
    let l = Limits::default();
    (l.max_pixels, l.max_kernel_side)
}

/// A transfer function parameter (`linear`, `srgb`, `gamma:G`), naming
/// `name` when it does not parse.
fn transfer_of(name: &str, s: &str) -> ipsf_core::Result<Transfer> {
    s.parse::<Transfer>().map_err(|e| match e {
        Error::Invalid { message, .. } => Error::invalid(name, message),
        other => other,
    })
}

/// A kernel array from Python, checked as the pipeline will use it but
/// with the errors of a bad argument (`ValueError`; the pipeline reports a
/// kernel that cannot be normalised as bad file data).
fn check_kernel_array(k: &ndarray::Array2<f64>, frame: (usize, usize)) -> ipsf_core::Result<()> {
    let kernel = if (k.sum() - 1.0).abs() <= 1e-6 {
        Kernel::new(k.clone())?
    } else {
        Kernel::normalized(k.clone())?.0
    };
    kernel.check_fits(frame)
}

/// A motion map argument: an array, or the path of a `.npy` file.
enum MapArg {
    Array(ndarray::Array2<f64>),
    Path(PathBuf),
}

/// What [`deblur`] returns: the image (encoded with the output transfer
/// function), the report as JSON ([`ipsf_pipeline::DeblurReport`]) and its
/// lines for the user ([`ipsf_pipeline::DeblurReport::lines`]).
type Deblurred<'py> = (Bound<'py, PyArrayDyn<f32>>, String, Vec<String>);

/// `ipsf deblur IN (--kernel K | --radius R [...] | --camera C [...])
/// [--transfer T] [--out-transfer T] [--saturation L] [--method M] [--nsr X
/// | --noise-sigma S] [--iterations N] [--boundary B]` in memory:
/// `image` is an array of stored values ([`Photo::from_stored`]) or a path
/// ([`Photo::read`]), and [`deblur_photo`] does the rest, without the GIL.
#[pyfunction]
#[pyo3(signature = (
    image, kernel=None, kernel_path=None, radius=None, mu=None, angle=None, focus_offset=None,
    camera=None, depth_mm=None, camera_crop=None, transfer="linear", out_transfer=None,
    saturation=None, method=None, nsr=None, noise_sigma=None, iterations=None, boundary=None,
    noise_weights=false, velocity_px_per_s=None, exposure_s=None, mu_map=None, angle_map=None,
    velocity_mm_per_s=None, clip=true, full_well=None, read_noise=None
))]
#[allow(clippy::too_many_arguments)]
fn deblur<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    kernel: Option<PyReadonlyArray2<'py, f64>>,
    kernel_path: Option<PathBuf>,
    radius: Option<f64>,
    mu: Option<f64>,
    angle: Option<f64>,
    focus_offset: Option<f64>,
    camera: Option<PathBuf>,
    depth_mm: Option<f64>,
    camera_crop: Option<String>,
    transfer: &str,
    out_transfer: Option<&str>,
    saturation: Option<&str>,
    method: Option<&str>,
    nsr: Option<f64>,
    noise_sigma: Option<f64>,
    iterations: Option<i64>,
    boundary: Option<&str>,
    noise_weights: bool,
    velocity_px_per_s: Option<[f64; 2]>,
    exposure_s: Option<f64>,
    mu_map: Option<&Bound<'py, PyAny>>,
    angle_map: Option<&Bound<'py, PyAny>>,
    velocity_mm_per_s: Option<[f64; 3]>,
    clip: bool,
    full_well: Option<f64>,
    read_noise: Option<f64>,
) -> PyResult<Deblurred<'py>> {
    let image = ImageArg::extract(image, "image")?;
    // Every parameter first: nothing is copied for a call that fails here.
    let parse_err = |what: &str, e: String| PyValueError::new_err(format!("{what}: {e}"));
    let kind = method
        .map(|m| m.parse::<MethodKind>())
        .transpose()
        .map_err(|e| parse_err("method", e))?;
    let boundary = boundary
        .map(|b| b.parse::<Boundary>())
        .transpose()
        .map_err(|e| parse_err("boundary", e))?;
    let method = deblur_method(kind, nsr, noise_sigma, iterations, noise_weights).map_err(to_py)?;
    let sensor_noise = sensor_noise(full_well, read_noise, noise_sigma, nsr).map_err(to_py)?;
    let transfer = transfer_of("transfer", transfer).map_err(to_py)?;
    let out_transfer = out_transfer
        .map(|t| transfer_of("out_transfer", t))
        .transpose()
        .map_err(to_py)?;
    let saturation = match saturation {
        None => Saturation::default(),
        Some(s) => s
            .parse::<Saturation>()
            .map_err(|e| parse_err("saturation", e))?,
    };
    let spec = KernelParams {
        kernel_array: kernel.map(|k| k.as_array().to_owned()),
        kernel_file: kernel_path,
        radius,
        mu,
        angle,
        focus_offset,
        camera,
        depth_mm,
        camera_crop,
    }
    .check()
    .map_err(to_py)?;
    // A motion map is an array (copied here) or a .npy path (read in the
    // worker, after the kernel source, as the command line does).
    let map_arg = |m: Option<&Bound<'py, PyAny>>| -> PyResult<Option<MapArg>> {
        match m {
            None => Ok(None),
            Some(v) => {
                if let Ok(a) = v.extract::<PyReadonlyArray2<'py, f64>>() {
                    Ok(Some(MapArg::Array(a.as_array().to_owned())))
                } else {
                    Ok(Some(MapArg::Path(v.extract::<PathBuf>()?)))
                }
            }
        }
    };
    let (mu_map, angle_map) = (map_arg(mu_map)?, map_arg(angle_map)?);
    let stored = match &image {
        ImageArg::Array(a) => Some(a.image("image").map_err(to_py)?),
        ImageArg::Path(_) => None,
    };
    let path = match image {
        ImageArg::Path(p) => Some(p),
        ImageArg::Array(_) => None,
    };
    let (out, report, lines) = run(py, move || {
        let limits = Limits::default();
        // The kernel source first, as the command line: a bad kernel or
        // camera file fails before a large photograph is read.
        let (source, array_kernel) = match spec {
            KernelSpec::Array(k) => (None, Some(k)),
            spec => (Some(spec.load(&limits, not_a_folder)?), None),
        };
        let photo = match (stored, path) {
            (Some(img), _) => Photo::from_stored(img, transfer, saturation),
            (None, Some(p)) => {
                not_a_folder(&p)?;
                Photo::read(&p, transfer, saturation, &limits)?
            }
            (None, None) => unreachable!("an image is an array or a path"),
        };
        let kernel = match (source, array_kernel) {
            (Some(s), _) => s,
            (None, Some(k)) => {
                check_kernel_array(&k, photo.image.dim())?;
                KernelSource::Array {
                    kernel: k,
                    name: "kernel".into(),
                }
            }
            (None, None) => unreachable!("one kernel source"),
        };
        let read_map = |m: Option<MapArg>| -> ipsf_core::Result<Option<ndarray::Array2<f64>>> {
            match m {
                None => Ok(None),
                Some(MapArg::Array(a)) => Ok(Some(a)),
                Some(MapArg::Path(p)) => {
                    not_a_folder(&p)?;
                    read_motion_map(&p, &limits).map(Some)
                }
            }
        };
        let motion = MotionParams {
            velocity_px_per_s,
            exposure_s,
            mu_map: read_map(mu_map)?,
            angle_map: read_map(angle_map)?,
            velocity_mm_per_s,
        }
        .check()?;
        // From `new`, so options added to the pipeline later keep their
        // defaults here until the Python layer names them.
        let mut req = DeblurRequest::new(kernel);
        req.motion = motion;
        req.method = method;
        req.boundary = boundary;
        req.out_transfer = out_transfer;
        req.noise_weights = noise_weights;
        req.clip = clip;
        req.sensor_noise = sensor_noise;
        let (out, report) = deblur_photo(&photo, &req, &|_, _| {})?;
        let json =
            serde_json::to_string(&report).map_err(|e| Error::invalid("report", e.to_string()))?;
        Ok((out, json, report.lines()))
    })?;
    Ok((array_of(py, out), report, lines))
}

/// An image file decoded to linear light, exactly as `ipsf deblur` reads
/// its input ([`Photo::read`]: the reader, then `transfer`; a DNG only
/// with `linear`).
#[pyfunction]
#[pyo3(signature = (path, transfer="linear"))]
fn read_image_file<'py>(
    py: Python<'py>,
    path: PathBuf,
    transfer: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    let transfer = transfer_of("transfer", transfer).map_err(to_py)?;
    let img = run(py, move || {
        not_a_folder(&path)?;
        Ok(Photo::read(&path, transfer, Saturation::Off, &Limits::default())?.image)
    })?;
    Ok(array_of(py, img))
}

/// Linear values encoded with `transfer` and written as the command line
/// writes its outputs ([`ipsf_core::io::write_image`], default sample
/// formats: PNG and TIFF 16-bit, `.npy` float32), atomically. Returns the
/// clipping note, if values were clipped to `[0, 1]`.
#[pyfunction]
#[pyo3(signature = (path, image, transfer="linear"))]
fn write_image_file(
    py: Python<'_>,
    path: PathBuf,
    image: &Bound<'_, PyAny>,
    transfer: &str,
) -> PyResult<Option<String>> {
    let transfer = transfer_of("transfer", transfer).map_err(to_py)?;
    // Refuse a bad file name before the copy.
    not_a_folder(&path).map_err(to_py)?;
    if !ipsf_core::io::ImageFormat::from_path(&path)
        .map_err(to_py)?
        .is_writable()
    {
        return Err(PyValueError::new_err(format!(
            "{}: JPEG and DNG are inputs only; write .png, .tif or .npy",
            path.display()
        )));
    }
    let array = ArrayArg::extract(image)
        .ok_or_else(|| PyTypeError::new_err("image: expected a float32 or float64 NumPy array"))?;
    let mut img = array.image("image").map_err(to_py)?;
    run(py, move || {
        not_a_folder(&path)?;
        transfer.encode_image(&mut img);
        let report = ipsf_core::io::write_image(&path, &img, &WriteOptions::default())?;
        Ok(report.clipping_note(&path))
    })
}

/// The calibration target `ipsf target --size WxH --seed N` writes, as its
/// cells (0 black, 1 white; one pixel per cell).
#[pyfunction]
fn target<'py>(
    py: Python<'py>,
    width: usize,
    height: usize,
    seed: u64,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let t = run(py, move || {
        Target::generate(width, height, seed).map_err(|e| Error::invalid("size", e.to_string()))
    })?;
    Ok(t.cells.into_pyarray(py))
}

/// A calibration error as a bad argument (`ValueError`) naming `name`;
/// the library's own errors keep their kind.
fn calib_error(name: &str, e: CalibError) -> Error {
    match e {
        CalibError::Core(e) => e,
        other => Error::invalid(name, other.to_string()),
    }
}

/// An image argument read or converted, with its name for messages (the
/// path, or `what` for an array).
fn load(arg: (Option<Image>, Option<PathBuf>), what: &str) -> ipsf_core::Result<(Image, String)> {
    match arg {
        (Some(img), _) => Ok((img, what.to_string())),
        (None, Some(p)) => {
            not_a_folder(&p)?;
            let img = read_image(&p, &Limits::default())?;
            Ok((img, p.display().to_string()))
        }
        (None, None) => unreachable!("an array or a path"),
    }
}

/// An [`ImageArg`] split into the converted array (copied now, under the
/// GIL) or the path (read later, without it; a folder is refused now).
fn split(arg: ImageArg<'_>, name: &str) -> ipsf_core::Result<(Option<Image>, Option<PathBuf>)> {
    match arg {
        ImageArg::Array(a) => Ok((Some(a.image(name)?), None)),
        ImageArg::Path(p) => {
            not_a_folder(&p)?;
            Ok((None, Some(p)))
        }
    }
}

/// What [`calibrate`] returns: the kernel, the report as JSON and the
/// warning about mass on the kernel's edge, if any.
type Calibrated<'py> = (Bound<'py, PyArray2<f64>>, String, Option<String>);

/// `ipsf calibrate SHOT --target TARGET [--size N] [--transfer T] --json`
/// in memory: `shot` and `target` are arrays (stored values; the target's
/// cells) or paths.
#[pyfunction]
#[pyo3(signature = (shot, target, size=None, transfer="linear"))]
fn calibrate<'py>(
    py: Python<'py>,
    shot: &Bound<'py, PyAny>,
    target: &Bound<'py, PyAny>,
    size: Option<i64>,
    transfer: &str,
) -> PyResult<Calibrated<'py>> {
    let shot = ImageArg::extract(shot, "shot")?;
    let target = ImageArg::extract(target, "target")?;
    let limits = Limits::default();
    let size = match size {
        None => 41,
        Some(n) if n >= 3 && n % 2 == 1 && (n as u64) <= limits.max_kernel_side as u64 => {
            n as usize
        }
        Some(n) => {
            return Err(PyValueError::new_err(format!(
                "size: must be an odd number of at least 3 and at most {}, got {n}",
                limits.max_kernel_side
            )));
        }
    };
    let transfer = transfer_of("transfer", transfer).map_err(to_py)?;
    let target = split(target, "target").map_err(to_py)?;
    let shot = split(shot, "shot").map_err(to_py)?;
    let (cal, json, warning) = run(py, move || {
        let (target_img, target_name) = load(target, "target")?;
        let target = Target::from_image(&target_img, &target_name).map_err(|e| {
            Error::invalid(
                "target",
                format!("{e}; were the shot and target swapped? (the shot comes first)"),
            )
        })?;
        drop(target_img);
        let (shot_img, shot_name) = load(shot, "shot")?;
        if Target::from_image(&shot_img, "").is_ok() {
            return Err(Error::invalid(
                "shot",
                format!(
                    "{shot_name}: this is a target file, not a photograph of one (were the shot and target swapped?)"
                ),
            ));
        }
        let plane = linear_shot(shot_img, transfer);
        let opts = CalibrateOptions {
            size,
            ..CalibrateOptions::default()
        };
        let cal = ipsf_calib::calibrate(&plane, &target, &opts, &|_| {})
            .map_err(|e| calib_error(&shot_name, e))?;
        let warning = (cal.edge_mass > 0.01).then(|| {
            format!(
                "{:.1} % of the kernel's mass is on the edge of the {size} x {size} array; the support may be cut (use a larger size)",
                100.0 * cal.edge_mass
            )
        });
        let json = serde_json::to_string(&CalibrationReport::new(&cal, size, transfer))
            .map_err(|e| Error::invalid("report", e.to_string()))?;
        Ok((cal, json, warning))
    })?;
    Ok((cal.kernel.into_pyarray(py), json, warning))
}

/// One channel's noise as [`fit_noise`] returns it: `(a, b, full_well_e,
/// read_noise, rms_sigma, sigma, sigma_range)`; the model's fields are
/// `None` when the image could not be fitted (then `sigma` is the Gaussian
/// estimate the pipeline falls back to).
type ChannelFit = (
    Option<f64>,
    Option<f64>,
    Option<f64>,
    Option<f64>,
    Option<f64>,
    f64,
    Option<(f64, f64)>,
);

/// The Poisson-Gaussian noise fit of each channel of linear values, exactly
/// as the pipeline fits it when deblurring with the noise estimated
/// (`ipsf_pipeline::noise::estimate_photo`: saturated pixels, values >= 1,
/// left out; a Bayer DNG given by its path fitted at its photosites).
#[pyfunction]
fn fit_noise(py: Python<'_>, image: &Bound<'_, PyAny>) -> PyResult<Vec<ChannelFit>> {
    let image = split(ImageArg::extract(image, "image")?, "image").map_err(to_py)?;
    run(py, move || {
        let photo = match image {
            (Some(img), _) => Photo::from_stored(img, Transfer::Linear, Saturation::default()),
            (None, Some(p)) => Photo::read(
                &p,
                Transfer::Linear,
                Saturation::default(),
                &Limits::default(),
            )?,
            (None, None) => unreachable!("an array or a path"),
        };
        Ok(ipsf_pipeline::noise::estimate_photo(&photo)
            .into_iter()
            .map(|(n, model)| {
                (
                    model.map(|m| m.a),
                    model.map(|m| m.b),
                    n.full_well_e,
                    n.read_noise,
                    model.map(|_| n.sigma),
                    n.sigma,
                    n.sigma_range,
                )
            })
            .collect())
    })
}
