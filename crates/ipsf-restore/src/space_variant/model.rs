//! The windowed forward model `y = sum_k h_k * (w_k . x)` and its adjoint
//! on FFT patches (see the module docs of [`super`]).

use std::sync::Mutex;

use ipsf_core::Plane;
use ipsf_core::fft::{Crop, Fft2, Real, Spectrum, fast_size, transfer_function};
use rayon::prelude::*;

use super::field::KernelField;
use crate::boundary::{Boundary, Geometry};
use crate::kernel::Kernel;
use crate::operator::{BlurOperator, FourierSolve};
use crate::stats::mean;

/// The hat windows of one axis: `g` centres spaced `n / g` apart.
#[derive(Clone, Copy, Debug)]
pub(super) struct AxisWindows {
    c0: f64,
    step: f64,
    g: usize,
}

impl AxisWindows {
    pub(super) fn new(n: usize, g: usize) -> Self {
        let step = n as f64 / g as f64;
        AxisWindows {
            c0: 0.5 * step - 0.5,
            step,
            g,
        }
    }

    /// Weight of window `k` at coordinate `t` (pixels, frame coordinates):
    /// linear between neighbouring centres, constant beyond the outer ones.
    pub(super) fn weight(&self, k: usize, t: f64) -> f64 {
        if self.g == 1 {
            return 1.0;
        }
        let f = ((t - self.c0) / self.step).clamp(0.0, (self.g - 1) as f64);
        let i = (f.floor() as usize).min(self.g - 2);
        let frac = f - i as f64;
        if k == i {
            1.0 - frac
        } else if k == i + 1 {
            frac
        } else {
            0.0
        }
    }

    /// The weights of window `k` over padded indices `0..padded` whose frame
    /// coordinate is `p - off`, restricted to the support: `(start, weights)`.
    pub(super) fn support(&self, k: usize, padded: usize, off: usize) -> (usize, Vec<f64>) {
        let w: Vec<f64> = (0..padded)
            .map(|p| self.weight(k, p as f64 - off as f64))
            .collect();
        let start = w.iter().position(|&v| v > 0.0).unwrap_or(0);
        let end = w.iter().rposition(|&v| v > 0.0).map_or(start, |e| e + 1);
        (start, w[start..end].to_vec())
    }
}

impl KernelField {
    /// The window weight `w_k` of cell `(row, col)` at pixel `(y, x)` (see
    /// the module docs of [`super`]); the weights of all cells sum to 1 at every pixel.
    pub fn window(&self, row: usize, col: usize, y_px: f64, x_px: f64) -> f64 {
        let ay = AxisWindows::new(self.frame.0, self.grid.0);
        let ax = AxisWindows::new(self.frame.1, self.grid.1);
        ay.weight(row, y_px) * ax.weight(col, x_px)
    }
}

/// One window's FFT patch: its support on the padded grid, its weights, and
/// its kernel's transfer function on the patch.
struct Patch<T: Real> {
    y0: usize,
    x0: usize,
    wy: Vec<T>,
    wx: Vec<T>,
    fft: Fft2<T>,
    tf: Spectrum<T>,
}

impl<T: Real> Patch<T> {
    fn ylen(&self) -> usize {
        self.wy.len()
    }
    fn xlen(&self) -> usize {
        self.wx.len()
    }
}

/// The windowed space-variant blur `A x = sum_k h_k * (w_k . x)` and its
/// adjoint on the padded FFT grid of a frame (see the module docs).
///
/// `T` is the working precision (`f32` by default).
pub struct SpaceVariantBlur<T: Real = f32> {
    pub(super) geom: Geometry,
    radius: usize,
    patches: Vec<Patch<T>>,
    /// The mean kernel's Fourier solve on the padded grid (`mean_k |H_k|^2`),
    /// the conjugate-gradient preconditioner.
    fourier: FourierSolve<T>,
    /// Every cell has the same kernel: the blur is shift-invariant and the
    /// Fourier solve exact.
    uniform: bool,
    /// Padded-grid accumulators of [`SpaceVariantBlur::accumulate`]'s
    /// threads, kept between applications.
    scratch: Mutex<Vec<Vec<T>>>,
}

