//! A validated camera: lens, sensor, capture, and every quantity derived from
//! them in sensor pixels.
//!
//! # Motion during the exposure
//!
//! Time `t` runs over `[-T/2, T/2]` with `T` = [`Camera::exposure_s`].
//!
//! - Camera sweep (the paper's method): the whole camera moves toward the
//!   scene at speed `s`, so a point at depth `D` (its object distance at
//!   `t = 0`) is at object distance `u(t) = D - s t`; the sensor distance `p`
//!   stays fixed and so does the object distance in focus, `u_f`.
//! - Sensor sweep (Nagahara et al. 2008): the sensor moves toward the lens,
//!   `p(t) = p0 - s t`, and `u(t) = D`.
//!
//! Both move the plane of focus away from the camera as time goes on: near
//! depths are in focus early, far depths late.
//! - Levin capture: the camera moves sideways so that the image moves by
//!   `-(S / T) t^2` pixels along x, where `S` is the largest tracked speed in
//!   px/s (with `T = 1` this is `x_c(t) = a t^2` of docs/CONVENTIONS.md, `a = S`).

use std::path::Path;

use ipsf_core::{Error, Result};

use crate::config::{CameraConfig, CaptureMode, LensKind, Sweep};
use crate::datasheet::{CameraFile, Conversion};
use crate::lens::{Lens, TelecentricLens, ThinLens};

/// Largest camera file [`Camera::from_file`] reads, bytes (1 MiB; a camera
/// file is a few hundred bytes).
pub const MAX_CAMERA_FILE_BYTES: u64 = 1 << 20;

/// How the exposure is taken, validated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Capture {
    /// Nothing moves.
    Static,
    /// The camera or the sensor moves along the axis at `speed_mm_per_s`.
    FocusSweep {
        /// What moves.
        sweep: Sweep,
        /// Its speed, mm/s (positive: toward the scene for the camera,
        /// toward the lens for the sensor).
        speed_mm_per_s: f64,
    },
    /// Levin et al. 2008 parabolic sideways motion, tracking horizontal
    /// image speeds up to `max_speed_px_per_s`.
    Levin {
        /// Largest tracked image speed, px/s.
        max_speed_px_per_s: f64,
    },
}

/// Where and how large a scene point is imaged at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImagePoint {
    /// Horizontal position of the blur-circle centre relative to the sensor
    /// centre, px, positive to the right.
    pub x_px: f64,
    /// Vertical position relative to the sensor centre, px, positive down.
    pub y_px: f64,
    /// Blur-circle radius (not diameter), px.
    pub radius_px: f64,
}

/// A camera checked once, with every derived quantity. Build it with
/// [`Camera::from_toml_str`], [`Camera::from_file`] or
/// [`Camera::from_config`].
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    config: CameraConfig,
    lens: Lens,
    pixel_pitch_mm: f64,
    width_px: usize,
    height_px: usize,
    exposure_s: f64,
    sensor_distance_mm: f64,
    focus_mm: f64,
    capture: Capture,
    conversions: Vec<Conversion>,
}

fn invalid(field: &str, message: impl Into<String>) -> Error {
    Error::invalid(field, message)
}

/// A positive finite value or an error naming `field`.
fn positive(field: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(
            field,
            format!("must be positive and finite, got {v}"),
        ))
    }
}

fn required(field: &str, v: Option<f64>, why: &str) -> Result<f64> {
    match v {
        Some(v) => positive(field, v),
        None => Err(invalid(field, format!("missing ({why})"))),
    }
}

fn unused<T>(field: &str, v: &Option<T>, why: &str) -> Result<()> {
    if v.is_some() {
        Err(invalid(field, format!("not used {why}; remove it")))
    } else {
        Ok(())
    }
}

impl Camera {
    /// Parses and validates a camera TOML text, converting datasheet fields
    /// ([`crate::datasheet`]) once; [`Camera::conversions`] lists what was
    /// derived. `origin` (usually the file name) starts every error message.
    pub fn from_toml_str(s: &str, origin: &str) -> Result<Camera> {
        let (config, conversions) = CameraFile::from_toml_str(s, origin)?
            .resolve()
            .map_err(|e| crate::datasheet::at_origin(e, origin))?;
        let mut camera = Camera::from_config(config).map_err(|e| match e {
            Error::Invalid { what, message } => Error::format(origin, format!("{what}: {message}")),
            Error::TooLarge { what, message } => {
                Error::too_large(format!("{origin}: {what}"), message)
            }
            other => other,
        })?;
        camera.conversions = conversions;
        Ok(camera)
    }

