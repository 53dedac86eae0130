//! Deconvolution methods with their parameters inside, and the step that
//! fixes every parameter for one channel.

use ipsf_core::{Error, Plane, Result};

use crate::bm3d::Bm3dDeblurParams;
use crate::boundary::Boundary;
use crate::kernel::Kernel;
use crate::noise::estimate_noise_sigma;
use crate::nsr::{Nsr, laplacian_nsr_from_sigma};
use crate::sparse::SparseParams;

/// What is known about the noise of an image.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Noise {
    /// The noise standard deviation on the `[0, 1]` scale (finite, `>= 0`).
    Sigma(f64),
    /// Estimate sigma per channel with [`estimate_noise_sigma`] (default).
    #[default]
    Estimate,
}

/// The noise-to-signal ratio of the Wiener filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WienerNsr {
    /// A constant ratio (finite, `>= 0`).
    Constant(f64),
    /// The frequency-dependent [`Nsr::Laplacian`] ratio derived from the
    /// noise level and the image's gradient energy
    /// ([`laplacian_nsr_from_sigma`]).
    FromNoise(Noise),
}

/// A deconvolution method and its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Wiener filter, `X = conj(H) Y / (|H|^2 + NSR)`.
    Wiener {
        /// The noise-to-signal ratio.
        nsr: WienerNsr,
    },
    /// Hyper-Laplacian gradient prior, `alpha = 2/3` (the default, with
    /// [`Noise::Estimate`]).
    HyperLaplacian {
        /// The noise level that sets the data weight ([`SparseParams::for_noise`]).
        noise: Noise,
    },
    /// Total variation (`alpha = 1`).
    Tv {
        /// The noise level that sets the data weight ([`SparseParams::for_noise`]).
        noise: Noise,
    },
    /// Richardson-Lucy.
    RichardsonLucy {
        /// Iterations (`>= 1`).
        iterations: usize,
    },
    /// BM3D deconvolution: regularised inversion and collaborative
    /// filtering of its coloured noise in two stages (Dabov et al. 2008;
    /// [`crate::bm3d`]).
    Bm3d {
        /// The noise level that sets the inverse filters and the denoiser's
        /// thresholds ([`Bm3dDeblurParams::for_noise`]).
        noise: Noise,
    },
}

impl Default for Method {
    fn default() -> Self {
        Method::HyperLaplacian {
            noise: Noise::Estimate,
        }
    }
}

/// A method's name, without parameters (what `--method` names).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MethodKind {
    /// [`Method::Wiener`].
    Wiener,
    /// [`Method::HyperLaplacian`] (default).
    #[default]
    HyperLaplacian,
    /// [`Method::Tv`].
    Tv,
    /// [`Method::RichardsonLucy`].
    RichardsonLucy,
    /// [`Method::Bm3d`].
    Bm3d,
}

impl MethodKind {
    /// The method of this kind with noise knowledge `noise` (the Wiener
    /// filter gets [`WienerNsr::FromNoise`]); Richardson-Lucy, which needs
    /// no noise level, runs `iterations` iterations.
    pub fn with_noise(self, noise: Noise, iterations: usize) -> Method {
        match self {
            MethodKind::Wiener => Method::Wiener {
                nsr: WienerNsr::FromNoise(noise),
            },
            MethodKind::HyperLaplacian => Method::HyperLaplacian { noise },
            MethodKind::Tv => Method::Tv { noise },
            MethodKind::RichardsonLucy => Method::RichardsonLucy { iterations },
            MethodKind::Bm3d => Method::Bm3d { noise },
        }
    }
}

impl MethodKind {
    /// The name `--method` takes (what [`str::parse`] reads back).
    pub fn name(self) -> &'static str {
        match self {
            MethodKind::Wiener => "wiener",
            MethodKind::HyperLaplacian => "hyper-laplacian",
            MethodKind::Tv => "tv",
            MethodKind::RichardsonLucy => "richardson-lucy",
            MethodKind::Bm3d => "bm3d",
        }
    }
}

