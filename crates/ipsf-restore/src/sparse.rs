//! The sparse-gradient (hyper-Laplacian / TV) prior: parameters and the
//! per-pixel shrinkage of the half-quadratic w-step, and the circular
//! difference operators both solvers share.

use ipsf_core::fft::Real;
use rayon::prelude::*;
use std::sync::OnceLock;

/// Parameters of [`crate::Deconvolver::sparse_prior`].
#[derive(Clone, Debug, PartialEq)]
pub struct SparseParams {
    /// Exponent of the gradient prior `|g|^alpha`, in `(0, 1]`; `2/3` is the
    /// hyper-Laplacian of Krishnan and Fergus, `1` total variation.
    pub alpha: f64,
    /// Weight of the data term, `lambda/2 ||k * x - y||^2`.
    pub lambda: f64,
    /// First `beta` of the continuation. By default 1 (Krishnan and Fergus).
    pub beta0: f64,
    /// `beta` grows by this factor per outer step. By default `2 sqrt 2`.
    pub beta_rate: f64,
    /// Last `beta`. By default 256.
    pub beta_max: f64,
    /// Alternations per `beta`. By default 1.
    pub inner_iterations: usize,
}

/// Calibrated `c` of `lambda = c sigma^-LAMBDA_EXPONENT` for `alpha = 2/3`
/// (see [`SparseParams::for_noise`]).
pub const LAMBDA_C_HYPER_LAPLACIAN: f64 = 8.0;
/// Calibrated `c` of `lambda = c sigma^-LAMBDA_EXPONENT` for total variation.
pub const LAMBDA_C_TV: f64 = 8.0;
/// Exponent of sigma in the calibrated data weight.
pub const LAMBDA_EXPONENT: f64 = 1.25;

impl SparseParams {
    /// The parameters for noise of standard deviation `sigma` (intensity in
    /// `[0, 1]`): `lambda = c sigma^-1.25` with `c` = [`LAMBDA_C_HYPER_LAPLACIAN`]
    /// or [`LAMBDA_C_TV`], calibrated on synthetic focus-sweep captures (see
    /// the crate docs; at sigma = 0.01, `lambda` = 2530). `sigma` is floored
    /// at `1e-4`.
    pub fn for_noise(alpha: f64, sigma: f64) -> Self {
        let c = if alpha >= 1.0 {
            LAMBDA_C_TV
        } else {
            LAMBDA_C_HYPER_LAPLACIAN
        };
        let s = sigma.max(1e-4);
        SparseParams {
            alpha,
            lambda: c * s.powf(-LAMBDA_EXPONENT),
            beta0: 1.0,
            beta_rate: 2.0 * std::f64::consts::SQRT_2,
            beta_max: 256.0,
            inner_iterations: 1,
        }
    }

    /// The `beta` schedule: `beta0, beta0 r, ...` while `<= beta_max` (at least one).
    pub fn betas(&self) -> Vec<f64> {
        let mut v = vec![self.beta0];
        let mut b = self.beta0 * self.beta_rate;
        while b <= self.beta_max * (1.0 + 1e-12) && self.beta_rate > 1.0 {
            v.push(b);
            b *= self.beta_rate;
        }
        v
    }
}

/// `argmin_w |w|^p + (1 / (2 t)) (w - v)^2` for `0 < p <= 1`, `t = 1/beta`:
/// the generalised shrinkage/thresholding of Zuo et al. 2013 ("A generalized
/// iterated shrinkage algorithm for non-convex sparse coding"):
///
/// - threshold `tau = (2 t (1-p))^(1/(2-p)) + t p (2 t (1-p))^((p-1)/(2-p))`;
///   `|v| <= tau` gives `w = 0`;
/// - else `w = sign(v) x` with `x` the root of `x - |v| + t p x^(p-1) = 0`
///   above the threshold (Zuo et al. iterate the fixed point
///   `x = |v| - t p x^(p-1)`; Newton's method converges faster near the threshold).
///
/// For `p = 1` this is soft thresholding, `w = sign(v) max(|v| - t, 0)`.
#[derive(Clone, Copy, Debug)]
pub struct Shrink {
    p: f64,
    t: f64,
    tau: f64,
    /// `p == 2/3` (to rounding): the root comes from the scaled quartic and
    /// [`quartic_roots`].
    hyper_laplacian: bool,
    /// `t^(-3/4)`: `z = |v| t^(-3/4)` is the scaled quartic's coefficient.
    inv_scale: f64,
    /// `t^(1/4)`: the root `u` of the quartic in `|v|` is `t^(1/4) U(z)`.
    root_scale: f64,
}

