//! The Wiener filter's regularisation and the noise model that sets it.

use ipsf_core::Plane;

use crate::kernel::Kernel;
use crate::stats::gradient_energy;

/// The regularisation of the Wiener filter
/// `G(w) = conj(H(w)) / (|H(w)|^2 + NSR(w))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Nsr {
    /// A constant noise-to-signal power ratio.
    Constant(f64),
    /// `NSR(w) = lambda0 * L(w)` with `L(u, v) = 4 sin^2(pi u / H) + 4 sin^2(pi v / W)`
    /// the symbol of the discrete Laplacian: the Wiener filter for a signal
    /// whose power spectrum falls as `1 / |w|^2` (see [`laplacian_nsr_from_sigma`]).
    Laplacian(f64),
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
    let k2: f64 = kernel.array().iter().map(|v| v * v).sum();
    let a = (g2 - 4.0 * sigma * sigma).max(1e-3 * g2).max(1e-30) / k2;
    sigma * sigma / a
}
