//! Space-variant deblurring: a field of kernels over the frame, the windowed
//! forward model and its adjoint, and deconvolution with it.
//!
//! # Forward model
//!
//! Nagy and O'Leary 1998 ("Restoring images degraded by spatially variant
//! blur", SIAM J. Sci. Comput. 19(4)) and Hirsch, Sra, Schoelkopf and
//! Harmeling 2010 ("Efficient filter flow for space-variant multiframe
//! blind deconvolution", CVPR):
//!
//! `y = A x = sum_k h_k * (w_k . x)`
//!
//! with `h_k` the kernel of grid cell `k` ([`KernelField`]) and `w_k` a
//! window: the product of one-dimensional hat functions that fall linearly
//! from 1 at cell `k`'s centre to 0 at its neighbours' centres and stay
//! constant beyond the outermost centres. The windows are a partition of
//! unity (`sum_k w_k = 1` at every pixel), so a field of identical kernels
//! is exactly the shift-invariant blur, and the blur varies bilinearly
//! between the grid centres.
//!
//! # Computation
//!
//! Everything runs on the padded grid of the shift-invariant deconvolver
//! (the same [`Boundary`] geometry, circular on that grid). Each window's
//! product `w_k . x` is nonzero only on the window's support (two grid cells
//! per axis), so it is convolved on its own FFT patch (support plus the
//! kernel radius on each side, [`fast_size`]) and the patch is added back
//! into the grid with wrap-around: the "efficient filter flow" of Hirsch et
//! al. The adjoint `A^T y = sum_k w_k . (h_k (x) y)` (correlation) gathers
//! the same patches. Per application: one forward and one inverse FFT per
//! window patch.
//!
//! # Deconvolution
//!
//! - [`Method::Wiener`]: the regularised least-squares solution
//!   `(A^T A + NSR) x = A^T y` of the full model by preconditioned conjugate
//!   gradients (for a constant field, the shift-invariant Wiener filter).
//!   [`SpaceVariantDeconvolver::run_wiener_blend`] is the faster piecewise
//!   alternative: each window's kernel deconvolves a crop of the frame
//!   around that window and the results are blended with the windows,
//!   `x = sum_k w_k . x_k` (it seams where the kernels change fast).
//! - [`Method::HyperLaplacian`] and [`Method::Tv`]: the half-quadratic
//!   splitting of [`crate::sparse`] (Krishnan and Fergus 2009) on the full
//!   space-variant model; the x-step `(A^T A + (beta/lambda) D^T D) x =
//!   A^T y + (beta/lambda) D^T w` is solved by preconditioned conjugate
//!   gradients, the preconditioner being the shift-invariant solve with the
//!   mean of the kernels' `|H_k|^2`. For a constant field it is exact, so one
//!   step gives the shift-invariant x-step and the result equals
//!   [`crate::Deconvolver`]'s. Pixels beyond the frame are re-predicted as
//!   `A x` after each x-step, as in the invariant method.
//! - [`Method::RichardsonLucy`]: `x <- x . A^T (y / A x)` (`A^T 1 = 1`
//!   because the windows sum to 1 and each kernel to 1).

use std::sync::{Arc, Mutex};

use ipsf_core::fft::{Crop, Fft2, Real, Spectrum, fast_size, transfer_function};
use ipsf_core::{Error, Image, Plane, Result};
use ndarray::{Array2, s};
use rayon::prelude::*;

use crate::boundary::{Boundary, Geometry, pad_widths};
use crate::deconv::{Deconvolver, RunOptions};
use crate::kernel::Kernel;
use crate::method::{Method, Solver};
use crate::nsr::Nsr;
use crate::reach::solver_reach;
use crate::sparse::{Shrink, SparseParams};
use crate::stats::mean;

/// Kernels on a regular `rows x cols` grid of cells over a frame: cell
/// `(i, j)` covers `[i H / rows, (i+1) H / rows) x [j W / cols, (j+1) W /
/// cols)` and its kernel holds at the cell's centre
/// ([`KernelField::centre_px`]). All kernels are validated [`Kernel`]s of
/// one odd size.
#[derive(Clone, Debug, PartialEq)]
pub struct KernelField {
    frame: (usize, usize),
    grid: (usize, usize),
    kernels: Vec<Kernel>,
}

