//! Non-blind deconvolution for ipsf: Wiener, a sparse-gradient prior
//! (hyper-Laplacian or total variation) and Richardson-Lucy; noise
//! estimation; boundary handling; tiling of very large images.
//!
//! # Forward model
//!
//! `y = k * x + n`: the observed image `y` is the sharp image `x` convolved
//! with the kernel `k` plus white Gaussian noise of standard deviation
//! `sigma` (intensities in `[0, 1]`).
//!
//! # Conventions
//!
//! - **Kernel centring**: a kernel is an odd `N x N` array whose element
//!   `(N/2, N/2)` is the origin; it is moved to index `(0, 0)` of the padded
//!   grid before its FFT, so deconvolution does not shift the image.
//! - **FFT scaling**: forward transforms are unnormalised, inverse ones
//!   divide by the number of padded pixels `N = H W`. White noise of variance
//!   `sigma^2` then has `E|N(w)|^2 = N sigma^2`.
//! - **Boundaries**: see [`boundary`]. By default the image is mirrored by the
//!   kernel radius and faded into its mean, on a fast (7-smooth, even) FFT
//!   size; the output has exactly the input's shape.
//! - **Precision**: `f32` data; the FFTs run in `f32` by default
//!   ([`Deconvolver<f64>`] for tests that need the last digits); sums that
//!   set parameters are in `f64`.
//! - **Intensity range**: results are not clipped here; the CLI clips to
//!   `[0, 1]` and reports how many values it clipped.
//! - **Parallelism**: rows and column blocks of every FFT pass run on the
//!   rayon pool; results do not depend on the number of threads.
//!
//! # Methods and their parameters
//!
//! - [`Method::Wiener`]: `X = conj(H) Y / (|H|^2 + NSR)`, with a constant
//!   NSR, or with `NSR(w) = (sigma^2 / a) L(w)` derived from the noise sigma
//!   and the image's own gradient energy under a `1/|w|^2` signal spectrum
//!   ([`laplacian_nsr_from_sigma`]).
//! - [`Method::HyperLaplacian`] (default, `alpha = 2/3`) and [`Method::Tv`]
//!   (`alpha = 1`): Krishnan and Fergus's half-quadratic splitting
//!   ([`Deconvolver::sparse_prior`]) with data weight `lambda = c sigma^-1.25`
//!   ([`SparseParams::for_noise`]); `c` and the exponent were calibrated by a
//!   grid search on synthetic focus-sweep captures (the `calibrate` example:
//!   static IPSF R = 8 px on dead-leaves discs, text-like strokes and a
//!   Siemens star, 160 px, `sigma` = 0.005, 0.01, 0.02). The MAP weight of
//!   Gaussian noise would be `1/sigma^2`; with Krishnan and Fergus's short
//!   continuation the best weight falls more slowly with sigma.
//! - [`Method::RichardsonLucy`]: multiplicative updates, a fixed number of
//!   iterations; needs no noise level.
//!
//! When no noise level is given, it is estimated per channel with
//! [`estimate_noise_sigma`].

pub mod boundary;
mod deconv;
pub mod noise;
pub mod space_variant;
pub mod sparse;
pub mod tile;

pub use boundary::Boundary;
pub use deconv::{Deconvolver, Nsr};
pub use ipsf_core::fft::{Real, fast_size, time_fft_pair};
pub use noise::estimate_noise_sigma;
pub use space_variant::{
    KernelField, SpaceVariantBlur, SpaceVariantDeconvolver, deblur_space_variant,
};
pub use sparse::{Shrink, SparseParams};

use ipsf_core::{Error, Image, Kernel, Plane, Result};
use ndarray::s;

