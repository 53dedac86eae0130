//! The native half of the `ipsf` Python package (`ipsf._native`).
//!
//! Conversion only: NumPy arrays become [`Image`]s and kernels, calls go to
//! the library crates, results and errors come back. The pure-Python layer
//! (`python/ipsf/__init__.py`) checks dtypes and keeps the caller's dtype.
//!
//! - Errors: [`Error::Invalid`] and [`Error::TooLarge`] raise `ValueError`,
//!   [`Error::Io`] and [`Error::Format`] raise `OSError`, each with the
//!   message the command line prints. A panic inside the library is caught
//!   here and raised as `RuntimeError`; it never unwinds into the interpreter.
//! - Every call that computes runs with the GIL released, on ipsf's own
//!   rayon pool ([`set_num_threads`]), so Python threads and Dask's threaded
//!   scheduler run calls side by side.
//! - Ctrl-C interrupts a call: the calling thread runs the interpreter's
//!   signal handlers every 50 ms while it waits, and on `KeyboardInterrupt`
//!   cancels the computation ([`ipsf_core::cancel`]), which stops at its
//!   next check point (a solver iteration, a simulated row, a calibration
//!   iteration) and is discarded. [`Error::Interrupted`] raises
//!   `KeyboardInterrupt` too.
//! - Photographs (`deblur`, `read_image`, `write_image`, `calibrate`,
//!   `fit_noise`, `target`) are in [`photo`]: they call `ipsf-pipeline` and
//!   `ipsf-calib` as the command line does.

mod photo;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock, mpsc};
use std::time::Duration;

use ipsf_core::cancel::CancelToken;

/// Large buffers on transparent huge pages ([`ipsf_core::alloc`]).
#[global_allocator]
static ALLOC: ipsf_core::alloc::HugePages = ipsf_core::alloc::HugePages;

use ipsf_core::{Error, Image, Limits, Plane};
use ndarray::{Array3, ArrayViewD, Axis, Ix2};
use numpy::{IntoPyArray, PyArray2, PyArrayDyn, PyReadonlyArrayDyn};
use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyKeyboardInterrupt, PyNotADirectoryError, PyOSError,
    PyPermissionError, PyRuntimeError, PyTypeError, PyValueError,
};
use pyo3::prelude::*;

/// The rayon pool every call runs on; `None` means rayon's global pool
/// (one thread per core).
static POOL: RwLock<Option<Arc<rayon::ThreadPool>>> = RwLock::new(None);

/// The library's error as the Python exception the package documents
/// (an [`Error::Io`] as the `OSError` subclass of its kind: a missing file
/// is `FileNotFoundError`, a folder given as a file `IsADirectoryError`).
fn to_py(e: Error) -> PyErr {
    let msg = e.to_string().replace('\n', " ");
    match e {
        Error::Io { source, .. } => match source.kind() {
            std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
            std::io::ErrorKind::IsADirectory => PyIsADirectoryError::new_err(msg),
            std::io::ErrorKind::NotADirectory => PyNotADirectoryError::new_err(msg),
            std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
            _ => PyOSError::new_err(msg),
        },
        Error::Format { .. } => PyOSError::new_err(msg),
        Error::Invalid { .. } | Error::TooLarge { .. } => PyValueError::new_err(msg),
        Error::Interrupted => PyKeyboardInterrupt::new_err(msg),
    }
}

/// Refuses a folder where a file is expected, as an [`Error::Io`]
/// (`IsADirectoryError`), before a reader or writer sees it: a folder
/// name without an extension would otherwise be refused as an unknown
/// file type.
fn not_a_folder(path: &Path) -> ipsf_core::Result<()> {
    if path.is_dir() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::IsADirectory, "is a folder; give a file"),
        ));
    }
    Ok(())
}

/// How often a call waiting for its computation looks for a signal
/// (Ctrl-C) under the GIL.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Stack of the thread a call's computation runs on (as a main thread's).
const WORKER_STACK_BYTES: usize = 8 << 20;

