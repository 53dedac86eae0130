//! Known motion: the kernel at each cell of the frame is the moving-point
//! IPSF ([`ipsf_analytic`](ipsf_psf::ipsf_analytic), the paper's Eq. 12-15) of that cell's speed
//! ratio and direction, instead of the static kernel.
//!
//! A motion source gives, at each pixel, the image motion as a speed ratio
//! `mu = |s_m| / s_b` and a direction (degrees counter-clockwise on screen):
//! a uniform image velocity in px/s, per-pixel maps (as `ipsf simulate`
//! writes them), an object velocity in mm/s through a camera model, or an
//! estimate from the capture ([`crate::estimate`]). [`motion_kernels`]
//! samples it on a lattice, picks a grid of cells from how much the motion
//! changes over the frame ([`motion_grid`]), averages the motion over each
//! cell and builds the kernel field (one kernel when every cell has the
//! same motion).

use std::path::Path;

use ipsf_core::io::read_npy_f64;
use ipsf_core::{Error, Limits, Result};
use ipsf_optics::Camera;
use ipsf_psf::LinearMotion;
use ndarray::{Array2, Ix2};
use rayon::prelude::*;

use crate::kernels::{
    KernelSource, KernelSummary, Kernels, check_crop, field_or_single, motion_kernel_field,
    sweep_ipsf,
};

/// Where the motion comes from.
#[derive(Clone, Debug)]
pub enum MotionSource {
    /// One image velocity for the whole frame, sensor px/s (x right, y
    /// down). With a closed-form source the exposure is `exposure_s`, so
    /// `s_b = 2 R / T`; with a camera, the camera's exposure and `s_b`, and
    /// the sweep's own radial image motion is added at each pixel.
    VelocityPx {
        /// `(vx, vy)`, px/s.
        velocity_px_per_s: [f64; 2],
        /// Exposure `T`, s (closed-form sources; default 1).
        exposure_s: Option<f64>,
    },
    /// Per-pixel speed ratio and direction over the frame (the total image
    /// motion: with a perspective lens, the sweep's radial motion included,
    /// as `ipsf simulate` writes `mu_map.npy` and `angle_map.npy`).
    Maps {
        /// Speed ratio per pixel (finite, >= 0).
        mu: Array2<f64>,
        /// Direction per pixel, degrees (finite).
        angle_deg: Array2<f64>,
    },
    /// An object translating at `(vx, vy, vz)` mm/s (x right, y down, z
    /// away from the camera) at the source camera's depth: the image
    /// velocity at each pixel through the camera's projection, the sweep's
    /// magnification change included. Camera sources only.
    VelocityMm([f64; 3]),
}

/// Cells per unit of motion: along each axis, one cell for every 0.1 by
/// which the motion (the velocity vector in units of `s_b`) changes across
/// the frame, averaged over the lines ([`motion_grid`]).
pub const MOTION_MU_STEP: f64 = 0.1;

/// Most cells per axis of a motion field (one FFT patch per cell in the
/// space-variant model).
pub const MOTION_MAX_CELLS_PER_AXIS: usize = 16;

/// The fewest pixels per cell along an axis (a cell much smaller than the
/// kernel gains nothing: its patch is dominated by the kernel's reach).
pub const MOTION_MIN_CELL_PX: usize = 32;

/// The closed-form parameters a motion is turned into kernels with.
struct Base<'a> {
    radius_px: f64,
    focus_offset: f64,
    /// Blur speed `s_b`, px/s.
    sb_px_per_s: f64,
    /// With a camera source: the camera, the depth and the optical axis in
    /// the frame's array coordinates `(y, x)`.
    camera: Option<(&'a Camera, f64, (f64, f64))>,
}

impl Base<'_> {
    /// The image velocity of the sweep alone at frame pixel `(y, x)`, px/s
    /// (radial for a perspective lens, 0 otherwise).
    fn sweep_velocity(&self, y: f64, x: f64) -> [f64; 2] {
        let Some((camera, depth, (cy, cx))) = self.camera else {
            return [0.0, 0.0];
        };
        let (dx, dy) = (x - cx, y - cy);
        let r = dx.hypot(dy);
        if r == 0.0 {
            return [0.0, 0.0];
        }
        let t_f = camera.focus_time_s(depth).unwrap_or(0.0);
        let s = camera.radial_speed_px_per_s(r, depth, t_f) / r;
        [s * dx, s * dy]
    }
}

