//! The free function over whole images: per channel, tiled when large.

use ipsf_core::{Error, Image, Plane, Result};
use ndarray::{Array2, s};

use crate::boundary::Boundary;
use crate::deconv::{Deconvolver, RunOptions, check_weights};
use crate::kernel::Kernel;
use crate::method::{Method, Noise};
use crate::stats::mean;
use crate::tile;

/// Options of [`deblur`].
#[derive(Clone, Debug, PartialEq)]
pub struct DeblurOptions {
    /// The method and its parameters. By default
    /// [`Method::HyperLaplacian`] with [`Noise::Estimate`].
    pub method: Method,
    /// What lies beyond the frame. By default (`None`) the method's own
    /// ([`Method::default_boundary`]: [`Boundary::Unknown`], the Wiener
    /// filter's closed form on [`Boundary::Reflect`]).
    pub boundary: Option<Boundary>,
    /// Channels with more pixels than this are processed in tiles. By
    /// default 50 000 000.
    pub max_untiled_pixels: usize,
    /// Side of a tile's kept core, in pixels. By default 4096.
    pub tile_core: usize,
}

impl Default for DeblurOptions {
    fn default() -> Self {
        DeblurOptions {
            method: Method::default(),
            boundary: None,
            max_untiled_pixels: 50_000_000,
            tile_core: 4096,
        }
    }
}

/// What [`deblur`] did, for the user.
#[derive(Clone, Debug, PartialEq)]
pub struct DeblurReport {
    /// Noise sigma per channel (given or estimated; empty for methods that
    /// use none: constant-NSR Wiener, Richardson-Lucy).
    pub noise_sigma: Vec<f64>,
    /// Whether `noise_sigma` was estimated.
    pub estimated: bool,
    /// Tiles per channel (1 when untiled).
    pub tiles: usize,
    /// Overlap between tiles and padding gap (pixels): the largest reach of
    /// the restoration filter over the channels.
    pub reach_px: usize,
}

/// Deblurs `image` (per channel) with `kernel`: for each channel,
/// [`Deconvolver::run`] (or, above [`DeblurOptions::max_untiled_pixels`],
/// the same solver on overlapping tiles whose overlap is its reach).
///
/// # Errors
/// [`Error::Invalid`] for out-of-range method parameters, a kernel larger
/// than the image, or a periodic boundary on an image that must be tiled.
pub fn deblur(
    image: &Image,
    kernel: &Kernel,
    opts: &DeblurOptions,
) -> Result<(Image, DeblurReport)> {
    deblur_with_progress(image, kernel, opts, &|_, _| {})
}

/// [`deblur`] with `progress(done, total)` called as work completes
/// (iterations or tiles of each channel).
///
/// # Errors
/// As [`deblur`].
pub fn deblur_with_progress(
    image: &Image,
    kernel: &Kernel,
    opts: &DeblurOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Image, DeblurReport)> {
    let boundary = opts.boundary.unwrap_or(opts.method.default_boundary());
    let whole = Deconvolver::<f32>::new(image.dim(), kernel, boundary)?;
    let mut planes = Vec::with_capacity(image.channels());
    let mut report = DeblurReport {
        noise_sigma: Vec::new(),
        estimated: opts.method.noise() == Some(Noise::Estimate),
        tiles: 1,
        reach_px: 0,
    };
    for plane in image.planes() {
        let (out, ch) = deblur_channel(&whole, plane, &opts.method, None, None, opts, progress)?;
        report.noise_sigma.extend(ch.noise_sigma);
        report.tiles = ch.tiles;
        report.reach_px = report.reach_px.max(ch.reach_px);
        planes.push(out);
    }
    Ok((Image::from_planes(planes), report))
}

/// What [`deblur_channel`] did to one channel.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelReport {
    /// The noise sigma the method used (given or estimated), if it uses one.
    pub noise_sigma: Option<f64>,
    /// Tiles (1 when untiled).
    pub tiles: usize,
    /// The restoration filter's reach (tile overlap and padding gap), px.
    pub reach_px: usize,
}

