//! [`simulate`]: a scene and a camera to a capture with its ground truth, its
//! deblurring kernel and its speed-ratio map.

use ipsf_core::{Kernel, Result};
use ipsf_optics::{Camera, CameraConfig, Capture as CaptureMode};
use ipsf_psf::Sizing;
use ndarray::Array2;
use rayon::prelude::*;
use serde::Serialize;

use crate::geometry::{Grid, Prepared};
use crate::model::{Region, Scene};
use crate::noise::apply_noise;
use crate::plan::{Plan, make_plan, prepare};

/// A simulated capture.
#[derive(Clone, Debug)]
pub struct Capture {
    /// The capture, noise included, `[0, 1]`.
    pub observed: Array2<f32>,
    /// The capture without noise.
    pub clean: Array2<f64>,
    /// All-in-focus, motion-frozen ground truth: every point at its position
    /// at its own focus time (at `t = 0` without a sweep).
    pub sharp: Array2<f32>,
    /// The kernel to deblur with (see [`deblur_kernel`]).
    pub kernel: Kernel,
    /// Speed ratio at every pixel, maximum over the exposure.
    pub mu_map: Array2<f64>,
    /// Direction of the image motion at every pixel, degrees counter-clockwise
    /// on screen (direction `(cos a, -sin a)` in `(x, y)`, the kernel's
    /// `angle` convention), in `(-180, 180]`: the direction of the point's
    /// displacement from the start to the end of the exposure (for linear
    /// motion its velocity; for rotation its velocity at mid-exposure), the
    /// same point [`Capture::mu_map`] is taken from. 0 where nothing moves.
    pub angle_map: Array2<f64>,
    /// Every parameter used (what `ipsf simulate` writes as `meta.json`).
    pub meta: CaptureMeta,
    /// Wall-clock time of each phase (not part of `meta`, which depends only
    /// on the scene and the camera).
    pub times: PhaseTimes,
}

/// Every parameter of a capture, serialisable as one JSON object.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CaptureMeta {
    /// Seed of every random choice.
    pub seed: u64,
    /// Gaussian read noise, `[0, 1]` scale.
    pub noise_sigma: f64,
    /// Full-well capacity for shot noise, electrons.
    pub full_well_electrons: Option<f64>,
    /// Quantisation, bits.
    pub bit_depth: Option<u8>,
    /// Radius of the deblurring kernel, px (see [`KernelInfo::radius_px`]).
    pub radius_px: f64,
    /// Focus offset of the reference depth (focus sweep), else 0.
    pub focus_offset: f64,
    /// Largest speed ratio over the frame and the exposure (`None` when it
    /// is infinite: motion in a static capture).
    pub mu_max: Option<f64>,
    /// `ipsf`, `levin` or `pillbox`.
    pub kernel: &'static str,
    /// Side of `kernel.npy`, px.
    pub kernel_size: usize,
    /// Depth the kernel is computed for, mm.
    pub reference_depth_mm: f64,
    /// Frame width, px.
    pub width_px: usize,
    /// Frame height, px.
    pub height_px: usize,
    /// Exposure time, s.
    pub exposure_s: f64,
    /// `static`, `focus-sweep` or `levin`.
    pub capture: &'static str,
    /// The camera.
    pub camera: CameraConfig,
    /// What the renderer decided.
    pub renderer: RendererMeta,
    /// The objects, front to back.
    pub objects: Vec<ObjectMeta>,
}

/// The renderer's settings and plan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RendererMeta {
    /// Which renderer.
    pub method: &'static str,
    /// Number of time samples.
    pub time_samples: usize,
    /// Margin around the frame, px.
    pub margin_px: usize,
    /// Largest motion or radius change per time sample, px.
    pub max_step_px: f64,
    /// Spacing of the radius nodes, px.
    pub radius_spacing_px: f64,
    /// Largest blur radius, px.
    pub max_radius_px: f64,
    /// Largest image speed, px/s.
    pub max_image_speed_px_per_s: f64,
    /// Largest blur-radius speed, px/s.
    pub max_radius_speed_px_per_s: f64,
}