/// `(mu, angle)` of an image velocity `v` px/s (y down) for blur speed `sb`.
fn ratio_and_angle(v: [f64; 2], sb: f64) -> (f64, f64) {
    let speed = v[0].hypot(v[1]);
    if speed == 0.0 {
        (0.0, 0.0)
    } else {
        (speed / sb, (-v[1]).atan2(v[0]).to_degrees())
    }
}

/// The motion sampled on a lattice of the frame: `mu` and the direction at
/// lattice points `(i s, j s)` (pixel rows and columns), `s = stride`.
struct Sampled {
    stride: usize,
    mu: Array2<f64>,
    angle_deg: Array2<f64>,
}

/// Checks a map's shape and values.
fn check_map(
    name: &str,
    map: &Array2<f64>,
    frame: (usize, usize),
    non_negative: bool,
) -> Result<()> {
    if map.dim() != frame {
        return Err(Error::invalid(
            name,
            format!(
                "is {} x {}, the image is {} x {}",
                map.ncols(),
                map.nrows(),
                frame.1,
                frame.0
            ),
        ));
    }
    if let Some(((i, j), v)) = map
        .indexed_iter()
        .find(|(_, v)| !v.is_finite() || (non_negative && **v < 0.0))
    {
        let what = if non_negative {
            "finite and >= 0"
        } else {
            "finite"
        };
        return Err(Error::invalid(
            name,
            format!("must be {what} everywhere, got {v} at row {i}, column {j}"),
        ));
    }
    Ok(())
}

/// The motion of `motion` on a lattice of the frame: maps as given (after
/// checking their shape and values), a velocity source evaluated at every
/// `stride`-th pixel (at most 256 points per axis).
fn sample(motion: &MotionSource, base: &Base, frame: (usize, usize)) -> Result<Sampled> {
    let (h, w) = frame;
    match motion {
        MotionSource::Maps { mu, angle_deg } => {
            check_map("mu_map", mu, frame, true)?;
            check_map("angle_map", angle_deg, frame, false)?;
            Ok(Sampled {
                stride: 1,
                mu: mu.clone(),
                angle_deg: angle_deg.clone(),
            })
        }
        _ => {
            // A function of position: at most 256 lattice points per axis.
            let stride = (h.max(w)).div_ceil(256).max(1);
            let (nh, nw) = (h.div_ceil(stride), w.div_ceil(stride));
            let velocity = velocity_fn(motion, base)?;
            let mut mu = Array2::zeros((nh, nw));
            let mut angle = Array2::zeros((nh, nw));
            for i in 0..nh {
                for j in 0..nw {
                    let v = velocity((i * stride) as f64, (j * stride) as f64);
                    let (m, a) = ratio_and_angle(v, base.sb_px_per_s);
                    mu[[i, j]] = m;
                    angle[[i, j]] = a;
                }
            }
            Ok(Sampled {
                stride,
                mu,
                angle_deg: angle,
            })
        }
    }
}

/// An image velocity (px/s) as a function of the frame pixel `(y, x)`.
type VelocityAt<'a> = Box<dyn Fn(f64, f64) -> [f64; 2] + 'a>;

/// The image velocity (px/s) at frame pixel `(y, x)` of a velocity source.
fn velocity_fn<'a>(motion: &'a MotionSource, base: &'a Base<'a>) -> Result<VelocityAt<'a>> {
    match motion {
        MotionSource::VelocityPx {
            velocity_px_per_s: v,
            ..
        } => {
            let v = *v;
            Ok(Box::new(move |y, x| {
                let s = base.sweep_velocity(y, x);
                [v[0] + s[0], v[1] + s[1]]
            }))
        }
        MotionSource::VelocityMm(v) => {
            let Some((camera, depth, (cy, cx))) = base.camera else {
                return Err(Error::invalid(
                    "velocity_mm_per_s",
                    "applies with camera only (the projection turns mm/s into px/s)",
                ));
            };
            let v = *v;
            let t_f = camera.focus_time_s(depth).unwrap_or(0.0);
            // Central difference over 1e-3 of the exposure: the image
            // position of the object point that is at pixel (y, x) at the
            // focus time, moving at v mm/s (its depth too).
            let dt = 1e-3 * camera.exposure_s();
            let at_focus = camera.image_point(1.0, 1.0, depth, t_f);
            let scale = (at_focus.x_px - camera.levin_shift_px(t_f), at_focus.y_px);
            Ok(Box::new(move |y, x| {
                let (xm, ym) = ((x - cx) / scale.0, (y - cy) / scale.1);
                let pos = |t: f64| {
                    let d = t - t_f;
                    let p = camera.image_point(xm + v[0] * d, ym + v[1] * d, depth + v[2] * d, t);
                    [p.x_px - camera.levin_shift_px(t), p.y_px]
                };
                let (a, b) = (pos(t_f - dt), pos(t_f + dt));
                [(b[0] - a[0]) / (2.0 * dt), (b[1] - a[1]) / (2.0 * dt)]
            }))
        }
        MotionSource::Maps { .. } => unreachable!("maps are sampled directly"),
    }
}

