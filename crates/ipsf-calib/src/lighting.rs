//! Stage 3, lighting: smooth illumination gain and offset.
//!
//! On linear values the shot is modelled as
//!
//! ```text
//! y(p) = A(p) + B(p) z(p),    z = k * t
//! ```
//!
//! with `t` the sharp target in sensor pixels (0 black, 1 white), `k` the
//! kernel, `A` the black level (illumination times the black ink's
//! reflectance, plus stray light) and `B` the white-minus-black contrast
//! (illumination times the reflectance difference). `A` and `B` are
//! quadratic polynomials in the frame coordinates scaled to `[-1, 1]`: six
//! coefficients each, enough for vignetting and a light off to one side.
//!
//! [`Lighting::from_patches`] fits `A` to the black patches and `A + B` to
//! the white ones (their central halves, where a blur of up to a quarter of
//! a patch leaves the level flat); the values of a quadratic on a
//! rectangle's four sides determine it. [`Lighting::refit`] then fits both
//! jointly to the whole registered target once a kernel is known (linear
//! least squares in the twelve coefficients), which uses the noise area's
//! interior as well.

use ndarray::Array2;

use crate::CalibError;
use crate::geometry::{Homography, solve_dense};
use crate::target::Target;
use ipsf_core::Plane;

/// Terms of the quadratic: 1, x, y, x^2, x y, y^2.
const TERMS: usize = 6;

/// Most samples used per fit (a regular subsample beyond that).
const MAX_SAMPLES: usize = 200_000;

/// Smooth offset `A` and gain `B` over the frame (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Lighting {
    /// Coefficients of `A`.
    pub offset: [f64; TERMS],
    /// Coefficients of `B`.
    pub gain: [f64; TERMS],
    /// Frame `(width, height)`, px, for the coordinate scaling.
    pub frame: (usize, usize),
}

fn basis(frame: (usize, usize), x: f64, y: f64) -> [f64; TERMS] {
    let u = 2.0 * x / (frame.0.max(2) - 1) as f64 - 1.0;
    let v = 2.0 * y / (frame.1.max(2) - 1) as f64 - 1.0;
    [1.0, u, v, u * u, u * v, v * v]
}

fn eval(c: &[f64; TERMS], b: &[f64; TERMS]) -> f64 {
    c.iter().zip(b).map(|(a, b)| a * b).sum()
}

impl Lighting {
    /// `A` at pixel `(x, y)`.
    pub fn offset_at(&self, x: f64, y: f64) -> f64 {
        eval(&self.offset, &basis(self.frame, x, y))
    }

    /// `B` at pixel `(x, y)`.
    pub fn gain_at(&self, x: f64, y: f64) -> f64 {
        eval(&self.gain, &basis(self.frame, x, y))
    }

