//! The re-predicting x-step of one kernel with one transform pair.
//!
//! With masked data (an unknown boundary, saturated pixels) the sparse
//! prior's x-step of one kernel solves the Fourier system of the
//! re-predicted data `u = m y + (1 - m) H x'` (`x'` the previous iterate,
//! [`crate::operator::DataTerm::repredict`]). Written as `u = y + e` with
//! `e = (1 - m) (H x' - y)`, the right-hand side is
//!
//! `conj(H) Y + F(H^T e + c g)`,
//!
//! where `conj(H) Y` does not change between iterations and `e` is non-zero
//! only on the pixels `S` the data do not fully see (the margin beyond the
//! frame, saturated pixels). `H x'` on `S` and `H^T e` on `S` dilated by the
//! kernel's reach are direct sums over the kernel's taps; the transforms
//! left are one forward (of `H^T e + c g`, formed row by row) and one
//! inverse, against two forward and one inverse for the x-step and another
//! pair for `H x'` over the whole grid. [`DirectRepredict::worth_it`] says
//! when the direct sums cost less than the three transforms they replace.
//!
//! Everything is circular on the padded grid, as the FFT model is: the
//! result equals the transform path's up to rounding.

use ipsf_core::fft::{Fft2, Real, Spectrum};
use rayon::prelude::*;

use crate::operator::{DataTerm, FourierSolve, Reg};

/// Column runs `[c0, c1)` of the pixels of each row of the padded grid.
struct Runs {
    rows: Vec<Vec<(usize, usize)>>,
}

impl Runs {
    /// The runs of `mask` (row-major, `h x w`).
    fn of_mask(mask: &[bool], h: usize, w: usize) -> Self {
        let rows = (0..h)
            .into_par_iter()
            .map(|i| {
                let row = &mask[i * w..(i + 1) * w];
                let mut runs = Vec::new();
                let mut j = 0;
                while j < w {
                    if row[j] {
                        let c0 = j;
                        while j < w && row[j] {
                            j += 1;
                        }
                        runs.push((c0, j));
                    } else {
                        j += 1;
                    }
                }
                runs
            })
            .collect();
        Runs { rows }
    }

    /// The number of pixels.
    fn count(&self) -> usize {
        self.rows
            .iter()
            .flat_map(|r| r.iter().map(|&(a, b)| b - a))
            .sum()
    }
}

/// `mask` dilated by `r` px along both axes (a `(2r+1)^2` square),
/// circularly on the `h x w` grid: along each row by a running count over
/// the window, then down the columns by per-column running counts carried
/// from row to row (rows in parallel blocks, each starting its own counts),
/// so that every pass reads memory in order.
fn dilate(mask: &[bool], h: usize, w: usize, r: usize) -> Vec<bool> {
    // Along one row: `out[k]` is set where any of `src[k - r ..= k + r]`
    // is (circular).
    let along = |src: &[bool], out: &mut [bool]| {
        let len = src.len();
        if 2 * r + 1 >= len {
            let any = src.iter().any(|&v| v);
            out.iter_mut().for_each(|o| *o = any);
            return;
        }
        let mut count: usize = (0..=2 * r)
            .map(|t| usize::from(src[(t + len - r) % len]))
            .sum();
        for k in 0..len {
            out[k] = count > 0;
            count -= usize::from(src[(k + len - r) % len]);
            count += usize::from(src[(k + r + 1) % len]);
        }
    };
    let mut rows = vec![false; h * w];
    rows.par_chunks_mut(w)
        .zip(mask.par_chunks(w))
        .for_each(|(out, src)| along(src, out));
    let mut both = vec![false; h * w];
    if 2 * r + 1 >= h {
        // Every row's window covers the whole column.
        let mut any = vec![false; w];
        for row in rows.chunks(w) {
            any.iter_mut().zip(row).for_each(|(a, &v)| *a |= v);
        }
        both.par_chunks_mut(w)
            .for_each(|row| row.copy_from_slice(&any));
        return both;
    }
    let row = |i: usize| &rows[i * w..(i + 1) * w];
    const BLOCK_ROWS: usize = 64;
    both.par_chunks_mut(BLOCK_ROWS * w)
        .enumerate()
        .for_each(|(b, out)| {
            let i0 = b * BLOCK_ROWS;
            // Counts of set pixels per column over rows i0 - r ..= i0 + r.
            let mut count = vec![0u32; w];
            for t in 0..=2 * r {
                let src = row((i0 + t + h - r) % h);
                count
                    .iter_mut()
                    .zip(src)
                    .for_each(|(c, &v)| *c += u32::from(v));
            }
            for (k, orow) in out.chunks_mut(w).enumerate() {
                let i = i0 + k;
                orow.iter_mut().zip(&count).for_each(|(o, &c)| *o = c > 0);
                let (leave, enter) = (row((i + h - r) % h), row((i + r + 1) % h));
                for ((c, &a), &e) in count.iter_mut().zip(leave).zip(enter) {
                    *c = *c - u32::from(a) + u32::from(e);
                }
            }
        });
    both
}

