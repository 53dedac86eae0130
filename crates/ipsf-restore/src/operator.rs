//! The blur operator: the physics of a capture, `y = M (H x)`, on one padded
//! grid, with the per-pixel data term that says which pixels are observed.
//!
//! # Model
//!
//! The latent image `x` lives on a padded grid: the frame plus a margin on
//! every side that covers (at least) the kernel's reach, so that every pixel
//! the blur pulls into the frame is an unknown of the solve. `H` blurs `x`
//! circularly on that grid; the margin is wide enough that nothing wraps
//! into the frame. `M` keeps the observed pixels with their weights
//! ([`DataTerm`]): with [`Boundary::Unknown`] only the frame is observed
//! (Almeida and Figueiredo 2013, "Deconvolving images with unknown
//! boundaries using the alternating direction method of multipliers", IEEE
//! TIP 22(8); Matakos, Ramani and Fessler 2013, "Accelerated edge-preserving
//! image restoration without boundary artifacts", IEEE TIP 22(5)); with
//! [`Boundary::Reflect`] the mirrored and faded extension counts as data;
//! with [`Boundary::Periodic`] there is no margin.
//!
//! Two operators implement [`BlurOperator`]: one kernel
//! ([`crate::convolution::Convolution`], an FFT of the padded grid) and a
//! kernel field ([`crate::SpaceVariantBlur`], windowed FFT patches). Each
//! carries a [`FourierSolve`]: the exact solve of `(|H|^2 + R) X = B` for one
//! kernel, the mean kernel's for a field, where it preconditions conjugate
//! gradients. The solvers of [`crate::solvers`] are written once over this
//! trait.

use ipsf_core::Plane;
use ipsf_core::fft::{Complex, Crop, Fft2, Real, Spectrum};
use ndarray::Array2;
use rayon::prelude::*;

use crate::boundary::{Boundary, Geometry};
use crate::sparse::laplacian;

/// A linear blur on a padded grid (row-major slices of
/// [`Geometry::padded_shape`]), with its adjoint and a Fourier solve.
pub trait BlurOperator<T: Real>: Sync {
    /// The padded grid and where the frame lies in it.
    fn geometry(&self) -> &Geometry;

    /// `out = H x`, circular on the padded grid.
    fn forward(&self, x: &[T], out: &mut [T]);

    /// `out = H^T y`, the adjoint of [`BlurOperator::forward`].
    fn adjoint(&self, y: &[T], out: &mut [T]);

    /// The Fourier solve of `|H|^2 + R`: exact where
    /// [`BlurOperator::is_shift_invariant`], the mean kernel's otherwise.
    fn fourier(&self) -> &FourierSolve<T>;

    /// Whether `H` is one kernel, so that [`BlurOperator::fourier`] is exact.
    fn is_shift_invariant(&self) -> bool;

    /// The re-predicting x-step with `H` applied directly where `data` is
    /// incomplete ([`crate::repredict`]), where this operator has one and
    /// it costs less than the transforms; `None` by default.
    fn direct_repredict(
        &self,
        _data: &DataTerm<T>,
    ) -> Option<crate::repredict::DirectRepredict<T>> {
        None
    }

    /// The x-step's conjugate-gradient steps in windows around the
    /// saturated pixels ([`crate::local`]), where the operator has them
    /// (one kernel) and `data` has saturated pixels and no other weights.
    fn local_windows(&self, _data: &DataTerm<T>) -> Option<crate::local::LocalWindows<T>> {
        None
    }

    /// `out = (|H|^2 + R)^-1 (H^T u + c g)` by the Fourier solve: the
    /// half-quadratic x-step with the data `u` (exact where
    /// [`BlurOperator::is_shift_invariant`]); `g_row(i, row)` writes row
    /// `i` of `g` (so that `g`, a divergence, is formed inside the
    /// transform's row pass). One kernel fuses `H^T` into the solve (two
    /// forward transforms and one inverse).
    fn solve_data(
        &self,
        u: &[T],
        g_row: &(dyn Fn(usize, &mut [T]) + Sync),
        c: T,
        reg: Reg<T>,
        out: &mut [T],
    ) {
        let w = self.geometry().padded_shape().1;
        let mut b = vec![T::zero(); u.len()];
        self.adjoint(u, &mut b);
        b.par_chunks_mut(w).enumerate().for_each_init(
            || vec![T::zero(); w],
            |g, (i, row)| {
                g_row(i, g);
                row.iter_mut()
                    .zip(g.iter())
                    .for_each(|(bv, &gv)| *bv += c * gv);
            },
        );
        self.fourier().solve(&b, T::one(), reg, out);
    }
}

/// The quadratic regulariser `R` of a normal equation `(H^T M H + R) x = b`:
/// `c I` or `k D^T D` (circular forward differences).
#[derive(Clone, Copy, Debug)]
pub enum Reg<T> {
    /// `c I`.
    Identity(T),
    /// `k D^T D`, symbol `k (4 sin^2(pi u / H) + 4 sin^2(pi v / W))`.
    Laplacian(T),
}

