//! The one 2-D real FFT and convolution home of ipsf: used by the
//! deconvolver (`ipsf-restore`) and the capture simulator (`ipsf-sim`).
//!
//! # Layout
//!
//! A real `h x w` array (row-major) has a half spectrum of `h x wc`
//! complex values, `wc = w / 2 + 1` (the other half is the conjugate
//! mirror). [`Spectrum`] stores it **column-major**: frequency `(u, v)`
//! (`u` vertical, `v` horizontal) is at index `v h + u`, so each spectrum
//! column is one contiguous run of `h` values.
//!
//! # Algorithm
//!
//! Row pass: one real FFT per row (`realfft`) into a row-major workspace.
//! Column pass: blocks of [`BLOCK`] adjacent columns are gathered from that
//! workspace into their own contiguous chunk of the column-major spectrum
//! (`par_chunks_mut`, so each thread owns what it writes; no `unsafe`) and
//! transformed there by `rustfft`. The inverse runs the same steps
//! backwards, gathering blocks of rows from the column-major spectrum. Both
//! passes run on the rayon pool; results do not depend on the number of
//! threads.
//!
//! # Normalisation
//!
//! Forward transforms are unnormalised, `X(u, v) = sum x[i, j]
//! exp(-2 pi i (u i / h + v j / w))`; inverse transforms divide by `h w`, so
//! an inverse after a forward returns the input.
//!
//! # Kernels
//!
//! An odd `N x N` kernel whose centre element `(N/2, N/2)` is the origin is
//! turned into its transfer function on an `h x w` grid by moving that
//! centre to index `(0, 0)` (wrapping around): multiplying a spectrum by it
//! is circular convolution without a shift ([`transfer_function`];
//! [`convolve_circular_direct`] is the slow reference).
//!
//! # Plans
//!
//! Plans are cached per length and float type for the life of the process
//! ([`Fft2::new`] is cheap after the first call for a size), and each
//! [`Fft2`] keeps its row-major workspace between calls, so repeated
//! transforms of one size allocate nothing large.

use std::any::{Any, TypeId};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use ndarray::{Array2, ArrayView2};
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
/// The complex type of every spectrum (re-exported so that users of this
/// module need no FFT crate of their own).
pub use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

/// Floating-point types the FFTs run in (`f32`, `f64`).
pub trait Real:
    realfft::FftNum
    + rustfft::num_traits::Float
    + rustfft::num_traits::NumAssign
    + Send
    + Sync
    + 'static
{
    /// From `f64` (rounding).
    fn of64(x: f64) -> Self;
    /// From `f32`.
    fn of32(x: f32) -> Self;
    /// To `f64`.
    fn to_f64(self) -> f64;
    /// To `f32` (rounding).
    fn to_f32(self) -> f32;
}

