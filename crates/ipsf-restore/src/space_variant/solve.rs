//! Deconvolution with a kernel field: the solvers of [`crate::solvers`] on
//! the windowed operator, and the blended per-window Wiener filter.

use std::sync::{Arc, Mutex};

use ipsf_core::fft::Real;
use ipsf_core::{Error, Plane, Result};
use ndarray::s;

use super::field::KernelField;
use super::model::{AxisWindows, SpaceVariantBlur};
use crate::boundary::{Boundary, solver_gap};
use crate::deconv::{Deconvolver, RunOptions, check_weights, reg_of};
use crate::method::{Method, Solver};
use crate::operator::{BlurOperator, DataTerm};
use crate::reach::solver_reach;
use crate::solvers::{self, CgPolicy};
use crate::stats::mean;

/// Deconvolution with a [`KernelField`] (see the module docs for the
/// methods). Plans one field and boundary; the padded model is built per
/// padding gap and reused.
///
/// `T` is the working precision of the FFTs (`f32` by default).
pub struct SpaceVariantDeconvolver<T: Real = f32> {
    field: KernelField,
    boundary: Boundary,
    models: Mutex<Vec<(usize, Arc<SpaceVariantBlur<T>>)>>,
    /// How the sparse prior's x-steps are solved ([`CgPolicy`]). By default
    /// (`None`) [`CgPolicy::for_operator`]: [`CgPolicy::FIELD`], or the
    /// one-kernel policy for a field of identical kernels.
    pub cg: Option<CgPolicy>,
}

impl<T: Real> SpaceVariantDeconvolver<T> {
    /// Plans deconvolution by `field` with `boundary`.
    pub fn new(field: &KernelField, boundary: Boundary) -> Self {
        SpaceVariantDeconvolver {
            field: field.clone(),
            boundary,
            models: Mutex::new(Vec::new()),
            cg: None,
        }
    }

    /// The kernel field.
    pub fn field(&self) -> &KernelField {
        &self.field
    }

