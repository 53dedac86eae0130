//! The fast renderer: per-pixel gather into radius slabs, then one FFT
//! convolution per slab.
//!
//! On a working grid larger than the frame by a margin of at least the
//! largest blur radius plus 2 px (so the frame borders receive the light of
//! points outside the frame), for each time sample `t_i` of the plan
//! (midpoints, weight `1/N`, see [`crate::plan`]):
//!
//! 1. every working pixel `x` is mapped back to the material point `p(x)`
//!    imaged there, for each object front to back. With a telecentric lens,
//!    or at uniform depth, the map is affine at each instant and is built
//!    once per sample; otherwise (perspective lens and varying depth) it is
//!    solved per pixel by fixed-point iteration on the depth. Pixels whose
//!    material point cannot be in the object's region (a disc, rectangle or
//!    mask, grown by the 2-element reach of the interpolation) are skipped.
//! 2. The object's light at `x` is the interpolant, at `p(x)`, of its
//!    *premultiplied* lattice `v(m) alpha(m)` (texture value times the
//!    region's indicator at the lattice point `m`), so texture and coverage
//!    are interpolated jointly, exactly as the transpose of splatting each
//!    lattice point with its own flux `v alpha` (what the reference renderer
//!    does); its coverage for the objects behind is the bilinear interpolant
//!    of `alpha`. The interpolant is Catmull-Rom when the point's blur radius
//!    is 1/2 px or more and the radius-matched two-element weights of
//!    [`crate::texture::radius_weight`] below.
//! 3. The light `T alpha v / N`, `T` the transmittance of the objects in
//!    front, goes to the radius nodes `r_j = j dr`: each node receives the
//!    average over the sample's interval of its hat function
//!    `max(0, 1 - | |rho(t)| / dr - j |)`, `rho` the point's signed radius,
//!    linear in `t` over the interval (exact; split where `rho` crosses 0).
//!    At uniform depth the weights are the same for every pixel and are
//!    computed once per sample.
//!
//! The work is parallel over rows; each row runs through all samples, so its
//! slabs stay in cache. After the last row each slab is convolved with its
//! node's kernel by FFT (sum of spectra, one inverse FFT). For a focus sweep
//! a slab stands for the radii around its node, so its kernel is the
//! hat-weighted average of pixel-integrated pill boxes
//! `G_j = int hat_j(r) P(r) dr / int hat_j(r) dr` (64-point midpoint rule per
//! half-hat); this makes a uniformly swept radius exact between nodes.
//! Without a sweep the kernel is the pill box `P(r_j)` itself and the node
//! spacing is chosen so that a uniform-depth scene's radius is a node. Point
//! lights are not slabbed: their exact pill boxes are added at their exact
//! sub-pixel positions (32 sub-samples per time sample).

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use ipsf_optics::{Camera, Lens};
use ndarray::{Array2, s};
use rayon::prelude::*;
use realfft::RealFftPlanner;
use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

use crate::geometry::{Grid, Prepared, coverage, depth_range, signed_radius, transmittance};
use crate::model::{Affine, Region};
use crate::plan::{Plan, sample_time};
use crate::texture::radius_weight;

/// Wall-clock split of one fast render, s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct RenderTimes {
    /// Gather and slab deposit over all time samples.
    pub(crate) gather_s: f64,
    /// Slab FFTs, kernel spectra and the inverse FFT.
    pub(crate) fft_s: f64,
}

/// Per-object tables of one instant: signed radius, magnification (sensor
/// px per scene mm) and scene mm per material px as functions of the `t = 0`
/// depth, linear between 513 nodes over the object's depth range (one node
/// at uniform depth).
struct DepthTable {
    z_lo: f64,
    dz: f64,
    rho: Vec<f64>,
    scale: Vec<f64>,
    mm_per_px: Vec<f64>,
}

impl DepthTable {
    const NODES: usize = 513;

    fn new(camera: &Camera, prep: &Prepared, z_lo: f64, z_hi: f64, t: f64) -> Self {
        let n = if z_hi > z_lo { Self::NODES } else { 1 };
        let dz = if n > 1 {
            (z_hi - z_lo) / (n - 1) as f64
        } else {
            1.0
        };
        let axial = prep.object.motion.axial_mm_per_s;
        let mut rho = Vec::with_capacity(n);
        let mut scale = Vec::with_capacity(n);
        let mut mm = Vec::with_capacity(n);
        for j in 0..n {
            let z0 = z_lo + dz * j as f64;
            let z = z0 + axial * t;
            let ip = camera.image_point(0.0, 0.0, z, t);
            rho.push(signed_radius(camera, z, t, ip.radius_px));
            scale.push(camera.magnification(z, t) / camera.pixel_pitch_mm());
            mm.push(Prepared::mm_per_px(camera, z0));
        }
        DepthTable {
            z_lo,
            dz,
            rho,
            scale,
            mm_per_px: mm,
        }
    }