/// Checks a kernel for deconvolving `image_shape` images: odd and square,
/// finite, not larger than the image, non-negative up to rounding (no element
/// below `-1e-6` times the largest), and summing to 1 within `1e-6`
/// (use [`normalize_kernel`] first).
pub fn validate_kernel(kernel: &Kernel, image_shape: (usize, usize)) -> Result<()> {
    let (r, c) = kernel.dim();
    let bad = |m: String| Err(Error::invalid("kernel", m));
    if r != c || r % 2 == 0 {
        return bad(format!("must be an odd square array, got {r} x {c}"));
    }
    if r > image_shape.0 || r > image_shape.1 {
        return bad(format!(
            "{r} x {r} is larger than the image ({} x {})",
            image_shape.0, image_shape.1
        ));
    }
    if kernel.iter().any(|v| !v.is_finite()) {
        return bad("has non-finite elements".into());
    }
    let max = kernel.iter().cloned().fold(0.0f64, f64::max);
    let min = kernel.iter().cloned().fold(0.0f64, f64::min);
    if max <= 0.0 || min < -1e-6 * max {
        return bad(format!("must be non-negative (min {min:e}, max {max:e})"));
    }
    let sum: f64 = kernel.sum();
    if (sum - 1.0).abs() > 1e-6 {
        return bad(format!("must sum to 1, sums to {sum}"));
    }
    Ok(())
}

/// Normalises `kernel` to sum 1 and returns the sum it had. Checks shape,
/// finiteness and sign like [`validate_kernel`] first.
pub fn normalize_kernel(kernel: &mut Kernel, image_shape: (usize, usize)) -> Result<f64> {
    let sum: f64 = kernel.sum();
    if !(sum.is_finite() && sum > 0.0) {
        return Err(Error::invalid(
            "kernel",
            format!("sum must be positive and finite, is {sum}"),
        ));
    }
    kernel.mapv_inplace(|v| v / sum);
    validate_kernel(kernel, image_shape)?;
    Ok(sum)
}

/// Mean of a plane, summed in `f64` row by row (independent of threads).
pub fn mean(plane: &Plane) -> f64 {
    let s: f64 = plane
        .rows()
        .into_iter()
        .map(|r| r.iter().map(|&v| v as f64).sum::<f64>())
        .sum();
    s / plane.len().max(1) as f64
}

/// Population variance of a plane (two-pass, `f64`).
pub fn variance(plane: &Plane) -> f64 {
    let m = mean(plane);
    let s: f64 = plane
        .rows()
        .into_iter()
        .map(|r| r.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>())
        .sum();
    s / plane.len().max(1) as f64
}

/// Deconvolution method.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// Wiener filter.
    Wiener,
    /// Hyper-Laplacian gradient prior, `alpha = 2/3` (default).
    #[default]
    HyperLaplacian,
    /// Total variation (`alpha = 1`).
    Tv,
    /// Richardson-Lucy.
    RichardsonLucy,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "wiener" => Ok(Method::Wiener),
            "hyper-laplacian" => Ok(Method::HyperLaplacian),
            "tv" => Ok(Method::Tv),
            "richardson-lucy" => Ok(Method::RichardsonLucy),
            _ => Err(format!(
                "unknown method `{s}` (expected wiener, hyper-laplacian, tv or richardson-lucy)"
            )),
        }
    }
}

/// What is known about the noise.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Noise {
    /// A constant Wiener noise-to-signal ratio (Wiener only).
    Nsr(f64),
    /// The noise standard deviation on the `[0, 1]` scale.
    Sigma(f64),
    /// Estimate sigma per channel with [`estimate_noise_sigma`] (default).
    #[default]
    Estimate,
}

/// Options of [`deblur`].
#[derive(Clone, Debug, PartialEq)]
pub struct DeblurOptions {
    /// By default [`Method::HyperLaplacian`].
    pub method: Method,
    /// By default [`Noise::Estimate`].
    pub noise: Noise,
    /// By default [`Boundary::Reflect`].
    pub boundary: Boundary,
    /// Richardson-Lucy iterations. By default 30.
    pub iterations: usize,
    /// Channels with more pixels than this are processed in tiles. By
    /// default 50 000 000.
    pub max_untiled_pixels: usize,
    /// Side of a tile's kept core, in pixels. By default 4096.
    pub tile_core: usize,
}