/// `out[c] += t src[(c + offset) mod w]` for `c` in `[c0, c1)`, `src` one
/// row of the circular grid.
#[inline]
fn axpy_wrapped<T: Real>(out: &mut [T], c0: usize, t: T, src: &[T], offset: isize) {
    let w = src.len() as isize;
    let mut c = c0;
    let end = c0 + out.len();
    while c < end {
        let s = (c as isize + offset).rem_euclid(w) as usize;
        let len = (end - c).min(src.len() - s);
        let o = &mut out[c - c0..c - c0 + len];
        for (a, &b) in o.iter_mut().zip(&src[s..s + len]) {
            *a += t * b;
        }
        c += len;
    }
}

/// `out_p = sum_{a,b} taps[a][b] src[p_i + r - a][p_j + r - b]` on the
/// pixels of `runs` (circular on the `h x w` grid; elsewhere `out` is left
/// as it is): the blur by `taps` (side `2r + 1`), or its adjoint with the
/// taps flipped.
fn gather<T: Real>(
    taps: &[T],
    r: usize,
    src: &[T],
    runs: &Runs,
    h: usize,
    w: usize,
    out: &mut [T],
) {
    let side = 2 * r + 1;
    out.par_chunks_mut(w)
        .zip(runs.rows.par_iter())
        .enumerate()
        .for_each(|(i, (row, runs))| {
            for &(c0, c1) in runs {
                let seg = &mut row[c0..c1];
                seg.iter_mut().for_each(|v| *v = T::zero());
                for a in 0..side {
                    let si = (i as isize + r as isize - a as isize).rem_euclid(h as isize) as usize;
                    let srow = &src[si * w..(si + 1) * w];
                    for b in 0..side {
                        let t = taps[a * side + b];
                        if t != T::zero() {
                            axpy_wrapped(seg, c0, t, srow, r as isize - b as isize);
                        }
                    }
                }
            }
        });
}

/// `S` (the pixels of `data` with weight below 1, and the saturated ones)
/// and `S` dilated by `r`, on the padded `h x w` grid.
fn support<T: Real>(data: &DataTerm<T>, m: &[T], h: usize, w: usize, r: usize) -> (Runs, Runs) {
    let mut mask: Vec<bool> = m.par_iter().map(|&v| v < T::one()).collect();
    for &(k, _) in &data.saturated {
        mask[k] = true;
    }
    (
        Runs::of_mask(&mask, h, w),
        Runs::of_mask(&dilate(&mask, h, w, r), h, w),
    )
}

/// The re-predicting x-step of one kernel with the data's incomplete part
/// applied directly (see the module docs).
pub struct DirectRepredict<T: Real> {
    /// The kernel's taps, row-major, side `2 r + 1`, and flipped (the adjoint).
    taps: Vec<T>,
    flipped: Vec<T>,
    r: usize,
    /// The padded grid, `h x w`.
    h: usize,
    w: usize,
    /// `S`: the pixels with weight below 1 or saturated.
    s: Runs,
    /// `S` dilated by `r`: where `H^T e` is non-zero.
    d: Runs,
    /// `conj(H) Y`, column-major as the transform's spectrum.
    g0: Spectrum<T>,
    /// `e = (1 - m) (H x' - y)`, zero off `S`.
    e: Vec<T>,
    /// `H^T e`, zero off the dilated set.
    hte: Vec<T>,
}

