//! BM3D deconvolution (BM3D-DEB) on the one-kernel operator's padded grid.

use ipsf_core::Plane;
use ipsf_core::fft::{Complex, Real, Spectrum};
use ndarray::Array2;

use crate::bm3d::{BLOCK, Bm3dDeblurParams, bm3d_hard, bm3d_wiener, dct_noise_variances};
use crate::convolution::Convolution;

impl<T: Real> Convolution<T> {
    /// The frame crop of the inverse FFT of `spec` times `gain(index)`
    /// (index into the column-major half spectrum, as the transfer
    /// function's).
    fn filtered(&self, spec: &Spectrum<T>, gain: impl Fn(usize) -> Complex<T> + Sync) -> Plane {
        let mut s = spec.clone();
        let fft = self.fft();
        let h = fft.height();
        s.par_columns_mut(|v, col| {
            for (u, d) in col.iter_mut().enumerate() {
                *d *= gain(v * h + u);
            }
        });
        let (ih, iw) = self.geom.frame_shape();
        let mut out = vec![0f32; ih * iw];
        fft.inverse_crop(&mut s, self.image_crop(), &mut out, |v| v.to_f32());
        Array2::from_shape_vec((ih, iw), out).expect("shape")
    }

    /// The noise autocorrelation, lags `-7..=7` on each axis (row-major
    /// window, lag 0 at its centre), of white noise of variance `var` after
    /// the filter whose power gain is `power(index)`:
    /// `c(t) = var F^-1[|G|^2](t)` (inverse FFT normalised by `N`, so
    /// `c(0) = var mean |G|^2 = var ||g||^2`).
    fn filtered_noise_acf(&self, var: f64, power: impl Fn(usize) -> T + Sync) -> Vec<f64> {
        let fft = self.fft();
        let (h, w) = (fft.height(), fft.width());
        let mut s = fft.spectrum();
        s.par_columns_mut(|v, col| {
            for (u, d) in col.iter_mut().enumerate() {
                *d = Complex::new(power(v * h + u), T::zero());
            }
        });
        let mut full = vec![T::zero(); h * w];
        fft.inverse(&mut s, &mut full);
        let b = BLOCK as isize;
        let side = (2 * b - 1) as usize;
        let mut acf = vec![0.0; side * side];
        for dy in -(b - 1)..b {
            for dx in -(b - 1)..b {
                let (i, j) = (
                    dy.rem_euclid(h as isize) as usize,
                    dx.rem_euclid(w as isize) as usize,
                );
                acf[((dy + b - 1) as usize) * side + (dx + b - 1) as usize] =
                    var * full[i * w + j].to_f64();
            }
        }
        acf
    }

    /// BM3D deconvolution (Dabov, Foi, Katkovnik and Egiazarian 2008,
    /// "Image restoration by sparse 3D transform-domain collaborative
    /// filtering", the BM3D-DEB method) of the padded observation `y`
    /// (row-major on the padded grid: the frame and its extension):
    ///
    /// 1. regularised inverse `z1 = F^-1[conj(H) Y / (|H|^2 + alpha_ri
    ///    sigma^2)]`, cropped; its noise is coloured, with the
    ///    autocorrelation of the filter ([`Convolution::filtered_noise_acf`]);
    /// 2. BM3D hard thresholding of `z1` against that noise
    ///    ([`crate::bm3d::bm3d_hard`]), the estimate `x1`;
    /// 3. regularised Wiener inverse with `x1`'s spectrum `P` (`x1` padded
    ///    by the geometry's mirror and fade into `fill`): `z2 = F^-1[conj(H)
    ///    |P|^2 Y / (|P|^2 |H|^2 + alpha_rwi N sigma^2)]`;
    /// 4. the BM3D Wiener stage on `z2` with `x1` as the pilot
    ///    ([`crate::bm3d::bm3d_wiener`]).
    ///
    /// Stops after the current stage when an interrupt is requested
    /// ([`ipsf_core::cancel`]); the caller discards the result then.
    pub(crate) fn bm3d_deblur(
        &self,
        y: &[T],
        p: &Bm3dDeblurParams,
        fill: f32,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Plane {
        // Progress units: the regularised inverse, the stage-1 chunks of
        // reference rows, the Wiener inverse, the stage-2 chunks (both
        // stages have the same number, `chunks`, reported by the first).
        let chunks = std::sync::atomic::AtomicUsize::new(0);
        let total = |k: usize| 2 + 2 * k;
        let fft = self.fft();
        let mut ys = fft.spectrum();
        fft.forward_slice(y, &mut ys);
        let s2 = p.sigma * p.sigma;
        let tf = self.tf.as_slice();
        let ri_reg = T::of64(p.alpha_ri * s2);
        let ri = |k: usize| tf[k].conj() / (tf[k].norm_sqr() + ri_reg);
        let z1 = self.filtered(&ys, ri);
        let var1 = dct_noise_variances(&self.filtered_noise_acf(s2, |k| ri(k).norm_sqr()));
        if ipsf_core::cancel::requested() {
            return z1;
        }
        let x1 = bm3d_hard(&z1, None, &var1, &p.denoise, &|d, k| {
            chunks.store(k, std::sync::atomic::Ordering::Relaxed);
            progress(1 + d, total(k));
        });
        let chunks = chunks.into_inner();
        if ipsf_core::cancel::requested() {
            return x1;
        }
        let mut ps = fft.spectrum();
        fft.forward_slice(&self.geom.pad(&x1, fill), &mut ps);
        let p2: Vec<T> = ps.as_slice().iter().map(|c| c.norm_sqr()).collect();
        let n = (fft.height() * fft.width()) as f64;
        let rwi_reg = T::of64(p.alpha_rwi * n * s2);
        let rwi = |k: usize| {
            let den = p2[k] * tf[k].norm_sqr() + rwi_reg;
            tf[k].conj() * p2[k] / den
        };
        let z2 = self.filtered(&ys, rwi);
        let var2 = dct_noise_variances(&self.filtered_noise_acf(s2, |k| rwi(k).norm_sqr()));
        progress(2 + chunks, total(chunks));
        if ipsf_core::cancel::requested() {
            return z2;
        }
        bm3d_wiener(&z2, &x1, &var2, &p.denoise, &|d, k| {
            progress(2 + chunks + d, total(k))
        })
    }
}