/// Runs `f` without the GIL on ipsf's pool, turning a panic into
/// `RuntimeError` and the library's errors into their exceptions.
///
/// `f` runs on a thread of its own (then on the pool) with a fresh
/// [`CancelToken`] as its current token, while the calling thread waits
/// for it [`SIGNAL_POLL`] at a time and, between waits, runs the
/// interpreter's signal handlers (`py.check_signals()`). When a handler
/// raises (Ctrl-C: `KeyboardInterrupt`), the token is cancelled, the
/// computation stops at its next check point ([`ipsf_core::cancel`]), its
/// result is discarded and the handler's exception is raised.
fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> ipsf_core::Result<T> + Send) -> PyResult<T> {
    let pool = POOL.read().map(|p| p.clone()).unwrap_or(None);
    let token = CancelToken::new();
    let (outcome, interrupt) = std::thread::scope(|s| {
        let (tx, rx) = mpsc::channel();
        let worker_token = token.clone();
        let spawned = std::thread::Builder::new()
            .name("ipsf-call".into())
            .stack_size(WORKER_STACK_BYTES)
            .spawn_scoped(s, move || {
                let job = move || worker_token.scope(f);
                let r = catch_unwind(AssertUnwindSafe(move || match pool {
                    Some(p) => p.install(job),
                    None => job(),
                }));
                // The receiver waits until this is sent.
                let _ = tx.send(r);
            });
        if let Err(e) = spawned {
            return (
                Err(Box::new(format!("cannot start a thread: {e}"))
                    as Box<dyn std::any::Any + Send>),
                None,
            );
        }
        let mut rx = rx;
        let mut interrupt: Option<PyErr> = None;
        loop {
            let (got, back) = py.detach(move || (rx.recv_timeout(SIGNAL_POLL), rx));
            rx = back;
            match got {
                Ok(r) => return (r, interrupt),
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return (
                        Err(
                            Box::new("the computation's thread ended without a result".to_string())
                                as Box<dyn std::any::Any + Send>,
                        ),
                        interrupt,
                    );
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if interrupt.is_none() {
                        if let Err(e) = py.check_signals() {
                            token.cancel();
                            interrupt = Some(e);
                        }
                    }
                }
            }
        }
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    match outcome {
        Ok(r) => r.map_err(to_py),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!(
                "ipsf: internal error: {what}"
            )))
        }
    }
}

/// Sets the number of threads ipsf's own calls use (0: one per core). A
/// process-per-core engine (Dask's process scheduler, Ray) sets 1 so that
/// the workers do not oversubscribe the machine.
#[pyfunction]
fn set_num_threads(n: usize) -> PyResult<()> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("ipsf-{i}"))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("ipsf: cannot start threads: {e}")))?;
    *POOL
        .write()
        .map_err(|_| PyRuntimeError::new_err("ipsf: thread pool lock poisoned"))? =
        Some(Arc::new(pool));
    Ok(())
}

/// The number of threads ipsf's calls use now.
#[pyfunction]
fn get_num_threads() -> usize {
    match POOL.read().ok().and_then(|p| p.clone()) {
        Some(p) => p.current_num_threads(),
        None => rayon::current_num_threads(),
    }
}

/// Checks the shape of an image array against the library's rules and
/// [`Limits::max_pixels`] (nothing is copied yet): 2-D `(H, W)` or 3-D
/// `(H, W, 1)` or `(H, W, 3)`, not empty. Returns `(H, W, C)`.
fn image_shape(shape: &[usize], name: &str) -> ipsf_core::Result<(usize, usize, usize)> {
    let (h, w, c) = match *shape {
        [h, w] => (h, w, 1),
        [h, w, c] => (h, w, c),
        _ => {
            return Err(Error::invalid(
                name,
                format!(
                    "must be a 2-D (H, W) or 3-D (H, W, C) array, got {} dimensions",
                    shape.len()
                ),
            ));
        }
    };
    if h == 0 || w == 0 || c == 0 {
        return Err(Error::invalid(name, format!("is empty (shape {shape:?})")));
    }
    if c != 1 && c != 3 {
        return Err(Error::invalid(
            name,
            format!("must have 1 or 3 channels (grey or RGB), got {c} (shape {shape:?})"),
        ));
    }
    let limit = Limits::default().max_pixels;
    if (h as u64).saturating_mul(w as u64) > limit {
        return Err(Error::too_large(
            name,
            format!(
                "{w} x {h} = {} pixels exceeds the limit of {limit}",
                h as u128 * w as u128
            ),
        ));
    }
    Ok((h, w, c))
}