/// Cells per axis for a sampled motion: the motion's change along the axis
/// (the mean over the lattice lines of the summed change of the velocity
/// vector `mu (cos a, sin a)` between neighbouring points) divided by
/// [`MOTION_MU_STEP`], at least 1, at most [`MOTION_MAX_CELLS_PER_AXIS`]
/// and one cell per [`MOTION_MIN_CELL_PX`] pixels.
fn motion_grid(s: &Sampled, frame: (usize, usize)) -> (usize, usize) {
    let vec_at = |i: usize, j: usize| {
        let (m, a) = (s.mu[[i, j]], s.angle_deg[[i, j]].to_radians());
        [m * a.cos(), m * a.sin()]
    };
    let (nh, nw) = s.mu.dim();
    let change = |along_rows: bool| {
        let (lines, len) = if along_rows { (nw, nh) } else { (nh, nw) };
        if len < 2 {
            return 0.0;
        }
        let total: f64 = (0..lines)
            .into_par_iter()
            .map(|l| {
                (1..len)
                    .map(|k| {
                        let (p, q) = if along_rows {
                            (vec_at(k - 1, l), vec_at(k, l))
                        } else {
                            (vec_at(l, k - 1), vec_at(l, k))
                        };
                        (p[0] - q[0]).hypot(p[1] - q[1])
                    })
                    .sum::<f64>()
            })
            .sum();
        total / lines as f64
    };
    let cells = |span: f64, n: usize| {
        let most = MOTION_MAX_CELLS_PER_AXIS.min((n / MOTION_MIN_CELL_PX).max(1));
        ((span / MOTION_MU_STEP).ceil() as usize).clamp(1, most)
    };
    (cells(change(true), frame.0), cells(change(false), frame.1))
}

/// The mean motion over each cell of `grid`: the mean speed ratio, and the
/// direction of the mean of `mu e^{i 2 pi a / P}` (period `P` = 180
/// degrees when the kernel of `a` and `a + 180` is one kernel, focus offset
/// 0; else 360).
fn cell_motions(
    s: &Sampled,
    frame: (usize, usize),
    grid: (usize, usize),
    base: &Base,
) -> Vec<LinearMotion> {
    let period = if base.focus_offset == 0.0 {
        180.0
    } else {
        360.0
    };
    let k = 360.0 / period;
    let (nh, nw) = s.mu.dim();
    let range = |c: usize, cells: usize, n: usize, len: usize| {
        let lo = (c * n / cells).div_ceil(s.stride);
        let hi = (((c + 1) * n / cells).div_ceil(s.stride)).min(len);
        lo..hi.max(lo + 1).min(len)
    };
    (0..grid.0 * grid.1)
        .map(|n| {
            let (ci, cj) = (n / grid.1, n % grid.1);
            let (mut sm, mut sc, mut ss, mut count) = (0.0, 0.0, 0.0, 0usize);
            for i in range(ci, grid.0, frame.0, nh) {
                for j in range(cj, grid.1, frame.1, nw) {
                    let (m, a) = (s.mu[[i, j]], (k * s.angle_deg[[i, j]]).to_radians());
                    sm += m;
                    sc += m * a.cos();
                    ss += m * a.sin();
                    count += 1;
                }
            }
            let mu = if count > 0 { sm / count as f64 } else { 0.0 };
            let angle_deg = if sc == 0.0 && ss == 0.0 {
                0.0
            } else {
                ss.atan2(sc).to_degrees() / k
            };
            LinearMotion {
                radius_px: base.radius_px,
                mu,
                angle_deg: if mu == 0.0 { 0.0 } else { angle_deg },
                focus_offset: base.focus_offset,
            }
        })
        .collect()
}

