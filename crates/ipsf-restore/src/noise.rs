//! Noise estimation: white Gaussian noise from Immerkaer's second-difference
//! mask on the flattest pixels.

use ipsf_core::Plane;

/// `Phi^-1(3/4)`: the median of `|N(0, 1)|`.
pub const MAD_TO_SIGMA: f64 = 0.674_489_750_196_081_7;

/// Fraction of pixels, the flattest by Sobel gradient, used by
/// [`estimate_noise_sigma`].
pub const FLAT_FRACTION: f64 = 0.25;

/// Estimates the standard deviation of additive white Gaussian noise in
/// `plane` from its finest-scale residual in its flattest parts.
///
/// The residual is Immerkaer's mask (Immerkaer 1996, "Fast noise variance
/// estimation", CVIU 64(2), doi:10.1006/cviu.1996.0060)
/// `M = [1 -2 1; -2 4 -2; 1 -2 1]`, the outer product of two second
/// differences, which turns white noise of variance `sigma^2` into noise of
/// variance `36 sigma^2`. As in Tai and Yang 2008 ("Fast and reliable
/// noise estimation", doi:10.1109/ISCE.2008.4559546), pixels with a strong
/// Sobel gradient are excluded: only the [`FLAT_FRACTION`] of pixels with
/// the smallest gradient magnitude count. The Sobel responses to white
/// noise are uncorrelated with `M`'s (`[-1 0 1] . [1 -2 1] = 0`), so for Gaussian noise the selection does not
/// bias the residual. Instead of a mean absolute value, the robust median
/// absolute deviation (Donoho and Johnstone 1994, doi:10.1093/biomet/81.3.425)
/// is used:
///
/// `sigma = median |M * y| / (6 * 0.6745)` over the selected pixels.
///
/// Returns 0 for images smaller than 3 x 3.
pub fn estimate_noise_sigma(plane: &Plane) -> f64 {
    let (h, w) = plane.dim();
    if h < 3 || w < 3 {
        return 0.0;
    }
    let n = (h - 2) * (w - 2);
    let mut r: Vec<f32> = Vec::with_capacity(n);
    let mut g: Vec<f32> = Vec::with_capacity(n);
    for i in 1..h - 1 {
        for j in 1..w - 1 {
            let p = |di: usize, dj: usize| plane[[i + di - 1, j + dj - 1]];
            let row = |di: usize| p(di, 0) - 2.0 * p(di, 1) + p(di, 2);
            r.push((row(0) - 2.0 * row(1) + row(2)).abs());
            let gx = (p(0, 2) + 2.0 * p(1, 2) + p(2, 2)) - (p(0, 0) + 2.0 * p(1, 0) + p(2, 0));
            let gy = (p(2, 0) + 2.0 * p(2, 1) + p(2, 2)) - (p(0, 0) + 2.0 * p(0, 1) + p(0, 2));
            g.push(gx * gx + gy * gy);
        }
    }
    let k = ((n as f64 * FLAT_FRACTION) as usize).clamp(1, n) - 1;
    let mut gs = g.clone();
    let (_, thr, _) = gs.select_nth_unstable_by(k, |x, y| x.total_cmp(y));
    let thr = *thr;
    let mut kept: Vec<f32> = r
        .iter()
        .zip(&g)
        .filter(|&(_, &gv)| gv <= thr)
        .map(|(&rv, _)| rv)
        .collect();
    let mid = kept.len() / 2;
    let (_, m, _) = kept.select_nth_unstable_by(mid, |x, y| x.total_cmp(y));
    *m as f64 / (6.0 * MAD_TO_SIGMA)
}

/// Signal-dependent (Poisson-Gaussian) noise: `var(y) = a y + b`.
///
/// The model of Foi, Trimeche, Katkovnik and Egiazarian 2008 ("Practical
/// Poissonian-Gaussian noise modeling and fitting for single-image raw
/// data", IEEE TIP 17(10), doi:10.1109/TIP.2008.2001399): a sensor that
/// counts photo-electrons up to a full well of `F` electrons, scaled to
/// `[0, 1]`, adds shot noise of variance `y / F` to a value `y`, and read
/// noise of standard deviation `s` adds `s^2`. So `a = 1 / F` and `b = s^2`
/// (both on the `[0, 1]` scale; `b` may be slightly negative when the
/// sensor has a pedestal, as in the paper).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoissonGaussian {
    /// Shot-noise gain: variance per unit of signal (`1 / full well`).
    pub a: f64,
    /// Signal-independent variance (read noise squared).
    pub b: f64,
}

impl PoissonGaussian {
    /// The noise standard deviation at signal `y`, `sqrt(max(a y + b, 0))`.
    pub fn sigma_at(&self, y: f64) -> f64 {
        (self.a * y + self.b).max(0.0).sqrt()
    }

    /// The full well in electrons, `1 / a` (infinite for `a = 0`).
    pub fn full_well_e(&self) -> f64 {
        if self.a > 0.0 {
            1.0 / self.a
        } else {
            f64::INFINITY
        }
    }