impl<T: Real> DirectRepredict<T> {
    /// Whether the direct sums over `S` and its dilation (`pixels` of
    /// them, `taps` multiply-adds each: `2 pixels taps` flops) cost less
    /// than the three transforms of the `n`-pixel grid they replace (about
    /// `2.5 n log2 n` flops each). The sums' contiguous runs go about 1.5x
    /// the transforms' rate per flop: measured with `examples/time_default`
    /// (best of 3, R 8 is a 19 x 19 kernel), the default took 0.75x the
    /// transforms' time at a flop ratio of 0.84 (4096^2, R 8) and 1.48
    /// (2048^2, R 8), the same at 2.7 (1024^2, R 8), and 1.2x, 2x and 11x
    /// at 4.7 (512^2, R 8), 15 (2048^2, R 20) and 82 (2048^2, R 40).
    pub(crate) fn worth_it(pixels: usize, taps: usize, n: usize) -> bool {
        let transforms = 7.5 * n as f64 * (n as f64).log2();
        let direct = 2.0 * pixels as f64 * taps as f64;
        direct < 1.5 * transforms
    }

    /// The step for `data` (padded `h x w`, its weights `data.m` set)
    /// blurred by `taps` (side `2 r + 1`, row-major) whose transfer
    /// function on `fft`'s grid is `tf`; `None` where the direct sums would
    /// cost more ([`DirectRepredict::worth_it`]).
    pub(crate) fn new(
        data: &DataTerm<T>,
        taps: &[T],
        r: usize,
        fft: &Fft2<T>,
        tf: &Spectrum<T>,
    ) -> Option<Self> {
        let (h, w) = (fft.height(), fft.width());
        let (s, d) = support(data, data.m.as_ref()?, h, w, r);
        let side = 2 * r + 1;
        if !Self::worth_it(s.count() + d.count(), side * side, h * w) {
            return None;
        }
        Some(Self::build(data, taps, r, fft, tf, s, d))
    }

    fn build(
        data: &DataTerm<T>,
        taps: &[T],
        r: usize,
        fft: &Fft2<T>,
        tf: &Spectrum<T>,
        s: Runs,
        d: Runs,
    ) -> Self {
        let (h, w) = (fft.height(), fft.width());
        let mut g0 = fft.spectrum();
        fft.forward_slice(&data.y, &mut g0);
        g0.as_mut_slice()
            .par_iter_mut()
            .zip(tf.as_slice().par_iter())
            .for_each(|(g, k)| *g = k.conj() * *g);
        let flipped = taps.iter().rev().copied().collect();
        DirectRepredict {
            taps: taps.to_vec(),
            flipped,
            r,
            h,
            w,
            s,
            d,
            g0,
            e: vec![T::zero(); h * w],
            hte: vec![T::zero(); h * w],
        }
    }

    /// `hx = H x` on `S` (elsewhere `hx` is left as it is).
    pub(crate) fn predict(&self, x: &[T], hx: &mut [T]) {
        gather(&self.taps, self.r, x, &self.s, self.h, self.w, hx);
    }

    /// `e = (1 - m) (hx - y)` on `S` and `H^T e`: the re-predicted data of
    /// the next x-step, for the weights `data.m` now (after the active set's
    /// update).
    pub(crate) fn repredict(&mut self, data: &DataTerm<T>, hx: &[T]) {
        let m = data.m.as_ref().expect("masked data");
        let (h, w) = (self.h, self.w);
        let (y, e) = (&data.y, &mut self.e);
        e.par_chunks_mut(w)
            .zip(self.s.rows.par_iter())
            .enumerate()
            .for_each(|(i, (row, runs))| {
                let at = i * w;
                for &(c0, c1) in runs {
                    let (m, hx, y) = (
                        &m[at + c0..at + c1],
                        &hx[at + c0..at + c1],
                        &y[at + c0..at + c1],
                    );
                    for (o, ((&mv, &p), &yv)) in row[c0..c1].iter_mut().zip(m.iter().zip(hx).zip(y))
                    {
                        *o = (T::one() - mv) * (p - yv);
                    }
                }
            });
        gather(&self.flipped, self.r, &self.e, &self.d, h, w, &mut self.hte);
    }

