//! The pipeline: photograph in linear light -> noise model -> kernel(s) ->
//! deblur -> clip -> encode.

use ipsf_core::{Image, Plane, Result, Transfer};
use ipsf_restore::{
    Boundary, DeblurOptions, Deconvolver, Method, Noise, RunOptions, SpaceVariantDeconvolver,
    WienerNsr, deblur_channel,
};
use ndarray::Array2;
use serde::Serialize;

use crate::input::Photo;
use crate::kernels::{KernelSource, KernelSummary, Kernels};
use crate::motion::{MotionSource, motion_kernels};
use crate::noise::{self, ChannelNoise};
use ipsf_restore::noise::PoissonGaussian;

/// What to do with a photograph.
#[derive(Clone, Debug)]
pub struct DeblurRequest {
    /// Where the kernel comes from.
    pub kernel: KernelSource,
    /// A known image motion: each cell is deblurred with the moving-point
    /// IPSF of its motion ([`motion_kernels`]; the kernel source gives the
    /// radius and focus offset). By default none: the source's kernel(s).
    pub motion: Option<MotionSource>,
    /// The method and its parameters ([`Method::from_flags`] resolves the
    /// command line's flags); [`Noise::Estimate`] fits the noise per
    /// channel.
    pub method: Method,
    /// What lies beyond the frame. By default (`None`) the method's own
    /// ([`Method::default_boundary`]: unknown pixels, the Wiener filter's
    /// closed form on the reflected frame).
    pub boundary: Option<Boundary>,
    /// How to encode the result; by default as the input was encoded.
    pub out_transfer: Option<Transfer>,
    /// With the noise fitted and the sparse prior: weight each pixel's data
    /// by its own noise level ([`noise::weights`]) instead of one RMS sigma
    /// for the channel. Measured +0.09 and +0.21 dB on shot-noise captures
    /// (full wells 8,000 and 4,000 e-), five conjugate-gradient steps in
    /// every x-step ([`ipsf_restore::CgPolicy::WEIGHTED`]). By default off.
    pub noise_weights: bool,
    /// Clip the result to `[0, 1]` before encoding. By default on; off
    /// (`--no-clip`), a float output keeps values above 1 (a clipped
    /// highlight deblurred above full scale) and below 0.
    pub clip: bool,
    /// The sensor's noise, given instead of fitted when the method's noise
    /// is [`Noise::Estimate`]: the Poisson-Gaussian model on the raw
    /// `[0, 1]` scale before white balance ([`noise::given_photo`]). By
    /// default `None`: fitted ([`noise::estimate_photo`]).
    pub sensor_noise: Option<PoissonGaussian>,
}

impl DeblurRequest {
    /// A request with the default method (sparse prior, noise estimated),
    /// the method's boundary and the input's encoding for the output.
    pub fn new(kernel: KernelSource) -> Self {
        DeblurRequest {
            kernel,
            motion: None,
            method: Method::default(),
            boundary: None,
            out_transfer: None,
            noise_weights: false,
            clip: true,
            sensor_noise: None,
        }
    }
}

/// What [`deblur_photo`] did, for the user (serialisable, for `--json` and
/// Python).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeblurReport {
    /// The method's name, as `--method` spells it.
    pub method: &'static str,
    /// The kernel(s).
    pub kernel: KernelSummary,
    /// The noise of each channel.
    pub noise: Vec<ChannelNoise>,
    /// Saturated pixels, summed over the channels.
    pub saturated_px: u64,
    /// Whether the method left the saturated pixels out of the data (the
    /// sparse prior does; Wiener and Richardson-Lucy treat them as data).
    pub saturated_masked: bool,
    /// Tiles per channel (1 when untiled).
    pub tiles: usize,
    /// Result values clipped to `[0, 1]`, and all values.
    pub clipped_values: u64,
    /// Values in the result (pixels x channels).
    pub values: u64,
    /// How the result is encoded.
    pub out_transfer: String,
    /// Whether each pixel's data was weighted by its fitted noise level.
    pub noise_weights: bool,
}

