//! Test helpers: synthetic images, kernels, slow reference convolutions, PSNR.
#![allow(dead_code)]

use ipsf_core::{Kernel, Plane};
use ndarray::Array2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The static IPSF `k(r) = (1/(pi R)) (1/r - 1/R)`, `r < R`, integrated over
/// each pixel by `s x s` midpoint supersampling, normalised to sum 1.
pub fn ipsf_kernel(radius_px: f64) -> Kernel {
    let half = (radius_px + 0.5).ceil() as usize;
    let n = 2 * half + 1;
    let s = 32;
    let mut k = Array2::<f64>::zeros((n, n));
    for i in 0..n {
        for j in 0..n {
            let mut acc = 0.0;
            for a in 0..s {
                for b in 0..s {
                    let y = i as f64 - half as f64 - 0.5 + (a as f64 + 0.5) / s as f64;
                    let x = j as f64 - half as f64 - 0.5 + (b as f64 + 0.5) / s as f64;
                    let r = (x * x + y * y).sqrt();
                    if r < radius_px {
                        acc += (1.0 / r - 1.0 / radius_px) / (std::f64::consts::PI * radius_px);
                    }
                }
            }
            k[[i, j]] = acc;
        }
    }
    let sum = k.sum();
    k / sum
}

/// A sampled Gaussian of standard deviation `sigma`, `n x n`, sum 1.
pub fn gaussian_kernel(sigma: f64, n: usize) -> Kernel {
    let c = (n / 2) as f64;
    let k = Array2::from_shape_fn((n, n), |(i, j)| {
        let (y, x) = (i as f64 - c, j as f64 - c);
        (-(x * x + y * y) / (2.0 * sigma * sigma)).exp()
    });
    let s = k.sum();
    k / s
}

/// An asymmetric kernel (a short diagonal streak plus a blob) to catch
/// flips and shifts.
pub fn asymmetric_kernel() -> Kernel {
    let mut k = Array2::<f64>::zeros((7, 7));
    k[[3, 3]] = 0.3;
    k[[3, 4]] = 0.2;
    k[[2, 5]] = 0.15;
    k[[1, 6]] = 0.1;
    k[[4, 3]] = 0.15;
    k[[5, 1]] = 0.1;
    k
}

/// Direct circular convolution `(k * x)[i, j] = sum k[a, b] x[i + c - a, j + c - b]`
/// (indices mod the image size), `c = N/2`, in f64.
pub fn convolve_circular(x: &Plane, k: &Kernel) -> Plane {
    let (h, w) = x.dim();
    let n = k.nrows();
    let c = (n / 2) as i64;
    Array2::from_shape_fn((h, w), |(i, j)| {
        let mut acc = 0.0f64;
        for a in 0..n {
            for b in 0..n {
                let yi = (i as i64 + c - a as i64).rem_euclid(h as i64) as usize;
                let xj = (j as i64 + c - b as i64).rem_euclid(w as i64) as usize;
                acc += k[[a, b]] * x[[yi, xj]] as f64;
            }
        }
        acc as f32
    })
}

/// Direct "valid" convolution: the output is `(h - 2c) x (w - 2c)` and uses
/// only pixels inside `x` (a non-periodic capture of the central part).
pub fn convolve_valid(x: &Plane, k: &Kernel) -> Plane {
    let (h, w) = x.dim();
    let n = k.nrows();
    let c = n / 2;
    Array2::from_shape_fn((h - 2 * c, w - 2 * c), |(i, j)| {
        let mut acc = 0.0f64;
        for a in 0..n {
            for b in 0..n {
                acc += k[[a, b]] * x[[i + 2 * c - a, j + 2 * c - b]] as f64;
            }
        }
        acc as f32
    })
}

/// Central crop removing `m` pixels on every side.
pub fn crop(x: &Plane, m: usize) -> Plane {
    let (h, w) = x.dim();
    x.slice(ndarray::s![m..h - m, m..w - m]).to_owned()
}

/// Adds white Gaussian noise of standard deviation `sigma`, fixed seed.
pub fn add_noise(x: &Plane, sigma: f64, seed: u64) -> Plane {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let d = Normal::new(0.0, sigma).unwrap();
    x.mapv(|v| v + d.sample(&mut rng) as f32)
}

/// PSNR in dB for data range 1.
pub fn psnr(a: &Plane, b: &Plane) -> f64 {
    let mse: f64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| ((x - y) as f64).powi(2))
        .sum::<f64>()
        / a.len() as f64;
    10.0 * (1.0 / mse).log10()
}

/// Dead-leaves-like texture: opaque discs of random grey, radius ~ 1/r^3.
pub fn dead_leaves(n: usize, seed: u64) -> Plane {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut img = Plane::from_elem((n, n), 0.5);
    let (rmin, rmax) = (2.0f64, n as f64 / 5.0);
    for _ in 0..(n * n / 40) {
        // inverse CDF of p(r) ~ r^-3 on [rmin, rmax]
        let u: f64 = rng.random();
        let r = 1.0 / ((1.0 - u) / (rmin * rmin) + u / (rmax * rmax)).sqrt();
        let cx = rng.random::<f64>() * n as f64;
        let cy = rng.random::<f64>() * n as f64;
        let g = 0.1 + 0.8 * rng.random::<f64>() as f32;
        let (y0, y1) = (
            (cy - r).floor().max(0.0) as usize,
            ((cy + r).ceil() as usize).min(n),
        );
        let (x0, x1) = (
            (cx - r).floor().max(0.0) as usize,
            ((cx + r).ceil() as usize).min(n),
        );
        for i in y0..y1 {
            for j in x0..x1 {
                if (i as f64 - cy).powi(2) + (j as f64 - cx).powi(2) < r * r {
                    img[[i, j]] = g;
                }
            }
        }
    }
    img
}

