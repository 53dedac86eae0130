//! The noise model of a photograph: a given sigma, or the Poisson-Gaussian
//! fit of each channel, and the data weights it gives the sparse prior.

use ipsf_core::Plane;
use ipsf_restore::estimate_noise_sigma;
use ipsf_restore::noise::{PoissonGaussian, fit_poisson_gaussian};
use ndarray::Array2;
use serde::Serialize;

/// The noise of one channel, as the deblurring uses it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ChannelNoise {
    /// The sigma that sets the method's regularisation (`[0, 1]` scale,
    /// linear light): the given one, or the fitted model's RMS sigma over
    /// the channel ([`PoissonGaussian::rms_sigma`]).
    pub sigma: f64,
    /// Whether `sigma` was estimated from the image.
    pub estimated: bool,
    /// The fitted full well, electrons (`1 / a`; infinite without shot
    /// noise). `None` when the noise was given or could not be fitted.
    pub full_well_e: Option<f64>,
    /// The fitted read noise (`sqrt b`). `None` as `full_well_e`.
    pub read_noise: Option<f64>,
    /// The sigma at the darkest and brightest 1% of the channel's local
    /// means, under the fitted model (shows how much the noise varies).
    pub sigma_range: Option<(f64, f64)>,
}

/// The fitted noise of `plane` (linear light), with the pixels of
/// `saturated` (if any) left out of the fit: the Poisson-Gaussian model of
/// Foi et al. 2008 ([`fit_poisson_gaussian`]), summarised by its RMS sigma.
/// An image too small or too textured for the fit falls back to
/// Immerkaer's Gaussian estimate ([`estimate_noise_sigma`]).
pub fn estimate(
    plane: &Plane,
    saturated: Option<&Array2<bool>>,
) -> (ChannelNoise, Option<PoissonGaussian>) {
    // Saturated pixels carry no noise (they are flat at the clip level);
    // they would pull the fit's brightest levels down. Replace them by
    // NaN-free values the fit ignores: the fit bins by local mean and drops
    // levels within 2% of the top of the range, so they are set to 1.
    let owned;
    let plane = match saturated {
        Some(m) => {
            let mut p = plane.clone();
            p.zip_mut_with(m, |v, &s| {
                if s {
                    *v = 1.0;
                }
            });
            owned = p;
            &owned
        }
        None => plane,
    };
    let fit = fit_poisson_gaussian(plane);
    if fit.levels.is_empty() {
        let sigma = estimate_noise_sigma(plane);
        return (
            ChannelNoise {
                sigma,
                estimated: true,
                full_well_e: None,
                read_noise: None,
                sigma_range: None,
            },
            None,
        );
    }
    let model = fit.model;
    let (lo, hi) = signal_percentiles(plane);
    (
        ChannelNoise {
            sigma: model.rms_sigma(plane),
            estimated: true,
            full_well_e: Some(model.full_well_e()),
            read_noise: Some(model.read_noise()),
            sigma_range: Some((model.sigma_at(lo), model.sigma_at(hi))),
        },
        Some(model),
    )
}

/// The 1st and 99th percentiles of the values of `plane` (clipped to
/// `[0, 1]`), from a histogram of 1024 bins.
fn signal_percentiles(plane: &Plane) -> (f64, f64) {
    const BINS: usize = 1024;
    let mut hist = vec![0u64; BINS];
    for &v in plane {
        let b = ((v.clamp(0.0, 1.0) * (BINS - 1) as f32).round() as usize).min(BINS - 1);
        hist[b] += 1;
    }
    let n = plane.len() as u64;
    let at = |q: f64| {
        let target = (q * n as f64) as u64;
        let mut acc = 0;
        for (b, &c) in hist.iter().enumerate() {
            acc += c;
            if acc > target {
                return b as f64 / (BINS - 1) as f64;
            }
        }
        1.0
    };
    (at(0.01), at(0.99))
}