    /// Reads, parses and validates a camera TOML file.
    ///
    /// At most [`MAX_CAMERA_FILE_BYTES`] are read, so that a path to an
    /// endless stream (`/dev/zero`) or a huge file fails instead of filling
    /// memory.
    pub fn from_file(path: &Path) -> Result<Camera> {
        use std::io::Read as _;
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut bytes = Vec::new();
        file.take(MAX_CAMERA_FILE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| Error::io(path, e))?;
        if bytes.len() as u64 > MAX_CAMERA_FILE_BYTES {
            return Err(Error::format(
                path,
                format!("larger than {MAX_CAMERA_FILE_BYTES} bytes; not a camera file"),
            ));
        }
        let text = String::from_utf8(bytes)
            .map_err(|e| Error::format(path, format!("not UTF-8 text: {e}")))?;
        Camera::from_toml_str(&text, &path.display().to_string())
    }

    /// Validates a parsed configuration. Errors are [`Error::Invalid`] with
    /// the dotted field name (`lens.f1_mm`) as `what`.
    pub fn from_config(config: CameraConfig) -> Result<Camera> {
        let lc = &config.lens;
        let aperture_mm = positive("lens.aperture_mm", lc.aperture_mm)?;
        let lens = match lc.kind {
            LensKind::Telecentric => {
                let why = "with kind = \"telecentric\"";
                unused("lens.focal_length_mm", &lc.focal_length_mm, why)?;
                Lens::Telecentric(TelecentricLens {
                    f1_mm: required("lens.f1_mm", lc.f1_mm, "the telecentric lens needs it")?,
                    f2_mm: required("lens.f2_mm", lc.f2_mm, "the telecentric lens needs it")?,
                    aperture_mm,
                })
            }
            LensKind::Thin => {
                let why = "with kind = \"thin\" (use focal_length_mm)";
                unused("lens.f1_mm", &lc.f1_mm, why)?;
                unused("lens.f2_mm", &lc.f2_mm, why)?;
                Lens::Thin(ThinLens {
                    focal_length_mm: required(
                        "lens.focal_length_mm",
                        lc.focal_length_mm,
                        "the thin lens needs it",
                    )?,
                    aperture_mm,
                })
            }
        };

        let sc = &config.sensor;
        let pixel_pitch_mm = positive("sensor.pixel_pitch_mm", sc.pixel_pitch_mm)?;
        if sc.width_px == 0 {
            return Err(invalid("sensor.width_px", "must be at least 1"));
        }
        if sc.height_px == 0 {
            return Err(invalid("sensor.height_px", "must be at least 1"));
        }
        let limits = ipsf_core::Limits::default();
        if (sc.width_px as u64).saturating_mul(sc.height_px as u64) > limits.max_pixels {
            return Err(Error::too_large(
                "sensor.width_px x sensor.height_px",
                format!(
                    "{} x {} exceeds the limit of {} pixels",
                    sc.width_px, sc.height_px, limits.max_pixels
                ),
            ));
        }

        let cc = &config.capture;
        let exposure_s = positive("capture.exposure_s", cc.exposure_s)?;

        // Focus at t = 0: exactly one of p and u_f.
        let min_u = lens.min_object_distance_mm();
        let (sensor_distance_mm, focus_mm) = match (sc.distance_mm, cc.focus_mm) {
            (Some(_), Some(_)) => {
                return Err(invalid(
                    "capture.focus_mm",
                    "give either sensor.distance_mm or capture.focus_mm, not both",
                ));
            }
            (None, None) => {
                return Err(invalid(
                    "capture.focus_mm",
                    "missing (give the object distance in focus at t = 0, or sensor.distance_mm)",
                ));
            }
            (Some(p), None) => {
                let p = positive("sensor.distance_mm", p)?;
                let u = lens.focus_object_distance_mm(p);
                if !(u.is_finite() && u > min_u) {
                    return Err(invalid(
                        "sensor.distance_mm",
                        format!("{p} mm focuses no real object in front of the lens"),
                    ));
                }
                (p, u)
            }
            (None, Some(u)) => {
                let u = positive("capture.focus_mm", u)?;
                if u <= min_u {
                    return Err(invalid(
                        "capture.focus_mm",
                        format!("{u} mm is inside the focal length ({min_u} mm): no real image"),
                    ));
                }
                let p = lens.focus_sensor_distance_mm(u);
                if !(p.is_finite() && p > 0.0) {
                    return Err(invalid(
                        "capture.focus_mm",
                        format!(
                            "{u} mm has no real image behind lens 2 (the sensor distance would be {p} mm)"
                        ),
                    ));
                }
                (p, u)
            }
        };

        let capture = match cc.mode {
            CaptureMode::Static => {
                let why = "with mode = \"static\"";
                unused("capture.sweep", &cc.sweep, why)?;
                unused("capture.sweep_distance_mm", &cc.sweep_distance_mm, why)?;
                unused(
                    "capture.sweep_speed_mm_per_s",
                    &cc.sweep_speed_mm_per_s,
                    why,
                )?;
                unused(
                    "capture.levin_max_speed_px_per_s",
                    &cc.levin_max_speed_px_per_s,
                    why,
                )?;
                Capture::Static
            }
            CaptureMode::Levin => {
                let why = "with mode = \"levin\" (the Levin camera does not sweep focus)";
                unused("capture.sweep", &cc.sweep, why)?;
                unused("capture.sweep_distance_mm", &cc.sweep_distance_mm, why)?;
                unused(
                    "capture.sweep_speed_mm_per_s",
                    &cc.sweep_speed_mm_per_s,
                    why,
                )?;
                Capture::Levin {
                    max_speed_px_per_s: required(
                        "capture.levin_max_speed_px_per_s",
                        cc.levin_max_speed_px_per_s,
                        "mode = \"levin\" needs it",
                    )?,
                }
            }
            CaptureMode::FocusSweep => {
                unused(
                    "capture.levin_max_speed_px_per_s",
                    &cc.levin_max_speed_px_per_s,
                    "with mode = \"focus-sweep\"",
                )?;
                let sweep = cc.sweep.unwrap_or_default();
                let speed_mm_per_s = match (cc.sweep_distance_mm, cc.sweep_speed_mm_per_s) {
                    (Some(_), Some(_)) => {
                        return Err(invalid(
                            "capture.sweep_speed_mm_per_s",
                            "give either sweep_distance_mm or sweep_speed_mm_per_s, not both",
                        ));
                    }
                    (None, None) => {
                        return Err(invalid(
                            "capture.sweep_distance_mm",
                            "missing (a focus sweep needs sweep_distance_mm or sweep_speed_mm_per_s)",
                        ));
                    }
                    (Some(d), None) => positive("capture.sweep_distance_mm", d)? / exposure_s,
                    (None, Some(s)) => positive("capture.sweep_speed_mm_per_s", s)?,
                };
                if sweep == Sweep::Sensor {
                    // Every sensor position of the sweep must be in front of
                    // the lens and focus a real object.
                    let half_mm = speed_mm_per_s * exposure_s / 2.0;
                    for p in [sensor_distance_mm - half_mm, sensor_distance_mm + half_mm] {
                        let u = lens.focus_object_distance_mm(p);
                        if !(p > 0.0 && u.is_finite() && u > min_u) {
                            return Err(invalid(
                                "capture.sweep_distance_mm",
                                format!(
                                    "the sensor sweep reaches {p} mm from the lens, where no \
                                     real object is in focus"
                                ),
                            ));
                        }
                    }
                }
                Capture::FocusSweep {
                    sweep,
                    speed_mm_per_s,
                }
            }
        };

        Ok(Camera {
            lens,
            pixel_pitch_mm,
            width_px: sc.width_px,
            height_px: sc.height_px,
            exposure_s,
            sensor_distance_mm,
            focus_mm,
            capture,
            config,
            conversions: Vec::new(),
        })
    }

