//! Stage 2, registration: the homography from target cells to sensor
//! pixels.
//!
//! 1. The direct linear transform through the four fiducial centroids
//!    ([`Homography::fit`]).
//! 2. Intensity alignment: the noise area is cut into a grid of blocks of
//!    about [`BLOCK_PX`] sensor pixels; in each, the sharp target rendered
//!    through the current homography is compared with the shot by
//!    normalised cross-correlation over integer shifts, and the peak is
//!    located to a fraction of a pixel by a parabola through its
//!    neighbours. Every block sees the same kernel, so the peak shifts
//!    differ only by the homography's error; the shifts less their mean are
//!    the corrections, and the homography is refitted to the corrected
//!    block centres (up to 10 x 10 blocks). Three passes, searching 6, 2
//!    and 1 px.
//!
//! Removing the mean shift keeps the translation of the fiducial fit: the
//! kernel's own offset stays in the kernel, whose centre element is then
//! the registered position of the target.
//!
//! The median peak correlation tells whether the shot shows this target at
//! all: a target of another seed correlates at the level of chance.

use ndarray::{Array2, s};
use rayon::prelude::*;

use crate::CalibError;
use crate::detect::Fiducials;
use crate::geometry::{Homography, PixelRect, render};
use crate::target::Target;
use ipsf_core::Plane;

/// Side of an alignment block, sensor px.
pub const BLOCK_PX: usize = 32;

/// Most blocks per side of the grid.
const MAX_GRID: usize = 10;

/// Below this median peak correlation the shot is taken not to show the
/// target (the peak of chance correlations over the search of a 32 x 32
/// block at 2 px per cell is about 0.15; the right target scores 0.75 in
/// the tests).
pub const MIN_MATCH: f64 = 0.4;

/// Range of cell scales accepted, sensor px per cell (the contract's 1 to 4,
/// with room for error in the user's framing).
pub const SCALE_RANGE: (f64, f64) = (0.8, 5.0);

/// Least fraction of the frame the target must cover.
pub const MIN_COVERAGE: f64 = 0.5;

/// The registered geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct Registration {
    /// Target cells -> sensor pixels.
    pub homography: Homography,
    /// Sensor px per cell at the target's centre.
    pub px_per_cell: f64,
    /// Fraction of the frame the target covers.
    pub coverage: f64,
    /// Median over the blocks of the peak correlation with the target.
    pub match_score: f64,
    /// Blocks used in the last pass.
    pub blocks: usize,
    /// RMS of the corrections of the last pass, px (how far the previous
    /// homography was off).
    pub last_correction_rms_px: f64,
}