impl DeblurReport {
    /// Lines for the user (without a program prefix): the kernel, the
    /// noise, the saturated pixels, tiling and clipping.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        let k = &self.kernel;
        if let Some(s) = k.normalised_from {
            let name = k.name.as_deref().unwrap_or("kernel");
            out.push(format!(
                "warning: {name}: kernel sums to {s}; normalised to 1"
            ));
        }
        if k.cells != (1, 1) {
            let (lo, hi) = k.mu_range.unwrap_or((0.0, 0.0));
            out.push(format!(
                "kernel field: {} x {} cells of {} x {} px kernels, mu {lo:.3} to {hi:.3}",
                k.cells.0, k.cells.1, k.side_px, k.side_px
            ));
        } else if k.source == "camera" {
            out.push(format!(
                "camera kernel: one {} x {} px IPSF (R = {:.3} px) for the whole frame",
                k.side_px,
                k.side_px,
                k.radius_px.unwrap_or(0.0)
            ));
        }
        if let Some(hi) = k.mu_range.map(|r| r.1).filter(|&m| m > 1.0) {
            out.push(format!(
                "warning: mu reaches {hi:.3} > 1: there the blur centre leaves the blur disc"
            ));
        }
        let fitted: Vec<&ChannelNoise> = self
            .noise
            .iter()
            .filter(|n| n.full_well_e.is_some())
            .collect();
        if !fitted.is_empty() {
            let per_channel: Vec<String> = fitted
                .iter()
                .map(|n| {
                    let shot = match n.full_well_e {
                        Some(f) if f.is_finite() && f < 1e12 => format!("full well {f:.0} e-"),
                        _ => "no shot noise".into(),
                    };
                    format!("{shot}, read noise {:.5}", n.read_noise.unwrap_or(0.0))
                })
                .collect();
            out.push(format!(
                "fitted noise (Poisson-Gaussian): {}",
                per_channel.join("; ")
            ));
        }
        let est: Vec<String> = self
            .noise
            .iter()
            .filter(|n| n.estimated)
            .map(|n| format!("{:.5}", n.sigma))
            .collect();
        if !est.is_empty() {
            out.push(format!("estimated noise sigma: {}", est.join(", ")));
        }
        if self.saturated_px > 0 {
            let how = if self.saturated_masked {
                "left out of the data (unknown)".to_string()
            } else {
                format!(
                    "treated as data by {} (the default method leaves them out)",
                    self.method
                )
            };
            out.push(format!(
                "{} saturated pixel values ({:.2}%) {how}",
                self.saturated_px,
                100.0 * self.saturated_px as f64 / self.values.max(1) as f64
            ));
        }
        if self.tiles > 1 {
            out.push(format!("processed in {} tiles per channel", self.tiles));
        }
        if self.clipped_values > 0 {
            out.push(format!(
                "clipped {} of {} values ({:.2}%) to [0, 1]",
                self.clipped_values,
                self.values,
                100.0 * self.clipped_values as f64 / self.values.max(1) as f64
            ));
        }
        out
    }
}

/// The method of `method`'s kind with the noise sigma `sigma` given (for a
/// method that uses a sigma).
fn with_sigma(method: &Method, sigma: f64) -> Method {
    match *method {
        Method::Wiener {
            nsr: WienerNsr::FromNoise(_),
        } => Method::Wiener {
            nsr: WienerNsr::FromNoise(Noise::Sigma(sigma)),
        },
        Method::HyperLaplacian { .. } => Method::HyperLaplacian {
            noise: Noise::Sigma(sigma),
        },
        Method::Tv { .. } => Method::Tv {
            noise: Noise::Sigma(sigma),
        },
        Method::Bm3d { .. } => Method::Bm3d {
            noise: Noise::Sigma(sigma),
        },
        other => other,
    }
}

