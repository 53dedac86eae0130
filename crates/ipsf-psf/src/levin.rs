//! The motion-invariant kernel of Levin et al. 2008 (parabolic camera
//! motion), pixel-integrated.
//!
//! # Model
//!
//! Levin, Sand, Cho, Durand, Freeman, "Motion-Invariant Photography", ACM
//! SIGGRAPH 2008, doi:10.1145/1360612.1360670. With `T = 1` and `t` in
//! `[-1/2, 1/2]`, the camera moves horizontally by `x_c(t) = a t^2`, where
//! `a` = [`Levin::max_speed_px`] (px per exposure): its velocity `2 a t`
//! sweeps `[-a, a]`, so every horizontal object speed `|s| <= a` is tracked
//! at some instant. A point moving at `s` px per exposure along +x travels
//!
//! ```text
//! x(t) = s t - a t^2
//! ```
//!
//! on the sensor; the kernel centre is its position at `t = 0`. For `s = 0`
//! the support is `[-a/4, 0]` on the centre row with density
//! `1 / sqrt(a |x|)` (a `1/sqrt` peak at the centre, where the camera is at
//! rest). For `|s| < a` the same parabola is seen through a shifted time
//! window, so the kernel barely changes: it moves by `s^2 / (4 a)` and mass
//! `|s| / (2 a)` of the exposure moves between the two tails.
//!
//! # Pixel integration
//!
//! Without depth blur the kernel lies on the centre row (`y = 0` is inside
//! its pixel), and column `j` holds the time the point spends in
//! `[x_j - 1/2, x_j + 1/2]`: with `M(X) = |{t : x(t) >= X}|`, found from the
//! roots `t_± = (s ± sqrt(s^2 - 4 a X)) / (2 a)` of the quadratic clipped to
//! the exposure, the mass is `M(x_j - 1/2) - M(x_j + 1/2)`, exact.
//!
//! With a static depth pill box of radius `B`, the kernel is the time average
//! of exact pixel-integrated discs of radius `B` centred on `(x(t), 0)`,
//! computed by [`crate::numeric::ipsf_numeric`]. Its only error is that of
//! the time quadrature; at the default step control the L1 distance to a
//! 4x finer quadrature is below `1e-4` (see the tests).

use ipsf_core::{Error, Kernel, Result};
use ndarray::Array2;

use crate::numeric::{FnTrajectory, NumericOptions, ipsf_numeric};
use crate::sizing::{SizedKernel, Sizing, auto_side};

/// Time steps for the depth-blurred kernel: the centre moves at most 0.1 px
/// per piece (the radius is constant), 3 Gauss-Legendre nodes per piece.
const DEPTH_BLUR_STEPS: NumericOptions = NumericOptions {
    max_step_px: 0.1,
    max_rel_step: 1.0,
    min_step_px: 0.1,
    nodes: 3,
};

/// Largest accepted speed or radius, px: beyond any image, and small enough
/// that `s^2 - 4 a X` cannot overflow.
pub const MAX_PX: f64 = 1e9;

/// Smallest accepted `a`, px per exposure (the roots divide by `2a`).
pub const MIN_SPEED_PX: f64 = 1e-9;

/// Parameters of a Levin parabolic-motion kernel, in pixels per exposure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Levin {
    /// `a`: the largest object speed tracked, px per exposure (finite, > 0).
    pub max_speed_px: f64,
    /// `s`: the object's horizontal speed along +x, px per exposure (finite).
    pub object_speed_px: f64,
    /// `B`: radius of a static depth pill box, px (finite, >= 0; 0 for none).
    pub static_radius_px: f64,
}

impl Levin {
    /// Checks every parameter.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the parameter.
    pub fn validate(&self) -> Result<()> {
        for (what, v) in [
            ("max_speed", self.max_speed_px),
            ("object_speed", self.object_speed_px),
            ("radius_static", self.static_radius_px),
        ] {
            if v.abs() > MAX_PX {
                return Err(Error::invalid(
                    what,
                    format!("{v:?} px is beyond the supported {MAX_PX:e} px"),
                ));
            }
        }
        if !(self.max_speed_px.is_finite() && self.max_speed_px > MIN_SPEED_PX) {
            return Err(Error::invalid(
                "max_speed",
                format!(
                    "must be a finite number > {MIN_SPEED_PX:?} px per exposure, got {:?}",
                    self.max_speed_px
                ),
            ));
        }
        if !self.object_speed_px.is_finite() {
            return Err(Error::invalid(
                "object_speed",
                format!("must be finite, got {:?}", self.object_speed_px),
            ));
        }
        if !(self.static_radius_px.is_finite() && self.static_radius_px >= 0.0) {
            return Err(Error::invalid(
                "radius_static",
                format!(
                    "must be a finite number >= 0 px, got {:?}",
                    self.static_radius_px
                ),
            ));
        }
        Ok(())
    }

    /// `x(t) = s t - a t^2`, px.
    pub fn position_px(&self, t: f64) -> f64 {
        self.object_speed_px * t - self.max_speed_px * t * t
    }