/// Most Newton iterations on the quartic of the `p = 2/3` case; they stop
/// earlier once a step is below `1e-7` of the root (the next error is then
/// about the square of that).
const QUARTIC_ITERATIONS: usize = 8;

/// Newton iterations for the root (quadratic convergence from `x = |v|`).
const SHRINK_ITERATIONS: usize = 5;

/// `z` at the threshold of the scaled quartic `U^4 - z U + 2/3`: the
/// `p = 2/3` threshold `tau = 2 (2 t / 3)^(3/4)` times `t^(-3/4)`, that is
/// `2 (2/3)^(3/4)` (a literal: the shrinkage reads it for every value;
/// checked against the formula by a test).
const QUARTIC_THRESHOLD_Z: f64 = 1.475_575_892_933_762_1;

/// Spacing in `z` of [`quartic_roots`]: linear interpolation between its
/// points starts Newton's method within `2e-4` of the root (relative, the
/// worst over the table), and 1.2 steps on average reach the stopping rule
/// (from `cbrt(z)`, 3.2).
const QUARTIC_TABLE_STEP: f64 = 1.0 / 32.0;

/// Points of [`quartic_roots`]: `z` from the threshold to 64 above it (larger
/// `z` starts from `cbrt(z)`, within `8.4e-4` of the root there).
const QUARTIC_TABLE_LEN: usize = 2049;

/// `U(z)`, the largest root of `U^4 - z U + 2/3 = 0`, at `z = z_tau + k h`
/// (`z_tau` = [`QUARTIC_THRESHOLD_Z`], `h` = [`QUARTIC_TABLE_STEP`]): one
/// table for every `t`, since with `u = t^(1/4) U` and `z = |v| t^(-3/4)` the
/// quartic `u^4 - |v| u + 2 t / 3` of any `t` is this one. Solved once by
/// Newton's method from `cbrt(z)` to rounding. Above the threshold `4 U^3 > z`
/// (the two positive roots meet at `z = 4 (2/9)^(3/4) = 1.29`, below it), so
/// `U` is smooth on the table.
fn quartic_roots() -> &'static [f64] {
    static TABLE: OnceLock<Vec<f64>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let z_tau = QUARTIC_THRESHOLD_Z;
        (0..QUARTIC_TABLE_LEN)
            .map(|k| {
                let z = z_tau + k as f64 * QUARTIC_TABLE_STEP;
                let mut u = z.cbrt();
                for _ in 0..64 {
                    let step = (u.powi(4) - z * u + 2.0 / 3.0) / (4.0 * u.powi(3) - z);
                    u -= step;
                    if step.abs() <= 1e-15 * u {
                        break;
                    }
                }
                u
            })
            .collect()
    })
}

impl Shrink {
    /// The shrinkage for exponent `p` and step `t`.
    ///
    /// # Panics
    /// If `p` is not in `(0, 1]` or `t <= 0`.
    pub fn new(p: f64, t: f64) -> Self {
        assert!(
            p > 0.0 && p <= 1.0 && t > 0.0,
            "shrinkage needs 0 < p <= 1, t > 0"
        );
        let tau = if p == 1.0 {
            t
        } else {
            let q = 2.0 * t * (1.0 - p);
            q.powf(1.0 / (2.0 - p)) + t * p * q.powf((p - 1.0) / (2.0 - p))
        };
        let hyper_laplacian = (p - 2.0 / 3.0).abs() < 1e-12;
        if hyper_laplacian {
            quartic_roots();
        }
        Shrink {
            p,
            t,
            tau,
            hyper_laplacian,
            inv_scale: t.powf(-0.75),
            root_scale: t.powf(0.25),
        }
    }

    /// The threshold below which `w = 0`.
    pub fn threshold(&self) -> f64 {
        self.tau
    }