/// One object as described in [`CaptureMeta`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObjectMeta {
    /// Name.
    pub name: String,
    /// Region (`mask` for a mask).
    pub region: String,
    /// Texture (`image` for a file).
    pub texture: String,
    /// Depth (`map` for a depth map).
    pub depth: String,
    /// Motion.
    pub motion: MotionMeta,
}

/// An object's motion as described in [`CaptureMeta`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MotionMeta {
    /// Translation on the sensor, px/s.
    pub translation_px_per_s: [f64; 2],
    /// Translation in the scene, mm/s.
    pub velocity_mm_per_s: [f64; 2],
    /// Rotation rate, degrees per second, counter-clockwise on screen.
    pub rotation_deg_per_s: f64,
    /// Centre of rotation, px.
    pub rotation_center_px: [f64; 2],
    /// Zoom rate, 1/s.
    pub zoom_rate_per_s: f64,
    /// Centre of the zoom, px.
    pub zoom_center_px: [f64; 2],
    /// Motion along the optical axis, mm/s.
    pub axial_mm_per_s: f64,
}

/// Wall-clock time of each phase of [`simulate`], s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    /// Planning.
    pub plan_s: f64,
    /// Texture generation.
    pub prepare_s: f64,
    /// Fast renderer: gather and slab deposit over all time samples.
    pub gather_s: f64,
    /// Fast renderer: slab FFTs and the inverse.
    pub fft_s: f64,
    /// Noise.
    pub noise_s: f64,
    /// Sharp image.
    pub sharp_s: f64,
    /// Speed-ratio map.
    pub mu_map_s: f64,
}

/// Simulates a capture with the fast renderer. See [`simulate_with_progress`].
///
/// # Errors
/// As [`simulate_with_progress`].
pub fn simulate(scene: &Scene, camera: &Camera) -> Result<Capture> {
    simulate_with_progress(scene, camera, &|_, _| {})
}

/// Simulates a capture with the fast renderer, calling `progress(done,
/// total)` as the renderer finishes rows of its working grid.
///
/// # Errors
/// [`ipsf_core::Error::Invalid`] if the scene does not validate against the
/// camera; [`ipsf_core::Error::TooLarge`] if the motion needs too many time
/// samples; [`ipsf_core::Error::Interrupted`] if the current cancellation
/// token was cancelled ([`ipsf_core::cancel`]; checked between the phases
/// and, in the renderer and the sharp image, between rows).
pub fn simulate_with_progress(
    scene: &Scene,
    camera: &Camera,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Capture> {
    use std::time::Instant;
    scene.validate(camera)?;
    let t0 = Instant::now();
    let plan = make_plan(scene, camera)?;
    let plan_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let preps = prepare(scene, camera, &plan);
    let prepare_s = t0.elapsed().as_secs_f64();
    // An interrupt is checked between the phases; the renderer and the
    // sharp image stop early within theirs (ipsf_core::cancel).
    ipsf_core::cancel::check()?;
    let (clean, rt) = crate::fast::render(scene, camera, &plan, &preps, progress);
    ipsf_core::cancel::check()?;
    let t0 = Instant::now();
    let observed = apply_noise(&clean, &scene.noise, scene.seed);
    let noise_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let sharp = sharp_image(scene, camera, &preps);
    ipsf_core::cancel::check()?;
    let sharp_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let (mu_map, angle_map) = motion_maps(scene, camera, &preps);
    ipsf_core::cancel::check()?;
    let mu_map_s = t0.elapsed().as_secs_f64();
    let mu_max = mu_map.iter().cloned().fold(0.0f64, f64::max);
    let z_ref = reference_depth(camera, &preps);
    let (kernel, kinfo) = deblur_kernel(camera, z_ref)?;
    let meta = CaptureMeta {
        seed: scene.seed,
        noise_sigma: scene.noise.sigma,
        full_well_electrons: scene.noise.full_well_electrons,
        bit_depth: scene.noise.bit_depth,
        radius_px: kinfo.radius_px,
        focus_offset: kinfo.focus_offset,
        mu_max: mu_max.is_finite().then_some(mu_max),
        kernel: kinfo.kind,
        kernel_size: kernel.nrows(),
        reference_depth_mm: z_ref,
        width_px: scene.width_px,
        height_px: scene.height_px,
        exposure_s: camera.exposure_s(),
        capture: capture_name(camera),
        camera: camera.config().clone(),
        renderer: renderer_meta(scene, &plan),
        objects: scene
            .objects
            .iter()
            .map(|o| ObjectMeta {
                name: o.name.clone(),
                region: region_summary(&o.region),
                texture: texture_summary(&o.texture),
                depth: depth_summary(&o.depth),
                motion: MotionMeta {
                    translation_px_per_s: o.motion.translation_px_per_s,
                    velocity_mm_per_s: o.motion.velocity_mm_per_s,
                    rotation_deg_per_s: o.motion.rotation_deg_per_s,
                    rotation_center_px: o.motion.rotation_center_px,
                    zoom_rate_per_s: o.motion.zoom_rate_per_s,
                    zoom_center_px: o.motion.zoom_center_px,
                    axial_mm_per_s: o.motion.axial_mm_per_s,
                },
            })
            .collect(),
    };
    Ok(Capture {
        observed,
        clean,
        sharp,
        kernel,
        mu_map,
        angle_map,
        meta,
        times: PhaseTimes {
            plan_s,
            prepare_s,
            gather_s: rt.gather_s,
            fft_s: rt.fft_s,
            noise_s,
            sharp_s,
            mu_map_s,
        },
    })
}

fn renderer_meta(scene: &Scene, plan: &Plan) -> RendererMeta {
    RendererMeta {
        method: "fast (gather, radius slabs, FFT)",
        time_samples: plan.time_samples,
        margin_px: plan.margin_px,
        max_step_px: scene.render.max_step_px,
        radius_spacing_px: plan.radius_spacing_px,
        max_radius_px: plan.max_radius_px,
        max_image_speed_px_per_s: plan.max_speed_px_per_s,
        max_radius_speed_px_per_s: plan.max_radius_speed_px_per_s,
    }
}

fn capture_name(camera: &Camera) -> &'static str {
    match camera.capture() {
        CaptureMode::Static => "static",
        CaptureMode::FocusSweep { .. } => "focus-sweep",
        CaptureMode::Levin { .. } => "levin",
    }
}

