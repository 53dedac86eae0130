//! From a photograph to a sharp image: the one deblurring pipeline that
//! `ipsf deblur` and the Python package's `ipsf.deblur` both call, so the
//! two cannot drift apart.
//!
//! 1. **Read** ([`Photo::read`]): PNG, TIFF, `.npy`, JPEG or DNG, any of
//!    them through [`ipsf_core::io::read_decoded`]; or stored values
//!    already in memory ([`Photo::from_stored`]).
//! 2. **Saturated pixels** ([`Saturation`]): stored values at the top of
//!    the scale (by default 1, the format's maximum code), and for a DNG
//!    every pixel that depends on a clipped photosite, are unknown. The
//!    sparse prior leaves them out of the data (weight 0); Wiener and
//!    Richardson-Lucy treat them as data, and the report says so.
//! 3. **Linear light**: the stored values are decoded with the transfer
//!    function ([`ipsf_core::Transfer`]; a DNG is linear).
//! 4. **Noise** ([`noise::estimate`]): a given sigma (linear scale), or per
//!    channel the Poisson-Gaussian fit of Foi et al. 2008, whose RMS sigma
//!    sets the method's regularisation.
//! 5. **Kernel source** ([`KernelSource`]): a kernel array, the closed-form
//!    IPSF of a given radius (and motion), or the kernel(s) of a camera
//!    file at a depth: one kernel for a telecentric lens, a kernel field
//!    over the frame for a perspective lens swept toward the scene
//!    ([`camera_kernel_field`]).
//!    With a known motion ([`MotionSource`]: an image velocity, per-pixel
//!    speed-ratio and direction maps, or an object velocity through the
//!    camera), each cell gets the moving-point IPSF of its motion
//!    ([`motion_kernels`]).
//! 6. **Deblur** ([`deblur_photo`]): per channel with
//!    [`ipsf_restore::Deconvolver`] (tiled when large) or the
//!    space-variant deconvolver for a field.
//! 7. **Encode**: clipped to `[0, 1]` and encoded back with the input's
//!    transfer function unless the request names another.
//!
//! [`DeblurReport`] says what was done (kernel, noise, saturated pixels,
//! clipping) for the front ends to print or return.
//!
//! The front ends only convert their arguments: the files a kernel source
//! or a motion names are read here ([`KernelSpec::load`],
//! [`read_motion_map`]), and [`params`] has the one snake-case naming of
//! the parameters (which the command line spells as flags), the method
//! with the noise-weights rule and the kernel side.

pub mod deblur;
pub mod input;
pub mod kernels;
pub mod motion;
pub mod noise;
pub mod params;

pub use deblur::{DeblurReport, DeblurRequest, deblur_photo};
pub use input::{Photo, Saturation};
pub use kernels::{
    Crop, KernelParams, KernelSource, KernelSpec, KernelSummary, Kernels, camera_kernel_field,
    motion_kernel_field,
};
pub use motion::{MotionParams, MotionSource, motion_kernels, read_motion_map, sample_motion};
pub use noise::ChannelNoise;