impl<T: Real> SpaceVariantBlur<T> {
    /// Plans the model of `field` on the padded grid of `boundary`
    /// ([`Geometry`] of the shift-invariant deconvolver) with at least
    /// `min_gap` pixels of padding per axis.
    pub fn new(field: &KernelField, boundary: Boundary, min_gap: usize) -> Self {
        let (h, w) = field.frame;
        let r = field.radius();
        let geom = Geometry::new(h, w, r, boundary, min_gap);
        let (ph, pw) = (geom.y.padded, geom.x.padded);
        let ay = AxisWindows::new(h, field.grid.0);
        let ax = AxisWindows::new(w, field.grid.1);
        let ys: Vec<_> = (0..field.grid.0)
            .map(|i| ay.support(i, ph, geom.y.off))
            .collect();
        let xs: Vec<_> = (0..field.grid.1)
            .map(|j| ax.support(j, pw, geom.x.off))
            .collect();
        let cells: Vec<(usize, usize)> = (0..field.grid.0)
            .flat_map(|i| (0..field.grid.1).map(move |j| (i, j)))
            .collect();
        let patches = cells
            .par_iter()
            .map(|&(i, j)| {
                let (y0, wy) = &ys[i];
                let (x0, wx) = &xs[j];
                let fft = Fft2::new(fast_size(wy.len() + 2 * r), fast_size(wx.len() + 2 * r));
                let tf = transfer_function(&fft, field.kernel(i, j).array().view());
                Patch {
                    y0: *y0,
                    x0: *x0,
                    wy: wy.iter().map(|&v| T::of64(v)).collect(),
                    wx: wx.iter().map(|&v| T::of64(v)).collect(),
                    fft,
                    tf,
                }
            })
            .collect();
        let fourier = mean_power_solve(field, ph, pw);
        let first = &field.kernels()[0];
        let uniform = field.kernels().iter().all(|k| k == first);
        SpaceVariantBlur {
            geom,
            radius: r,
            patches,
            fourier,
            uniform,
            scratch: Mutex::new(Vec::new()),
        }
    }

    /// Padded grid shape `(height, width)`: the length of the slices
    /// [`SpaceVariantBlur::apply`] and [`SpaceVariantBlur::adjoint`] take.
    pub fn padded_shape(&self) -> (usize, usize) {
        (self.geom.y.padded, self.geom.x.padded)
    }

    /// Offset `(row, col)` of the frame's first pixel in the padded grid.
    pub fn frame_offset(&self) -> (usize, usize) {
        (self.geom.y.off, self.geom.x.off)
    }

    fn check(&self, a: &[T], b: &[T]) {
        let (ph, pw) = self.padded_shape();
        assert!(
            a.len() == ph * pw && b.len() == ph * pw,
            "arrays must have the padded grid's size"
        );
    }

