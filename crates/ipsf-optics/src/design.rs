//! Design arithmetic: the paper's design condition `mu = s_m / s_b <= 1`
//! (its Eq. 16-20) turned into numbers for one camera.
//!
//! # The condition
//!
//! A focus sweep images a point as a disc whose radius changes at `s_b`
//! px/s ([`Camera::blur_speed_px_per_s`]); over the exposure the discs add up
//! to the IPSF, whose outer radius is `R = s_b T / 2`. If the point's image
//! moves at `s_m` px/s, the disc centre never leaves the disc when
//! `mu = s_m / s_b <= 1`, and the IPSF stays close to that of a static point
//! (docs/CONVENTIONS.md, "Lens model"). From this:
//!
//! - the largest image speed a camera tolerates is `s_m = s_b`;
//! - in the scene, at depth `D`, an object speed `v` (mm/s) moves the image
//!   at `v M(D, t) / pitch`, so the largest object speed is
//!   `s_b pitch / max_t M(D, t)` (constant `M = f2 / f1` for the
//!   telecentric lens; `p(t) / u(t)` for the thin lens, largest at the end of
//!   the exposure);
//! - `s_b` is proportional to the sweep speed `s` for every lens and sweep
//!   (see [`Camera::blur_speed_px_per_s`]), so an image speed `V` needs
//!   `s >= V s / s_b(s)`, i.e. `s_needed = V / (s_b / s)`, and the sweep
//!   distance `s_needed T`.
//!
//! # Perspective lens
//!
//! With a thin lens the sweep itself moves each image point radially at
//! `s_r(r, t)` ([`Camera::radial_speed_px_per_s`], proportional to the image
//! radius `r`). The image speed is then the sum of the object's motion and
//! `s_r`; the worst direction is the object moving radially too, so the
//! combined speed is at most `s_a = V + |s_r(r, t)|` and
//!
//! ```text
//! mu(r) = max over t in [-T/2, T/2] of (V + |s_r(r, t)|) / s_b.
//! ```
//!
//! `|s_r|` is `r s / u(t)` (camera sweep) or `r s / p(t)` (sensor sweep);
//! `u(t)` and `p(t)` both decrease with `t`, so the maximum over the
//! exposure is at `t = T/2` (the code takes the larger of both ends). As
//! `|s_r|` is `r k` with `k = max_t |s_r(1, t)|`, `mu <= 1` holds for
//! image radii up to `r_max = (s_b - V) / k`.
//!
//! At the focus time of a camera sweep, `s_r / s_b = 2 X / a` with `X` the
//! point's lateral distance from the axis in the scene and `a` the
//! aperture: only points within half an aperture of the axis satisfy the
//! condition, which is why the paper uses a telecentric lens.

use ndarray::Array2;
use serde::Serialize;

use crate::camera::{Camera, Capture};
use crate::config::Sweep;
use ipsf_core::{Error, Result};

/// What to evaluate the design for.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DesignQuery {
    /// The image speed the objects must be allowed, px/s on the sensor. By
    /// default, 0 (the limits are still reported).
    pub object_speed_px_per_s: Option<f64>,
    /// The depth at which to evaluate, mm (object distance at `t = 0`). By
    /// default, the depth in focus at mid-exposure.
    pub depth_mm: Option<f64>,
}