    /// The minimiser for input `v`.
    #[inline]
    pub fn apply(&self, v: f64) -> f64 {
        let a = v.abs();
        if a <= self.tau {
            return 0.0;
        }
        if self.p == 1.0 {
            return v.signum() * (a - self.t);
        }
        let tp = self.t * self.p;
        if self.hyper_laplacian {
            // p = 2/3: with x = u^3 the root condition is the quartic
            // u^4 - |v| u + t p = 0 (Krishnan and Fergus 2009's analytic
            // case), and with u = t^(1/4) U, z = |v| t^(-3/4) the quartic
            // g(U) = U^4 - z U + 2/3 of every t. Newton from the table's
            // interpolated root (from cbrt(z) beyond it); g is convex and
            // 4 U^3 > z above the threshold, so the iterates converge to the
            // largest root.
            let z = a * self.inv_scale;
            let table = quartic_roots();
            let pos = ((z - QUARTIC_THRESHOLD_Z) / QUARTIC_TABLE_STEP).max(0.0);
            let k = pos as usize;
            let mut u = if k + 1 < table.len() {
                table[k] + (pos - k as f64) * (table[k + 1] - table[k])
            } else {
                z.cbrt()
            };
            for _ in 0..QUARTIC_ITERATIONS {
                let u3 = u * u * u;
                let g = u3 * u - z * u + 2.0 / 3.0;
                let dg = 4.0 * u3 - z;
                if dg <= 0.0 {
                    break;
                }
                let step = g / dg;
                u -= step;
                // Quadratic convergence: after a step this small the error
                // left is far below f64 rounding of the result.
                if step.abs() <= 1e-7 * u {
                    break;
                }
            }
            let x = u * self.root_scale;
            return v.signum() * x * x * x;
        }
        // Newton on phi(x) = x - |v| + t p x^(p-1) from x = |v|: phi is convex
        // and positive there, so the iterates fall monotonically to the
        // largest root, the minimiser.
        let q = tp * (1.0 - self.p);
        let mut x = a;
        for _ in 0..SHRINK_ITERATIONS {
            let xp1 = if self.p == 0.5 {
                1.0 / x.sqrt()
            } else {
                x.powf(self.p - 1.0)
            };
            let phi = x - a + tp * xp1;
            let dphi = 1.0 - q * xp1 / x;
            if dphi <= 0.0 {
                break;
            }
            x -= phi / dphi;
        }
        v.signum() * x
    }
}

/// The w-step of the half-quadratic splitting: shrunk circular forward
/// differences `wx = S(x[i, j+1] - x[i, j])`, `wy = S(x[i+1, j] - x[i, j])`.
pub(crate) fn shrink_gradients<T: Real>(
    x: &[T],
    h: usize,
    w: usize,
    shrink: &Shrink,
    wx: &mut [T],
    wy: &mut [T],
) {
    wx.par_chunks_mut(w)
        .zip(wy.par_chunks_mut(w))
        .enumerate()
        .for_each(|(i, (rx, ry))| {
            let row = &x[i * w..(i + 1) * w];
            let below = &x[((i + 1) % h) * w..((i + 1) % h + 1) * w];
            for j in 0..w {
                let right = row[if j + 1 == w { 0 } else { j + 1 }];
                rx[j] = T::of64(shrink.apply((right - row[j]).to_f64()));
                ry[j] = T::of64(shrink.apply((below[j] - row[j]).to_f64()));
            }
        });
}

/// `out = Dx^T gx + Dy^T gy` for circular forward differences `D`.
pub(crate) fn divergence_t<T: Real>(gx: &[T], gy: &[T], h: usize, w: usize, out: &mut [T]) {
    out.par_chunks_mut(w)
        .enumerate()
        .for_each(|(i, row)| divergence_row(gx, gy, h, w, i, row));
}

/// Row `i` of [`divergence_t`].
pub(crate) fn divergence_row<T: Real>(
    gx: &[T],
    gy: &[T],
    h: usize,
    w: usize,
    i: usize,
    row: &mut [T],
) {
    let rx = &gx[i * w..(i + 1) * w];
    let up = (i + h - 1) % h;
    let ry = &gy[i * w..(i + 1) * w];
    let ryu = &gy[up * w..(up + 1) * w];
    for j in 0..w {
        let left = rx[if j == 0 { w - 1 } else { j - 1 }];
        row[j] = left - rx[j] + ryu[j] - ry[j];
    }
}