    /// `out = (|H|^2 + R)^-1 (conj(H) Y + F(H^T e + c g))`: the x-step of
    /// the re-predicted data `u = y + e`, `g_row(i, row)` writing row `i`
    /// of `g` (as [`crate::operator::BlurOperator::solve_data`]).
    pub(crate) fn solve(
        &self,
        fourier: &FourierSolve<T>,
        g_row: &(dyn Fn(usize, &mut [T]) + Sync),
        c: T,
        reg: Reg<T>,
        out: &mut [T],
    ) {
        let fft = fourier.fft();
        let w = fft.width();
        let g0 = self.g0.as_slice();
        let mut spec = fft.scratch();
        fft.filter(
            |i, row| {
                g_row(i, row);
                let hte = &self.hte[i * w..(i + 1) * w];
                for (v, &a) in row.iter_mut().zip(hte) {
                    *v = c * *v + a;
                }
            },
            |j0, data| fourier.divide_block(j0, data, T::one(), reg, |i, d| g0[i] + d),
            &mut spec,
            fourier.full(),
            out,
            |v| v,
        );
        fft.recycle(spec);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::Boundary;
    use crate::convolution::Convolution;
    use crate::kernel::Kernel;
    use crate::operator::BlurOperator;
    use ndarray::Array2;

    /// `op` with the direct re-prediction always (`Some(true)`) or never.
    struct Forced<'a>(&'a Convolution<f64>, bool);

