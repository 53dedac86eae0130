//! A simulated "real" camera for the calibration tests, written
//! independently of the code under test: its own aberrated kernel, its own
//! projective rendering of the target (16 x 16 samples per pixel), direct
//! convolution, its own lighting, Poisson-Gaussian noise, sRGB encoding and
//! quantisation.

#![allow(dead_code)]

use ipsf_calib::Target;
use ndarray::Array2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Poisson};
use rayon::prelude::*;

/// An aberrated focus-sweep kernel the code under test does not know.
#[derive(Clone, Copy, Debug)]
pub struct Aberration {
    /// Sweep radius `R`, px.
    pub radius_px: f64,
    /// Focus offset `F`.
    pub focus_offset: f64,
    /// Pupil brightness `1 + spherical (rho / r)^2` across each disc
    /// (edge-bright discs, as spherical aberration gives on one side of
    /// focus).
    pub spherical: f64,
    /// Pupil brightness tilt `1 + tilt . (x, y) / r` (coma / vignetting-like
    /// asymmetry).
    pub tilt: (f64, f64),
    /// Gaussian softening (diffraction and the sensor), px.
    pub soft_sigma_px: f64,
    /// Decentring of the whole kernel, `(x, y)` px.
    pub decentre_px: (f64, f64),
}

/// Supersampling of the kernel per pixel side.
const SS: usize = 5;
/// Time samples of the sweep.
const TIMES: usize = 240;

impl Aberration {
    /// The pixel kernel `n x n` (sums to 1), moved by `extra` px besides the
    /// decentring: time-sampled discs of radius `2 R |t - F/2|` with the
    /// pupil weighting, each normalised to unit mass on a 5x supersampled
    /// grid, a Gaussian blur there, then binned to pixels.
    pub fn kernel(&self, n: usize, extra: (f64, f64)) -> Array2<f64> {
        let m = n * SS;
        let c = (n / 2) as f64;
        let (ox, oy) = (self.decentre_px.0 + extra.0, self.decentre_px.1 + extra.1);
        // Subsample (a, b) centre in px relative to the kernel centre.
        let pos = |i: usize| (i as f64 + 0.5) / SS as f64 - 0.5 - c;
        let mut fine = Array2::<f64>::zeros((m, m));
        let s_b = 2.0 * self.radius_px;
        for k in 0..TIMES {
            let t = -0.5 + (k as f64 + 0.5) / TIMES as f64;
            let r = s_b * (t - 0.5 * self.focus_offset).abs();
            let rr = r.max(0.5 / SS as f64);
            let lo = |v: f64| (((v - rr + c + 0.5) * SS as f64).floor().max(0.0)) as usize;
            let hi = |v: f64| ((((v + rr + c + 0.5) * SS as f64).ceil()) as usize).min(m);
            let (x0, x1, y0, y1) = (lo(ox), hi(ox), lo(oy), hi(oy));
            let mut cells = Vec::new();
            let mut total = 0.0;
            for i in y0..y1 {
                for j in x0..x1 {
                    let (dx, dy) = (pos(j) - ox, pos(i) - oy);
                    let rho2 = dx * dx + dy * dy;
                    if rho2 <= rr * rr {
                        let w = (1.0 + self.spherical * rho2 / (rr * rr))
                            * (1.0 + (self.tilt.0 * dx + self.tilt.1 * dy) / rr);
                        cells.push((i, j, w.max(0.0)));
                        total += w.max(0.0);
                    }
                }
            }
            if total == 0.0 {
                // A disc smaller than a subsample: all of it at the nearest.
                let j = (((ox + c + 0.5) * SS as f64) as usize).min(m - 1);
                let i = (((oy + c + 0.5) * SS as f64) as usize).min(m - 1);
                fine[[i, j]] += 1.0;
                continue;
            }
            for (i, j, w) in cells {
                fine[[i, j]] += w / total;
            }
        }
        let fine = gaussian_blur(&fine, self.soft_sigma_px * SS as f64);
        let mut k = Array2::<f64>::zeros((n, n));
        for ((i, j), v) in fine.indexed_iter() {
            k[[i / SS, j / SS]] += v;
        }
        let s = k.sum();
        k.mapv_inplace(|v| v / s);
        k
    }
}