    /// Node index and fraction of depth `z0`.
    #[inline]
    fn locate(&self, z0: f64) -> (usize, f64) {
        let n = self.rho.len();
        if n == 1 {
            return (0, 0.0);
        }
        let u = ((z0 - self.z_lo) / self.dz).clamp(0.0, (n - 1) as f64);
        let j = (u as usize).min(n - 2);
        (j, u - j as f64)
    }

    #[inline]
    fn lerp(v: &[f64], (j, f): (usize, f64)) -> f64 {
        if v.len() == 1 {
            v[0]
        } else {
            v[j] + f * (v[j + 1] - v[j])
        }
    }
}

/// An object's lattice values as a padded `f32` array: element `[i][j]` is
/// the value at material `(x0 + j, y0 + i)`; outside the array the value is
/// that of the nearest element (`clamp`) or 0.
struct Lattice {
    data: Vec<f32>,
    w: usize,
    h: usize,
    x0: f64,
    y0: f64,
    clamp: bool,
}

impl Lattice {
    /// Samples `f` at the lattice points `(x0 + j, y0 + i)`.
    fn build(x0: f64, y0: f64, w: usize, h: usize, clamp: bool, f: impl Fn(f64, f64) -> f32 + Sync) -> Self {
        let mut data = vec![0.0f32; w * h];
        data.par_chunks_mut(w.max(1)).enumerate().for_each(|(i, row)| {
            let y = y0 + i as f64;
            for (j, v) in row.iter_mut().enumerate() {
                *v = f(x0 + j as f64, y);
            }
        });
        Lattice {
            data,
            w,
            h,
            x0,
            y0,
            clamp,
        }
    }

    #[inline]
    fn at(&self, i: i64, j: i64) -> f32 {
        if self.clamp {
            let i = i.clamp(0, self.h as i64 - 1) as usize;
            let j = j.clamp(0, self.w as i64 - 1) as usize;
            self.data[i * self.w + j]
        } else if i < 0 || j < 0 || i >= self.h as i64 || j >= self.w as i64 {
            0.0
        } else {
            self.data[i as usize * self.w + j as usize]
        }
    }

    /// Catmull-Rom (Keys 1981, `a = -1/2`) interpolation at material `p`.
    #[inline]
    fn cubic(&self, p: [f64; 2]) -> f32 {
        let (u, v) = (p[0] - self.x0, p[1] - self.y0);
        let (j0, i0) = (u.floor(), v.floor());
        let wx = keys((u - j0) as f32);
        let wy = keys((v - i0) as f32);
        let (i0, j0) = (i0 as i64, j0 as i64);
        if i0 >= 1 && j0 >= 1 && i0 + 2 < self.h as i64 && j0 + 2 < self.w as i64 {
            let b = (j0 - 1) as usize;
            let mut acc = 0.0f32;
            for (a, wya) in wy.iter().enumerate() {
                let r = &self.data[((i0 - 1) as usize + a) * self.w + b..][..4];
                acc += wya * (wx[0] * r[0] + wx[1] * r[1] + wx[2] * r[2] + wx[3] * r[3]);
            }
            acc
        } else {
            let mut acc = 0.0f32;
            for (a, wya) in wy.iter().enumerate() {
                for (b, wxb) in wx.iter().enumerate() {
                    acc += wya * wxb * self.at(i0 - 1 + a as i64, j0 - 1 + b as i64);
                }
            }
            acc
        }
    }

    /// Two-element interpolation at material `p` with far-neighbour weights
    /// `radius_weight(f, r_px)` per axis (bilinear for `r_px >= 1/2`).
    #[inline]
    fn two(&self, p: [f64; 2], r_px: f64) -> f32 {
        let (u, v) = (p[0] - self.x0, p[1] - self.y0);
        let (j0, i0) = (u.floor(), v.floor());
        let fx = radius_weight(u - j0, r_px) as f32;
        let fy = radius_weight(v - i0, r_px) as f32;
        let (i0, j0) = (i0 as i64, j0 as i64);
        let (a, b, c, d) = if i0 >= 0 && j0 >= 0 && i0 + 1 < self.h as i64 && j0 + 1 < self.w as i64 {
            let k = i0 as usize * self.w + j0 as usize;
            (self.data[k], self.data[k + 1], self.data[k + self.w], self.data[k + self.w + 1])
        } else {
            (
                self.at(i0, j0),
                self.at(i0, j0 + 1),
                self.at(i0 + 1, j0),
                self.at(i0 + 1, j0 + 1),
            )
        };
        let top = a + fx * (b - a);
        let bottom = c + fx * (d - c);
        top + fy * (bottom - top)
    }
}

