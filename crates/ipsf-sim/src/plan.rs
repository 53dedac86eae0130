//! The planner: how many time samples, how wide a margin, which radius
//! nodes; and the preparation of every object's texture on the domain of
//! material points the capture can image.
//!
//! # Time samples
//!
//! `N` samples at the midpoints `t_i = -T/2 + (i + 1/2) T / N`, each standing
//! for the interval `[t_i - T/(2N), t_i + T/(2N)]` (weight `1/N`). `N` is the
//! smallest count for which no point moves, nor changes its blur radius, by
//! more than `max_step_px` (0.5 px by default) within one interval:
//! `N = ceil(T max(v_pos, v_rad) / max_step_px)`. The speeds are measured at
//! 257 instants on material points of each object's own region: for a disc
//! 64 points of its rim and its centre, for a rectangle its corners and edge
//! midpoints, and for every region a 9 x 9 grid over the part of its bounding
//! box that the (margin-grown) frame shows at `t = 0`, keeping the points
//! inside the region. For the affine motions of the model with a telecentric
//! lens the image velocity is an affine function of the material point, so
//! its magnitude is convex and largest on the boundary of the (convex)
//! region: the rim and the grid's edges hold the maximum. The radius sweep
//! alone (`v_rad = 2R/T` for a focus sweep) sets the floor `N >= 2R /
//! max_step_px`, which keeps every point's radius change per interval under
//! `max_step_px` whatever its motion.

use ipsf_core::{Error, Result};
use ipsf_optics::{Camera, Capture as CaptureMode};

use crate::geometry::Prepared;
use crate::model::{Region, Scene, TextureSource};
use crate::texture::{self, Domain, Texture};

/// What the planner decided for a capture.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Plan {
    /// Number of time samples.
    pub time_samples: usize,
    /// Margin around the frame, px.
    pub margin_px: usize,
    /// Largest blur radius of any point at any instant, px.
    pub max_radius_px: f64,
    /// Largest image speed of any point, px/s.
    pub max_speed_px_per_s: f64,
    /// Largest blur-radius speed, px/s.
    pub max_radius_speed_px_per_s: f64,
    /// Spacing of the fast renderer's radius nodes, px.
    pub radius_spacing_px: f64,
    /// Whether the slabs use swept (hat-averaged) kernels.
    pub swept: bool,
}

/// Time of sample `i` of `n` (midpoints of `n` equal parts of the exposure).
pub(crate) fn sample_time(i: usize, n: usize, exposure_s: f64) -> f64 {
    -exposure_s / 2.0 + (i as f64 + 0.5) * exposure_s / n as f64
}

/// Largest number of time samples the planner accepts.
pub const MAX_TIME_SAMPLES: usize = 20_000;

/// Checks the scene against the camera ([`Scene::validate`]) and plans the
/// capture: margin, time samples, radius nodes (see the module docs).
///
/// # Errors
/// [`Error::Invalid`] if the scene does not validate; [`Error::TooLarge`] if
/// the motion needs more than [`MAX_TIME_SAMPLES`] samples.
pub fn plan(scene: &Scene, camera: &Camera) -> Result<Plan> {
    scene.validate(camera)?;
    make_plan(scene, camera)
}