/// The orthonormal opponent colour transform of BM3D's colour form
/// (Dabov et al. 2007): rows luminance `(1, 1, 1) / sqrt 3`, red-blue
/// `(1, 0, -1) / sqrt 2`, green-magenta `(1, -2, 1) / sqrt 6`. Its inverse
/// is its transpose.
const OPPONENT: [[f32; 3]; 3] = {
    const A: f32 = 0.577_350_26; // 1 / sqrt 3
    const B: f32 = std::f32::consts::FRAC_1_SQRT_2;
    const C: f32 = 0.408_248_3; // 1 / sqrt 6
    [[A, A, A], [B, 0.0, -B], [C, -2.0 * C, C]]
};

/// RGB planes in the opponent colour space, and the BM3D method of each
/// opponent channel: independent white noise of deviations `sigma_c` per
/// RGB channel is, in channel `k`, white noise of variance
/// `sum_c T_kc^2 sigma_c^2`.
fn to_opponent(rgb: &[Plane], methods: &[Method]) -> (Vec<Plane>, Vec<Method>) {
    let sigma: Vec<f64> = methods
        .iter()
        .map(|m| match m.noise() {
            Some(Noise::Sigma(s)) => s,
            _ => unreachable!("the pipeline fixes every channel's sigma first"),
        })
        .collect();
    let planes = OPPONENT
        .iter()
        .map(|t| {
            let mut p = rgb[0].mapv(|v| t[0] * v);
            p.scaled_add(t[1], &rgb[1]);
            p.scaled_add(t[2], &rgb[2]);
            p
        })
        .collect();
    let methods = OPPONENT
        .iter()
        .map(|t| {
            let var: f64 = t
                .iter()
                .zip(&sigma)
                .map(|(&a, &s)| (a as f64 * s).powi(2))
                .sum();
            Method::Bm3d {
                noise: Noise::Sigma(var.sqrt()),
            }
        })
        .collect();
    (planes, methods)
}

/// Opponent planes back to RGB (the transpose of [`OPPONENT`]).
fn from_opponent(opp: &[Plane]) -> Vec<Plane> {
    (0..3)
        .map(|c| {
            let mut p = opp[0].mapv(|v| OPPONENT[0][c] * v);
            p.scaled_add(OPPONENT[1][c], &opp[1]);
            p.scaled_add(OPPONENT[2][c], &opp[2]);
            p
        })
        .collect()
}

