//! The one-kernel blur operator: circular convolution on one padded FFT
//! grid, its adjoint, the exact Fourier solve, and the Wiener filter (the
//! closed form of one kernel).

use ipsf_core::Plane;
use ipsf_core::fft::{Complex, Crop, Fft2, Real, Spectrum, transfer_function};
use ndarray::Array2;

use crate::boundary::{Boundary, Geometry};
use crate::kernel::Kernel;
use crate::local::LocalWindows;
use crate::nsr::Nsr;
use crate::operator::{BlurOperator, DataTerm, FourierSolve, Reg, power};
use crate::repredict::DirectRepredict;

/// One kernel on one padded grid (image shape, boundary, gap): the padding
/// geometry, the FFT plan, the kernel's transfer function and the exact
/// Fourier solve.
///
/// `T` is the working precision of the FFTs. Inputs and outputs are `f32`
/// planes.
pub struct Convolution<T: Real> {
    pub(crate) geom: Geometry,
    pub(crate) fourier: FourierSolve<T>,
    /// The kernel's transfer function on the padded grid.
    pub(crate) tf: Spectrum<T>,
    /// The kernel's taps, row-major (side `2 r + 1`), for direct sums.
    pub(crate) taps: Vec<T>,
    /// `r`, half the taps' side.
    pub(crate) taps_radius: usize,
    /// The kernel, for the local grids of [`crate::local`].
    kernel: Kernel,
}

impl<T: Real> Convolution<T> {
    /// The operator for `shape = (height, width)` frames, with at least
    /// `min_gap` pixels of padding per axis (except for
    /// [`Boundary::Periodic`]).
    pub fn new(shape: (usize, usize), kernel: &Kernel, boundary: Boundary, min_gap: usize) -> Self {
        let geom = Geometry::new(shape.0, shape.1, kernel.radius(), boundary, min_gap);
        let fft = Fft2::new(geom.y.padded, geom.x.padded);
        let tf = transfer_function(&fft, kernel.array().view());
        let fourier = FourierSolve::new(fft, power(&tf));
        let taps = kernel.array().iter().map(|&v| T::of64(v)).collect();
        Convolution {
            geom,
            fourier,
            tf,
            taps,
            taps_radius: kernel.array().nrows() / 2,
            kernel: kernel.clone(),
        }
    }

    /// The FFT plan of the padded grid.
    pub(crate) fn fft(&self) -> &Fft2<T> {
        self.fourier.fft()
    }

    fn check(&self, plane: &Plane) {
        assert_eq!(
            plane.dim(),
            self.geom.frame_shape(),
            "plane shape differs from the planned shape"
        );
    }

    /// The crop of the padded grid that is the frame.
    pub(crate) fn image_crop(&self) -> Crop {
        Crop {
            row0: self.geom.y.off,
            col0: self.geom.x.off,
            width: self.geom.x.n,
        }
    }

    /// Block `[j0 h, (j0 + bw) h)` of the transfer function.
    fn tf_block(&self, j0: usize, len: usize) -> &[Complex<T>] {
        let h = self.fft().height();
        &self.tf.as_slice()[j0 * h..j0 * h + len]
    }

    /// Filters the padded plane by `f(first_column, block)` in the Fourier
    /// domain and crops the result to the frame.
    fn filter_plane(
        &self,
        plane: &Plane,
        fill: f32,
        f: impl Fn(usize, &mut [Complex<T>]) + Sync,
    ) -> Plane {
        self.check(plane);
        let data = plane.as_standard_layout();
        let data = data.as_slice().expect("standard layout");
        let (h, w) = self.geom.frame_shape();
        let mut out = vec![0f32; h * w];
        let fft = self.fft();
        let mut spec = fft.scratch();
        fft.filter(
            |q, row| self.geom.fill_row(data, fill, q, row),
            f,
            &mut spec,
            self.image_crop(),
            &mut out,
            |v| v.to_f32(),
        );
        fft.recycle(spec);
        Array2::from_shape_vec((h, w), out).expect("shape")
    }

