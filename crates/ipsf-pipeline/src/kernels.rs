//! Kernel sources: a kernel array, the closed-form IPSF of a given size, or
//! the kernel(s) a camera file gives (one for a telecentric lens, a field
//! over the frame for a perspective lens).

use std::path::Path;
use std::str::FromStr;

use ipsf_core::io::read_kernel;
use ipsf_core::{Error, Limits, Result};
use ipsf_optics::{Camera, DeblurKernel};
use ipsf_psf::{LinearMotion, Sizing, ipsf_analytic};
use ipsf_restore::{Kernel, KernelField};
use ndarray::Array2;
use rayon::prelude::*;
use serde::Serialize;

/// A region of the sensor, `X,Y,W,H` in sensor pixels (top-left corner and
/// size): the frame of a photograph cropped from the full sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Crop {
    /// Column of the region's first pixel on the sensor.
    pub x_px: usize,
    /// Row of the region's first pixel on the sensor.
    pub y_px: usize,
    /// Width, px.
    pub width_px: usize,
    /// Height, px.
    pub height_px: usize,
}

impl FromStr for Crop {
    type Err = String;

    /// Parses `X,Y,W,H` (non-negative integers, `W` and `H` positive).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let bad = || format!("expected X,Y,W,H in sensor pixels (W, H > 0), got '{s}'");
        let v: Vec<usize> = s
            .split(',')
            .map(|p| p.trim().parse::<usize>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| bad())?;
        match v[..] {
            [x, y, w, h] if w > 0 && h > 0 => Ok(Crop {
                x_px: x,
                y_px: y,
                width_px: w,
                height_px: h,
            }),
            _ => Err(bad()),
        }
    }
}

/// Where the deblurring kernel comes from.
#[derive(Clone, Debug)]
pub enum KernelSource {
    /// A kernel array (read from a file, or given by the caller); one that
    /// does not sum to 1 is normalised, with a note. `name` labels errors
    /// (the file name).
    Array {
        /// The kernel, odd N x N.
        kernel: Array2<f64>,
        /// What to call it in messages.
        name: String,
    },
    /// The closed-form IPSF of linear motion ([`ipsf_analytic`], the whole
    /// support): exactly the kernel `ipsf kernel --radius R [--mu M --angle
    /// A] [--focus-offset F]` writes.
    Ipsf(LinearMotion),
    /// The kernels of a camera model at one depth.
    Camera {
        /// The camera (lens, sensor, sweep).
        camera: Box<Camera>,
        /// Object depth, mm; by default the camera's focus distance.
        depth_mm: Option<f64>,
        /// The region of the sensor the photograph shows; by default the
        /// whole sensor.
        crop: Option<Crop>,
    },
}

/// The kernel(s) to deblur with.
#[derive(Clone, Debug)]
pub enum Kernels {
    /// One kernel for the whole frame.
    Single(Kernel),
    /// A kernel per grid cell, interpolated between the cell centres.
    Field(KernelField),
}

/// What the kernel source gave, for the user.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KernelSummary {
    /// `"file"`, `"ipsf"`, `"camera"`.
    pub source: &'static str,
    /// The kernel array's name (its file), for an array source.
    pub name: Option<String>,
    /// Side of the (largest) kernel, px.
    pub side_px: usize,
    /// Grid cells `(rows, cols)`; `(1, 1)` for one kernel.
    pub cells: (usize, usize),
    /// Blur radius `R = s_b T / 2`, px (closed-form sources).
    pub radius_px: Option<f64>,
    /// Smallest and largest speed ratio over the cells (closed-form sources).
    pub mu_range: Option<(f64, f64)>,
    /// The sum of a kernel array that had to be normalised to 1.
    pub normalised_from: Option<f64>,
}

/// Cells per unit of mu in a camera's kernel field: along each axis, one
/// cell for every 0.1 by which mu grows from the optical axis to the
/// frame's farthest edge on that axis ([`field_grid`]). For a frame centred
/// on the axis the cells span both sides, so neighbouring cell centres
/// differ by up to about 0.2 in mu (0.19 on the 480 x 360 f/2 lens of the
/// pipeline tests, where the field gains 6.5 dB and more off the axis).
pub const FIELD_MU_STEP: f64 = 0.1;

