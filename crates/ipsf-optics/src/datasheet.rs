//! Lenses and sensors as datasheets give them, converted once to the
//! model's fields.
//!
//! A camera file may describe its lens and sensor by the model's own fields
//! ([`CameraConfig`]) or by the numbers a catalogue prints. The datasheet
//! fields are read into [`CameraFile`] and [`CameraFile::resolve`] turns
//! them into a [`CameraConfig`], with one [`Conversion`] per derived field
//! so that `ipsf design` can show what was assumed. The TOML text is read
//! here too ([`CameraFile::from_toml_str`], and
//! [`CameraConfig::from_toml_str`] for the resolved model fields), with
//! one-line errors naming the table and key:
//!
//! ```toml
//! [lens]
//! kind = "telecentric"
//! magnification = 0.17          # f2 / f1
//! working_distance_mm = 113.0   # -> f1_mm (and the default focus_mm)
//! f_number = 4.0                # image-side working F-number -> aperture_mm
//!
//! [sensor]
//! pixel_pitch_mm = 0.00465
//! format = "1/2\""              # or width_mm + height_mm, or width_px + height_px
//! ```
//!
//! # Conversions
//!
//! - **Telecentric lens** (bilateral, the model of [`crate::lens`]): the
//!   object in focus with the sensor at the rear focal plane is at the front
//!   focal plane, so the working distance (object to the front lens) is the
//!   model's `f1`: `f1 = working_distance_mm`. The magnification of a
//!   bilateral telecentric lens is `f2 / f1` at every depth, so
//!   `f2 = magnification * f1`. Either of `f1_mm` and `working_distance_mm`,
//!   either of `f2_mm` and `magnification`, may be given (not both).
//! - **F-number of a telecentric lens**: datasheets give the image-side
//!   *working* F-number `N_w = 1 / (2 NA')`, with `NA'` the image-side
//!   numerical aperture. The aperture of diameter `a` at the common focal
//!   plane sends cones of half-angle `atan(a / (2 f2))` to the sensor, so
//!   paraxially `N_w = f2 / a` and `a = f2 / N_w`.
//! - **F-number of a thin lens**: the usual infinity F-number `N = f / a`,
//!   so `a = focal_length_mm / f_number`.
//! - **Focus**: without `capture.focus_mm` and `sensor.distance_mm`, a
//!   telecentric lens given by its working distance is in focus at it at
//!   mid-exposure: `focus_mm = working_distance_mm`.
//! - **Sensor size**: `pixel_pitch_mm` is always needed; the size in pixels
//!   is `width_px` and `height_px`, or `round(width_mm / pitch)` and
//!   `round(height_mm / pitch)`, with the millimetres given directly or by
//!   an optical `format` ([`SENSOR_FORMATS`]).

use serde::{Deserialize, Serialize};

use crate::config::{CameraConfig, CaptureConfig, LensConfig, LensKind, SensorConfig};
use ipsf_core::{Error, Result};

/// Optical formats (type designations) and their nominal active areas,
/// width x height in mm, as sensor datasheets list them (4:3 video-tube
/// types; "4/3" is Four Thirds; "full-frame" is 35 mm film).
pub const SENSOR_FORMATS: &[(&str, f64, f64)] = &[
    ("1/4\"", 3.2, 2.4),
    ("1/3\"", 4.8, 3.6),
    ("1/2.5\"", 5.76, 4.29),
    ("1/2\"", 6.4, 4.8),
    ("1/1.8\"", 7.18, 5.32),
    ("2/3\"", 8.8, 6.6),
    ("1\"", 12.8, 9.6),
    ("4/3\"", 17.3, 13.0),
    ("full-frame", 36.0, 24.0),
];

/// A camera file as written, model fields and datasheet fields alike.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    /// The lens.
    pub lens: LensFile,
    /// The sensor.
    pub sensor: SensorFile,
    /// The capture (the model's fields only).
    #[serde(default)]
    pub capture: CaptureConfig,
}

