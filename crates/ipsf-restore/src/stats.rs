//! Plane statistics summed in `f64` (independent of the number of threads).

use ipsf_core::Plane;
use ipsf_core::fft::Real;
use rayon::prelude::*;

/// Mean of a plane, summed in `f64` row by row (independent of threads).
pub fn mean(plane: &Plane) -> f64 {
    let s: f64 = plane
        .rows()
        .into_iter()
        .map(|r| r.iter().map(|&v| v as f64).sum::<f64>())
        .sum();
    s / plane.len().max(1) as f64
}

/// Population variance of a plane (two-pass, `f64`).
pub fn variance(plane: &Plane) -> f64 {
    let m = mean(plane);
    let s: f64 = plane
        .rows()
        .into_iter()
        .map(|r| r.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>())
        .sum();
    s / plane.len().max(1) as f64
}

/// Mean squared forward difference of a plane, horizontal plus vertical:
/// `mean (y[i, j+1] - y[i, j])^2 + mean (y[i+1, j] - y[i, j])^2` over the
/// pairs inside the frame.
pub fn gradient_energy(plane: &Plane) -> f64 {
    let (h, w) = plane.dim();
    let mut sx = 0.0f64;
    let mut sy = 0.0f64;
    for i in 0..h {
        for j in 0..w {
            let v = plane[[i, j]] as f64;
            if j + 1 < w {
                sx += (plane[[i, j + 1]] as f64 - v).powi(2);
            }
            if i + 1 < h {
                sy += (plane[[i + 1, j]] as f64 - v).powi(2);
            }
        }
    }
    let nx = (h * w.saturating_sub(1)).max(1) as f64;
    let ny = (h.saturating_sub(1) * w).max(1) as f64;
    sx / nx + sy / ny
}

/// `sum a_i b_i` in `f64`, in fixed row chunks (independent of threads).
pub(crate) fn dot<T: Real>(a: &[T], b: &[T]) -> f64 {
    a.par_chunks(4096)
        .zip(b.par_chunks(4096))
        .map(|(x, y)| {
            x.iter()
                .zip(y)
                .map(|(&u, &v)| u.to_f64() * v.to_f64())
                .sum::<f64>()
        })
        .collect::<Vec<f64>>()
        .iter()
        .sum()
}
