//! Stage 1, detection: find the four fiducial discs of the target in a shot.
//!
//! The shot (linear values), smoothed by a 3 x 3 binomial filter so that
//! single noisy pixels do not fray the outlines, is thresholded at 35 % of
//! the way from its dark level (2nd percentile) to its bright level (98th
//! percentile), a level that the black discs stay below and the white paper
//! above under smooth uneven lighting. Dark 4-connected components are measured by their
//! moments; a component is disc-like when its area matches the disc of its
//! second moments (`area = 4 pi sqrt(det C)` for a uniform disc) within
//! 15 %, it fills `pi/4` of its bounding box within 0.12 and the box is
//! nearly square. Of the disc-like components, the four largest that form a
//! quadrilateral of the layout's shape, each of the size the layout gives
//! at that scale, and through which the layout's flat patches fall where
//! the shot has their levels (at least 85 % of them), are the fiducials;
//! their centroids are the projected disc centres (exact for an affine view and a centrosymmetric blur, and good
//! to a fraction of a pixel for mild perspective; registration refines).

use ipsf_core::Plane;
use rayon::prelude::*;

use crate::CalibError;
use crate::target::Layout;

/// Fraction of the way from the dark to the bright level at which the shot
/// is thresholded.
const THRESHOLD_FRACTION: f64 = 0.35;

/// Disc-like components tried, largest first.
const MAX_CANDIDATES: usize = 18;

/// Smallest component area considered, px.
pub const MIN_AREA_PX: usize = 20;

/// What detection found.
#[derive(Clone, Debug, PartialEq)]
pub struct Fiducials {
    /// Centroids `(x, y)` in sensor pixels of the fiducials, in the layout's
    /// order: top-left, top-right, bottom-right, bottom-left.
    pub centres_px: [(f64, f64); 4],
    /// Area of each fiducial's component, px.
    pub areas_px: [usize; 4],
    /// Dark components seen (at least [`MIN_AREA_PX`] px).
    pub dark_blobs: usize,
    /// Of them, disc-like.
    pub disc_like: usize,
}

#[derive(Clone, Copy, Debug)]
struct Blob {
    area: usize,
    cx: f64,
    cy: f64,
}

/// Finds the fiducials of `layout` in `shot` (module docs).
///
/// # Errors
/// [`CalibError::NotFound`] saying how many dark and disc-like blobs were
/// seen when no four of them form the target's fiducials.
pub fn detect_fiducials(shot: &Plane, layout: &Layout) -> Result<Fiducials, CalibError> {
    let (h, w) = shot.dim();
    let (lo, hi) = levels(shot);
    let not_found = |dark: usize, disc: usize, why: &str| CalibError::NotFound {
        seen: format!("{dark} dark blobs, {disc} of them disc-like; {why}"),
    };
    if !(hi - lo > 0.02) {
        return Err(not_found(0, 0, "the shot has almost no contrast"));
    }
    let thr = (lo + THRESHOLD_FRACTION * (hi - lo)) as f32;
    let smooth = binomial_3x3(shot);
    let dark: Vec<bool> = smooth.iter().map(|&v| v < thr).collect();
    let blobs = components(&dark, w, h);
    let dark_blobs = blobs.len();
    let discs: Vec<Blob> = blobs.into_iter().filter_map(|b| b.disc()).collect();
    let disc_like = discs.len();
    let mut cand = discs;
    cand.sort_by_key(|b| std::cmp::Reverse(b.area));
    // Black patches can pass the disc test and outnumber the fiducials.
    cand.truncate(MAX_CANDIDATES);
    // Expected geometry, in cells.
    let f = &layout.fiducials;
    let span_x = f[1].0 - f[0].0;
    let span_y = f[3].1 - f[0].1;
    let r = layout.fiducial_radius_cells;
    let n = cand.len();
    // Candidates ranked by how many flat patches the homography through
    // them predicts at the right level (blurred black squares can pass the
    // disc test; the layout around real fiducials cannot be faked), then by
    // area.
    let mut best: Option<([Blob; 4], f64, usize)> = None;
    for a in 0..n {
        for b in a + 1..n {
            for c in b + 1..n {
                for d in c + 1..n {
                    let set = [cand[a], cand[b], cand[c], cand[d]];
                    let Some(q) = corners(set) else { continue };
                    if !plausible(&q, span_x, span_y, r) {
                        continue;
                    }
                    let Some(score) = patch_agreement(shot, layout, &q, thr) else {
                        continue;
                    };
                    let total: usize = q.iter().map(|b| b.area).sum();
                    let better = best.as_ref().is_none_or(|(_, s, t)| {
                        score > *s + 1e-9 || ((score - *s).abs() <= 1e-9 && total > *t)
                    });
                    if better {
                        best = Some((q, score, total));
                    }
                }
            }
        }
    }
    let q = match best {
        Some((q, score, _)) if score >= MIN_PATCH_AGREEMENT => q,
        _ => {
            return Err(not_found(
                dark_blobs,
                disc_like,
                "no four of them form the target's fiducial discs",
            ));
        }
    };
    Ok(Fiducials {
        centres_px: q.map(|b| (b.cx, b.cy)),
        areas_px: q.map(|b| b.area),
        dark_blobs,
        disc_like,
    })
}

