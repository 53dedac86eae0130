//! Conjugate-gradient steps of one kernel's x-step in windows around the
//! saturated pixels.
//!
//! With saturated pixels the sparse prior's x-step of one kernel,
//! `(H^T M H + c D^T D) x = H^T M y + c D^T w`, starts with the
//! re-predicting Fourier solve `(H^T H + c D^T D) x = H^T u + c D^T w`,
//! `u = M y + (1 - M) H x'` ([`crate::repredict`]). Its residual is
//!
//! `b - A x = H^T (1 - M) H (x - x')`,
//!
//! non-zero only within the kernel's reach of the pixels the data do not
//! see: the margin beyond the frame, where the sparse prior keeps the
//! re-predicted solve ([`crate::CgPolicy::REPREDICT`]), and the inactive
//! saturated pixels, where conjugate-gradient steps let only the observed
//! pixels constrain `x` ([`crate::CgPolicy::WEIGHTED`]). Those steps need
//! only the saturated pixels' surroundings, so they run here on small FFT
//! grids: one per window around a cluster of saturated pixels, the
//! correction `d` held at zero outside its window `W`. On `W` it solves
//!
//! `P_W (H^T M H + c D^T D) P_W^T d = P_W (H^T M (y - H x) + c (D^T w - D^T D x))`
//!
//! by preconditioned conjugate gradients (the preconditioner the local
//! grid's Fourier solve of `s |H|^2 + c D^T D`), instead of six transforms of
//! the whole padded grid per step. The local grid holds `W` grown by `2 r`
//! on each side (`r` the kernel's half side): `H x` is then exact on `W`
//! grown by `r`, and `H^T` of anything there is exact on `W`, so the local
//! circular transforms compute the global operator's values on `W`
//! exactly. The windows do not overlap; each one's correction is computed
//! from the same `x` and then added.

use ipsf_core::fft::{Real, fast_size};
use rayon::prelude::*;

use crate::boundary::Boundary;
use crate::convolution::Convolution;
use crate::kernel::Kernel;
use crate::operator::{BlurOperator, DataTerm, Reg};

/// Side of the coarse cells in which saturated pixels are clustered (px).
const CELL_PX: usize = 32;

/// A window's margin beyond its saturated pixels, in kernel half sides `r`.
/// The normal equations couple pixels up to `2 r` apart; the correction
/// decays within a few `r` of the pixels that cause it.
pub(crate) const WINDOW_PAD_RADII: usize = 3;

/// The most windows; beyond it (a frame strewn with saturated specks) the
/// x-step keeps the conjugate-gradient steps on the whole grid.
const MAX_WINDOWS: usize = 4096;

/// The windows' local grids may cover at most this share of the padded grid;
/// beyond it the whole grid's steps are as cheap.
const MAX_AREA_SHARE: f64 = 0.25;

/// One window: `W = rows [i0, i1) x columns [j0, j1)` of the padded grid, and
/// the local grid, whose element `(a, b)` is padded pixel `(i0 - 2 r + a,
/// j0 - 2 r + b)`.
struct Window<T: Real> {
    i0: usize,
    i1: usize,
    j0: usize,
    j1: usize,
    /// The kernel on the local grid, circular (plan, transfer function,
    /// Fourier solve).
    op: Convolution<T>,
}

/// The windows around the saturated pixels of one data term on one padded
/// grid, with the kernel's transfer function on each local grid.
pub struct LocalWindows<T: Real> {
    windows: Vec<Window<T>>,
    /// The kernel's half side.
    r: usize,
    /// The padded grid, `h x w`.
    h: usize,
    w: usize,
}

/// A box `[i0, i1) x [j0, j1)`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Box2 {
    i0: usize,
    i1: usize,
    j0: usize,
    j1: usize,
}

impl Box2 {
    fn overlaps(&self, o: &Box2) -> bool {
        self.i0 < o.i1 && o.i0 < self.i1 && self.j0 < o.j1 && o.j0 < self.j1
    }