impl<T: Real> Reg<T> {
    /// `out = R x` on an `h x w` grid.
    pub fn apply(self, x: &[T], h: usize, w: usize, out: &mut [T]) {
        match self {
            Reg::Identity(c) => out.par_iter_mut().zip(x).for_each(|(o, &v)| *o = c * v),
            Reg::Laplacian(k) => {
                laplacian(x, h, w, out);
                out.par_iter_mut().for_each(|o| *o *= k);
            }
        }
    }

    /// The symbol of `R` at `(u, v)` given `ly[u] + lx[v]`.
    #[inline]
    pub(crate) fn symbol(self, lap: T) -> T {
        match self {
            Reg::Identity(c) => c,
            Reg::Laplacian(k) => k * lap,
        }
    }
}

/// `Z = B / (s |H|^2 + R)` on one padded grid: the FFT plan, `|H|^2` of the
/// operator's kernel (for a kernel field, the mean of the kernels'), and
/// the symbols of the difference operators.
pub struct FourierSolve<T: Real> {
    fft: Fft2<T>,
    /// `|H|^2`, column-major like the spectrum.
    h2: Vec<T>,
    /// `4 sin^2(pi u / H)` per padded row frequency.
    ly: Vec<T>,
    /// `4 sin^2(pi v / W)` per half-spectrum column.
    lx: Vec<T>,
}

impl<T: Real> FourierSolve<T> {
    /// The solve with power transfer function `h2` (column-major half
    /// spectrum of `fft`'s grid).
    ///
    /// # Panics
    /// If `h2` is not of the half spectrum's size.
    pub fn new(fft: Fft2<T>, h2: Vec<T>) -> Self {
        assert_eq!(h2.len(), fft.height() * fft.half_width(), "|H|^2 size");
        let sym = |k: usize, n: usize| {
            let s = (std::f64::consts::PI * k as f64 / n as f64).sin();
            T::of64(4.0 * s * s)
        };
        let (ph, pw) = (fft.height(), fft.width());
        let ly = (0..ph).map(|u| sym(u, ph)).collect();
        let lx = (0..fft.half_width()).map(|v| sym(v, pw)).collect();
        FourierSolve { fft, h2, ly, lx }
    }

    /// The FFT plan of the padded grid.
    pub fn fft(&self) -> &Fft2<T> {
        &self.fft
    }

    /// `|H|^2`, column-major.
    pub fn h2(&self) -> &[T] {
        &self.h2
    }

    /// The Laplacian symbol `ly[u] + lx[v]` of column `v`, row `u`.
    #[inline]
    pub fn lap(&self, u: usize, v: usize) -> T {
        self.ly[u] + self.lx[v]
    }

    /// Block `data` of a spectrum (columns from `j0`, as
    /// [`Fft2::filter`] hands them) divided by `s |H|^2 + R`: each value
    /// `d` at column-major index `i` becomes `num(i, d) / (s |H|^2 + R)`,
    /// or `num(i, d)` where the denominator vanishes. The one spectral step
    /// of every Fourier x-step.
    #[inline]
    pub(crate) fn divide_block(
        &self,
        j0: usize,
        data: &mut [Complex<T>],
        s: T,
        reg: Reg<T>,
        num: impl Fn(usize, Complex<T>) -> Complex<T>,
    ) {
        let h = self.fft.height();
        for (b, col) in data.chunks_exact_mut(h).enumerate() {
            let v = j0 + b;
            let base = v * h;
            for (u, d) in col.iter_mut().enumerate() {
                let i = base + u;
                let n = num(i, *d);
                let den = s * self.h2[i] + reg.symbol(self.lap(u, v));
                *d = if den > T::zero() { n / den } else { n };
            }
        }
    }

    pub(crate) fn full(&self) -> Crop {
        Crop {
            row0: 0,
            col0: 0,
            width: self.fft.width(),
        }
    }

    /// `out = F^-1[F(r) / (s |H|^2 + R)]` (where the denominator vanishes,
    /// the frequency passes unchanged).
    pub fn solve(&self, r: &[T], s: T, reg: Reg<T>, out: &mut [T]) {
        let w = self.fft.width();
        let mut spec = self.fft.scratch();
        self.fft.filter(
            |i, row| row.copy_from_slice(&r[i * w..(i + 1) * w]),
            |j0, data| self.divide_block(j0, data, s, reg, |_, d| d),
            &mut spec,
            self.full(),
            out,
            |v| v,
        );
        self.fft.recycle(spec);
    }
}

