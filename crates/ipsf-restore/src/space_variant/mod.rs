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

mod field;
mod model;
mod solve;

use ipsf_core::{Image, Result};

use crate::boundary::Boundary;
use crate::method::Method;

pub use field::KernelField;
pub use model::SpaceVariantBlur;
pub use solve::SpaceVariantDeconvolver;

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