    /// Blurs `plane` with the kernel on the padded grid (the mirror and
    /// fade into `fill`; circularly for [`Boundary::Periodic`]) and crops:
    /// the forward model.
    pub(crate) fn blur(&self, plane: &Plane, fill: f32) -> Plane {
        self.filter_plane(plane, fill, |j0, data| {
            let hb = self.tf_block(j0, data.len());
            for (d, &k) in data.iter_mut().zip(hb) {
                *d *= k;
            }
        })
    }

    /// `conj(H) / (|H|^2 + NSR)` at frequency `(u, v)` for transfer value
    /// `k`; 0 where the denominator vanishes.
    #[inline]
    pub(crate) fn wiener_gain(&self, k: Complex<T>, u: usize, v: usize, nsr: Nsr) -> Complex<T> {
        let reg = match nsr {
            Nsr::Constant(c) => T::of64(c),
            Nsr::Laplacian(l0) => T::of64(l0) * self.fourier.lap(u, v),
        };
        let den = k.norm_sqr() + reg;
        if den > T::zero() {
            k.conj() / den
        } else {
            Complex::new(T::zero(), T::zero())
        }
    }

    /// Wiener deconvolution: `X(w) = conj(H) Y / (|H|^2 + NSR(w))` of the
    /// padded plane (fill constant `fill`), cropped.
    pub(crate) fn wiener(&self, plane: &Plane, nsr: Nsr, fill: f32) -> Plane {
        let h = self.fft().height();
        self.filter_plane(plane, fill, |j0, data| {
            let hb = self.tf_block(j0, data.len());
            for (b, (col, kcol)) in data.chunks_exact_mut(h).zip(hb.chunks_exact(h)).enumerate() {
                for (u, (d, &k)) in col.iter_mut().zip(kcol).enumerate() {
                    *d *= self.wiener_gain(k, u, j0 + b, nsr);
                }
            }
        })
    }

    /// `out = k * x` (or the adjoint, correlation, if `adjoint`) on the padded grid.
    fn convolve(&self, x: &[T], out: &mut [T], adjoint: bool) {
        let fft = self.fft();
        let w = fft.width();
        let mut spec = fft.scratch();
        fft.filter(
            |q, row| row.copy_from_slice(&x[q * w..(q + 1) * w]),
            |j0, data| {
                let hb = self.tf_block(j0, data.len());
                for (d, &k) in data.iter_mut().zip(hb) {
                    *d *= if adjoint { k.conj() } else { k };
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
        fft.recycle(spec);
    }
}

impl<T: Real> BlurOperator<T> for Convolution<T> {
    fn geometry(&self) -> &Geometry {
        &self.geom
    }

    fn forward(&self, x: &[T], out: &mut [T]) {
        self.convolve(x, out, false);
    }

    fn adjoint(&self, y: &[T], out: &mut [T]) {
        self.convolve(y, out, true);
    }

    fn fourier(&self) -> &FourierSolve<T> {
        &self.fourier
    }

    fn is_shift_invariant(&self) -> bool {
        true
    }

    fn local_windows(&self, data: &DataTerm<T>) -> Option<LocalWindows<T>> {
        if data.is_weighted() {
            return None;
        }
        let (h, w) = self.geom.padded_shape();
        LocalWindows::new(data, &self.kernel, h, w)
    }

    fn direct_repredict(&self, data: &DataTerm<T>) -> Option<DirectRepredict<T>> {
        DirectRepredict::new(data, &self.taps, self.taps_radius, self.fft(), &self.tf)
    }

    fn solve_data(
        &self,
        u: &[T],
        g_row: &(dyn Fn(usize, &mut [T]) + Sync),
        c: T,
        reg: Reg<T>,
        out: &mut [T],
    ) {
        let fft = self.fft();
        let mut u_spec = fft.scratch();
        fft.forward_slice(u, &mut u_spec);
        let (us, tf) = (u_spec.as_slice(), self.tf.as_slice());
        let mut spec = fft.scratch();
        fft.filter(
            g_row,
            |j0, data| {
                self.fourier
                    .divide_block(j0, data, T::one(), reg, |i, d| tf[i].conj() * us[i] + d * c)
            },
            &mut spec,
            self.fourier.full(),
            out,
            |v| v,
        );
        fft.recycle(spec);
        fft.recycle(u_spec);
    }
}