fn region_summary(r: &Region) -> String {
    match r {
        Region::Mask(_) => "mask".into(),
        other => format!("{other:?}"),
    }
}

fn texture_summary(t: &crate::model::TextureSource) -> String {
    match t {
        crate::model::TextureSource::Image(_) => "image".into(),
        other => format!("{other:?}"),
    }
}

fn depth_summary(d: &crate::model::Depth) -> String {
    match d {
        crate::model::Depth::Map(_) => "map".into(),
        other => format!("{other:?}"),
    }
}

/// What the deblurring kernel is.
#[derive(Clone, Debug, PartialEq)]
pub struct KernelInfo {
    /// `ipsf`, `levin` or `pillbox`.
    pub kind: &'static str,
    /// Focus sweep: `R = s_b T / 2`; Levin: the static defocus radius;
    /// static: the pill-box radius, px.
    pub radius_px: f64,
    /// Focus offset of the reference depth (focus sweep), else 0.
    pub focus_offset: f64,
}

/// The kernel the method deblurs a capture of depth `z_ref_mm` with, as
/// the camera chooses it for the pipeline too ([`Camera::deblur_kernel`]):
///
/// - focus sweep: the static IPSF ([`ipsf_psf::ipsf_analytic`], `mu = 0`) of
///   `R = s_b T / 2` at the reference depth and its focus offset (clamped to
///   `[-1, 1]`);
/// - Levin: the parabolic kernel of a static point ([`ipsf_psf::levin`],
///   zero object speed, with the static defocus pill box of the depth);
/// - static: the pill box of the reference depth's blur radius.
///
/// # Errors
/// From the kernel constructors (sizes over the limits).
pub fn deblur_kernel(camera: &Camera, z_ref_mm: f64) -> Result<(Kernel, KernelInfo)> {
    let choice = camera.deblur_kernel(z_ref_mm);
    let k = choice.kernel(&Sizing::auto())?;
    Ok((
        k.kernel,
        KernelInfo {
            kind: choice.kind(),
            radius_px: choice.radius_px(),
            focus_offset: choice.focus_offset(),
        },
    ))
}