/// Most cells per axis of a camera's kernel field (bounds the cost of the
/// space-variant model: one FFT patch per cell).
pub const FIELD_MAX_CELLS_PER_AXIS: usize = 16;

impl KernelSource {
    /// The kernel(s) for a frame of `frame = (height, width)` pixels.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a kernel that is not odd and square, has no
    /// positive sum, or is larger than the frame; for a camera, a frame
    /// that is not the sensor's size (or the crop's), a crop outside the
    /// sensor, no focus sweep, a depth outside the sweep, or kernels over
    /// the size limits (naming the cell and its mu).
    pub fn resolve(&self, frame: (usize, usize)) -> Result<(Kernels, KernelSummary)> {
        match self {
            KernelSource::Array { kernel, name } => {
                // A kernel of the wrong shape, or larger than the frame, is
                // a bad argument; one that cannot be normalised (no
                // positive sum) is bad data.
                let bad_data = |e: Error| Error::format(name.clone(), e.to_string());
                let bad_arg = |e: Error| Error::invalid(name.clone(), e.to_string());
                let (k, normalised_from) = if (kernel.sum() - 1.0).abs() <= 1e-6 {
                    (Kernel::new(kernel.clone()).map_err(bad_arg)?, None)
                } else {
                    let (k, s) = Kernel::normalized(kernel.clone()).map_err(bad_data)?;
                    (k, Some(s))
                };
                k.check_fits(frame).map_err(bad_arg)?;
                let summary = KernelSummary {
                    source: "file",
                    name: Some(name.clone()),
                    side_px: k.side(),
                    cells: (1, 1),
                    radius_px: None,
                    mu_range: None,
                    normalised_from,
                };
                Ok((Kernels::Single(k), summary))
            }
            KernelSource::Ipsf(m) => {
                let k = ipsf_analytic(m, &Sizing::auto())?.kernel;
                let k = Kernel::new(k)?;
                k.check_fits(frame)
                    .map_err(|e| Error::invalid("radius", e.to_string()))?;
                let summary = KernelSummary {
                    source: "ipsf",
                    name: None,
                    side_px: k.side(),
                    cells: (1, 1),
                    radius_px: Some(m.radius_px),
                    mu_range: Some((m.mu, m.mu)),
                    normalised_from: None,
                };
                Ok((Kernels::Single(k), summary))
            }
            KernelSource::Camera {
                camera,
                depth_mm,
                crop,
            } => camera_kernels(camera, frame, *depth_mm, *crop),
        }
    }
}

/// The kernels of `camera` at `depth_mm` for a frame that is the whole
/// sensor or `crop` of it: [`camera_kernel_field`] on the grid of
/// [`field_grid`] (at most [`FIELD_MAX_CELLS_PER_AXIS`] per axis); one
/// kernel when the field is constant (a telecentric lens).
fn camera_kernels(
    camera: &Camera,
    frame: (usize, usize),
    depth_mm: Option<f64>,
    crop: Option<Crop>,
) -> Result<(Kernels, KernelSummary)> {
    let region = check_crop(camera, frame, crop)?;
    // The optical axis (sensor centre) in the frame's array coordinates.
    let (cx, cy) = camera.centre_px();
    let axis_px = (cy - region.y_px as f64, cx - region.x_px as f64);
    let depth = depth_mm.unwrap_or_else(|| camera.focus_mm());
    let grid = field_grid(camera, frame, axis_px, depth)?;
    let (field, motions) = camera_kernel_field(camera, frame, grid, depth_mm, axis_px)?;
    let mu_lo = motions.iter().map(|m| m.mu).fold(f64::INFINITY, f64::min);
    let mu_hi = motions.iter().map(|m| m.mu).fold(0.0, f64::max);
    let summary = KernelSummary {
        source: "camera",
        name: None,
        side_px: field.kernel(0, 0).side(),
        cells: field.grid(),
        radius_px: motions.first().map(|m| m.radius_px),
        mu_range: Some((mu_lo, mu_hi)),
        normalised_from: None,
    };
    Ok(field_or_single(field, summary))
}

