//! ipsf: focus-sweep imaging with the integrated PSF (IPSF).
//!
//! The library follows the pipeline a user follows:
//!
//! - [`optics`]: lenses, sweeps, camera descriptions, pixel-unit quantities
//!   and the design tool (speed ratio over the frame, required sweep);
//! - [`psf`]: pill boxes, the IPSF (closed form and numeric), Levin's kernel;
//! - [`sim`]: scenes and the capture simulator;
//! - [`restore`]: deconvolution and noise estimation;
//! - [`pipeline`]: from a photograph to a sharp image (linear light,
//!   saturated pixels, noise model, kernel source, deblur, encode): what
//!   `ipsf deblur` runs;
//! - [`metrics`]: PSNR and SSIM;
//! - [`calib`]: the calibration target and the measurement of a camera's
//!   own kernel from a shot of it;
//! - [`experiments`]: the paper's experiments and the HTML report.
//!
//! [`core`] holds the shared image types, file I/O and errors.

pub use ipsf_calib as calib;
pub use ipsf_core as core;
pub use ipsf_experiments as experiments;
pub use ipsf_metrics as metrics;
pub use ipsf_optics as optics;
pub use ipsf_pipeline as pipeline;
pub use ipsf_psf as psf;
pub use ipsf_restore as restore;
pub use ipsf_sim as sim;