/// Depth of the front-most surface at the frame centre at `t = 0`.
fn reference_depth(camera: &Camera, preps: &[Prepared]) -> f64 {
    for prep in preps {
        if prep.is_point() {
            continue;
        }
        let p = prep.inverse(camera, [0.0, 0.0], 0.0, prep.object.depth.at(0.0, 0.0));
        if prep.coverage(p, 1.0) >= 0.5 {
            return prep.object.depth.at(p[0], p[1]);
        }
    }
    let o = preps[0].object;
    match o.region {
        Region::Point { center_px } => o.depth.at(center_px[0], center_px[1]),
        _ => o.depth.at(0.0, 0.0),
    }
}

/// The time at which the material point `p` of `prep` is in focus, clamped to
/// the exposure; 0 without a sweep. With axial motion, the fixed point of
/// `t = t_f(z0 + v t)`.
fn own_focus_time(camera: &Camera, prep: &Prepared, p: [f64; 2]) -> f64 {
    let half = camera.exposure_s() / 2.0;
    let z0 = prep.object.depth.at(p[0], p[1]);
    let mut t = 0.0;
    for _ in 0..20 {
        let z = z0 + prep.object.motion.axial_mm_per_s * t;
        let Some(tf) = camera.focus_time_unbounded_s(z) else {
            return 0.0;
        };
        let nt = tf.clamp(-half, half);
        if (nt - t).abs() < 1e-12 {
            break;
        }
        t = nt;
    }
    t
}

/// The all-in-focus, motion-frozen image: at each pixel, objects front to
/// back, each seen where its points are at their own focus times (fixed
/// point of `p = inverse(y, t_f(p))`), pixel-area averaged like the fast
/// renderer; point lights as their flux in the pixel holding their
/// focus-time position.
pub(crate) fn sharp_image(scene: &Scene, camera: &Camera, preps: &[Prepared]) -> Array2<f32> {
    let grid = Grid::new(scene.width_px, scene.height_px, 0);
    let mut out = Array2::<f64>::zeros((scene.height_px, scene.width_px));
    // Rows not started when the caller's token is cancelled stay 0.
    let stop = ipsf_core::cancel::current().unwrap_or_default();
    out.axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each(|(i, mut row)| {
            if stop.is_cancelled() {
                return;
            }
            let y = grid.y0 + i as f64;
            for (j, v) in row.iter_mut().enumerate() {
                let x = grid.x0 + j as f64;
                let mut trans = 1.0;
                for prep in preps {
                    if prep.is_point() {
                        continue;
                    }
                    let mut p = prep.inverse(camera, [x, y], 0.0, prep.object.depth.at(x, y));
                    let mut t = 0.0;
                    for _ in 0..10 {
                        let nt = own_focus_time(camera, prep, p);
                        if nt == t {
                            break;
                        }
                        t = nt;
                        p = prep.inverse(camera, [x, y], t, prep.object.depth.at(p[0], p[1]));
                    }
                    // At the focus time the radius is 0: nearest lattice point.
                    let alpha = prep.lattice_coverage(p, 0.0);
                    if alpha <= 0.0 {
                        continue;
                    }
                    *v += trans * alpha * prep.texture.interpolate(p[0], p[1], 0.0);
                    trans *= 1.0 - alpha;
                    if trans <= 0.0 {
                        break;
                    }
                }
            }
        });
    for (k, prep) in preps.iter().enumerate() {
        let Region::Point { center_px } = prep.object.region else {
            continue;
        };
        let t = own_focus_time(camera, prep, center_px);
        let im = prep.forward(camera, center_px, t);
        let _ = k;
        let flux = prep.texture.bilinear(center_px[0], center_px[1]);
        ipsf_psf::add_disc(
            out.view_mut(),
            im.pos[0] - grid.x0,
            im.pos[1] - grid.y0,
            0.0,
            flux,
        );
    }
    out.mapv(|v| v as f32)
}