/// The design quantities of one camera at one depth. Every field is in the
/// unit its name says; `None` means "does not apply" (JSON `null`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Design {
    /// `"telecentric"` or `"thin"`.
    pub lens: &'static str,
    /// `"static"`, `"focus-sweep"` or `"levin"`.
    pub capture: &'static str,
    /// `"camera"` or `"sensor"` for a focus sweep.
    pub sweep: Option<&'static str>,
    /// Exposure `T`, s.
    pub exposure_s: f64,
    /// Pixel pitch, mm.
    pub pixel_pitch_mm: f64,
    /// Sensor width, px.
    pub width_px: usize,
    /// Sensor height, px.
    pub height_px: usize,
    /// Lens-to-sensor distance at `t = 0`, mm.
    pub sensor_distance_mm: f64,
    /// Object distance in focus at `t = 0`, mm.
    pub focus_mm: f64,
    /// Speed of the sweep, mm/s.
    pub sweep_speed_mm_per_s: Option<f64>,
    /// Distance the camera or sensor travels during the exposure, mm.
    pub sweep_distance_mm: Option<f64>,
    /// The depth evaluated, mm.
    pub depth_mm: f64,
    /// Magnification at that depth at `t = 0`, sensor mm per object mm.
    pub magnification: f64,
    /// Blur speed `s_b`, px/s (rate of change of the blur radius).
    pub s_b_px_per_s: f64,
    /// Blur speed `s_b` on the sensor, mm/s.
    pub s_b_mm_per_s: f64,
    /// Kernel radius `R = s_b T / 2`, px.
    pub radius_px: f64,
    /// Blur radius at `t = 0` for the depth evaluated, px (the whole blur of
    /// a static capture).
    pub blur_radius_t0_px: f64,
    /// Focus time of the depth, s, if it is in focus during the exposure.
    pub focus_time_s: Option<f64>,
    /// Focus offset `t_f / (T/2)` of the depth (outside `[-1, 1]`: never in
    /// focus).
    pub focus_offset: Option<f64>,
    /// Nearest depth in focus during the exposure, mm.
    pub focus_near_mm: f64,
    /// Farthest depth in focus during the exposure, mm (`None`: infinity).
    pub focus_far_mm: Option<f64>,
    /// Depth of field of the camera held at its `t = 0` focus, blur radius
    /// at most half a pixel: nearest depth, mm.
    pub dof_near_mm: f64,
    /// Same, farthest depth, mm (`None`: infinity).
    pub dof_far_mm: Option<f64>,
    /// Largest image speed with `mu <= 1` at the image centre, px/s
    /// (`= s_b`).
    pub max_object_speed_px_per_s: f64,
    /// Largest object speed in the scene at the depth evaluated with
    /// `mu <= 1` at the image centre, mm/s.
    pub max_object_speed_mm_per_s: f64,
    /// Largest image speed with `mu <= 1` over the whole frame, px/s (equal
    /// to `max_object_speed_px_per_s` for the telecentric lens; 0 when the
    /// sweep alone breaks the condition at the corners).
    pub max_object_speed_full_frame_px_per_s: f64,
    /// Levin capture: the largest horizontal image speed tracked, px/s.
    pub levin_max_speed_px_per_s: Option<f64>,
    /// The image speed the design was evaluated for, px/s.
    pub object_speed_px_per_s: f64,
    /// `mu` at the image centre for that speed (`V / s_b`).
    pub mu_centre: Option<f64>,
    /// `mu_max`: the largest `mu` over the frame and the exposure.
    pub mu_max: Option<f64>,
    /// Sweep speed for which `mu = 1` at the image centre, mm/s (only with
    /// a requested object speed and a focus sweep).
    pub required_sweep_speed_mm_per_s: Option<f64>,
    /// The matching sweep distance `s T`, mm.
    pub required_sweep_distance_mm: Option<f64>,
    /// Perspective lens with a sweep: the radial motion the sweep causes.
    pub perspective: Option<PerspectiveDesign>,
}

/// The part of the design that only a perspective lens with a focus sweep
/// has.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PerspectiveDesign {
    /// `k = max_t |s_r(1, t)|`: the sweep's radial image speed per pixel of
    /// image radius, 1/s.
    pub radial_speed_per_px_per_s: f64,
    /// Distance from the sensor centre to the farthest pixel centre, px.
    pub corner_radius_px: f64,
    /// `mu` at the frame corner from the sweep alone (object at rest).
    pub mu_sweep_corner: f64,
    /// The largest image radius with `mu <= 1` for the requested object
    /// speed, px (0 if not even the centre satisfies it).
    pub max_image_radius_px: f64,
    /// Sweep speed for which `mu_max <= 1` over the whole frame, mm/s
    /// (only with a requested object speed; `None` if no sweep speed does).
    pub required_sweep_speed_full_frame_mm_per_s: Option<f64>,
    /// Summary of the mu map over the frame.
    pub mu_map: MuMapSummary,
}

/// Statistics of a mu map ([`mu_map`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MuMapSummary {
    /// Smallest `mu` over the pixels.
    pub min: f64,
    /// Largest `mu` over the pixels.
    pub max: f64,
    /// Mean `mu` over the pixels.
    pub mean: f64,
    /// Fraction of the pixels with `mu <= 1`.
    pub fraction_admissible: f64,
}

/// `k = max over t in {-T/2, T/2} of |s_r(1, D, t)|`, 1/s (see the module
/// docs for why the ends suffice).
fn radial_rate_per_s(camera: &Camera, depth_mm: f64) -> f64 {
    let half = camera.exposure_s() / 2.0;
    camera
        .radial_speed_px_per_s(1.0, depth_mm, -half)
        .abs()
        .max(camera.radial_speed_px_per_s(1.0, depth_mm, half).abs())
}

