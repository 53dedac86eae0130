//! The camera description as written in a TOML file.
//!
//! ```toml
//! [lens]
//! kind = "telecentric"     # or "thin"
//! f1_mm = 60.0             # telecentric only
//! f2_mm = 60.0             # telecentric only
//! # focal_length_mm = 50.0 # thin only
//! aperture_mm = 10.0
//!
//! [sensor]
//! pixel_pitch_mm = 0.02
//! width_px = 512
//! height_px = 512
//! # distance_mm = 60.0     # lens(-2)-to-sensor distance p at t = 0
//!
//! [capture]
//! mode = "focus-sweep"     # "static" | "focus-sweep" | "levin"
//! exposure_s = 1.0
//! sweep = "camera"         # "camera" | "sensor"
//! sweep_distance_mm = 11.0 # or sweep_speed_mm_per_s
//! focus_mm = 60.0          # object distance in focus at t = 0
//! # levin_max_speed_px_per_s = 40.0  # levin only
//! ```
//!
//! Defaults: `capture.mode = "focus-sweep"`, `capture.exposure_s = 1.0`,
//! `capture.sweep = "camera"`. Exactly one of `sensor.distance_mm` and
//! `capture.focus_mm` fixes the focus at `t = 0`; a focus sweep needs exactly
//! one of `sweep_distance_mm` and `sweep_speed_mm_per_s`; Levin capture needs
//! `levin_max_speed_px_per_s`. Unknown fields, and fields that the chosen
//! lens kind or capture mode does not use, are refused with their name.
//! [`Camera::from_config`](crate::Camera::from_config) checks the values.
//!
//! Lenses and sensors may also be given as datasheets give them
//! (magnification, working distance, F-number, optical format): see
//! [`crate::datasheet`].

use serde::{Deserialize, Serialize};

/// A whole camera file: `[lens]`, `[sensor]`, `[capture]`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// The lens.
    pub lens: LensConfig,
    /// The sensor.
    pub sensor: SensorConfig,
    /// How the exposure is taken. By default, a one-second camera sweep
    /// (the distance or speed must still be given).
    #[serde(default)]
    pub capture: CaptureConfig,
}

/// Lens kind, as written in `lens.kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LensKind {
    /// The paper's bilateral telecentric lens (`f1_mm`, `f2_mm`).
    Telecentric,
    /// An ordinary thin (perspective) lens (`focal_length_mm`).
    Thin,
}

/// `[lens]`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LensConfig {
    /// `"telecentric"` or `"thin"`.
    pub kind: LensKind,
    /// Front focal length of the telecentric lens, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f1_mm: Option<f64>,
    /// Rear focal length of the telecentric lens, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f2_mm: Option<f64>,
    /// Focal length of the thin lens, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub focal_length_mm: Option<f64>,
    /// Aperture diameter, mm.
    pub aperture_mm: f64,
}

/// `[sensor]`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Pixel pitch (square pixels), mm.
    pub pixel_pitch_mm: f64,
    /// Image width, pixels.
    pub width_px: usize,
    /// Image height, pixels.
    pub height_px: usize,
    /// Distance from the (last) lens to the sensor at `t = 0`, mm. Give this
    /// or `capture.focus_mm`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_mm: Option<f64>,
}

/// Capture mode, as written in `capture.mode`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CaptureMode {
    /// Nothing moves during the exposure.
    Static,
    /// The focus sweeps through depth (the camera or the sensor moves along
    /// the optical axis). The default.
    #[default]
    FocusSweep,
    /// Levin et al. 2008: the camera moves sideways on a parabola.
    Levin,
}

/// What moves along the axis in a focus sweep, as written in
/// `capture.sweep`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sweep {
    /// The whole camera moves toward the scene (the paper's method). The
    /// default.
    #[default]
    Camera,
    /// The sensor moves toward the lens (Nagahara et al. 2008).
    Sensor,
}

/// `[capture]`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CaptureConfig {
    /// `"static"`, `"focus-sweep"` (default) or `"levin"`.
    #[serde(default)]
    pub mode: CaptureMode,
    /// Exposure time `T`, seconds; time runs over `[-T/2, T/2]`. By
    /// default, 1 s.
    #[serde(default = "default_exposure_s")]
    pub exposure_s: f64,
    /// `"camera"` (default) or `"sensor"`; focus sweep only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<Sweep>,
    /// Distance the camera or sensor travels during the exposure, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep_distance_mm: Option<f64>,
    /// Speed of the camera or sensor along the axis, mm/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep_speed_mm_per_s: Option<f64>,
    /// Object distance in focus at `t = 0`, mm. Give this or
    /// `sensor.distance_mm`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub focus_mm: Option<f64>,
    /// Levin capture: the largest horizontal image speed tracked, px/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub levin_max_speed_px_per_s: Option<f64>,
}

fn default_exposure_s() -> f64 {
    1.0
}

impl Default for CaptureConfig {
    fn default() -> Self {
        CaptureConfig {
            mode: CaptureMode::default(),
            exposure_s: default_exposure_s(),
            sweep: None,
            sweep_distance_mm: None,
            sweep_speed_mm_per_s: None,
            focus_mm: None,
            levin_max_speed_px_per_s: None,
        }
    }
}
