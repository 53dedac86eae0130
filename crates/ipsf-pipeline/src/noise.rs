//! The noise model of a photograph: a given sigma or sensor, or the
//! Poisson-Gaussian fit of each channel (of a Bayer DNG's photosites), and
//! the data weights it gives the sparse prior.

use ipsf_core::Plane;
use ipsf_core::demosaic::{Cfa, malvar_he_cutler};
use ipsf_restore::estimate_noise_sigma;
use ipsf_restore::noise::{PoissonGaussian, fit_poisson_gaussian};
use ndarray::Array2;
use serde::Serialize;

use crate::Photo;

/// The noise of one channel, as the deblurring uses it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ChannelNoise {
    /// The sigma that sets the method's regularisation (`[0, 1]` scale,
    /// linear light): the given one, or the fitted model's RMS sigma over
    /// the channel ([`PoissonGaussian::rms_sigma`]).
    pub sigma: f64,
    /// Whether `sigma` was estimated from the image.
    pub estimated: bool,
    /// The full well, electrons (`1 / a`; infinite without shot noise):
    /// fitted to the channel, or for a Bayer DNG to the channel's
    /// photosites, in the decoded (white-balanced) units; or the given
    /// sensor's over the white-balance gain ([`given_photo`]). `None` when a
    /// sigma was given or the noise could not be fitted.
    pub full_well_e: Option<f64>,
    /// The read noise (`sqrt b`), in the same units as `full_well_e`.
    /// `None` as `full_well_e`.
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
    modelled(plane, fit.model, &fit.model, true)
}