    /// The fit to the flat patches (module docs). Saturated values
    /// (`>= saturation`) are left out.
    ///
    /// # Errors
    /// [`CalibError::Lighting`] when the patches give too few samples, the
    /// fit is singular, or white is not brighter than black everywhere on
    /// the target.
    pub fn from_patches(
        shot: &Plane,
        target: &Target,
        hom: &Homography,
        saturation: f32,
    ) -> Result<Lighting, CalibError> {
        let (h, w) = shot.dim();
        let frame = (w, h);
        let inv = hom.inverse().expect("a fitted homography is invertible");
        let mut black = Vec::new();
        let mut white = Vec::new();
        for p in &target.layout.patches {
            let r = &p.rect;
            let q = 0.25 * r.width() as f64;
            let (u0, u1) = (r.x0 as f64 - 0.5 + q, r.x1 as f64 - 0.5 - q);
            let (v0, v1) = (r.y0 as f64 - 0.5 + q, r.y1 as f64 - 0.5 - q);
            let corners = [(u0, v0), (u1, v0), (u1, v1), (u0, v1)].map(|(u, v)| hom.apply(u, v));
            let xs = corners.iter().map(|c| c.0);
            let ys = corners.iter().map(|c| c.1);
            let x0 = xs.clone().fold(f64::INFINITY, f64::min).floor().max(0.0) as usize;
            let x1 = (xs.fold(f64::NEG_INFINITY, f64::max).ceil().max(0.0) as usize)
                .min(w.saturating_sub(1));
            let y0 = ys.clone().fold(f64::INFINITY, f64::min).floor().max(0.0) as usize;
            let y1 = (ys.fold(f64::NEG_INFINITY, f64::max).ceil().max(0.0) as usize)
                .min(h.saturating_sub(1));
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let (u, v) = inv.apply(x as f64, y as f64);
                    let val = shot[[y, x]];
                    if u > u0 && u < u1 && v > v0 && v < v1 && val < saturation {
                        let s = (x as f64, y as f64, f64::from(val));
                        if p.black {
                            black.push(s)
                        } else {
                            white.push(s)
                        }
                    }
                }
            }
        }
        let fit = |s: &[(f64, f64, f64)], what: &str| -> Result<[f64; TERMS], CalibError> {
            if s.len() < 4 * TERMS {
                return Err(CalibError::Lighting(format!(
                    "only {} unsaturated pixels on the {what} patches",
                    s.len()
                )));
            }
            let step = (s.len() / MAX_SAMPLES).max(1);
            let mut ata = [0.0; TERMS * TERMS];
            let mut atb = [0.0; TERMS];
            for &(x, y, v) in s.iter().step_by(step) {
                let b = basis(frame, x, y);
                for i in 0..TERMS {
                    atb[i] += b[i] * v;
                    for j in 0..TERMS {
                        ata[TERMS * i + j] += b[i] * b[j];
                    }
                }
            }
            let c = solve_dense(&mut ata, &mut atb, TERMS).ok_or_else(|| {
                CalibError::Lighting(format!(
                    "the {what} patches do not determine a smooth level"
                ))
            })?;
            Ok(c.try_into().expect("TERMS coefficients"))
        };
        let a = fit(&black, "black")?;
        let wt = fit(&white, "white")?;
        let gain: [f64; TERMS] = std::array::from_fn(|i| wt[i] - a[i]);
        let l = Lighting {
            offset: a,
            gain,
            frame,
        };
        l.check(target, hom)?;
        Ok(l)
    }

    /// The joint fit of `A` and `B` to `y = A + B z` over the pixels of
    /// `observed` where `mask` is set; `observed`, `z` and `mask` cover the
    /// frame rectangle whose top-left pixel is `origin`.
    ///
    /// # Errors
    /// [`CalibError::Lighting`] when the system is singular (for instance a
    /// `z` with no contrast).
    pub fn refit(
        frame: (usize, usize),
        origin: (usize, usize),
        observed: &Array2<f64>,
        z: &Array2<f64>,
        mask: &Array2<bool>,
    ) -> Result<Lighting, CalibError> {
        const N: usize = 2 * TERMS;
        let count = mask.iter().filter(|&&m| m).count();
        let step = (count / MAX_SAMPLES).max(1);
        let mut ata = [0.0; N * N];
        let mut atb = [0.0; N];
        let mut k = 0usize;
        for ((r, c), &m) in mask.indexed_iter() {
            if !m {
                continue;
            }
            k += 1;
            if k % step != 0 {
                continue;
            }
            let b = basis(frame, (origin.0 + c) as f64, (origin.1 + r) as f64);
            let zv = z[[r, c]];
            let row: [f64; N] =
                std::array::from_fn(|i| if i < TERMS { b[i] } else { b[i - TERMS] * zv });
            let yv = observed[[r, c]];
            for i in 0..N {
                atb[i] += row[i] * yv;
                for j in 0..N {
                    ata[N * i + j] += row[i] * row[j];
                }
            }
        }
        let c = solve_dense(&mut ata, &mut atb, N).ok_or_else(|| {
            CalibError::Lighting("the target does not determine the lighting".into())
        })?;
        Ok(Lighting {
            offset: std::array::from_fn(|i| c[i]),
            gain: std::array::from_fn(|i| c[TERMS + i]),
            frame,
        })
    }

    /// Range of `B` over the target's outline corners and centre: `(min, max)`.
    pub fn gain_range(&self, target: &Target, hom: &Homography) -> (f64, f64) {
        let (w, h) = (
            target.layout.width_cells as f64,
            target.layout.height_cells as f64,
        );
        let pts = [
            (0.0, 0.0),
            (w, 0.0),
            (w, h),
            (0.0, h),
            (0.5 * w, 0.5 * h),
            (0.5 * w, 0.0),
            (0.0, 0.5 * h),
            (w, 0.5 * h),
            (0.5 * w, h),
        ];
        pts.iter()
            .map(|&(u, v)| {
                let (x, y) = hom.apply(u - 0.5, v - 0.5);
                self.gain_at(x, y)
            })
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), g| {
                (a.min(g), b.max(g))
            })
    }

    fn check(&self, target: &Target, hom: &Homography) -> Result<(), CalibError> {
        let (lo, _) = self.gain_range(target, hom);
        if !(lo > 0.0) {
            return Err(CalibError::Lighting(
                "the white patches are not brighter than the black ones everywhere on the target"
                    .into(),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refit_recovers_quadratic_offset_and_gain() {
        let frame = (60, 40);
        let a = [0.05, 0.01, -0.02, 0.003, 0.0, 0.004];
        let b = [0.7, -0.1, 0.05, -0.02, 0.01, -0.03];
        let z = Array2::from_shape_fn((40, 60), |(y, x)| ((x * 31 + y * 17) % 11) as f64 / 10.0);
        let y = Array2::from_shape_fn((40, 60), |(r, c)| {
            let bs = basis(frame, c as f64, r as f64);
            eval(&a, &bs) + eval(&b, &bs) * z[[r, c]]
        });
        let mask = Array2::from_elem((40, 60), true);
        let l = Lighting::refit(frame, (0, 0), &y, &z, &mask).unwrap();
        for i in 0..TERMS {
            assert!((l.offset[i] - a[i]).abs() < 1e-9 && (l.gain[i] - b[i]).abs() < 1e-9);
        }
    }
}
