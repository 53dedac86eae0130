//! The validated deconvolution kernel: checked once, at construction.

use ipsf_core::{Error, Result};
use ndarray::Array2;

/// A kernel that is fit to deconvolve with: an odd `N x N` array of finite,
/// non-negative elements (up to rounding: none below `-1e-6` times the
/// largest) that sums to 1 within `1e-6`, its centre element `(N/2, N/2)`
/// the origin (see the `ipsf-core` conventions).
///
/// Every check happens in [`Kernel::new`] or [`Kernel::normalized`]; the
/// deconvolver and the reach computations trust a `Kernel` without checking
/// it again. Only the comparison with an image's size is left to the
/// deconvolver ([`Kernel::check_fits`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Kernel {
    array: Array2<f64>,
}

impl Kernel {
    /// Validates `array` as a kernel (it must already sum to 1).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `kernel`: not odd and square, non-finite
    /// elements, negative elements, or a sum other than 1.
    pub fn new(array: Array2<f64>) -> Result<Self> {
        check_shape_and_values(&array)?;
        let sum: f64 = array.sum();
        if (sum - 1.0).abs() > 1e-6 {
            return Err(Error::invalid(
                "kernel",
                format!("must sum to 1, sums to {sum}"),
            ));
        }
        Ok(Kernel { array })
    }

    /// Normalises `array` to sum 1 and validates it; returns the kernel and
    /// the sum it had.
    ///
    /// # Errors
    /// As [`Kernel::new`], and when the sum is not positive and finite.
    pub fn normalized(mut array: Array2<f64>) -> Result<(Self, f64)> {
        let sum: f64 = array.sum();
        if !(sum.is_finite() && sum > 0.0) {
            return Err(Error::invalid(
                "kernel",
                format!("sum must be positive and finite, is {sum}"),
            ));
        }
        array.mapv_inplace(|v| v / sum);
        Ok((Kernel::new(array)?, sum))
    }

    /// The kernel's elements.
    pub fn array(&self) -> &Array2<f64> {
        &self.array
    }

    /// The side `N`.
    pub fn side(&self) -> usize {
        self.array.nrows()
    }

    /// The radius `N / 2` in pixels.
    pub fn radius(&self) -> usize {
        self.array.nrows() / 2
    }

    /// Checks that the kernel is not larger than an image of `shape`.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `kernel` when `N` exceeds either side.
    pub fn check_fits(&self, shape: (usize, usize)) -> Result<()> {
        let n = self.side();
        if n > shape.0 || n > shape.1 {
            return Err(Error::invalid(
                "kernel",
                format!(
                    "{n} x {n} is larger than the image ({} x {})",
                    shape.0, shape.1
                ),
            ));
        }
        Ok(())
    }
}

/// Shape, finiteness and sign of a kernel array.
fn check_shape_and_values(k: &Array2<f64>) -> Result<()> {
    let (r, c) = k.dim();
    let bad = |m: String| Err(Error::invalid("kernel", m));
    if r != c || r % 2 == 0 {
        return bad(format!("must be an odd square array, got {r} x {c}"));
    }
    if k.iter().any(|v| !v.is_finite()) {
        return bad("has non-finite elements".into());
    }
    let max = k.iter().cloned().fold(0.0f64, f64::max);
    let min = k.iter().cloned().fold(0.0f64, f64::min);
    if max <= 0.0 || min < -1e-6 * max {
        return bad(format!("must be non-negative (min {min:e}, max {max:e})"));
    }
    Ok(())
}