/// `mu(r) = (V + k r) / s_b` at image radius `r_px`, the worst case over
/// the exposure and the direction of the object's motion. `None` without a
/// focus sweep (`s_b = 0`).
pub fn mu_at_radius(
    camera: &Camera,
    r_px: f64,
    object_speed_px_per_s: f64,
    depth_mm: f64,
) -> Option<f64> {
    let sb = camera.blur_speed_px_per_s(depth_mm);
    (sb > 0.0)
        .then(|| (object_speed_px_per_s.abs() + radial_rate_per_s(camera, depth_mm) * r_px) / sb)
}

/// The mu map over the frame, `height x width`, indexed `[y][x]`: `mu` at
/// each pixel centre's distance from the sensor centre ([`mu_at_radius`]),
/// for objects at `depth_mm` moving at `object_speed_px_per_s` in the worst
/// direction. `None` without a focus sweep.
pub fn mu_map(camera: &Camera, object_speed_px_per_s: f64, depth_mm: f64) -> Option<Array2<f64>> {
    let sb = camera.blur_speed_px_per_s(depth_mm);
    if sb <= 0.0 {
        return None;
    }
    let k = radial_rate_per_s(camera, depth_mm);
    let (w, h) = camera.sensor_px();
    let (cx, cy) = camera.centre_px();
    let v = object_speed_px_per_s.abs();
    Some(Array2::from_shape_fn((h, w), |(i, j)| {
        let r = (j as f64 - cx).hypot(i as f64 - cy);
        (v + k * r) / sb
    }))
}

fn summarize(map: &Array2<f64>) -> MuMapSummary {
    let n = map.len() as f64;
    MuMapSummary {
        min: map.iter().copied().fold(f64::INFINITY, f64::min),
        max: map.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        mean: map.iter().sum::<f64>() / n,
        fraction_admissible: map.iter().filter(|&&m| m <= 1.0).count() as f64 / n,
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The smallest sweep speed for which `mu <= 1` at radius `r_px`, mm/s, by
/// bisection on the sweep speed (the ratio `V / s_b` falls as `1 / s`, the
/// sweep's own `k / s_b` grows slowly with `s` for a camera sweep, so the
/// admissible speeds form an interval that may be empty). `None` if no
/// speed up to the largest physical one is admissible.
fn required_speed_at_radius(
    camera: &Camera,
    r_px: f64,
    object_speed_px_per_s: f64,
    depth_mm: f64,
) -> Option<f64> {
    let current = camera.sweep_speed_mm_per_s()?;
    let mu_for = |s: f64| -> Option<f64> {
        let c = camera.with_sweep_speed(s).ok()?;
        c.check_depth(depth_mm).ok()?;
        mu_at_radius(&c, r_px, object_speed_px_per_s, depth_mm)
    };
    // The centre-only requirement is a lower bound: start there.
    let sb_per_speed = camera.blur_speed_px_per_s(depth_mm) / current;
    let lower = object_speed_px_per_s.abs() / sb_per_speed;
    if lower == 0.0 {
        return mu_for(current).filter(|&m| m <= 1.0).map(|_| 0.0);
    }
    // Scan geometrically upward for an admissible speed.
    let mut lo = lower;
    let mut hi = None;
    let mut s = lower;
    for _ in 0..200 {
        match mu_for(s) {
            Some(m) if m <= 1.0 => {
                hi = Some(s);
                break;
            }
            Some(_) => {
                lo = s;
                s *= 1.1;
            }
            None => break,
        }
    }
    let mut hi = hi?;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        match mu_for(mid) {
            Some(m) if m <= 1.0 => hi = mid,
            _ => lo = mid,
        }
    }
    Some(hi)
}

/// What `ipsf design --json` prints (and the Python package's `design`
/// returns): every field of [`Design`], then the camera file it was read from,
/// the model configuration and the datasheet conversions that produced it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DesignReport<'a> {
    /// The design quantities.
    #[serde(flatten)]
    pub design: &'a Design,
    /// The camera file, as the user named it.
    pub camera_file: String,
    /// The model fields the camera was built from.
    pub config: &'a crate::config::CameraConfig,
    /// Model fields derived from datasheet fields, in conversion order.
    pub datasheet_conversions: &'a [crate::datasheet::Conversion],
}