    /// The model fields that were derived from datasheet fields when the
    /// camera was read from a file (empty for a camera built from a
    /// [`CameraConfig`]), in the order they were converted.
    pub fn conversions(&self) -> &[Conversion] {
        &self.conversions
    }

    /// The configuration this camera was built from (for metadata).
    pub fn config(&self) -> &CameraConfig {
        &self.config
    }

    /// The lens.
    pub fn lens(&self) -> &Lens {
        &self.lens
    }

    /// The capture mode with its parameters.
    pub fn capture(&self) -> &Capture {
        &self.capture
    }

    /// Exposure time `T`, s; time `t` runs over `[-T/2, T/2]`.
    pub fn exposure_s(&self) -> f64 {
        self.exposure_s
    }

    /// Pixel pitch, mm.
    pub fn pixel_pitch_mm(&self) -> f64 {
        self.pixel_pitch_mm
    }

    /// Sensor size in pixels, `(width, height)`.
    pub fn sensor_px(&self) -> (usize, usize) {
        (self.width_px, self.height_px)
    }

    /// The sensor centre in array coordinates `(x, y)`:
    /// `((width - 1) / 2, (height - 1) / 2)` (pixel centres are at integer
    /// coordinates). Add it to an [`ImagePoint`] to get array coordinates.
    pub fn centre_px(&self) -> (f64, f64) {
        (
            (self.width_px as f64 - 1.0) / 2.0,
            (self.height_px as f64 - 1.0) / 2.0,
        )
    }