/// Deblurs one channel `plane` with `method` on the deconvolver `whole`
/// (planned for the plane's shape, the kernel and the boundary):
/// [`Deconvolver::solve`], or above [`DeblurOptions::max_untiled_pixels`]
/// the same solver on overlapping tiles whose overlap is its reach (each
/// tile padded with the whole plane's mean; `weights`, if any, cut with
/// the tile). `opts.method` is not used: `method` is this channel's.
/// `weights` and `saturated` are as [`RunOptions::weights`] and
/// [`RunOptions::saturated`] take them.
///
/// # Errors
/// [`Error::Invalid`] for out-of-range method parameters, weights of
/// another shape or with a method that takes none, or a periodic boundary
/// on a plane that must be tiled; [`Error::Interrupted`] when the caller's
/// cancellation token ([`ipsf_core::cancel`]) stops the work (checked
/// between tiles and after the solve).
pub fn deblur_channel(
    whole: &Deconvolver<f32>,
    plane: &Plane,
    method: &Method,
    weights: Option<&Plane>,
    saturated: Option<&Array2<bool>>,
    opts: &DeblurOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Plane, ChannelReport)> {
    method.validate()?;
    let (h, w) = plane.dim();
    if (h, w) != whole.shape() {
        return Err(Error::invalid(
            "image",
            format!(
                "is {h} x {w}, the deconvolver was planned for {} x {}",
                whole.shape().0,
                whole.shape().1
            ),
        ));
    }
    check_weights(method, weights, saturated, (h, w))?;
    let tiled = h * w > opts.max_untiled_pixels;
    if tiled && whole.boundary() == Boundary::Periodic {
        return Err(Error::invalid(
            "boundary",
            "periodic boundaries cannot be tiled; the image is larger than the untiled limit",
        ));
    }
    let kernel = whole.kernel();
    let sigma = method.sigma_for(plane);
    let solver = method.solver(plane, kernel, sigma);
    let reach = whole.reach(&solver);
    let fill = mean(plane) as f32;
    let report = |tiles| ChannelReport {
        noise_sigma: sigma,
        tiles,
        reach_px: reach,
    };
    if !tiled {
        let run = RunOptions {
            fill: Some(fill),
            progress: Some(progress),
            weights,
            saturated,
        };
        let out = whole.solve(plane, &solver, &run);
        // A solve cut short by an interrupt is not a result.
        ipsf_core::cancel::check()?;
        return Ok((out, report(1)));
    }
    let core = opts.tile_core.max(1);
    let ys = tile::spans(h, core, reach);
    let xs = tile::spans(w, core, reach);
    let mut out = Plane::zeros((h, w));
    let mut cache: Option<Deconvolver<f32>> = None;
    let total = ys.len() * xs.len();
    let mut done = 0;
    for ty in &ys {
        for tx in &xs {
            ipsf_core::cancel::check()?;
            let shape = (ty.len, tx.len);
            if cache.as_ref().map(|d| d.shape()) != Some(shape) {
                cache = Some(Deconvolver::new(shape, kernel, whole.boundary())?);
            }
            let d = cache.as_ref().expect("just set");
            let cut = |p: &Plane| {
                p.slice(s![ty.start..ty.start + ty.len, tx.start..tx.start + tx.len])
                    .to_owned()
            };
            let sub = cut(plane);
            let sub_weights = weights.map(cut);
            let sub_saturated = saturated.map(|m| {
                m.slice(s![ty.start..ty.start + ty.len, tx.start..tx.start + tx.len])
                    .to_owned()
            });
            let run = RunOptions {
                fill: Some(fill),
                progress: None,
                weights: sub_weights.as_ref(),
                saturated: sub_saturated.as_ref(),
            };
            let res = d.solve(&sub, &solver, &run);
            out.slice_mut(s![ty.core0..ty.core1, tx.core0..tx.core1])
                .assign(&res.slice(s![
                    ty.core0 - ty.start..ty.core1 - ty.start,
                    tx.core0 - tx.start..tx.core1 - tx.start
                ]));
            done += 1;
            progress(done, total);
        }
    }
    ipsf_core::cancel::check()?;
    Ok((out, report(total)))
}
