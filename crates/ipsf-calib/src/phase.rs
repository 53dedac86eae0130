//! Stage 4a, sub-pixel phase: the fractional translation of the
//! registration, fitted jointly with the kernel.
//!
//! A kernel and a registration that differ by a whole-pixel translation
//! explain a shot equally well. A fraction of a pixel is another matter:
//! the estimate relates the target rendered on the sensor's pixel grid to
//! the shot on the same grid, and moving the render by a fraction of a
//! pixel changes it by more than a kernel can undo (the rendered cells,
//! with their sharp edges, are not band-limited, so no finite kernel is an
//! exact sub-pixel shift). The fit residual is therefore smallest at the
//! registration's right phase and grows, periodically with a period of one
//! pixel on each axis, away from it; a kernel fitted at the wrong phase is
//! the right one smeared by the best interpolator, with a lower peak and
//! softer edges. The fiducial centroids leave the phase open by as much as
//! the kernel's own centroid offset (an asymmetric kernel moves them).
//!
//! The phase is the translation `d` of the registration, in sensor pixels,
//! that minimises the residual of the kernel fit (a joint least-squares
//! estimate of the kernel and the translation), found on a central
//! subregion, coordinate by coordinate:
//!
//! 1. on each axis in turn, [`GRID_PHASES`] phases evenly over a period,
//!    then the vertex of the parabola through the best and its two
//!    neighbours;
//! 2. on each axis again, the vertex of the parabola through the best
//!    phase so far and the phases [`REFINE_STEP_PX`] either side of it.
//!
//! The phase is the evaluated one with the least residual (16 fits in
//! all). Each residual comes from a kernel fit with the plain prior,
//! warm-started from the first estimate and run for [`PHASE_ITERATIONS`]
//! FISTA iterations, the same for every phase so that the residuals compare
//! like with like.
//!
//! On the synthetic cameras of the tests, a registration off by half a
//! pixel on both axes doubles the L1 distance of a 1.5 px-per-cell
//! estimate from the true kernel (0.082 against 0.026 at the right phase,
//! 16-bit); the search lands within 0.03 px of the right phase on the
//! tests' cameras (0.04 px for the sweep of `R = 13.5` px).

use ndarray::Array2;

use crate::CalibError;
use crate::estimate::{EstimateOptions, estimate_kernel_from};
use crate::geometry::{Homography, PixelRect, RENDER_SUBSAMPLES, render};

/// Phases per period tried on each axis in the first pass.
pub const GRID_PHASES: usize = 4;

/// Spacing of the second pass's three phases, px (a quarter of the first
/// pass's spacing: fine enough for the parabola to be accurate near the
/// minimum, coarse enough that the residual differences stand out).
pub const REFINE_STEP_PX: f64 = 0.25 / GRID_PHASES as f64;

/// FISTA iterations of each warm-started fit.
pub const PHASE_ITERATIONS: usize = 60;

/// The fitted phase.
#[derive(Clone, Debug, PartialEq)]
pub struct Phase {
    /// Translation `(dx, dy)` of the registration, px, in `[-1/2, 1/2]`.
    pub shift_px: (f64, f64),
    /// The registration translated by it.
    pub homography: Homography,
    /// Fit residual at that phase (on the subregion, as
    /// [`crate::KernelFit::residual_rms`]).
    pub residual_rms: f64,
    /// The kernel fitted there (on the subregion).
    pub kernel: Array2<f64>,
    /// Kernel fits run.
    pub evaluations: usize,
}

/// Fits the phase (module docs). `observed` and `mask` are the
/// lighting-normalised shot and its usable pixels on `rect`, `kernel` the
/// first estimate (the warm start), `opts` the estimate's options
/// (`max_iterations` is replaced by [`PHASE_ITERATIONS`]).
///
/// # Errors
/// Those of [`estimate_kernel_from`], and [`CalibError::Geometry`] if a
/// translated homography is singular.
pub fn fit_phase(
    cells: &Array2<f32>,
    hom: &Homography,
    rect: PixelRect,
    observed: &Array2<f64>,
    mask: &Array2<bool>,
    kernel: &Array2<f64>,
    opts: &EstimateOptions,
) -> Result<Phase, CalibError> {
    let mut search = Search {
        cells,
        hom,
        grown: rect.grown(opts.size / 2),
        observed,
        mask,
        kernel,
        opts: EstimateOptions {
            max_iterations: PHASE_ITERATIONS,
            ..*opts
        },
        best: None,
        evaluations: 0,
    };
    let step = 1.0 / GRID_PHASES as f64;
    for axis in 0..2 {
        let at = |k: usize| -0.5 + k as f64 * step;
        let mut f = Vec::with_capacity(GRID_PHASES);
        for k in 0..GRID_PHASES {
            let d = with(search.best_phase(), axis, at(k));
            f.push(search.residual(d)?);
        }
        let b = (0..GRID_PHASES)
            .min_by(|&i, &j| f[i].total_cmp(&f[j]))
            .expect("a grid");
        let (fm, fp) = (
            f[(b + GRID_PHASES - 1) % GRID_PHASES],
            f[(b + 1) % GRID_PHASES],
        );
        let v = wrap(at(b) + step * vertex(fm, f[b], fp));
        search.residual(with(search.best_phase(), axis, v))?;
    }
    for axis in 0..2 {
        let (d, f0) = (search.best_phase(), search.best_residual());
        let v = if axis == 0 { d.0 } else { d.1 };
        let fm = search.residual(with(d, axis, v - REFINE_STEP_PX))?;
        let fp = search.residual(with(d, axis, v + REFINE_STEP_PX))?;
        search.residual(with(d, axis, wrap(v + REFINE_STEP_PX * vertex(fm, f0, fp))))?;
    }
    let evaluations = search.evaluations;
    let (residual_rms, shift_px, kernel) = search.best.expect("evaluated");
    Ok(Phase {
        shift_px,
        homography: hom.translated(shift_px.0, shift_px.1),
        residual_rms,
        kernel,
        evaluations,
    })
}