/// Catmull-Rom (Keys 1981, `a = -1/2`) weights of the elements at offsets
/// `-1, 0, 1, 2` for a point at fraction `t` in `[0, 1)` past element 0.
#[inline]
fn keys(t: f32) -> [f32; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// Reach of the interpolation beyond a region, material px (Catmull-Rom
/// reads two elements on each side; one more for rounding).
const REACH_PX: f64 = 3.0;

/// Where an object can show, in material px, for skipping pixels.
#[derive(Clone, Copy)]
enum Bounds {
    All,
    Disc { c: [f64; 2], r: f64 },
    Rect { x0: f64, x1: f64, y0: f64, y1: f64 },
}

impl Bounds {
    /// The columns `j` in `0..cols` whose material point `p0 + j a` can be
    /// inside the bounds.
    fn columns(&self, p0: [f64; 2], a: [f64; 2], cols: usize) -> (usize, usize) {
        let full = (0, cols);
        let clip = |lo: f64, hi: f64| -> (usize, usize) {
            if !(lo <= hi) || hi < 0.0 || lo > cols as f64 - 1.0 {
                return (0, 0);
            }
            let lo = lo.max(0.0).floor() as usize;
            let hi = (hi.min(cols as f64 - 1.0).ceil() as usize + 1).min(cols);
            (lo, hi)
        };
        match *self {
            Bounds::All => full,
            Bounds::Disc { c, r } => {
                // |p0 + j a - c|^2 <= r^2: a quadratic in j.
                let d = [p0[0] - c[0], p0[1] - c[1]];
                let qa = a[0] * a[0] + a[1] * a[1];
                let qb = 2.0 * (d[0] * a[0] + d[1] * a[1]);
                let qc = d[0] * d[0] + d[1] * d[1] - r * r;
                if qa < 1e-18 {
                    return if qc <= 0.0 { full } else { (0, 0) };
                }
                let disc = qb * qb - 4.0 * qa * qc;
                if disc < 0.0 {
                    return (0, 0);
                }
                let sq = disc.sqrt();
                clip((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa))
            }
            Bounds::Rect { x0, x1, y0, y1 } => {
                let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
                for (p, ak, l, h) in [(p0[0], a[0], x0, x1), (p0[1], a[1], y0, y1)] {
                    if ak.abs() < 1e-18 {
                        if p < l || p > h {
                            return (0, 0);
                        }
                    } else {
                        let (u, v) = ((l - p) / ak, (h - p) / ak);
                        lo = lo.max(u.min(v));
                        hi = hi.min(u.max(v));
                    }
                }
                clip(lo, hi)
            }
        }
    }
}

/// An object with a surface (not a point light), ready for the gather.
struct Surface<'a> {
    prep: &'a Prepared<'a>,
    /// Premultiplied light `v alpha` on the lattice (`None`: a constant
    /// texture over the whole frame).
    light: Option<Lattice>,
    /// The region's indicator on the lattice (disc and rectangle).
    alpha: Option<Lattice>,
    /// Uniform value of a constant texture over the whole frame.
    constant: f32,
    bounds: Bounds,
    /// Whether the pixel-to-material map is affine at each instant.
    affine: bool,
    /// Depth range over the working grid, mm.
    z_range: (f64, f64),
}