/// `[lens]` as written: [`LensConfig`]'s fields, each optional, and the
/// datasheet fields.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LensFile {
    /// `"telecentric"` or `"thin"`.
    pub kind: LensKind,
    /// Front focal length (telecentric), mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f1_mm: Option<f64>,
    /// Rear focal length (telecentric), mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f2_mm: Option<f64>,
    /// Focal length (thin), mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub focal_length_mm: Option<f64>,
    /// Aperture diameter, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aperture_mm: Option<f64>,
    /// Datasheet: magnification `f2 / f1` (telecentric).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub magnification: Option<f64>,
    /// Datasheet: working distance, object to front lens (telecentric), mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub working_distance_mm: Option<f64>,
    /// Datasheet: F-number (image-side working F-number for a telecentric
    /// lens, infinity F-number for a thin lens).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_number: Option<f64>,
}

/// `[sensor]` as written.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFile {
    /// Pixel pitch (square pixels), mm.
    pub pixel_pitch_mm: f64,
    /// Width, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width_px: Option<usize>,
    /// Height, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_px: Option<usize>,
    /// Datasheet: width of the active area, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width_mm: Option<f64>,
    /// Datasheet: height of the active area, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_mm: Option<f64>,
    /// Datasheet: optical format, one of [`SENSOR_FORMATS`] (`"1/2\""`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub format: Option<String>,
    /// Lens-to-sensor distance at `t = 0`, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_mm: Option<f64>,
}

/// One model field derived from datasheet fields.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Conversion {
    /// The model field, dotted (`lens.f1_mm`).
    pub field: &'static str,
    /// Its value, in the field's unit.
    pub value: f64,
    /// Where it came from: the formula with the datasheet values.
    pub from: String,
}

fn positive(field: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(
            field,
            format!("must be positive and finite, got {v}"),
        ))
    }
}

fn not_both<T, U>(a: &str, va: &Option<T>, b: &str, vb: &Option<U>) -> Result<()> {
    if va.is_some() && vb.is_some() {
        Err(Error::invalid(
            b,
            format!("give either {a} or {b}, not both"),
        ))
    } else {
        Ok(())
    }
}

fn unused<T>(field: &str, v: &Option<T>, why: &str) -> Result<()> {
    if v.is_some() {
        Err(Error::invalid(field, format!("not used {why}; remove it")))
    } else {
        Ok(())
    }
}

