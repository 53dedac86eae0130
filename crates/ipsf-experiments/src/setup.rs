//! The experimental setup: the paper's camera, our choices where the paper
//! is silent, and the run sizes.

use ipsf_core::Result;
use ipsf_optics::Camera;
use ipsf_optics::config::{
    CameraConfig, CaptureConfig, CaptureMode, LensConfig, LensKind, SensorConfig, Sweep,
};

use crate::report::Choice;

/// Front focal length of the paper's bilateral telecentric lens, mm.
pub const F1_MM: f64 = 60.0;
/// Rear focal length, mm.
pub const F2_MM: f64 = 60.0;
/// Aperture diameter, mm.
pub const APERTURE_MM: f64 = 10.0;
/// Camera travel along the axis during the exposure, mm.
pub const TRAVEL_MM: f64 = 11.0;
/// Exposure, s (time is normalised, `T = 1`).
pub const EXPOSURE_S: f64 = 1.0;
/// Object distance in focus at mid-exposure, mm. With `f1 = f2` the
/// telecentric lens focuses `u` on `p` when `u + p = 2 f1`; we put the
/// target at `u = f1`, so the sensor sits at `p = f1` too.
pub const FOCUS_MM: f64 = 60.0;

/// How large a run is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    /// Tiny images and coarse sampling, for tests (a few seconds).
    Quick,
    /// The default `ipsf reproduce`: well under a minute on two cores.
    Default,
    /// Paper-sized images and fine sampling (`--full`).
    Full,
}

/// Options of a reproduction run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Image sizes and sampling densities.
    pub scale: Scale,
}

impl Settings {
    /// Settings for a scale.
    pub fn new(scale: Scale) -> Self {
        Settings { scale }
    }

    /// Side of the square simulated images, px.
    pub fn image_px(&self) -> usize {
        match self.scale {
            Scale::Quick => 96,
            Scale::Default => 192,
            Scale::Full => 512,
        }
    }

    /// Pixel pitch, mm. The paper gives the optics but not the sensor; we
    /// choose the pitch so that the kernel radius `R` is about 1/16 of
    /// the image side (`R` = 0.458 mm on the sensor for 11 mm of travel).
    pub fn pixel_pitch_mm(&self) -> f64 {
        match self.scale {
            Scale::Quick => 0.08,
            Scale::Default => 0.04,
            Scale::Full => 0.015,
        }
    }

    /// Step of the speed ratio in the mu sweeps (Figs. 2 and 8).
    pub fn mu_step(&self) -> f64 {
        match self.scale {
            Scale::Quick => 0.25,
            Scale::Default | Scale::Full => 0.1,
        }
    }

    /// Number of time samples per exposure drawn in the x-t slices.
    pub fn xt_samples(&self) -> usize {
        match self.scale {
            Scale::Quick => 41,
            _ => 201,
        }
    }

    /// Side of the tiles in image sheets, px.
    pub fn tile_px(&self) -> u32 {
        match self.scale {
            Scale::Quick => 96,
            Scale::Default => 192,
            Scale::Full => 256,
        }
    }

    /// Standard deviation of the additive Gaussian noise on the `[0, 1]`
    /// intensity scale.
    ///
    /// The paper's simulations use `sigma = 0.1` without a scale; we read it
    /// as 0.1 % of the intensity range, `0.001` on `[0, 1]` (on a 0-255
    /// scale it would be 0.1/255 = 0.0004, smaller still; as 0.1 of the full
    /// range it would drown every image). The noise sweep shows the results
    /// from 0.0002 to 0.05 so other readings can be looked up there.
    pub fn noise_sigma(&self) -> f64 {
        0.001
    }

    /// The paper's camera with a focus sweep (`mode = FocusSweep`), a camera
    /// held still (`Static`) or Levin's parabolic camera (`Levin`, tracking
    /// horizontal image speeds up to `levin_max_speed_px_per_s`).
    ///
    /// # Errors
    /// From [`Camera::from_config`] (never for the built-in values).
    pub fn camera(
        &self,
        mode: CaptureMode,
        levin_max_speed_px_per_s: Option<f64>,
    ) -> Result<Camera> {
        Camera::from_config(self.camera_config(
            LensKind::Telecentric,
            mode,
            levin_max_speed_px_per_s,
        ))
    }

    /// The kernel radius `R = s_b T / 2` of the paper's sweep at the target
    /// depth, px.
    ///
    /// # Errors
    /// From [`Camera::from_config`] (never for the built-in values).
    pub fn sweep_radius_px(&self) -> Result<f64> {
        Ok(self
            .camera(CaptureMode::FocusSweep, None)?
            .kernel_radius_px(FOCUS_MM))
    }