/// Registers `target` in `shot` starting from the detected fiducials
/// (module docs).
///
/// # Errors
/// [`CalibError::Geometry`] for a degenerate fit or a cell scale outside
/// [`SCALE_RANGE`], [`CalibError::Coverage`] below [`MIN_COVERAGE`],
/// [`CalibError::Mismatch`] when the shot does not correlate with the
/// target.
pub fn register(
    shot: &Plane,
    target: &Target,
    fid: &Fiducials,
) -> Result<Registration, CalibError> {
    let l = &target.layout;
    let (h, w) = shot.dim();
    let mut hom = Homography::fit(&l.fiducials, &fid.centres_px)
        .ok_or_else(|| CalibError::Geometry("the fiducials are degenerate".into()))?;
    let (uc, vc) = (
        0.5 * (l.width_cells as f64 - 1.0),
        0.5 * (l.height_cells as f64 - 1.0),
    );
    let scale = hom.scale_at(uc, vc);
    if !(SCALE_RANGE.0..=SCALE_RANGE.1).contains(&scale) {
        return Err(CalibError::Geometry(format!(
            "the target's cells are {scale:.2} px in the shot; it needs 1 to 4 px per cell"
        )));
    }
    let coverage = coverage(&hom, l.width_cells, l.height_cells, w, h);
    if coverage < MIN_COVERAGE {
        return Err(CalibError::Coverage { fraction: coverage });
    }
    let mut score = 0.0;
    let mut blocks = 0;
    let mut rms = 0.0;
    for search in [6usize, 2, 1] {
        let pass = align_blocks(shot, target, &hom, search);
        let mut scores: Vec<f64> = pass.iter().map(|b| b.score).collect();
        scores.sort_by(f64::total_cmp);
        score = scores.get(scores.len() / 2).copied().unwrap_or(0.0);
        if score < MIN_MATCH {
            return Err(CalibError::Mismatch { score });
        }
        let good: Vec<&Block> = pass.iter().filter(|b| b.score >= 0.5 * score).collect();
        if good.len() < 6 {
            return Err(CalibError::Geometry(format!(
                "only {} blocks of the target could be aligned",
                good.len()
            )));
        }
        let n = good.len() as f64;
        let (mx, my) = good.iter().fold((0.0, 0.0), |a, b| {
            (a.0 + b.shift.0 / n, a.1 + b.shift.1 / n)
        });
        let src: Vec<(f64, f64)> = good.iter().map(|b| b.cell).collect();
        let dst: Vec<(f64, f64)> = good
            .iter()
            .map(|b| {
                let (x, y) = hom.apply(b.cell.0, b.cell.1);
                (x + b.shift.0 - mx, y + b.shift.1 - my)
            })
            .collect();
        rms = (good
            .iter()
            .map(|b| (b.shift.0 - mx).powi(2) + (b.shift.1 - my).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        hom = Homography::fit(&src, &dst)
            .ok_or_else(|| CalibError::Geometry("the aligned blocks are degenerate".into()))?;
        blocks = good.len();
    }
    Ok(Registration {
        px_per_cell: hom.scale_at(uc, vc),
        homography: hom,
        coverage,
        match_score: score,
        blocks,
        last_correction_rms_px: rms,
    })
}

/// Area of the target's outline in the frame over the frame's area (the
/// outline's corners clamped to the frame).
fn coverage(hom: &Homography, wc: usize, hc: usize, w: usize, h: usize) -> f64 {
    let (a, b) = (wc as f64 - 0.5, hc as f64 - 0.5);
    let q: Vec<(f64, f64)> = [(-0.5, -0.5), (a, -0.5), (a, b), (-0.5, b)]
        .iter()
        .map(|&(u, v)| {
            let (x, y) = hom.apply(u, v);
            (x.clamp(-0.5, w as f64 - 0.5), y.clamp(-0.5, h as f64 - 0.5))
        })
        .collect();
    let area: f64 = (0..4)
        .map(|i| {
            let (p, r) = (q[i], q[(i + 1) % 4]);
            p.0 * r.1 - r.0 * p.1
        })
        .sum::<f64>()
        .abs()
        * 0.5;
    area / (w * h) as f64
}

/// One alignment block's result.
#[derive(Clone, Copy, Debug)]
struct Block {
    /// Centre in cells.
    cell: (f64, f64),
    /// Shift `(dx, dy)`, px: the shot at `p + shift` matches the render at `p`.
    shift: (f64, f64),
    /// Peak normalised correlation.
    score: f64,
}

fn align_blocks(shot: &Plane, target: &Target, hom: &Homography, search: usize) -> Vec<Block> {
    let l = &target.layout;
    let n = &l.noise;
    let inv = hom.inverse().expect("a fitted homography is invertible");
    let scale = hom.scale_at(0.5 * (n.x0 + n.x1) as f64, 0.5 * (n.y0 + n.y1) as f64);
    let cells_per_block = BLOCK_PX as f64 / scale;
    let nx = ((n.width() as f64 / cells_per_block).floor() as usize).clamp(1, MAX_GRID);
    let ny = ((n.height() as f64 / cells_per_block).floor() as usize).clamp(1, MAX_GRID);
    let (h, w) = shot.dim();
    let centres: Vec<(f64, f64)> = (0..ny)
        .flat_map(|j| (0..nx).map(move |i| (i, j)))
        .map(|(i, j)| {
            (
                n.x0 as f64 + (i as f64 + 0.5) * n.width() as f64 / nx as f64,
                n.y0 as f64 + (j as f64 + 0.5) * n.height() as f64 / ny as f64,
            )
        })
        .collect();
    // Half-side of the compared square: fits in the block's share of the
    // noise area.
    let half = ((BLOCK_PX / 2) as f64)
        .min(
            0.5 * scale * (n.width() as f64 / nx as f64).min(n.height() as f64 / ny as f64)
                - search as f64
                - 1.0,
        )
        .floor();
    if half < 8.0 {
        return Vec::new();
    }
    let half = half as usize;
    centres
        .par_iter()
        .filter_map(|&cell| {
            let (x, y) = hom.apply(cell.0, cell.1);
            let (xi, yi) = (x.round() as isize, y.round() as isize);
            let r = (half + search) as isize;
            if xi - r < 0 || yi - r < 0 || xi + r >= w as isize || yi + r >= h as isize {
                return None;
            }
            let rect = PixelRect {
                x0: (xi - half as isize) as usize,
                y0: (yi - half as isize) as usize,
                width: 2 * half + 1,
                height: 2 * half + 1,
            };
            let sharp = render(&target.cells, &inv, rect, 4, 1.0);
            let big = shot.slice(s![
                (yi - r) as usize..=(yi + r) as usize,
                (xi - r) as usize..=(xi + r) as usize
            ]);
            let big = big.mapv(f64::from);
            let surf = ncc_surface(&sharp, &big, search);
            let (shift, score) = peak(&surf, search);
            Some(Block { cell, shift, score })
        })
        .collect()
}

/// Normalised cross-correlation of `a` (`m x m`) with every `m x m` window
/// of `b` (`(m + 2s) x (m + 2s)`), indexed by shift `+ s`.
fn ncc_surface(a: &Array2<f64>, b: &Array2<f64>, s: usize) -> Array2<f64> {
    let m = a.nrows();
    let n = (m * m) as f64;
    let ma = a.sum() / n;
    let za = a.mapv(|v| v - ma);
    let na = za.iter().map(|v| v * v).sum::<f64>().sqrt();
    let side = 2 * s + 1;
    Array2::from_shape_fn((side, side), |(dy, dx)| {
        let win = b.slice(s![dy..dy + m, dx..dx + m]);
        let mb = win.sum() / n;
        let (mut num, mut nb) = (0.0, 0.0);
        for (p, q) in za.iter().zip(win.iter()) {
            let d = q - mb;
            num += p * d;
            nb += d * d;
        }
        let den = na * nb.sqrt();
        if den > 0.0 { num / den } else { 0.0 }
    })
}

/// The peak of a correlation surface, refined by a parabola through the
/// peak and its two neighbours on each axis: `(shift, value)`.
fn peak(surf: &Array2<f64>, s: usize) -> ((f64, f64), f64) {
    let (mut by, mut bx, mut bv) = (0, 0, f64::NEG_INFINITY);
    for ((y, x), &v) in surf.indexed_iter() {
        if v > bv {
            (by, bx, bv) = (y, x, v);
        }
    }
    let side = surf.nrows();
    let sub = |m: f64, c: f64, p: f64| {
        let d = m - 2.0 * c + p;
        if d < 0.0 {
            (0.5 * (m - p) / d).clamp(-0.5, 0.5)
        } else {
            0.0
        }
    };
    let fx = if bx > 0 && bx + 1 < side {
        sub(surf[[by, bx - 1]], bv, surf[[by, bx + 1]])
    } else {
        0.0
    };
    let fy = if by > 0 && by + 1 < side {
        sub(surf[[by - 1, bx]], bv, surf[[by + 1, bx]])
    } else {
        0.0
    };
    ((bx as f64 - s as f64 + fx, by as f64 - s as f64 + fy), bv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabolic_peak_finds_the_vertex_of_a_sampled_parabola() {
        // z = 1 - (x - 0.3)^2 - (y + 0.2)^2 sampled on [-2, 2]^2.
        let surf = Array2::from_shape_fn((5, 5), |(y, x)| {
            let (xf, yf) = (x as f64 - 2.0, y as f64 - 2.0);
            1.0 - (xf - 0.3).powi(2) - (yf + 0.2).powi(2)
        });
        let ((dx, dy), _) = peak(&surf, 2);
        assert!((dx - 0.3).abs() < 1e-12 && (dy + 0.2).abs() < 1e-12);
    }

    #[test]
    fn ncc_of_a_window_with_itself_is_one_at_its_shift() {
        let mut st = 12345u64;
        let b = Array2::from_shape_fn((14, 14), |_| {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 40) as f64
        });
        let a = b.slice(s![3..13, 1..11]).to_owned();
        let surf = ncc_surface(&a, &b, 2);
        // a sits at offset (dy, dx) = (3, 1) = shift (-1, +1) + s.
        assert!((surf[[3, 1]] - 1.0).abs() < 1e-12);
        assert!(surf.iter().filter(|&&v| v > 0.999).count() == 1);
    }
}
