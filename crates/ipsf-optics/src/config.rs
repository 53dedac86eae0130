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

use crate::datasheet::CameraFile;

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

impl CameraConfig {
    /// Parses TOML text, converting datasheet fields ([`crate::datasheet`])
    /// to the model's. `origin` (usually the file name) starts every error
    /// message. The syntax, the field names and the datasheet conversions
    /// are checked here; the values by [`crate::Camera::from_config`].
    pub fn from_toml_str(s: &str, origin: &str) -> ipsf_core::Result<CameraConfig> {
        Ok(CameraFile::from_toml_str(s, origin)?
            .resolve()
            .map_err(|e| at_origin(e, origin))?
            .0)
    }
}

/// An [`ipsf_core::Error::Invalid`] about a field, as a format error of the
/// file `origin`: `origin: field: message`.
pub(crate) fn at_origin(e: ipsf_core::Error, origin: &str) -> ipsf_core::Error {
    match e {
        ipsf_core::Error::Invalid { what, message } => {
            ipsf_core::Error::format(origin, format!("{what}: {message}"))
        }
        other => other,
    }
}

impl CameraFile {
    /// Parses TOML text as written (model and datasheet fields). `origin`
    /// starts every error message; only the syntax and the field names are
    /// checked here.
    pub fn from_toml_str(s: &str, origin: &str) -> ipsf_core::Result<CameraFile> {
        toml::from_str(s).map_err(|e| ipsf_core::Error::format(origin, describe(s, &e)))
    }
}

/// A one-line TOML error: `table.key: message (line L, column C)`, with the
/// key found from the error's position in the text.
fn describe(s: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim().replace('\n', " ");
    // An empty span at the start (or one over the whole text) is about the
    // top level, such as a missing table: no position to report.
    let Some(span) = e
        .span()
        .filter(|sp| sp.start != 0 || (sp.end != 0 && sp.end < s.trim_end().len()))
    else {
        return message;
    };
    let mut start = span.start.min(s.len());
    while !s.is_char_boundary(start) {
        start -= 1;
    }
    let before = &s[..start];
    let line_no = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = before[line_start..].chars().count() + 1;
    let raw_line = s[line_start..].lines().next().unwrap_or("");
    let line = raw_line.trim();
    // The table the position is in: the last `[header]` at or before it
    // (`[name]`, possibly followed by a comment).
    let table = s[..line_start + raw_line.len()]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && !l.starts_with("[["))
        .and_then(|l| l[1..].split(']').next())
        .map(|t| t.trim().to_string());
    let key = if line.starts_with('[') {
        None
    } else {
        line.split_once('=').map(|(k, _)| k.trim().to_string())
    };
    let path = match (table, key) {
        (Some(t), Some(k)) => format!("{t}.{k}: "),
        (None, Some(k)) => format!("{k}: "),
        (Some(t), None) => format!("{t}: "),
        (None, None) => String::new(),
    };
    format!("{path}{message} (line {line_no}, column {col})")
}