    fn union(&self, o: &Box2) -> Box2 {
        Box2 {
            i0: self.i0.min(o.i0),
            i1: self.i1.max(o.i1),
            j0: self.j0.min(o.j0),
            j1: self.j1.max(o.j1),
        }
    }
}

/// Windows (non-overlapping boxes of the `h x w` padded grid) covering the
/// pixels `sat` (padded indices) grown by `pad`, each kept `2 r` inside the
/// grid; `None` when there would be more than [`MAX_WINDOWS`].
fn cluster(sat: &[usize], h: usize, w: usize, r: usize, pad: usize) -> Option<Vec<Box2>> {
    // The saturated pixels' bounding box per coarse cell.
    let (ch, cw) = (h.div_ceil(CELL_PX), w.div_ceil(CELL_PX));
    let mut cells: Vec<Option<Box2>> = vec![None; ch * cw];
    for &k in sat {
        let (i, j) = (k / w, k % w);
        let px = Box2 {
            i0: i,
            i1: i + 1,
            j0: j,
            j1: j + 1,
        };
        let c = &mut cells[(i / CELL_PX) * cw + j / CELL_PX];
        *c = Some(c.map_or(px, |b| b.union(&px)));
    }
    // Each occupied cell's box grown by `pad` and kept 2 r inside the grid.
    let lo = 2 * r;
    let grow = |b: Box2| Box2 {
        i0: b.i0.saturating_sub(pad).max(lo),
        i1: (b.i1 + pad).min(h.saturating_sub(lo)),
        j0: b.j0.saturating_sub(pad).max(lo),
        j1: (b.j1 + pad).min(w.saturating_sub(lo)),
    };
    let mut boxes: Vec<Box2> = Vec::new();
    for b in cells.into_iter().flatten().map(grow) {
        if b.i0 >= b.i1 || b.j0 >= b.j1 {
            continue;
        }
        // Merge with every box it overlaps, repeatedly (a merged box may
        // reach others).
        let mut cur = b;
        loop {
            let before = boxes.len();
            boxes.retain(|o| {
                if o.overlaps(&cur) {
                    cur = cur.union(o);
                    false
                } else {
                    true
                }
            });
            if boxes.len() == before {
                break;
            }
        }
        boxes.push(cur);
        if boxes.len() > MAX_WINDOWS {
            return None;
        }
    }
    Some(boxes)
}

impl<T: Real> LocalWindows<T> {
    /// The windows around `data`'s saturated pixels on the padded `h x w`
    /// grid for `kernel` (odd, side `2 r + 1`); `None` without saturated
    /// pixels or where windows would not pay ([`MAX_WINDOWS`],
    /// [`MAX_AREA_SHARE`]).
    pub(crate) fn new(data: &DataTerm<T>, kernel: &Kernel, h: usize, w: usize) -> Option<Self> {
        let r = kernel.array().nrows() / 2;
        if data.saturated.is_empty() || data.m.is_none() || r == 0 {
            return None;
        }
        let sat: Vec<usize> = data.saturated.iter().map(|&(k, _)| k).collect();
        let boxes = cluster(&sat, h, w, r, WINDOW_PAD_RADII * r)?;
        let sizes: Vec<(usize, usize)> = boxes
            .iter()
            .map(|b| {
                (
                    fast_size(b.i1 - b.i0 + 4 * r),
                    fast_size(b.j1 - b.j0 + 4 * r),
                )
            })
            .collect();
        let area: usize = sizes.iter().map(|&(a, b)| a * b).sum();
        if area as f64 > MAX_AREA_SHARE * (h * w) as f64 {
            return None;
        }
        let windows = boxes
            .par_iter()
            .zip(sizes.par_iter())
            .map(|(b, &(lh, lw))| Window {
                i0: b.i0,
                i1: b.i1,
                j0: b.j0,
                j1: b.j1,
                op: Convolution::new((lh, lw), kernel, Boundary::Periodic, 0),
            })
            .collect();
        Some(LocalWindows { windows, r, h, w })
    }