    /// The read noise, `sqrt(max(b, 0))`.
    pub fn read_noise(&self) -> f64 {
        self.b.max(0.0).sqrt()
    }

    /// The root-mean-square noise over the pixels of `plane`:
    /// `sqrt(mean_p max(a y_p + b, 0))` with `y_p` clipped to `[0, 1]`.
    /// This is the one Gaussian sigma that has the same total noise power
    /// as the model over this image (the "RMS sigma").
    pub fn rms_sigma(&self, plane: &Plane) -> f64 {
        let s: f64 = plane
            .rows()
            .into_iter()
            .map(|r| {
                r.iter()
                    .map(|&v| (self.a * f64::from(v.clamp(0.0, 1.0)) + self.b).max(0.0))
                    .sum::<f64>()
            })
            .sum();
        (s / plane.len().max(1) as f64).sqrt()
    }
}

impl std::fmt::Display for PoissonGaussian {
    /// `a = 1.67e-4 (full well 6000 e-), b = 6.25e-6 (read noise 0.00250)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let fw = self.full_well_e();
        let fw = if fw.is_finite() && fw < 1e12 {
            format!("full well {fw:.0} e-")
        } else {
            "no shot noise".to_string()
        };
        write!(
            f,
            "a = {:.3e} ({fw}), b = {:.3e} (read noise {:.5})",
            self.a,
            self.b,
            self.read_noise()
        )
    }
}

/// One level set of the fit: pixels whose local mean fell in one bin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelEstimate {
    /// Mean signal (local mean) of the selected pixels.
    pub signal: f64,
    /// Robust noise standard deviation of the selected pixels.
    pub sigma: f64,
    /// Number of selected pixels.
    pub count: usize,
}

/// The result of [`fit_poisson_gaussian`].
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseFit {
    /// The fitted model.
    pub model: PoissonGaussian,
    /// The per-level estimates the model was fitted to.
    pub levels: Vec<LevelEstimate>,
}

/// Number of signal bins of [`fit_poisson_gaussian`] over the range of the
/// local mean.
pub const FIT_BINS: usize = 48;

/// Fewest selected pixels for a bin to count in the fit.
pub const FIT_MIN_COUNT: usize = 200;

/// Samples used by [`fit_poisson_gaussian`] at most: larger images are read
/// on a regular sub-grid (every `s`-th row and column), which keeps the fit
/// well under a second on 12 MP frames and changes its statistics little
/// (hundreds of thousands of samples remain).
pub const FIT_MAX_SAMPLES: usize = 2_000_000;