/// The values of a velocity source: finite velocities, a positive exposure
/// (closed-form sources only).
fn check_values(motion: &MotionSource, source: &KernelSource) -> Result<()> {
    let check_finite = |what: &str, v: &[f64]| {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(Error::invalid(what, format!("must be finite, got {v:?}")))
        }
    };
    match motion {
        MotionSource::VelocityPx {
            velocity_px_per_s,
            exposure_s,
        } => {
            check_finite("velocity_px_per_s", velocity_px_per_s)?;
            if let Some(t) = exposure_s {
                if !(t.is_finite() && *t > 0.0) {
                    return Err(Error::invalid(
                        "exposure_s",
                        format!("must be a finite time > 0 s, got {t}"),
                    ));
                }
                if matches!(source, KernelSource::Camera { .. }) {
                    return Err(Error::invalid(
                        "exposure_s",
                        "applies with radius only (a camera file has its own exposure)",
                    ));
                }
            }
        }
        MotionSource::VelocityMm(v) => check_finite("velocity_mm_per_s", v)?,
        MotionSource::Maps { .. } => {}
    }
    Ok(())
}

/// The closed-form parameters of `source` for a motion field, and the name
/// of the source for errors.
fn base_of<'a>(
    source: &'a KernelSource,
    motion: &MotionSource,
    frame: (usize, usize),
) -> Result<(&'static str, Base<'a>)> {
    Ok(match source {
        KernelSource::Array { .. } => {
            return Err(Error::invalid(
                "kernel",
                "is an array, and a kernel array has no motion family: give radius or camera with a motion",
            ));
        }
        KernelSource::Ipsf(m) => {
            if m.mu != 0.0 {
                return Err(Error::invalid(
                    "mu",
                    "gives one motion for the whole frame; leave it out with a motion field",
                ));
            }
            let t = match motion {
                MotionSource::VelocityPx { exposure_s, .. } => exposure_s.unwrap_or(1.0),
                _ => 1.0,
            };
            (
                "radius",
                Base {
                    radius_px: m.radius_px,
                    focus_offset: m.focus_offset,
                    sb_px_per_s: 2.0 * m.radius_px / t,
                    camera: None,
                },
            )
        }
        KernelSource::Camera {
            camera,
            depth_mm,
            crop,
        } => {
            let region = check_crop(camera, frame, *crop)?;
            let depth = depth_mm.unwrap_or_else(|| camera.focus_mm());
            let (sb, static_ipsf) = sweep_ipsf(camera, depth)?;
            let (cx, cy) = camera.centre_px();
            let axis = (cy - region.y_px as f64, cx - region.x_px as f64);
            (
                "camera",
                Base {
                    radius_px: static_ipsf.radius_px,
                    focus_offset: static_ipsf.focus_offset,
                    sb_px_per_s: sb,
                    camera: Some((camera.as_ref(), depth, axis)),
                },
            )
        }
    })
}

/// The motion `motion` gives over a frame of `frame = (height, width)`
/// pixels with `source`'s blur speed, on the lattice the kernels are built
/// from: `(stride, mu, angle_deg)` with the values at pixels
/// `(i stride, j stride)` (maps: every pixel, as given).
///
/// # Errors
/// As [`motion_kernels`], without the kernel errors.
pub fn sample_motion(
    source: &KernelSource,
    motion: &MotionSource,
    frame: (usize, usize),
) -> Result<(usize, Array2<f64>, Array2<f64>)> {
    check_values(motion, source)?;
    let (_, base) = base_of(source, motion, frame)?;
    let s = sample(motion, &base, frame)?;
    Ok((s.stride, s.mu, s.angle_deg))
}

