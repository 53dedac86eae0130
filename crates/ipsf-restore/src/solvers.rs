//! The deconvolution solvers, each written once over a [`BlurOperator`] and
//! a [`DataTerm`]: the sparse gradient prior by half-quadratic splitting,
//! Richardson-Lucy, and regularised least squares by preconditioned
//! conjugate gradients. One kernel and kernel fields run the same code; the
//! operator decides how `H`, `H^T` and the Fourier solve are computed.
//!
//! Arrays are row-major slices of the operator's padded grid.

use ipsf_core::fft::Real;
use rayon::prelude::*;

use crate::operator::{BlurOperator, DataTerm, Reg};
use crate::sparse::{Shrink, SparseParams, divergence_row, divergence_t, shrink_gradients};
use crate::stats::dot;

/// How an x-step of the sparse prior is solved where the Fourier solve is
/// not exact (masked or weighted data, or a kernel field).
///
/// With one kernel each x-step starts with the Fourier solve of the data
/// with the unobserved pixels re-predicted as `H x` (the padded observation
/// itself in the first x-step), then takes at most `first_steps` (first
/// x-step) or `steps` (later ones) conjugate-gradient steps on the masked
/// normal equations. With a kernel field, whose Fourier solve is only a
/// preconditioner, every x-step is conjugate gradients from the previous
/// `x`, at most `first_steps` / `steps` steps. Every solve stops once the
/// residual has fallen by `tolerance`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CgPolicy {
    /// Most conjugate-gradient steps in the first x-step.
    pub first_steps: usize,
    /// Most conjugate-gradient steps in each later x-step.
    pub steps: usize,
    /// Relative residual at which an x-step stops.
    pub tolerance: f64,
}

impl CgPolicy {
    /// One kernel, a frame of unknown surroundings: the re-predicting
    /// Fourier solve alone, no conjugate-gradient steps. (On 320 x 320
    /// captures, R 8 to 14, ten steps in the first x-step and three in
    /// each later one change the outer ring by -0.35 to +0.27 dB at about
    /// 5x the time.)
    pub const REPREDICT: CgPolicy = CgPolicy {
        first_steps: 0,
        steps: 0,
        tolerance: 1e-3,
    };

    /// One kernel with data weights or saturated pixels: five steps per
    /// x-step, so that only the weighted pixels constrain `x` (three gave
    /// noise weights +0.07 dB over one RMS sigma, five +0.09 to +0.21 dB).
    /// With saturated pixels and no weights the steps run in windows
    /// around the saturated pixels ([`crate::local`]), the frame's unknown
    /// margin keeping the re-predicted solve as with
    /// [`CgPolicy::REPREDICT`].
    pub const WEIGHTED: CgPolicy = CgPolicy {
        first_steps: 5,
        steps: 5,
        tolerance: 1e-3,
    };

    /// A kernel field: the first x-step (the most regularised, from the
    /// capture) to the tolerance, at most forty steps; each later one,
    /// warm-started from the previous `x`, three. Against ten steps in
    /// every x-step, on three simulated captures (a thin-lens camera sweep
    /// at 1024^2 and 512^2, mu up to 1.0 and 1.7; a moving-objects scene
    /// with known motion): -0.03 to +0.17 dB at 0.5 to 0.85x the time.
    pub const FIELD: CgPolicy = CgPolicy {
        first_steps: 40,
        steps: 3,
        tolerance: 1e-3,
    };

    /// A kernel field with data weights or saturated pixels: as
    /// [`CgPolicy::FIELD`], ten steps in each later x-step, which re-chooses
    /// the saturated pixels' active set (with three, the lifted window of
    /// `saturated_pixels_are_lower_bounds_with_a_field` reaches a mean of
    /// 0.95 instead of 1.00).
    pub const FIELD_WEIGHTED: CgPolicy = CgPolicy {
        first_steps: 40,
        steps: 10,
        tolerance: 1e-3,
    };

    /// The policy for an operator that is (or is not) shift-invariant, with
    /// or without data weights or saturated pixels: [`CgPolicy::REPREDICT`],
    /// [`CgPolicy::WEIGHTED`], [`CgPolicy::FIELD`] or
    /// [`CgPolicy::FIELD_WEIGHTED`]. One rule for both
    /// deconvolvers, so that a field of identical kernels runs as one kernel.
    pub fn for_operator(shift_invariant: bool, weighted: bool) -> CgPolicy {
        match (shift_invariant, weighted) {
            (false, false) => CgPolicy::FIELD,
            (false, true) => CgPolicy::FIELD_WEIGHTED,
            (true, false) => CgPolicy::REPREDICT,
            (true, true) => CgPolicy::WEIGHTED,
        }
    }
}