impl Real for f32 {
    fn of64(x: f64) -> Self {
        x as f32
    }
    fn of32(x: f32) -> Self {
        x
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn to_f32(self) -> f32 {
        self
    }
}

impl Real for f64 {
    fn of64(x: f64) -> Self {
        x
    }
    fn of32(x: f32) -> Self {
        x as f64
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn to_f32(self) -> f32 {
        self as f32
    }
}

/// Columns per block of the column pass: 16 complex `f32` are two 64-byte
/// cache lines, so each row's slice of a block is read in whole lines.
pub const BLOCK: usize = 16;

/// Rows per block of the inverse gather (8 complex `f32` = one cache line
/// of each spectrum column).
const ROW_BLOCK: usize = 8;

/// The fast-size rule of ipsf: the smallest `m >= n` whose prime factors
/// are all in {2, 3, 5, 7} and which is even (for `n > 1`).
///
/// Why 7-smooth: rustfft has hand-written butterflies for 2, 3, 5 and 7, so
/// such lengths run at close to power-of-two speed, and allowing 7 keeps
/// the padding short (at most a few percent above `n` for `n >= 100`).
/// Why even: realfft computes an even-length real FFT as a complex FFT of
/// half the length; an odd length costs a full-length complex FFT, twice
/// the work.
pub fn fast_size(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        if (m == 1 || m % 2 == 0) && is_smooth(m) {
            return m;
        }
        m += 1;
    }
}

fn is_smooth(mut m: usize) -> bool {
    for p in [2, 3, 5, 7] {
        while m % p == 0 {
            m /= p;
        }
    }
    m == 1
}

/// Half-sample symmetric mirror index of any integer position `k` into
/// `0..n` (period `2 n`): `..., 1, 0 | 0, 1, ..., n-1 | n-1, n-2, ...`,
/// i.e. `x[-1 - s] = x[s]` and `x[n + s] = x[n - 1 - s]`.
///
/// # Panics
/// If `n` is 0.
#[inline]
pub fn mirror_index(k: i64, n: usize) -> usize {
    assert!(n > 0, "mirror_index needs n > 0");
    let n = n as i64;
    let m = k.rem_euclid(2 * n);
    (if m < n { m } else { 2 * n - 1 - m }) as usize
}

/// Process-wide plan cache, keyed by float type, length and direction.
type PlanKey = (TypeId, usize, u8);
fn plan_cache() -> &'static Mutex<HashMap<PlanKey, Box<dyn Any + Send + Sync>>> {
    static CACHE: OnceLock<Mutex<HashMap<PlanKey, Box<dyn Any + Send + Sync>>>> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

fn cached<T: 'static, P: Clone + Send + Sync + 'static>(
    len: usize,
    kind: u8,
    make: impl FnOnce() -> P,
) -> P {
    let key = (TypeId::of::<T>(), len, kind);
    let mut map = plan_cache().lock().unwrap_or_else(|e| e.into_inner());
    if let Some(p) = map.get(&key).and_then(|b| b.downcast_ref::<P>()) {
        return p.clone();
    }
    let p = make();
    map.insert(key, Box::new(p.clone()));
    p
}

/// The half spectrum of an `h x w` real array, column-major: frequency
/// `(u, v)` at `v h + u`, `v < w / 2 + 1`.
#[derive(Clone, Debug, PartialEq)]
pub struct Spectrum<T> {
    h: usize,
    wc: usize,
    data: Vec<Complex<T>>,
}

impl<T: Real> Spectrum<T> {
    /// A zero spectrum with `h` rows and `wc` columns.
    pub fn zeros(h: usize, wc: usize) -> Self {
        Spectrum {
            h,
            wc,
            data: vec![Complex::new(T::zero(), T::zero()); h * wc],
        }
    }

    /// Number of vertical frequencies (the real array's height).
    pub fn height(&self) -> usize {
        self.h
    }

    /// Number of stored horizontal frequencies, `w / 2 + 1`.
    pub fn width(&self) -> usize {
        self.wc
    }

    /// Value at vertical frequency `u`, horizontal frequency `v`.
    pub fn get(&self, u: usize, v: usize) -> Complex<T> {
        self.data[v * self.h + u]
    }

    /// All values, column-major.
    pub fn as_slice(&self) -> &[Complex<T>] {
        &self.data
    }

    /// All values, column-major, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [Complex<T>] {
        &mut self.data
    }

    /// Column `v` (`h` values, `u = 0..h`).
    pub fn column(&self, v: usize) -> &[Complex<T>] {
        &self.data[v * self.h..(v + 1) * self.h]
    }

    /// Applies `f(v, column)` to every column, in parallel.
    pub fn par_columns_mut(&mut self, f: impl Fn(usize, &mut [Complex<T>]) + Sync) {
        self.data
            .par_chunks_mut(self.h)
            .enumerate()
            .for_each(|(v, c)| f(v, c));
    }

    /// `self *= other` element by element (spectra of one grid), in parallel:
    /// circular convolution of the two arrays.
    ///
    /// # Panics
    /// If the shapes differ.
    pub fn mul_assign(&mut self, other: &Spectrum<T>) {
        assert_eq!(
            (self.h, self.wc),
            (other.h, other.wc),
            "spectrum shapes differ"
        );
        self.data
            .par_chunks_mut(self.h)
            .zip(other.data.par_chunks(other.h))
            .for_each(|(a, b)| a.iter_mut().zip(b).for_each(|(x, y)| *x *= *y));
    }

    /// `self += a * b` element by element (spectra of one grid), in parallel.
    ///
    /// # Panics
    /// If the shapes differ.
    pub fn add_product(&mut self, a: &Spectrum<T>, b: &Spectrum<T>) {
        assert_eq!((self.h, self.wc), (a.h, a.wc), "spectrum shapes differ");
        assert_eq!((self.h, self.wc), (b.h, b.wc), "spectrum shapes differ");
        let h = self.h;
        self.data
            .par_chunks_mut(h)
            .zip(a.data.par_chunks(h).zip(b.data.par_chunks(h)))
            .for_each(|(t, (x, y))| {
                for ((t, x), y) in t.iter_mut().zip(x).zip(y) {
                    *t += *x * *y;
                }
            });
    }
}