    /// `out = sum_k f(k)`: runs `f(patch, acc)`, which adds patch `k`'s
    /// contribution into the padded-grid accumulator `acc`, for every patch,
    /// the patches split into [`PATCH_RUNS`] contiguous runs that run
    /// concurrently, each into its own accumulator (the first into `out`),
    /// summed at the end in a fixed order: the result does not depend on
    /// scheduling or on the number of threads.
    fn accumulate(&self, out: &mut [T], f: impl Fn(&Patch<T>, &mut [T]) + Sync) {
        let n = out.len();
        let runs = PATCH_RUNS.clamp(1, self.patches.len().max(1));
        let per = self.patches.len().div_ceil(runs).max(1);
        let mut chunks = self.patches.chunks(per);
        let first = chunks.next().unwrap_or(&[]);
        let rest: Vec<&[Patch<T>]> = chunks.collect();
        let mut spare = {
            let mut pool = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
            let mut v: Vec<Vec<T>> = Vec::with_capacity(rest.len());
            for _ in 0..rest.len() {
                v.push(pool.pop().unwrap_or_else(|| vec![T::zero(); n]));
            }
            v
        };
        let run = |ps: &[Patch<T>], acc: &mut [T]| {
            acc.iter_mut().for_each(|v| *v = T::zero());
            for p in ps {
                f(p, acc);
            }
        };
        rayon::scope(|sc| {
            for (ps, acc) in rest.iter().zip(spare.iter_mut()) {
                let run = &run;
                sc.spawn(move |_| run(ps, acc));
            }
            run(first, out);
        });
        for acc in &spare {
            out.par_iter_mut()
                .zip(acc.par_iter())
                .for_each(|(o, &a)| *o += a);
        }
        let mut pool = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
        pool.append(&mut spare);
    }

    /// `out = A x` on the padded grid (row-major slices of
    /// [`SpaceVariantBlur::padded_shape`]), circular on that grid.
    ///
    /// # Panics
    /// If a slice has another length.
    pub fn apply(&self, x: &[T], out: &mut [T]) {
        self.check(x, out);
        let (ph, pw) = self.padded_shape();
        let r = self.radius;
        self.accumulate(out, |p, acc| {
            let (qh, qw) = (p.fft.height(), p.fft.width());
            let (ylen, xlen) = (p.ylen(), p.xlen());
            let mut spec = p.fft.scratch();
            let mut buf = vec![T::zero(); qh * qw];
            p.fft.filter(
                |m, row| {
                    row.fill(T::zero());
                    if m < ylen {
                        let src = &x[(p.y0 + m) * pw + p.x0..(p.y0 + m) * pw + p.x0 + xlen];
                        let a = p.wy[m];
                        for ((d, &s), &b) in row[..xlen].iter_mut().zip(src).zip(&p.wx) {
                            *d = a * b * s;
                        }
                    }
                },
                |j0, data| mul_block(&p.tf, j0, data, false),
                &mut spec,
                Crop {
                    row0: 0,
                    col0: 0,
                    width: qw,
                },
                &mut buf,
                |v| v,
            );
            p.fft.recycle(spec);
            // The linear convolution of the support, offsets [-r, len + r)
            // per axis, added back onto the grid with wrap-around.
            let cols = wrap_runs(p.x0, xlen, r, pw, qw);
            for run in wrap_runs(p.y0, ylen, r, ph, qh) {
                for k in 0..run.len {
                    let (g, m) = (run.grid + k, run.patch + k);
                    let prow = &buf[m * qw..(m + 1) * qw];
                    let orow = &mut acc[g * pw..(g + 1) * pw];
                    for c in &cols {
                        let o = &mut orow[c.grid..c.grid + c.len];
                        for (d, &v) in o.iter_mut().zip(&prow[c.patch..c.patch + c.len]) {
                            *d += v;
                        }
                    }
                }
            }
        });
    }

