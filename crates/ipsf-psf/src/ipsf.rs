//! The closed-form IPSF of a point in linear motion during a focus sweep,
//! integrated exactly over pixels.
//!
//! # Model
//!
//! Time `t` runs over `[-T/2, T/2]`; the point is in focus at
//! `t_f = F T / 2` (`F` = [`LinearMotion::focus_offset`]). With
//! `tau = t - t_f` in `[tau_min, tau_max] = [-(1 + F) T/2, (1 - F) T/2]`, the
//! point is imaged at `x = s_m tau v` relative to the kernel centre, as a
//! uniform disc of radius `s_b |tau|` and weight `dt / (T pi s_b^2 tau^2)`.
//! `R = s_b T / 2` is the blur radius at the ends of a centred exposure,
//! `mu = s_m / s_b`, and `v = (cos A, -sin A)` in array `(x, y)` coordinates.
//! The IPSF is the time integral of these discs:
//!
//! ```text
//! k(x) = 1 / (T pi s_b^2) integral 1[|x - s_m tau v| < s_b |tau|] dtau / tau^2.
//! ```
//!
//! # Closed form (the paper's Eq. 12-15, generalised to any mu and F)
//!
//! Write `x` in polar form `(rho, theta)` and `phi = theta - A`, the angle
//! between `x` and `v` (both measured counter-clockwise on screen). With
//! `u = 1 / tau` the condition becomes
//! `rho^2 u^2 - 2 s_m rho cos(phi) u - (s_b^2 - s_m^2) < 0`, i.e.
//! `u` in `(h_-/rho, h_+/rho)` with
//!
//! ```text
//! h_± = s_m cos(phi) ± sqrt(s_m^2 cos^2(phi) + s_b^2 - s_m^2)
//! ```
//!
//! (empty when the root is imaginary, which happens for `mu > 1` outside a
//! cone about `±v`). As `dtau / tau^2 = |du|`,
//! `k = |(h_-/rho, h_+/rho) ∩ U| / (T pi s_b^2)` with
//! `U = (-inf, 1/tau_min] ∪ [1/tau_max, +inf)`. In units of `R`
//! (`rho' = rho / R`, `eta_± = h_± / s_b`, `k_± = 1 ∓ F`) this is
//!
//! ```text
//! k = L / (2 pi R^2),  L = |(eta_-/rho', eta_+/rho') ∩ ((-inf, -1/k_-] ∪ [1/k_+, inf))|.
//! ```
//!
//! For `mu = 0`, `F = 0` it reduces to the static form
//! `k(r) = (1/(pi R)) (1/r - 1/R)` for `r < R`. The support is the union of
//! the convex hulls of the origin with the discs at the two ends of the
//! exposure: centre `mu k_+ R v`, radius `k_+ R` and centre `-mu k_- R v`,
//! radius `k_- R`. The tail of the kernel lies on the side of the end of the
//! exposure farthest from the focus time: for `F > 0` (in focus late) the
//! large early discs lie behind the motion, on the `-v` side.
//!
//! # Pixel integration
//!
//! `g(rho') = rho' L` is piecewise linear in `rho'` for fixed `phi`, with
//! breakpoints on the two end circles, so its radial antiderivative
//! `H(rho', phi) = integral_0^rho' g` is closed-form. By Green's theorem in
//! polar coordinates the integral of `k` over a pixel square is
//! `(1 / 2 pi) ∮ H(rho'(s), phi(s)) dtheta` around the square's boundary; the
//! `1/r` singularity at the centre is absorbed exactly by the radial
//! antiderivative (the centre pixel's boundary simply winds once around it).
//! Each grid edge's integral is computed once and shared by its two pixels.
//! Along an edge the integrand is smooth except where the edge crosses an
//! end circle (a kink) or, for `mu >= 1`, a boundary ray of the cone
//! (`sqrt` behaviour); edges are split there, a `sqrt` substitution removes
//! the ray singularity, and each piece is integrated by adaptive
//! Gauss-Kronrod (7, 15) to `1e-12`. Pixels outside the support are skipped
//! (they are exactly 0).

use ipsf_core::{Error, Kernel, Result};
use ndarray::Array2;
use rayon::prelude::*;

use crate::quad::integrate_adaptive;
use crate::sizing::{SizedKernel, Sizing, auto_side};

/// Smallest accepted `R`, px: below it the whole kernel lies in the centre
/// pixel to double precision (and coordinates in units of `R` would
/// overflow for far smaller values).
pub const MIN_RADIUS_PX: f64 = 1e-6;