/// Where an inverse transform writes: rows `row0 ..` and columns
/// `col0 .. col0 + width` of the real `h x w` result go to a row-major
/// output `width` wide.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Crop {
    /// First row of the result to write.
    pub row0: usize,
    /// First column of the result to write.
    pub col0: usize,
    /// Number of columns written per row (the output's width).
    pub width: usize,
}

/// A planned 2-D real FFT of one `h x w` size (see the module docs for
/// layout and normalisation).
pub struct Fft2<T: Real> {
    h: usize,
    w: usize,
    wc: usize,
    r2c: Arc<dyn RealToComplex<T>>,
    c2r: Arc<dyn ComplexToReal<T>>,
    col_fwd: Arc<dyn Fft<T>>,
    col_inv: Arc<dyn Fft<T>>,
    /// Row-major `h x wc` workspace of the row passes, kept between calls.
    rows: Mutex<Vec<Complex<T>>>,
    /// Spectra given back by [`Fft2::recycle`], for [`Fft2::scratch`].
    spare: Mutex<Vec<Spectrum<T>>>,
}

impl<T: Real> Fft2<T> {
    /// Plans for an `h x w` array (from the process-wide plan cache).
    ///
    /// # Panics
    /// If `h` or `w` is zero.
    pub fn new(h: usize, w: usize) -> Self {
        assert!(h > 0 && w > 0, "FFT size must be positive");
        let r2c = cached::<T, Arc<dyn RealToComplex<T>>>(w, 0, || {
            RealFftPlanner::<T>::new().plan_fft_forward(w)
        });
        let c2r = cached::<T, Arc<dyn ComplexToReal<T>>>(w, 1, || {
            RealFftPlanner::<T>::new().plan_fft_inverse(w)
        });
        let col_fwd =
            cached::<T, Arc<dyn Fft<T>>>(h, 2, || FftPlanner::<T>::new().plan_fft_forward(h));
        let col_inv =
            cached::<T, Arc<dyn Fft<T>>>(h, 3, || FftPlanner::<T>::new().plan_fft_inverse(h));
        Fft2 {
            h,
            w,
            wc: w / 2 + 1,
            r2c,
            c2r,
            col_fwd,
            col_inv,
            rows: Mutex::new(Vec::new()),
            spare: Mutex::new(Vec::new()),
        }
    }

    /// Height of the real array.
    pub fn height(&self) -> usize {
        self.h
    }

    /// Width of the real array.
    pub fn width(&self) -> usize {
        self.w
    }

    /// Columns of the half spectrum, `w / 2 + 1`.
    pub fn half_width(&self) -> usize {
        self.wc
    }

    /// A zero spectrum of this size.
    pub fn spectrum(&self) -> Spectrum<T> {
        Spectrum::zeros(self.h, self.wc)
    }

    /// A spectrum of this size whose contents are unspecified: one given
    /// back by [`Fft2::recycle`] if there is one, else a new zero one. For
    /// the scratch of [`Fft2::filter`] and the output of [`Fft2::forward`],
    /// which write every element: a fresh 24 MP spectrum is ~100 MB that
    /// the allocator zeroes page by page (about 10 % of a 24 MP deblur).
    pub fn scratch(&self) -> Spectrum<T> {
        let spare = self.spare.lock().unwrap_or_else(|e| e.into_inner()).pop();
        spare.unwrap_or_else(|| self.spectrum())
    }

    /// Keeps `spec` (of this size) for a later [`Fft2::scratch`]; at most
    /// two are kept.
    pub fn recycle(&self, spec: Spectrum<T>) {
        let mut spare = self.spare.lock().unwrap_or_else(|e| e.into_inner());
        if (spec.h, spec.wc) == (self.h, self.wc) && spare.len() < 2 {
            spare.push(spec);
        }
    }

    /// `1 / (h w)`: the inverse transform's normalisation.
    pub fn scale(&self) -> T {
        T::one() / T::of64((self.h * self.w) as f64)
    }