impl<'a> Surface<'a> {
    fn new(prep: &'a Prepared<'a>, camera: &Camera, grid: &Grid) -> Self {
        let o = prep.object;
        let l = &prep.lattice;
        let region = &o.region;
        let b = 4.0 * (grid.rows.max(grid.cols) as f64);
        let z_range = depth_range(&o.depth, -b, b, -b, b);
        let affine = o.depth.is_uniform() || matches!(camera.lens(), Lens::Telecentric(_));
        let value = |x: f64, y: f64| prep.texture.bilinear(x, y) as f32;
        // Lattice index range of a material box, grown by the reach.
        let sub = |x0: f64, x1: f64, y0: f64, y1: f64| {
            let j0 = ((x0 - REACH_PX - l.x0).floor()).max(0.0);
            let j1 = ((x1 + REACH_PX - l.x0).ceil()).min(l.width as f64 - 1.0).max(j0);
            let i0 = ((y0 - REACH_PX - l.y0).floor()).max(0.0);
            let i1 = ((y1 + REACH_PX - l.y0).ceil()).min(l.height as f64 - 1.0).max(i0);
            (
                l.x0 + j0,
                l.y0 + i0,
                (j1 - j0) as usize + 1,
                (i1 - i0) as usize + 1,
            )
        };
        let (light, alpha, constant, bounds) = match *region {
            Region::Frame => match prep.texture.data().dim() {
                (1, 1) => (None, None, prep.texture.data()[[0, 0]], Bounds::All),
                _ => (
                    Some(Lattice::build(l.x0, l.y0, l.width, l.height, true, value)),
                    None,
                    0.0,
                    Bounds::All,
                ),
            },
            Region::Disc { center_px, radius_px } => {
                let (cx, cy, r) = (center_px[0], center_px[1], radius_px);
                let (x0, y0, w, h) = sub(cx - r, cx + r, cy - r, cy + r);
                let ind = |x: f64, y: f64| coverage(region, [x, y], 0.0) as f32;
                (
                    Some(Lattice::build(x0, y0, w, h, false, |x, y| value(x, y) * ind(x, y))),
                    Some(Lattice::build(x0, y0, w, h, false, ind)),
                    0.0,
                    Bounds::Disc {
                        c: center_px,
                        r: r + REACH_PX,
                    },
                )
            }
            Region::Rectangle { center_px, size_px } => {
                let (x0, x1) = (center_px[0] - size_px[0] / 2.0, center_px[0] + size_px[0] / 2.0);
                let (y0, y1) = (center_px[1] - size_px[1] / 2.0, center_px[1] + size_px[1] / 2.0);
                let (lx, ly, w, h) = sub(x0, x1, y0, y1);
                let ind = |x: f64, y: f64| coverage(region, [x, y], 0.0) as f32;
                (
                    Some(Lattice::build(lx, ly, w, h, false, |x, y| value(x, y) * ind(x, y))),
                    Some(Lattice::build(lx, ly, w, h, false, ind)),
                    0.0,
                    Bounds::Rect {
                        x0: x0 - REACH_PX,
                        x1: x1 + REACH_PX,
                        y0: y0 - REACH_PX,
                        y1: y1 + REACH_PX,
                    },
                )
            }
            Region::Mask(ref m) => {
                // The mask is bilinear in its own elements (0 outside it):
                // coverage per pixel, the texture on the lattice.
                let (ox, oy) = m.origin();
                let (mh, mw) = m.data().dim();
                (
                    Some(Lattice::build(l.x0, l.y0, l.width, l.height, true, value)),
                    None,
                    0.0,
                    Bounds::Rect {
                        x0: -ox - 1.0,
                        x1: mw as f64 - ox,
                        y0: -oy - 1.0,
                        y1: mh as f64 - oy,
                    },
                )
            }
            Region::Point { .. } => unreachable!("point lights are not surfaces"),
        };
        Surface {
            prep,
            light,
            alpha,
            constant,
            bounds,
            affine,
            z_range,
        }
    }

    /// Light (premultiplied) and coverage at material `p` for blur radius
    /// `r_px`.
    #[inline]
    fn sample(&self, p: [f64; 2], r_px: f64) -> (f32, f32) {
        let light = match &self.light {
            None => return (self.constant, 1.0),
            Some(l) if r_px >= 0.5 => l.cubic(p),
            Some(l) => l.two(p, r_px),
        };
        let alpha = match (&self.alpha, &self.prep.object.region) {
            (Some(a), _) => a.two(p, r_px),
            (None, Region::Frame) => 1.0,
            (None, region) => {
                let a = coverage(region, p, 0.0) as f32;
                return (light * a, a);
            }
        };
        (light, alpha)
    }
}

/// One surface at one time sample.
struct Instant {
    t: f64,
    /// Sensor `(x, y)` px to material px (affine surfaces).
    map: Affine,
    /// Tables at the sample time and at the ends of its interval.
    mid: DepthTable,
    lo: DepthTable,
    hi: DepthTable,
    levin_px: f64,
    /// Uniform depth: the signed radius at the sample time and the node
    /// weights of its interval.
    uniform: Option<(f64, Vec<(usize, f32)>)>,
}

impl Instant {
    fn new(s: &Surface, camera: &Camera, t: f64, dt: f64, dr: f64, nodes: usize) -> Self {
        let prep = s.prep;
        let o = prep.object;
        let (z_lo, z_hi) = s.z_range;
        let mid = DepthTable::new(camera, prep, z_lo, z_hi, t);
        let lo = DepthTable::new(camera, prep, z_lo, z_hi, t - dt / 2.0);
        let hi = DepthTable::new(camera, prep, z_lo, z_hi, t + dt / 2.0);
        let levin_px = camera.levin_shift_px(t);
        // q = [((x - levin) / sc - vx t) / mm, (y / sc - vy t) / mm] and
        // p = inverse motion of q (affine): p = A D [x, y] + A e + b.
        let at = mid.locate(z_lo);
        let (sc, mm) = (
            DepthTable::lerp(&mid.scale, at),
            DepthTable::lerp(&mid.mm_per_px, at),
        );
        let [vx, vy] = o.motion.velocity_mm_per_s;
        let inv = o.motion.inverse_affine(t);
        let d = 1.0 / (sc * mm);
        let e = [(-levin_px / sc - vx * t) / mm, (-vy * t) / mm];
        let map = Affine {
            a: [
                [inv.a[0][0] * d, inv.a[0][1] * d],
                [inv.a[1][0] * d, inv.a[1][1] * d],
            ],
            b: inv.apply(e),
        };
        let uniform = o.depth.is_uniform().then(|| {
            let r_mid = DepthTable::lerp(&mid.rho, (0, 0.0));
            let (ra, rb) = (
                DepthTable::lerp(&lo.rho, (0, 0.0)),
                DepthTable::lerp(&hi.rho, (0, 0.0)),
            );
            let mut w = Vec::new();
            hat_weights(ra, rb, dr, nodes, |n, v| w.push((n, v as f32)));
            (r_mid, w)
        });
        Instant {
            t,
            map,
            mid,
            lo,
            hi,
            levin_px,
            uniform,
        }
    }