    /// The number of windows.
    pub fn len(&self) -> usize {
        self.windows.len()
    }

    /// Whether there are no windows.
    pub fn is_empty(&self) -> bool {
        self.windows.is_empty()
    }

    /// Adds to `x` each window's correction: at most `steps` preconditioned
    /// conjugate-gradient steps on the window's normal equations (see the
    /// module docs) for `data`, the shrunk gradients `wx`, `wy` and the
    /// prior weight `c`, with data scale `s` in the preconditioner; each
    /// stops once its residual has fallen by `tolerance`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn correct(
        &self,
        data: &DataTerm<T>,
        x: &mut [T],
        wx: &[T],
        wy: &[T],
        c: T,
        s: T,
        steps: usize,
        tolerance: f64,
    ) {
        let m = data.m.as_ref().expect("saturated data are masked");
        let xs: &[T] = x;
        let deltas: Vec<Vec<T>> = self
            .windows
            .par_iter()
            .map(|win| self.window_correction(win, data, m, xs, wx, wy, c, s, steps, tolerance))
            .collect();
        for (win, d) in self.windows.iter().zip(deltas) {
            let lw = win.op.fft().width();
            let (oi, oj) = (win.i0 - 2 * self.r, win.j0 - 2 * self.r);
            for i in win.i0..win.i1 {
                let row = &d[(i - oi) * lw..(i - oi + 1) * lw];
                let xr = &mut x[i * self.w..(i + 1) * self.w];
                for j in win.j0..win.j1 {
                    xr[j] += row[j - oj];
                }
            }
        }
    }

    /// One window's correction on its local grid (zero outside `W`).
    #[allow(clippy::too_many_arguments)]
    fn window_correction(
        &self,
        win: &Window<T>,
        data: &DataTerm<T>,
        m: &[T],
        x: &[T],
        wx: &[T],
        wy: &[T],
        c: T,
        s: T,
        steps: usize,
        tolerance: f64,
    ) -> Vec<T> {
        let (r, w) = (self.r, self.w);
        let (lh, lw) = win.op.geometry().padded_shape();
        let n = lh * lw;
        let (oi, oj) = (win.i0 - 2 * r, win.j0 - 2 * r);
        // Local (a, b) -> padded index, where the local grid lies on it.
        let global = |a: usize, b: usize| -> Option<usize> {
            let (i, j) = (oi + a, oj + b);
            (i < self.h && j < w).then_some(i * w + j)
        };
        let in_w = |a: usize, b: usize| {
            (win.i0 - oi..win.i1 - oi).contains(&a) && (win.j0 - oj..win.j1 - oj).contains(&b)
        };
        // W grown by r: where H of a W-supported array is non-zero, and
        // where the local M is the global one (zero elsewhere).
        let near_w = |a: usize, b: usize| {
            (win.i0 - oi - r..win.i1 - oi + r).contains(&a)
                && (win.j0 - oj - r..win.j1 - oj + r).contains(&b)
        };
        let ml: Vec<T> = (0..n)
            .map(|p| {
                let (a, b) = (p / lw, p % lw);
                match global(a, b) {
                    Some(g) if near_w(a, b) => m[g],
                    _ => T::zero(),
                }
            })
            .collect();
        // out = H v (or H^T v) on the local grid, circularly.
        let blur = |v: &[T], out: &mut [T], adjoint: bool| {
            if adjoint {
                win.op.adjoint(v, out)
            } else {
                win.op.forward(v, out)
            }
        };
        // The residual on W: H^T M (y - H x) + c (D^T w - D^T D x).
        let xl: Vec<T> = (0..n)
            .map(|p| global(p / lw, p % lw).map_or(T::zero(), |g| x[g]))
            .collect();
        let mut t = vec![T::zero(); n];
        blur(&xl, &mut t, false);
        for (p, v) in t.iter_mut().enumerate() {
            *v = match global(p / lw, p % lw) {
                Some(g) => ml[p] * (data.y[g] - *v),
                None => T::zero(),
            };
        }
        let mut res = vec![T::zero(); n];
        blur(&t, &mut res, true);
        for a in win.i0 - oi..win.i1 - oi {
            for b in win.j0 - oj..win.j1 - oj {
                let g = (oi + a) * w + oj + b;
                // D^T w and D^T D x at g (W lies 2 r inside the grid, so no
                // neighbour wraps).
                let dtw = wx[g - 1] - wx[g] + wy[g - w] - wy[g];
                let lap = T::of64(4.0) * x[g] - x[g - 1] - x[g + 1] - x[g - w] - x[g + w];
                res[a * lw + b] += c * (dtw - lap);
            }
        }
        for (p, v) in res.iter_mut().enumerate() {
            if !in_w(p / lw, p % lw) {
                *v = T::zero();
            }
        }
        // Preconditioned conjugate gradients on W.
        let reg = Reg::Laplacian(c);
        let restrict = |v: &mut [T]| {
            for (p, e) in v.iter_mut().enumerate() {
                if !in_w(p / lw, p % lw) {
                    *e = T::zero();
                }
            }
        };
        let dotl = |a: &[T], b: &[T]| -> f64 {
            a.iter()
                .zip(b)
                .map(|(&u, &v)| u.to_f64() * v.to_f64())
                .sum()
        };
        let mut d = vec![T::zero(); n];
        let r0 = dotl(&res, &res).sqrt();
        if r0 == 0.0 {
            return d;
        }
        let mut z = vec![T::zero(); n];
        win.op.fourier().solve(&res, s, reg, &mut z);
        restrict(&mut z);
        let mut p = z.clone();
        let mut rz = dotl(&res, &z);
        let mut q = vec![T::zero(); n];
        for _ in 0..steps {
            if rz <= 0.0 {
                break;
            }
            // q = P_W (H^T M H + c D^T D) p.
            blur(&p, &mut t, false);
            t.iter_mut().zip(&ml).for_each(|(v, &mv)| *v *= mv);
            blur(&t, &mut q, true);
            for a in 1..lh - 1 {
                for b in 1..lw - 1 {
                    let k = a * lw + b;
                    let lap = T::of64(4.0) * p[k] - p[k - 1] - p[k + 1] - p[k - lw] - p[k + lw];
                    q[k] += c * lap;
                }
            }
            restrict(&mut q);
            let pq = dotl(&p, &q);
            if pq <= 0.0 {
                break;
            }
            let alpha = T::of64(rz / pq);
            d.iter_mut().zip(&p).for_each(|(dv, &pv)| *dv += alpha * pv);
            res.iter_mut()
                .zip(&q)
                .for_each(|(rv, &qv)| *rv -= alpha * qv);
            if dotl(&res, &res).sqrt() <= tolerance * r0 {
                break;
            }
            win.op.fourier().solve(&res, s, reg, &mut z);
            restrict(&mut z);
            let rz_new = dotl(&res, &z);
            let beta = T::of64(rz_new / rz);
            rz = rz_new;
            p.iter_mut()
                .zip(&z)
                .for_each(|(pv, &zv)| *pv = zv + beta * *pv);
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::Boundary;
    use crate::convolution::Convolution;
    use crate::kernel::Kernel;
    use crate::operator::BlurOperator;
    use crate::sparse::{divergence_t, laplacian};
    use ndarray::Array2;

    /// `b - A x` of the x-step's normal equations on the whole padded grid,
    /// by the global operator: `H^T M (y - H x) + c (D^T w - D^T D x)`.
    fn residual(
        op: &Convolution<f64>,
        data: &DataTerm<f64>,
        x: &[f64],
        wx: &[f64],
        wy: &[f64],
        c: f64,
    ) -> Vec<f64> {
        let (h, w) = op.geometry().padded_shape();
        let n = h * w;
        let mut hx = vec![0.0; n];
        op.forward(x, &mut hx);
        let m = data.m.as_ref().unwrap();
        let e: Vec<f64> = (0..n).map(|p| m[p] * (data.y[p] - hx[p])).collect();
        let mut r = vec![0.0; n];
        op.adjoint(&e, &mut r);
        let (mut dtw, mut lap) = (vec![0.0; n], vec![0.0; n]);
        divergence_t(wx, wy, h, w, &mut dtw);
        laplacian(x, h, w, &mut lap);
        (0..n).map(|p| r[p] + c * (dtw[p] - lap[p])).collect()
    }

    /// Run to convergence, each window's correction zeroes the global
    /// normal equations' residual on its window (the local grids compute
    /// the global operator exactly there) and changes nothing outside the
    /// windows: two saturated blobs and three saturated pixels, some
    /// inactive, an unknown margin and an asymmetric 7 x 7 kernel, in f64.
    #[test]
    fn windows_solve_the_global_equations_on_their_pixels() {
        let k = Array2::from_shape_fn((7, 7), |(i, j)| 1.0 + (i * 7 + j) as f64 % 5.0 + i as f64);
        let k = Kernel::new(&k / k.sum()).unwrap();
        let (fh, fw) = (200, 240);
        let op = Convolution::<f64>::new((fh, fw), &k, Boundary::Unknown, 0);
        let plane = Array2::from_shape_fn((fh, fw), |(i, j)| ((i * 13 + j * 7) % 11) as f32 / 11.0);
        let sat = Array2::from_shape_fn((fh, fw), |(i, j)| {
            ((20..40).contains(&i) && (25..60).contains(&j))
                || ((100..112).contains(&i) && (120..150).contains(&j))
                || [(60, 200), (150, 30), (180, 220)].contains(&(i, j))
        });
        let mut data = DataTerm::new(&op.geom, Boundary::Unknown, &plane, 0.4, None, Some(&sat));
        // Half of the saturated pixels inactive (weight 0), as after an
        // active-set step.
        let sat_px: Vec<usize> = data.saturated.iter().map(|&(p, _)| p).collect();
        for &p in sat_px.iter().step_by(2) {
            data.m.as_mut().unwrap()[p] = 0.0;
        }
        let (h, w) = op.geom.padded_shape();
        let n = h * w;
        let wave = |p: usize, a: usize, b: usize| ((p * a) % b) as f64 / b as f64 - 0.5;
        let x0: Vec<f64> = (0..n).map(|p| wave(p, 37, 101) + 0.5).collect();
        let wx: Vec<f64> = (0..n).map(|p| 0.1 * wave(p, 13, 29)).collect();
        let wy: Vec<f64> = (0..n).map(|p| 0.1 * wave(p, 7, 31)).collect();
        let c = 0.05;
        let local = op.local_windows(&data).expect("windows");
        assert!(local.len() >= 2, "{} windows", local.len());
        let mut x = x0.clone();
        local.correct(&data, &mut x, &wx, &wy, c, 1.0, 400, 1e-13);
        let before = residual(&op, &data, &x0, &wx, &wy, c);
        let after = residual(&op, &data, &x, &wx, &wy, c);
        let scale = before.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
        let mut covered = vec![false; n];
        for win in &local.windows {
            for i in win.i0..win.i1 {
                for j in win.j0..win.j1 {
                    covered[i * w + j] = true;
                }
            }
        }
        for &p in &sat_px {
            assert!(covered[p], "saturated pixel {p} outside every window");
        }
        for p in 0..n {
            if covered[p] {
                assert!(
                    after[p].abs() < 1e-9 * scale,
                    "residual {} at {p} (scale {scale})",
                    after[p]
                );
            } else {
                assert_eq!(x[p], x0[p], "x changed outside the windows at {p}");
            }
        }
    }
}