impl KernelField {
    /// A field over a `frame = (height, width)` image with `grid = (rows,
    /// cols)` cells and their kernels in row-major order.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `kernel field`: an empty grid or one with
    /// more cells than pixels along an axis, a kernel count other than
    /// `rows cols`, a kernel that is not a valid [`Kernel`] (odd, square,
    /// non-negative, summing to 1) or whose size differs from cell `(0, 0)`'s,
    /// or kernels larger than the frame. The message names the grid cell.
    pub fn new(
        frame: (usize, usize),
        grid: (usize, usize),
        kernels: Vec<Array2<f64>>,
    ) -> Result<Self> {
        let bad = |m: String| Err(Error::invalid("kernel field", m));
        let (rows, cols) = grid;
        if rows == 0 || cols == 0 || rows > frame.0 || cols > frame.1 {
            return bad(format!(
                "grid of {rows} x {cols} cells does not fit a {} x {} frame",
                frame.0, frame.1
            ));
        }
        if kernels.len() != rows * cols {
            return bad(format!(
                "{rows} x {cols} grid needs {} kernels, got {}",
                rows * cols,
                kernels.len()
            ));
        }
        let mut out = Vec::with_capacity(kernels.len());
        for (n, array) in kernels.into_iter().enumerate() {
            let (i, j) = (n / cols, n % cols);
            let k = match Kernel::new(array) {
                Ok(k) => k,
                Err(e) => return bad(format!("cell (row {i}, column {j}): {e}")),
            };
            if let Some(first) = out.first().map(|k: &Kernel| k.side()) {
                if k.side() != first {
                    return bad(format!(
                        "cell (row {i}, column {j}): kernel is {s} x {s}, cell (row 0, column 0)'s is \
                         {first} x {first}; all kernels must have one size",
                        s = k.side()
                    ));
                }
            }
            if let Err(e) = k.check_fits(frame) {
                return bad(format!("cell (row {i}, column {j}): {e}"));
            }
            out.push(k);
        }
        Ok(KernelField {
            frame,
            grid,
            kernels: out,
        })
    }

    /// A field whose kernel at each cell is `kernel_at(y_px, x_px)`, the
    /// position being the cell's centre ([`KernelField::centre_px`]).
    ///
    /// # Errors
    /// The first error of `kernel_at`, or as [`KernelField::new`].
    pub fn from_fn(
        frame: (usize, usize),
        grid: (usize, usize),
        mut kernel_at: impl FnMut(f64, f64) -> Result<Array2<f64>>,
    ) -> Result<Self> {
        let mut kernels = Vec::with_capacity(grid.0 * grid.1);
        for i in 0..grid.0 {
            for j in 0..grid.1 {
                let (y, x) = centre(frame, grid, i, j);
                kernels.push(kernel_at(y, x)?);
            }
        }
        KernelField::new(frame, grid, kernels)
    }

    /// The field with `kernel` in every cell (the shift-invariant blur).
    ///
    /// # Errors
    /// As [`KernelField::new`].
    pub fn constant(frame: (usize, usize), grid: (usize, usize), kernel: &Kernel) -> Result<Self> {
        KernelField::new(frame, grid, vec![kernel.array().clone(); grid.0 * grid.1])
    }

    /// The frame `(height, width)` in pixels.
    pub fn frame(&self) -> (usize, usize) {
        self.frame
    }

    /// The grid `(rows, cols)`.
    pub fn grid(&self) -> (usize, usize) {
        self.grid
    }

    /// The kernel of cell `(row, col)`.
    ///
    /// # Panics
    /// If the cell is outside the grid.
    pub fn kernel(&self, row: usize, col: usize) -> &Kernel {
        assert!(
            row < self.grid.0 && col < self.grid.1,
            "cell outside the grid"
        );
        &self.kernels[row * self.grid.1 + col]
    }

    /// All kernels, row-major over the grid.
    pub fn kernels(&self) -> &[Kernel] {
        &self.kernels
    }

    /// The kernels' radius `N / 2` in pixels.
    pub fn radius(&self) -> usize {
        self.kernels[0].radius()
    }

    /// The centre `(y_px, x_px)` of cell `(row, col)` in pixel coordinates
    /// (pixel centres at integers): `y = (row + 1/2) H / rows - 1/2`.
    pub fn centre_px(&self, row: usize, col: usize) -> (f64, f64) {
        centre(self.frame, self.grid, row, col)
    }

    /// [`KernelField::centre_px`] of cell `(row, col)` of a `grid` over
    /// `frame`, before the field exists (to compute its kernels).
    pub fn cell_centre_px(
        frame: (usize, usize),
        grid: (usize, usize),
        row: usize,
        col: usize,
    ) -> (f64, f64) {
        centre(frame, grid, row, col)
    }

    /// The window weight `w_k` of cell `(row, col)` at pixel `(y, x)` (see
    /// the module docs); the weights of all cells sum to 1 at every pixel.
    pub fn window(&self, row: usize, col: usize, y_px: f64, x_px: f64) -> f64 {
        let ay = AxisWindows::new(self.frame.0, self.grid.0);
        let ax = AxisWindows::new(self.frame.1, self.grid.1);
        ay.weight(row, y_px) * ax.weight(col, x_px)
    }

