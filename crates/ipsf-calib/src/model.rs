//! The best-fitting model IPSF beside the measured kernel.
//!
//! The model is the static IPSF of `ipsf-psf` (a uniform pill box swept in
//! radius, `r(t) = 2 R |t - F/2|` for `t` in `[-1/2, 1/2]`), time-integrated
//! exactly per pixel by [`ipsf_psf::ipsf_numeric`], centred on the measured
//! kernel's centroid (the static IPSF is centrosymmetric, so its centroid
//! is its centre). `R` and `F` minimise the L1 distance: a grid of `|F|` in
//! steps of 1/8, for each a geometric grid of `R` refined by golden-section
//! search around the best. A static kernel is the same for `F` and `-F`
//! (the sweep visits the same radii), so only `|F|` is reported.

use ipsf_psf::{FnTrajectory, NumericOptions, Sizing, ipsf_numeric};
use ndarray::Array2;
use serde::Serialize;

use crate::CalibError;

/// The fitted model and how the measured kernel differs from it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelFit {
    /// `R`, px.
    pub radius_px: f64,
    /// `|F|` (the sign is not identifiable from a static kernel).
    pub focus_offset: f64,
    /// The model's centre relative to the kernel's centre element, `(x, y)`
    /// px (fitted, starting from the measured kernel's centroid).
    pub centre_px: (f64, f64),
    /// `sum |k - model|`.
    pub l1: f64,
    /// Mass of the measured kernel where the model is zero.
    pub mass_outside: f64,
}

/// The centroid `(x, y)` of a kernel relative to its centre element, px.
pub fn centroid(k: &Array2<f64>) -> (f64, f64) {
    let c = (k.nrows() / 2) as f64;
    let s: f64 = k.sum();
    let (mut x, mut y) = (0.0, 0.0);
    for ((i, j), &v) in k.indexed_iter() {
        x += v * (j as f64 - c);
        y += v * (i as f64 - c);
    }
    (x / s, y / s)
}

/// The static IPSF of radius `r_px` and focus offset `f`, centred at
/// `centre` (px from the centre element), on an `n x n` grid, renormalised.
///
/// # Errors
/// As [`ipsf_numeric`].
pub fn model_kernel(
    r_px: f64,
    f: f64,
    centre: (f64, f64),
    n: usize,
) -> Result<Array2<f64>, CalibError> {
    let s_b = 2.0 * r_px;
    let t_f = 0.5 * f;
    let traj = FnTrajectory {
        centre: move |_t: f64| centre,
        radius: move |t: f64| s_b * (t - t_f).abs(),
    };
    Ok(ipsf_numeric(
        &traj,
        -0.5,
        0.5,
        &Sizing::fixed(n),
        &NumericOptions::default(),
    )?
    .kernel)
}

fn l1(a: &Array2<f64>, b: &Array2<f64>) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}

fn cost_at(k: &Array2<f64>, r: f64, f: f64, cen: (f64, f64)) -> Result<f64, CalibError> {
    Ok(l1(k, &model_kernel(r, f, cen, k.nrows())?))
}

/// Golden-section search for the minimum of `f` on `[a, b]` (20 steps):
/// `(argmin, min)`.
fn golden(
    mut a: f64,
    mut b: f64,
    f: impl Fn(f64) -> Result<f64, CalibError>,
) -> Result<(f64, f64), CalibError> {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c)?, f(d)?);
    for _ in 0..20 {
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - g * (b - a);
            fc = f(c)?;
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + g * (b - a);
            fd = f(d)?;
        }
    }
    Ok(if fc < fd { (c, fc) } else { (d, fd) })
}

/// Fits the model to `k` (module docs).
///
/// # Errors
/// [`CalibError::Core`] if a model kernel cannot be computed.
pub fn fit_model(k: &Array2<f64>) -> Result<ModelFit, CalibError> {
    let n = k.nrows();
    let cen = centroid(k);
    let r_max = 0.5 * n as f64;
    let r_min = 0.3;
    let cost =
        |r: f64, f: f64| -> Result<f64, CalibError> { Ok(l1(k, &model_kernel(r, f, cen, n)?)) };
    let mut best = (f64::INFINITY, 1.0, 0.0);
    let grid = 16;
    for fi in 0..=8 {
        let f = fi as f64 / 8.0;
        // Geometric grid, then golden-section between the best's neighbours.
        let rs: Vec<f64> = (0..grid)
            .map(|i| r_min * (r_max / r_min).powf(i as f64 / (grid - 1) as f64))
            .collect();
        let mut costs = Vec::with_capacity(grid);
        for &r in &rs {
            costs.push(cost(r, f)?);
        }
        let i = (0..grid)
            .min_by(|&a, &b| costs[a].total_cmp(&costs[b]))
            .expect("grid");
        let (a, b) = (rs[i.saturating_sub(1)], rs[(i + 1).min(grid - 1)]);
        let (r, v) = golden(a, b, |r| cost(r, f))?;
        for (v, r) in [(costs[i], rs[i]), (v, r)] {
            if v < best.0 {
                best = (v, r, f);
            }
        }
    }
    // The centroid of a pixel-integrated kernel with a sharp peak is biased
    // towards the peak's pixel centre; refine the centre, then R, by
    // golden-section search on each in turn.
    let (mut l, mut r, f) = best;
    let mut cen = cen;
    for _ in 0..2 {
        let (x, lx) = golden(cen.0 - 0.5, cen.0 + 0.5, |x| cost_at(k, r, f, (x, cen.1)))?;
        if lx < l {
            (cen.0, l) = (x, lx);
        }
        let (y, ly) = golden(cen.1 - 0.5, cen.1 + 0.5, |y| cost_at(k, r, f, (cen.0, y)))?;
        if ly < l {
            (cen.1, l) = (y, ly);
        }
        let (rr, lr) = golden(0.8 * r, 1.2 * r, |rr| cost_at(k, rr, f, cen))?;
        if lr < l {
            (r, l) = (rr, lr);
        }
    }
    let model = model_kernel(r, f, cen, n)?;
    let mass_outside = k
        .iter()
        .zip(&model)
        .filter(|(_, m)| **m <= 0.0)
        .map(|(v, _)| *v)
        .sum();
    Ok(ModelFit {
        radius_px: r,
        focus_offset: f,
        centre_px: cen,
        l1: l,
        mass_outside,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_of_a_model_kernel_is_that_model() {
        let k = model_kernel(4.3, 0.5, (0.4, -0.7), 21).unwrap();
        let fit = fit_model(&k).unwrap();
        assert!((fit.radius_px - 4.3).abs() < 0.05, "{fit:?}");
        assert_eq!(fit.focus_offset, 0.5);
        assert!(fit.l1 < 0.005, "{fit:?}");
        assert!(fit.mass_outside < 1e-3);
        let (x, y) = fit.centre_px;
        assert!((x - 0.4).abs() < 0.01 && (y + 0.7).abs() < 0.01, "{x} {y}");
    }
}