    /// Distance from the sensor centre to the farthest pixel centre, px.
    pub fn corner_radius_px(&self) -> f64 {
        let (cx, cy) = self.centre_px();
        cx.hypot(cy)
    }

    /// The object distance in focus at `t = 0`, mm.
    pub fn focus_mm(&self) -> f64 {
        self.focus_mm
    }

    /// The (last) lens to sensor distance `p` at `t = 0`, mm.
    pub fn sensor_distance_mm(&self) -> f64 {
        self.sensor_distance_mm
    }

    /// Speed of the focus sweep along the axis, mm/s; `None` without one.
    pub fn sweep_speed_mm_per_s(&self) -> Option<f64> {
        match self.capture {
            Capture::FocusSweep { speed_mm_per_s, .. } => Some(speed_mm_per_s),
            _ => None,
        }
    }

    /// A copy of this camera with another sweep speed (mm/s, positive).
    /// Returns an error if the camera has no focus sweep or the new sweep
    /// is not physical (see [`Camera::from_config`]).
    pub fn with_sweep_speed(&self, speed_mm_per_s: f64) -> Result<Camera> {
        let mut config = self.config.clone();
        if config.capture.mode != CaptureMode::FocusSweep {
            return Err(invalid("capture.mode", "the camera has no focus sweep"));
        }
        config.capture.sweep_distance_mm = None;
        config.capture.sweep_speed_mm_per_s = Some(speed_mm_per_s);
        Camera::from_config(config)
    }

    /// Lens-to-sensor distance at time `t`, mm: `p0 - s t` for a sensor
    /// sweep, `p0` otherwise.
    pub fn sensor_distance_at_mm(&self, t_s: f64) -> f64 {
        match self.capture {
            Capture::FocusSweep {
                sweep: Sweep::Sensor,
                speed_mm_per_s,
            } => self.sensor_distance_mm - speed_mm_per_s * t_s,
            _ => self.sensor_distance_mm,
        }
    }

    /// Object distance at time `t` of a point at depth `depth_mm` (its
    /// object distance at `t = 0`), mm: `D - s t` for a camera sweep, `D`
    /// otherwise.
    pub fn object_distance_mm(&self, depth_mm: f64, t_s: f64) -> f64 {
        match self.capture {
            Capture::FocusSweep {
                sweep: Sweep::Camera,
                speed_mm_per_s,
            } => depth_mm - speed_mm_per_s * t_s,
            _ => depth_mm,
        }
    }