    /// The material point imaged at sensor `(x, y)` by the general
    /// (non-affine) map: fixed point on the depth from `z_guess`; returns the
    /// point and its depth.
    #[inline]
    fn inverse_general(&self, prep: &Prepared, x: f64, y: f64, z_guess: f64) -> ([f64; 2], f64) {
        let o = prep.object;
        let [vx, vy] = o.motion.velocity_mm_per_s;
        let inv = o.motion.inverse_affine(self.t);
        let mut z0 = z_guess;
        let mut p = [0.0; 2];
        for _ in 0..3 {
            let at = self.mid.locate(z0);
            let (sc, mm) = (
                DepthTable::lerp(&self.mid.scale, at),
                DepthTable::lerp(&self.mid.mm_per_px, at),
            );
            let q = [
                ((x - self.levin_px) / sc - vx * self.t) / mm,
                (y / sc - vy * self.t) / mm,
            ];
            p = inv.apply(q);
            let z_new = o.depth.at(p[0], p[1]);
            let done = (z_new - z0).abs() <= 1e-12 * z0.abs();
            z0 = z_new;
            if done {
                break;
            }
        }
        (p, z0)
    }
}

/// Calls `add(n, w)` for the radius nodes `n dr` (`n < nodes`) with the
/// average over a time interval of their hat `max(0, 1 - | |rho| / dr - n |)`
/// when the signed radius goes linearly from `rho_a` to `rho_b` (split where
/// it crosses 0): the weights sum to 1; point evaluation when `rho` is
/// constant. Radii beyond the last node go to it.
#[inline]
fn hat_weights(rho_a: f64, rho_b: f64, dr: f64, nodes: usize, mut add: impl FnMut(usize, f64)) {
    let mut pieces = [(0.0, 0.0, 0.0); 2];
    let np = if rho_a * rho_b < 0.0 {
        let f = rho_a.abs() / (rho_a.abs() + rho_b.abs());
        pieces[0] = (rho_a.abs(), 0.0, f);
        pieces[1] = (0.0, rho_b.abs(), 1.0 - f);
        2
    } else {
        pieces[0] = (rho_a.abs(), rho_b.abs(), 1.0);
        1
    };
    let max_node = nodes - 1;
    for &(a, b, frac) in &pieces[..np] {
        let (lo, hi) = if a <= b {
            (a / dr, b / dr)
        } else {
            (b / dr, a / dr)
        };
        if hi - lo < 1e-9 {
            let n0 = (lo.floor() as usize).min(max_node - 1);
            let f = (lo - n0 as f64).min(1.0);
            add(n0, (1.0 - f) * frac);
            add(n0 + 1, f * frac);
            continue;
        }
        let first = (lo.floor() as usize).min(max_node);
        let last = (hi.ceil() as usize).min(max_node);
        let inv = 1.0 / (hi - lo);
        for n in first..=last {
            let w = (hat_integral(hi - n as f64) - hat_integral(lo - n as f64)) * inv;
            if w != 0.0 {
                add(n, w * frac);
            }
        }
    }
}

/// Antiderivative of the unit hat `max(0, 1 - |u|)`.
#[inline]
fn hat_integral(u: f64) -> f64 {
    if u <= -1.0 {
        0.0
    } else if u <= 0.0 {
        0.5 * (u + 1.0) * (u + 1.0)
    } else if u <= 1.0 {
        1.0 - 0.5 * (1.0 - u) * (1.0 - u)
    } else {
        1.0
    }
}