    /// The range `[x_min, x_max]` of `x(t)` over the exposure, px.
    pub fn path_range_px(&self) -> (f64, f64) {
        let (s, a) = (self.object_speed_px, self.max_speed_px);
        let ends = (self.position_px(-0.5), self.position_px(0.5));
        let lo = ends.0.min(ends.1);
        // Vertex at t = s / (2a), inside the exposure for |s| <= a.
        let t_v = s / (2.0 * a);
        let hi = if t_v.abs() <= 0.5 {
            s * s / (4.0 * a)
        } else {
            ends.0.max(ends.1)
        };
        (lo, hi)
    }

    /// `M(X)`: the time (fraction of the exposure) during which `x(t) >= X`.
    fn time_at_or_beyond(&self, x: f64) -> f64 {
        let (s, a) = (self.object_speed_px, self.max_speed_px);
        let disc = s * s - 4.0 * a * x;
        if disc < 0.0 {
            return 0.0;
        }
        let r = disc.sqrt();
        let (t_lo, t_hi) = ((s - r) / (2.0 * a), (s + r) / (2.0 * a));
        (t_hi.min(0.5) - t_lo.max(-0.5)).max(0.0)
    }

    /// Exact time fraction the point spends in `[x0, x1]` (px).
    pub fn time_in_px(&self, x0: f64, x1: f64) -> f64 {
        (self.time_at_or_beyond(x0) - self.time_at_or_beyond(x1)).max(0.0)
    }
}