    /// `out = A^T y = sum_k w_k . (h_k (x) y)`, the adjoint of
    /// [`SpaceVariantBlur::apply`].
    ///
    /// # Panics
    /// If a slice has another length.
    pub fn adjoint(&self, y: &[T], out: &mut [T]) {
        self.check(y, out);
        let (ph, pw) = self.padded_shape();
        let r = self.radius;
        self.accumulate(out, |p, acc| {
            let (qh, qw) = (p.fft.height(), p.fft.width());
            let (ylen, xlen) = (p.ylen(), p.xlen());
            // Patch row o mod qh <- grid row (y0 + o) mod ph for offsets o
            // in [-r, ylen + r); the patch's other rows zero. Columns
            // likewise.
            let mut src_rows = vec![None; qh];
            for run in wrap_runs(p.y0, ylen, r, ph, qh) {
                for k in 0..run.len {
                    src_rows[run.patch + k] = Some(run.grid + k);
                }
            }
            let cols = wrap_runs(p.x0, xlen, r, pw, qw);
            let mut spec = p.fft.scratch();
            let mut buf = vec![T::zero(); ylen * xlen];
            p.fft.filter(
                |m, row| {
                    row.fill(T::zero());
                    if let Some(g) = src_rows[m] {
                        let yrow = &y[g * pw..(g + 1) * pw];
                        for c in &cols {
                            row[c.patch..c.patch + c.len]
                                .copy_from_slice(&yrow[c.grid..c.grid + c.len]);
                        }
                    }
                },
                |j0, data| mul_block(&p.tf, j0, data, true),
                &mut spec,
                Crop {
                    row0: 0,
                    col0: 0,
                    width: xlen,
                },
                &mut buf,
                |v| v,
            );
            p.fft.recycle(spec);
            for ((m, brow), &a) in buf.chunks_exact(xlen).enumerate().zip(&p.wy) {
                let g = (p.y0 + m) * pw + p.x0;
                for ((d, &b), &wx) in acc[g..g + xlen].iter_mut().zip(brow).zip(&p.wx) {
                    *d += a * wx * b;
                }
            }
        });
    }

    /// Blurs a frame: pads it (mirror and fade into its mean; nothing for
    /// [`Boundary::Periodic`]), applies `A` and crops.
    ///
    /// # Panics
    /// If `plane` is not of the field's frame shape.
    pub fn blur(&self, plane: &Plane) -> Plane {
        assert_eq!(
            plane.dim(),
            (self.geom.y.n, self.geom.x.n),
            "plane shape differs from the frame"
        );
        let x = self.geom.pad(plane, mean(plane) as f32);
        let mut y = vec![T::zero(); x.len()];
        self.apply(&x, &mut y);
        self.geom.crop(&y)
    }
}

impl<T: Real> BlurOperator<T> for SpaceVariantBlur<T> {
    fn geometry(&self) -> &Geometry {
        &self.geom
    }

    fn forward(&self, x: &[T], out: &mut [T]) {
        self.apply(x, out);
    }

    fn adjoint(&self, y: &[T], out: &mut [T]) {
        SpaceVariantBlur::adjoint(self, y, out);
    }

    fn fourier(&self) -> &FourierSolve<T> {
        &self.fourier
    }

    fn is_shift_invariant(&self) -> bool {
        self.uniform
    }
}