/// Material points whose image speed bounds the object's (module docs):
/// points of the region's boundary and a grid over the part of its bounding
/// box within `[-hw, hw] x [-hh, hh]`, inside the region.
fn speed_probes(prep: &Prepared, camera: &Camera, hw: f64, hh: f64) -> Vec<[f64; 2]> {
    let region = &prep.object.region;
    let mut pts = Vec::new();
    // Bounding box of the region in material px (the frame box for
    // unbounded regions).
    let (x0, x1, y0, y1) = match *region {
        Region::Point { center_px } => return vec![center_px],
        Region::Disc {
            center_px: [cx, cy],
            radius_px: r,
        } => {
            for q in 0..64 {
                let a = std::f64::consts::TAU * q as f64 / 64.0;
                pts.push([cx + r * a.cos(), cy + r * a.sin()]);
            }
            pts.push([cx, cy]);
            (cx - r, cx + r, cy - r, cy + r)
        }
        Region::Rectangle {
            center_px: [cx, cy],
            size_px: [w, h],
        } => {
            for (a, b) in [(-1.0, -1.0), (0.0, -1.0), (1.0, -1.0), (-1.0, 0.0)] {
                pts.push([cx + a * w / 2.0, cy + b * h / 2.0]);
                pts.push([cx - a * w / 2.0, cy - b * h / 2.0]);
            }
            (cx - w / 2.0, cx + w / 2.0, cy - h / 2.0, cy + h / 2.0)
        }
        Region::Frame | Region::Mask(_) => (-hw, hw, -hh, hh),
    };
    let (gx0, gx1) = (x0.max(-hw), x1.min(hw));
    let (gy0, gy1) = (y0.max(-hh), y1.min(hh));
    if gx0 <= gx1 && gy0 <= gy1 {
        for a in 0..9 {
            for b in 0..9 {
                let y = [
                    gx0 + (gx1 - gx0) * b as f64 / 8.0,
                    gy0 + (gy1 - gy0) * a as f64 / 8.0,
                ];
                let p = prep.inverse(camera, y, 0.0, prep.object.depth.at(y[0], y[1]));
                let inside = match region {
                    Region::Frame | Region::Mask(_) => true,
                    // The grid spans the clipped box; keep its points in the
                    // region (boundary points count as inside).
                    _ => crate::geometry::coverage(region, p, 1e-6) > 0.0,
                };
                if inside {
                    pts.push(p);
                }
            }
        }
    }
    pts
}

/// [`plan`] without the validation, for callers that validated the scene.
pub(crate) fn make_plan(scene: &Scene, camera: &Camera) -> Result<Plan> {
    let t_exp = camera.exposure_s();
    const STEPS: usize = 256;
    let (hw, hh) = (scene.width_px as f64 / 2.0, scene.height_px as f64 / 2.0);
    let mut max_r: f64 = 0.0;
    let mut v_pos: f64 = 0.0;
    let mut v_rad: f64 = 0.0;
    let mut uniform_radius: Option<f64> = None;
    let mut all_uniform = true;
    // Two passes: the second over the frame grown by the first pass's margin.
    let mut grow = 0.0;
    for _pass in 0..2 {
        for o in &scene.objects {
            let prep = Prepared {
                object: o,
                texture: Texture::constant(0.0),
                lattice: Domain::centred(1, 1),
            };
            for p in speed_probes(&prep, camera, hw + grow, hh + grow) {
                let mut prev = prep.forward(camera, p, -t_exp / 2.0);
                for j in 1..=STEPS {
                    let t = -t_exp / 2.0 + t_exp * j as f64 / STEPS as f64;
                    let cur = prep.forward(camera, p, t);
                    let dt = t_exp / STEPS as f64;
                    let d = ((cur.pos[0] - prev.pos[0]).powi(2)
                        + (cur.pos[1] - prev.pos[1]).powi(2))
                    .sqrt();
                    v_pos = v_pos.max(d / dt);
                    v_rad = v_rad.max((cur.rho - prev.rho).abs() / dt);
                    max_r = max_r.max(cur.rho.abs()).max(prev.rho.abs());
                    let r = cur.rho.abs();
                    match uniform_radius {
                        None => uniform_radius = Some(r),
                        Some(u) if (u - r).abs() > 1e-12 => all_uniform = false,
                        _ => {}
                    }
                    prev = cur;
                }
            }
        }
        grow = max_r.ceil() + 2.0;
    }
    let step = scene.render.max_step_px;
    let n = ((t_exp * v_pos.max(v_rad) / step).ceil() as usize).max(1);
    if n > MAX_TIME_SAMPLES {
        return Err(Error::too_large(
            "motion",
            format!(
                "needs {n} time samples (image speed {v_pos:.0} px/s, radius speed {v_rad:.0} px/s); at most {MAX_TIME_SAMPLES}"
            ),
        ));
    }
    let swept = matches!(camera.capture(), CaptureMode::FocusSweep { .. });
    let target = scene.render.radius_spacing_px;
    let spacing = if swept {
        // Nodes placed so that the largest radius is a node.
        if max_r > 0.0 {
            max_r / (max_r / target).ceil()
        } else {
            target
        }
    } else if all_uniform {
        let r0 = uniform_radius.unwrap_or(0.0);
        if r0 > 0.0 {
            r0 / (r0 / target).ceil()
        } else {
            target
        }
    } else {
        target
    };
    Ok(Plan {
        time_samples: n,
        margin_px: (max_r.ceil() as usize) + 2,
        max_radius_px: max_r,
        max_speed_px_per_s: v_pos,
        max_radius_speed_px_per_s: v_rad,
        radius_spacing_px: spacing,
        swept,
    })
}