impl std::str::FromStr for MethodKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "wiener" => Ok(MethodKind::Wiener),
            "hyper-laplacian" => Ok(MethodKind::HyperLaplacian),
            "tv" => Ok(MethodKind::Tv),
            "richardson-lucy" => Ok(MethodKind::RichardsonLucy),
            "bm3d" => Ok(MethodKind::Bm3d),
            _ => Err(format!(
                "unknown method `{s}` (expected wiener, hyper-laplacian, tv, richardson-lucy or bm3d)"
            )),
        }
    }
}

impl Method {
    /// The method's kind (name).
    pub fn kind(&self) -> MethodKind {
        match self {
            Method::Wiener { .. } => MethodKind::Wiener,
            Method::HyperLaplacian { .. } => MethodKind::HyperLaplacian,
            Method::Tv { .. } => MethodKind::Tv,
            Method::RichardsonLucy { .. } => MethodKind::RichardsonLucy,
            Method::Bm3d { .. } => MethodKind::Bm3d,
        }
    }

    /// The noise knowledge the method needs a sigma from, if any.
    pub fn noise(&self) -> Option<Noise> {
        match *self {
            Method::Wiener {
                nsr: WienerNsr::FromNoise(n),
            }
            | Method::HyperLaplacian { noise: n }
            | Method::Tv { noise: n }
            | Method::Bm3d { noise: n } => Some(n),
            Method::Wiener {
                nsr: WienerNsr::Constant(_),
            }
            | Method::RichardsonLucy { .. } => None,
        }
    }

    /// Checks the parameter values (the combinations are valid by type).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `nsr`, `noise_sigma` or `iterations`.
    pub fn validate(&self) -> Result<()> {
        match (*self, self.noise()) {
            (
                Method::Wiener {
                    nsr: WienerNsr::Constant(c),
                },
                _,
            ) if !(c.is_finite() && c >= 0.0) => Err(Error::invalid(
                "nsr",
                format!("must be finite and >= 0, got {c}"),
            )),
            (_, Some(Noise::Sigma(s))) if !(s.is_finite() && s >= 0.0) => Err(Error::invalid(
                "noise_sigma",
                format!("must be finite and >= 0, got {s}"),
            )),
            (Method::RichardsonLucy { iterations: 0 }, _) => {
                Err(Error::invalid("iterations", "must be at least 1"))
            }
            _ => Ok(()),
        }
    }

    /// The noise sigma of `plane` this method uses: given, estimated with
    /// [`estimate_noise_sigma`], or `None` when it needs none.
    pub fn sigma_for(&self, plane: &Plane) -> Option<f64> {
        match self.noise()? {
            Noise::Sigma(s) => Some(s),
            Noise::Estimate => Some(estimate_noise_sigma(plane)),
        }
    }

    /// Fixes every parameter for one channel `plane` whose noise sigma is
    /// `sigma` (as [`Method::sigma_for`] gives it; ignored by methods that
    /// need none).
    ///
    /// # Panics
    /// If the method needs a sigma and `sigma` is `None`.
    pub fn solver(&self, plane: &Plane, kernel: &Kernel, sigma: Option<f64>) -> Solver {
        let need = || sigma.expect("the method needs a noise sigma");
        match *self {
            Method::Wiener {
                nsr: WienerNsr::Constant(c),
            } => Solver::Wiener(Nsr::Constant(c)),
            Method::Wiener {
                nsr: WienerNsr::FromNoise(_),
            } => Solver::Wiener(Nsr::Laplacian(laplacian_nsr_from_sigma(
                plane,
                kernel,
                need(),
            ))),
            Method::HyperLaplacian { .. } => {
                Solver::Sparse(SparseParams::for_noise(2.0 / 3.0, need()))
            }
            Method::Tv { .. } => Solver::Sparse(SparseParams::for_noise(1.0, need())),
            Method::RichardsonLucy { iterations } => Solver::RichardsonLucy(iterations),
            Method::Bm3d { .. } => Solver::Bm3d(Bm3dDeblurParams::for_noise(need())),
        }
    }
}