/// One kernel when every cell of `field` has the same kernel (the
/// shift-invariant path, `summary` then says one cell), else the field.
pub(crate) fn field_or_single(
    field: KernelField,
    summary: KernelSummary,
) -> (Kernels, KernelSummary) {
    if field.is_constant() {
        let k = field.kernel(0, 0).clone();
        return (
            Kernels::Single(k),
            KernelSummary {
                cells: (1, 1),
                ..summary
            },
        );
    }
    (Kernels::Field(field), summary)
}

/// The blur speed `s_b` of `camera`'s sweep at `depth_mm` (px/s) and the
/// static IPSF the camera is deblurred with there
/// ([`Camera::deblur_kernel`]: `R = s_b T / 2`, the depth's focus offset
/// clamped to `[-1, 1]`).
///
/// # Errors
/// [`Error::Invalid`] naming `camera` for a depth out of the sweep's range
/// or a camera without a focus sweep.
pub(crate) fn sweep_ipsf(camera: &Camera, depth_mm: f64) -> Result<(f64, LinearMotion)> {
    camera.check_depth(depth_mm)?;
    let sb = camera.blur_speed_px_per_s(depth_mm);
    match camera.deblur_kernel(depth_mm) {
        DeblurKernel::Ipsf(m) if sb > 0.0 => Ok((sb, m)),
        _ => Err(Error::invalid(
            "camera",
            "has no focus sweep: no IPSF to deblur with",
        )),
    }
}

/// The sensor region a frame of `frame = (height, width)` shows: `crop`,
/// or the whole sensor.
///
/// # Errors
/// [`Error::Invalid`] naming `camera_crop` for a crop outside the sensor,
/// `camera` for a frame whose size is not the region's.
pub(crate) fn check_crop(
    camera: &Camera,
    frame: (usize, usize),
    crop: Option<Crop>,
) -> Result<Crop> {
    let (sw, sh) = camera.sensor_px();
    let (h, w) = frame;
    let region = crop.unwrap_or(Crop {
        x_px: 0,
        y_px: 0,
        width_px: sw,
        height_px: sh,
    });
    if region.x_px + region.width_px > sw || region.y_px + region.height_px > sh {
        return Err(Error::invalid(
            "camera_crop",
            format!(
                "{},{},{},{} reaches outside the camera's {sw} x {sh} px sensor",
                region.x_px, region.y_px, region.width_px, region.height_px
            ),
        ));
    }
    if (region.width_px, region.height_px) != (w, h) {
        let what = if crop.is_some() {
            "the camera_crop region"
        } else {
            "the camera's sensor (give camera_crop X,Y,W,H for a region of it)"
        };
        return Err(Error::invalid(
            "camera",
            format!(
                "the image is {w} x {h} px but {what} is {} x {} px",
                region.width_px, region.height_px
            ),
        ));
    }
    Ok(region)
}

/// Cells per axis: the growth of mu (`|dr/dt| / s_b`, which for a sweep of
/// a perspective lens grows with the image radius) from the optical axis
/// to the frame's farthest edge on that axis, divided by [`FIELD_MU_STEP`].
/// One cell when mu does not change (telecentric).
fn field_grid(
    camera: &Camera,
    frame: (usize, usize),
    axis_px: (f64, f64),
    depth_mm: f64,
) -> Result<(usize, usize)> {
    camera.check_depth(depth_mm)?;
    let sb = camera.blur_speed_px_per_s(depth_mm);
    if sb <= 0.0 {
        return Ok((1, 1));
    }
    let t_f = camera.focus_time_s(depth_mm).unwrap_or(0.0);
    let mu_at = |r_px: f64| camera.radial_speed_px_per_s(r_px, depth_mm, t_f).abs() / sb;
    let cells = |n: usize, c: f64| {
        // The extent of the frame on this axis, from the axis: mu changes
        // by at most mu(extent) across it (mu grows with the radius).
        let extent = c.abs().max((n as f64 - 1.0 - c).abs());
        let span = mu_at(extent) - mu_at(0.0);
        ((span / FIELD_MU_STEP).ceil() as usize).clamp(1, FIELD_MAX_CELLS_PER_AXIS.min(n))
    };
    Ok((cells(frame.0, axis_px.0), cells(frame.1, axis_px.1)))
}