    fn workspace(&self) -> Vec<Complex<T>> {
        let mut ws = std::mem::take(&mut *self.rows.lock().unwrap_or_else(|e| e.into_inner()));
        ws.resize(self.h * self.wc, Complex::new(T::zero(), T::zero()));
        ws
    }

    fn give_back(&self, ws: Vec<Complex<T>>) {
        *self.rows.lock().unwrap_or_else(|e| e.into_inner()) = ws;
    }

    fn check(&self, spec: &Spectrum<T>) {
        assert_eq!(
            (spec.h, spec.wc),
            (self.h, self.wc),
            "spectrum shape differs from the planned size"
        );
    }

    /// Row pass into the row-major workspace: row `i` = real FFT of the row
    /// that `fill(i, row)` writes (`row` has length `w`; its previous
    /// contents are unspecified).
    fn rows_forward(&self, ws: &mut [Complex<T>], fill: &(dyn Fn(usize, &mut [T]) + Sync)) {
        ws.par_chunks_mut(self.wc).enumerate().for_each_init(
            || (vec![T::zero(); self.w], self.r2c.make_scratch_vec()),
            |(row, scratch), (i, out)| {
                fill(i, row);
                self.r2c
                    .process_with_scratch(row, out, scratch)
                    .expect("row FFT lengths are planned");
            },
        );
    }

    /// Column pass: every block of columns is gathered from the row-major
    /// workspace into its chunk of `spec`, transformed forward, handed to
    /// `f(first_column, block)` (column `b` of the block at `[b h, (b+1) h)`)
    /// and, if `inverse`, transformed back.
    fn columns(
        &self,
        ws: &[Complex<T>],
        spec: &mut Spectrum<T>,
        inverse: bool,
        f: &(dyn Fn(usize, &mut [Complex<T>]) + Sync),
    ) {
        let (h, wc) = (self.h, self.wc);
        let n = self
            .col_fwd
            .get_inplace_scratch_len()
            .max(self.col_inv.get_inplace_scratch_len());
        spec.data
            .par_chunks_mut(BLOCK * h)
            .enumerate()
            .for_each_init(
                || vec![Complex::new(T::zero(), T::zero()); n],
                |scratch, (k, block)| {
                    let j0 = k * BLOCK;
                    let bw = block.len() / h;
                    for (i, row) in ws.chunks_exact(wc).enumerate() {
                        for (b, &v) in row[j0..j0 + bw].iter().enumerate() {
                            block[b * h + i] = v;
                        }
                    }
                    self.col_fwd.process_with_scratch(block, scratch);
                    f(j0, block);
                    if inverse {
                        self.col_inv.process_with_scratch(block, scratch);
                    }
                },
            );
    }

    /// Inverse row pass: gathers rows of the column-major `spec` (already
    /// inverse transformed along columns) and writes the cropped, normalised
    /// real rows through `map`.
    ///
    /// `map` is a type parameter, not a trait object: it runs once per
    /// output value, and a dynamic call there cost about a third of a small
    /// transform's inverse pass.
    fn rows_inverse<O: Send, M: Fn(T) -> O + Sync>(
        &self,
        spec: &Spectrum<T>,
        crop: Crop,
        out: &mut [O],
        map: &M,
    ) {
        let Crop { row0, col0, width } = crop;
        assert!(
            width > 0 && col0 + width <= self.w,
            "crop columns out of range"
        );
        assert_eq!(
            out.len() % width,
            0,
            "output length is not a multiple of the crop width"
        );
        let rows = out.len() / width;
        assert!(row0 + rows <= self.h, "crop rows out of range");
        let (h, wc, even) = (self.h, self.wc, self.w % 2 == 0);
        let s = self.scale();
        out.par_chunks_mut(ROW_BLOCK * width)
            .enumerate()
            .for_each_init(
                || {
                    (
                        vec![Complex::new(T::zero(), T::zero()); ROW_BLOCK * wc],
                        vec![T::zero(); self.w],
                        self.c2r.make_scratch_vec(),
                    )
                },
                |(buf, row, scratch), (k, o)| {
                    let i0 = row0 + k * ROW_BLOCK;
                    let nb = o.len() / width;
                    for v in 0..wc {
                        let col = &spec.data[v * h + i0..v * h + i0 + nb];
                        for (b, &c) in col.iter().enumerate() {
                            buf[b * wc + v] = c;
                        }
                    }
                    for (b, orow) in o.chunks_exact_mut(width).enumerate() {
                        let srow = &mut buf[b * wc..(b + 1) * wc];
                        // The DC (and Nyquist) bin of a real row's spectrum is
                        // real; rounding leaves an imaginary residue that
                        // realfft would reject.
                        srow[0].im = T::zero();
                        if even {
                            srow[wc - 1].im = T::zero();
                        }
                        self.c2r
                            .process_with_scratch(srow, row, scratch)
                            .expect("row FFT lengths are planned");
                        for (d, &v) in orow.iter_mut().zip(&row[col0..col0 + width]) {
                            *d = map(v * s);
                        }
                    }
                },
            );
    }