impl Default for DeblurOptions {
    fn default() -> Self {
        DeblurOptions {
            method: Method::default(),
            noise: Noise::default(),
            boundary: Boundary::default(),
            iterations: 30,
            max_untiled_pixels: 50_000_000,
            tile_core: 4096,
        }
    }
}

/// What [`deblur`] did, for the user.
#[derive(Clone, Debug, PartialEq)]
pub struct DeblurReport {
    /// Noise sigma per channel (given or estimated; empty with `Noise::Nsr`
    /// or Richardson-Lucy).
    pub noise_sigma: Vec<f64>,
    /// Whether `noise_sigma` was estimated.
    pub estimated: bool,
    /// Tiles per channel (1 when untiled).
    pub tiles: usize,
    /// Overlap between tiles (pixels), the reach of the restoration filter.
    pub reach_px: usize,
}

/// The method with every parameter fixed for a whole channel.
#[derive(Clone, Debug)]
enum Resolved {
    Wiener(Nsr),
    Sparse(SparseParams),
    Rl(usize),
}

/// Tolerance on the tail of a filter's impulse response that sets the tile
/// overlap and the padding: data beyond the reach changes the result by at
/// most this times its range.
pub const REACH_TOLERANCE: f64 = 1e-6;

/// Largest reach used for padding and overlap (pixels); a filter with a
/// longer tail (NSR near 0) is truncated there.
pub const MAX_REACH_PX: usize = 1024;

/// Radius (Chebyshev, pixels) beyond which the impulse response of the Wiener
/// filter `conj(H) / (|H|^2 + NSR)` has L1 mass below `tol`, computed on a
/// periodic grid grown until the response has decayed at its edge; capped at
/// [`MAX_REACH_PX`].
pub fn filter_reach(kernel: &Kernel, nsr: Nsr, tol: f64) -> Result<usize> {
    let n = kernel.nrows();
    let mut q = fast_size((8 * n).max(128));
    loop {
        let d = Deconvolver::<f64>::new((q, q), kernel, Boundary::Circular)?;
        let g = d.impulse_response(nsr);
        let half = q / 2;
        let mut ring = vec![0.0f64; half + 1];
        for i in 0..q {
            let di = i.min(q - i);
            for j in 0..q {
                let dj = j.min(q - j);
                ring[di.max(dj).min(half)] += g[i * q + j].abs();
            }
        }
        let mut tail = 0.0;
        let mut reach = 0;
        for r in (0..=half).rev() {
            tail += ring[r];
            if tail >= tol {
                reach = r;
                break;
            }
        }
        let edge: f64 = ring[half * 3 / 4..].iter().sum();
        if edge < tol / 10.0 || q >= 2 * MAX_REACH_PX {
            return Ok(reach.min(MAX_REACH_PX));
        }
        q = fast_size(2 * q);
    }
}

fn resolve(
    plane: &Plane,
    kernel: &Kernel,
    opts: &DeblurOptions,
    sigma: Option<f64>,
) -> Result<(Resolved, usize)> {
    let r = kernel.nrows() / 2;
    Ok(match opts.method {
        Method::Wiener => {
            let nsr = match opts.noise {
                Noise::Nsr(c) => Nsr::Constant(c),
                _ => Nsr::Laplacian(laplacian_nsr_from_sigma(
                    plane,
                    kernel,
                    sigma.expect("sigma resolved"),
                )),
            };
            let reach = filter_reach(kernel, nsr, REACH_TOLERANCE)?;
            (Resolved::Wiener(nsr), reach)
        }
        Method::HyperLaplacian | Method::Tv => {
            let alpha = if opts.method == Method::Tv {
                1.0
            } else {
                2.0 / 3.0
            };
            let p = SparseParams::for_noise(alpha, sigma.expect("sigma resolved"));
            // The loosest x-step filter, at the first beta, bounds how far
            // information travels per step; twice its reach covers the
            // iterations in practice (4 x; 2 x left tiles 5e-3 off the
            // untiled result in the tests).
            let reach =
                4 * filter_reach(kernel, Nsr::Laplacian(p.beta0 / p.lambda), REACH_TOLERANCE)?;
            (Resolved::Sparse(p), reach.min(MAX_REACH_PX))
        }
        // Each iteration convolves twice, reaching 2 r further.
        Method::RichardsonLucy => (
            Resolved::Rl(opts.iterations),
            (2 * r * opts.iterations).min(MAX_REACH_PX).max(r),
        ),
    })
}