/// An `(H, W)` or `(H, W, C)` array as an [`Image`] (one plane per
/// channel, each value converted by `f32_of`), with the name used in error
/// messages. The shape and the pixel limit are checked before anything is
/// copied; so is finiteness (after conversion: a float64 beyond the float32
/// range is refused too).
fn image_of<T: Copy + std::fmt::Display>(
    a: ArrayViewD<'_, T>,
    name: &str,
    f32_of: impl Fn(T) -> f32 + Copy,
) -> ipsf_core::Result<Image> {
    let (_, _, c) = image_shape(a.shape(), name)?;
    // The file readers refuse non-finite images; so does this boundary.
    if let Some((i, v)) = a.iter().enumerate().find(|(_, v)| !f32_of(**v).is_finite()) {
        return Err(Error::invalid(
            name,
            format!("must be finite (as float32), element {i} (row-major) is {v}"),
        ));
    }
    let plane = |p: ArrayViewD<'_, T>| -> Plane {
        p.into_dimensionality::<Ix2>()
            .expect("ndim checked")
            .mapv(f32_of)
    };
    if a.ndim() == 2 {
        return Ok(Image::gray(plane(a)));
    }
    let planes: Vec<Plane> = (0..c).map(|k| plane(a.index_axis(Axis(2), k))).collect();
    Ok(Image::from_planes(planes))
}

/// A float32 or float64 NumPy array from Python, borrowed (not copied).
enum ArrayArg<'py> {
    F32(PyReadonlyArrayDyn<'py, f32>),
    F64(PyReadonlyArrayDyn<'py, f64>),
}

impl<'py> ArrayArg<'py> {
    /// `obj` as a float32 or float64 array, or `None`.
    fn extract(obj: &Bound<'py, PyAny>) -> Option<Self> {
        if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'py, f32>>() {
            return Some(ArrayArg::F32(a));
        }
        obj.extract::<PyReadonlyArrayDyn<'py, f64>>()
            .ok()
            .map(ArrayArg::F64)
    }

    /// The array as an [`Image`] ([`image_of`]; float64 rounded to float32
    /// as the `.npy` reader does).
    fn image(&self, name: &str) -> ipsf_core::Result<Image> {
        match self {
            ArrayArg::F32(a) => image_of(a.as_array(), name, |v| v),
            ArrayArg::F64(a) => image_of(a.as_array(), name, |v| v as f32),
        }
    }
}

/// An image argument: an array of values, or the path of an image file.
enum ImageArg<'py> {
    Array(ArrayArg<'py>),
    Path(PathBuf),
}

impl<'py> ImageArg<'py> {
    /// `obj` as a float32/float64 array or a path (`str` or
    /// `os.PathLike`); `TypeError` naming `name` otherwise.
    fn extract(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Self> {
        if let Some(a) = ArrayArg::extract(obj) {
            return Ok(ImageArg::Array(a));
        }
        if let Ok(p) = obj.extract::<PathBuf>() {
            return Ok(ImageArg::Path(p));
        }
        Err(PyTypeError::new_err(format!(
            "{name}: expected a float32 or float64 NumPy array or a path, got {}",
            obj.get_type().name()?
        )))
    }
}

/// An [`Image`] as an `(H, W)` array (one channel) or `(H, W, C)`.
fn array_of(py: Python<'_>, image: Image) -> Bound<'_, PyArrayDyn<f32>> {
    let c = image.channels();
    let (h, w) = image.dim();
    let planes = image.into_planes();
    if c == 1 {
        let p = planes.into_iter().next().expect("one plane");
        return p.into_dyn().into_pyarray(py);
    }
    let mut out = Array3::<f32>::zeros((h, w, c));
    for (k, p) in planes.iter().enumerate() {
        out.index_axis_mut(Axis(2), k).assign(p);
    }
    out.into_dyn().into_pyarray(py)
}

/// The IPSF of linear motion (see `ipsf kernel`).
#[pyfunction]
#[pyo3(signature = (radius, mu=0.0, angle=0.0, focus_offset=0.0, size=None, method="analytic"))]
fn kernel<'py>(
    py: Python<'py>,
    radius: f64,
    mu: f64,
    angle: f64,
    focus_offset: f64,
    size: Option<i64>,
    method: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let numeric = match method {
        "analytic" => false,
        "numeric" => true,
        other => {
            return Err(PyValueError::new_err(format!(
                "method: unknown method `{other}` (expected analytic or numeric)"
            )));
        }
    };
    let motion = ipsf_psf::LinearMotion {
        radius_px: radius,
        mu,
        angle_deg: angle,
        focus_offset,
    };
    let k = run(py, || {
        let sizing = ipsf_pipeline::params::kernel_sizing(size, Limits::default())?;
        if numeric {
            ipsf_psf::ipsf_numeric_linear(&motion, &sizing, &ipsf_psf::NumericOptions::default())
        } else {
            ipsf_psf::ipsf_analytic(&motion, &sizing)
        }
    })?;
    Ok(k.kernel.into_pyarray(py))
}

/// Levin et al.'s parabolic-motion kernel (see `ipsf kernel --levin`).
#[pyfunction]
#[pyo3(signature = (max_speed, object_speed=0.0, radius_static=0.0, size=None))]
fn levin_kernel<'py>(
    py: Python<'py>,
    max_speed: f64,
    object_speed: f64,
    radius_static: f64,
    size: Option<i64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = ipsf_psf::Levin {
        max_speed_px: max_speed,
        object_speed_px: object_speed,
        static_radius_px: radius_static,
    };
    let k = run(py, || {
        ipsf_psf::levin(
            &p,
            &ipsf_pipeline::params::kernel_sizing(size, Limits::default())?,
        )
    })?;
    Ok(k.kernel.into_pyarray(py))
}