/// Least fraction of the flat patches that must show their level where the
/// fiducials put them.
const MIN_PATCH_AGREEMENT: f64 = 0.85;

/// The fraction of the layout's flat patches whose centre, mapped through
/// the homography that the four blobs give, is dark for a black patch and
/// bright for a white one; `None` if the blobs give no homography.
fn patch_agreement(shot: &Plane, layout: &Layout, q: &[Blob; 4], thr: f32) -> Option<f64> {
    let hom = crate::geometry::Homography::fit(&layout.fiducials, &q.map(|b| (b.cx, b.cy)))?;
    let (h, w) = shot.dim();
    let mut agree = 0usize;
    for p in &layout.patches {
        let r = &p.rect;
        let (u, v) = (
            0.5 * (r.x0 + r.x1) as f64 - 0.5,
            0.5 * (r.y0 + r.y1) as f64 - 0.5,
        );
        let (x, y) = hom.apply(u, v);
        let (xi, yi) = (x.round(), y.round());
        if xi >= 0.0 && yi >= 0.0 && (xi as usize) < w && (yi as usize) < h {
            let dark = shot[[yi as usize, xi as usize]] < thr;
            agree += usize::from(dark == p.black);
        }
    }
    Some(agree as f64 / layout.patches.len().max(1) as f64)
}

/// The plane filtered by the 3 x 3 binomial kernel `[1 2 1]^T [1 2 1] / 16`
/// (edges replicated): it divides the standard deviation of pixel-wise
/// independent noise by 8/3, so that the thresholded outlines of the
/// fiducials are not frayed by single noisy pixels, and moves a blurred
/// disc's outline by much less than a pixel.
fn binomial_3x3(shot: &Plane) -> Vec<f32> {
    let (h, w) = shot.dim();
    let pass = |src: &[f32], horizontal: bool| -> Vec<f32> {
        let mut out = vec![0.0f32; w * h];
        out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, o) in row.iter_mut().enumerate() {
                let at = |dx: isize, dy: isize| {
                    let xx = (x as isize + dx).clamp(0, w as isize - 1) as usize;
                    let yy = (y as isize + dy).clamp(0, h as isize - 1) as usize;
                    src[yy * w + xx]
                };
                *o = if horizontal {
                    0.25 * (at(-1, 0) + 2.0 * at(0, 0) + at(1, 0))
                } else {
                    0.25 * (at(0, -1) + 2.0 * at(0, 0) + at(0, 1))
                };
            }
        });
        out
    };
    let flat: Vec<f32> = shot.iter().copied().collect();
    pass(&pass(&flat, true), false)
}

/// The 2nd and 98th percentiles of a plane, from a sample of at most
/// 2^18 values.
pub(crate) fn levels(shot: &Plane) -> (f64, f64) {
    let n = shot.len();
    let step = (n / (1 << 18)).max(1);
    let mut v: Vec<f32> = shot.iter().step_by(step).copied().collect();
    v.sort_by(f32::total_cmp);
    let q = |p: f64| f64::from(v[((v.len() - 1) as f64 * p) as usize]);
    (q(0.02), q(0.98))
}

/// Orders four blobs as top-left, top-right, bottom-right, bottom-left (the
/// target is upright within a few degrees), or `None` if two would take one
/// corner.
fn corners(set: [Blob; 4]) -> Option<[Blob; 4]> {
    let by = |f: &dyn Fn(&Blob) -> f64, max: bool| {
        let mut i = 0;
        for k in 1..4 {
            let better = if max {
                f(&set[k]) > f(&set[i])
            } else {
                f(&set[k]) < f(&set[i])
            };
            if better {
                i = k;
            }
        }
        i
    };
    let tl = by(&|b| b.cx + b.cy, false);
    let br = by(&|b| b.cx + b.cy, true);
    let tr = by(&|b| b.cx - b.cy, true);
    let bl = by(&|b| b.cx - b.cy, false);
    let mut seen = [false; 4];
    for i in [tl, tr, br, bl] {
        if seen[i] {
            return None;
        }
        seen[i] = true;
    }
    Some([set[tl], set[tr], set[br], set[bl]])
}