/// The kernel field that `camera`'s model gives at depth `depth_mm`
/// (default: its focus distance) over a frame of `grid = (rows, cols)`
/// cells, with the optical axis at `axis_px = (y, x)` in the frame's array
/// coordinates (the sensor centre; `((H - 1) / 2, (W - 1) / 2)` for the
/// whole sensor). At each cell centre: the closed-form IPSF
/// ([`ipsf_analytic`]) of a static point moving radially at the image
/// speed the sweep gives it there ([`Camera::radial_speed_px_per_s`] at
/// the depth's focus time), so `mu = |dr/dt| / s_b` grows with the
/// distance from the axis and the direction points away from it (towards
/// it when the image shrinks), with `R = s_b T / 2` and the depth's focus
/// offset (clamped to `[-1, 1]`). All kernels get the size of the largest
/// one. For a lens whose magnification does not change during the sweep
/// (telecentric) every cell has the static IPSF, and the field is one
/// cell. Returns the field and the motion of each cell (row-major).
///
/// # Errors
/// [`Error::Invalid`] naming `camera` without a focus sweep or for a depth
/// out of the sweep's range; the kernel's error, with the cell and its mu,
/// when the motion makes the kernel exceed the size limit
/// ([`ipsf_core::Limits::max_kernel_side`]) or larger than the frame.
pub fn camera_kernel_field(
    camera: &Camera,
    frame: (usize, usize),
    grid: (usize, usize),
    depth_mm: Option<f64>,
    axis_px: (f64, f64),
) -> Result<(KernelField, Vec<LinearMotion>)> {
    let depth = depth_mm.unwrap_or_else(|| camera.focus_mm());
    let (sb, static_ipsf) = sweep_ipsf(camera, depth)?;
    let (radius_px, focus_offset) = (static_ipsf.radius_px, static_ipsf.focus_offset);
    let t_f = camera.focus_time_s(depth).unwrap_or(0.0);
    let (cy, cx) = axis_px;
    let static_lens = camera.radial_speed_px_per_s(1.0, depth, t_f) == 0.0;
    let grid = if static_lens { (1, 1) } else { grid };
    let motion_at = |y: f64, x: f64| {
        let (dx, dy) = (x - cx, y - cy);
        let r = dx.hypot(dy);
        let speed = camera.radial_speed_px_per_s(r, depth, t_f);
        // Outward is (dx, dy); the angle convention is (cos a, -sin a).
        let mut angle_deg = (-dy).atan2(dx).to_degrees();
        if speed < 0.0 {
            angle_deg += 180.0;
        }
        LinearMotion {
            radius_px,
            mu: speed.abs() / sb,
            angle_deg,
            focus_offset,
        }
    };
    let motions: Vec<LinearMotion> = (0..grid.0)
        .flat_map(|i| (0..grid.1).map(move |j| (i, j)))
        .map(|(i, j)| {
            let (y, x) = KernelField::cell_centre_px(frame, grid, i, j);
            motion_at(y, x)
        })
        .collect();
    let field = motion_kernel_field(frame, grid, &motions, "camera")?;
    Ok((field, motions))
}