/// Text-like pattern: dark strokes (small rectangles) in lines on a light page.
pub fn text_like(n: usize, seed: u64) -> Plane {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut img = Plane::from_elem((n, n), 0.85);
    let line_h = 12;
    let mut y = 4;
    while y + line_h < n {
        let mut x = 3;
        while x + 8 < n {
            let wch = rng.random_range(3..8);
            // a glyph: a few strokes inside a wch x 9 box
            for _ in 0..3 {
                let vertical = rng.random::<bool>();
                let (sy, sx) = (y + rng.random_range(0..6), x + rng.random_range(0..wch));
                let (hh, ww) = if vertical {
                    (rng.random_range(4..9), 1 + rng.random_range(0..2))
                } else {
                    (1 + rng.random_range(0..2), rng.random_range(2..wch + 1))
                };
                for i in sy..(sy + hh).min(n) {
                    for j in sx..(sx + ww).min(n) {
                        img[[i, j]] = 0.12;
                    }
                }
            }
            x += wch + 2 + rng.random_range(0..4);
        }
        y += line_h;
    }
    img
}

/// Siemens star with `spokes` dark/light sector pairs, centred, plus a
/// gradient background so the image is not periodic.
pub fn siemens_star(n: usize, spokes: usize) -> Plane {
    let c = n as f64 / 2.0;
    Array2::from_shape_fn((n, n), |(i, j)| {
        let (y, x) = (i as f64 + 0.5 - c, j as f64 + 0.5 - c);
        let r = (x * x + y * y).sqrt();
        if r < 0.45 * n as f64 {
            let a = y.atan2(x);
            if (a * spokes as f64).sin() > 0.0 {
                0.85
            } else {
                0.15
            }
        } else {
            (0.2 + 0.6 * (i + j) as f64 / (2 * n) as f64) as f32 as f64
        }
    } as f32)
}

/// Smooth-ish non-periodic natural-like image: sum of random sinusoids plus a ramp.
pub fn smooth_texture(n: usize, seed: u64) -> Plane {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let waves: Vec<(f64, f64, f64, f64)> = (0..12)
        .map(|_| {
            (
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
                rng.random_range(0.0..std::f64::consts::TAU),
                rng.random_range(0.01..0.05),
            )
        })
        .collect();
    Array2::from_shape_fn((n, n), |(i, j)| {
        let mut v = 0.3 + 0.4 * (i as f64 / n as f64) + 0.1 * (j as f64 / n as f64);
        for &(fy, fx, ph, a) in &waves {
            v += a * (fy * i as f64 + fx * j as f64 + ph).sin();
        }
        v as f32
    })
}

/// PSNR of the outer ring `b` px wide and of the interior, dB.
pub fn ring_psnr(x: &Plane, truth: &Plane, b: usize) -> (f64, f64) {
    let (h, w) = x.dim();
    let (mut se_ring, mut n_ring, mut se_in, mut n_in) = (0.0, 0usize, 0.0, 0usize);
    for ((i, j), &v) in x.indexed_iter() {
        let e = (v as f64 - truth[[i, j]] as f64).powi(2);
        if i < b || j < b || i >= h - b || j >= w - b {
            se_ring += e;
            n_ring += 1;
        } else {
            se_in += e;
            n_in += 1;
        }
    }
    let p = |se: f64, n: usize| 10.0 * (n as f64 / se).log10();
    (p(se_ring, n_ring), p(se_in, n_in))
}

/// A static capture whose content goes on beyond the frame.
pub struct EdgeCapture {
    pub radius_px: f64,
    pub sigma: f64,
    /// The kernel (the static IPSF of `radius_px`) and its half side.
    pub kernel: Kernel,
    pub r: usize,
    /// The blurred, noisy frame and the sharp scene under it.
    pub y: Plane,
    pub truth: Plane,
}

/// The 320 x 320 captures of the unknown-boundary edge test: R 8 to 14 px,
/// sigma 0.002 to 0.01, smooth textures and dead leaves in turn.
pub fn edge_captures() -> Vec<EdgeCapture> {
    let n = 320;
    [
        (8.0, 0.002, 0u64),
        (10.0, 0.005, 1),
        (12.0, 0.01, 2),
        (14.0, 0.002, 3),
    ]
    .into_iter()
    .map(|(radius_px, sigma, seed)| {
        let kernel = ipsf_kernel(radius_px);
        let r = kernel.nrows() / 2;
        let sharp = if seed % 2 == 0 {
            smooth_texture(n + 2 * r, 100 + seed)
        } else {
            dead_leaves(n + 2 * r, 100 + seed)
        };
        let y = add_noise(&convolve_valid(&sharp, &kernel), sigma, 200 + seed);
        EdgeCapture {
            radius_px,
            sigma,
            kernel,
            r,
            y,
            truth: crop(&sharp, r),
        }
    })
    .collect()
}