    /// Forward transform of the array whose row `i` `fill(i, row)` writes
    /// (`row` has length `w`; write every element) into `out`.
    ///
    /// # Panics
    /// If `out` is not of this size.
    pub fn forward(&self, fill: impl Fn(usize, &mut [T]) + Sync, out: &mut Spectrum<T>) {
        self.check(out);
        let mut ws = self.workspace();
        self.rows_forward(&mut ws, &fill);
        self.columns(&ws, out, false, &|_, _| {});
        self.give_back(ws);
    }

    /// Forward transform of a row-major `h x w` slice.
    ///
    /// # Panics
    /// If `x.len() != h w` or `out` is not of this size.
    pub fn forward_slice(&self, x: &[T], out: &mut Spectrum<T>) {
        assert_eq!(
            x.len(),
            self.h * self.w,
            "array length differs from the planned size"
        );
        let w = self.w;
        self.forward(|i, row| row.copy_from_slice(&x[i * w..(i + 1) * w]), out);
    }

    /// Inverse transform (normalised) of `spec`, cropped to `crop`, each value
    /// passed through `map` into `out` (rows `crop.row0 .. crop.row0 +
    /// out.len() / crop.width`). `spec` is left inverse-transformed along its
    /// columns (used as scratch).
    ///
    /// # Panics
    /// If `spec` is not of this size or the crop does not fit.
    pub fn inverse_crop<O: Send>(
        &self,
        spec: &mut Spectrum<T>,
        crop: Crop,
        out: &mut [O],
        map: impl Fn(T) -> O + Sync,
    ) {
        self.check(spec);
        let n = self.col_inv.get_inplace_scratch_len();
        let h = self.h;
        spec.data.par_chunks_mut(BLOCK * h).for_each_init(
            || vec![Complex::new(T::zero(), T::zero()); n],
            |scratch, block| self.col_inv.process_with_scratch(block, scratch),
        );
        self.rows_inverse(spec, crop, out, &map);
    }

    /// Inverse transform (normalised) of `spec` into a row-major `h x w`
    /// slice. `spec` is used as scratch.
    ///
    /// # Panics
    /// If the sizes differ.
    pub fn inverse(&self, spec: &mut Spectrum<T>, out: &mut [T]) {
        assert_eq!(
            out.len(),
            self.h * self.w,
            "array length differs from the planned size"
        );
        let crop = Crop {
            row0: 0,
            col0: 0,
            width: self.w,
        };
        self.inverse_crop(spec, crop, out, |v| v);
    }

    /// One fused filtering pass: forward transform of the array `fill`
    /// writes (as in [`Fft2::forward`]), `f(first_column, block)` on each
    /// block of up to [`BLOCK`] spectrum columns (column `b` of the block,
    /// frequency `v = first_column + b`, at `[b h, (b+1) h)`), inverse
    /// transform, crop and `map` into `out` (as in [`Fft2::inverse_crop`]).
    /// `spec` is the pass's scratch spectrum; on return it holds the filtered
    /// spectrum inverse-transformed along columns.
    ///
    /// Each block is gathered, transformed, filtered and transformed back
    /// while it is in cache, so this costs one forward plus one inverse
    /// transform and no extra pass over memory.
    ///
    /// # Panics
    /// If `spec` is not of this size or the crop does not fit.
    pub fn filter<O: Send>(
        &self,
        fill: impl Fn(usize, &mut [T]) + Sync,
        f: impl Fn(usize, &mut [Complex<T>]) + Sync,
        spec: &mut Spectrum<T>,
        crop: Crop,
        out: &mut [O],
        map: impl Fn(T) -> O + Sync,
    ) {
        self.check(spec);
        let mut ws = self.workspace();
        self.rows_forward(&mut ws, &fill);
        self.columns(&ws, spec, true, &f);
        self.give_back(ws);
        self.rows_inverse(spec, crop, out, &map);
    }
}