/// The kernel field of per-cell `motions` over `frame` (row-major on
/// `grid`), every kernel the closed-form IPSF at the size of the largest.
/// `what` names the source in errors, which also name the cell and its mu.
///
/// # Errors
/// [`Error::Invalid`] naming `what` when a cell's motion is invalid, its
/// kernel exceeds the size limit ([`ipsf_core::Limits::max_kernel_side`])
/// or the kernels are larger than the frame.
pub fn motion_kernel_field(
    frame: (usize, usize),
    grid: (usize, usize),
    motions: &[LinearMotion],
    what: &str,
) -> Result<KernelField> {
    let in_cell = |n: usize, e: Error| {
        Error::invalid(
            what,
            format!(
                "kernel of cell (row {}, column {}) at mu = {:.2}: {e}",
                n / grid.1,
                n % grid.1,
                motions[n].mu
            ),
        )
    };
    let mut side = 1;
    for (n, m) in motions.iter().enumerate() {
        m.validate().map_err(|e| in_cell(n, e))?;
        let s = Sizing::auto()
            .resolve(m.support_half_extent_px())
            .map_err(|e| in_cell(n, e))?;
        side = side.max(s);
    }
    let (h, w) = frame;
    if side > h.min(w) {
        return Err(Error::invalid(
            what,
            format!("its kernels need {side} x {side} px, more than the {h} x {w} frame"),
        ));
    }
    let kernels = motions
        .par_iter()
        .enumerate()
        .map(|(n, m)| {
            ipsf_analytic(m, &Sizing::fixed(side))
                .map(|k| k.kernel)
                .map_err(|e| in_cell(n, e))
        })
        .collect::<Result<Vec<_>>>()?;
    KernelField::new(frame, grid, kernels)
}

/// The kernel-source parameters as a front end receives them (the command
/// line's flags, the Python keywords), before anything is read.
/// [`KernelParams::check`] validates them once for both front ends; its
/// errors name the parameter in snake case (`focus_offset`,
/// `camera_crop`), for the front end to spell as its flag or keyword.
#[derive(Clone, Debug, Default)]
pub struct KernelParams {
    /// A kernel file (`--kernel K.npy`).
    pub kernel_file: Option<std::path::PathBuf>,
    /// A kernel array given in memory (Python).
    pub kernel_array: Option<Array2<f64>>,
    /// The closed-form IPSF's radius `R`, px.
    pub radius: Option<f64>,
    /// With `radius`: the speed ratio (default 0).
    pub mu: Option<f64>,
    /// With `radius` and `mu`: the direction of motion, degrees.
    pub angle: Option<f64>,
    /// With `radius`: the focus offset in `[-1, 1]` (default 0).
    pub focus_offset: Option<f64>,
    /// A camera file.
    pub camera: Option<std::path::PathBuf>,
    /// With `camera`: the depth, mm.
    pub depth_mm: Option<f64>,
    /// With `camera`: the sensor region, `X,Y,W,H`.
    pub camera_crop: Option<String>,
}

/// A kernel source whose parameters are valid, files not read yet.
#[derive(Clone, Debug)]
pub enum KernelSpec {
    /// Read this kernel file.
    File(std::path::PathBuf),
    /// This kernel array.
    Array(Array2<f64>),
    /// The closed-form IPSF of this motion.
    Ipsf(LinearMotion),
    /// The kernels of this camera file.
    Camera {
        /// The camera file.
        path: std::path::PathBuf,
        /// Depth, mm.
        depth_mm: Option<f64>,
        /// Sensor region.
        crop: Option<Crop>,
    },
}

impl KernelSpec {
    /// The kernel source, its file read: a kernel file ([`read_kernel`],
    /// named by its path in messages) or a camera file
    /// ([`Camera::from_file`]); a kernel array is named `kernel`. Each path
    /// goes through `check_path` first (the front end's rule for the files
    /// it is given: not the output, not a folder).
    ///
    /// # Errors
    /// The first error of `check_path`, or of the reader.
    pub fn load(
        self,
        limits: &Limits,
        check_path: impl Fn(&Path) -> Result<()>,
    ) -> Result<KernelSource> {
        Ok(match self {
            KernelSpec::File(path) => {
                check_path(&path)?;
                KernelSource::Array {
                    kernel: read_kernel(&path, limits)?,
                    name: path.display().to_string(),
                }
            }
            KernelSpec::Array(kernel) => KernelSource::Array {
                kernel,
                name: "kernel".into(),
            },
            KernelSpec::Ipsf(m) => KernelSource::Ipsf(m),
            KernelSpec::Camera {
                path,
                depth_mm,
                crop,
            } => {
                check_path(&path)?;
                KernelSource::Camera {
                    camera: Box::new(Camera::from_file(&path)?),
                    depth_mm,
                    crop,
                }
            }
        })
    }
}