/// Largest accepted `mu`: far beyond any focus-sweep use (the paper's range
/// is 0..2), and small enough that `mu^2` in the closed form stays exact
/// to double precision in the geometry.
pub const MAX_MU: f64 = 1e3;

/// Linear motion of a point during a centred focus sweep, in sensor pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearMotion {
    /// `R = s_b T / 2`, the blur radius at the ends of the exposure for a
    /// point in focus at mid-exposure, in pixels. Must be finite and > 0.
    pub radius_px: f64,
    /// Speed ratio `mu = |s_m| / s_b` (finite, >= 0).
    pub mu: f64,
    /// Direction of motion in degrees, counter-clockwise on screen
    /// (`(cos A, -sin A)` in array `(x, y)` coordinates; 90 points up).
    pub angle_deg: f64,
    /// Focus offset `F = t_f / (T/2)` in `[-1, 1]` (0: in focus at
    /// mid-exposure).
    pub focus_offset: f64,
}

impl LinearMotion {
    /// A static point in focus at mid-exposure: `mu = 0`, `F = 0`.
    pub fn static_point(radius_px: f64) -> Self {
        LinearMotion {
            radius_px,
            mu: 0.0,
            angle_deg: 0.0,
            focus_offset: 0.0,
        }
    }

    /// Checks every parameter.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the parameter: radius not finite or below
    /// [`MIN_RADIUS_PX`], mu not finite, negative or above [`MAX_MU`], angle
    /// not finite, focus offset outside `[-1, 1]`.
    pub fn validate(&self) -> Result<()> {
        if !(self.radius_px.is_finite() && self.radius_px > 0.0) {
            return Err(Error::invalid(
                "radius",
                format!("must be a finite number > 0 px, got {:?}", self.radius_px),
            ));
        }
        if self.radius_px < MIN_RADIUS_PX {
            return Err(Error::invalid(
                "radius",
                format!(
                    "{:?} px is below {MIN_RADIUS_PX:?} px, where the kernel is one pixel to double precision",
                    self.radius_px
                ),
            ));
        }
        if self.mu > MAX_MU {
            return Err(Error::invalid(
                "mu",
                format!("{:?} is above the supported {MAX_MU}", self.mu),
            ));
        }
        if !(self.mu.is_finite() && self.mu >= 0.0) {
            return Err(Error::invalid(
                "mu",
                format!(
                    "must be a finite number >= 0 (reverse the motion with the angle), got {:?}",
                    self.mu
                ),
            ));
        }
        if !self.angle_deg.is_finite() {
            return Err(Error::invalid(
                "angle",
                format!("must be finite, got {:?}", self.angle_deg),
            ));
        }
        if !(self.focus_offset.is_finite() && (-1.0..=1.0).contains(&self.focus_offset)) {
            return Err(Error::invalid(
                "focus_offset",
                format!("must be in [-1, 1], got {:?}", self.focus_offset),
            ));
        }
        Ok(())
    }

    /// Half-width in pixels of a square about the centre holding the whole
    /// support: the extents of the two end discs (and of the centre).
    pub fn support_half_extent_px(&self) -> f64 {
        let g = Geometry::new(self);
        let e = g
            .ends
            .iter()
            .map(|d| (d.centre.0.abs() + d.radius).max(d.centre.1.abs() + d.radius))
            .fold(0.0, f64::max);
        e * self.radius_px
    }

    /// The IPSF density `k` at `(x_px, y_px)` (array coordinates relative to
    /// the kernel centre, y down), per square pixel: the interval form of the
    /// module docs. Infinite at the centre.
    pub fn density(&self, x_px: f64, y_px: f64) -> f64 {
        let g = Geometry::new(self);
        let (x, y) = (x_px / self.radius_px, -y_px / self.radius_px);
        let rho = x.hypot(y);
        if rho == 0.0 {
            return f64::INFINITY;
        }
        let Some((em, ep)) = g.etas(x, y, rho) else {
            return 0.0;
        };
        let (lo, hi) = (em / rho, ep / rho);
        let pos = if g.k_plus > 0.0 {
            (hi - lo.max(1.0 / g.k_plus)).max(0.0)
        } else {
            0.0
        };
        let neg = if g.k_minus > 0.0 {
            (hi.min(-1.0 / g.k_minus) - lo).max(0.0)
        } else {
            0.0
        };
        (pos + neg) / (2.0 * std::f64::consts::PI * self.radius_px * self.radius_px)
    }
}

/// A disc in units of `R`, math frame (X right, Y up).
#[derive(Clone, Copy, Debug)]
struct Disc {
    centre: (f64, f64),
    radius: f64,
}