    /// Checks that a point at `depth_mm` has a real image during the whole
    /// exposure (for a camera sweep, the camera must not come closer than
    /// the focal length). Call it before the other per-depth methods, whose
    /// results are meaningless for a depth that fails it.
    pub fn check_depth(&self, depth_mm: f64) -> Result<()> {
        let min_u = self.lens.min_object_distance_mm();
        let closest = self.object_distance_mm(depth_mm, self.exposure_s / 2.0);
        if !depth_mm.is_finite() || closest.partial_cmp(&min_u) != Some(std::cmp::Ordering::Greater)
        {
            return Err(invalid(
                "depth_mm",
                format!(
                    "{depth_mm} mm comes to {closest} mm from the lens during the exposure; \
                     it must stay beyond {min_u} mm"
                ),
            ));
        }
        Ok(())
    }

    /// Lateral magnification at time `t` for depth `depth_mm`, sensor mm per
    /// object mm: `f2 / f1` (telecentric), `p(t) / u(t)` (thin lens).
    pub fn magnification(&self, depth_mm: f64, t_s: f64) -> f64 {
        self.lens.magnification(
            self.object_distance_mm(depth_mm, t_s),
            self.sensor_distance_at_mm(t_s),
        )
    }

    /// Blur-circle diameter on the sensor at time `t`, mm (Eq. 3 for the
    /// telecentric lens, `a |p - v| / v` for the thin lens).
    pub fn blur_diameter_mm(&self, depth_mm: f64, t_s: f64) -> f64 {
        self.lens.blur_diameter_mm(
            self.object_distance_mm(depth_mm, t_s),
            self.sensor_distance_at_mm(t_s),
        )
    }

    /// Blur-circle radius at time `t`, px.
    pub fn blur_radius_px(&self, depth_mm: f64, t_s: f64) -> f64 {
        self.blur_diameter_mm(depth_mm, t_s) / (2.0 * self.pixel_pitch_mm)
    }

    /// Horizontal image displacement of the Levin camera at time `t`, px:
    /// `-(S / T) t^2` (the camera moves by `+(S/T) t^2`, the image the other
    /// way), so image speeds `2 (S/T) t` cover `[-S, S]` over the exposure.
    /// Zero for the other capture modes.
    pub fn levin_shift_px(&self, t_s: f64) -> f64 {
        match self.capture {
            Capture::Levin { max_speed_px_per_s } => {
                -(max_speed_px_per_s / self.exposure_s) * t_s * t_s
            }
            _ => 0.0,
        }
    }

    /// Where the scene point at lateral object position `(x_mm, y_mm)` from
    /// the optical axis and depth `depth_mm` (object distance at `t = 0`) is
    /// imaged at time `t_s`: the blur-circle centre relative to the sensor
    /// centre in px (x right, y down, upright image) and its radius in px.
    ///
    /// The centre is the chief ray's intersection with the sensor,
    /// `M(t) (x, y) / pitch` with `M` = [`Camera::magnification`], plus the
    /// Levin shift; the radius is [`Camera::blur_radius_px`]. The depth must
    /// pass [`Camera::check_depth`].
    pub fn image_point(&self, x_mm: f64, y_mm: f64, depth_mm: f64, t_s: f64) -> ImagePoint {
        let u = self.object_distance_mm(depth_mm, t_s);
        let p = self.sensor_distance_at_mm(t_s);
        let scale = self.lens.magnification(u, p) / self.pixel_pitch_mm;
        ImagePoint {
            x_px: scale * x_mm + self.levin_shift_px(t_s),
            y_px: scale * y_mm,
            radius_px: self.lens.blur_diameter_mm(u, p) / (2.0 * self.pixel_pitch_mm),
        }
    }

    /// The time at which depth `depth_mm` is in focus if the sweep went on
    /// forever, s; `None` without a focus sweep.
    ///
    /// Camera sweep: `u(t_f) = u_f`, so `t_f = (D - u_f) / s`.
    /// Sensor sweep: `p(t_f) = p_focus(D)`, so `t_f = (p0 - p_focus(D)) / s`.
    pub fn focus_time_unbounded_s(&self, depth_mm: f64) -> Option<f64> {
        match self.capture {
            Capture::FocusSweep {
                sweep: Sweep::Camera,
                speed_mm_per_s,
            } => Some((depth_mm - self.focus_mm) / speed_mm_per_s),
            Capture::FocusSweep {
                sweep: Sweep::Sensor,
                speed_mm_per_s,
            } => Some(
                (self.sensor_distance_mm - self.lens.focus_sensor_distance_mm(depth_mm))
                    / speed_mm_per_s,
            ),
            _ => None,
        }
    }