/// Renders the noise-free, frame-sized capture with the fast renderer
/// (module docs). `progress(done, total)` is called as rows of the working
/// grid are finished.
pub(crate) fn render(
    scene: &crate::model::Scene,
    camera: &Camera,
    plan: &Plan,
    preps: &[Prepared],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> (Array2<f64>, RenderTimes) {
    let grid = Grid::new(scene.width_px, scene.height_px, plan.margin_px);
    let (rows, cols) = (grid.rows, grid.cols);
    let dr = plan.radius_spacing_px;
    let nodes = (plan.max_radius_px / dr).floor() as usize + 2;
    let n_t = plan.time_samples;
    let t_exp = camera.exposure_s();
    let dt = t_exp / n_t as f64;
    let w_t = 1.0 / n_t as f64;
    let t_start = std::time::Instant::now();
    let surfaces: Vec<Surface> = preps
        .iter()
        .filter(|p| !p.is_point())
        .map(|p| Surface::new(p, camera, &grid))
        .collect();
    // instants[sample][surface]
    let instants: Vec<Vec<Instant>> = (0..n_t)
        .into_par_iter()
        .map(|i| {
            let t = sample_time(i, n_t, t_exp);
            surfaces
                .iter()
                .map(|s| Instant::new(s, camera, t, dt, dr, nodes))
                .collect()
        })
        .collect();
    // Slabs, laid out [row][node][col] so that rows can be filled in parallel.
    let mut slabs = vec![0.0f32; rows * nodes * cols];
    let done = AtomicUsize::new(0);
    let used: Vec<bool> = slabs
        .par_chunks_mut(nodes * cols)
        .enumerate()
        .map(|(i, row)| {
            let mut used = vec![false; nodes];
            let mut trans = vec![0.0f32; cols];
            // Depth of the previous sample's solution per surface and column
            // (the start of the next fixed-point iteration).
            let mut z_prev = vec![0.0f64; surfaces.len() * cols];
            let y = grid.y0 + i as f64;
            for inst in &instants {
                trans.iter_mut().for_each(|v| *v = 1.0);
                for (k, (s, it)) in surfaces.iter().zip(inst).enumerate() {
                    gather_row(
                        s,
                        it,
                        &grid,
                        y,
                        row,
                        cols,
                        nodes,
                        dr,
                        w_t as f32,
                        &mut trans,
                        &mut z_prev[k * cols..(k + 1) * cols],
                        &mut used,
                    );
                }
            }
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress(d, rows);
            used
        })
        .reduce(
            || vec![false; nodes],
            |a, b| a.iter().zip(&b).map(|(x, y)| *x || *y).collect(),
        );
    // Point lights: exact pill boxes at their exact positions, 32 midpoint
    // sub-samples per time sample (they are few and cheap).
    let mut direct = Array2::<f64>::zeros((rows, cols));
    for (k, prep) in preps.iter().enumerate() {
        let Region::Point { center_px } = prep.object.region else {
            continue;
        };
        const SUB: usize = 32;
        let flux = prep.texture.bilinear(center_px[0], center_px[1]);
        for i in 0..n_t {
            let t = sample_time(i, n_t, t_exp);
            for q in 0..SUB {
                let ts = t - dt / 2.0 + dt * (q as f64 + 0.5) / SUB as f64;
                let im = prep.forward(camera, center_px, ts);
                let trans = transmittance(camera, preps, k, im.pos, ts);
                if trans > 0.0 {
                    ipsf_psf::add_disc(
                        direct.view_mut(),
                        im.pos[0] - grid.x0,
                        im.pos[1] - grid.y0,
                        im.rho.abs(),
                        flux * trans * w_t / SUB as f64,
                    );
                }
            }
        }
    }
    let gather_s = t_start.elapsed().as_secs_f64();
    let t_fft = std::time::Instant::now();
    let mut out = convolve_slabs(&slabs, &used, rows, cols, nodes, dr, plan, &grid, scene);
    out += &direct.slice(s![
        grid.margin..grid.margin + scene.height_px,
        grid.margin..grid.margin + scene.width_px
    ]);
    (
        out,
        RenderTimes {
            gather_s,
            fft_s: t_fft.elapsed().as_secs_f64(),
        },
    )
}

/// One surface's contribution to one row of the working grid at one time
/// sample: gather, composite with `trans`, deposit into the row's slabs.
#[allow(clippy::too_many_arguments)]
#[inline]
fn gather_row(
    s: &Surface,
    it: &Instant,
    grid: &Grid,
    y: f64,
    row: &mut [f32],
    cols: usize,
    nodes: usize,
    dr: f64,
    w_t: f32,
    trans: &mut [f32],
    z_prev: &mut [f64],
    used: &mut [bool],
) {
    let prep = s.prep;
    let o = prep.object;
    let m = &it.map;
    // p(j) = p0 + j a along the row (affine surfaces).
    let p0 = m.apply([grid.x0, y]);
    let a = [m.a[0][0], m.a[1][0]];
    let (j0, j1) = if s.affine {
        s.bounds.columns(p0, a, cols)
    } else {
        (0, cols)
    };
    if j0 >= j1 {
        return;
    }
    if let Some((r_mid, weights)) = &it.uniform {
        for &(n, _) in weights {
            used[n] = true;
        }
        let r = r_mid.abs();
        for j in j0..j1 {
            let tr = trans[j];
            if tr <= 0.0 {
                continue;
            }
            // (Uniform depth: the map is affine.)
            let p = [p0[0] + j as f64 * a[0], p0[1] + j as f64 * a[1]];
            let (light, alpha) = s.sample(p, r);
            if alpha <= 0.0 && light == 0.0 {
                continue;
            }
            let l = tr * light * w_t;
            trans[j] = tr * (1.0 - alpha.clamp(0.0, 1.0));
            if l != 0.0 {
                for &(n, w) in weights {
                    row[n * cols + j] += w * l;
                }
            }
        }
        return;
    }
    for j in j0..j1 {
        let tr = trans[j];
        if tr <= 0.0 {
            continue;
        }
        let (p, z0) = if s.affine {
            let p = [p0[0] + j as f64 * a[0], p0[1] + j as f64 * a[1]];
            (p, o.depth.at(p[0], p[1]))
        } else {
            let x = grid.x0 + j as f64;
            let guess = if z_prev[j] > 0.0 { z_prev[j] } else { o.depth.at(x, y) };
            let (p, z) = it.inverse_general(prep, x, y, guess);
            z_prev[j] = z;
            (p, z)
        };
        let at = it.mid.locate(z0);
        let r = DepthTable::lerp(&it.mid.rho, at).abs();
        let (light, alpha) = s.sample(p, r);
        if alpha <= 0.0 && light == 0.0 {
            continue;
        }
        let l = (tr * light * w_t) as f64;
        trans[j] = tr * (1.0 - alpha.clamp(0.0, 1.0));
        if l != 0.0 {
            let (ra, rb) = (DepthTable::lerp(&it.lo.rho, at), DepthTable::lerp(&it.hi.rho, at));
            hat_weights(ra, rb, dr, nodes, |n, w| {
                row[n * cols + j] += (w * l) as f32;
                used[n] = true;
            });
        }
    }
}

/// Convolves each used slab with its node's kernel by FFT, sums the spectra,
/// inverts once, and crops the frame.
#[allow(clippy::too_many_arguments)]
fn convolve_slabs(
    slabs: &[f32],
    used: &[bool],
    rows: usize,
    cols: usize,
    nodes: usize,
    dr: f64,
    plan: &Plan,
    grid: &Grid,
    scene: &crate::model::Scene,
) -> Array2<f64> {
    let (fr, fc) = (fft_size(rows), fft_size(cols));
    let fft = Fft2::new(fr, fc);
    let mut total: Option<Vec<Complex<f32>>> = None;
    let mut buf = vec![0.0f32; fr * fc];
    let top = (plan.max_radius_px / dr).round() as usize;
    for node in 0..nodes {
        if !used[node] {
            continue;
        }
        buf.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..rows {
            let src = &slabs[(i * nodes + node) * cols..(i * nodes + node + 1) * cols];
            buf[i * fc..i * fc + cols].copy_from_slice(src);
        }
        let a = fft.forward(&buf);
        let ker = node_kernel(node as f64 * dr, dr, plan.swept, node == top);
        let h = ker.nrows() / 2;
        let mut kb = vec![0.0f32; fr * fc];
        for ((a_, b_), &v) in ker.indexed_iter() {
            // Centre at (0, 0), wrapped.
            let yy = (a_ as isize - h as isize).rem_euclid(fr as isize) as usize;
            let xx = (b_ as isize - h as isize).rem_euclid(fc as isize) as usize;
            kb[yy * fc + xx] += v as f32;
        }
        let kspec = fft.forward(&kb);
        match &mut total {
            None => {
                total = Some(a.iter().zip(&kspec).map(|(x, y)| x * y).collect());
            }
            Some(tot) => {
                tot.par_iter_mut()
                    .zip(a.par_iter().zip(kspec.par_iter()))
                    .for_each(|(t, (x, y))| *t += x * y);
            }
        }
    }
    let mut out = Array2::<f64>::zeros((scene.height_px, scene.width_px));
    if let Some(tot) = total {
        let img = fft.inverse(tot);
        let norm = 1.0 / (fr * fc) as f64;
        for i in 0..scene.height_px {
            for j in 0..scene.width_px {
                out[[i, j]] = img[(i + grid.margin) * fc + j + grid.margin] as f64 * norm;
            }
        }
    }
    out
}

/// A 2-D real FFT of a fixed size: rows by `realfft`, columns by `rustfft`.
/// Spectra are stored transposed, `[kx][ky]`, with `cols / 2 + 1` rows of
/// `rows` values. Unnormalised: inverse(forward(x)) = rows cols x.
struct Fft2 {
    rows: usize,
    cols: usize,
    r2c: Arc<dyn realfft::RealToComplex<f32>>,
    c2r: Arc<dyn realfft::ComplexToReal<f32>>,
    col_fwd: Arc<dyn rustfft::Fft<f32>>,
    col_inv: Arc<dyn rustfft::Fft<f32>>,
}

impl Fft2 {
    fn new(rows: usize, cols: usize) -> Self {
        let mut rp = RealFftPlanner::<f32>::new();
        let mut cp = FftPlanner::<f32>::new();
        Fft2 {
            rows,
            cols,
            r2c: rp.plan_fft_forward(cols),
            c2r: rp.plan_fft_inverse(cols),
            col_fwd: cp.plan_fft_forward(rows),
            col_inv: cp.plan_fft_inverse(rows),
        }
    }

    fn half(&self) -> usize {
        self.cols / 2 + 1
    }

    /// Forward transform of a `rows x cols` row-major array.
    fn forward(&self, input: &[f32]) -> Vec<Complex<f32>> {
        let (rows, cols, half) = (self.rows, self.cols, self.half());
        let mut rowspec = vec![Complex::new(0.0f32, 0.0); rows * half];
        rowspec
            .par_chunks_mut(half)
            .zip(input.par_chunks(cols))
            .for_each_init(
                || (self.r2c.make_input_vec(), self.r2c.make_scratch_vec()),
                |(buf, scratch), (out, inp)| {
                    buf.copy_from_slice(inp);
                    self.r2c
                        .process_with_scratch(buf, out, scratch)
                        .expect("sizes match the plan");
                },
            );
        // Transpose to [kx][y], then FFT each column.
        let mut spec = vec![Complex::new(0.0f32, 0.0); half * rows];
        spec.par_chunks_mut(rows).enumerate().for_each_init(
            || vec![Complex::new(0.0f32, 0.0); self.col_fwd.get_inplace_scratch_len()],
            |scratch, (kx, col)| {
                for (y, c) in col.iter_mut().enumerate() {
                    *c = rowspec[y * half + kx];
                }
                self.col_fwd.process_with_scratch(col, scratch);
            },
        );
        spec
    }

    /// Inverse transform (unnormalised) of a transposed spectrum.
    fn inverse(&self, mut spec: Vec<Complex<f32>>) -> Vec<f32> {
        let (rows, cols, half) = (self.rows, self.cols, self.half());
        spec.par_chunks_mut(rows).for_each_init(
            || vec![Complex::new(0.0f32, 0.0); self.col_inv.get_inplace_scratch_len()],
            |scratch, col| self.col_inv.process_with_scratch(col, scratch),
        );
        let mut out = vec![0.0f32; rows * cols];
        out.par_chunks_mut(cols).enumerate().for_each_init(
            || (self.c2r.make_input_vec(), self.c2r.make_scratch_vec()),
            |(buf, scratch), (y, row)| {
                for (kx, b) in buf.iter_mut().enumerate() {
                    *b = spec[kx * rows + y];
                }
                // The DC and Nyquist bins of a real signal are real; drop
                // rounding residue so realfft accepts them.
                buf[0].im = 0.0;
                if cols % 2 == 0 {
                    buf[half - 1].im = 0.0;
                }
                self.c2r
                    .process_with_scratch(buf, row, scratch)
                    .expect("sizes match the plan");
            },
        );
        out
    }
}

/// Smallest `n' >= n` of the form `2^a 3^b 5^c` (fast FFT sizes).
fn fft_size(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut k = m;
        for p in [2, 3, 5] {
            while k % p == 0 {
                k /= p;
            }
        }
        if k == 1 {
            return m;
        }
        m += 1;
    }
}