impl KernelParams {
    /// Checks that exactly one source is given, that the parameters of the
    /// other sources are absent, and every value.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the parameter.
    pub fn check(self) -> Result<KernelSpec> {
        let bad = |what: &str, m: String| Err(Error::invalid(what, m));
        let given: Vec<&str> = [
            (
                "kernel",
                self.kernel_file.is_some() || self.kernel_array.is_some(),
            ),
            ("radius", self.radius.is_some()),
            ("camera", self.camera.is_some()),
        ]
        .iter()
        .filter(|(_, s)| *s)
        .map(|(f, _)| *f)
        .collect();
        if given.len() != 1 {
            let got = if given.is_empty() {
                "none".to_string()
            } else {
                given.join(" and ")
            };
            return bad(
                "kernel",
                format!("give exactly one of kernel, radius or camera (got {got})"),
            );
        }
        let with_radius = [
            ("focus_offset", self.focus_offset.is_some()),
            ("mu", self.mu.is_some()),
            ("angle", self.angle.is_some()),
        ];
        let with_camera = [
            ("depth_mm", self.depth_mm.is_some()),
            ("camera_crop", self.camera_crop.is_some()),
        ];
        if self.radius.is_none() {
            if let Some((f, _)) = with_radius.iter().find(|(_, s)| *s) {
                return bad(f, "applies with radius only".into());
            }
        }
        if self.camera.is_none() {
            if let Some((f, _)) = with_camera.iter().find(|(_, s)| *s) {
                return bad(f, "applies with camera only".into());
            }
        }
        if let Some(k) = self.kernel_array {
            return Ok(KernelSpec::Array(k));
        }
        if let Some(p) = self.kernel_file {
            return Ok(KernelSpec::File(p));
        }
        let finite = |what: &str, v: f64| {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(Error::invalid(
                    what,
                    format!("must be a finite number, got {v}"),
                ))
            }
        };
        if let Some(r) = self.radius {
            let r = finite("radius", r)?;
            if r <= 0.0 {
                return bad("radius", format!("must be > 0 px, got {r}"));
            }
            let mu = finite("mu", self.mu.unwrap_or(0.0))?;
            if mu < 0.0 {
                return bad(
                    "mu",
                    format!("must be >= 0 (reverse the motion with angle), got {mu}"),
                );
            }
            if self.angle.is_some() && self.mu.is_none() {
                return bad("angle", "needs mu (the direction of a motion)".into());
            }
            let f = finite("focus_offset", self.focus_offset.unwrap_or(0.0))?;
            if !(-1.0..=1.0).contains(&f) {
                return bad("focus_offset", format!("must be in [-1, 1], got {f}"));
            }
            return Ok(KernelSpec::Ipsf(LinearMotion {
                radius_px: r,
                mu,
                angle_deg: finite("angle", self.angle.unwrap_or(0.0))?,
                focus_offset: f,
            }));
        }
        let path = self.camera.expect("one source is given");
        let depth_mm = match self.depth_mm {
            Some(d) if !(d.is_finite() && d > 0.0) => {
                return bad(
                    "depth_mm",
                    format!("must be a finite distance > 0 mm, got {d}"),
                );
            }
            d => d,
        };
        let crop = match &self.camera_crop {
            None => None,
            Some(s) => Some(
                s.parse::<Crop>()
                    .map_err(|e| Error::invalid("camera_crop", e))?,
            ),
        };
        Ok(KernelSpec::Camera {
            path,
            depth_mm,
            crop,
        })
    }
}