    /// The focus time `t_f` of depth `depth_mm` if it lies in the exposure
    /// `[-T/2, T/2]`, s.
    pub fn focus_time_s(&self, depth_mm: f64) -> Option<f64> {
        self.focus_time_unbounded_s(depth_mm)
            .filter(|t| t.abs() <= self.exposure_s / 2.0)
    }

    /// The focus offset `t_f / (T/2)` of the kernels (docs/CONVENTIONS.md; 0: in focus at
    /// mid-exposure, in `[-1, 1]` when in focus during the exposure);
    /// `None` without a focus sweep.
    pub fn focus_offset(&self, depth_mm: f64) -> Option<f64> {
        self.focus_time_unbounded_s(depth_mm)
            .map(|t| t / (self.exposure_s / 2.0))
    }

    /// The blur speed `s_b = |d radius / dt|` at the focus time of depth
    /// `depth_mm`, px/s (radius, not diameter); 0 without a focus sweep.
    ///
    /// - Telecentric, camera sweep (the paper's Eq. 3 with `du/dt = -s`):
    ///   `db/dt = a f2 s / f1^2`, so `s_b = a f2 s / (2 f1^2 pitch)`, the same
    ///   at every depth and every instant.
    /// - Telecentric, sensor sweep: `db/dp = a / f2`, so
    ///   `s_b = a s / (2 f2 pitch)`.
    /// - Thin lens, camera sweep: `b = a |p/f - p/u - 1|`, so
    ///   `|db/dt| = a p s / u^2`; at the focus time `u = u_f`, so
    ///   `s_b = a p s / (2 u_f^2 pitch)`, the same at every depth.
    /// - Thin lens, sensor sweep: `b = a |p - v| / v` with `v` fixed by the
    ///   depth, so `s_b = a s / (2 v(D) pitch)`.
    ///
    /// With the thin lens the radius is only locally linear in time; this is
    /// its slope at the focus time (the IPSF model's `s_b`).
    pub fn blur_speed_px_per_s(&self, depth_mm: f64) -> f64 {
        let Capture::FocusSweep {
            sweep,
            speed_mm_per_s: s,
        } = self.capture
        else {
            return 0.0;
        };
        let a = self.lens.aperture_mm();
        let diameter_speed_mm_per_s = match (&self.lens, sweep) {
            (Lens::Telecentric(l), Sweep::Camera) => a * l.f2_mm * s / (l.f1_mm * l.f1_mm),
            (Lens::Telecentric(l), Sweep::Sensor) => a * s / l.f2_mm,
            (Lens::Thin(_), Sweep::Camera) => {
                a * self.sensor_distance_mm * s / (self.focus_mm * self.focus_mm)
            }
            (Lens::Thin(l), Sweep::Sensor) => a * s / l.image_distance_mm(depth_mm),
        };
        diameter_speed_mm_per_s / (2.0 * self.pixel_pitch_mm)
    }

    /// The kernel radius `R = s_b T / 2`, px: the blur radius at the ends of
    /// the exposure of a point in focus at mid-exposure.
    pub fn kernel_radius_px(&self, depth_mm: f64) -> f64 {
        self.blur_speed_px_per_s(depth_mm) * self.exposure_s / 2.0
    }

    /// The blur radii at the two ends of the exposure, `(r(-T/2), r(T/2))`,
    /// px, from the lens formula itself. For a depth in focus at
    /// mid-exposure both equal [`Camera::kernel_radius_px`] with the
    /// telecentric lens; with the thin lens under a camera sweep they differ
    /// from it (and from each other) by the curvature of `1/u(t)`, a
    /// relative `s T / (2 u_f)` to first order.
    pub fn blur_radius_ends_px(&self, depth_mm: f64) -> (f64, f64) {
        let half = self.exposure_s / 2.0;
        (
            self.blur_radius_px(depth_mm, -half),
            self.blur_radius_px(depth_mm, half),
        )
    }