/// Separable Gaussian blur with zero outside.
pub fn gaussian_blur(x: &Array2<f64>, sigma: f64) -> Array2<f64> {
    if sigma <= 0.0 {
        return x.clone();
    }
    let r = (3.0 * sigma).ceil() as isize;
    let w: Vec<f64> = (-r..=r)
        .map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f64 = w.iter().sum();
    let w: Vec<f64> = w.iter().map(|v| v / s).collect();
    let (h, wd) = x.dim();
    let pass = |src: &Array2<f64>, horizontal: bool| {
        Array2::from_shape_fn((h, wd), |(i, j)| {
            let mut acc = 0.0;
            for (k, wk) in w.iter().enumerate() {
                let d = k as isize - r;
                let (ii, jj) = if horizontal {
                    (i as isize, j as isize + d)
                } else {
                    (i as isize + d, j as isize)
                };
                if ii >= 0 && jj >= 0 && (ii as usize) < h && (jj as usize) < wd {
                    acc += wk * src[[ii as usize, jj as usize]];
                }
            }
            acc
        })
    };
    pass(&pass(x, true), false)
}

/// Target cells -> sensor pixels: rotation `rot_deg`, scale `px_per_cell`,
/// the target's centre at `centre`, and a projective term `persp`
/// (`d = 1 + persp.0 u' + persp.1 v'`, with `u', v'` cells from the centre).
#[derive(Clone, Copy, Debug)]
pub struct View {
    pub px_per_cell: f64,
    pub rot_deg: f64,
    pub centre: (f64, f64),
    pub persp: (f64, f64),
    pub target_centre: (f64, f64),
}

impl View {
    pub fn map(&self, u: f64, v: f64) -> (f64, f64) {
        let (a, b) = (u - self.target_centre.0, v - self.target_centre.1);
        let d = 1.0 + self.persp.0 * a + self.persp.1 * b;
        let (sn, cs) = self.rot_deg.to_radians().sin_cos();
        // Counter-clockwise on screen (y down).
        let x = self.px_per_cell * (cs * a + sn * b) / d;
        let y = self.px_per_cell * (-sn * a + cs * b) / d;
        (self.centre.0 + x, self.centre.1 + y)
    }

    /// The inverse map, by solving the 2 x 2 projective system exactly.
    pub fn unmap(&self, x: f64, y: f64) -> (f64, f64) {
        let (sn, cs) = self.rot_deg.to_radians().sin_cos();
        let (px, py) = (
            (x - self.centre.0) / self.px_per_cell,
            (y - self.centre.1) / self.px_per_cell,
        );
        // (px, py) d = R (a, b), d = 1 + p . (a, b)  =>  (R - (px, py) p^T) (a, b) = (px, py)
        let m = [
            [cs - px * self.persp.0, sn - px * self.persp.1],
            [-sn - py * self.persp.0, cs - py * self.persp.1],
        ];
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let a = (m[1][1] * px - m[0][1] * py) / det;
        let b = (-m[1][0] * px + m[0][0] * py) / det;
        (a + self.target_centre.0, b + self.target_centre.1)
    }
}

