//! Shared types of ipsf: images, kernels, errors, file I/O, limits,
//! cancellation ([`cancel`]), and the one 2-D FFT and convolution module
//! ([`fft`]).
//!
//! # Conventions
//!
//! - Arrays are row-major `ndarray` arrays indexed `[y][x]`; x grows right,
//!   y grows down. Pixel centres are at integer coordinates, pixel `(i, j)`
//!   covers `[j - 1/2, j + 1/2] x [i - 1/2, i + 1/2]`.
//! - Image intensities are linear `f32` in `[0, 1]`; 8-bit and 16-bit files
//!   are scaled by 255 and 65535. Colour images are processed per channel.
//! - A kernel is an odd `N x N` `f64` array whose centre element `(N/2, N/2)`
//!   is the point's position at its focus time; each element is the integral
//!   of the PSF over that pixel's square, and the array sums to 1.
//! - Angles are degrees, counter-clockwise on screen: direction
//!   `(cos a, -sin a)` in `(x, y)` array coordinates.

pub mod alloc;
pub mod cancel;
pub mod demosaic;
pub mod error;
pub mod fft;
pub mod image;
pub mod io;
pub mod limits;
pub mod transfer;

pub use error::{Error, Result};
pub use image::{Image, Kernel, Plane};
pub use limits::Limits;
pub use transfer::Transfer;