/// Deblurs `photo` as `req` says: per channel, the noise (given, or fitted:
/// [`noise::estimate`]), the data weights (0 at saturated pixels, for the
/// sparse prior), the kernel source's kernel ([`Deconvolver`], tiled when
/// large) or kernel field ([`SpaceVariantDeconvolver`]); then the result is
/// clipped to `[0, 1]` and encoded with `req.out_transfer` (default: the
/// photograph's transfer function). `progress(done, total)` is called as
/// work completes, over all channels.
///
/// # Errors
/// The kernel source's errors ([`KernelSource::resolve`]); [`ipsf_core::Error::Invalid`]
/// for out-of-range method parameters.
pub fn deblur_photo(
    photo: &Photo,
    req: &DeblurRequest,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Image, DeblurReport)> {
    req.method.validate()?;
    let image = &photo.image;
    let (kernels, summary) = match &req.motion {
        None => req.kernel.resolve(image.dim())?,
        Some(m) => motion_kernels(&req.kernel, m, image.dim())?,
    };
    let masked = matches!(
        req.method,
        Method::HyperLaplacian { .. } | Method::Tv { .. }
    );
    let channels = image.channels();
    // Saturated pixels of each channel, for the sparse prior: one-sided
    // data (the clip level bounds the blurred image from below,
    // RunOptions::saturated), with one kernel and with a kernel field.
    let saturated: Vec<Option<&Array2<bool>>> = (0..channels)
        .map(|c| photo.saturated.get(c).filter(|_| masked))
        .collect();

    let mut noises = Vec::with_capacity(channels);
    let mut methods = Vec::with_capacity(channels);
    let mut weights: Vec<Option<Plane>> = vec![None; channels];
    ipsf_core::cancel::check()?;
    let mut fitted = match (req.method.noise(), &req.sensor_noise) {
        (Some(Noise::Estimate), Some(sensor)) => noise::given_photo(photo, sensor),
        (Some(Noise::Estimate), None) => noise::estimate_photo(photo),
        _ => Vec::new(),
    }
    .into_iter();
    for (c, plane) in image.planes().iter().enumerate() {
        ipsf_core::cancel::check()?;
        let (n, method) = match req.method.noise() {
            None => (None, req.method),
            Some(Noise::Sigma(s)) => (
                Some(ChannelNoise {
                    sigma: s,
                    estimated: false,
                    full_well_e: None,
                    read_noise: None,
                    sigma_range: None,
                }),
                req.method,
            ),
            Some(Noise::Estimate) => {
                let (n, model) = fitted.next().expect("one noise model per channel");
                match model.filter(|m| req.noise_weights && masked && m.a > 0.0) {
                    Some(model) => {
                        let sigma_ref = n.sigma_range.map_or(model.sigma_at(0.0), |r| r.0);
                        let w = noise::weights(plane, &model, sigma_ref);
                        weights[c] = Some(w);
                        (Some(n), with_sigma(&req.method, sigma_ref))
                    }
                    None => (Some(n), with_sigma(&req.method, n.sigma)),
                }
            }
        };
        noises.extend(n);
        methods.push(method);
    }
    // Progress over all channels: each channel reports its own (done, total).
    let channel_progress = |c: usize| {
        move |done: usize, total: usize| {
            progress(c * total + done, channels * total);
        }
    };
    let boundary = req.boundary.unwrap_or(req.method.default_boundary());
    let opts = DeblurOptions {
        method: req.method,
        boundary: Some(boundary),
        ..DeblurOptions::default()
    };
    let mut planes = Vec::with_capacity(channels);
    let mut tiles = 1;
    match &kernels {
        Kernels::Single(k) => {
            let whole = Deconvolver::<f32>::new(image.dim(), k, boundary)?;
            // BM3D filters colour in an opponent colour space (as CBM3D,
            // Dabov et al. 2007): the blur is the same in every channel,
            // so it commutes with the colour transform.
            let opponent = matches!(req.method, Method::Bm3d { .. }) && channels == 3;
            let converted;
            let (inputs, chan_methods): (&[Plane], &[Method]) = if opponent {
                converted = to_opponent(image.planes(), &methods);
                (&converted.0, &converted.1)
            } else {
                (image.planes(), &methods)
            };
            for (c, plane) in inputs.iter().enumerate() {
                let p = channel_progress(c);
                let (out, ch) = deblur_channel(
                    &whole,
                    plane,
                    &chan_methods[c],
                    weights[c].as_ref(),
                    saturated[c],
                    &opts,
                    &p,
                )?;
                tiles = ch.tiles;
                planes.push(out);
            }
            if opponent {
                planes = from_opponent(&planes);
            }
        }
        Kernels::Field(field) => {
            let d = SpaceVariantDeconvolver::<f32>::new(field, boundary);
            for (c, plane) in image.planes().iter().enumerate() {
                ipsf_core::cancel::check()?;
                let p = channel_progress(c);
                // Saturated pixels are lower bounds, as with one kernel.
                let run = RunOptions {
                    fill: None,
                    progress: Some(&p),
                    weights: weights[c].as_ref(),
                    saturated: saturated[c],
                };
                planes.push(d.run_with(plane, &methods[c], &run)?);
            }
        }
    }
    let mut out = Image::from_planes(planes);
    let clipped = if req.clip { out.clip_to_unit() } else { 0 };
    let out_transfer = req.out_transfer.unwrap_or(photo.transfer);
    out_transfer.encode_image(&mut out);
    let values = (image.height() * image.width() * channels) as u64;
    let report = DeblurReport {
        method: req.method.kind().name(),
        kernel: summary,
        noise: noises,
        saturated_px: photo.saturated_count(),
        saturated_masked: masked,
        tiles,
        clipped_values: clipped,
        values,
        out_transfer: out_transfer.to_string(),
        noise_weights: weights.iter().any(Option::is_some),
    };
    Ok((out, report))
}