/// The sharp scene in sensor pixels on `[-margin, w + margin) x [-margin, h + margin)`:
/// the target's cells averaged over 16 x 16 point samples of each pixel,
/// `background` outside the target.
pub fn render_scene(
    target: &Target,
    view: &View,
    w: usize,
    h: usize,
    margin: usize,
    background: f64,
) -> Array2<f64> {
    const S: usize = 16;
    let (ch, cw) = target.cells.dim();
    let (hh, ww) = (h + 2 * margin, w + 2 * margin);
    let mut out = Array2::<f64>::zeros((hh, ww));
    out.axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each(|(i, mut row)| {
            for (j, v) in row.iter_mut().enumerate() {
                let (x, y) = (j as f64 - margin as f64, i as f64 - margin as f64);
                let mut acc = 0.0;
                for a in 0..S {
                    for b in 0..S {
                        let (sx, sy) = (
                            x - 0.5 + (b as f64 + 0.5) / S as f64,
                            y - 0.5 + (a as f64 + 0.5) / S as f64,
                        );
                        let (u, vv) = view.unmap(sx, sy);
                        let (iu, iv) = ((u + 0.5).floor(), (vv + 0.5).floor());
                        acc += if iu >= 0.0 && iv >= 0.0 && (iu as usize) < cw && (iv as usize) < ch
                        {
                            f64::from(target.cells[[iv as usize, iu as usize]])
                        } else {
                            background
                        };
                    }
                }
                *v = acc / (S * S) as f64;
            }
        });
    out
}

/// Valid convolution of `x` with an odd kernel: the result is `2c` smaller
/// on each axis; `out[i, j] = sum k[a, b] x[i + 2c - a, j + 2c - b]`.
pub fn convolve_valid(x: &Array2<f64>, k: &Array2<f64>) -> Array2<f64> {
    let n = k.nrows();
    let (h, w) = x.dim();
    let (oh, ow) = (h + 1 - n, w + 1 - n);
    let taps: Vec<(usize, usize, f64)> = k
        .indexed_iter()
        .filter(|(_, v)| **v != 0.0)
        .map(|((a, b), v)| (a, b, *v))
        .collect();
    let mut out = Array2::<f64>::zeros((oh, ow));
    out.axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each(|(i, mut row)| {
            for (j, v) in row.iter_mut().enumerate() {
                let mut acc = 0.0;
                for &(a, b, kv) in &taps {
                    acc += kv * x[[i + n - 1 - a, j + n - 1 - b]];
                }
                *v = acc;
            }
        });
    out
}

/// sRGB encoding of IEC 61966-2-1 (linear -> stored), written here for the
/// tests.
pub fn srgb_encode(l: f64) -> f64 {
    if l <= 0.003_130_8 {
        12.92 * l
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    }
}

/// How the simulated photograph is lit and stored.
#[derive(Clone, Copy, Debug)]
pub struct Capture {
    /// Full-well capacity, electrons (Poisson shot noise).
    pub full_well_e: f64,
    /// Read noise on the linear [0, 1] scale.
    pub read_sigma: f64,
    /// Bits of the stored file (8 or 16).
    pub bits: u32,
    /// sRGB-encode before quantising.
    pub srgb: bool,
    /// Exposure factor; above 1 the brightest whites clip (saturate).
    pub overexpose: f64,
    pub seed: u64,
}

/// Light falling on the scene and stray light, then noise and storage: the
/// stored value as the file holds it, scaled to [0, 1].
pub fn expose(z: &Array2<f64>, cap: &Capture) -> Array2<f32> {
    let (h, w) = z.dim();
    let mut rng = ChaCha8Rng::seed_from_u64(cap.seed);
    let normal = Normal::new(0.0, cap.read_sigma).unwrap();
    let levels = ((1u64 << cap.bits) - 1) as f64;
    // Reflectances of the printed black and white.
    let (rb, rw) = (0.04, 0.88);
    Array2::from_shape_fn((h, w), |(i, j)| {
        let (x, y) = (j as f64 / w as f64, i as f64 / h as f64);
        // Vignetting about an off-centre point and a light from the left.
        let rho2 = (x - 0.45).powi(2) + (y - 0.55).powi(2);
        let illum = 0.95 * (1.0 - 0.6 * rho2) * (1.0 - 0.2 * x);
        let stray = 0.015 + 0.02 * y;
        let lin = cap.overexpose * (illum * (rb + (rw - rb) * z[[i, j]]) + stray);
        let e = lin.max(0.0) * cap.full_well_e;
        let e = if e > 0.0 {
            Poisson::new(e).unwrap().sample(&mut rng)
        } else {
            0.0
        };
        let v = (e / cap.full_well_e + normal.sample(&mut rng)).clamp(0.0, 1.0);
        let s = if cap.srgb { srgb_encode(v) } else { v };
        ((s * levels).round() / levels) as f32
    })
}