/// `d` with coordinate `axis` (0: x, 1: y) set to `v`.
fn with(d: (f64, f64), axis: usize, v: f64) -> (f64, f64) {
    if axis == 0 { (v, d.1) } else { (d.0, v) }
}

/// The state of the search: the fixed inputs and the best phase so far.
struct Search<'a> {
    cells: &'a Array2<f32>,
    hom: &'a Homography,
    /// The subregion grown by `N / 2` per side (the render's extent).
    grown: PixelRect,
    observed: &'a Array2<f64>,
    mask: &'a Array2<bool>,
    /// The warm start.
    kernel: &'a Array2<f64>,
    opts: EstimateOptions,
    /// `(residual, phase, kernel)` of the evaluated phase with the least
    /// residual.
    best: Option<(f64, (f64, f64), Array2<f64>)>,
    evaluations: usize,
}

impl Search<'_> {
    /// The fit residual with the registration translated by `d`.
    fn residual(&mut self, d: (f64, f64)) -> Result<f64, CalibError> {
        self.evaluations += 1;
        let inv = self.hom.translated(d.0, d.1).inverse().ok_or_else(|| {
            CalibError::Geometry("the translated registration is singular".into())
        })?;
        let sharp = render(self.cells, &inv, self.grown, RENDER_SUBSAMPLES, 1.0);
        let fit = estimate_kernel_from(
            &sharp,
            self.observed,
            self.mask,
            &self.opts,
            Some(self.kernel),
        )?;
        let r = fit.residual_rms;
        if self.best.as_ref().is_none_or(|(b, _, _)| r < *b) {
            self.best = Some((r, d, fit.kernel));
        }
        Ok(r)
    }

    /// The best phase so far, `(0, 0)` before any.
    fn best_phase(&self) -> (f64, f64) {
        self.best.as_ref().map_or((0.0, 0.0), |b| b.1)
    }

    fn best_residual(&self) -> f64 {
        self.best.as_ref().map_or(f64::INFINITY, |b| b.0)
    }
}

/// Offset, in steps, of the vertex of the parabola through `(-1, fm)`,
/// `(0, f0)`, `(1, fp)`, clamped to `[-1, 1]`; 0 when it opens downwards.
fn vertex(fm: f64, f0: f64, fp: f64) -> f64 {
    let curv = fm - 2.0 * f0 + fp;
    if curv > 0.0 {
        (0.5 * (fm - fp) / curv).clamp(-1.0, 1.0)
    } else {
        0.0
    }
}

/// `v` moved by whole pixels into `[-1/2, 1/2)`.
fn wrap(v: f64) -> f64 {
    v - (v + 0.5).floor()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::{PLAIN_SMOOTHNESS, blur_valid, estimate_kernel};
    use crate::target::Target;

    #[test]
    fn a_registration_off_by_a_known_fraction_of_a_pixel_is_moved_back() {
        // The target at 2 px per cell, rotated a little, blurred by a
        // decentred peaked kernel, noise-free; the registration handed to
        // the search is off by (0.3, -0.2) px.
        let target = Target::generate(100, 90, 3).unwrap();
        let (sn, cs) = 1.5f64.to_radians().sin_cos();
        let truth = Homography([
            2.0 * cs,
            2.0 * sn,
            20.3,
            -2.0 * sn,
            2.0 * cs,
            30.6,
            0.0,
            0.0,
            1.0,
        ]);
        let n = 15;
        let c = n / 2;
        let k = crate::model::model_kernel(3.0, 0.4, (0.4, -0.3), n).unwrap();
        let rect = PixelRect {
            x0: 60,
            y0: 60,
            width: 100,
            height: 90,
        };
        let grown = rect.grown(c);
        let sharp = render(&target.cells, &truth.inverse().unwrap(), grown, 16, 1.0);
        let observed = blur_valid(&sharp, &k);
        let mask = Array2::from_elem(observed.dim(), true);
        let off = (0.3, -0.2);
        let given = truth.translated(off.0, off.1);
        let opts = EstimateOptions {
            size: n,
            smoothness: PLAIN_SMOOTHNESS,
            reweightings: 0,
            ..EstimateOptions::default()
        };
        let first = {
            let s = render(
                &target.cells,
                &given.inverse().unwrap(),
                grown,
                RENDER_SUBSAMPLES,
                1.0,
            );
            estimate_kernel(&s, &observed, &mask, &opts).unwrap()
        };
        let p = fit_phase(
            &target.cells,
            &given,
            rect,
            &observed,
            &mask,
            &first.kernel,
            &opts,
        )
        .unwrap();
        let (dx, dy) = p.shift_px;
        assert!(
            (dx + off.0).abs() < 0.02 && (dy + off.1).abs() < 0.02,
            "{:?}",
            p.shift_px
        );
        assert!(p.residual_rms < first.residual_rms);
    }

    #[test]
    fn vertex_of_a_sampled_parabola_and_wrapping() {
        // f(s) = (s - 0.3)^2 at s = -1, 0, 1.
        let f = |s: f64| (s - 0.3f64).powi(2);
        assert!((vertex(f(-1.0), f(0.0), f(1.0)) - 0.3).abs() < 1e-12);
        assert_eq!(vertex(1.0, 2.0, 1.0), 0.0);
        assert!((wrap(0.7) + 0.3).abs() < 1e-12);
        assert!((wrap(-0.5) + 0.5).abs() < 1e-12);
        assert!((wrap(0.2) - 0.2).abs() < 1e-12);
    }
}