/// The speed-ratio map: at each pixel, for the front-most object there at
/// `t = 0` (coverage >= 1/2, else the last one covering it), the largest
/// over the exposure of the point's image speed (translation, rotation,
/// zoom and, with a perspective lens, the sweep's radial motion; without the
/// Levin camera's own motion) over the speed the method tolerates at that
/// depth: the blur speed `s_b` (focus sweep), the largest tracked speed
/// (Levin). Static capture: 0 where nothing moves, else infinity.
/// Speeds are finite differences over 32 equal steps of the exposure.
///
/// Returns the speed-ratio map and, for the same point, the motion
/// direction ([`Capture::angle_map`]).
pub(crate) fn motion_maps(
    scene: &Scene,
    camera: &Camera,
    preps: &[Prepared],
) -> (Array2<f64>, Array2<f64>) {
    let grid = Grid::new(scene.width_px, scene.height_px, 0);
    let t_exp = camera.exposure_s();
    const STEPS: usize = 32;
    let dt = t_exp / STEPS as f64;
    let mut out = Array2::<f64>::zeros((scene.height_px, scene.width_px));
    let mut angles = Array2::<f64>::zeros((scene.height_px, scene.width_px));
    // Rows not started when the caller's token is cancelled stay 0.
    let stop = ipsf_core::cancel::current().unwrap_or_default();
    let surfaces: Vec<&Prepared> = preps.iter().filter(|p| !p.is_point()).collect();
    let tracks: Vec<Option<AffineTrack>> = surfaces
        .iter()
        .map(|p| AffineTrack::new(camera, p, &grid, STEPS))
        .collect();
    out.axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .zip(angles.axis_iter_mut(ndarray::Axis(0)))
        .enumerate()
        .for_each(|(i, (mut row, mut angle_row))| {
            if stop.is_cancelled() {
                return;
            }
            let y = grid.y0 + i as f64;
            for (j, (v, angle)) in row.iter_mut().zip(angle_row.iter_mut()).enumerate() {
                let x = grid.x0 + j as f64;
                let mut chosen = None;
                for (k, prep) in surfaces.iter().enumerate() {
                    let p = prep.inverse(camera, [x, y], 0.0, prep.object.depth.at(x, y));
                    let a = prep.coverage(p, 1.0);
                    if a > 0.0 {
                        chosen = Some((k, p));
                        if a >= 0.5 {
                            break;
                        }
                    }
                }
                let Some((k, p)) = chosen else {
                    continue;
                };
                let (mu, chord) = match &tracks[k] {
                    Some(track) => track.mu(camera, surfaces[k], p, dt),
                    None => point_mu(camera, surfaces[k], p, STEPS, dt),
                };
                *v = mu;
                *angle = chord_angle_deg(mu, chord);
            }
        });
    // Point lights: their own pixel at t = 0.
    for prep in preps.iter().filter(|p| p.is_point()) {
        let Region::Point { center_px } = prep.object.region else {
            continue;
        };
        let (i, j) = (
            (center_px[1] - grid.y0).round(),
            (center_px[0] - grid.x0).round(),
        );
        if i >= 0.0 && j >= 0.0 && (i as usize) < scene.height_px && (j as usize) < scene.width_px {
            let (m, chord) = point_mu(camera, prep, center_px, STEPS, dt);
            let cell = &mut out[[i as usize, j as usize]];
            if m > *cell {
                *cell = m;
                angles[[i as usize, j as usize]] = chord_angle_deg(m, chord);
            }
        }
    }
    (out, angles)
}

/// The direction of a displacement `chord = [dx, dy]` (array coordinates,
/// y down) in the kernel's angle convention: `atan2(-dy, dx)` in degrees;
/// 0 when the point does not move (`mu == 0`).
fn chord_angle_deg(mu: f64, chord: [f64; 2]) -> f64 {
    if mu == 0.0 || (chord[0] == 0.0 && chord[1] == 0.0) {
        0.0
    } else {
        (-chord[1]).atan2(chord[0]).to_degrees()
    }
}

/// An object's image positions at the `steps + 1` instants of the mu map
/// as affine maps of the material point (`pos = M p + m`, without the Levin
/// camera's own motion), and its signed radius at those instants as a
/// function of depth, when its motion and the lens make the positions
/// affine (checked on two extra points): then [`AffineTrack::mu`] gives
/// [`point_mu`]'s value without imaging each pixel 33 times.
struct AffineTrack {
    maps: Vec<crate::model::Affine>,
    /// `rho[s][n]`: signed radius at instant `s`, depth node `n`.
    rho: Vec<Vec<f64>>,
    z_lo: f64,
    inv_dz: f64,
}

