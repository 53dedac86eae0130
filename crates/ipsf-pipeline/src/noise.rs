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

/// Exponent of the noise weights: the sparse prior's data weight was
/// calibrated as `lambda = c sigma^-1.25` ([`ipsf_restore::SparseParams::for_noise`]),
/// so a pixel whose noise is `sigma_p` gets the weight
/// `(sigma_ref / sigma_p)^1.25` relative to the reference sigma.
pub const WEIGHT_EXPONENT: f64 = ipsf_restore::sparse::LAMBDA_EXPONENT;

/// Per-pixel data weights for signal-dependent noise: `(sigma_ref /
/// sigma(m_p))^WEIGHT_EXPONENT`, clamped to `[0, 1]`, with `sigma(m)` the
/// model's sigma at the 5 x 5 local mean `m_p` of the observation (the
/// blurred image is smooth on that scale, so the local mean estimates the
/// noise-free signal). `sigma_ref` is the sigma the method's
/// regularisation is set for: the model's sigma at the darkest 1% of the
/// signal ([`ChannelNoise::sigma_range`]), so weights fall below 1 where the
/// noise is larger.
pub fn weights(plane: &Plane, model: &PoissonGaussian, sigma_ref: f64) -> Plane {
    let sigma_ref = sigma_ref.max(1e-6);
    let (h, w) = plane.dim();
    let r = 2usize;
    // Box means by a summed-area table.
    let mut sat = Array2::<f64>::zeros((h + 1, w + 1));
    for i in 0..h {
        let mut row = 0.0;
        for j in 0..w {
            row += f64::from(plane[[i, j]]);
            sat[[i + 1, j + 1]] = sat[[i, j + 1]] + row;
        }
    }
    Array2::from_shape_fn((h, w), |(i, j)| {
        let (i0, i1) = (i.saturating_sub(r), (i + r + 1).min(h));
        let (j0, j1) = (j.saturating_sub(r), (j + r + 1).min(w));
        let s = sat[[i1, j1]] - sat[[i0, j1]] - sat[[i1, j0]] + sat[[i0, j0]];
        let m = s / ((i1 - i0) * (j1 - j0)) as f64;
        let sp = model.sigma_at(m.clamp(0.0, 1.0)).max(1e-6);
        ((sigma_ref / sp).powf(WEIGHT_EXPONENT)).min(1.0) as f32
    })
}