/// Fits the Poisson-Gaussian model `var(y) = a y + b` to a single image.
///
/// Following the steps of Foi et al. 2008 (see [`PoissonGaussian`]):
///
/// 1. *Local estimates.* For each pixel, the signal is estimated by the
///    3 x 3 mean and the noise by Immerkaer's residual `M * y / 6` (see
///    [`estimate_noise_sigma`]; for noise whose variance varies slowly,
///    `var(M * y) = 36 var(y)` locally, so `|M * y| / 6` has the local
///    noise's scale).
/// 2. *Smooth parts only.* Pixels are grouped into [`FIT_BINS`] level sets
///    by their local mean; within each, only the [`FLAT_FRACTION`] with the
///    smallest Sobel gradient count (a threshold per level set, since the
///    noise and so the gradient of flat parts grow with the signal). The
///    Sobel responses to white noise are uncorrelated with `M`'s, so the
///    selection does not bias the estimate.
/// 3. *Per level*: `sigma_i = median |M * y| / (6 * 0.6745)` (robust MAD)
///    and `y_i` = mean local mean of the selected pixels. Levels within 2%
///    of 0 or 1 of the range are left out: clipping there shrinks the
///    noise (the paper's clipped model; here those levels are just
///    excluded), and so are levels with fewer than [`FIT_MIN_COUNT`] pixels.
/// 4. *Fit*: weighted least squares of `sigma_i^2 = a y_i + b` with the
///    weights of the estimates' variance, `w_i = n_i / (a y_i + b)^2`
///    (the MAD's variance is about `1.36 sigma^2 / (2 n)`, so `sigma^2`'s
///    is proportional to `sigma^4 / n`), iterated three times from equal
///    variances. `a < 0` (noise falling with the signal) is not physical:
///    then `a = 0` and `b` is the weighted mean.
///
/// Images larger than [`FIT_MAX_SAMPLES`] pixels are sampled on a sub-grid.
/// Returns `a = 0, b = 0` with no levels for images smaller than 8 x 8 or
/// without enough flat pixels.
pub fn fit_poisson_gaussian(plane: &Plane) -> NoiseFit {
    use rayon::prelude::*;
    let (h, w) = plane.dim();
    let empty = NoiseFit {
        model: PoissonGaussian { a: 0.0, b: 0.0 },
        levels: Vec::new(),
    };
    if h < 8 || w < 8 {
        return empty;
    }
    let inner = (h - 2) * (w - 2);
    let step = (inner as f64 / FIT_MAX_SAMPLES as f64)
        .sqrt()
        .ceil()
        .max(1.0) as usize;
    let rows: Vec<usize> = (1..h - 1).step_by(step).collect();
    // (local mean, squared Sobel gradient, |Immerkaer residual|) per sample.
    let samples: Vec<(f32, f32, f32)> = rows
        .par_iter()
        .flat_map_iter(|&i| {
            (1..w - 1).step_by(step).map(move |j| {
                let p = |di: usize, dj: usize| plane[[i + di - 1, j + dj - 1]];
                let row = |di: usize| p(di, 0) - 2.0 * p(di, 1) + p(di, 2);
                let r = (row(0) - 2.0 * row(1) + row(2)).abs();
                let gx = (p(0, 2) + 2.0 * p(1, 2) + p(2, 2)) - (p(0, 0) + 2.0 * p(1, 0) + p(2, 0));
                let gy = (p(2, 0) + 2.0 * p(2, 1) + p(2, 2)) - (p(0, 0) + 2.0 * p(0, 1) + p(0, 2));
                let mut m = 0.0f32;
                for di in 0..3 {
                    for dj in 0..3 {
                        m += p(di, dj);
                    }
                }
                (m / 9.0, gx * gx + gy * gy, r)
            })
        })
        .collect();
    let (lo, hi) = samples
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, u), s| {
            (l.min(s.0), u.max(s.0))
        });
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return empty;
    }
    // Bin edges over the local mean's range; the outer 2% of [0, 1] near
    // clipping are excluded below.
    let width = (hi - lo) / FIT_BINS as f32;
    let bin_of = |m: f32| (((m - lo) / width) as usize).min(FIT_BINS - 1);
    let mut counts = vec![0usize; FIT_BINS + 1];
    for s in &samples {
        counts[bin_of(s.0) + 1] += 1;
    }
    for k in 1..=FIT_BINS {
        counts[k] += counts[k - 1];
    }
    let mut next = counts.clone();
    let mut sorted = vec![(0.0f32, 0.0f32, 0.0f32); samples.len()];
    for s in &samples {
        let b = bin_of(s.0);
        sorted[next[b]] = *s;
        next[b] += 1;
    }
    drop(samples);
    let mut levels = Vec::new();
    for b in 0..FIT_BINS {
        let bin = &mut sorted[counts[b]..counts[b + 1]];
        let kept_n = ((bin.len() as f64 * FLAT_FRACTION) as usize).min(bin.len());
        if kept_n < FIT_MIN_COUNT {
            continue;
        }
        bin.select_nth_unstable_by(kept_n - 1, |x, y| x.1.total_cmp(&y.1));
        let kept = &mut bin[..kept_n];
        let signal = kept.iter().map(|s| f64::from(s.0)).sum::<f64>() / kept_n as f64;
        if !(0.02..=0.98).contains(&signal) {
            continue;
        }
        let mid = kept_n / 2;
        kept.select_nth_unstable_by(mid, |x, y| x.2.total_cmp(&y.2));
        let sigma = f64::from(kept[mid].2) / (6.0 * MAD_TO_SIGMA);
        levels.push(LevelEstimate {
            signal,
            sigma,
            count: kept_n,
        });
    }
    if levels.is_empty() {
        return empty;
    }
    NoiseFit {
        model: weighted_linear_fit(&levels),
        levels,
    }
}

/// Step 4 of [`fit_poisson_gaussian`]: iteratively reweighted least squares
/// of `sigma^2 = a y + b`.
fn weighted_linear_fit(levels: &[LevelEstimate]) -> PoissonGaussian {
    let mut var: Vec<f64> = vec![1.0; levels.len()];
    let mut model = PoissonGaussian { a: 0.0, b: 0.0 };
    for _ in 0..3 {
        let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (l, v) in levels.iter().zip(&var) {
            let wgt = l.count as f64 / (v * v);
            let (x, y) = (l.signal, l.sigma * l.sigma);
            sw += wgt;
            sx += wgt * x;
            sy += wgt * y;
            sxx += wgt * x * x;
            sxy += wgt * x * y;
        }
        let det = sw * sxx - sx * sx;
        let (a, b) = if det > 1e-12 * sw * sxx.max(1e-300) {
            let a = (sw * sxy - sx * sy) / det;
            (a, (sy - a * sx) / sw)
        } else {
            (0.0, sy / sw)
        };
        model = if a < 0.0 {
            PoissonGaussian { a: 0.0, b: sy / sw }
        } else {
            PoissonGaussian { a, b }
        };
        // Floor the modelled variances at a small fraction of the largest
        // measured one so the weights stay finite.
        let vmax = levels
            .iter()
            .map(|l| l.sigma * l.sigma)
            .fold(0.0, f64::max)
            .max(1e-30);
        var = levels
            .iter()
            .map(|l| (model.a * l.signal + model.b).max(1e-3 * vmax))
            .collect();
    }
    model
}
