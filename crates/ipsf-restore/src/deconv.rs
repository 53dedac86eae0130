//! The planned deconvolver: one image shape, one kernel, one boundary mode.

use std::sync::{Arc, Mutex};

use ipsf_core::fft::Real;
use ipsf_core::{Error, Plane, Result};
use ndarray::Array2;

use crate::boundary::{Boundary, solver_gap};
use crate::convolution::Convolution;
use crate::kernel::Kernel;
use crate::method::{Method, Solver};
use crate::nsr::Nsr;
use crate::operator::{BlurOperator, DataTerm, Reg};
use crate::reach::solver_reach;
use crate::solvers::{self, CgPolicy};
use crate::sparse::SparseParams;
use crate::stats::mean;

/// Options of one [`Deconvolver`] run. By default: the plane's own mean as
/// the padding's fill constant, no progress reports.
#[derive(Clone, Copy, Default)]
pub struct RunOptions<'a> {
    /// Fill constant of the padding (tiles use the whole image's mean). By
    /// default the plane's mean.
    pub fill: Option<f32>,
    /// `progress(done, total)`, called as iterations complete. By default none.
    pub progress: Option<&'a (dyn Fn(usize, usize) + Sync)>,
    /// Per-pixel data weights in `[0, 1]` on the image frame (the plane's
    /// shape; values outside `[0, 1]` are clamped): 0 marks a pixel as
    /// unknown (e.g. saturated), fractions weight its data term (e.g. by
    /// inverse noise variance, scaled to at most 1). Pixels beyond the frame
    /// are always unknown. Used by the sparse prior
    /// ([`Solver::Sparse`]); the Wiener filter and Richardson-Lucy refuse
    /// weights ([`Deconvolver::run_with`] errors, [`Deconvolver::solve`]
    /// panics). By default every frame pixel has weight 1.
    pub weights: Option<&'a Plane>,
    /// Saturated pixels on the image frame (`true`: clipped at the top of
    /// the range), for the sparse prior: their observation is a lower bound
    /// of the blurred image, so their data term is one-sided,
    /// `lambda/2 w max(0, y - k * x)^2` (`w` their weight from `weights`,
    /// 1 by default), handled as an active set re-chosen after every
    /// x-step. A bright light clipped by the sensor is then reconstructed
    /// bright enough to explain the light it spills around it, instead of
    /// ringing. By default none.
    pub saturated: Option<&'a Array2<bool>>,
}

/// A deconvolver planned for one image shape, one kernel and one boundary
/// mode ("plan once, apply many"), reused across channels, methods and
/// iterations. It holds the validated kernel and, per padding gap, the
/// padding geometry, the FFT plans and the kernel's transfer function.
///
/// Padding: with [`Boundary::Unknown`] and [`Boundary::Reflect`] each axis
/// gets the mirror and fade of [`crate::boundary`] plus a gap as wide as
/// the solver's reach ([`crate::reach::solver_reach`]), so the far side of
/// the FFT wrap is out of the filter's reach (with [`Boundary::Unknown`]
/// the sparse prior and the least-squares solve pad the mirror and fade
/// alone: [`crate::boundary::solver_gap`]); [`crate::deblur`] runs
/// exactly this path, so both give the same image. [`Boundary::Periodic`]
/// pads nothing. With [`Boundary::Unknown`] the padded pixels are unknowns
/// of the solve ([`crate::operator`]); the Wiener filter then is the
/// regularised least-squares solution by conjugate gradients
/// ([`crate::solvers::least_squares`]), BM3D deconvolves the frame extended
/// by the blur of the sparse prior's unknown-boundary estimate.
///
/// `T` is the working precision of the FFTs (`f32` by default; `f64` where
/// the last digits matter). Inputs and outputs are `f32` planes.
pub struct Deconvolver<T: Real = f32> {
    shape: (usize, usize),
    kernel: Kernel,
    boundary: Boundary,
    /// Planned operators by padding gap.
    grids: Mutex<Vec<(usize, Arc<Convolution<T>>)>>,
    /// Reaches of the solvers seen so far.
    reaches: Mutex<Vec<(Solver, usize)>>,
    /// How the sparse prior's x-steps are solved where the data are masked
    /// ([`CgPolicy`]). By default (`None`) [`CgPolicy::REPREDICT`], or
    /// [`CgPolicy::WEIGHTED`] with data weights or saturated pixels.
    pub cg: Option<CgPolicy>,
}