    impl BlurOperator<f64> for Forced<'_> {
        fn geometry(&self) -> &crate::boundary::Geometry {
            self.0.geometry()
        }
        fn forward(&self, x: &[f64], out: &mut [f64]) {
            self.0.forward(x, out)
        }
        fn adjoint(&self, y: &[f64], out: &mut [f64]) {
            self.0.adjoint(y, out)
        }
        fn fourier(&self) -> &FourierSolve<f64> {
            self.0.fourier()
        }
        fn is_shift_invariant(&self) -> bool {
            true
        }
        fn solve_data(
            &self,
            u: &[f64],
            g_row: &(dyn Fn(usize, &mut [f64]) + Sync),
            c: f64,
            reg: Reg<f64>,
            out: &mut [f64],
        ) {
            self.0.solve_data(u, g_row, c, reg, out)
        }
        fn direct_repredict(&self, data: &DataTerm<f64>) -> Option<DirectRepredict<f64>> {
            let (h, w) = self.0.geometry().padded_shape();
            let (op, r) = (self.0, self.0.taps_radius);
            self.1.then(|| {
                let (s, d) = support(data, data.m.as_ref().unwrap(), h, w, r);
                DirectRepredict::build(data, &op.taps, r, op.fft(), &op.tf, s, d)
            })
        }
    }

    /// The sparse prior with unknown boundaries and saturated pixels (the
    /// active set moving between iterations) gives the same result with
    /// the direct re-prediction as with the transforms, to rounding.
    #[test]
    fn sparse_prior_is_the_same_with_the_direct_step() {
        use crate::solvers::{CgPolicy, sparse_prior};
        use crate::sparse::SparseParams;
        let k = Array2::from_shape_fn((9, 9), |(i, j)| {
            let (y, x) = (i as f64 - 4.0, j as f64 - 3.5);
            (-(x * x + 0.5 * y * y) / 6.0).exp()
        });
        let k = Kernel::new(&k / k.sum()).unwrap();
        let (fh, fw) = (61, 74);
        let op = Convolution::<f64>::new((fh, fw), &k, Boundary::Unknown, 0);
        let plane = Array2::from_shape_fn((fh, fw), |(i, j)| {
            if (20..30).contains(&i) && (30..45).contains(&j) {
                1.0
            } else {
                ((i / 9 + j / 13) % 3) as f32 * 0.3
            }
        });
        let sat = plane.mapv(|v| v >= 1.0);
        let p = SparseParams::for_noise(2.0 / 3.0, 0.01);
        let run = |direct: bool| {
            let f = Forced(&op, direct);
            let mut data =
                DataTerm::new(&op.geom, Boundary::Unknown, &plane, 0.5, None, Some(&sat));
            let mut x = data.y.clone();
            sparse_prior(&f, &mut data, &p, CgPolicy::REPREDICT, &mut x, &|_, _| {});
            x
        };
        let (a, b) = (run(false), run(true));
        let err = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-9, "direct and transform paths differ by {err}");
    }

    /// The dilation equals the brute-force square dilation (circular), for
    /// radii below and above the grid's sides and on a grid taller than
    /// one block of rows.
    #[test]
    fn dilation_is_the_circular_square_dilation() {
        for &(h, w, r) in &[(150, 37, 3), (7, 40, 5), (130, 9, 6), (70, 70, 0)] {
            let mask: Vec<bool> = (0..h * w).map(|p| (p * 7919) % 211 == 0).collect();
            let got = dilate(&mask, h, w, r);
            for i in 0..h {
                for j in 0..w {
                    let want = (0..=2 * r).any(|a| {
                        (0..=2 * r).any(|b| {
                            let (y, x) =
                                ((i + a + h * (r + 1) - r) % h, (j + b + w * (r + 1) - r) % w);
                            mask[y * w + x]
                        })
                    });
                    assert_eq!(got[i * w + j], want, "{h} x {w}, r {r}, at ({i}, {j})");
                }
            }
        }
    }

    /// The direct path against the transforms: `H x` on `S`, `H^T e`, and
    /// the x-step, on a grid with an unknown margin and scattered
    /// saturated pixels, an asymmetric 7 x 7 kernel (so that a flipped
    /// adjoint or a wrong orientation shows), in f64.
    #[test]
    fn direct_sums_equal_the_transforms() {
        let k = Array2::from_shape_fn((7, 7), |(i, j)| 1.0 + (i * 7 + j) as f64 % 5.0 + i as f64);
        let k = Kernel::new(&k / k.sum()).unwrap();
        let (fh, fw) = (37, 52);
        let op = Convolution::<f64>::new((fh, fw), &k, Boundary::Unknown, 0);
        let plane = Array2::from_shape_fn((fh, fw), |(i, j)| ((i * 13 + j * 7) % 11) as f32 / 11.0);
        let sat = Array2::from_shape_fn((fh, fw), |(i, j)| (i * 31 + j * 17) % 23 == 0);
        let mut data = DataTerm::new(&op.geom, Boundary::Unknown, &plane, 0.4, None, Some(&sat));
        let (h, w) = op.geom.padded_shape();
        let x: Vec<f64> = (0..h * w)
            .map(|p| ((p * 37) % 101) as f64 / 101.0)
            .collect();
        let mut hx = vec![0.0; h * w];
        op.forward(&x, &mut hx);
        let taps: Vec<f64> = k.array().iter().copied().collect();
        let mut mask: Vec<bool> = data.m.as_ref().unwrap().iter().map(|&v| v < 1.0).collect();
        for &(p, _) in &data.saturated {
            mask[p] = true;
        }
        let s = Runs::of_mask(&mask, h, w);
        let d = Runs::of_mask(&dilate(&mask, h, w, 3), h, w);
        let mut dr = DirectRepredict::build(&data, &taps, 3, op.fft(), &op.tf, s, d);
        let mut direct = vec![f64::NAN; h * w];
        dr.predict(&x, &mut direct);
        for p in (0..h * w).filter(|&p| mask[p]) {
            assert!((direct[p] - hx[p]).abs() < 1e-12, "H x at {p}");
        }
        // Activate some saturated pixels, as the solver does.
        assert!(data.update_active_set(&hx));
        dr.repredict(&data, &direct);
        let m = data.m.as_ref().unwrap();
        let e: Vec<f64> = (0..h * w)
            .map(|p| {
                if mask[p] {
                    (1.0 - m[p]) * (hx[p] - data.y[p])
                } else {
                    0.0
                }
            })
            .collect();
        let mut hte = vec![0.0; h * w];
        op.adjoint(&e, &mut hte);
        for (p, (&got, &want)) in dr.hte.iter().zip(&hte).enumerate() {
            assert!((got - want).abs() < 1e-12, "H^T e at {p}: {got} vs {want}");
        }
        // The x-step of u = m y + (1 - m) H x.
        let mut u = vec![0.0; h * w];
        data.repredict(&hx, &mut u);
        let g_row = |i: usize, row: &mut [f64]| {
            for (j, v) in row.iter_mut().enumerate() {
                *v = ((i * 3 + j * 5) % 7) as f64 / 7.0 - 0.5;
            }
        };
        let reg = Reg::Laplacian(0.3);
        let (mut a, mut b) = (vec![0.0; h * w], vec![0.0; h * w]);
        op.solve_data(&u, &g_row, 0.3, reg, &mut a);
        dr.solve(op.fourier(), &g_row, 0.3, reg, &mut b);
        let err = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-10, "x-step differs by {err}");
    }
}