impl CameraFile {
    /// Converts the datasheet fields into the model's (see the module
    /// docs) and returns the model configuration with the conversions made.
    /// Model fields given directly pass through unchanged (their values are
    /// checked later by [`crate::Camera::from_config`]).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the field, for a field given twice (model
    /// and datasheet form), a datasheet field the lens kind does not use, an
    /// unknown format, a missing size or aperture, or a non-positive value.
    pub fn resolve(self) -> Result<(CameraConfig, Vec<Conversion>)> {
        let mut notes = Vec::new();
        let l = self.lens;
        not_both(
            "lens.aperture_mm",
            &l.aperture_mm,
            "lens.f_number",
            &l.f_number,
        )?;
        let mut focus_mm = self.capture.focus_mm;
        let lens = match l.kind {
            LensKind::Telecentric => {
                not_both(
                    "lens.f1_mm",
                    &l.f1_mm,
                    "lens.working_distance_mm",
                    &l.working_distance_mm,
                )?;
                not_both(
                    "lens.f2_mm",
                    &l.f2_mm,
                    "lens.magnification",
                    &l.magnification,
                )?;
                let f1 = match l.working_distance_mm {
                    Some(wd) => {
                        let wd = positive("lens.working_distance_mm", wd)?;
                        notes.push(Conversion {
                            field: "lens.f1_mm",
                            value: wd,
                            from: format!(
                                "working_distance_mm = {wd}: the object plane in focus is lens 1's front focal plane"
                            ),
                        });
                        if focus_mm.is_none() && self.sensor.distance_mm.is_none() {
                            focus_mm = Some(wd);
                            notes.push(Conversion {
                                field: "capture.focus_mm",
                                value: wd,
                                from: format!(
                                    "working_distance_mm = {wd}: in focus there at mid-exposure"
                                ),
                            });
                        }
                        Some(wd)
                    }
                    None => l.f1_mm,
                };
                let f2 = match (l.magnification, f1) {
                    (Some(m), Some(f1)) => {
                        let m = positive("lens.magnification", m)?;
                        let f2 = m * f1;
                        notes.push(Conversion {
                            field: "lens.f2_mm",
                            value: f2,
                            from: format!("magnification {m} x f1 {f1} mm (m = f2 / f1)"),
                        });
                        Some(f2)
                    }
                    (Some(_), None) => {
                        return Err(Error::invalid(
                            "lens.magnification",
                            "needs lens.working_distance_mm or lens.f1_mm to give f2",
                        ));
                    }
                    (None, _) => l.f2_mm,
                };
                let aperture = match (l.f_number, f2) {
                    (Some(n), Some(f2)) => {
                        let n = positive("lens.f_number", n)?;
                        let a = f2 / n;
                        notes.push(Conversion {
                            field: "lens.aperture_mm",
                            value: a,
                            from: format!(
                                "f2 {f2:.4} mm / working F-number {n} (image side, N_w = f2 / a = 1 / (2 NA'))"
                            ),
                        });
                        Some(a)
                    }
                    (Some(_), None) => {
                        return Err(Error::invalid(
                            "lens.f_number",
                            "needs f2 (lens.f2_mm or lens.magnification) to give the aperture",
                        ));
                    }
                    (None, _) => l.aperture_mm,
                };
                LensConfig {
                    kind: l.kind,
                    f1_mm: f1,
                    f2_mm: f2,
                    focal_length_mm: l.focal_length_mm,
                    aperture_mm: aperture.ok_or_else(|| {
                        Error::invalid("lens.aperture_mm", "missing (or give lens.f_number)")
                    })?,
                }
            }
            LensKind::Thin => {
                let why = "with kind = \"thin\"";
                unused("lens.magnification", &l.magnification, why)?;
                unused("lens.working_distance_mm", &l.working_distance_mm, why)?;
                let aperture = match (l.f_number, l.focal_length_mm) {
                    (Some(n), Some(f)) => {
                        let n = positive("lens.f_number", n)?;
                        let a = f / n;
                        notes.push(Conversion {
                            field: "lens.aperture_mm",
                            value: a,
                            from: format!("focal length {f} mm / F-number {n} (N = f / a)"),
                        });
                        Some(a)
                    }
                    (Some(_), None) => {
                        return Err(Error::invalid(
                            "lens.f_number",
                            "needs lens.focal_length_mm to give the aperture",
                        ));
                    }
                    (None, _) => l.aperture_mm,
                };
                LensConfig {
                    kind: l.kind,
                    f1_mm: l.f1_mm,
                    f2_mm: l.f2_mm,
                    focal_length_mm: l.focal_length_mm,
                    aperture_mm: aperture.ok_or_else(|| {
                        Error::invalid("lens.aperture_mm", "missing (or give lens.f_number)")
                    })?,
                }
            }
        };

        let s = self.sensor;
        let pitch = s.pixel_pitch_mm;
        not_both("sensor.format", &s.format, "sensor.width_mm", &s.width_mm)?;
        not_both("sensor.format", &s.format, "sensor.height_mm", &s.height_mm)?;
        not_both(
            "sensor.width_px",
            &s.width_px,
            "sensor.width_mm",
            &s.width_mm,
        )?;
        not_both(
            "sensor.height_px",
            &s.height_px,
            "sensor.height_mm",
            &s.height_mm,
        )?;
        not_both("sensor.width_px", &s.width_px, "sensor.format", &s.format)?;
        not_both("sensor.height_px", &s.height_px, "sensor.format", &s.format)?;
        let mm = match (&s.format, s.width_mm, s.height_mm) {
            (Some(f), _, _) => {
                let (_, w, h) = SENSOR_FORMATS
                    .iter()
                    .find(|(name, _, _)| name == f)
                    .ok_or_else(|| {
                        let names: Vec<&str> = SENSOR_FORMATS.iter().map(|f| f.0).collect();
                        Error::invalid(
                            "sensor.format",
                            format!("unknown format '{f}' (known: {})", names.join(", ")),
                        )
                    })?;
                Some((*w, *h, format!("format {f} ({w} x {h} mm)")))
            }
            (None, Some(w), Some(h)) => Some((
                positive("sensor.width_mm", w)?,
                positive("sensor.height_mm", h)?,
                format!("{w} x {h} mm"),
            )),
            (None, Some(_), None) => {
                return Err(Error::invalid(
                    "sensor.height_mm",
                    "missing (width_mm needs it)",
                ));
            }
            (None, None, Some(_)) => {
                return Err(Error::invalid(
                    "sensor.width_mm",
                    "missing (height_mm needs it)",
                ));
            }
            (None, None, None) => None,
        };
        let (width_px, height_px) = match mm {
            Some((w, h, what)) => {
                let pitch = positive("sensor.pixel_pitch_mm", pitch)?;
                let (wp, hp) = ((w / pitch).round(), (h / pitch).round());
                if !(wp >= 1.0 && hp >= 1.0 && wp < 1e9 && hp < 1e9) {
                    return Err(Error::invalid(
                        "sensor.pixel_pitch_mm",
                        format!("{pitch} mm gives {wp} x {hp} pixels on {what}"),
                    ));
                }
                for (field, v, side) in [("sensor.width_px", wp, w), ("sensor.height_px", hp, h)] {
                    notes.push(Conversion {
                        field,
                        value: v,
                        from: format!("{what}: round({side} mm / pitch {pitch} mm)"),
                    });
                }
                (wp as usize, hp as usize)
            }
            None => (
                s.width_px.ok_or_else(|| {
                    Error::invalid(
                        "sensor.width_px",
                        "missing (or give format, or width_mm and height_mm)",
                    )
                })?,
                s.height_px.ok_or_else(|| {
                    Error::invalid(
                        "sensor.height_px",
                        "missing (or give format, or width_mm and height_mm)",
                    )
                })?,
            ),
        };
        let sensor = SensorConfig {
            pixel_pitch_mm: pitch,
            width_px,
            height_px,
            distance_mm: s.distance_mm,
        };
        let mut capture = self.capture;
        capture.focus_mm = focus_mm;
        Ok((
            CameraConfig {
                lens,
                sensor,
                capture,
            },
            notes,
        ))
    }
}

impl CameraConfig {
    /// Parses TOML text, converting datasheet fields ([`crate::datasheet`])
    /// to the model's. `origin` (usually the file name) starts every error
    /// message. The syntax, the field names and the datasheet conversions
    /// are checked here; the values by [`crate::Camera::from_config`].
    pub fn from_toml_str(s: &str, origin: &str) -> Result<CameraConfig> {
        Ok(CameraFile::from_toml_str(s, origin)?
            .resolve()
            .map_err(|e| at_origin(e, origin))?
            .0)
    }
}

/// An [`Error::Invalid`] about a field, as a format error of the
/// file `origin`: `origin: field: message`.
pub(crate) fn at_origin(e: Error, origin: &str) -> Error {
    match e {
        Error::Invalid { what, message } => Error::format(origin, format!("{what}: {message}")),
        other => other,
    }
}

impl CameraFile {
    /// Parses TOML text as written (model and datasheet fields). `origin`
    /// starts every error message; only the syntax and the field names are
    /// checked here.
    pub fn from_toml_str(s: &str, origin: &str) -> Result<CameraFile> {
        toml::from_str(s).map_err(|e| Error::format(origin, describe(s, &e)))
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