impl<T: Real> Deconvolver<T> {
    /// Plans deconvolution of `shape = (height, width)` images by `kernel`.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `kernel` if it is larger than the image.
    pub fn new(shape: (usize, usize), kernel: &Kernel, boundary: Boundary) -> Result<Self> {
        kernel.check_fits(shape)?;
        Ok(Deconvolver {
            shape,
            kernel: kernel.clone(),
            boundary,
            grids: Mutex::new(Vec::new()),
            reaches: Mutex::new(Vec::new()),
            cg: None,
        })
    }

    /// Image shape `(height, width)`.
    pub fn shape(&self) -> (usize, usize) {
        self.shape
    }

    /// The kernel.
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    /// The boundary mode.
    pub fn boundary(&self) -> Boundary {
        self.boundary
    }

    /// The reach of `solver` for this kernel (computed once per solver).
    pub fn reach(&self, solver: &Solver) -> usize {
        let mut cache = self.reaches.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, r)) = cache.iter().find(|(s, _)| s == solver) {
            return *r;
        }
        let r = solver_reach(&self.kernel, solver);
        cache.push((solver.clone(), r));
        r
    }

    /// The padding gap per axis that `solver` runs with.
    fn gap(&self, solver: &Solver) -> usize {
        solver_gap(self.boundary, self.kernel.radius(), solver, || {
            self.reach(solver)
        })
    }

    /// The operator with at least `gap` padding (planned once per gap).
    fn grid(&self, gap: usize) -> Arc<Convolution<T>> {
        let mut grids = self.grids.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, g)) = grids.iter().find(|(g, _)| *g == gap) {
            return g.clone();
        }
        let g = Arc::new(Convolution::new(
            self.shape,
            &self.kernel,
            self.boundary,
            gap,
        ));
        grids.push((gap, g.clone()));
        g
    }

    /// Padded FFT shape `(height, width)` that `solver` runs on.
    pub fn padded_shape(&self, solver: &Solver) -> (usize, usize) {
        self.grid(self.gap(solver)).geom.padded_shape()
    }

    fn check(&self, plane: &Plane) {
        assert_eq!(
            plane.dim(),
            self.shape,
            "plane shape differs from the planned shape"
        );
    }

    /// Deconvolves one channel with `method` (parameters fixed for this
    /// plane by [`Method::solver`], the noise sigma estimated if the method
    /// asks for it).
    ///
    /// # Errors
    /// [`Error::Invalid`] for out-of-range parameter values
    /// ([`Method::validate`]) or a plane of another shape;
    /// [`Error::Interrupted`] when the current cancellation token was
    /// cancelled during the solve ([`ipsf_core::cancel`]).
    pub fn run(&self, plane: &Plane, method: &Method) -> Result<Plane> {
        self.run_with(plane, method, &RunOptions::default())
    }

    /// [`Deconvolver::run`] with options.
    ///
    /// # Errors
    /// As [`Deconvolver::run`].
    pub fn run_with(&self, plane: &Plane, method: &Method, opts: &RunOptions) -> Result<Plane> {
        method.validate()?;
        if plane.dim() != self.shape {
            return Err(Error::invalid(
                "image",
                format!(
                    "is {} x {}, the deconvolver was planned for {} x {}",
                    plane.nrows(),
                    plane.ncols(),
                    self.shape.0,
                    self.shape.1
                ),
            ));
        }
        check_weights(method, opts.weights, opts.saturated, self.shape)?;
        let sigma = method.sigma_for(plane);
        let solver = method.solver(plane, &self.kernel, sigma);
        let out = self.solve(plane, &solver, opts);
        // An interrupted solve stopped early: its plane is not an answer.
        ipsf_core::cancel::check()?;
        Ok(out)
    }

    /// Runs `solver` (every parameter fixed) on one channel. The iterative
    /// solvers stop between iterations when [`ipsf_core::cancel::requested`]
    /// (an interrupt); the plane they return then is unfinished, and the
    /// caller checks [`ipsf_core::cancel::check`] before using it.
    ///
    /// # Panics
    /// If `plane` (or `opts.weights`) is not of the planned shape, or weights
    /// are given to a solver other than [`Solver::Sparse`].
    pub fn solve(&self, plane: &Plane, solver: &Solver, opts: &RunOptions) -> Plane {
        self.check(plane);
        if let Some(wt) = opts.weights {
            self.check(wt);
        }
        if let Some(sm) = opts.saturated {
            assert_eq!(
                sm.dim(),
                self.shape,
                "saturated mask shape differs from the plane's"
            );
        }
        assert!(
            (opts.weights.is_none() && opts.saturated.is_none())
                || matches!(solver, Solver::Sparse(_)),
            "data weights and saturated pixels apply to the sparse prior only"
        );
        let grid = self.grid(self.gap(solver));
        let fill = opts.fill.unwrap_or_else(|| mean(plane) as f32);
        let none = |_: usize, _: usize| {};
        let progress = opts.progress.unwrap_or(&none);
        let unknown = self.boundary == Boundary::Unknown;
        let data = || {
            DataTerm::new(
                &grid.geom,
                self.boundary,
                plane,
                fill,
                opts.weights,
                opts.saturated,
            )
        };
        let geom = &grid.geom;
        let weighted = opts.weights.is_some() || opts.saturated.is_some();
        let policy = self.cg.unwrap_or(CgPolicy::for_operator(true, weighted));
        match solver {
            Solver::Wiener(nsr) if !unknown => grid.wiener(plane, *nsr, fill),
            Solver::Wiener(nsr) => {
                let data = data();
                let mut x = data.y.clone();
                solvers::least_squares(&*grid, &data, reg_of(*nsr), &mut x);
                geom.crop(&x)
            }
            Solver::Sparse(p) => {
                let mut data = data();
                let mut x = data.y.clone();
                solvers::sparse_prior(&*grid, &mut data, p, policy, &mut x, progress);
                geom.crop(&x)
            }
            Solver::RichardsonLucy(n) => {
                let data = data();
                let mut x = vec![T::zero(); data.y.len()];
                solvers::richardson_lucy(&*grid, &data, *n, &mut x, progress);
                geom.crop(&x)
            }
            Solver::Bm3d(p) => {
                let mut data = data();
                if unknown {
                    // The frame's extension: the blur of the sparse prior's
                    // unknown-boundary estimate (its own noise level).
                    let sp = SparseParams::for_noise(2.0 / 3.0, p.sigma);
                    let mut x = data.y.clone();
                    solvers::sparse_prior(&*grid, &mut data, &sp, policy, &mut x, &|_, _| {});
                    let mut hx = vec![T::zero(); x.len()];
                    grid.forward(&x, &mut hx);
                    let mut u = vec![T::zero(); x.len()];
                    data.repredict(&hx, &mut u);
                    data.y = u;
                }
                grid.bm3d_deblur(&data.y, p, fill, progress)
            }
        }
    }

    /// Wiener deconvolution `X = conj(H) Y / (|H|^2 + NSR)`: [`Deconvolver::solve`]
    /// with [`Solver::Wiener`] and default options.
    ///
    /// # Panics
    /// If `plane` is not of the planned shape.
    pub fn wiener(&self, plane: &Plane, nsr: Nsr) -> Plane {
        self.solve(plane, &Solver::Wiener(nsr), &RunOptions::default())
    }

    /// Blurs `plane` with the kernel (the forward model) on the padded grid
    /// of the mirror and fade alone (circularly for [`Boundary::Periodic`]),
    /// the padding filled with the plane's mean, and crops.
    ///
    /// # Panics
    /// If `plane` is not of the planned shape.
    pub fn blur(&self, plane: &Plane) -> Plane {
        self.check(plane);
        self.grid(0).blur(plane, mean(plane) as f32)
    }
}