/// Noise and storage only (no lighting): a photograph whose exposure is
/// already set, `x` on the linear [0, 1] scale.
pub fn expose_flat(x: &Array2<f64>, cap: &Capture) -> Array2<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(cap.seed);
    let normal = Normal::new(0.0, cap.read_sigma).unwrap();
    let levels = ((1u64 << cap.bits) - 1) as f64;
    x.mapv(|lin| {
        let e = lin.max(0.0) * cap.full_well_e;
        let e = if e > 0.0 {
            Poisson::new(e).unwrap().sample(&mut rng)
        } else {
            0.0
        };
        let v = (e / cap.full_well_e + normal.sample(&mut rng)).clamp(0.0, 1.0);
        let s = if cap.srgb { srgb_encode(v) } else { v };
        ((s * levels).round() / levels) as f32
    })
}

/// L1 distance.
pub fn l1(a: &Array2<f64>, b: &Array2<f64>) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}

/// The translation `extra` (px) minimising `L1(k, make(extra))`, from
/// `start`, by coordinate-wise golden-section search (three rounds):
/// `(extra, L1)`.
pub fn align(
    k: &Array2<f64>,
    start: (f64, f64),
    make: impl Fn((f64, f64)) -> Array2<f64>,
) -> ((f64, f64), f64) {
    let mut e = start;
    let mut best = l1(k, &make(e));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for round in 0..3 {
        let span = if round == 0 { 1.0 } else { 0.3 };
        for axis in 0..2 {
            let at = |v: f64| if axis == 0 { (v, e.1) } else { (e.0, v) };
            let c0 = if axis == 0 { e.0 } else { e.1 };
            let (mut a, mut b) = (c0 - span, c0 + span);
            let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
            let (mut fc, mut fd) = (l1(k, &make(at(c))), l1(k, &make(at(d))));
            for _ in 0..12 {
                if fc < fd {
                    (b, d, fd) = (d, c, fc);
                    c = b - g * (b - a);
                    fc = l1(k, &make(at(c)));
                } else {
                    (a, c, fc) = (c, d, fd);
                    d = a + g * (b - a);
                    fd = l1(k, &make(at(d)));
                }
            }
            let (v, fv) = if fc < fd { (c, fc) } else { (d, fd) };
            if fv < best {
                best = fv;
                e = at(v);
            }
        }
    }
    (e, best)
}

/// Centroid `(x, y)` relative to the centre element.
pub fn centroid(k: &Array2<f64>) -> (f64, f64) {
    let c = (k.nrows() / 2) as f64;
    let s = k.sum();
    let (mut x, mut y) = (0.0, 0.0);
    for ((i, j), v) in k.indexed_iter() {
        x += v * (j as f64 - c);
        y += v * (i as f64 - c);
    }
    (x / s, y / s)
}

/// A dead-leaves-like test photograph: `count` random discs of random grey,
/// front to back, on `h x w` pixels.
pub fn leaves(h: usize, w: usize, count: usize, seed: u64) -> Array2<f64> {
    use rand::Rng;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let discs: Vec<(f64, f64, f64, f64)> = (0..count)
        .map(|_| {
            let r = 3.0 * (1.0 / (1.0 - rng.random::<f64>() * 0.97)).sqrt();
            (
                rng.random::<f64>() * w as f64,
                rng.random::<f64>() * h as f64,
                r,
                0.1 + 0.8 * rng.random::<f64>(),
            )
        })
        .collect();
    Array2::from_shape_fn((h, w), |(i, j)| {
        for &(cx, cy, r, v) in &discs {
            if (j as f64 - cx).powi(2) + (i as f64 - cy).powi(2) <= r * r {
                return v;
            }
        }
        0.5
    })
}