/// The pill box of radius `r` (or, `swept`, the hat-averaged pill box of the
/// radius node `r = j dr`; `left_only`: over the half hat below the node,
/// for the largest node, which no larger radius reaches) centred in a
/// `(2h+1)^2` array.
fn node_kernel(r: f64, dr: f64, swept: bool, left_only: bool) -> Array2<f64> {


    let h = (r + if swept { dr } else { 0.0 }).ceil() as usize + 1;
    let n = 2 * h + 1;
    let mut k = Array2::<f64>::zeros((n, n));
    let c = h as f64;
    if !swept {
        ipsf_psf::add_disc(k.view_mut(), c, c, r, 1.0);
        return k;
    }
    // int hat_j(r') P(r') dr' / int hat_j(r') dr' by the midpoint rule, 64
    // points on each half of the hat (only r' >= 0 counts).
    const M: usize = 64;
    let mut wsum = 0.0;
    let sides: &[f64] = if left_only { &[-1.0] } else { &[-1.0, 1.0] };
    for &side in sides {
        for q in 0..M {
            let u = (q as f64 + 0.5) / M as f64; // distance from the node, in dr
            let rr = r + side * u * dr;
            if rr < 0.0 {
                continue;
            }
            let w = 1.0 - u;
            ipsf_psf::add_disc(k.view_mut(), c, c, rr, w);
            wsum += w;
        }
    }
    k.mapv_inplace(|v| v / wsum);
    k
}