/// Scratch arrays of a conjugate-gradient solve (padded size each).
struct Cg<T> {
    r: Vec<T>,
    z: Vec<T>,
    p: Vec<T>,
    q: Vec<T>,
    tmp: Vec<T>,
}

impl<T: Real> Cg<T> {
    fn new(n: usize) -> Self {
        let z = || vec![T::zero(); n];
        Cg {
            r: z(),
            z: z(),
            p: z(),
            q: z(),
            tmp: z(),
        }
    }
}

/// `out = H^T M H x + R x` (`tmp` scratch).
fn normal<T: Real>(
    op: &dyn BlurOperator<T>,
    data: &DataTerm<T>,
    reg: Reg<T>,
    x: &[T],
    out: &mut [T],
    tmp: &mut [T],
) {
    let (ph, pw) = op.geometry().padded_shape();
    op.forward(x, tmp);
    data.apply_mask(tmp);
    op.adjoint(tmp, out);
    reg.apply(x, ph, pw, tmp);
    out.par_iter_mut()
        .zip(tmp.par_iter())
        .for_each(|(a, &b)| *a += b);
}

/// The data-term scale of the preconditioner: the mean weight of the
/// observed frame (1 without weights), so that `s |H|^2 + R` approximates
/// `H^T M H + R` where the frame's pixels are observed.
fn data_scale<T: Real>(data: &DataTerm<T>, op: &dyn BlurOperator<T>) -> T {
    let Some(m) = &data.m else {
        return T::one();
    };
    let geom = op.geometry();
    let (oy, ox) = geom.frame_offset();
    let (h, w) = geom.frame_shape();
    let pw = geom.padded_shape().1;
    let sum: f64 = (0..h)
        .into_par_iter()
        .map(|i| {
            m[(i + oy) * pw + ox..(i + oy) * pw + ox + w]
                .iter()
                .map(|&v| Real::to_f64(v))
                .sum::<f64>()
        })
        .sum();
    T::of64((sum / (h * w).max(1) as f64).max(1e-3))
}

/// Preconditioned conjugate gradients on `(H^T M H + R) x = b` from `x`,
/// at most `steps` steps, stopping when the residual norm has fallen by
/// `tolerance`; the preconditioner is the operator's Fourier solve of
/// `s |H|^2 + R`. Stops early on an interrupt ([`ipsf_core::cancel`]).
#[allow(clippy::too_many_arguments)]
fn pcg<T: Real>(
    op: &dyn BlurOperator<T>,
    data: &DataTerm<T>,
    reg: Reg<T>,
    s: T,
    b: &[T],
    x: &mut [T],
    steps: usize,
    tolerance: f64,
    cg: &mut Cg<T>,
) {
    let Cg { r, z, p, q, tmp } = cg;
    normal(op, data, reg, x, q, tmp);
    r.par_iter_mut()
        .zip(b.par_iter().zip(q.par_iter()))
        .for_each(|(rv, (&bv, &qv))| *rv = bv - qv);
    let r0 = dot(r, r).sqrt();
    if r0 == 0.0 {
        return;
    }
    let fourier = op.fourier();
    fourier.solve(r, s, reg, z);
    p.copy_from_slice(z);
    let mut rz = dot(r, z);
    for _ in 0..steps {
        if rz <= 0.0 || ipsf_core::cancel::requested() {
            break;
        }
        normal(op, data, reg, p, q, tmp);
        let pq = dot(p, q);
        if pq <= 0.0 {
            break;
        }
        let a = T::of64(rz / pq);
        x.par_iter_mut()
            .zip(p.par_iter())
            .for_each(|(xv, &pv)| *xv += a * pv);
        r.par_iter_mut()
            .zip(q.par_iter())
            .for_each(|(rv, &qv)| *rv -= a * qv);
        if dot(r, r).sqrt() <= tolerance * r0 {
            break;
        }
        fourier.solve(r, s, reg, z);
        let rz_new = dot(r, z);
        let beta = T::of64(rz_new / rz);
        rz = rz_new;
        p.par_iter_mut()
            .zip(z.par_iter())
            .for_each(|(pv, &zv)| *pv = zv + beta * *pv);
    }
}

/// `out = H^T (M y)`: the data's right-hand side.
fn data_rhs<T: Real>(op: &dyn BlurOperator<T>, data: &DataTerm<T>, out: &mut [T]) {
    let mut my = data.y.clone();
    data.apply_mask(&mut my);
    op.adjoint(&my, out);
}