    /// The configuration behind [`Settings::camera`]; `LensKind::Thin` gives
    /// a perspective lens of focal length `f1` with the same aperture,
    /// sweep and pitch (the Fig. 11 analogue).
    pub fn camera_config(
        &self,
        lens: LensKind,
        mode: CaptureMode,
        levin_max_speed_px_per_s: Option<f64>,
    ) -> CameraConfig {
        let n = self.image_px();
        let lens = match lens {
            LensKind::Telecentric => LensConfig {
                kind: LensKind::Telecentric,
                f1_mm: Some(F1_MM),
                f2_mm: Some(F2_MM),
                focal_length_mm: None,
                aperture_mm: APERTURE_MM,
            },
            LensKind::Thin => LensConfig {
                kind: LensKind::Thin,
                f1_mm: None,
                f2_mm: None,
                focal_length_mm: Some(F1_MM),
                aperture_mm: APERTURE_MM,
            },
        };
        let sweep = mode == CaptureMode::FocusSweep;
        let focus_mm = if lens.kind == LensKind::Thin {
            thin_focus_mm()
        } else {
            FOCUS_MM
        };
        CameraConfig {
            lens,
            sensor: SensorConfig {
                pixel_pitch_mm: self.pixel_pitch_mm(),
                width_px: n,
                height_px: n,
                distance_mm: None,
            },
            capture: CaptureConfig {
                mode,
                exposure_s: EXPOSURE_S,
                sweep: sweep.then_some(Sweep::Camera),
                sweep_distance_mm: sweep.then_some(TRAVEL_MM),
                sweep_speed_mm_per_s: None,
                focus_mm: Some(focus_mm),
                levin_max_speed_px_per_s: if mode == CaptureMode::Levin {
                    levin_max_speed_px_per_s
                } else {
                    None
                },
            },
        }
    }

    /// The choices where the paper is silent, for the report.
    pub fn choices(&self) -> Vec<Choice> {
        let n = self.image_px();
        let r_mm = APERTURE_MM * F2_MM * TRAVEL_MM / (4.0 * F1_MM * F1_MM);
        vec![
            Choice::new(
                "pixel pitch",
                format!("{} mm", self.pixel_pitch_mm()),
                format!(
                    "the paper gives the optics, not the sensor; the kernel radius R = a f2 L / (4 f1^2) = {r_mm:.4} mm for L = {TRAVEL_MM} mm of travel is then R = {:.2} px, about 1/16 of the image side",
                    r_mm / self.pixel_pitch_mm()
                ),
            ),
            Choice::new(
                "image size",
                format!("{n} x {n} px"),
                "reduced so that the default run finishes within a minute on two cores; --full uses 512 x 512 px",
            ),
            Choice::new(
                "noise",
                format!(
                    "Gaussian, sigma = {} on the [0, 1] scale",
                    self.noise_sigma()
                ),
                "the paper's sigma = 0.1 has no stated scale; read as 0.1 % of the intensity range. The noise sweep covers 0.0002 to 0.05",
            ),
            Choice::new(
                "focus distance",
                format!("target at u = {FOCUS_MM} mm, in focus at mid-exposure"),
                "with f1 = f2 = 60 mm the telecentric lens focuses u on p = 120 mm - u; the depth only sets the focus time, not the magnification",
            ),
            Choice::new(
                "exposure",
                "T = 1 s, time in [-1/2, 1/2]",
                "speeds are per exposure; only the ratio mu = s_m / s_b matters",
            ),
            Choice::new(
                "seeds",
                "scene seed 1 for every capture",
                "textures and noise are drawn from it in separate (salted) streams; fixed, so two runs write identical CSV and PNG files",
            ),
            Choice::new(
                "Levin's camera",
                "parabolic sideways motion tracking horizontal image speeds up to s_b, focused on the target",
                "the same speed range as the sweep's mu <= 1; deblurred with its zero-speed kernel",
            ),
            Choice::new(
                "scoring",
                "PSNR and SSIM against the simulator's sharp image, after cropping a border of half the kernel side; deblurred images clipped to [0, 1]",
                "the frame edge, not the method, dominates the error within the kernel's reach of the border",
            ),
            Choice::new(
                "noise level known",
                "both methods get the true sigma",
                "separates the methods from the noise estimator",
            ),
        ]
    }
}

/// Focus distance of the perspective (thin) lens of focal length `f = f1`
/// in the Fig. 11 analogue, mm: the distance at which its camera-sweep blur
/// speed equals the telecentric lens's, so that both have the same `R`.
///
/// Thin lens: `s_b = a p s / (2 u^2)` with `p = u f / (u - f)`, i.e.
/// `a f s / (2 u (u - f))`; telecentric: `a f2 s / (2 f1^2)`. Equal when
/// `u (u - f) = f f1^2 / f2`, so `u = f/2 + sqrt(f^2/4 + f f1^2 / f2)`
/// (97.08 mm for 60 mm lenses).
pub fn thin_focus_mm() -> f64 {
    let f = F1_MM;
    f / 2.0 + (f * f / 4.0 + f * F1_MM * F1_MM / F2_MM).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_camera_blur_speed_matches_eq3() {
        // s_b = a f2 s_u / (2 f1^2 pitch) with s_u = 11 mm/s.
        for scale in [Scale::Quick, Scale::Default, Scale::Full] {
            let s = Settings::new(scale);
            let cam = s.camera(CaptureMode::FocusSweep, None).unwrap();
            let want = APERTURE_MM * F2_MM * TRAVEL_MM / (2.0 * F1_MM * F1_MM) / s.pixel_pitch_mm();
            let got = cam.blur_speed_px_per_s(FOCUS_MM);
            assert!((got - want).abs() < 1e-9 * want, "{got} vs {want}");
            assert!((cam.kernel_radius_px(FOCUS_MM) - want / 2.0).abs() < 1e-9 * want);
            // The thin lens at its chosen focus distance has the same R.
            let thin =
                Camera::from_config(s.camera_config(LensKind::Thin, CaptureMode::FocusSweep, None))
                    .unwrap();
            let r = thin.kernel_radius_px(thin_focus_mm());
            assert!(
                (r - want / 2.0).abs() < 1e-9 * want,
                "thin R {r} vs {}",
                want / 2.0
            );
        }
    }
}
