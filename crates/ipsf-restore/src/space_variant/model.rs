//! The windowed forward model `y = sum_k h_k * (w_k . x)` and its adjoint
//! on FFT patches (see the module docs of [`super`]).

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

/// The patch rows (or columns) that land on grid index `g` when a linear
/// convolution result of a support `[s0, s0 + len)` with reach `r` is added
/// back with wrap-around onto a grid of `n` (patch length `p >= len + 2 r`).
/// Offsets `o` in `[-r, len + r)` map to grid `(s0 + o) mod n` and to patch
/// index `o mod p`.
fn patch_indices(
    g: usize,
    s0: usize,
    len: usize,
    r: usize,
    n: usize,
    p: usize,
    out: &mut Vec<usize>,
) {
    out.clear();
    let span = len + 2 * r;
    // o + r ranges over [0, span); (s0 - r + o + r) mod n == g.
    let mut q = (g as i64 - (s0 as i64 - r as i64)).rem_euclid(n as i64) as usize;
    while q < span {
        let o = q as i64 - r as i64;
        out.push(o.rem_euclid(p as i64) as usize);
        q += n;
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

    /// `out = A x` on the padded grid (row-major slices of
    /// [`SpaceVariantBlur::padded_shape`]), circular on that grid.
    ///
    /// # Panics
    /// If a slice has another length.
    pub fn apply(&self, x: &[T], out: &mut [T]) {
        self.check(x, out);
        let (ph, pw) = self.padded_shape();
        let r = self.radius;
        out.par_iter_mut().for_each(|v| *v = T::zero());
        for p in &self.patches {
            let (qh, qw) = (p.fft.height(), p.fft.width());
            let (ylen, xlen) = (p.ylen(), p.xlen());
            let mut spec = p.fft.spectrum();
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
            let mut cols = Vec::new();
            let col_pairs = wrap_pairs(p.x0, xlen, r, pw, qw, &mut cols);
            out.par_chunks_mut(pw)
                .enumerate()
                .for_each_init(Vec::new, |rows, (g, orow)| {
                    patch_indices(g, p.y0, ylen, r, ph, qh, rows);
                    for &m in rows.iter() {
                        let prow = &buf[m * qw..(m + 1) * qw];
                        for &(gc, pc) in &col_pairs {
                            orow[gc] += prow[pc];
                        }
                    }
                });
        }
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
        out.par_iter_mut().for_each(|v| *v = T::zero());
        for p in &self.patches {
            let (qh, qw) = (p.fft.height(), p.fft.width());
            let (ylen, xlen) = (p.ylen(), p.xlen());
            // Patch row m <- grid row (y0 + o) mod ph for o = m (m < ylen + r)
            // or o = m - qh (m >= qh - r); others zero.
            let src_row = |m: usize| -> Option<usize> {
                let o = if m < ylen + r {
                    m as i64
                } else if m >= qh - r {
                    m as i64 - qh as i64
                } else {
                    return None;
                };
                Some((p.y0 as i64 + o).rem_euclid(ph as i64) as usize)
            };
            let src_cols: Vec<Option<usize>> = (0..qw)
                .map(|n| {
                    let o = if n < xlen + r {
                        n as i64
                    } else if n >= qw - r {
                        n as i64 - qw as i64
                    } else {
                        return None;
                    };
                    Some((p.x0 as i64 + o).rem_euclid(pw as i64) as usize)
                })
                .collect();
            let mut spec = p.fft.spectrum();
            let mut buf = vec![T::zero(); ylen * xlen];
            p.fft.filter(
                |m, row| match src_row(m) {
                    None => row.fill(T::zero()),
                    Some(g) => {
                        let yrow = &y[g * pw..(g + 1) * pw];
                        for (d, c) in row.iter_mut().zip(&src_cols) {
                            *d = c.map_or(T::zero(), |c| yrow[c]);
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
            out[p.y0 * pw..(p.y0 + ylen) * pw]
                .par_chunks_mut(pw)
                .zip(buf.par_chunks(xlen))
                .zip(&p.wy)
                .for_each(|((orow, brow), &a)| {
                    for ((d, &b), &wx) in orow[p.x0..p.x0 + xlen].iter_mut().zip(brow).zip(&p.wx) {
                        *d += a * wx * b;
                    }
                });
        }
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
/// `ph x pw` grid (each distinct kernel transformed once): for a constant
/// field the exact solve of its one kernel.
fn mean_power_solve<T: Real>(field: &KernelField, ph: usize, pw: usize) -> FourierSolve<T> {
    let fft = Fft2::<T>::new(ph, pw);
    let mut h2 = vec![T::zero(); ph * fft.half_width()];
    let mut distinct: Vec<(&Kernel, usize)> = Vec::new();
    for k in field.kernels() {
        match distinct.iter_mut().find(|(d, _)| *d == k) {
            Some((_, c)) => *c += 1,
            None => distinct.push((k, 1)),
        }
    }
    let total = field.kernels().len() as f64;
    for (k, count) in distinct {
        let tf = transfer_function(&fft, k.array().view());
        let wgt = T::of64(count as f64 / total);
        h2.par_iter_mut()
            .zip(tf.as_slice().par_iter())
            .for_each(|(a, c)| *a += wgt * c.norm_sqr());
    }
    FourierSolve::new(fft, h2)
}

/// `(grid column, patch column)` pairs for adding a patch's linear
/// convolution result back onto the grid with wrap-around (see
/// [`patch_indices`]).
fn wrap_pairs(
    x0: usize,
    len: usize,
    r: usize,
    n: usize,
    p: usize,
    out: &mut Vec<(usize, usize)>,
) -> Vec<(usize, usize)> {
    out.clear();
    for o in -(r as i64)..(len + r) as i64 {
        let g = (x0 as i64 + o).rem_euclid(n as i64) as usize;
        out.push((g, o.rem_euclid(p as i64) as usize));
    }
    std::mem::take(out)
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
