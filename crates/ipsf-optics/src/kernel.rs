//! The kernel a camera's captures are deblurred with, chosen once from the
//! capture mode: the simulator reports it with a capture
//! (`ipsf_sim::deblur_kernel`, `kernel.npy`) and the pipeline deblurs with
//! it (`ipsf_pipeline::KernelSource::Camera`, the static IPSF of each cell
//! before the sweep's radial motion is added).

use ipsf_core::Result;
use ipsf_psf::{Levin, LinearMotion, SizedKernel, Sizing, ipsf_analytic, levin, pillbox};

use crate::camera::{Camera, Capture};

/// The kernel of a static point at one depth, as its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DeblurKernel {
    /// Focus sweep: the static IPSF (`mu = 0`) of `R = s_b T / 2` at the
    /// depth and the depth's focus offset, clamped to `[-1, 1]`.
    Ipsf(LinearMotion),
    /// Levin: the parabolic kernel of a static point (zero object speed),
    /// with the static defocus pill box of the depth.
    Levin(Levin),
    /// Static capture: the pill box of the depth's blur radius, px.
    Pillbox {
        /// Blur radius, px.
        radius_px: f64,
    },
}

impl DeblurKernel {
    /// `ipsf`, `levin` or `pillbox`.
    pub fn kind(&self) -> &'static str {
        match self {
            DeblurKernel::Ipsf(_) => "ipsf",
            DeblurKernel::Levin(_) => "levin",
            DeblurKernel::Pillbox { .. } => "pillbox",
        }
    }

    /// Focus sweep: `R = s_b T / 2`; Levin: the static defocus radius;
    /// static: the pill-box radius, px.
    pub fn radius_px(&self) -> f64 {
        match self {
            DeblurKernel::Ipsf(m) => m.radius_px,
            DeblurKernel::Levin(p) => p.static_radius_px,
            DeblurKernel::Pillbox { radius_px } => *radius_px,
        }
    }

    /// The focus offset of the depth (focus sweep), else 0.
    pub fn focus_offset(&self) -> f64 {
        match self {
            DeblurKernel::Ipsf(m) => m.focus_offset,
            _ => 0.0,
        }
    }

    /// The kernel array ([`ipsf_analytic`], [`levin`] or [`pillbox`]).
    ///
    /// # Errors
    /// From the kernel constructors (sizes over the limits).
    pub fn kernel(&self, sizing: &Sizing) -> Result<SizedKernel> {
        match self {
            DeblurKernel::Ipsf(m) => ipsf_analytic(m, sizing),
            DeblurKernel::Levin(p) => levin(p, sizing),
            DeblurKernel::Pillbox { radius_px } => pillbox(*radius_px, sizing),
        }
    }
}

impl Camera {
    /// The kernel a capture of this camera at depth `depth_mm` is deblurred
    /// with ([`DeblurKernel`]): by the capture mode, the static IPSF, the
    /// Levin kernel of a static point or the pill box.
    pub fn deblur_kernel(&self, depth_mm: f64) -> DeblurKernel {
        match *self.capture() {
            Capture::FocusSweep { .. } => DeblurKernel::Ipsf(LinearMotion {
                radius_px: self.kernel_radius_px(depth_mm),
                mu: 0.0,
                angle_deg: 0.0,
                focus_offset: self.focus_offset(depth_mm).unwrap_or(0.0).clamp(-1.0, 1.0),
            }),
            Capture::Levin { max_speed_px_per_s } => DeblurKernel::Levin(Levin {
                // The a of docs/CONVENTIONS.md (px per exposure) is the
                // camera's S T.
                max_speed_px: max_speed_px_per_s * self.exposure_s(),
                object_speed_px: 0.0,
                static_radius_px: self.blur_radius_px(depth_mm, 0.0),
            }),
            Capture::Static => DeblurKernel::Pillbox {
                radius_px: self.blur_radius_px(depth_mm, 0.0),
            },
        }
    }
}