/// Everything about a [`LinearMotion`] that pixel integration needs, in
/// units of `R` and in a math frame (X right, Y up, so that `theta` is
/// counter-clockwise on screen).
#[derive(Clone, Debug)]
struct Geometry {
    mu: f64,
    /// Direction of motion `(cos A, sin A)` in the math frame.
    v: (f64, f64),
    /// `k_+ = 1 - F` and `k_- = 1 + F`: the lengths of the time spans after
    /// and before the focus time, in units of `T/2`.
    k_plus: f64,
    k_minus: f64,
    /// End discs of the exposure: after the focus time (`+v`) and before it.
    ends: [Disc; 2],
    /// For `mu >= 1`, the directions of the two lines through the centre
    /// that bound the cone where `h_±` are real.
    cone_lines: Vec<(f64, f64)>,
}

impl Geometry {
    fn new(m: &LinearMotion) -> Self {
        let a = m.angle_deg.to_radians();
        let v = (a.cos(), a.sin());
        let (kp, km) = (1.0 - m.focus_offset, 1.0 + m.focus_offset);
        let ends = [
            Disc {
                centre: (m.mu * kp * v.0, m.mu * kp * v.1),
                radius: kp,
            },
            Disc {
                centre: (-m.mu * km * v.0, -m.mu * km * v.1),
                radius: km,
            },
        ];
        let mut cone_lines = Vec::new();
        if m.mu >= 1.0 {
            // h_± are real where cos^2(phi) >= (mu^2 - 1) / mu^2.
            let phi0 = ((m.mu * m.mu - 1.0).sqrt() / m.mu).acos();
            for s in [phi0, -phi0] {
                cone_lines.push(((a + s).cos(), (a + s).sin()));
            }
        }
        Geometry {
            mu: m.mu,
            v,
            k_plus: kp,
            k_minus: km,
            ends,
            cone_lines,
        }
    }

    /// `(eta_-, eta_+)` at the point `(x, y)` (math frame, `rho = |(x, y)| > 0`),
    /// or `None` where they are not real.
    #[inline]
    fn etas(&self, x: f64, y: f64, rho: f64) -> Option<(f64, f64)> {
        let c = (x * self.v.0 + y * self.v.1) / rho;
        let mc = self.mu * c;
        let d = mc * mc + 1.0 - self.mu * self.mu;
        if d <= 0.0 {
            return None;
        }
        let s = d.sqrt();
        Some((mc - s, mc + s))
    }

    /// The radial antiderivative `H(rho', phi) = integral_0^rho' rho L drho`
    /// at `(x, y)` (module docs).
    #[inline]
    fn radial_antiderivative(&self, x: f64, y: f64) -> f64 {
        let rho = (x * x + y * y).sqrt();
        if rho == 0.0 {
            return 0.0;
        }
        let Some((em, ep)) = self.etas(x, y, rho) else {
            return 0.0;
        };
        side_antiderivative(ep, em, self.k_plus, rho)
            + side_antiderivative(-em, -ep, self.k_minus, rho)
    }

    /// Support of the kernel within the horizontal strip `[y0, y1]` (math
    /// frame, units of R): up to two X intervals.
    fn strip_support(&self, y0: f64, y1: f64) -> [Option<(f64, f64)>; 2] {
        [
            hull_strip_range(self.ends[0], y0, y1),
            hull_strip_range(self.ends[1], y0, y1),
        ]
    }