    /// Whether every cell has the same kernel.
    pub fn is_constant(&self) -> bool {
        self.kernels.iter().all(|k| k == &self.kernels[0])
    }

    /// The kernel with the largest second moment about its centre (the
    /// widest blur): its filter reach bounds the others' in practice, and
    /// sets the padding and crop margins.
    fn widest(&self) -> &Kernel {
        let moment = |k: &Kernel| {
            let c = k.radius() as f64;
            k.array()
                .indexed_iter()
                .map(|((i, j), &v)| v * ((i as f64 - c).powi(2) + (j as f64 - c).powi(2)))
                .sum::<f64>()
        };
        self.kernels
            .iter()
            .max_by(|a, b| moment(a).total_cmp(&moment(b)))
            .expect("a field has at least one kernel")
    }
}

fn centre(frame: (usize, usize), grid: (usize, usize), i: usize, j: usize) -> (f64, f64) {
    let c = |k: usize, n: usize, g: usize| (k as f64 + 0.5) * n as f64 / g as f64 - 0.5;
    (c(i, frame.0, grid.0), c(j, frame.1, grid.1))
}

/// The hat windows of one axis: `g` centres spaced `n / g` apart.
#[derive(Clone, Copy, Debug)]
struct AxisWindows {
    c0: f64,
    step: f64,
    g: usize,
}

impl AxisWindows {
    fn new(n: usize, g: usize) -> Self {
        let step = n as f64 / g as f64;
        AxisWindows {
            c0: 0.5 * step - 0.5,
            step,
            g,
        }
    }