/// The transfer function on an `h x w` grid of an odd `N x N` kernel whose
/// centre element `(N/2, N/2)` is the origin: the forward FFT of the kernel
/// with its centre moved to index `(0, 0)` (elements wrap around the grid;
/// several that land on one index add). Multiplying a spectrum by it is
/// circular convolution with the kernel, with no shift.
///
/// Only the kernel's `N` rows are transformed by the row pass; the other
/// rows of the grid are zero.
///
/// # Panics
/// If the kernel is not odd and square, or `fft` has a zero size.
pub fn transfer_function<T: Real>(fft: &Fft2<T>, kernel: ArrayView2<f64>) -> Spectrum<T> {
    let (n, m) = kernel.dim();
    assert!(
        n == m && n % 2 == 1,
        "kernel must be odd and square, got {n} x {m}"
    );
    let c = (n / 2) as i64;
    let (h, w, wc) = (fft.h, fft.w, fft.wc);
    // Padded row index -> that row's real samples.
    let mut by_row: Vec<(usize, Vec<T>)> = Vec::new();
    for i in 0..n {
        let pr = (i as i64 - c).rem_euclid(h as i64) as usize;
        let pos = match by_row.iter().position(|(r, _)| *r == pr) {
            Some(p) => p,
            None => {
                by_row.push((pr, vec![T::zero(); w]));
                by_row.len() - 1
            }
        };
        for j in 0..n {
            let pc = (j as i64 - c).rem_euclid(w as i64) as usize;
            by_row[pos].1[pc] += T::of64(kernel[[i, j]]);
        }
    }
    let mut ws = fft.workspace();
    ws.fill(Complex::new(T::zero(), T::zero()));
    let mut scratch = fft.r2c.make_scratch_vec();
    for (r, mut row) in by_row {
        fft.r2c
            .process_with_scratch(&mut row, &mut ws[r * wc..(r + 1) * wc], &mut scratch)
            .expect("row FFT lengths are planned");
    }
    let mut out = fft.spectrum();
    fft.columns(&ws, &mut out, false, &|_, _| {});
    fft.give_back(ws);
    out
}

/// Circular convolution `y[i, j] = sum_{a, b} k[a, b] x[(i - a + c) mod h,
/// (j - b + c) mod w]` (`c = N/2`, the kernel's centre) computed directly:
/// the slow, obviously right reference for [`transfer_function`] products.
/// `O(h w N^2)`; for tests.
///
/// # Panics
/// If the kernel is not odd and square or `x` is empty.
pub fn convolve_circular_direct(x: ArrayView2<f64>, kernel: ArrayView2<f64>) -> Array2<f64> {
    let (n, m) = kernel.dim();
    assert!(
        n == m && n % 2 == 1,
        "kernel must be odd and square, got {n} x {m}"
    );
    let (h, w) = x.dim();
    assert!(h > 0 && w > 0, "empty array");
    let c = (n / 2) as i64;
    Array2::from_shape_fn((h, w), |(i, j)| {
        let mut acc = 0.0;
        for a in 0..n {
            let ii = (i as i64 - a as i64 + c).rem_euclid(h as i64) as usize;
            for b in 0..n {
                let jj = (j as i64 - b as i64 + c).rem_euclid(w as i64) as usize;
                acc += kernel[[a, b]] * x[[ii, jj]];
            }
        }
        acc
    })
}