/// The Fourier solve with `mean_k |H_k|^2` over the field's cells on the
/// `ph x pw` grid: for a constant field the exact solve of its one kernel.
///
/// `mean_k |H_k|^2` is the transform of the mean autocorrelation
/// `mean_k h_k (x) h_k` (Wiener-Khinchin), which is formed on a small grid
/// (each distinct kernel transformed once there, `|H_k|^2` averaged and
/// transformed back) and transformed once on the padded grid: one
/// padded-grid transform instead of one per distinct kernel. The
/// autocorrelation is symmetric, so its transform is real; rounding's
/// imaginary residue is dropped and negative rounding clamped to 0.
fn mean_power_solve<T: Real>(field: &KernelField, ph: usize, pw: usize) -> FourierSolve<T> {
    let mut distinct: Vec<(&Kernel, usize)> = Vec::new();
    for k in field.kernels() {
        match distinct.iter_mut().find(|(d, _)| *d == k) {
            Some((_, c)) => *c += 1,
            None => distinct.push((k, 1)),
        }
    }
    let n = distinct.iter().map(|(k, _)| k.side()).max().unwrap_or(1);
    // The autocorrelation of an n x n kernel spans 2 n - 1 per axis: a grid
    // of at least that size holds it without wrapping.
    let m = fast_size(2 * n - 1);
    let small = Fft2::<f64>::new(m, m);
    let total = field.kernels().len() as f64;
    let powers: Vec<Vec<f64>> = distinct
        .par_iter()
        .map(|&(k, count)| {
            let tf = transfer_function(&small, k.array().view());
            let wgt = count as f64 / total;
            tf.as_slice().iter().map(|c| wgt * c.norm_sqr()).collect()
        })
        .collect();
    let mut spec = small.spectrum();
    for p in &powers {
        for (d, &v) in spec.as_mut_slice().iter_mut().zip(p) {
            d.re += v;
        }
    }
    let mut auto = vec![0.0; m * m];
    small.inverse(&mut spec, &mut auto);
    // Centred (2 n - 1) x (2 n - 1) array: lag (di, dj) at (n - 1 + di, n - 1 + dj).
    let side = 2 * n - 1;
    let c = n as i64 - 1;
    let centred = ndarray::Array2::from_shape_fn((side, side), |(i, j)| {
        let di = (i as i64 - c).rem_euclid(m as i64) as usize;
        let dj = (j as i64 - c).rem_euclid(m as i64) as usize;
        auto[di * m + dj]
    });
    let fft = Fft2::<T>::new(ph, pw);
    let tf = transfer_function(&fft, centred.view());
    let h2 = tf
        .as_slice()
        .par_iter()
        .map(|c| c.re.max(T::zero()))
        .collect();
    FourierSolve::new(fft, h2)
}

/// Concurrent runs of patches in [`SpaceVariantBlur::accumulate`]. Each
/// patch's transforms are small (a few hundred pixels a side), so the
/// transforms' own row and column parallelism leaves cores idle; two runs
/// of patches keep two cores busy (the forward model and its adjoint in
/// half the time on two cores: 1024^2, 8 x 8 cells of 29 x 29 px kernels,
/// the whole default deblur 3.9 to 4.2 s against 10.2 s with ten
/// conjugate-gradient steps in every x-step), and each further run
/// costs a padded-grid accumulator. A constant, so that the sum's order,
/// hence its rounding, is the same on every machine.
const PATCH_RUNS: usize = 2;

/// A run of consecutive indices shared by the padded grid and a patch:
/// grid `grid + k` is patch `patch + k` for `k < len`.
#[derive(Clone, Copy, Debug)]
struct WrapRun {
    grid: usize,
    patch: usize,
    len: usize,
}

/// How a patch's linear convolution of a support `[s0, s0 + len)` with
/// reach `r` lies on a grid of `n` (wrapping around) and on a patch of
/// `q >= len + 2 r` (wrapping around): offset `o` in `[-r, len + r)` is grid
/// index `(s0 + o) mod n` and patch index `o mod q`, cut into runs where
/// neither wraps. The same runs add the forward model's patches back onto
/// the grid and gather the adjoint's patches from it.
fn wrap_runs(s0: usize, len: usize, r: usize, n: usize, q: usize) -> Vec<WrapRun> {
    let mut runs = Vec::new();
    let (mut o, end) = (-(r as i64), (len + r) as i64);
    while o < end {
        let grid = (s0 as i64 + o).rem_euclid(n as i64) as usize;
        let patch = o.rem_euclid(q as i64) as usize;
        let len = ((end - o) as usize).min(n - grid).min(q - patch);
        runs.push(WrapRun { grid, patch, len });
        o += len as i64;
    }
    runs
}

/// Multiplies a block of spectrum columns by the transfer function (or its
/// conjugate: correlation, the adjoint).
fn mul_block<T: Real>(
    tf: &Spectrum<T>,
    j0: usize,
    data: &mut [ipsf_core::fft::Complex<T>],
    conj: bool,
) {
    let h = tf.height();
    let hb = &tf.as_slice()[j0 * h..j0 * h + data.len()];
    for (d, &k) in data.iter_mut().zip(hb) {
        *d *= if conj { k.conj() } else { k };
    }
}