/// Non-blind deconvolution with a sparse gradient prior (Krishnan and
/// Fergus 2009, "Fast image deconvolution using hyper-Laplacian priors"):
/// minimises `lambda/2 sum m (H x - y)^2 + sum |Dx x|^alpha + |Dy x|^alpha`
/// (the data term of [`DataTerm`], one-sided at saturated pixels) by
/// half-quadratic splitting with continuation on `beta`:
///
/// - w-step, per pixel: `w = argmin |w|^alpha + beta/2 (w - v)^2`, `v` the
///   forward difference (generalised shrinkage, see [`Shrink`]);
/// - x-step: `(H^T M H + kappa D^T D) x = H^T M y + kappa D^T w`,
///   `kappa = beta / lambda`. With one kernel and every pixel observed it
///   is solved exactly in the Fourier domain. Otherwise by preconditioned
///   conjugate gradients ([`CgPolicy`]), the preconditioner being the
///   Fourier solve with every pixel observed: from the previous `x`, its
///   first step is the Fourier solve of the data with the unobserved
///   pixels re-predicted as `H x` (the alternation of earlier releases,
///   and the ADMM of Almeida and Figueiredo 2013 with its penalty equal to
///   the data weight), the later steps make only the observed pixels
///   constrain `x`; with one kernel, saturated pixels and no other
///   weights, the steps run in windows around the saturated pixels
///   ([`crate::local::LocalWindows`]). Saturated pixels' active set is
///   re-chosen after every x-step.
///
/// Differences are circular on the padded grid; `alpha = 1` is anisotropic
/// total variation. `x` holds the start (the padded observation) and
/// receives the result. Stops between iterations on an interrupt
/// ([`ipsf_core::cancel`]); the caller discards the unfinished result.
pub fn sparse_prior<T: Real>(
    op: &dyn BlurOperator<T>,
    data: &mut DataTerm<T>,
    p: &SparseParams,
    policy: CgPolicy,
    x: &mut [T],
    progress: &(dyn Fn(usize, usize) + Sync),
) {
    let (ph, pw) = op.geometry().padded_shape();
    let n = ph * pw;
    let invariant = op.is_shift_invariant();
    // Every pixel observed and one kernel: the Fourier solve is the exact
    // x-step; conjugate gradients wherever it is not.
    let exact = invariant && data.is_full();
    // One kernel, masked data: the re-predicted observation.
    let repredict = invariant && !data.is_full();
    // One kernel with saturated pixels: the conjugate-gradient steps in
    // windows around them, where the operator has them.
    let any_steps = policy.first_steps > 0 || policy.steps > 0;
    let local = if repredict && any_steps {
        op.local_windows(data)
    } else {
        None
    };
    // Conjugate-gradient steps on the whole grid.
    let cg_steps = !invariant || (any_steps && local.is_none());
    let mut cg = (!exact && cg_steps).then(|| Cg::new(n));
    let zeros = || vec![T::zero(); n];
    // H^T M y: the exact x-step's and the whole grid's conjugate-gradient
    // steps' data (not needed by the re-predicting solve alone).
    let mut hty = Vec::new();
    if exact || cg_steps {
        hty = zeros();
        data_rhs(op, data, &mut hty);
    }
    let s = data_scale(data, op);
    let (mut wx, mut wy, mut dtw, mut b) = (zeros(), zeros(), zeros(), zeros());
    // Its data's incomplete part applied directly where that is cheaper
    // (one transform pair per x-step instead of five transforms).
    let mut direct = if repredict {
        op.direct_repredict(data)
    } else {
        None
    };
    let mut u = if repredict && direct.is_none() {
        data.y.clone()
    } else {
        Vec::new()
    };
    // H x, for the re-prediction and the saturated pixels' active set.
    let mut hx = if repredict || !data.saturated.is_empty() {
        zeros()
    } else {
        Vec::new()
    };
    let betas = p.betas();
    let total = betas.len() * p.inner_iterations;
    let mut done = 0;
    'outer: for &beta in &betas {
        let shrink = Shrink::new(p.alpha, 1.0 / beta);
        let kappa = T::of64(beta / p.lambda);
        let reg = Reg::Laplacian(kappa);
        for _ in 0..p.inner_iterations {
            if ipsf_core::cancel::requested() {
                break 'outer;
            }
            shrink_gradients(x, ph, pw, &shrink, &mut wx, &mut wy);
            let steps = if done == 0 {
                policy.first_steps
            } else {
                policy.steps
            };
            if repredict {
                // The Fourier solve of the re-predicted data, D^T w formed
                // row by row inside the transform.
                let g_row = |i: usize, row: &mut [T]| divergence_row(&wx, &wy, ph, pw, i, row);
                match &direct {
                    Some(d) => d.solve(op.fourier(), &g_row, kappa, reg, x),
                    None => op.solve_data(&u, &g_row, kappa, reg, x),
                }
            }
            if let Some(l) = local.as_ref().filter(|_| steps > 0) {
                l.correct(data, x, &wx, &wy, kappa, s, steps, policy.tolerance);
            }
            // (H^T M H + kappa D^T D) x = H^T M y + kappa D^T w: exactly,
            // or by conjugate-gradient steps from the x above.
            let cg_now = cg.as_mut().filter(|_| !invariant || steps > 0);
            if exact || cg_now.is_some() {
                divergence_t(&wx, &wy, ph, pw, &mut dtw);
                b.par_iter_mut()
                    .zip(hty.par_iter().zip(dtw.par_iter()))
                    .for_each(|(bv, (&a, &d))| *bv = a + kappa * d);
                match cg_now {
                    None => op.fourier().solve(&b, T::one(), reg, x),
                    Some(cg) => pcg(op, data, reg, s, &b, x, steps, policy.tolerance, cg),
                }
            }
            done += 1;
            if done < total && !hx.is_empty() {
                match &direct {
                    // H x on the incomplete pixels only: all that the
                    // re-prediction and the active set read.
                    Some(d) => d.predict(x, &mut hx),
                    None => op.forward(x, &mut hx),
                }
                if data.update_active_set(&hx) && !hty.is_empty() {
                    data_rhs(op, data, &mut hty);
                }
                match &mut direct {
                    Some(d) => d.repredict(data, &hx),
                    None if repredict => data.repredict(&hx, &mut u),
                    None => {}
                }
            }
            progress(done, total);
        }
    }
}