    /// Weight of window `k` at coordinate `t` (pixels, frame coordinates):
    /// linear between neighbouring centres, constant beyond the outer ones.
    fn weight(&self, k: usize, t: f64) -> f64 {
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
    fn support(&self, k: usize, padded: usize, off: usize) -> (usize, Vec<f64>) {
        let w: Vec<f64> = (0..padded)
            .map(|p| self.weight(k, p as f64 - off as f64))
            .collect();
        let start = w.iter().position(|&v| v > 0.0).unwrap_or(0);
        let end = w.iter().rposition(|&v| v > 0.0).map_or(start, |e| e + 1);
        (start, w[start..end].to_vec())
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
    geom: Geometry,
    radius: usize,
    patches: Vec<Patch<T>>,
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
        SpaceVariantBlur {
            geom,
            radius: r,
            patches,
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

    /// The frame `plane` extended to the padded grid (mirror and fade into
    /// `fill`, as the shift-invariant deconvolver pads).
    fn pad(&self, plane: &Plane, fill: f32) -> Vec<T> {
        let data = plane.as_standard_layout();
        let data = data.as_slice().expect("standard layout");
        let (ph, pw) = self.padded_shape();
        let mut out = vec![T::zero(); ph * pw];
        out.par_chunks_mut(pw)
            .enumerate()
            .for_each(|(q, row)| self.geom.fill_row(data, fill, q, row));
        out
    }

    /// Data weights on the padded grid: `weights` (clamped to `[0, 1]`)
    /// inside the frame, 0 beyond it.
    fn padded_weights(&self, weights: &Plane) -> Vec<T> {
        let (ph, pw) = self.padded_shape();
        let (oy, ox, h, w) = (
            self.geom.y.off,
            self.geom.x.off,
            self.geom.y.n,
            self.geom.x.n,
        );
        let mut m = vec![T::zero(); ph * pw];
        m.par_chunks_mut(pw).enumerate().for_each(|(i, row)| {
            if i < oy || i >= oy + h {
                return;
            }
            for j in 0..w {
                row[ox + j] = T::of32(weights[[i - oy, j]].clamp(0.0, 1.0));
            }
        });
        m
    }

    fn crop(&self, padded: &[T]) -> Plane {
        let (h, w) = (self.geom.y.n, self.geom.x.n);
        let (oy, ox, pw) = (self.geom.y.off, self.geom.x.off, self.geom.x.padded);
        Array2::from_shape_fn((h, w), |(i, j)| padded[(i + oy) * pw + j + ox].to_f32())
    }

    /// Blurs a frame: pads it (mirror and fade into its mean; nothing for
    /// [`Boundary::Circular`]), applies `A` and crops.
    ///
    /// # Panics
    /// If `plane` is not of the field's frame shape.
    pub fn blur(&self, plane: &Plane) -> Plane {
        assert_eq!(
            plane.dim(),
            (self.geom.y.n, self.geom.x.n),
            "plane shape differs from the frame"
        );
        let x = self.pad(plane, mean(plane) as f32);
        let mut y = vec![T::zero(); x.len()];
        self.apply(&x, &mut y);
        self.crop(&y)
    }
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
    data: &mut [rustfft::num_complex::Complex<T>],
    conj: bool,
) {
    let h = tf.height();
    let hb = &tf.as_slice()[j0 * h..j0 * h + data.len()];
    for (d, &k) in data.iter_mut().zip(hb) {
        *d *= if conj { k.conj() } else { k };
    }
}

/// Deconvolution with a [`KernelField`] (see the module docs for the
/// methods). Plans one field and boundary; the padded model is built per
/// padding gap and reused.
///
/// `T` is the working precision of the FFTs (`f32` by default).
pub struct SpaceVariantDeconvolver<T: Real = f32> {
    field: KernelField,
    boundary: Boundary,
    models: Mutex<Vec<(usize, Arc<SpaceVariantBlur<T>>)>>,
    /// Conjugate-gradient stopping rule: residual norm reduced by this
    /// factor. By default `1e-3`.
    pub cg_tolerance: f64,
    /// Most conjugate-gradient iterations per x-step. By default 10.
    pub cg_max_iterations: usize,
}

impl<T: Real> SpaceVariantDeconvolver<T> {
    /// Plans deconvolution by `field` with `boundary`.
    pub fn new(field: &KernelField, boundary: Boundary) -> Self {
        SpaceVariantDeconvolver {
            field: field.clone(),
            boundary,
            models: Mutex::new(Vec::new()),
            cg_tolerance: 1e-3,
            cg_max_iterations: 10,
        }
    }

    /// The kernel field.
    pub fn field(&self) -> &KernelField {
        &self.field
    }

    /// The forward model with at least `gap` pixels of padding (planned once per gap).
    pub fn model(&self, gap: usize) -> Arc<SpaceVariantBlur<T>> {
        let mut models = self.models.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, m)) = models.iter().find(|(g, _)| *g == gap) {
            return m.clone();
        }
        let m = Arc::new(SpaceVariantBlur::new(&self.field, self.boundary, gap));
        models.push((gap, m.clone()));
        m
    }

    /// Blurs a frame with the field (padding of the mirror and fade alone).
    ///
    /// # Panics
    /// If `plane` is not of the field's frame shape.
    pub fn blur(&self, plane: &Plane) -> Plane {
        self.model(0).blur(plane)
    }

    /// The padding gap (as [`crate::Deconvolver`] uses it) for `solver`
    /// fixed on the widest kernel.
    fn gap(&self, solver: &Solver) -> usize {
        match self.boundary {
            Boundary::Circular => 0,
            Boundary::Reflect => {
                let (rp, fp) = pad_widths(self.field.radius());
                solver_reach(self.field.widest(), solver) + rp + fp
            }
        }
    }

    /// Deconvolves one channel with `method`; `progress(done, total)` is
    /// called as windows or iterations complete.
    ///
    /// # Errors
    /// [`Error::Invalid`] for out-of-range method parameters or a plane
    /// whose shape is not the field's frame.
    pub fn run(
        &self,
        plane: &Plane,
        method: &Method,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Plane> {
        self.run_with(plane, method, None, progress)
    }

    /// [`SpaceVariantDeconvolver::run`] with data weights on the frame, as
    /// [`crate::RunOptions::weights`] takes them (0: unknown pixel; the
    /// sparse prior only): the x-step's normal equations become
    /// `(A^T M A + kappa D^T D) x = A^T M y + kappa D^T w` with `M` the
    /// weights on the padded grid (0 beyond the frame, so the padded pixels
    /// are unknowns of the least-squares problem instead of re-predicted).
    ///
    /// # Errors
    /// As [`SpaceVariantDeconvolver::run`]; [`Error::Invalid`] naming
    /// `weights` for weights of another shape or with a method other than
    /// the sparse prior.
    pub fn run_with(
        &self,
        plane: &Plane,
        method: &Method,
        weights: Option<&Plane>,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Plane> {
        method.validate()?;
        crate::deconv::check_weights(method, weights, None, self.field.frame)?;
        if plane.dim() != self.field.frame {
            return Err(Error::invalid(
                "image",
                format!(
                    "is {} x {}, the kernel field covers {} x {}",
                    plane.nrows(),
                    plane.ncols(),
                    self.field.frame.0,
                    self.field.frame.1
                ),
            ));
        }
        let sigma = method.sigma_for(plane);
        let fill = mean(plane) as f32;
        let solver = method.solver(plane, self.field.widest(), sigma);
        let model = self.model(self.gap(&solver));
        Ok(match &solver {
            Solver::Wiener(nsr) => self.wiener(&model, plane, *nsr, fill),
            Solver::Sparse(p) => self.sparse_prior(&model, plane, p, fill, weights, progress),
            Solver::RichardsonLucy(n) => richardson_lucy(&model, plane, *n, fill, progress),
        })
    }

    /// The space-variant Wiener filter: the regularised least-squares
    /// solution `(A^T A + R) x = A^T y` on the padded grid (`R = c I` for a
    /// constant NSR `c`, `lambda0 D^T D` for [`Nsr::Laplacian`]), by
    /// preconditioned conjugate gradients from `x = y`. For a constant
    /// field it is `X = conj(H) Y / (|H|^2 + NSR)`, the shift-invariant
    /// filter, reached in one step.
    fn wiener(&self, model: &SpaceVariantBlur<T>, plane: &Plane, nsr: Nsr, fill: f32) -> Plane {
        let (ph, pw) = model.padded_shape();
        let n = ph * pw;
        let reg = match nsr {
            Nsr::Constant(c) => Reg::Identity(T::of64(c)),
            Nsr::Laplacian(l0) => Reg::Laplacian(T::of64(l0)),
        };
        let pre = Preconditioner::new(&self.field, ph, pw);
        let y = model.pad(plane, fill);
        let mut x = y.clone();
        let zeros = || vec![T::zero(); n];
        let (mut ax, mut r, mut z, mut q, mut tmp) = (zeros(), zeros(), zeros(), zeros(), zeros());
        model.apply(&x, &mut ax);
        tmp.par_iter_mut()
            .zip(&y)
            .zip(&ax)
            .for_each(|((t, &a), &b)| *t = a - b);
        model.adjoint(&tmp, &mut r);
        reg.apply(&x, ph, pw, &mut q);
        r.par_iter_mut().zip(&q).for_each(|(rv, &v)| *rv -= v);
        self.pcg(
            model, &pre, reg, None, &mut x, &mut r, &mut z, &mut q, &mut tmp,
        );
        model.crop(&x)
    }

    /// Per-window Wiener solves blended with the windows (Nagy and O'Leary's
    /// piecewise approach): window `k`'s kernel deconvolves the crop of its
    /// support widened by the filter's reach ([`crate::reach::solver_reach`]
    /// of the widest kernel), with the NSR that [`Method::solver`] fixes on
    /// the whole plane for that kernel, and `x = sum_k w_k . x_k`. `method`
    /// must be a [`Method::Wiener`].
    ///
    /// Fast (one invariant Wiener filter per window), and equal to the
    /// shift-invariant filter for a constant field, but where the kernels
    /// change between neighbouring cells each solve assumes one kernel for
    /// data blurred by a mix: on a two-kernel field (test
    /// `two_kernel_field_has_no_seam`) the band along the split is several
    /// dB worse than the rest. [`SpaceVariantDeconvolver::run`] with
    /// [`Method::Wiener`] solves the full model instead.
    ///
    /// # Errors
    /// [`Error::Invalid`] if `method` is not a Wiener filter, its
    /// parameters are out of range, or `plane` is not of the frame's shape.
    pub fn run_wiener_blend(
        &self,
        plane: &Plane,
        method: &Method,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Plane> {
        method.validate()?;
        if !matches!(method, Method::Wiener { .. }) {
            return Err(Error::invalid(
                "method",
                "the blended per-window solve is a Wiener filter",
            ));
        }
        if plane.dim() != self.field.frame {
            return Err(Error::invalid(
                "image",
                "shape differs from the kernel field's frame",
            ));
        }
        let sigma = method.sigma_for(plane);
        let fill = mean(plane) as f32;
        let (h, w) = self.field.frame;
        let (gr, gc) = self.field.grid;
        let widest = self.field.widest();
        let margin = solver_reach(widest, &method.solver(plane, widest, sigma));
        let ay = AxisWindows::new(h, gr);
        let ax = AxisWindows::new(w, gc);
        let mut out = Plane::zeros((h, w));
        let run = RunOptions {
            fill: Some(fill),
            progress: None,
            weights: None,
            saturated: None,
        };
        for i in 0..gr {
            let (y0, wy) = ay.support(i, h, 0);
            let (cy0, cy1) = (y0.saturating_sub(margin), (y0 + wy.len() + margin).min(h));
            for j in 0..gc {
                let (x0, wx) = ax.support(j, w, 0);
                let (cx0, cx1) = (x0.saturating_sub(margin), (x0 + wx.len() + margin).min(w));
                let kernel = self.field.kernel(i, j);
                let solver = method.solver(plane, kernel, sigma);
                let crop = plane.slice(s![cy0..cy1, cx0..cx1]).to_owned();
                let d = Deconvolver::<T>::new(crop.dim(), kernel, self.boundary)?;
                let res = d.solve(&crop, &solver, &run);
                for (m, &a) in wy.iter().enumerate() {
                    let (yy, row) = (y0 + m, y0 + m - cy0);
                    for (n, &b) in wx.iter().enumerate() {
                        out[[yy, x0 + n]] += (a * b) as f32 * res[[row, x0 + n - cx0]];
                    }
                }
                progress(i * gc + j + 1, gr * gc);
            }
        }
        Ok(out)
    }

    /// Half-quadratic splitting with a sparse gradient prior (Krishnan and
    /// Fergus 2009; the same schedule, shrinkage and boundary treatment as
    /// the shift-invariant [`crate::Deconvolver`]) on the space-variant
    /// model, the x-step solved by preconditioned conjugate gradients.
    fn sparse_prior(
        &self,
        model: &SpaceVariantBlur<T>,
        plane: &Plane,
        p: &SparseParams,
        fill: f32,
        weights: Option<&Plane>,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Plane {
        let (ph, pw) = model.padded_shape();
        let n = ph * pw;
        let m = weights.map(|wt| model.padded_weights(wt));
        let mut pre = Preconditioner::new(&self.field, ph, pw);
        if let Some(wt) = weights {
            // The unweighted solve with |H|^2 scaled by the frame's mean
            // weight: a constant approximation of A^T M A where the frame's
            // pixels (which set the solution) are observed.
            let mean_w = wt
                .iter()
                .map(|&v| f64::from(v.clamp(0.0, 1.0)))
                .sum::<f64>()
                / wt.len().max(1) as f64;
            pre.scale_data(T::of64(mean_w.max(1e-3)));
        }
        let mut y = model.pad(plane, fill);
        let mut x = y.clone();
        let zeros = || vec![T::zero(); n];
        let (mut wx, mut wy, mut ax, mut r, mut z, mut q, mut tmp) = (
            zeros(),
            zeros(),
            zeros(),
            zeros(),
            zeros(),
            zeros(),
            zeros(),
        );
        let geom = &model.geom;
        let masked = geom.y.padded > geom.y.n || geom.x.padded > geom.x.n;
        let (oy, ox, ih, iw) = (geom.y.off, geom.x.off, geom.y.n, geom.x.n);
        let betas = p.betas();
        let total = betas.len() * p.inner_iterations;
        let mut done = 0;
        for &beta in &betas {
            let shrink = Shrink::new(p.alpha, 1.0 / beta);
            let kappa = T::of64(beta / p.lambda);
            for _ in 0..p.inner_iterations {
                shrink_gradients(&x, ph, pw, &shrink, &mut wx, &mut wy);
                model.apply(&x, &mut ax);
                if masked && done > 0 && m.is_none() {
                    // Unobserved pixels beyond the frame: re-predicted from x.
                    y.par_chunks_mut(pw)
                        .zip(ax.par_chunks(pw))
                        .enumerate()
                        .for_each(|(i, (yr, kr))| {
                            if i >= oy && i < oy + ih {
                                yr[..ox].copy_from_slice(&kr[..ox]);
                                yr[ox + iw..].copy_from_slice(&kr[ox + iw..]);
                            } else {
                                yr.copy_from_slice(kr);
                            }
                        });
                }
                // r = A^T (y - A x) + kappa (D^T w - D^T D x)
                tmp.par_iter_mut()
                    .zip(&y)
                    .zip(&ax)
                    .for_each(|((t, &a), &b)| *t = a - b);
                if let Some(m) = &m {
                    tmp.par_iter_mut().zip(m).for_each(|(t, &mv)| *t *= mv);
                }
                model.adjoint(&tmp, &mut r);
                divergence_t(&wx, &wy, ph, pw, &mut z);
                laplacian(&x, ph, pw, &mut q);
                r.par_iter_mut()
                    .zip(&z)
                    .zip(&q)
                    .for_each(|((rv, &dw), &lx)| *rv += kappa * (dw - lx));
                let reg = Reg::Laplacian(kappa);
                let mm = m.as_deref();
                self.pcg(
                    model, &pre, reg, mm, &mut x, &mut r, &mut z, &mut q, &mut tmp,
                );
                done += 1;
                progress(done, total);
            }
        }
        model.crop(&x)
    }

    /// Preconditioned conjugate gradients on `(A^T M A + R) x = b` (`M` the
    /// data weights on the padded grid, 1 without) from `x` with residual `r = b - (...) x` given; `z`, `q`, `tmp` are
    /// scratch. Stops when `|r|` falls by [`SpaceVariantDeconvolver::cg_tolerance`]
    /// or after [`SpaceVariantDeconvolver::cg_max_iterations`].
    #[allow(clippy::too_many_arguments)]
    fn pcg(
        &self,
        model: &SpaceVariantBlur<T>,
        pre: &Preconditioner<T>,
        reg: Reg<T>,
        weights: Option<&[T]>,
        x: &mut [T],
        r: &mut [T],
        z: &mut [T],
        q: &mut [T],
        tmp: &mut [T],
    ) {
        let (ph, pw) = model.padded_shape();
        let r0 = dot(r, r).sqrt();
        if r0 == 0.0 {
            return;
        }
        pre.apply(r, reg, z);
        let mut dir = z.to_vec();
        let mut rz = dot(r, z);
        for _ in 0..self.cg_max_iterations.max(1) {
            // q = (A^T M A + R) dir (M = 1 without weights)
            model.apply(&dir, tmp);
            if let Some(m) = weights {
                tmp.par_iter_mut().zip(m).for_each(|(t, &mv)| *t *= mv);
            }
            model.adjoint(tmp, q);
            reg.apply(&dir, ph, pw, tmp);
            q.par_iter_mut()
                .zip(tmp.par_iter())
                .for_each(|(a, &b)| *a += b);
            let pq = dot(&dir, q);
            if pq <= 0.0 {
                break;
            }
            let alpha = rz / pq;
            let at = T::of64(alpha);
            x.par_iter_mut().zip(&dir).for_each(|(a, &d)| *a += at * d);
            r.par_iter_mut()
                .zip(q.par_iter())
                .for_each(|(a, &b)| *a -= at * b);
            if dot(r, r).sqrt() <= self.cg_tolerance * r0 {
                break;
            }
            pre.apply(r, reg, z);
            let rz_new = dot(r, z);
            let bt = T::of64(rz_new / rz);
            rz = rz_new;
            dir.par_iter_mut()
                .zip(z.par_iter())
                .for_each(|(d, &zv)| *d = zv + bt * *d);
        }
    }
}

/// `x <- x . A^T (y / A x)` from `x = y` (Richardson 1972, Lucy 1974) on
/// the space-variant model, values floored at `1e-6` as in the
/// shift-invariant method.
fn richardson_lucy<T: Real>(
    model: &SpaceVariantBlur<T>,
    plane: &Plane,
    iterations: usize,
    fill: f32,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Plane {
    let eps = T::of64(1e-6);
    let y: Vec<T> = model
        .pad(plane, fill)
        .into_iter()
        .map(|v| v.max(eps))
        .collect();
    let mut x = y.clone();
    let mut tmp = vec![T::zero(); x.len()];
    let mut ratio = vec![T::zero(); x.len()];
    for it in 0..iterations {
        model.apply(&x, &mut tmp);
        ratio
            .par_iter_mut()
            .zip(&tmp)
            .zip(&y)
            .for_each(|((r, &t), &yv)| *r = yv / t.max(eps));
        model.adjoint(&ratio, &mut tmp);
        x.par_iter_mut()
            .zip(&tmp)
            .for_each(|(xv, &c)| *xv = (*xv * c).max(eps));
        progress(it + 1, iterations);
    }
    model.crop(&x)
}

/// The x-step preconditioner: the shift-invariant solve
/// `Z = R / (mean_k |H_k|^2 + kappa L)` on the padded grid.
struct Preconditioner<T: Real> {
    fft: Fft2<T>,
    /// `mean_k |H_k|^2`, column-major like the spectrum.
    h2: Vec<T>,
    ly: Vec<T>,
    lx: Vec<T>,
}

impl<T: Real> Preconditioner<T> {
    fn new(field: &KernelField, ph: usize, pw: usize) -> Self {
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
        let sym = |k: usize, n: usize| {
            let s = (std::f64::consts::PI * k as f64 / n as f64).sin();
            T::of64(4.0 * s * s)
        };
        let ly = (0..ph).map(|u| sym(u, ph)).collect();
        let lx = (0..fft.half_width()).map(|v| sym(v, pw)).collect();
        Preconditioner { fft, h2, ly, lx }
    }

    fn apply(&self, r: &[T], reg: Reg<T>, out: &mut [T]) {
        let (h, w) = (self.fft.height(), self.fft.width());
        let mut spec = self.fft.spectrum();
        self.fft.filter(
            |i, row| row.copy_from_slice(&r[i * w..(i + 1) * w]),
            |j0, data| {
                for (b, col) in data.chunks_exact_mut(h).enumerate() {
                    let lxv = self.lx[j0 + b];
                    let h2 = &self.h2[(j0 + b) * h..(j0 + b + 1) * h];
                    for (u, d) in col.iter_mut().enumerate() {
                        let den = h2[u]
                            + match reg {
                                Reg::Identity(c) => c,
                                Reg::Laplacian(k) => k * (self.ly[u] + lxv),
                            };
                        *d = if den > T::zero() { *d / den } else { *d };
                    }
                }
            },
            &mut spec,
            Crop {
                row0: 0,
                col0: 0,
                width: w,
            },
            out,
            |v| v,
        );
    }
}

impl<T: Real> Preconditioner<T> {
    /// Scales the data term's `|H|^2` by `c` (for weighted data).
    fn scale_data(&mut self, c: T) {
        self.h2.par_iter_mut().for_each(|v| *v *= c);
    }
}

/// The quadratic regulariser of an x-step: `c I` or `k D^T D`.
#[derive(Clone, Copy, Debug)]
enum Reg<T> {
    Identity(T),
    Laplacian(T),
}

impl<T: Real> Reg<T> {
    /// `out = R x`.
    fn apply(self, x: &[T], h: usize, w: usize, out: &mut [T]) {
        match self {
            Reg::Identity(c) => out.par_iter_mut().zip(x).for_each(|(o, &v)| *o = c * v),
            Reg::Laplacian(k) => {
                laplacian(x, h, w, out);
                out.par_iter_mut().for_each(|o| *o *= k);
            }
        }
    }
}

/// `sum a_i b_i` in `f64`, in fixed row chunks (independent of threads).
fn dot<T: Real>(a: &[T], b: &[T]) -> f64 {
    a.par_chunks(4096)
        .zip(b.par_chunks(4096))
        .map(|(x, y)| {
            x.iter()
                .zip(y)
                .map(|(&u, &v)| u.to_f64() * v.to_f64())
                .sum::<f64>()
        })
        .collect::<Vec<f64>>()
        .iter()
        .sum()
}

/// The w-step of the half-quadratic splitting: shrunk circular forward
/// differences `wx = S(x[i, j+1] - x[i, j])`, `wy = S(x[i+1, j] - x[i, j])`.
/// Shared with the shift-invariant solver (`grid.rs`).
pub(crate) fn shrink_gradients<T: Real>(
    x: &[T],
    h: usize,
    w: usize,
    shrink: &Shrink,
    wx: &mut [T],
    wy: &mut [T],
) {
    wx.par_chunks_mut(w)
        .zip(wy.par_chunks_mut(w))
        .enumerate()
        .for_each(|(i, (rx, ry))| {
            let row = &x[i * w..(i + 1) * w];
            let below = &x[((i + 1) % h) * w..((i + 1) % h + 1) * w];
            for j in 0..w {
                let right = row[if j + 1 == w { 0 } else { j + 1 }];
                rx[j] = T::of64(shrink.apply((right - row[j]).to_f64()));
                ry[j] = T::of64(shrink.apply((below[j] - row[j]).to_f64()));
            }
        });
}

/// `out = Dx^T gx + Dy^T gy` for circular forward differences `D`.
fn divergence_t<T: Real>(gx: &[T], gy: &[T], h: usize, w: usize, out: &mut [T]) {
    out.par_chunks_mut(w).enumerate().for_each(|(i, row)| {
        let rx = &gx[i * w..(i + 1) * w];
        let up = (i + h - 1) % h;
        let ry = &gy[i * w..(i + 1) * w];
        let ryu = &gy[up * w..(up + 1) * w];
        for j in 0..w {
            let left = rx[if j == 0 { w - 1 } else { j - 1 }];
            row[j] = left - rx[j] + ryu[j] - ry[j];
        }
    });
}

/// `out = D^T D x` (the 5-point Laplacian with the sign that makes it
/// positive semi-definite, circular), whose symbol is `4 sin^2(pi u / H) +
/// 4 sin^2(pi v / W)`.
fn laplacian<T: Real>(x: &[T], h: usize, w: usize, out: &mut [T]) {
    out.par_chunks_mut(w).enumerate().for_each(|(i, row)| {
        let c = &x[i * w..(i + 1) * w];
        let up = &x[((i + h - 1) % h) * w..((i + h - 1) % h + 1) * w];
        let dn = &x[((i + 1) % h) * w..((i + 1) % h + 1) * w];
        for j in 0..w {
            let l = c[if j == 0 { w - 1 } else { j - 1 }];
            let rr = c[if j + 1 == w { 0 } else { j + 1 }];
            row[j] = T::of64(4.0) * c[j] - l - rr - up[j] - dn[j];
        }
    });
}

/// Deblurs `image` (per channel) with the kernel field: [`SpaceVariantDeconvolver::run`]
/// in `f32` with `method` and `boundary`; `progress(done, total)` as work
/// completes.
///
/// # Errors
/// As [`SpaceVariantDeconvolver::run`].
pub fn deblur_space_variant(
    image: &Image,
    field: &KernelField,
    method: &Method,
    boundary: Boundary,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Image> {
    let d = SpaceVariantDeconvolver::<f32>::new(field, boundary);
    let planes = image
        .planes()
        .iter()
        .map(|p| d.run(p, method, progress))
        .collect::<Result<Vec<_>>>()?;
    Ok(Image::from_planes(planes))
}