/// The quadratic regulariser of a Wiener filter's NSR.
pub(crate) fn reg_of<T: Real>(nsr: Nsr) -> Reg<T> {
    match nsr {
        Nsr::Constant(c) => Reg::Identity(T::of64(c)),
        Nsr::Laplacian(l0) => Reg::Laplacian(T::of64(l0)),
    }
}

/// Checks data weights and saturated pixels for `method` on images of
/// `shape`: only the sparse prior takes them, and they must have the
/// image's shape.
///
/// # Errors
/// [`Error::Invalid`] naming `weights` or `saturated`.
pub(crate) fn check_weights(
    method: &Method,
    weights: Option<&Plane>,
    saturated: Option<&Array2<bool>>,
    shape: (usize, usize),
) -> Result<()> {
    if let Some(sm) = saturated {
        if !matches!(method, Method::HyperLaplacian { .. } | Method::Tv { .. }) {
            return Err(Error::invalid(
                "saturated",
                "saturated pixels are modelled by the hyper-laplacian and tv methods only",
            ));
        }
        if sm.dim() != shape {
            return Err(Error::invalid(
                "saturated",
                format!(
                    "mask is {} x {}, the image is {} x {}",
                    sm.nrows(),
                    sm.ncols(),
                    shape.0,
                    shape.1
                ),
            ));
        }
    }
    let Some(wt) = weights else {
        return Ok(());
    };
    if !matches!(method, Method::HyperLaplacian { .. } | Method::Tv { .. }) {
        return Err(Error::invalid(
            "weights",
            "data weights apply to the hyper-laplacian and tv methods only",
        ));
    }
    if wt.dim() != shape {
        return Err(Error::invalid(
            "weights",
            format!(
                "are {} x {}, the image is {} x {}",
                wt.nrows(),
                wt.ncols(),
                shape.0,
                shape.1
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipsf_core::cancel::CancelToken;

    /// A cancelled token makes every iterative method return
    /// [`Error::Interrupted`], stopped before its first iteration (the
    /// solve's unfinished result is its starting point, the observation).
    #[test]
    fn a_cancelled_token_interrupts_the_iterative_methods() {
        let plane = Plane::from_shape_fn((48, 40), |(i, j)| {
            (0.3 + 0.2 * ((i * 7 + j * 3) % 5) as f32 / 4.0).min(1.0)
        });
        let kernel = Kernel::new(Array2::from_elem((5, 5), 1.0 / 25.0)).unwrap();
        let d = Deconvolver::<f32>::new(plane.dim(), &kernel, Boundary::Reflect).unwrap();
        let token = CancelToken::new();
        token.cancel();
        for method in [
            Method::from_flags(None, None, Some(0.01), None).unwrap(),
            Method::from_flags(
                Some(crate::MethodKind::RichardsonLucy),
                None,
                None,
                Some(20),
            )
            .unwrap(),
        ] {
            assert!(d.run(&plane, &method).is_ok(), "no token: computed");
            let r = token.scope(|| d.run(&plane, &method));
            assert!(matches!(r, Err(Error::Interrupted)), "{:?}", r.err());
            let solver = method.solver(&plane, &kernel, Some(0.01));
            let unfinished = token.scope(|| d.solve(&plane, &solver, &RunOptions::default()));
            let worst = unfinished
                .iter()
                .zip(&plane)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < 1e-6, "stopped before the first iteration: {worst}");
        }
    }
}
