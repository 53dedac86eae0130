//! The free function over whole images: per channel, tiled when large.

use ipsf_core::{Error, Image, Plane, Result};
use ndarray::s;

use crate::boundary::Boundary;
use crate::deconv::{Deconvolver, RunOptions};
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
    /// By default [`Boundary::Reflect`].
    pub boundary: Boundary,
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
            boundary: Boundary::default(),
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
/// than the image, or a circular boundary on an image that must be tiled.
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
    opts.method.validate()?;
    let (h, w) = image.dim();
    let tiled = h * w > opts.max_untiled_pixels;
    if tiled && opts.boundary == Boundary::Circular {
        return Err(Error::invalid(
            "boundary",
            "circular boundaries cannot be tiled; the image is larger than the untiled limit",
        ));
    }
    let whole = Deconvolver::<f32>::new((h, w), kernel, opts.boundary)?;
    let mut planes = Vec::with_capacity(image.channels());
    let mut sigmas = Vec::new();
    let mut tiles = 1;
    let mut reach_max = 0;
    for plane in image.planes() {
        let sigma = opts.method.sigma_for(plane);
        sigmas.extend(sigma);
        let solver = opts.method.solver(plane, kernel, sigma);
        let reach = whole.reach(&solver);
        reach_max = reach_max.max(reach);
        let fill = mean(plane) as f32;
        if !tiled {
            let run = RunOptions {
                fill: Some(fill),
                progress: Some(progress),
                weights: None,
            };
            planes.push(whole.solve(plane, &solver, &run));
            continue;
        }
        let core = opts.tile_core.max(1);
        let ys = tile::spans(h, core, reach);
        let xs = tile::spans(w, core, reach);
        let mut out = Plane::zeros((h, w));
        let mut cache: Option<Deconvolver<f32>> = None;
        let total = ys.len() * xs.len();
        let mut done = 0;
        let run = RunOptions {
            fill: Some(fill),
            progress: None,
            weights: None,
        };
        for ty in &ys {
            for tx in &xs {
                let shape = (ty.len, tx.len);
                if cache.as_ref().map(|d| d.shape()) != Some(shape) {
                    cache = Some(Deconvolver::new(shape, kernel, opts.boundary)?);
                }
                let d = cache.as_ref().expect("just set");
                let sub = plane
                    .slice(s![ty.start..ty.start + ty.len, tx.start..tx.start + tx.len])
                    .to_owned();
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
        tiles = total;
        planes.push(out);
    }
    let report = DeblurReport {
        noise_sigma: sigmas,
        estimated: opts.method.noise() == Some(Noise::Estimate),
        tiles,
        reach_px: reach_max,
    };
    Ok((Image::from_planes(planes), report))
}