    /// Integral of `H dtheta` along the grid edge at the fixed coordinate
    /// `fixed` (Y for a horizontal edge, X for a vertical one) from `a` to
    /// `b` (`a < b`) in the other coordinate.
    fn edge_integral(&self, horizontal: bool, fixed: f64, a: f64, b: f64) -> f64 {
        // Per-edge absolute tolerance on integral H dtheta (total 2 pi).
        const TOL: f64 = 1e-12;
        let point = |s: f64| if horizontal { (s, fixed) } else { (fixed, s) };
        // dtheta/ds along the edge: -Y/rho^2 for increasing X, X/rho^2 for
        // increasing Y.
        let f = |s: f64| {
            let (x, y) = point(s);
            let jac = if horizontal { -fixed } else { fixed } / (x * x + y * y);
            self.radial_antiderivative(x, y) * jac
        };
        // Breakpoints: crossings of the end circles (kinks of H) and of the
        // cone lines (sqrt behaviour; flagged for substitution).
        let mut cuts: Vec<(f64, bool)> = Vec::with_capacity(8);
        for d in &self.ends {
            if d.radius <= 0.0 {
                continue;
            }
            let (qa, qb) = if horizontal {
                d.centre
            } else {
                (d.centre.1, d.centre.0)
            };
            let h2 = d.radius * d.radius - (fixed - qb) * (fixed - qb);
            if h2 > 0.0 {
                let h = h2.sqrt();
                cuts.push((qa - h, false));
                cuts.push((qa + h, false));
            }
        }
        for &(dx, dy) in &self.cone_lines {
            let (along, across) = if horizontal { (dx, dy) } else { (dy, dx) };
            if across != 0.0 {
                cuts.push((fixed * along / across, true));
            }
        }
        cuts.retain(|&(s, _)| s > a && s < b);
        cuts.sort_by(|p, q| p.0.total_cmp(&q.0));
        let mut nodes = Vec::with_capacity(cuts.len() + 2);
        nodes.push((a, false));
        nodes.extend(cuts);
        nodes.push((b, false));
        let mut total = 0.0;
        for w in nodes.windows(2) {
            let ((s0, t0), (s1, t1)) = (w[0], w[1]);
            total += integrate_piece(&f, s0, t0, s1, t1, TOL);
        }
        total
    }
}

/// Integral of `f` over `[s0, s1]`, where an end flagged `true` may carry a
/// `sqrt(|s - end|)` behaviour, removed by `s = end ± (s1 - s0) sigma^2`.
fn integrate_piece(
    f: &impl Fn(f64) -> f64,
    s0: f64,
    sing0: bool,
    s1: f64,
    sing1: bool,
    tol: f64,
) -> f64 {
    let len = s1 - s0;
    match (sing0, sing1) {
        (false, false) => integrate_adaptive(f, s0, s1, tol),
        (true, false) => integrate_adaptive(|q| f(s0 + len * q * q) * 2.0 * len * q, 0.0, 1.0, tol),
        (false, true) => integrate_adaptive(|q| f(s1 - len * q * q) * 2.0 * len * q, 0.0, 1.0, tol),
        (true, true) => {
            let mid = 0.5 * (s0 + s1);
            integrate_piece(f, s0, true, mid, false, 0.5 * tol)
                + integrate_piece(f, mid, false, s1, true, 0.5 * tol)
        }
    }
}

/// `integral_0^rho [a - max(b, r / k)]_+ dr`: the radial antiderivative of
/// one side (`tau > 0` with `a = eta_+, b = eta_-, k = k_+`, or `tau < 0`
/// with `a = -eta_-, b = -eta_+, k = k_-`). The integrand is `a - b` up to
/// `r_1 = k max(b, 0)`, then `a - r / k` down to 0 at `r_2 = k a`.
#[inline]
fn side_antiderivative(a: f64, b: f64, k: f64, rho: f64) -> f64 {
    if k <= 0.0 || a <= 0.0 {
        return 0.0;
    }
    let r1 = b.max(0.0) * k;
    if rho <= r1 {
        return (a - b) * rho;
    }
    let m = rho.min(a * k);
    (a - b) * r1 + a * (m - r1) - (m * m - r1 * r1) / (2.0 * k)
}

