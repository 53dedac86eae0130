//! How far the restoration filters reach: the tile overlap and the padding
//! that make the wrap-around of the FFT grid and the tiles' edges invisible.

use ipsf_core::fft::fast_size;

use ipsf_core::fft::Real;

use crate::boundary::Boundary;
use crate::convolution::Convolution;
use crate::kernel::Kernel;
use crate::method::Solver;
use crate::nsr::Nsr;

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
pub fn filter_reach(kernel: &Kernel, nsr: Nsr, tol: f64) -> usize {
    let n = kernel.side();
    let mut q = fast_size((8 * n).max(128));
    loop {
        let g =
            Convolution::<f64>::new((q, q), kernel, Boundary::Periodic, 0).impulse_response(nsr);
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
            return reach.min(MAX_REACH_PX);
        }
        q = fast_size(2 * q);
    }
}

/// The reach (pixels) of a solver with every parameter fixed: the overlap
/// tiles need and the padding gap beyond the mirror and fade.
///
/// - Wiener: [`filter_reach`] of its filter.
/// - Sparse prior: 4 x the reach of the loosest x-step filter, the one at
///   the first `beta` (`NSR = beta0 / lambda` times the Laplacian symbol),
///   which bounds how far information travels per step; 4 x covers the
///   iterations in practice (2 x left tiles 5e-3 off the untiled result).
/// - Richardson-Lucy: exact, each iteration convolves twice, `2 r` per
///   iteration (at least `r`).
///
/// - BM3D: the regularised inverse's [`filter_reach`] plus the block
///   matching's search window and block.
///
/// All capped at [`MAX_REACH_PX`].
pub fn solver_reach(kernel: &Kernel, solver: &Solver) -> usize {
    let r = kernel.radius();
    match solver {
        Solver::Wiener(nsr) => filter_reach(kernel, *nsr, REACH_TOLERANCE),
        Solver::Sparse(p) => {
            (4 * filter_reach(kernel, Nsr::Laplacian(p.beta0 / p.lambda), REACH_TOLERANCE))
                .min(MAX_REACH_PX)
        }
        Solver::RichardsonLucy(n) => (2 * r * n).min(MAX_REACH_PX).max(r),
        Solver::Bm3d(p) => {
            // The regularised inverse's reach, plus the block matching's
            // window: a tile's pixel sees groups from that far.
            let ri = filter_reach(
                kernel,
                Nsr::Constant(p.alpha_ri * p.sigma * p.sigma),
                REACH_TOLERANCE,
            );
            (ri + p.denoise.search_radius + crate::bm3d::BLOCK).min(MAX_REACH_PX)
        }
    }
}

impl<T: Real> Convolution<T> {
    /// The Wiener filter's impulse response on the padded grid (row-major,
    /// origin at index 0): the inverse FFT of `conj(H) / (|H|^2 + NSR)`.
    pub(crate) fn impulse_response(&self, nsr: Nsr) -> Vec<T> {
        let fft = self.fft();
        let h = fft.height();
        let mut spec = fft.spectrum();
        let tf = self.tf.as_slice();
        spec.par_columns_mut(|v, col| {
            for (u, d) in col.iter_mut().enumerate() {
                *d = self.wiener_gain(tf[v * h + u], u, v, nsr);
            }
        });
        let mut out = vec![T::zero(); h * fft.width()];
        fft.inverse(&mut spec, &mut out);
        out
    }
}