impl AffineTrack {
    const NODES: usize = 513;

    fn new(camera: &Camera, prep: &Prepared, grid: &Grid, steps: usize) -> Option<Self> {
        let t_exp = camera.exposure_s();
        let o = prep.object;
        if !(o.depth.is_uniform() || matches!(camera.lens(), ipsf_optics::Lens::Telecentric(_))) {
            return None;
        }
        let b = 4.0 * (grid.rows.max(grid.cols) as f64);
        let (z_lo, z_hi) = crate::geometry::depth_range(&o.depth, -b, b, -b, b);
        let n = if z_hi > z_lo { Self::NODES } else { 1 };
        let dz = if n > 1 {
            (z_hi - z_lo) / (n - 1) as f64
        } else {
            1.0
        };
        let mut maps = Vec::with_capacity(steps + 1);
        let mut rho = Vec::with_capacity(steps + 1);
        for s in 0..=steps {
            let t = -t_exp / 2.0 + s as f64 * t_exp / steps as f64;
            let lv = camera.levin_shift_px(t);
            let pos = |p: [f64; 2]| {
                let q = prep.forward(camera, p, t).pos;
                [q[0] - lv, q[1]]
            };
            let (o0, ox, oy) = (pos([0.0, 0.0]), pos([1.0, 0.0]), pos([0.0, 1.0]));
            let map = crate::model::Affine {
                a: [
                    [ox[0] - o0[0], oy[0] - o0[0]],
                    [ox[1] - o0[1], oy[1] - o0[1]],
                ],
                b: o0,
            };
            for q in [[123.25, -56.5], [-317.0, 211.75]] {
                let (f, g) = (pos(q), map.apply(q));
                if (f[0] - g[0]).abs() + (f[1] - g[1]).abs()
                    > 1e-7 * (1.0 + q[0].abs() + q[1].abs())
                {
                    return None;
                }
            }
            maps.push(map);
            let axial = o.motion.axial_mm_per_s;
            rho.push(
                (0..n)
                    .map(|j| {
                        let z = z_lo + dz * j as f64 + axial * t;
                        let ip = camera.image_point(0.0, 0.0, z, t);
                        crate::geometry::signed_radius(camera, z, t, ip.radius_px)
                    })
                    .collect(),
            );
        }
        Some(AffineTrack {
            maps,
            rho,
            z_lo,
            inv_dz: 1.0 / dz,
        })
    }

    /// As [`point_mu`] for material point `p`.
    fn mu(&self, camera: &Camera, prep: &Prepared, p: [f64; 2], dt: f64) -> (f64, [f64; 2]) {
        let n = self.rho[0].len();
        let (j, f) = if n == 1 {
            (0, 0.0)
        } else {
            let u = ((prep.object.depth.at(p[0], p[1]) - self.z_lo) * self.inv_dz)
                .clamp(0.0, (n - 1) as f64);
            let j = (u as usize).min(n - 2);
            (j, u - j as f64)
        };
        let rho = |s: usize| {
            let r = &self.rho[s];
            if n == 1 {
                r[0]
            } else {
                r[j] + f * (r[j + 1] - r[j])
            }
        };
        let mut best: f64 = 0.0;
        let mut prev = self.maps[0].apply(p);
        let mut prev_rho = rho(0);
        for s in 1..self.maps.len() {
            let cur = self.maps[s].apply(p);
            let cur_rho = rho(s);
            let speed = ((cur[0] - prev[0]).powi(2) + (cur[1] - prev[1]).powi(2)).sqrt() / dt;
            let tolerated = match *camera.capture() {
                CaptureMode::FocusSweep { .. } => (cur_rho - prev_rho).abs() / dt,
                CaptureMode::Levin { max_speed_px_per_s } => max_speed_px_per_s,
                CaptureMode::Static => 0.0,
            };
            let mu = if speed == 0.0 {
                0.0
            } else if tolerated > 0.0 {
                speed / tolerated
            } else {
                f64::INFINITY
            };
            best = best.max(mu);
            prev = cur;
            prev_rho = cur_rho;
        }
        let (first, last) = (self.maps[0].apply(p), prev);
        (best, [last[0] - first[0], last[1] - first[1]])
    }
}