/// The kernels of `source` with the image motion of `motion` over a frame
/// of `frame = (height, width)` pixels: the closed-form source's radius
/// and focus offset (or the camera's at its depth), the motion's speed
/// ratio and direction per cell ([`motion_grid`], cell means). One kernel
/// when every cell has the same motion.
///
/// # Errors
/// [`Error::Invalid`]: a kernel-array source (`kernel`: a free-form kernel
/// has no motion family), a closed-form source that gives its own `mu`
/// (`mu`), an exposure with a camera (`exposure_s`: the camera has its
/// own), a mm/s velocity without a camera, maps of the wrong shape or with
/// non-finite or negative values (`mu_map`, `angle_map`), non-finite
/// velocities, and the kernel errors of [`motion_kernel_field`].
pub fn motion_kernels(
    source: &KernelSource,
    motion: &MotionSource,
    frame: (usize, usize),
) -> Result<(Kernels, KernelSummary)> {
    check_values(motion, source)?;
    let (what, base) = base_of(source, motion, frame)?;
    let sampled = sample(motion, &base, frame)?;
    let grid = motion_grid(&sampled, frame);
    let motions = cell_motions(&sampled, frame, grid, &base);
    let field = motion_kernel_field(frame, grid, &motions, what)?;
    let mu_lo = motions.iter().map(|m| m.mu).fold(f64::INFINITY, f64::min);
    let mu_hi = motions.iter().map(|m| m.mu).fold(0.0, f64::max);
    let summary = KernelSummary {
        source: if base.camera.is_some() {
            "camera"
        } else {
            "ipsf"
        },
        name: None,
        side_px: field.kernel(0, 0).side(),
        cells: field.grid(),
        radius_px: Some(base.radius_px),
        mu_range: Some((mu_lo, mu_hi)),
        normalised_from: None,
    };
    Ok(field_or_single(field, summary))
}

/// A motion map (`mu_map`, `angle_map`) read from a `.npy` file
/// ([`read_npy_f64`], the values' checks are [`motion_kernels`]').
///
/// # Errors
/// As [`read_npy_f64`]; [`Error::Invalid`] naming the file for an array
/// that is not 2-D.
pub fn read_motion_map(path: &Path, limits: &Limits) -> Result<Array2<f64>> {
    read_npy_f64(path, limits)?
        .into_dimensionality::<Ix2>()
        .map_err(|_| {
            Error::invalid(
                path.display().to_string(),
                "a motion map must be a 2-D (height x width) array",
            )
        })
}

/// The motion parameters as a front end receives them (the command line's
/// flags, the Python keywords), maps already read. [`MotionParams::check`]
/// validates them once for both front ends; errors name the parameter in
/// snake case.
#[derive(Clone, Debug, Default)]
pub struct MotionParams {
    /// One image velocity `(vx, vy)`, px/s.
    pub velocity_px_per_s: Option<[f64; 2]>,
    /// With `velocity_px_per_s` and a closed-form source: the exposure, s.
    pub exposure_s: Option<f64>,
    /// Speed ratio per pixel.
    pub mu_map: Option<Array2<f64>>,
    /// Direction per pixel, degrees.
    pub angle_map: Option<Array2<f64>>,
    /// An object velocity `(vx, vy, vz)`, mm/s (camera sources).
    pub velocity_mm_per_s: Option<[f64; 3]>,
}

impl MotionParams {
    /// The one motion source given, if any.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the parameter: more than one motion
    /// source, a mu map without an angle map or the other way round, an
    /// exposure without a px/s velocity.
    pub fn check(self) -> Result<Option<MotionSource>> {
        let given: Vec<&str> = [
            ("velocity_px_per_s", self.velocity_px_per_s.is_some()),
            ("mu_map", self.mu_map.is_some() || self.angle_map.is_some()),
            ("velocity_mm_per_s", self.velocity_mm_per_s.is_some()),
        ]
        .iter()
        .filter(|(_, g)| *g)
        .map(|(n, _)| *n)
        .collect();
        if given.len() > 1 {
            return Err(Error::invalid(
                given[1],
                format!("give only one of {}", given.join(" and ")),
            ));
        }
        if self.exposure_s.is_some() && self.velocity_px_per_s.is_none() {
            return Err(Error::invalid(
                "exposure_s",
                "applies with velocity_px_per_s only",
            ));
        }
        Ok(match (self.mu_map, self.angle_map) {
            (Some(mu), Some(angle_deg)) => Some(MotionSource::Maps { mu, angle_deg }),
            (Some(_), None) => {
                return Err(Error::invalid("mu_map", "needs angle_map (the directions)"));
            }
            (None, Some(_)) => {
                return Err(Error::invalid(
                    "angle_map",
                    "needs mu_map (the speed ratios)",
                ));
            }
            (None, None) => {
                if let Some(v) = self.velocity_px_per_s {
                    Some(MotionSource::VelocityPx {
                        velocity_px_per_s: v,
                        exposure_s: self.exposure_s,
                    })
                } else {
                    self.velocity_mm_per_s.map(MotionSource::VelocityMm)
                }
            }
        })
    }
}