impl<'a> DesignReport<'a> {
    /// The report of `design` for `camera`, read from `camera_file`.
    pub fn new(camera_file: &std::path::Path, camera: &'a Camera, design: &'a Design) -> Self {
        DesignReport {
            design,
            camera_file: camera_file.display().to_string(),
            config: camera.config(),
            datasheet_conversions: camera.conversions(),
        }
    }
}

/// Computes the [`Design`] of `camera` for `query`.
///
/// Errors: a depth that has no real image during the exposure
/// ([`Camera::check_depth`]), a negative or non-finite object speed.
pub fn design(camera: &Camera, query: &DesignQuery) -> Result<Design> {
    let depth_mm = query.depth_mm.unwrap_or(camera.focus_mm());
    camera.check_depth(depth_mm)?;
    let v = query.object_speed_px_per_s.unwrap_or(0.0);
    if !(v.is_finite() && v >= 0.0) {
        return Err(Error::invalid(
            "object speed",
            format!("must be a non-negative px/s value, got {v}"),
        ));
    }
    let t_half = camera.exposure_s() / 2.0;
    let pitch = camera.pixel_pitch_mm();
    let sb = camera.blur_speed_px_per_s(depth_mm);
    let (capture, sweep, levin) = match *camera.capture() {
        Capture::Static => ("static", None, None),
        Capture::FocusSweep { sweep, .. } => (
            "focus-sweep",
            Some(match sweep {
                Sweep::Camera => "camera",
                Sweep::Sensor => "sensor",
            }),
            None,
        ),
        Capture::Levin { max_speed_px_per_s } => ("levin", None, Some(max_speed_px_per_s)),
    };
    let (focus_near_mm, focus_far_mm) = camera.focus_range_mm();
    let (dof_near_mm, dof_far_mm) = camera.depth_of_field_mm(0.5);
    let max_magnification = camera
        .magnification(depth_mm, -t_half)
        .max(camera.magnification(depth_mm, t_half));
    let k = radial_rate_per_s(camera, depth_mm);
    let corner = camera.corner_radius_px();
    let has_sweep = sb > 0.0;
    let speed = camera.sweep_speed_mm_per_s();

    let perspective = (has_sweep && camera.lens().is_perspective()).then(|| {
        let map = mu_map(camera, v, depth_mm).expect("a sweep has s_b > 0");
        PerspectiveDesign {
            radial_speed_per_px_per_s: k,
            corner_radius_px: corner,
            mu_sweep_corner: k * corner / sb,
            max_image_radius_px: ((sb - v) / k).max(0.0),
            required_sweep_speed_full_frame_mm_per_s: query
                .object_speed_px_per_s
                .and_then(|v| required_speed_at_radius(camera, corner, v, depth_mm)),
            mu_map: summarize(&map),
        }
    });
    let required = query
        .object_speed_px_per_s
        .filter(|_| has_sweep)
        .map(|v| v / (sb / speed.expect("a sweep has a speed")));

    Ok(Design {
        lens: camera.lens().kind(),
        capture,
        sweep,
        exposure_s: camera.exposure_s(),
        pixel_pitch_mm: pitch,
        width_px: camera.sensor_px().0,
        height_px: camera.sensor_px().1,
        sensor_distance_mm: camera.sensor_distance_mm(),
        focus_mm: camera.focus_mm(),
        sweep_speed_mm_per_s: speed,
        sweep_distance_mm: speed.map(|s| s * camera.exposure_s()),
        depth_mm,
        magnification: camera.magnification(depth_mm, 0.0),
        s_b_px_per_s: sb,
        s_b_mm_per_s: sb * pitch,
        radius_px: camera.kernel_radius_px(depth_mm),
        blur_radius_t0_px: camera.blur_radius_px(depth_mm, 0.0),
        focus_time_s: camera.focus_time_s(depth_mm),
        focus_offset: camera.focus_offset(depth_mm),
        focus_near_mm,
        focus_far_mm: finite(focus_far_mm),
        dof_near_mm,
        dof_far_mm: finite(dof_far_mm),
        max_object_speed_px_per_s: sb,
        max_object_speed_mm_per_s: sb * pitch / max_magnification,
        max_object_speed_full_frame_px_per_s: (sb - k * corner).max(0.0),
        levin_max_speed_px_per_s: levin,
        object_speed_px_per_s: v,
        mu_centre: has_sweep.then(|| v / sb),
        mu_max: mu_at_radius(camera, corner, v, depth_mm),
        required_sweep_speed_mm_per_s: required,
        required_sweep_distance_mm: required.map(|s| s * camera.exposure_s()),
        perspective,
    })
}