/// A method with every parameter fixed for one channel: what the
/// deconvolver runs.
#[derive(Clone, Debug, PartialEq)]
pub enum Solver {
    /// Wiener filter with this regularisation.
    Wiener(Nsr),
    /// Sparse gradient prior (hyper-Laplacian or TV) by half-quadratic
    /// splitting.
    Sparse(SparseParams),
    /// Richardson-Lucy with this many iterations.
    RichardsonLucy(usize),
    /// BM3D deconvolution.
    Bm3d(Bm3dDeblurParams),
}

impl Method {
    /// The boundary a method runs with when none is asked for:
    /// [`Boundary::Unknown`] for every method but the Wiener filter, whose
    /// closed form needs an extended frame ([`Boundary::Reflect`]; with
    /// [`Boundary::Unknown`] it is a least-squares solve instead).
    pub fn default_boundary(&self) -> Boundary {
        match self {
            Method::Wiener { .. } => Boundary::Reflect,
            _ => Boundary::Unknown,
        }
    }
}

/// Richardson-Lucy iterations when none are given.
pub const DEFAULT_RL_ITERATIONS: usize = 30;

impl Method {
    /// The method that `ipsf deblur`'s `--method`, `--nsr`, `--noise-sigma`
    /// and `--iterations` name (the Python package's keyword arguments are
    /// the same), so both front ends resolve them in one place:
    ///
    /// - `nsr` alone selects the Wiener filter with that constant ratio (the
    ///   paper's method); it is refused with any other method;
    /// - otherwise `kind` (default [`MethodKind::HyperLaplacian`]) with the
    ///   noise sigma when given, else [`Noise::Estimate`];
    /// - Richardson-Lucy runs `iterations` (default
    ///   [`DEFAULT_RL_ITERATIONS`]).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `nsr`, `noise_sigma` or `iterations` for a
    /// value out of range or `nsr` with a method other than Wiener.
    pub fn from_flags(
        kind: Option<MethodKind>,
        nsr: Option<f64>,
        noise_sigma: Option<f64>,
        iterations: Option<i64>,
    ) -> Result<Method> {
        let kind = match (kind, nsr) {
            (Some(k), _) => k,
            (None, Some(_)) => MethodKind::Wiener,
            (None, None) => MethodKind::default(),
        };
        let noise = match noise_sigma {
            Some(s) if !(s.is_finite() && s >= 0.0) => {
                return Err(Error::invalid(
                    "noise_sigma",
                    format!("must be a finite number >= 0, got {s}"),
                ));
            }
            Some(s) => Noise::Sigma(s),
            None => Noise::Estimate,
        };
        let iterations = match iterations {
            None => DEFAULT_RL_ITERATIONS,
            Some(n) if n >= 1 => n as usize,
            Some(n) => {
                return Err(Error::invalid(
                    "iterations",
                    format!("must be at least 1, got {n}"),
                ));
            }
        };
        match nsr {
            Some(x) if !(x.is_finite() && x >= 0.0) => Err(Error::invalid(
                "nsr",
                format!("must be a finite number >= 0, got {x}"),
            )),
            Some(_) if noise_sigma.is_some() => Err(Error::invalid(
                "nsr",
                "give either nsr or noise_sigma, not both",
            )),
            Some(_) if kind != MethodKind::Wiener => Err(Error::invalid(
                "nsr",
                "applies to wiener only; give noise_sigma for the other methods",
            )),
            Some(x) => Ok(Method::Wiener {
                nsr: WienerNsr::Constant(x),
            }),
            None => Ok(kind.with_noise(noise, iterations)),
        }
    }
}