/// Whether four ordered blobs look like the fiducials: opposite sides agree
/// within 25 %, the aspect ratio is the layout's within 25 %, and every
/// disc's radius is the layout's at the quadrilateral's scale within 35 %.
fn plausible(q: &[Blob; 4], span_x: f64, span_y: f64, r_cells: f64) -> bool {
    let d = |a: &Blob, b: &Blob| (a.cx - b.cx).hypot(a.cy - b.cy);
    let (top, bottom) = (d(&q[0], &q[1]), d(&q[3], &q[2]));
    let (left, right) = (d(&q[0], &q[3]), d(&q[1], &q[2]));
    let near = |a: f64, b: f64, tol: f64| a > 0.0 && b > 0.0 && (a / b - 1.0).abs() < tol;
    if !(near(top, bottom, 0.25) && near(left, right, 0.25)) {
        return false;
    }
    let (sx, sy) = (0.5 * (top + bottom), 0.5 * (left + right));
    if !near(sx / sy, span_x / span_y, 0.25) {
        return false;
    }
    let scale = 0.5 * (sx / span_x + sy / span_y);
    let r_px = r_cells * scale;
    q.iter()
        .all(|b| near((b.area as f64 / std::f64::consts::PI).sqrt(), r_px, 0.35))
}

/// Moments of one component.
#[derive(Clone, Copy, Debug, Default)]
struct Moments {
    n: usize,
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
    sxy: f64,
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
}

impl Moments {
    /// The blob if the component is disc-like (module docs).
    fn disc(&self) -> Option<Blob> {
        let n = self.n as f64;
        let (cx, cy) = (self.sx / n, self.sy / n);
        // Each pixel is a unit square: add its own variance 1/12.
        let vxx = self.sxx / n - cx * cx + 1.0 / 12.0;
        let vyy = self.syy / n - cy * cy + 1.0 / 12.0;
        let vxy = self.sxy / n - cx * cy;
        let det = vxx * vyy - vxy * vxy;
        if !(det > 0.0) {
            return None;
        }
        let circ = n / (4.0 * std::f64::consts::PI * det.sqrt());
        let (bw, bh) = (
            (self.x1 - self.x0 + 1) as f64,
            (self.y1 - self.y0 + 1) as f64,
        );
        let fill = n / (bw * bh);
        let aspect = bw / bh;
        ((0.85..1.15).contains(&circ)
            && (fill - std::f64::consts::FRAC_PI_4).abs() < 0.12
            && (0.75..1.333).contains(&aspect))
        .then_some(Blob {
            area: self.n,
            cx,
            cy,
        })
    }
}

/// Moments of the 4-connected components of `mask` (`w` wide, row-major)
/// with at least [`MIN_AREA_PX`] pixels, by one pass of union-find over
/// runs of each row.
fn components(mask: &[bool], w: usize, h: usize) -> Vec<Moments> {
    // Runs of each row: (row, start, end exclusive, label).
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    let mut row_start = Vec::with_capacity(h + 1);
    for y in 0..h {
        row_start.push(runs.len());
        let row = &mask[y * w..(y + 1) * w];
        let mut x = 0;
        while x < w {
            if row[x] {
                let s = x;
                while x < w && row[x] {
                    x += 1;
                }
                runs.push((y, s, x));
            } else {
                x += 1;
            }
        }
    }
    row_start.push(runs.len());
    let mut parent: Vec<usize> = (0..runs.len()).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for y in 1..h {
        let (mut a, a_end) = (row_start[y - 1], row_start[y]);
        let (mut b, b_end) = (row_start[y], row_start[y + 1]);
        while a < a_end && b < b_end {
            let (_, s1, e1) = runs[a];
            let (_, s2, e2) = runs[b];
            if s1 < e2 && s2 < e1 {
                let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
            }
            if e1 < e2 {
                a += 1;
            } else {
                b += 1;
            }
        }
    }
    let mut acc: Vec<Moments> = vec![Moments::default(); runs.len()];
    for (i, &(y, s, e)) in runs.iter().enumerate() {
        let root = find(&mut parent, i);
        let m = &mut acc[root];
        if m.n == 0 {
            (m.x0, m.x1, m.y0, m.y1) = (s, e - 1, y, y);
        }
        let yf = y as f64;
        for x in s..e {
            let xf = x as f64;
            m.sx += xf;
            m.sxx += xf * xf;
            m.sxy += xf * yf;
        }
        let k = (e - s) as f64;
        m.n += e - s;
        m.sy += k * yf;
        m.syy += k * yf * yf;
        m.x0 = m.x0.min(s);
        m.x1 = m.x1.max(e - 1);
        m.y0 = m.y0.min(y);
        m.y1 = m.y1.max(y);
    }
    acc.into_iter().filter(|m| m.n >= MIN_AREA_PX).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn components_measure_discs_and_squares() {
        let (w, h) = (80, 60);
        let mut mask = vec![false; w * h];
        for y in 0..h {
            for x in 0..w {
                let d = ((x as f64 - 20.0).powi(2) + (y as f64 - 30.0).powi(2)).sqrt();
                if d <= 9.0 || ((50..66).contains(&x) && (20..36).contains(&y)) {
                    mask[y * w + x] = true;
                }
            }
        }
        let c = components(&mask, w, h);
        assert_eq!(c.len(), 2);
        let discs: Vec<Blob> = c.iter().filter_map(|m| m.disc()).collect();
        assert_eq!(discs.len(), 1, "the square is not disc-like");
        assert!((discs[0].cx - 20.0).abs() < 1e-12 && (discs[0].cy - 30.0).abs() < 1e-12);
    }
}
