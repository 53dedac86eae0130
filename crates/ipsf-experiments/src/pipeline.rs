//! Capture, deblur with both methods, measure: the step every deblurring
//! figure repeats.
//!
//! A scene is captured with [`ipsf_sim::simulate`], which also returns the
//! aligned sharp ground truth and the one kernel the method deblurs with
//! (the static IPSF for the sweep, the zero-speed parabolic kernel for
//! Levin's camera). The capture is deblurred with Wiener deconvolution
//! (noise-to-signal ratio from the known noise sigma) and with the
//! project's default method (hyper-Laplacian prior, data weight from the
//! same sigma); results are clipped to `[0, 1]` as `ipsf deblur` writes
//! them. PSNR and SSIM are measured against the sharp image after cropping
//! a border as wide as the kernel's half side, where the frame edge (not
//! the method) dominates the error.

use ndarray::{Array2, s};

use ipsf_core::{Image, Plane, Result};
use ipsf_metrics::{Comparison, compare};
use ipsf_optics::Camera;
use ipsf_restore::{DeblurOptions, Kernel, MethodKind, Noise, deblur};
use ipsf_sim::{Capture, Scene, simulate};

/// The two deblurring methods every figure shows.
pub const METHODS: [(MethodKind, &str); 2] = [
    (MethodKind::Wiener, "wiener"),
    (MethodKind::HyperLaplacian, "default"),
];

/// A capture with its deblurred images and their scores.
#[derive(Clone, Debug)]
pub struct Trial {
    /// The simulated capture (observed, sharp, kernel, mu map, meta).
    pub capture: Capture,
    /// Deblurred with each of [`METHODS`], clipped to `[0, 1]`.
    pub deblurred: Vec<Plane>,
    /// Scores of each deblurred image against the sharp one.
    pub scores: Vec<Comparison>,
    /// Score of the observed image itself.
    pub observed_score: Comparison,
    /// Border cropped before scoring, px.
    pub crop_px: usize,
}

impl Trial {
    /// Largest speed ratio over the frame and the exposure.
    pub fn mu_max(&self) -> f64 {
        self.capture.mu_map.iter().copied().fold(0.0, f64::max)
    }
}

/// Deblurs `observed` with `kernel` by `method`, the noise sigma known.
///
/// # Errors
/// From [`ipsf_restore::Kernel::new`] and [`ipsf_restore::deblur`].
pub fn deblur_plane(
    observed: &Plane,
    kernel: &ndarray::Array2<f64>,
    method: MethodKind,
    sigma: f64,
) -> Result<Plane> {
    let opts = DeblurOptions {
        method: method.with_noise(Noise::Sigma(sigma), 30),
        ..DeblurOptions::default()
    };
    let kernel = Kernel::new(kernel.clone())?;
    let (img, _) = deblur(&Image::gray(observed.clone()), &kernel, &opts)?;
    Ok(img.into_planes().remove(0).mapv(|v| v.clamp(0.0, 1.0)))
}

/// Scores `test` against `sharp` after cropping `crop_px` on every side.
///
/// # Errors
/// From [`ipsf_metrics::compare`].
pub fn score(sharp: &Plane, test: &Plane, crop_px: usize) -> Result<Comparison> {
    compare(
        &Image::gray(sharp.clone()),
        &Image::gray(test.clone()),
        crop_px,
    )
}

/// Captures `scene` with `camera`, deblurs with both methods, scores.
///
/// # Errors
/// From the simulator, the deblurring or the metrics.
pub fn trial(scene: &Scene, camera: &Camera) -> Result<Trial> {
    let capture = simulate(scene, camera)?;
    trial_of(capture, scene.noise.sigma)
}

/// As [`trial`], for a capture already simulated (or re-noised) with noise
/// `sigma`.
///
/// # Errors
/// From the deblurring or the metrics.
pub fn trial_of(capture: Capture, sigma: f64) -> Result<Trial> {
    let crop_px = capture.kernel.nrows() / 2;
    let mut deblurred = Vec::new();
    let mut scores = Vec::new();
    for (m, _) in METHODS {
        let d = deblur_plane(&capture.observed, &capture.kernel, m, sigma)?;
        scores.push(score(&capture.sharp, &d, crop_px)?);
        deblurred.push(d);
    }
    let observed_score = score(&capture.sharp, &capture.observed, crop_px)?;
    Ok(Trial {
        capture,
        deblurred,
        scores,
        observed_score,
        crop_px,
    })
}

/// The integer shift `(dx, dy)` within `+-max_px` that maximises the PSNR of
/// `test` shifted onto `sharp` (compared on the central region that every
/// shift keeps), and that PSNR and SSIM. For a result that is right up to a
/// displacement, this separates the displacement from the blur.
///
/// # Errors
/// From [`ipsf_metrics::compare`].
pub fn best_shift(
    sharp: &Plane,
    test: &Plane,
    max_px: usize,
    crop_px: usize,
) -> Result<((i64, i64), Comparison)> {
    let (h, w) = sharp.dim();
    let b = (crop_px + max_px).min(h / 2 - 1).min(w / 2 - 1);
    let window = |p: &Plane, dx: i64, dy: i64| -> Plane {
        let (y0, x0) = ((b as i64 + dy) as usize, (b as i64 + dx) as usize);
        p.slice(s![y0..y0 + h - 2 * b, x0..x0 + w - 2 * b])
            .to_owned()
    };
    let reference: Array2<f32> = window(sharp, 0, 0);
    let m = max_px as i64;
    let mut best: Option<((i64, i64), f64)> = None;
    for dy in -m..=m {
        for dx in -m..=m {
            let t = window(test, dx, dy);
            let mse: f64 = reference
                .iter()
                .zip(t.iter())
                .map(|(a, b)| ((a - b) as f64).powi(2))
                .sum::<f64>()
                / reference.len() as f64;
            if best.is_none_or(|(_, e)| mse < e) {
                best = Some(((dx, dy), mse));
            }
        }
    }
    let ((dx, dy), _) = best.expect("at least the zero shift");
    let c = compare(
        &Image::gray(reference),
        &Image::gray(window(test, dx, dy)),
        0,
    )?;
    Ok(((dx, dy), c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_shift_finds_a_known_displacement() {
        // A smooth random-ish pattern, and the same pattern moved by (3, -2).
        let f = |y: f64, x: f64| {
            (0.5 + 0.25 * (x * 0.37).sin() * (y * 0.23).cos() + 0.2 * ((x + 2.0 * y) * 0.11).sin())
                as f32
        };
        let sharp = Array2::from_shape_fn((48, 48), |(y, x)| f(y as f64, x as f64));
        let moved = Array2::from_shape_fn((48, 48), |(y, x)| f(y as f64 + 2.0, x as f64 - 3.0));
        let ((dx, dy), c) = best_shift(&sharp, &moved, 5, 2).unwrap();
        assert_eq!((dx, dy), (3, -2));
        assert!(c.psnr_db.is_infinite() || c.psnr_db > 100.0);
    }
}