/// Splits a seed per object so that each object's random texture differs.
fn object_seed(seed: u64, k: usize) -> u64 {
    seed ^ (k as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Generates every object's texture on a domain covering all material points
/// imaged on the working grid during the exposure (and at focus times).
pub(crate) fn prepare<'a>(scene: &'a Scene, camera: &Camera, plan: &Plan) -> Vec<Prepared<'a>> {
    let t_exp = camera.exposure_s();
    let m = plan.margin_px as f64;
    let (hw, hh) = (
        scene.width_px as f64 / 2.0 + m,
        scene.height_px as f64 / 2.0 + m,
    );
    scene
        .objects
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let mut prep = Prepared {
                object: o,
                texture: Texture::constant(0.0),
                lattice: Domain::centred(1, 1),
            };
            // Lattice offset: frame pixel centres (built-in and constant
            // textures) or the image's own elements.
            let offset = |origin: f64| (-origin).rem_euclid(1.0);
            let (offx, offy) = match &o.texture {
                TextureSource::Image(t) => (offset(t.origin().0), offset(t.origin().1)),
                _ => (
                    offset((scene.width_px as f64 - 1.0) / 2.0),
                    offset((scene.height_px as f64 - 1.0) / 2.0),
                ),
            };
            let domain = {
                let (mut x0, mut x1, mut y0, mut y1) = (
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                );
                for j in 0..=32 {
                    let t = -t_exp / 2.0 + t_exp * j as f64 / 32.0;
                    for a in 0..5 {
                        for b in 0..5 {
                            let y = [
                                -hw + 2.0 * hw * b as f64 / 4.0,
                                -hh + 2.0 * hh * a as f64 / 4.0,
                            ];
                            let p = prep.inverse(camera, y, t, o.depth.at(y[0], y[1]));
                            x0 = x0.min(p[0]);
                            x1 = x1.max(p[0]);
                            y0 = y0.min(p[1]);
                            y1 = y1.max(p[1]);
                        }
                    }
                }
                // Pad, and cap at four times the working grid per side (the
                // mirror extension covers anything farther).
                let pad = 4.0 + 0.02 * (x1 - x0).max(y1 - y0);
                let (x0, x1) = ((x0 - pad).max(-4.0 * hw), (x1 + pad).min(4.0 * hw));
                let (y0, y1) = ((y0 - pad).max(-4.0 * hh), (y1 + pad).min(4.0 * hh));
                let (x0, y0) = ((x0 - offx).floor() + offx, (y0 - offy).floor() + offy);
                Domain {
                    x0,
                    y0,
                    width: ((x1 - x0).ceil() as usize + 1).max(1),
                    height: ((y1 - y0).ceil() as usize + 1).max(1),
                }
            };
            let seed = object_seed(scene.seed, k);
            prep.texture = match &o.texture {
                TextureSource::Constant(v) => Texture::constant(*v),
                TextureSource::Image(t) => t.clone(),
                TextureSource::Characters { char_height_px } => {
                    Texture::on_domain(texture::characters(&domain, seed, *char_height_px), &domain)
                }
                TextureSource::Chart => Texture::on_domain(
                    texture::chart(&domain, scene.width_px, scene.height_px),
                    &domain,
                ),
                TextureSource::DeadLeaves {
                    radius_min_px,
                    radius_max_px,
                } => Texture::on_domain(
                    texture::dead_leaves(&domain, seed, *radius_min_px, *radius_max_px),
                    &domain,
                ),
            };
            prep.lattice = domain;
            prep
        })
        .collect()
}