    /// Radial image speed that the sweep itself causes, px/s, positive
    /// outward, for a static point imaged at radius `r_px` from the sensor
    /// centre at time `t`, depth `depth_mm`.
    ///
    /// The image radius is `r = M(t) X / pitch` for a lateral object offset
    /// `X`, so `dr/dt = r (dM/dt) / M`. With the thin lens `M = p / u`:
    /// camera sweep, `du/dt = -s`, `dr/dt = r s / u(t)` (the image grows:
    /// zoom); sensor sweep, `dp/dt = -s`, `dr/dt = -r s / p(t)`. Zero for the
    /// telecentric lens (constant magnification) and without a sweep.
    pub fn radial_speed_px_per_s(&self, r_px: f64, depth_mm: f64, t_s: f64) -> f64 {
        match (&self.lens, self.capture) {
            (
                Lens::Thin(_),
                Capture::FocusSweep {
                    sweep: Sweep::Camera,
                    speed_mm_per_s,
                },
            ) => r_px * speed_mm_per_s / self.object_distance_mm(depth_mm, t_s),
            (
                Lens::Thin(_),
                Capture::FocusSweep {
                    sweep: Sweep::Sensor,
                    speed_mm_per_s,
                },
            ) => -r_px * speed_mm_per_s / self.sensor_distance_at_mm(t_s),
            _ => 0.0,
        }
    }

    /// The depths in focus at some instant of the exposure, `(near, far)`,
    /// mm: the object distance in focus at `t = -T/2` and at `t = T/2`.
    /// Camera sweep: `u_f -+ s T / 2`; sensor sweep: the object distances
    /// focused by `p0 +- s T / 2` (far may be infinite). Without a sweep,
    /// `(u_f, u_f)`.
    pub fn focus_range_mm(&self) -> (f64, f64) {
        let half_s = self.exposure_s / 2.0;
        match self.capture {
            Capture::FocusSweep {
                sweep: Sweep::Camera,
                speed_mm_per_s,
            } => (
                self.focus_mm - speed_mm_per_s * half_s,
                self.focus_mm + speed_mm_per_s * half_s,
            ),
            Capture::FocusSweep {
                sweep: Sweep::Sensor,
                ..
            } => {
                let far = self
                    .lens
                    .focus_object_distance_mm(self.sensor_distance_at_mm(half_s));
                (
                    self.lens
                        .focus_object_distance_mm(self.sensor_distance_at_mm(-half_s)),
                    if far > 0.0 { far } else { f64::INFINITY },
                )
            }
            _ => (self.focus_mm, self.focus_mm),
        }
    }

    /// Depth of field of the camera held still at its `t = 0` focus:
    /// `(near, far)` depths whose blur radius is at most `radius_px`, mm
    /// (far may be infinite).
    ///
    /// Telecentric: `|e| <= k / a` with `k = 2 radius pitch` and
    /// `e` linear in `u` with slope `f2 / f1^2`, so
    /// `u = u_f -+ k f1^2 / (a f2)` (near clamped at 0).
    /// Thin lens: `e = p (1/f - 1/u) - 1` lies in `[-k/a, k/a]` for
    /// `1/u` in `[1/f - (1 + k/a)/p, 1/f - (1 - k/a)/p]`.
    pub fn depth_of_field_mm(&self, radius_px: f64) -> (f64, f64) {
        let k_over_a = 2.0 * radius_px * self.pixel_pitch_mm / self.lens.aperture_mm();
        match &self.lens {
            Lens::Telecentric(l) => {
                let half = k_over_a * l.f1_mm * l.f1_mm / l.f2_mm;
                ((self.focus_mm - half).max(0.0), self.focus_mm + half)
            }
            Lens::Thin(l) => {
                let f = l.focal_length_mm;
                let p = self.sensor_distance_mm;
                let inv_near = 1.0 / f - (1.0 - k_over_a) / p;
                let inv_far = 1.0 / f - (1.0 + k_over_a) / p;
                let near = if inv_near < 1.0 / f {
                    1.0 / inv_near
                } else {
                    f
                };
                let far = if inv_far > 0.0 {
                    1.0 / inv_far
                } else {
                    f64::INFINITY
                };
                (near, far)
            }
        }
    }
}