/// X range of `hull({0} ∪ disc) ∩ {y0 <= Y <= y1}`, or `None` if empty.
fn hull_strip_range(d: Disc, y0: f64, y1: f64) -> Option<(f64, f64)> {
    if d.radius <= 0.0 {
        return None;
    }
    let (qx, qy) = d.centre;
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let dy = if qy < y0 {
        y0 - qy
    } else if qy > y1 {
        qy - y1
    } else {
        0.0
    };
    if dy < d.radius {
        let w = (d.radius * d.radius - dy * dy).sqrt();
        lo = qx - w;
        hi = qx + w;
    }
    let dist = qx.hypot(qy);
    if dist > d.radius {
        // The hull adds the triangle of the centre and the two tangent points.
        let l = (dist * dist - d.radius * d.radius).sqrt();
        let beta = qy.atan2(qx);
        let alpha = (d.radius / dist).asin();
        let tri = [
            (0.0, 0.0),
            (l * (beta + alpha).cos(), l * (beta + alpha).sin()),
            (l * (beta - alpha).cos(), l * (beta - alpha).sin()),
        ];
        for k in 0..3 {
            let (p, q) = (tri[k], tri[(k + 1) % 3]);
            if p.1 >= y0 && p.1 <= y1 {
                lo = lo.min(p.0);
                hi = hi.max(p.0);
            }
            for yc in [y0, y1] {
                if (p.1 - yc) * (q.1 - yc) < 0.0 {
                    let x = p.0 + (q.0 - p.0) * (yc - p.1) / (q.1 - p.1);
                    lo = lo.min(x);
                    hi = hi.max(x);
                }
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// The pixel-integrated closed-form IPSF of [`LinearMotion`] (module docs).
///
/// Without a size, the kernel holds the whole support; a smaller size
/// truncates it (renormalised; the cut fraction is returned). Rows are
/// computed in parallel on the current rayon pool.
///
/// # Errors
/// [`Error::Invalid`] for bad parameters or size, [`Error::TooLarge`] for a
/// kernel above the limits.
pub fn ipsf_analytic(motion: &LinearMotion, sizing: &Sizing) -> Result<SizedKernel> {
    motion.validate()?;
    let extent = motion.support_half_extent_px();
    let n = sizing.resolve(extent)?;
    Ok(SizedKernel::renormalised(
        analytic_window(motion, n),
        auto_side(extent)?,
    ))
}

/// The pixel integrals of the IPSF on the `n x n` window about the centre,
/// before renormalisation (they sum to 1 up to quadrature error when the
/// window holds the support). `motion` must be valid.
pub(crate) fn analytic_window(motion: &LinearMotion, n: usize) -> Kernel {
    let g = Geometry::new(motion);
    let r = motion.radius_px;
    let c = (n / 2) as f64;
    // Boundary lines in units of R: horizontal line k (top of array row k)
    // at math Y = (c - k + 1/2) / R; vertical line l (left of column l) at
    // X = (l - c - 1/2) / R.
    let ylin = |k: usize| (c - k as f64 + 0.5) / r;
    let xlin = |l: usize| (l as f64 - c - 0.5) / r;
    // Candidate pixels: those meeting the support (widened by 1e-9 px
    // against rounding; an empty pixel computed by mistake comes out ~0).
    let pad = 1e-9 / r;
    let cand: Vec<Vec<bool>> = (0..n)
        .map(|i| {
            let mut row = vec![false; n];
            for (lo, hi) in g
                .strip_support(ylin(i + 1) - pad, ylin(i) + pad)
                .into_iter()
                .flatten()
            {
                for (j, slot) in row.iter_mut().enumerate() {
                    if xlin(j + 1) > lo - pad && xlin(j) < hi + pad {
                        *slot = true;
                    }
                }
            }
            row
        })
        .collect();
    let is_cand = |i: usize, j: usize| cand[i][j];
    // Horizontal edge integrals eh[k][j] (line k, column j, X increasing),
    // needed when a pixel above or below is a candidate.
    let eh: Vec<Vec<f64>> = (0..=n)
        .into_par_iter()
        .map(|k| {
            (0..n)
                .map(|j| {
                    let needed = (k > 0 && is_cand(k - 1, j)) || (k < n && is_cand(k, j));
                    if needed {
                        g.edge_integral(true, ylin(k), xlin(j), xlin(j + 1))
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    // Vertical edge integrals ev[i][l] (row i, line l, Y increasing).
    let ev: Vec<Vec<f64>> = (0..n)
        .into_par_iter()
        .map(|i| {
            (0..=n)
                .map(|l| {
                    let needed = (l > 0 && is_cand(i, l - 1)) || (l < n && is_cand(i, l));
                    if needed {
                        g.edge_integral(false, xlin(l), ylin(i + 1), ylin(i))
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    let inv_2pi = 1.0 / (2.0 * std::f64::consts::PI);
    let mut k: Kernel = Array2::zeros((n, n));
    for ((i, j), out) in k.indexed_iter_mut() {
        if is_cand(i, j) {
            // Counter-clockwise: bottom (line i+1) forward, right (line j+1)
            // upward, top (line i) backward, left (line j) downward.
            let v = (eh[i + 1][j] + ev[i][j + 1] - eh[i][j] - ev[i][j]) * inv_2pi;
            *out = v.max(0.0);
        }
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn motion(r: f64, mu: f64, a: f64, f: f64) -> LinearMotion {
        LinearMotion {
            radius_px: r,
            mu,
            angle_deg: a,
            focus_offset: f,
        }
    }

    #[test]
    fn density_reduces_to_static_form() {
        let m = LinearMotion::static_point(7.0);
        for (x, y) in [(0.3, 0.0), (1.0, 2.0), (-3.0, 4.0), (0.0, -6.9), (5.0, 5.0)] {
            let r: f64 = f64::hypot(x, y);
            let want = if r < 7.0 {
                (1.0 / r - 1.0 / 7.0) / (PI * 7.0)
            } else {
                0.0
            };
            assert!((m.density(x, y) - want).abs() < 1e-14, "({x},{y})");
        }
    }

    /// Brute force: the time integral of the indicator of the disc, by the
    /// midpoint rule on a fine grid in t (T = 1, s_b = 2R).
    fn density_by_time_sampling(m: &LinearMotion, x: f64, y: f64) -> f64 {
        let sb = 2.0 * m.radius_px;
        let sm = m.mu * sb;
        let a = m.angle_deg.to_radians();
        let (vx, vy) = (a.cos(), -a.sin());
        let tf = 0.5 * m.focus_offset;
        let n = 400_000;
        let mut acc = 0.0;
        for i in 0..n {
            let t = -0.5 + (i as f64 + 0.5) / n as f64;
            let tau = t - tf;
            let (dx, dy) = (x - sm * tau * vx, y - sm * tau * vy);
            if dx * dx + dy * dy < sb * sb * tau * tau {
                acc += 1.0 / (PI * sb * sb * tau * tau);
            }
        }
        acc / n as f64
    }

    #[test]
    fn density_matches_time_integral() {
        for m in [
            motion(5.0, 0.6, 30.0, 0.0),
            motion(5.0, 1.6, 200.0, 0.4),
            motion(4.0, 0.9, 90.0, -0.7),
        ] {
            for (x, y) in [
                (1.3, -0.4),
                (-2.0, 1.5),
                (0.5, 3.1),
                (2.5, 2.5),
                (-4.0, -1.0),
            ] {
                let want = density_by_time_sampling(&m, x, y);
                let got = m.density(x, y);
                assert!(
                    (got - want).abs() < 1e-4 * want.max(1e-3),
                    "{m:?} at ({x},{y}): {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn radial_antiderivative_differentiates_to_rho_l() {
        for m in [
            motion(1.0, 0.3, 10.0, 0.2),
            motion(1.0, 1.3, 70.0, -0.5),
            motion(1.0, 2.0, 135.0, 1.0),
        ] {
            let g = Geometry::new(&m);
            for phi in [0.1f64, 0.5, 1.9, 3.0, 4.4] {
                let th = phi + m.angle_deg.to_radians();
                for rho in [0.05, 0.3, 0.8, 1.4, 2.5] {
                    let h = 1e-6;
                    let at = |r: f64| g.radial_antiderivative(r * th.cos(), r * th.sin());
                    let deriv = (at(rho + h) - at(rho - h)) / (2.0 * h);
                    // density() takes array coordinates (y down).
                    let want = rho * m.density(rho * th.cos(), -rho * th.sin()) * 2.0 * PI;
                    assert!(
                        (deriv - want).abs() < 1e-6,
                        "{m:?} phi {phi} rho {rho}: {deriv} vs {want}"
                    );
                }
            }
        }
    }

    /// Integral of the static closed form `k(r) = (1/(pi R))(1/r - 1/R)`
    /// over the cell `[x0, x1] x [y0, y1]` by 2-D Gauss-Legendre on a
    /// quadtree: cells containing the centre use the Duffy transform (four
    /// triangles with apex at the centre, mapped to squares, which cancels
    /// the 1/r singularity); cells cut by the circle `r = R` are split down
    /// to 1/256 px; cells near the centre are split until small relative to
    /// their distance.
    fn static_cell_reference(r: f64, x0: f64, x1: f64, y0: f64, y1: f64, depth: u32) -> f64 {
        let (gx, gw) = crate::quad::gauss_legendre(6);
        let k = |x: f64, y: f64| {
            let d = x.hypot(y);
            if d < r {
                (1.0 / d - 1.0 / r) / (PI * r)
            } else {
                0.0
            }
        };
        let tensor = |x0: f64, x1: f64, y0: f64, y1: f64| {
            let mut s = 0.0;
            for (a, wa) in gx.iter().zip(&gw) {
                for (b, wb) in gx.iter().zip(&gw) {
                    let x = 0.5 * (x0 + x1) + 0.5 * (x1 - x0) * a;
                    let y = 0.5 * (y0 + y1) + 0.5 * (y1 - y0) * b;
                    s += wa * wb * k(x, y);
                }
            }
            s * 0.25 * (x1 - x0) * (y1 - y0)
        };
        if x0 < 0.0 && x1 > 0.0 && y0 < 0.0 && y1 > 0.0 {
            // Duffy: triangle (0, p, q) -> x = u (p + w (q - p)), jacobian u |p x (q - p)|.
            // The w integrand 1/|p + w (q - p)| has complex poles close to the
            // interval, hence a high order in w (the u integrand is linear).
            let (hx, hw) = crate::quad::gauss_legendre(40);
            let corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)];
            let mut s = 0.0;
            for e in 0..4 {
                let (p, q) = (corners[e], corners[(e + 1) % 4]);
                let det = (p.0 * (q.1 - p.1) - p.1 * (q.0 - p.0)).abs();
                for (a, wa) in gx.iter().zip(&gw) {
                    for (b, wb) in hx.iter().zip(&hw) {
                        let (u, w) = (0.5 * (1.0 + a), 0.5 * (1.0 + b));
                        let (x, y) = (u * (p.0 + w * (q.0 - p.0)), u * (p.1 + w * (q.1 - p.1)));
                        s += 0.25 * wa * wb * k(x, y) * u * det;
                    }
                }
            }
            return s;
        }
        let size = x1 - x0;
        let nx = if x0 < 0.0 && x1 > 0.0 {
            0.0
        } else {
            x0.abs().min(x1.abs())
        };
        let ny = if y0 < 0.0 && y1 > 0.0 {
            0.0
        } else {
            y0.abs().min(y1.abs())
        };
        let dmin = nx.hypot(ny);
        let dmax = x0.abs().max(x1.abs()).hypot(y0.abs().max(y1.abs()));
        let cut = dmin < r && dmax > r;
        if depth < 8 && (cut || dmin < 3.0 * size) {
            let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            return static_cell_reference(r, x0, xm, y0, ym, depth + 1)
                + static_cell_reference(r, xm, x1, y0, ym, depth + 1)
                + static_cell_reference(r, x0, xm, ym, y1, depth + 1)
                + static_cell_reference(r, xm, x1, ym, y1, depth + 1);
        }
        tensor(x0, x1, y0, y1)
    }

    #[test]
    fn static_kernel_equals_closed_form_integral() {
        for r in [2.0, 4.3] {
            let k = ipsf_analytic(&LinearMotion::static_point(r), &Sizing::auto())
                .unwrap()
                .kernel;
            let c = (k.nrows() / 2) as f64;
            let mut l1 = 0.0;
            let mut worst: f64 = 0.0;
            for ((i, j), &v) in k.indexed_iter() {
                let (x, y) = (j as f64 - c, i as f64 - c);
                let want = static_cell_reference(r, x - 0.5, x + 0.5, y - 0.5, y + 0.5, 0);
                l1 += (v - want).abs();
                worst = worst.max((v - want).abs());
            }
            // The issue asks for 1e-4; both sides reach ~1e-11.
            assert!(l1 < 1e-9, "R = {r}: L1 {l1}, worst pixel {worst}");
            // Centre pixel in closed form: the square's boundary distance
            // rho_e(theta) has integral 4 ln(1 + sqrt 2) and rho_e^2 has 2
            // (twice the area), so the pixel holds (4 ln(1 + sqrt 2) - 1/R) / (pi R).
            let ci = k.nrows() / 2;
            let exact = (4.0 * (1.0 + 2f64.sqrt()).ln() - 1.0 / r) / (PI * r);
            assert!((k[[ci, ci]] - exact).abs() < 1e-13);
        }
    }

    fn kernel(m: LinearMotion) -> Kernel {
        ipsf_analytic(&m, &Sizing::auto()).unwrap().kernel
    }

    fn max_diff(a: &Kernel, b: &Kernel) -> f64 {
        assert_eq!(a.dim(), b.dim());
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn static_kernel_has_square_symmetry() {
        for r in [2.5, 6.0] {
            let k = kernel(LinearMotion::static_point(r));
            let rot = k.t().slice(ndarray::s![.., ..;-1]).to_owned();
            assert!(max_diff(&k, &rot) < 1e-13);
            assert!(max_diff(&k, &k.slice(ndarray::s![..;-1, ..]).to_owned()) < 1e-13);
            assert!(max_diff(&k, &k.slice(ndarray::s![.., ..;-1]).to_owned()) < 1e-13);
            assert!(max_diff(&k, &k.t().to_owned()) < 1e-13);
        }
    }

    #[test]
    fn reversed_motion_is_point_reflection() {
        for (mu, a, f) in [(0.7, 20.0, 0.0), (1.3, 75.0, 0.5), (0.4, 250.0, -0.8)] {
            let k = kernel(motion(4.0, mu, a, f));
            let back = kernel(motion(4.0, mu, a + 180.0, f));
            let flipped = back.slice(ndarray::s![..;-1, ..;-1]).to_owned();
            assert!(max_diff(&k, &flipped) < 1e-12, "mu {mu} angle {a} F {f}");
        }
    }

    /// Mean and variance of row and column offsets from the centre element.
    fn moments(k: &Kernel) -> [f64; 4] {
        let c = (k.nrows() / 2) as f64;
        let (mut mx, mut my, mut sx, mut sy) = (0.0, 0.0, 0.0, 0.0);
        for ((i, j), &v) in k.indexed_iter() {
            let (x, y) = (j as f64 - c, i as f64 - c);
            mx += v * x;
            my += v * y;
            sx += v * x * x;
            sy += v * y * y;
        }
        [mx, my, sx - mx * mx, sy - my * my]
    }

    #[test]
    fn angle_convention_and_tail_side() {
        // 90 degrees: the motion is vertical, so is the elongation.
        let [mx, my, vx, vy] = moments(&kernel(motion(6.0, 0.8, 90.0, 0.0)));
        assert!(vy > 1.3 * vx, "var y {vy} vs var x {vx}");
        assert!(
            mx.abs() < 1e-12 && my.abs() < 1e-12,
            "F = 0 is point-symmetric"
        );
        // In focus late (F > 0): the big early discs lie behind the motion,
        // i.e. below the centre for a point moving up. The centroid is the
        // time average of the disc centres, s_m mean(tau) v = -mu F R v, up
        // to the pixel rounding of the offsets.
        let (r, mu, f) = (6.0, 0.8, 0.5);
        let [mx, my, _, _] = moments(&kernel(motion(r, mu, 90.0, f)));
        assert!(mx.abs() < 1e-12);
        assert!(
            (my - mu * f * r).abs() < 0.02 * mu * f * r,
            "centroid y {my}, expected {}",
            mu * f * r
        );
        // At 0 degrees the same tail is on the left.
        let [mx, _, vx, vy] = moments(&kernel(motion(r, mu, 0.0, f)));
        assert!((mx + mu * f * r).abs() < 0.02 * mu * f * r && vx > vy);
    }

    #[test]
    fn truncation_reports_cut_mass() {
        let m = motion(5.0, 0.8, 30.0, 0.2);
        let full = kernel(m);
        let n = full.nrows();
        let t = ipsf_analytic(&m, &Sizing::fixed(7)).unwrap();
        let off = (n - 7) / 2;
        let inner: f64 = full.slice(ndarray::s![off..off + 7, off..off + 7]).sum();
        assert!((t.cut_fraction - (1.0 - inner)).abs() < 1e-10);
        assert!((t.kernel.sum() - 1.0).abs() < 1e-14);
        assert!(
            ipsf_analytic(&m, &Sizing::fixed(n + 2))
                .unwrap()
                .cut_fraction
                == 0.0
        );
    }

    #[test]
    fn rejects_bad_parameters() {
        for m in [
            motion(0.0, 0.5, 0.0, 0.0),
            motion(f64::NAN, 0.5, 0.0, 0.0),
            motion(3.0, -0.1, 0.0, 0.0),
            motion(3.0, f64::INFINITY, 0.0, 0.0),
            motion(3.0, 0.5, f64::NAN, 0.0),
            motion(3.0, 0.5, 0.0, 1.5),
            motion(1e-300, 0.5, 0.0, 0.0),
            motion(3.0, 1e300, 0.0, 0.0),
        ] {
            assert!(
                matches!(
                    ipsf_analytic(&m, &Sizing::auto()),
                    Err(Error::Invalid { .. })
                ),
                "{m:?}"
            );
        }
    }

    #[test]
    fn sums_to_one_and_non_negative() {
        for m in [
            motion(3.0, 0.0, 0.0, 0.0),
            motion(5.5, 0.8, 37.0, 0.3),
            motion(4.0, 1.0, 90.0, 0.0),
            motion(4.0, 1.6, 200.0, -0.6),
            motion(2.0, 2.0, 10.0, 1.0),
            motion(3.0, 0.5, 0.0, -1.0),
        ] {
            let n = auto_side(m.support_half_extent_px()).unwrap();
            let raw = analytic_window(&m, n);
            assert!((raw.sum() - 1.0).abs() < 1e-10, "{m:?}: sum {}", raw.sum());
            assert!(raw.iter().all(|&v| v >= 0.0));
            // A larger window adds nothing: the support fits.
            let wider = analytic_window(&m, n + 4);
            assert!((wider.sum() - raw.sum()).abs() < 1e-13);
            let k = ipsf_analytic(&m, &Sizing::auto()).unwrap();
            assert_eq!((k.cut_fraction, k.kernel.dim()), (0.0, (n, n)));
        }
    }
}