/// Seconds for one forward + inverse transform of an `h x w` `f32` array
/// (best of `runs`, buffers allocated once): the floor that any filter of
/// that size built on [`Fft2`] can reach.
#[doc(hidden)]
pub fn time_fft_pair(h: usize, w: usize, runs: usize) -> f64 {
    let fft = Fft2::<f32>::new(h, w);
    let mut spec = fft.spectrum();
    let mut out = vec![0f32; h * w];
    let crop = Crop {
        row0: 0,
        col0: 0,
        width: w,
    };
    let mut best = f64::INFINITY;
    for _ in 0..runs.max(1) {
        let t = std::time::Instant::now();
        fft.filter(
            |i, row| row.fill(i as f32),
            |_, _| {},
            &mut spec,
            crop,
            &mut out,
            |v| v,
        );
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Slow 2-D DFT in `f64`, straight from the definition.
    fn dft2(x: &Array2<f64>) -> Array2<Complex<f64>> {
        let (h, w) = x.dim();
        Array2::from_shape_fn((h, w), |(u, v)| {
            let mut acc = Complex::new(0.0, 0.0);
            for i in 0..h {
                for j in 0..w {
                    let ph = -2.0
                        * std::f64::consts::PI
                        * ((u * i) as f64 / h as f64 + (v * j) as f64 / w as f64);
                    acc += x[[i, j]] * Complex::new(ph.cos(), ph.sin());
                }
            }
            acc
        })
    }

    fn random(h: usize, w: usize, seed: u64) -> Array2<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Array2::from_shape_fn((h, w), |_| rng.random::<f64>() - 0.3)
    }

    fn random_kernel(n: usize, seed: u64) -> Array2<f64> {
        let mut k = random(n, n, seed).mapv(|v| v + 0.3);
        let s = k.sum();
        k.mapv_inplace(|v| v / s);
        k
    }

    const SIZES: [(usize, usize); 8] = [
        (1, 1),
        (5, 7),
        (6, 9),
        (17, 16),
        (33, 20),
        (8, 40),
        (31, 35),
        (3, 2),
    ];

    #[test]
    fn forward_matches_naive_dft_odd_and_even_sizes() {
        for (s, &(h, w)) in SIZES.iter().enumerate() {
            let x = random(h, w, 10 + s as u64);
            let fft = Fft2::<f64>::new(h, w);
            let mut spec = fft.spectrum();
            fft.forward_slice(x.as_slice().unwrap(), &mut spec);
            let want = dft2(&x);
            for u in 0..h {
                for v in 0..fft.half_width() {
                    let d = (spec.get(u, v) - want[[u, v]]).norm();
                    assert!(d < 1e-10, "({h},{w}) at ({u},{v}): {d}");
                }
            }
        }
    }

    #[test]
    fn inverse_round_trips_and_crops() {
        for (s, &(h, w)) in SIZES.iter().enumerate() {
            let x = random(h, w, 20 + s as u64);
            let fft = Fft2::<f64>::new(h, w);
            let mut spec = fft.spectrum();
            fft.forward_slice(x.as_slice().unwrap(), &mut spec);
            let mut back = vec![0.0; h * w];
            fft.inverse(&mut spec.clone(), &mut back);
            for (a, b) in back.iter().zip(x.iter()) {
                assert!((a - b).abs() < 1e-12, "({h},{w}): {a} vs {b}");
            }
            // A crop of rows 1.. and columns 1..w-1 equals that window.
            if h > 1 && w > 2 {
                let crop = Crop {
                    row0: 1,
                    col0: 1,
                    width: w - 2,
                };
                let mut out = vec![0f32; (h - 1) * (w - 2)];
                fft.inverse_crop(&mut spec, crop, &mut out, |v| v as f32);
                for i in 0..h - 1 {
                    for j in 0..w - 2 {
                        let d = (out[i * (w - 2) + j] as f64 - x[[i + 1, j + 1]]).abs();
                        assert!(d < 1e-6);
                    }
                }
            }
        }
    }

    #[test]
    fn filter_with_transfer_function_is_direct_circular_convolution() {
        for (s, &(h, w)) in [(12, 10), (9, 15), (33, 20), (7, 7), (40, 64)]
            .iter()
            .enumerate()
        {
            for &n in &[1usize, 3, 5, 7] {
                if n > h.min(w) {
                    continue;
                }
                let x = random(h, w, 30 + s as u64);
                let k = random_kernel(n, 40 + n as u64);
                let want = convolve_circular_direct(x.view(), k.view());
                let fft = Fft2::<f64>::new(h, w);
                let tf = transfer_function(&fft, k.view());
                let mut spec = fft.spectrum();
                let mut got = vec![0.0; h * w];
                let crop = Crop {
                    row0: 0,
                    col0: 0,
                    width: w,
                };
                let xs = x.as_slice().unwrap();
                fft.filter(
                    |i, row| row.copy_from_slice(&xs[i * w..(i + 1) * w]),
                    |j0, block| {
                        for (b, col) in block.chunks_exact_mut(h).enumerate() {
                            for (d, k) in col.iter_mut().zip(tf.column(j0 + b)) {
                                *d *= *k;
                            }
                        }
                    },
                    &mut spec,
                    crop,
                    &mut got,
                    |v| v,
                );
                for (a, b) in got.iter().zip(want.iter()) {
                    assert!((a - b).abs() < 1e-12, "({h},{w}) n={n}: {a} vs {b}");
                }
                // Unfused: forward, multiply, inverse, in f32.
                let fft32 = Fft2::<f32>::new(h, w);
                let tf32 = transfer_function(&fft32, k.view());
                let mut sp = fft32.spectrum();
                let x32: Vec<f32> = xs.iter().map(|&v| v as f32).collect();
                fft32.forward_slice(&x32, &mut sp);
                sp.mul_assign(&tf32);
                let mut got32 = vec![0f32; h * w];
                fft32.inverse(&mut sp, &mut got32);
                for (a, b) in got32.iter().zip(want.iter()) {
                    assert!((*a as f64 - b).abs() < 1e-5, "f32 ({h},{w}) n={n}");
                }
            }
        }
    }

    #[test]
    fn kernel_larger_than_grid_wraps() {
        // A 5 x 5 kernel on a 3 x 4 grid: elements wrap and add.
        let k = random_kernel(5, 7);
        let x = random(3, 4, 8);
        let fft = Fft2::<f64>::new(3, 4);
        let tf = transfer_function(&fft, k.view());
        let mut sp = fft.spectrum();
        fft.forward_slice(x.as_slice().unwrap(), &mut sp);
        sp.mul_assign(&tf);
        let mut got = vec![0.0; 12];
        fft.inverse(&mut sp, &mut got);
        let want = convolve_circular_direct(x.view(), k.view());
        for (a, b) in got.iter().zip(want.iter()) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn add_product_accumulates() {
        let (h, w) = (10, 13);
        let fft = Fft2::<f64>::new(h, w);
        let (x1, x2) = (random(h, w, 1), random(h, w, 2));
        let (k1, k2) = (random_kernel(3, 3), random_kernel(5, 4));
        let mut total = fft.spectrum();
        for (x, k) in [(&x1, &k1), (&x2, &k2)] {
            let mut sp = fft.spectrum();
            fft.forward_slice(x.as_slice().unwrap(), &mut sp);
            total.add_product(&sp, &transfer_function(&fft, k.view()));
        }
        let mut got = vec![0.0; h * w];
        fft.inverse(&mut total, &mut got);
        let want = convolve_circular_direct(x1.view(), k1.view())
            + convolve_circular_direct(x2.view(), k2.view());
        for (a, b) in got.iter().zip(want.iter()) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn parallel_equals_serial() {
        let (h, w) = (70, 90);
        let x: Vec<f32> = random(h, w, 5).iter().map(|&v| v as f32).collect();
        let fft = Fft2::<f32>::new(h, w);
        let mut a = fft.spectrum();
        fft.forward_slice(&x, &mut a);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let mut b = fft.spectrum();
        pool.install(|| fft.forward_slice(&x, &mut b));
        assert_eq!(a, b);
    }

    #[test]
    fn fast_sizes_are_even_and_7_smooth() {
        assert_eq!(fast_size(4096), 4096);
        assert_eq!(fast_size(4097), 4116);
        assert_eq!(fast_size(121), 126);
        assert_eq!(fast_size(1), 1);
        assert_eq!(fast_size(11), 12);
        for n in 2..2000 {
            let m = fast_size(n);
            assert!(m >= n && m % 2 == 0 && is_smooth(m));
            assert!((n..m).all(|k| k % 2 == 1 || !is_smooth(k)), "{n}");
        }
    }

    #[test]
    fn mirror_is_half_sample_symmetric() {
        let got: Vec<usize> = (-7..12).map(|k| mirror_index(k, 5)).collect();
        assert_eq!(
            got,
            vec![3, 4, 4, 3, 2, 1, 0, 0, 1, 2, 3, 4, 4, 3, 2, 1, 0, 0, 1]
        );
        let got: Vec<usize> = (-4..8).map(|k| mirror_index(k, 3)).collect();
        assert_eq!(got, vec![2, 2, 1, 0, 0, 1, 2, 2, 1, 0, 0, 1]);
        assert!((-50..50).all(|k| mirror_index(k, 1) == 0));
    }
}