/// `out = D^T D x` (the 5-point Laplacian with the sign that makes it
/// positive semi-definite, circular), whose symbol is `4 sin^2(pi u / H) +
/// 4 sin^2(pi v / W)`.
pub(crate) fn laplacian<T: Real>(x: &[T], h: usize, w: usize, out: &mut [T]) {
    out.par_chunks_mut(w).enumerate().for_each(|(i, row)| {
        let c = &x[i * w..(i + 1) * w];
        let up = &x[((i + h - 1) % h) * w..((i + h - 1) % h + 1) * w];
        let dn = &x[((i + 1) % h) * w..((i + 1) % h + 1) * w];
        for j in 0..w {
            let l = c[if j == 0 { w - 1 } else { j - 1 }];
            let rr = c[if j + 1 == w { 0 } else { j + 1 }];
            row[j] = T::of64(4.0) * c[j] - l - rr - up[j] - dn[j];
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force minimiser on a fine grid.
    fn brute(p: f64, t: f64, v: f64) -> f64 {
        let f = |w: f64| w.abs().powf(p) + (w - v).powi(2) / (2.0 * t);
        let mut best = (f(0.0), 0.0);
        let n = 200_000;
        for k in 0..=n {
            let w = v * k as f64 / n as f64 * 1.2;
            let fw = f(w);
            if fw < best.0 {
                best = (fw, w);
            }
        }
        best.1
    }

    #[test]
    fn shrinkage_matches_brute_force_minimiser() {
        for &p in &[0.5, 2.0 / 3.0, 0.8, 1.0] {
            for &t in &[0.01, 0.1, 1.0] {
                let s = Shrink::new(p, t);
                for k in 0..40 {
                    let v = -2.0 + 0.1 * k as f64 + 0.013;
                    let (got, want) = (s.apply(v), brute(p, t, v));
                    // objective values must agree (the argmin jumps at the threshold)
                    let f = |w: f64| w.abs().powf(p) + (w - v).powi(2) / (2.0 * t);
                    assert!(
                        f(got) <= f(want) + 1e-6,
                        "p={p} t={t} v={v}: {got} vs {want}"
                    );
                }
            }
        }
    }

    /// The quartic form of `p = 2/3` against the general Newton iteration
    /// on `x - |v| + t p x^(p-1)` (run here in `powf` form to convergence).
    #[test]
    fn hyper_laplacian_quartic_matches_the_general_root() {
        for &t in &[1.0 / 256.0, 1.0 / 22.6, 1.0 / 2.83, 1.0] {
            let s = Shrink::new(2.0 / 3.0, t);
            for k in 0..2000 {
                let v = -1.5 + 3.0 * k as f64 / 1999.0;
                let got = s.apply(v);
                let a = v.abs();
                let want = if a <= s.threshold() {
                    0.0
                } else {
                    let (tp, p) = (t * 2.0 / 3.0, 2.0 / 3.0);
                    let mut x = a;
                    for _ in 0..100 {
                        let phi = x - a + tp * x.powf(p - 1.0);
                        let dphi = 1.0 - tp * (1.0 - p) * x.powf(p - 2.0);
                        x -= phi / dphi;
                    }
                    v.signum() * x
                };
                assert!(
                    (got - want).abs() <= 1e-9 * (1.0 + want.abs()),
                    "t={t} v={v}: {got} vs {want}"
                );
            }
        }
    }

    /// The table's origin is the threshold of every `t` in scaled units.
    #[test]
    fn quartic_threshold_is_the_scaled_threshold() {
        assert!((QUARTIC_THRESHOLD_Z - 2.0 * (2.0f64 / 3.0).powf(0.75)).abs() < 1e-15);
        for t in [1.0 / 256.0, 0.1, 1.0] {
            let tau = Shrink::new(2.0 / 3.0, t).threshold();
            assert!((tau * t.powf(-0.75) / QUARTIC_THRESHOLD_Z - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn beta_schedule_follows_krishnan_fergus() {
        let p = SparseParams::for_noise(2.0 / 3.0, 0.01);
        let b = p.betas();
        assert_eq!(b.len(), 6);
        assert!((b[5] - 181.02).abs() < 0.01, "{:?}", b);
    }
}
