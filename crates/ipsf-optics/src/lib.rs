//! Optics of focus-sweep imaging: lenses, sweeps, camera descriptions, and the
//! quantities in sensor pixels that the kernels and the simulator need.
//!
//! - [`lens`]: the paper's bilateral telecentric lens (its Eq. 1-3) and an
//!   ordinary thin (perspective) lens: blur-circle diameter, focus, and
//!   magnification.
//! - [`config`]: the camera TOML file ([`CameraConfig`]), units in every
//!   field name, unknown fields refused.
//! - [`camera`]: [`Camera`], the validated camera: where a scene point is
//!   imaged at each instant of the exposure ([`Camera::image_point`]), the
//!   blur speed `s_b`, the kernel radius `R = s_b T / 2`, focus times, the
//!   radial image speed a sweep causes with a perspective lens.
//! - [`datasheet`]: lenses and sensors as catalogues give them
//!   (magnification, working distance, F-number, optical format), converted
//!   once to the model's fields.
//! - [`design`](mod@design): the design condition `mu = s_m / s_b <= 1` turned into
//!   numbers: speed limits, required sweep speed, the mu map of a
//!   perspective lens.
//!
//! # Conventions
//!
//! - **Units** are in every name: `_mm` millimetres, `_s` seconds, `_px`
//!   sensor pixels, `_px_per_s` and `_mm_per_s` speeds. Distances along the
//!   axis, focal lengths and apertures are in mm on the optical bench;
//!   image positions and blur radii are in sensor pixels (pitch
//!   [`Camera::pixel_pitch_mm`]).
//! - **Time** `t` runs over `[-T/2, T/2]` with `T` = [`Camera::exposure_s`];
//!   `t = 0` is mid-exposure. A focus sweep moves the plane of focus away
//!   from the camera as `t` grows: the camera moves toward the scene
//!   (`u(t) = D - s t`) or the sensor toward the lens (`p(t) = p0 - s t`),
//!   with the sweep speed `s > 0`. A depth nearer than the `t = 0` focus is
//!   therefore in focus at `t_f < 0`.
//! - **Depth** `D` (`depth_mm`) is a scene point's object distance at
//!   `t = 0`: from the front lens (lens 1) of the telecentric lens, from the
//!   thin lens. `focus_mm` is the object distance in focus at `t = 0`;
//!   `sensor.distance_mm` (`p`) is the distance from the last lens to the
//!   sensor at `t = 0`.
//! - **Lateral positions** in the scene (`x_mm`, `y_mm`) are measured from
//!   the optical axis; image positions ([`ImagePoint`]) from the sensor
//!   centre, x to the right and y down. Images are reported **upright**: the
//!   optical inversion is ignored, so an object to the right (`x_mm > 0`)
//!   is imaged to the right (`x_px > 0`). The sensor centre is at array
//!   coordinates `((W - 1) / 2, (H - 1) / 2)` ([`Camera::centre_px`]).
//! - **Blur** is a uniform disc (pill box) centred on the chief ray;
//!   `radius_px` is its radius, half the blur-circle diameter `b` of the
//!   lens formulas. `s_b` is the rate of change of the radius, px/s.
//! - **Speeds** are on the sensor in px/s unless a name says `_mm_per_s`.
//!   `mu` is the ratio of an image speed to `s_b`.
//!
//! # Example
//!
//! The paper's camera (telecentric, `f1 = f2 = 60` mm, aperture 10 mm, 11 mm
//! camera travel in 1 s) with 20 um pixels:
//!
//! ```
//! use ipsf_optics::{Camera, DesignQuery, design};
//!
//! let toml = r#"
//! [lens]
//! kind = "telecentric"
//! f1_mm = 60.0
//! f2_mm = 60.0
//! aperture_mm = 10.0
//! [sensor]
//! pixel_pitch_mm = 0.02
//! width_px = 512
//! height_px = 512
//! [capture]
//! sweep_distance_mm = 11.0
//! focus_mm = 60.0
//! "#;
//! let camera = Camera::from_toml_str(toml, "paper.toml")?;
//! // s_b = a f2 s / (2 f1^2 pitch) = 10 * 60 * 11 / (2 * 3600 * 0.02) px/s.
//! let s_b = camera.blur_speed_px_per_s(60.0);
//! assert!((s_b - 45.8333).abs() < 1e-4);
//! assert!((camera.kernel_radius_px(60.0) - 22.9167).abs() < 1e-4);
//! // A point 2 mm nearer is in focus 2/11 s before mid-exposure.
//! let t_f = camera.focus_time_s(58.0).unwrap();
//! assert!((t_f + 2.0 / 11.0).abs() < 1e-12);
//! // Its blur disc at mid-exposure: radius s_b |0 - t_f|.
//! let p = camera.image_point(1.0, 0.0, 58.0, 0.0);
//! assert!((p.radius_px - s_b * 2.0 / 11.0).abs() < 1e-9);
//! assert!((p.x_px - 50.0).abs() < 1e-12); // magnification 1, 1 mm = 50 px
//! // The fastest image motion with mu <= 1, and the sweep a 60 px/s motion needs.
//! let d = design(&camera, &DesignQuery { object_speed_px_per_s: Some(60.0), depth_mm: None })?;
//! assert!((d.max_object_speed_px_per_s - s_b).abs() < 1e-12);
//! assert!((d.required_sweep_speed_mm_per_s.unwrap() - 14.4).abs() < 1e-9);
//! # Ok::<(), ipsf_core::Error>(())
//! ```

pub mod camera;
pub mod config;
pub mod datasheet;
pub mod design;
pub mod kernel;
pub mod lens;

pub use camera::{Camera, Capture, ImagePoint};
pub use config::{
    CameraConfig, CaptureConfig, CaptureMode, LensConfig, LensKind, SensorConfig, Sweep,
};
pub use datasheet::{CameraFile, Conversion, SENSOR_FORMATS};
pub use design::{Design, DesignQuery, DesignReport, design, mu_map};
pub use kernel::DeblurKernel;
pub use lens::{Lens, TelecentricLens, ThinLens};