/// The largest speed ratio of material point `p` over `steps` equal steps
/// of the exposure (finite differences) and its displacement from the start
/// to the end of the exposure (without the Levin camera's own motion).
fn point_mu(
    camera: &Camera,
    prep: &Prepared,
    p: [f64; 2],
    steps: usize,
    dt: f64,
) -> (f64, [f64; 2]) {
    let t_exp = camera.exposure_s();
    let mut best: f64 = 0.0;
    let mut prev = prep.forward(camera, p, -t_exp / 2.0);
    let mut prev_t = -t_exp / 2.0;
    let start = [prev.pos[0] - camera.levin_shift_px(prev_t), prev.pos[1]];
    for s in 1..=steps {
        let t = -t_exp / 2.0 + s as f64 * dt;
        let cur = prep.forward(camera, p, t);
        let dx =
            (cur.pos[0] - camera.levin_shift_px(t)) - (prev.pos[0] - camera.levin_shift_px(prev_t));
        let dy = cur.pos[1] - prev.pos[1];
        let speed = (dx * dx + dy * dy).sqrt() / dt;
        let tolerated = match *camera.capture() {
            CaptureMode::FocusSweep { .. } => (cur.rho - prev.rho).abs() / dt,
            CaptureMode::Levin { max_speed_px_per_s } => max_speed_px_per_s,
            CaptureMode::Static => 0.0,
        };
        let mu = if speed == 0.0 {
            0.0
        } else if tolerated > 0.0 {
            speed / tolerated
        } else {
            f64::INFINITY
        };
        best = best.max(mu);
        prev = cur;
        prev_t = t;
    }
    let end = [prev.pos[0] - camera.levin_shift_px(prev_t), prev.pos[1]];
    (best, [end[0] - start[0], end[1] - start[1]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Depth, Motion, Object, TextureSource};

    fn camera() -> Camera {
        // The paper's telecentric lens, focus sweep (R = 6 px).
        Camera::from_toml_str(
            "[lens]\nkind = \"telecentric\"\nf1_mm = 60.0\nf2_mm = 60.0\naperture_mm = 10.0\n\
             [sensor]\npixel_pitch_mm = 0.02\nwidth_px = 40\nheight_px = 40\n\
             [capture]\nexposure_s = 1.0\nmode = \"focus-sweep\"\nsweep = \"camera\"\n\
             sweep_distance_mm = 0.576\nfocus_mm = 60.0\n",
            "test camera",
        )
        .unwrap()
    }

    #[test]
    fn affine_track_mu_equals_point_mu() {
        // Second method: point_mu images the point at every instant.
        let cam = camera();
        let o = Object {
            name: "o".into(),
            region: Region::Frame,
            texture: TextureSource::Constant(0.5),
            depth: Depth::Plane {
                center_mm: 60.05,
                gradient_mm_per_px: [0.002, -0.001],
            },
            motion: Motion {
                translation_px_per_s: [3.0, -1.0],
                rotation_deg_per_s: 25.0,
                rotation_center_px: [4.0, 2.0],
                zoom_rate_per_s: 0.1,
                axial_mm_per_s: 0.05,
                ..Motion::default()
            },
        };
        let prep = Prepared {
            object: &o,
            texture: crate::texture::Texture::constant(0.5),
            lattice: crate::texture::Domain::centred(1, 1),
        };
        let grid = Grid::new(40, 40, 8);
        let dt = cam.exposure_s() / 32.0;
        let track =
            AffineTrack::new(&cam, &prep, &grid, 32).expect("affine for a telecentric lens");
        for p in [[0.0, 0.0], [17.5, -9.25], [-30.0, 22.0]] {
            let (a, b) = (
                track.mu(&cam, &prep, p, dt),
                point_mu(&cam, &prep, p, 32, dt),
            );
            assert!(
                (a.0 - b.0).abs() < 1e-6 * b.0.max(1e-3),
                "{p:?}: {a:?} vs {b:?}"
            );
            assert!(b.0 > 0.0);
            for k in 0..2 {
                assert!(
                    (a.1[k] - b.1[k]).abs() < 1e-6 * (1.0 + b.1[k].abs()),
                    "{p:?}: {a:?} vs {b:?}"
                );
            }
        }
    }
}