/// Richardson-Lucy deconvolution (Richardson 1972, Lucy 1974) with data
/// weights: `x <- x . H^T (m . y / H x) / H^T m`, starting from the padded
/// observation; values floored at `1e-6` to keep the ratio finite. With
/// every pixel observed `H^T 1 = 1` and this is the classical update; with
/// an unknown boundary the pixels beyond the frame are driven by the frame's
/// data alone (Bertero and Boccacci 2005, "A simple method for the reduction
/// of boundary effects in the Richardson-Lucy approach to image
/// deconvolution", A&A 437).
pub fn richardson_lucy<T: Real>(
    op: &dyn BlurOperator<T>,
    data: &DataTerm<T>,
    iterations: usize,
    x: &mut [T],
    progress: &(dyn Fn(usize, usize) + Sync),
) {
    let n = x.len();
    let eps = T::of64(1e-6);
    let y: Vec<T> = data.y.iter().map(|&v| v.max(eps)).collect();
    x.par_iter_mut().zip(&y).for_each(|(a, &b)| *a = b);
    // H^T m, floored where no observed pixel sees a latent one.
    let norm = data.m.as_ref().map(|m| {
        let mut t = vec![T::zero(); n];
        op.adjoint(m, &mut t);
        t.par_iter_mut().for_each(|v| *v = v.max(eps));
        t
    });
    let mut tmp = vec![T::zero(); n];
    let mut ratio = vec![T::zero(); n];
    for it in 0..iterations {
        if ipsf_core::cancel::requested() {
            break;
        }
        op.forward(x, &mut tmp);
        ratio
            .par_iter_mut()
            .zip(&tmp)
            .zip(&y)
            .for_each(|((r, &t), &yv)| *r = yv / t.max(eps));
        data.apply_mask(&mut ratio);
        op.adjoint(&ratio, &mut tmp);
        match &norm {
            None => x
                .par_iter_mut()
                .zip(&tmp)
                .for_each(|(xv, &c)| *xv = (*xv * c).max(eps)),
            Some(nv) => x
                .par_iter_mut()
                .zip(tmp.par_iter().zip(nv.par_iter()))
                .for_each(|(xv, (&c, &d))| *xv = (*xv * c / d).max(eps)),
        }
        progress(it + 1, iterations);
    }
}

/// Most conjugate-gradient steps of [`least_squares`].
pub const LEAST_SQUARES_STEPS: usize = 50;
/// Relative residual at which [`least_squares`] stops.
pub const LEAST_SQUARES_TOLERANCE: f64 = 1e-4;

/// Regularised least squares `(H^T M H + R) x = H^T M y` by preconditioned
/// conjugate gradients from `x` (at most [`LEAST_SQUARES_STEPS`] steps,
/// stopping when the residual has fallen by [`LEAST_SQUARES_TOLERANCE`]):
/// the Wiener filter of a kernel field, and of any operator whose boundary
/// is unknown. Where the Fourier solve is exact and every pixel observed,
/// one step reaches the closed form.
pub fn least_squares<T: Real>(
    op: &dyn BlurOperator<T>,
    data: &DataTerm<T>,
    reg: Reg<T>,
    x: &mut [T],
) {
    let (steps, tolerance) = (LEAST_SQUARES_STEPS, LEAST_SQUARES_TOLERANCE);
    let n = x.len();
    let mut b = vec![T::zero(); n];
    data_rhs(op, data, &mut b);
    let s = data_scale(data, op);
    let mut cg = Cg::new(n);
    pcg(op, data, reg, s, &b, x, steps, tolerance, &mut cg);
}