/// The data term of a solve on the padded grid: observations, per-pixel
/// weights, and the saturated pixels whose observation is a lower bound.
///
/// `lambda/2 sum_p m_p (H x - y)_p^2`, with the one-sided
/// `lambda/2 m_p max(0, y_p - (H x)_p)^2` at saturated pixels (Whyte,
/// Sivic and Zisserman 2014): a clipped pixel only says the light there was
/// at least the clip level.
pub struct DataTerm<T> {
    /// Observations on the padded grid: the frame's values, the extension
    /// beyond (mirror and fade, used as the starting point where unknown).
    pub y: Vec<T>,
    /// Weights on the padded grid, in `[0, 1]`; 0 marks an unknown pixel.
    /// `None`: every pixel has weight 1.
    pub m: Option<Vec<T>>,
    /// Saturated pixels: padded index and the weight they have when active.
    pub saturated: Vec<(usize, T)>,
    /// Whether per-pixel weights (other than 0 and 1 for unknown and
    /// saturated pixels) were given.
    weighted: bool,
}

impl<T: Real> DataTerm<T> {
    /// The data term of `plane` on `geom` for `boundary`: [`Boundary::Unknown`]
    /// observes the frame only; [`Boundary::Reflect`] and
    /// [`Boundary::Periodic`] observe every padded pixel. `weights` (clamped
    /// to `[0, 1]`) apply on the frame; `saturated` marks frame pixels whose
    /// observation is a lower bound. `fill` is the extension's far constant.
    ///
    /// # Panics
    /// If `plane`, `weights` or `saturated` is not of the frame's shape.
    pub fn new(
        geom: &Geometry,
        boundary: Boundary,
        plane: &Plane,
        fill: f32,
        weights: Option<&Plane>,
        saturated: Option<&Array2<bool>>,
    ) -> Self {
        let frame = geom.frame_shape();
        assert_eq!(plane.dim(), frame, "plane shape differs from the frame");
        let masked = boundary == Boundary::Unknown && geom.padded_shape() != frame;
        // Where the surroundings are unknown the extension is only the
        // solve's start: the point reflection, which continues the frame's
        // gradients across its edge (the mirror stops them, and the sparse
        // prior keeps a zero gradient it starts from).
        let y = if masked {
            geom.pad_odd(plane, fill)
        } else {
            geom.pad(plane, fill)
        };
        let m = if masked || weights.is_some() || saturated.is_some() {
            let outside = if masked { T::zero() } else { T::one() };
            Some(geom.frame_weights(weights, outside))
        } else {
            None
        };
        let saturated = match (saturated, &m) {
            (Some(sm), Some(mv)) => {
                assert_eq!(sm.dim(), frame, "saturated mask shape differs");
                geom.padded_indices(sm)
                    .into_iter()
                    .map(|k| (k, mv[k]))
                    .collect()
            }
            _ => Vec::new(),
        };
        DataTerm {
            y,
            m,
            saturated,
            weighted: weights.is_some(),
        }
    }

    /// Whether per-pixel weights were given.
    pub fn is_weighted(&self) -> bool {
        self.weighted
    }

    /// Whether every pixel is observed with weight 1 (no mask).
    pub fn is_full(&self) -> bool {
        self.m.is_none()
    }

    /// `mh = m . (H x)` in place: the weights applied to a prediction.
    pub(crate) fn apply_mask(&self, v: &mut [T]) {
        if let Some(m) = &self.m {
            v.par_iter_mut().zip(m).for_each(|(a, &w)| *a *= w);
        }
    }

    /// `out = m y + (1 - m) hx`: the observation where it is known, the
    /// model's prediction `hx = H x` where it is not (`y` itself where
    /// every pixel is observed).
    pub(crate) fn repredict(&self, hx: &[T], out: &mut [T]) {
        match &self.m {
            None => out.copy_from_slice(&self.y),
            Some(m) => out
                .par_iter_mut()
                .zip(self.y.par_iter().zip(m.par_iter().zip(hx.par_iter())))
                .for_each(|(o, (&yv, (&mv, &k)))| *o = mv * yv + (T::one() - mv) * k),
        }
    }

    /// Re-chooses the active saturated pixels for the prediction `hx`: a
    /// saturated pixel's data term is on (its weight) where the prediction
    /// falls below its observation and off where it reaches it (an
    /// active-set step of the one-sided term). Returns whether any changed.
    pub(crate) fn update_active_set(&mut self, hx: &[T]) -> bool {
        let Some(m) = &mut self.m else {
            return false;
        };
        let mut changed = false;
        for &(k, wk) in &self.saturated {
            let on = if hx[k] < self.y[k] { wk } else { T::zero() };
            if m[k] != on {
                m[k] = on;
                changed = true;
            }
        }
        changed
    }
}

/// `|H|^2` (column-major) of a transfer function.
pub(crate) fn power<T: Real>(tf: &Spectrum<T>) -> Vec<T> {
    tf.as_slice().par_iter().map(Complex::norm_sqr).collect()
}
