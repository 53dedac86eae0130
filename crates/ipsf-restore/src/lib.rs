//! Non-blind deconvolution for ipsf: Wiener, a sparse-gradient prior
//! (hyper-Laplacian or total variation) and Richardson-Lucy; noise
//! estimation; boundary handling; tiling of very large images.
//!
//! # Forward model
//!
//! `y = M (k * x) + n`: the observed image `y` is the sharp image `x`
//! convolved with the kernel `k` (or a field of kernels), kept on the
//! observed pixels `M` (the frame, less saturated pixels), plus white
//! Gaussian noise of standard deviation `sigma` (intensities in `[0, 1]`).
//! The blur is a [`BlurOperator`]; every solver ([`solvers`]) is written
//! once over it.
//!
//! # Conventions
//!
//! - **Kernel centring**: a kernel is an odd `N x N` array whose element
//!   `(N/2, N/2)` is the origin; it is moved to index `(0, 0)` of the padded
//!   grid before its FFT, so deconvolution does not shift the image.
//! - **FFT scaling**: forward transforms are unnormalised, inverse ones
//!   divide by the number of padded pixels `N = H W`. White noise of variance
//!   `sigma^2` then has `E|N(w)|^2 = N sigma^2`.
//! - **Boundaries**: see [`boundary`]. By default ([`Boundary::Unknown`])
//!   the scene goes on beyond the frame and the pixels there are unknowns
//!   of the solve that no data term sees ([`operator`]); the padded grid is
//!   a fast (7-smooth, even) FFT size; the output has exactly the input's
//!   shape.
//! - **Precision**: `f32` data; the FFTs run in `f32` by default
//!   ([`Deconvolver<f64>`] for tests that need the last digits); sums that
//!   set parameters are in `f64`.
//! - **Intensity range**: results are not clipped here; the CLI clips to
//!   `[0, 1]` and reports how many values it clipped.
//! - **Parallelism**: rows and column blocks of every FFT pass run on the
//!   rayon pool; results do not depend on the number of threads.
//!
//! # Methods and their parameters
//!
//! Parameters live inside the method ([`Method`]), so a parameter cannot be
//! given to a method that does not use it; [`Method::solver`] fixes every
//! parameter for one channel ([`Solver`]).
//!
//! - [`Method::Wiener`]: `X = conj(H) Y / (|H|^2 + NSR)`, with a constant
//!   NSR ([`WienerNsr::Constant`]), or with `NSR(w) = (sigma^2 / a) L(w)`
//!   derived from the noise sigma and the image's own gradient energy under
//!   a `1/|w|^2` signal spectrum ([`WienerNsr::FromNoise`],
//!   [`laplacian_nsr_from_sigma`]).
//! - [`Method::HyperLaplacian`] (default, `alpha = 2/3`) and [`Method::Tv`]
//!   (`alpha = 1`): Krishnan and Fergus's half-quadratic splitting
//!   with data weight `lambda = c sigma^-1.25`
//!   ([`SparseParams::for_noise`]); `c` and the exponent were calibrated by a
//!   grid search on synthetic focus-sweep captures (the `calibrate` example:
//!   static IPSF R = 8 px on dead-leaves discs, text-like strokes and a
//!   Siemens star, 160 px, `sigma` = 0.005, 0.01, 0.02). The MAP weight of
//!   Gaussian noise would be `1/sigma^2`; with Krishnan and Fergus's short
//!   continuation the best weight falls more slowly with sigma.
//! - [`Method::RichardsonLucy`]: multiplicative updates, a fixed number of
//!   iterations; needs no noise level.
//!
//! When no noise level is given ([`Noise::Estimate`]), it is estimated per
//! channel with [`estimate_noise_sigma`].
//!
//! # Use
//!
//! A [`Kernel`] is validated once, when it is made. [`Deconvolver`] plans one
//! image shape, kernel and boundary and runs any method on it
//! ([`Deconvolver::run`]); [`deblur`] runs the same path per channel of an
//! image, tiling very large ones. Progress reports are optional
//! ([`RunOptions::progress`], [`deblur_with_progress`]).

pub mod bm3d;
mod bm3d_deconv;
pub mod boundary;
pub mod convolution;
mod deblur;
mod deconv;
mod kernel;
pub mod local;
mod method;
pub mod noise;
mod nsr;
pub mod operator;
pub mod reach;
pub mod repredict;
pub mod solvers;
pub mod space_variant;
pub mod sparse;
pub mod stats;
pub mod tile;

pub use boundary::Boundary;
pub use convolution::Convolution;
pub use deblur::{
    ChannelReport, DeblurOptions, DeblurReport, deblur, deblur_channel, deblur_with_progress,
};
pub use deconv::{Deconvolver, RunOptions};
pub use ipsf_core::fft::{Real, fast_size, time_fft_pair};
pub use kernel::Kernel;
pub use method::{Method, MethodKind, Noise, Solver, WienerNsr};
pub use noise::estimate_noise_sigma;
pub use nsr::{Nsr, laplacian_nsr_from_sigma};
pub use operator::{BlurOperator, DataTerm, FourierSolve, Reg};
pub use reach::{MAX_REACH_PX, REACH_TOLERANCE, filter_reach, solver_reach};
pub use solvers::CgPolicy;
pub use space_variant::{
    KernelField, SpaceVariantBlur, SpaceVariantDeconvolver, deblur_space_variant,
};
pub use sparse::{Shrink, SparseParams};
pub use stats::{gradient_energy, mean, variance};