    /// The forward model with at least `gap` pixels of padding (planned once per gap).
    pub fn model(&self, gap: usize) -> Arc<SpaceVariantBlur<T>> {
        let mut models = self.models.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, m)) = models.iter().find(|(g, _)| *g == gap) {
            return m.clone();
        }
        let m = Arc::new(SpaceVariantBlur::new(&self.field, self.boundary, gap));
        models.push((gap, m.clone()));
        m
    }

    /// Blurs a frame with the field (padding of the mirror and fade alone).
    ///
    /// # Panics
    /// If `plane` is not of the field's frame shape.
    pub fn blur(&self, plane: &Plane) -> Plane {
        self.model(0).blur(plane)
    }

    /// The padding gap (as [`crate::Deconvolver`] uses it) for `solver`
    /// fixed on the widest kernel.
    fn gap(&self, solver: &Solver) -> usize {
        solver_gap(self.boundary, self.field.radius(), solver, || {
            solver_reach(self.field.widest(), solver)
        })
    }

    /// Deconvolves one channel with `method`; `progress(done, total)` is
    /// called as windows or iterations complete.
    ///
    /// # Errors
    /// [`Error::Invalid`] for out-of-range method parameters or a plane
    /// whose shape is not the field's frame.
    pub fn run(
        &self,
        plane: &Plane,
        method: &Method,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Plane> {
        let opts = RunOptions {
            progress: Some(progress),
            ..RunOptions::default()
        };
        self.run_with(plane, method, &opts)
    }

    /// [`SpaceVariantDeconvolver::run`] with options: data weights and
    /// saturated pixels as [`RunOptions::weights`] and
    /// [`RunOptions::saturated`] take them (the sparse prior only; a
    /// saturated pixel is a lower bound, as with one kernel), the padding's
    /// fill constant, progress reports.
    ///
    /// # Errors
    /// As [`SpaceVariantDeconvolver::run`]; [`Error::Invalid`] naming
    /// `weights` or `saturated` for masks of another shape or with a method
    /// other than the sparse prior; [`Error::Interrupted`] when the caller's
    /// cancellation token ([`ipsf_core::cancel`]) stops the solve.
    pub fn run_with(&self, plane: &Plane, method: &Method, opts: &RunOptions) -> Result<Plane> {
        method.validate()?;
        check_weights(method, opts.weights, opts.saturated, self.field.frame)?;
        if plane.dim() != self.field.frame {
            return Err(Error::invalid(
                "image",
                format!(
                    "is {} x {}, the kernel field covers {} x {}",
                    plane.nrows(),
                    plane.ncols(),
                    self.field.frame.0,
                    self.field.frame.1
                ),
            ));
        }
        if matches!(method, Method::Bm3d { .. }) {
            return Err(Error::invalid(
                "method",
                "bm3d deblurs with one kernel; a kernel field needs wiener, hyper-laplacian, tv or richardson-lucy",
            ));
        }
        let sigma = method.sigma_for(plane);
        let fill = opts.fill.unwrap_or_else(|| mean(plane) as f32);
        let none = |_: usize, _: usize| {};
        let progress = opts.progress.unwrap_or(&none);
        let solver = method.solver(plane, self.field.widest(), sigma);
        let model = self.model(self.gap(&solver));
        let geom = &model.geom;
        let mut data = DataTerm::new(
            geom,
            self.boundary,
            plane,
            fill,
            opts.weights,
            opts.saturated,
        );
        let mut x = data.y.clone();
        let weighted = opts.weights.is_some() || opts.saturated.is_some();
        let policy = self
            .cg
            .unwrap_or(CgPolicy::for_operator(model.is_shift_invariant(), weighted));
        match &solver {
            // The regularised least-squares solution of the full model; for
            // a constant field the shift-invariant filter, reached in one
            // step.
            Solver::Wiener(nsr) => solvers::least_squares(&*model, &data, reg_of(*nsr), &mut x),
            Solver::Sparse(p) => {
                solvers::sparse_prior(&*model, &mut data, p, policy, &mut x, progress)
            }
            Solver::RichardsonLucy(n) => {
                solvers::richardson_lucy(&*model, &data, *n, &mut x, progress)
            }
            Solver::Bm3d(_) => unreachable!("refused above"),
        }
        // A solve cut short by an interrupt is not a result.
        ipsf_core::cancel::check()?;
        Ok(geom.crop(&x))
    }

    /// Per-window Wiener solves blended with the windows (Nagy and O'Leary's
    /// piecewise approach): window `k`'s kernel deconvolves the crop of its
    /// support widened by the filter's reach ([`crate::reach::solver_reach`]
    /// of the widest kernel), with the NSR that [`Method::solver`] fixes on
    /// the whole plane for that kernel, and `x = sum_k w_k . x_k`. `method`
    /// must be a [`Method::Wiener`].
    ///
    /// Fast (one invariant Wiener filter per window), and equal to the
    /// shift-invariant filter for a constant field, but where the kernels
    /// change between neighbouring cells each solve assumes one kernel for
    /// data blurred by a mix: on a two-kernel field (test
    /// `two_kernel_field_has_no_seam`) the band along the split is several
    /// dB worse than the rest. [`SpaceVariantDeconvolver::run`] with
    /// [`Method::Wiener`] solves the full model instead.
    ///
    /// # Errors
    /// [`Error::Invalid`] if `method` is not a Wiener filter, its
    /// parameters are out of range, or `plane` is not of the frame's shape.
    pub fn run_wiener_blend(
        &self,
        plane: &Plane,
        method: &Method,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Plane> {
        method.validate()?;
        if !matches!(method, Method::Wiener { .. }) {
            return Err(Error::invalid(
                "method",
                "the blended per-window solve is a Wiener filter",
            ));
        }
        if plane.dim() != self.field.frame {
            return Err(Error::invalid(
                "image",
                "shape differs from the kernel field's frame",
            ));
        }
        let sigma = method.sigma_for(plane);
        let fill = mean(plane) as f32;
        let (h, w) = self.field.frame;
        let (gr, gc) = self.field.grid;
        let widest = self.field.widest();
        let margin = solver_reach(widest, &method.solver(plane, widest, sigma));
        let ay = AxisWindows::new(h, gr);
        let ax = AxisWindows::new(w, gc);
        let mut out = Plane::zeros((h, w));
        let run = RunOptions {
            fill: Some(fill),
            progress: None,
            weights: None,
            saturated: None,
        };
        for i in 0..gr {
            let (y0, wy) = ay.support(i, h, 0);
            let (cy0, cy1) = (y0.saturating_sub(margin), (y0 + wy.len() + margin).min(h));
            for j in 0..gc {
                let (x0, wx) = ax.support(j, w, 0);
                let (cx0, cx1) = (x0.saturating_sub(margin), (x0 + wx.len() + margin).min(w));
                let kernel = self.field.kernel(i, j);
                let solver = method.solver(plane, kernel, sigma);
                let crop = plane.slice(s![cy0..cy1, cx0..cx1]).to_owned();
                let d = Deconvolver::<T>::new(crop.dim(), kernel, self.boundary)?;
                let res = d.solve(&crop, &solver, &run);
                for (m, &a) in wy.iter().enumerate() {
                    let (yy, row) = (y0 + m, y0 + m - cy0);
                    for (n, &b) in wx.iter().enumerate() {
                        out[[yy, x0 + n]] += (a * b) as f32 * res[[row, x0 + n - cx0]];
                    }
                }
                progress(i * gc + j + 1, gr * gc);
            }
        }
        Ok(out)
    }
}