/// One metric of two arrays, converted as images once.
fn metric(
    py: Python<'_>,
    reference: PyReadonlyArrayDyn<'_, f32>,
    test: PyReadonlyArrayDyn<'_, f32>,
    f: fn(&Image, &Image) -> ipsf_core::Result<f64>,
) -> PyResult<f64> {
    let r = image_of(reference.as_array(), "reference", |v| v).map_err(to_py)?;
    let t = image_of(test.as_array(), "test", |v| v).map_err(to_py)?;
    run(py, || f(&r, &t))
}

/// PSNR in dB (data range 1) as `ipsf metrics` computes it.
#[pyfunction]
fn psnr(
    py: Python<'_>,
    reference: PyReadonlyArrayDyn<'_, f32>,
    test: PyReadonlyArrayDyn<'_, f32>,
) -> PyResult<f64> {
    metric(py, reference, test, ipsf_metrics::psnr)
}

/// Mean SSIM as `ipsf metrics` computes it.
#[pyfunction]
fn ssim(
    py: Python<'_>,
    reference: PyReadonlyArrayDyn<'_, f32>,
    test: PyReadonlyArrayDyn<'_, f32>,
) -> PyResult<f64> {
    metric(py, reference, test, ipsf_metrics::ssim)
}

/// `ipsf design CAMERA --json` as a JSON string (the Python layer parses it).
#[pyfunction]
#[pyo3(signature = (camera_path, max_speed_px_per_s=None, depth_mm=None))]
fn design_json(
    py: Python<'_>,
    camera_path: PathBuf,
    max_speed_px_per_s: Option<f64>,
    depth_mm: Option<f64>,
) -> PyResult<String> {
    run(py, || {
        not_a_folder(&camera_path)?;
        let camera = ipsf_optics::Camera::from_file(&camera_path)?;
        let query = ipsf_optics::DesignQuery {
            object_speed_px_per_s: max_speed_px_per_s,
            depth_mm,
        };
        let d = ipsf_optics::design(&camera, &query)?;
        serde_json::to_string(&ipsf_optics::DesignReport::new(&camera_path, &camera, &d))
            .map_err(|e| Error::invalid("design", e.to_string()))
    })
}

/// A simulated capture: `(observed, sharp, kernel, mu_map, meta_json)`, the
/// arrays `ipsf simulate` writes as `.npy` and its `meta.json`.
type CaptureArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    String,
);

/// `ipsf simulate SCENE` in memory, with the command's overrides (`size` is
/// `(width, height)` in px).
#[pyfunction]
#[pyo3(signature = (scene_path, seed=None, noise_sigma=None, size=None))]
fn simulate<'py>(
    py: Python<'py>,
    scene_path: PathBuf,
    seed: Option<u64>,
    noise_sigma: Option<f64>,
    size: Option<(usize, usize)>,
) -> PyResult<CaptureArrays<'py>> {
    let capture = run(py, || {
        let overrides = ipsf_sim::Overrides {
            seed,
            noise_sigma,
            size_px: size,
        };
        not_a_folder(&scene_path)?;
        let loaded = ipsf_sim::load_scene(&scene_path, &overrides)?;
        ipsf_sim::simulate(&loaded.scene, &loaded.camera)
    })?;
    let meta = serde_json::to_string(&capture.meta)
        .map_err(|e| PyRuntimeError::new_err(format!("ipsf: meta: {e}")))?;
    Ok((
        capture.observed.into_pyarray(py),
        capture.sharp.into_pyarray(py),
        capture.kernel.into_pyarray(py),
        capture.mu_map.into_pyarray(py),
        capture.angle_map.into_pyarray(py),
        meta,
    ))
}

/// The module `ipsf._native`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(get_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(kernel, m)?)?;
    m.add_function(wrap_pyfunction!(levin_kernel, m)?)?;
    m.add_function(wrap_pyfunction!(psnr, m)?)?;
    m.add_function(wrap_pyfunction!(ssim, m)?)?;
    m.add_function(wrap_pyfunction!(design_json, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    photo::register(m)?;
    Ok(())
}