/// The pixel-integrated Levin kernel (module docs). Without a size, the
/// kernel holds the whole support; a smaller size truncates it
/// (renormalised; the cut fraction is returned).
///
/// # Errors
/// [`Error::Invalid`] for bad parameters or size, [`Error::TooLarge`] for a
/// kernel above the limits.
pub fn levin(p: &Levin, sizing: &Sizing) -> Result<SizedKernel> {
    p.validate()?;
    let (lo, hi) = p.path_range_px();
    let b = p.static_radius_px;
    let extent = lo.abs().max(hi.abs()) + b;
    if b > 0.0 {
        let a = p.max_speed_px;
        let s = p.object_speed_px;
        let traj = FnTrajectory {
            centre: move |t: f64| (s * t - a * t * t, 0.0),
            radius: move |_t: f64| b,
        };
        let n = sizing.resolve(extent)?;
        // Size the numeric kernel exactly like the line kernel.
        let k = ipsf_numeric(
            &traj,
            -0.5,
            0.5,
            &Sizing {
                size: Some(n),
                ..*sizing
            },
            &DEPTH_BLUR_STEPS,
        )?;
        let full_side = auto_side(extent)?;
        return Ok(SizedKernel {
            cut_fraction: if n < full_side { k.cut_fraction } else { 0.0 },
            kernel: k.kernel,
            full_side,
        });
    }
    let n = sizing.resolve(extent)?;
    let c = n / 2;
    let mut k: Kernel = Array2::zeros((n, n));
    for j in 0..n {
        let x = j as f64 - c as f64;
        k[[c, j]] = p.time_in_px(x - 0.5, x + 0.5);
    }
    Ok(SizedKernel::renormalised(k, auto_side(extent)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lv(a: f64, s: f64, b: f64) -> Levin {
        Levin {
            max_speed_px: a,
            object_speed_px: s,
            static_radius_px: b,
        }
    }

    #[test]
    fn static_object_has_sqrt_profile_on_minus_a_over_4() {
        for a in [8.0, 20.0, 33.0] {
            let k = levin(&lv(a, 0.0, 0.0), &Sizing::auto()).unwrap();
            assert_eq!(k.cut_fraction, 0.0);
            let (n, c) = (k.kernel.nrows(), k.kernel.nrows() / 2);
            assert_eq!(n, auto_side(a / 4.0).unwrap());
            assert!((k.kernel.sum() - 1.0).abs() < 1e-14);
            // Off the centre row: nothing.
            assert_eq!(
                k.kernel.iter().filter(|&&v| v != 0.0).count(),
                k.kernel.row(c).iter().filter(|&&v| v != 0.0).count()
            );
            for j in 0..n {
                let x = j as f64 - c as f64;
                // Closed form: density 1/sqrt(a |x|) on [-a/4, 0], so
                // [x0, x1] holds (2 / sqrt a)(sqrt(-x0) - sqrt(-x1)) after
                // clipping to the support.
                let (x0, x1) = ((x - 0.5).max(-a / 4.0), (x + 0.5).min(0.0));
                let want = if x0 < x1 {
                    2.0 / a.sqrt() * ((-x0).sqrt() - (-x1).sqrt())
                } else {
                    0.0
                };
                assert!(
                    (k.kernel[[c, j]] - want).abs() < 1e-14,
                    "a {a}, x {x}: {} vs {want}",
                    k.kernel[[c, j]]
                );
                if x > 0.0 || x < -a / 4.0 - 0.5 {
                    assert_eq!(k.kernel[[c, j]], 0.0);
                }
            }
        }
    }

    #[test]
    fn path_range_and_sums() {
        let p = lv(16.0, 6.0, 0.0);
        let (lo, hi) = p.path_range_px();
        assert!((hi - 36.0 / 64.0).abs() < 1e-15 && (lo - (-3.0 - 4.0)).abs() < 1e-15);
        for s in [-20.0, -16.0, -3.0, 0.5, 7.0, 16.0, 40.0] {
            let k = levin(&lv(16.0, s, 0.0), &Sizing::auto()).unwrap();
            assert!((k.kernel.sum() - 1.0).abs() < 1e-14);
            assert!(k.kernel.iter().all(|&v| v >= 0.0) && k.cut_fraction == 0.0);
            // Raw masses sum to the whole exposure.
            let (lo, hi) = lv(16.0, s, 0.0).path_range_px();
            assert!((lv(16.0, s, 0.0).time_in_px(lo - 1.0, hi + 1.0) - 1.0).abs() < 1e-14);
        }
    }

    /// Kernel of `p` with the path shifted by `dx` px (for alignment).
    fn line_masses(p: &Levin, n: usize, dx: f64) -> Vec<f64> {
        let c = (n / 2) as f64;
        (0..n)
            .map(|j| p.time_in_px(j as f64 - c - 0.5 - dx, j as f64 - c + 0.5 - dx))
            .collect()
    }

    #[test]
    fn object_speeds_inside_range_barely_change_the_kernel() {
        let a = 32.0;
        let n = 41;
        let base = line_masses(&lv(a, 0.0, 0.0), n, 0.0);
        for s in [-8.0, -2.0, 1.0, 4.0, 8.0] {
            // Aligned by the vertex shift s^2 / (4a): only the time window
            // moves, so at most |s| / (2a) of the exposure changes place and
            // the L1 distance is at most twice that.
            let k = line_masses(&lv(a, s, 0.0), n, -s * s / (4.0 * a));
            let l1: f64 = k.iter().zip(&base).map(|(x, y)| (x - y).abs()).sum();
            assert!(l1 <= s.abs() / a + 1e-12, "s = {s}: L1 {l1}");
            // Without the parabola (a static camera) the same motion is a box
            // of length |s|, at L1 distance 2 (1 - 1/|s|) from the s = 0 kernel.
            if s.abs() >= 4.0 {
                assert!(l1 < 0.2 * 2.0 * (1.0 - 1.0 / s.abs()), "s = {s}: L1 {l1}");
            }
        }
    }

    #[test]
    fn static_depth_blur_is_line_convolved_with_disc() {
        let p = lv(12.0, 2.0, 2.5);
        let k = levin(&p, &Sizing::auto()).unwrap();
        let n = k.kernel.nrows();
        assert_eq!(
            n,
            auto_side(3.0 + 2.5)
                .unwrap()
                .max(auto_side(p.path_range_px().0.abs() + 2.5).unwrap())
        );
        assert!((k.kernel.sum() - 1.0).abs() < 1e-13 && k.kernel.iter().all(|&v| v >= 0.0));
        // Symmetric about the centre row (the disc is).
        let flipped = k.kernel.slice(ndarray::s![..;-1, ..]).to_owned();
        assert!(
            k.kernel
                .iter()
                .zip(&flipped)
                .all(|(x, y)| (x - y).abs() < 1e-15)
        );
        // Column sums over rows = the 1-D line masses convolved with the
        // disc's column profile; check against a finer time quadrature.
        let fine_o = NumericOptions {
            max_step_px: 0.01,
            max_rel_step: 1.0,
            min_step_px: 0.01,
            nodes: 5,
        };
        let (a, s, b) = (p.max_speed_px, p.object_speed_px, p.static_radius_px);
        let traj = FnTrajectory {
            centre: move |t: f64| (s * t - a * t * t, 0.0),
            radius: move |_t: f64| b,
        };
        let fine = ipsf_numeric(&traj, -0.5, 0.5, &Sizing::fixed(n), &fine_o)
            .unwrap()
            .kernel;
        let l1: f64 = k.kernel.iter().zip(&fine).map(|(x, y)| (x - y).abs()).sum();
        assert!(l1 < 1e-5, "L1 to the fine quadrature {l1}");
    }

    #[test]
    fn truncation_and_errors() {
        let p = lv(40.0, 0.0, 0.0);
        let t = levin(&p, &Sizing::fixed(5)).unwrap();
        // Columns -2..=2 hold the time with |x| <= 2.5: t^2 <= 2.5 / 40.
        let want_kept = 2.0 * (2.5f64 / 40.0).sqrt();
        assert!((t.cut_fraction - (1.0 - want_kept)).abs() < 1e-14);
        for bad in [
            lv(0.0, 0.0, 0.0),
            lv(f64::NAN, 0.0, 0.0),
            lv(5.0, f64::INFINITY, 0.0),
            lv(5.0, 0.0, -1.0),
            lv(5.0, 1e300, 0.0),
            lv(1e-300, 0.0, 0.0),
        ] {
            assert!(
                matches!(levin(&bad, &Sizing::auto()), Err(Error::Invalid { .. })),
                "{bad:?}"
            );
        }
    }
}