fn run_plane(
    d: &Deconvolver,
    plane: &Plane,
    how: &Resolved,
    fill: f32,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Plane {
    match how {
        Resolved::Wiener(nsr) => d.wiener_with_fill(plane, *nsr, fill),
        Resolved::Sparse(p) => d.sparse_prior(plane, p, fill, progress),
        Resolved::Rl(n) => d.richardson_lucy(plane, *n, fill, progress),
    }
}

/// Deblurs one channel (tiling it if it is large) with fully resolved
/// parameters.
fn deblur_plane(
    plane: &Plane,
    kernel: &Kernel,
    how: &Resolved,
    reach: usize,
    opts: &DeblurOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Plane, usize)> {
    let (h, w) = plane.dim();
    let fill = mean(plane) as f32;
    let r = kernel.nrows() / 2;
    let (rp, fp) = boundary::pad_widths(r);
    // Padding wide enough that the far side of the wrap is beyond the
    // filter's reach (tiles and the whole image then see the same extension).
    let min_gap = reach + rp + fp;
    if h * w <= opts.max_untiled_pixels {
        let d = Deconvolver::with_min_gap((h, w), kernel, opts.boundary, min_gap)?;
        return Ok((run_plane(&d, plane, how, fill, progress), 1));
    }
    if opts.boundary == Boundary::Circular {
        return Err(Error::invalid(
            "boundary",
            "circular boundaries cannot be tiled; the image is larger than the untiled limit",
        ));
    }
    let core = opts.tile_core.max(1);
    let ys = tile::spans(h, core, reach);
    let xs = tile::spans(w, core, reach);
    let mut out = Plane::zeros((h, w));
    let mut cache: Option<((usize, usize), Deconvolver)> = None;
    let total = ys.len() * xs.len();
    let mut done = 0;
    for ty in &ys {
        for tx in &xs {
            let shape = (ty.len, tx.len);
            if cache.as_ref().map(|c| c.0) != Some(shape) {
                cache = Some((
                    shape,
                    Deconvolver::with_min_gap(shape, kernel, opts.boundary, min_gap)?,
                ));
            }
            let d = &cache.as_ref().expect("just set").1;
            let sub = plane
                .slice(s![ty.start..ty.start + ty.len, tx.start..tx.start + tx.len])
                .to_owned();
            let res = run_plane(d, &sub, how, fill, &|_, _| {});
            out.slice_mut(s![ty.core0..ty.core1, tx.core0..tx.core1])
                .assign(&res.slice(s![
                    ty.core0 - ty.start..ty.core1 - ty.start,
                    tx.core0 - tx.start..tx.core1 - tx.start
                ]));
            done += 1;
            progress(done, total);
        }
    }
    Ok((out, total))
}

/// Deblurs `image` (per channel) with `kernel`.
///
/// The kernel must be valid ([`validate_kernel`]; normalise it with
/// [`normalize_kernel`]). `progress(done, total)` is called as work
/// completes (iterations or tiles of each channel).
pub fn deblur(
    image: &Image,
    kernel: &Kernel,
    opts: &DeblurOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Image, DeblurReport)> {
    validate_kernel(kernel, image.dim())?;
    match opts.noise {
        Noise::Nsr(c) if !(c.is_finite() && c >= 0.0) => {
            return Err(Error::invalid(
                "nsr",
                format!("must be finite and >= 0, got {c}"),
            ));
        }
        Noise::Sigma(s) if !(s.is_finite() && s >= 0.0) => {
            return Err(Error::invalid(
                "noise-sigma",
                format!("must be finite and >= 0, got {s}"),
            ));
        }
        Noise::Nsr(_) if opts.method != Method::Wiener => {
            return Err(Error::invalid(
                "nsr",
                "applies to the wiener method only; use --noise-sigma",
            ));
        }
        _ => {}
    }
    if opts.method == Method::RichardsonLucy && opts.iterations == 0 {
        return Err(Error::invalid("iterations", "must be at least 1"));
    }
    let needs_sigma = !matches!(opts.noise, Noise::Nsr(_)) && opts.method != Method::RichardsonLucy;
    let sigmas: Vec<f64> = match opts.noise {
        Noise::Sigma(s) if needs_sigma => vec![s; image.channels()],
        Noise::Estimate if needs_sigma => image.planes().iter().map(estimate_noise_sigma).collect(),
        _ => Vec::new(),
    };
    let mut planes = Vec::with_capacity(image.channels());
    let mut tiles = 1;
    let mut reach_max = 0;
    for (c, plane) in image.planes().iter().enumerate() {
        let (how, reach) = resolve(plane, kernel, opts, sigmas.get(c).copied())?;
        let (p, t) = deblur_plane(plane, kernel, &how, reach, opts, progress)?;
        planes.push(p);
        tiles = t;
        reach_max = reach_max.max(reach);
    }
    let report = DeblurReport {
        noise_sigma: sigmas,
        estimated: opts.noise == Noise::Estimate,
        tiles,
        reach_px: reach_max,
    };
    Ok((Image::from_planes(planes), report))
}

/// Mean squared forward difference of a plane, horizontal plus vertical:
/// `mean (y[i, j+1] - y[i, j])^2 + mean (y[i+1, j] - y[i, j])^2` over the
/// pairs inside the frame.
pub fn gradient_energy(plane: &Plane) -> f64 {
    let (h, w) = plane.dim();
    let mut sx = 0.0f64;
    let mut sy = 0.0f64;
    for i in 0..h {
        for j in 0..w {
            let v = plane[[i, j]] as f64;
            if j + 1 < w {
                sx += (plane[[i, j + 1]] as f64 - v).powi(2);
            }
            if i + 1 < h {
                sy += (plane[[i + 1, j]] as f64 - v).powi(2);
            }
        }
    }
    let nx = (h * w.saturating_sub(1)).max(1) as f64;
    let ny = (h.saturating_sub(1) * w).max(1) as f64;
    sx / nx + sy / ny
}

/// The [`Nsr::Laplacian`] weight `lambda0` for white noise of standard
/// deviation `sigma`, from the image's own gradient energy.
///
/// Model: the sharp image's power spectrum falls as `1/|w|^2`,
/// `P_x(w) = N a / L(w)`, so the Wiener NSR is `N sigma^2 / P_x = (sigma^2 / a) L(w)`.
/// With unnormalised DFTs and Parseval, the observed gradient energy is
/// `E[gradient_energy(y)] = (1/N^2) sum_w L(w) E|Y(w)|^2 = a sum k^2 + 4 sigma^2`
/// (`mean_w |H|^2 = sum k^2`, `mean_w L = 4`), so
/// `a = (gradient_energy(y) - 4 sigma^2) / sum k^2`. Weighting by `L` fits the
/// spectrum at the mid frequencies where signal and noise cross, which is
/// where the NSR matters. `a` is floored at `1e-3 gradient_energy / sum k^2`
/// (an image with no detail above the noise is smoothed strongly).
/// Returns `lambda0 = sigma^2 / a` (0 when `sigma = 0`).
pub fn laplacian_nsr_from_sigma(plane: &Plane, kernel: &Kernel, sigma: f64) -> f64 {
    let g2 = gradient_energy(plane);
    let k2: f64 = kernel.iter().map(|v| v * v).sum();
    let a = (g2 - 4.0 * sigma * sigma).max(1e-3 * g2).max(1e-30) / k2;
    sigma * sigma / a
}