/// The noise of a channel under the curve `model` (the solve's sigma is its
/// RMS sigma over `plane`, the range its sigma at the 1st and 99th
/// percentiles), reporting the full well and read noise of `reported` (the
/// model itself, or the photosites' behind a demosaiced channel).
fn modelled(
    plane: &Plane,
    model: PoissonGaussian,
    reported: &PoissonGaussian,
    estimated: bool,
) -> (ChannelNoise, Option<PoissonGaussian>) {
    let (lo, hi) = signal_percentiles(plane);
    (
        ChannelNoise {
            sigma: model.rms_sigma(plane),
            estimated,
            full_well_e: Some(reported.full_well_e()),
            read_noise: Some(reported.read_noise()),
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

/// The noise of each channel of `photo`: for a Bayer DNG, the
/// Poisson-Gaussian model fitted at its photosites and carried through
/// demosaicing ([`photosite_models`], [`demosaiced_model`]); otherwise
/// [`estimate`] per channel (a LinearRaw DNG's samples are its photosites'
/// own values, white-balanced: the per-channel fit is already at the
/// sensor). A Bayer DNG whose photosites cannot be fitted (too small or too
/// textured) falls back to [`estimate`] too.
///
/// For the photosite fit, `full_well_e` and `read_noise` are the fit at the
/// channel's own photosites in the decoded (white-balanced) units: the
/// sensor's full well over the white-balance gain and its read noise times
/// the gain. `sigma`, `sigma_range` and the returned model (the data
/// weights' curve) are the demosaiced channel's.
pub fn estimate_photo(photo: &Photo) -> Vec<(ChannelNoise, Option<PoissonGaussian>)> {
    let planes = photo.image.planes();
    let per_channel = || {
        planes
            .iter()
            .enumerate()
            .map(|(c, p)| estimate(p, photo.saturated.get(c)))
            .collect()
    };
    let Some((mosaic, cfa)) = photo.sensor.as_ref().and_then(|s| s.mosaic.as_ref()) else {
        return per_channel();
    };
    let Some(sites) = photosite_models(mosaic, *cfa) else {
        return per_channel();
    };
    let gains = demosaic_noise_gains(*cfa);
    planes
        .iter()
        .enumerate()
        .map(|(c, plane)| modelled(plane, demosaiced_model(&sites, &gains[c]), &sites[c], true))
        .collect()
}

/// The noise of each channel of `photo` for a given sensor: `sensor` is the
/// Poisson-Gaussian model on the raw `[0, 1]` scale, before white balance
/// (`a = 1 / full well`, `b = read noise^2`, as a sensor's data sheet gives
/// them). A DNG's white balance scales it per colour (`a wb`, `b wb^2`),
/// and a Bayer DNG's demosaicing carries it to each channel
/// ([`demosaiced_model`]); any other image takes it as it is, per channel.
/// The returned [`ChannelNoise`] reports the given curve as
/// [`estimate_photo`] reports a fitted one (`estimated: false`).
pub fn given_photo(
    photo: &Photo,
    sensor: &PoissonGaussian,
) -> Vec<(ChannelNoise, Option<PoissonGaussian>)> {
    let wb = photo.sensor.as_ref().map_or([1.0; 3], |s| s.wb);
    let sites: [PoissonGaussian; 3] = std::array::from_fn(|c| {
        let g = f64::from(wb[c]);
        PoissonGaussian {
            a: sensor.a * g,
            b: sensor.b * g * g,
        }
    });
    let gains = photo
        .sensor
        .as_ref()
        .and_then(|s| s.mosaic.as_ref())
        .map(|(_, cfa)| demosaic_noise_gains(*cfa));
    photo
        .image
        .planes()
        .iter()
        .enumerate()
        .map(|(c, plane)| {
            let site = sites[c.min(2)];
            let model = match &gains {
                Some(g) => demosaiced_model(&sites, &g[c]),
                None => site,
            };
            modelled(plane, model, &site, false)
        })
        .collect()
}

/// The Poisson-Gaussian model of each colour (R, G, B) of a Bayer mosaic,
/// fitted at its photosites: [`fit_poisson_gaussian`] on each of the four
/// same-colour sub-images (every second row and column from one position of
/// the 2 x 2 tile), whose photosites are independent, unlike a demosaiced
/// image's pixels; the two green positions' models are averaged. Clipped
/// photosites are at 1, in the levels the fit leaves out. `None` when a
/// colour cannot be fitted.
pub fn photosite_models(mosaic: &Plane, cfa: Cfa) -> Option<[PoissonGaussian; 3]> {
    let mut sum = [(0.0f64, 0.0f64, 0usize); 3];
    for (q, &colour) in cfa.tile().iter().enumerate() {
        let sub = mosaic.slice(ndarray::s![q / 2.., q % 2..]);
        let sub = sub.slice(ndarray::s![..;2, ..;2]).to_owned();
        let fit = fit_poisson_gaussian(&sub);
        if !fit.levels.is_empty() {
            let s = &mut sum[colour];
            *s = (s.0 + fit.model.a, s.1 + fit.model.b, s.2 + 1);
        }
    }
    if sum.iter().any(|s| s.2 == 0) {
        return None;
    }
    Some(std::array::from_fn(|c| PoissonGaussian {
        a: sum[c].0 / sum[c].2 as f64,
        b: sum[c].1 / sum[c].2 as f64,
    }))
}

/// `G[c][k]`: how much of the noise variance of colour `k`'s photosites
/// reaches channel `c` of the demosaiced image
/// ([`ipsf_core::demosaic::malvar_he_cutler`]), averaged over the four
/// positions of the 2 x 2 tile. A demosaiced value is `sum_j h_j m_j` over
/// the photosites `m_j` of its filter, so for independent photosites its
/// variance is `sum_j h_j^2 var(m_j)`; summed over the tile's positions, the
/// `h_j^2` of colour `k` are the squared response to a unit photosite of
/// colour `k` at each of its tile positions (the filters are shift-invariant
/// on the tile's lattice). Computed from those responses on a 16 x 16 mosaic
/// (the 5 x 5 filters stay clear of its edges).
pub fn demosaic_noise_gains(cfa: Cfa) -> [[f64; 3]; 3] {
    const N: usize = 16;
    let mut gains = [[0.0; 3]; 3];
    for (q, &colour) in cfa.tile().iter().enumerate() {
        let mut m = Plane::zeros((N, N));
        // N / 2 is even: (N/2 + q/2, N/2 + q%2) is at tile position q.
        m[[N / 2 + q / 2, N / 2 + q % 2]] = 1.0;
        let img = malvar_he_cutler(&m, cfa).expect("a 16 x 16 mosaic demosaics");
        for (c, plane) in img.planes().iter().enumerate() {
            gains[c][colour] += plane.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / 4.0;
        }
    }
    gains
}

/// The noise model of a demosaiced channel from its photosites' models:
/// `a = sum_k G[k] a_k`, `b = sum_k G[k] b_k`, with `G` the channel's row of
/// [`demosaic_noise_gains`]. The shot noise of colour `k` is `a_k` times
/// colour `k`'s signal; that is taken to be the channel's own signal (a
/// locally grey scene, after white balance), so the model is a curve in the
/// channel's value as the solve's weights need.
pub fn demosaiced_model(sites: &[PoissonGaussian; 3], gains: &[f64; 3]) -> PoissonGaussian {
    PoissonGaussian {
        a: (0..3).map(|k| gains[k] * sites[k].a).sum(),
        b: (0..3).map(|k| gains[k] * sites[k].b).sum(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// The demosaicing's noise gains against a second method: independent
    /// photosite noise of a different variance per colour, demosaiced, and
    /// the variance of each channel measured away from the edges. 512^2
    /// photosites; the measured variances have a relative standard error of
    /// about 0.5 % (neighbouring pixels share photosites), within 3 %.
    #[test]
    fn demosaic_noise_gains_predict_the_demosaiced_variance() {
        let variance: [f64; 3] = [1.0, 4.0, 0.25];
        let n = 512;
        for cfa in [Cfa::Rggb, Cfa::Gbrg, Cfa::Bggr, Cfa::Grbg] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            let unit = Normal::new(0.0, 1.0).unwrap();
            let m = Plane::from_shape_fn((n, n), |(y, x)| {
                let s = variance[cfa.colour_at(y, x)].sqrt();
                (s * unit.sample(&mut rng)) as f32
            });
            let img = malvar_he_cutler(&m, cfa).unwrap();
            let gains = demosaic_noise_gains(cfa);
            for (c, plane) in img.planes().iter().enumerate() {
                let inner = plane.slice(ndarray::s![4..n - 4, 4..n - 4]);
                let measured =
                    inner.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / inner.len() as f64;
                let predicted: f64 = (0..3).map(|k| gains[c][k] * variance[k]).sum();
                assert!(
                    (measured / predicted - 1.0).abs() < 0.03,
                    "{cfa} channel {c}: measured {measured}, predicted {predicted}"
                );
            }
        }
    }

    /// A channel's own photosites pass through unchanged at their places
    /// and are interpolated elsewhere: its gain from its own colour is
    /// between 1/4 (the quarter of pixels that are its photosites) and 1,
    /// and the gains are the same for every Bayer phase (the filters are
    /// the same up to a shift).
    #[test]
    fn demosaic_noise_gains_are_the_same_for_every_phase() {
        let g = demosaic_noise_gains(Cfa::Rggb);
        for c in 0..3 {
            assert!(g[c][c] > 0.25 && g[c][c] < 1.0, "{g:?}");
        }
        for cfa in [Cfa::Gbrg, Cfa::Bggr, Cfa::Grbg] {
            let h = demosaic_noise_gains(cfa);
            for c in 0..3 {
                for k in 0..3 {
                    assert!(
                        (g[c][k] - h[c][k]).abs() < 1e-12,
                        "{cfa}: {h:?} against {g:?}"
                    );
                }
            }
        }
    }
}
