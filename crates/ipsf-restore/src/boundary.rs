//! Boundary handling: what lies beyond the frame, and how the frame is
//! placed on the periodic FFT grid.
//!
//! - [`Boundary::Unknown`] (the default): the scene goes on beyond the frame
//!   and those pixels are unknowns of the solve, seen by no data term
//!   ([`crate::operator`]). The padded grid is laid out as for `Reflect`;
//!   the mirrored and faded extension is only the solve's starting point.
//! - [`Boundary::Reflect`]: the frame is extended by the mirror and fade
//!   below, and the extension is treated as data.
//! - [`Boundary::Periodic`]: no padding; the frame is one period.
//!
//! (`reflect_px` = 2 x the kernel radius, `fade_px` = 2 x the kernel radius, at least 16.)
//!
//! With [`Boundary::Reflect`] and [`Boundary::Unknown`] each axis of length `n` is padded
//! to a fast FFT length `n + g`. The gap of `g` samples that lies, circularly,
//! between the image's last and first sample is filled as follows, at distance
//! `s` (0, 1, ...) outside the nearer edge:
//!
//! - `s < reflect_px`: the mirror image (half-sample symmetric,
//!   `x[n + s] = x[n - 1 - s]`, `x[-1 - s] = x[s]`);
//! - `reflect_px <= s < reflect_px + fade_px`: the mirror image blended into
//!   a constant `c` (the image mean) with weight `cos^2(pi/2 (s - reflect_px
//!   + 1/2) / fade_px)`;
//! - further out: `c`.
//!
//! So the extension is continuous across the frame edge (no jump for the
//! deconvolution to ring on), periodic across the FFT wrap, and depends only
//! on the pixels within `reflect_px + fade_px` of each edge, which is what lets
//! overlapping tiles reproduce the untiled result. Rows and columns are
//! extended separately (rows first), so corners are consistent.
//!
//! [`Boundary::Periodic`] uses no padding: the image is taken to be one period
//! of a periodic signal (exact for circularly blurred test images).

use ipsf_core::Plane;
use ipsf_core::fft::{Real, fast_size, mirror_index};
use ndarray::Array2;
use rayon::prelude::*;

/// What the solve assumes beyond the frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Boundary {
    /// The scene continues beyond the frame; those pixels are unknowns seen
    /// by no data term (default).
    #[default]
    Unknown,
    /// Mirror padding by twice the kernel radius, faded into the image
    /// mean, treated as data.
    Reflect,
    /// Periodic: no padding, FFT size equals the image size.
    Periodic,
}

impl Boundary {
    /// The name `--boundary` takes.
    pub fn name(self) -> &'static str {
        match self {
            Boundary::Unknown => "unknown",
            Boundary::Reflect => "reflect",
            Boundary::Periodic => "periodic",
        }
    }
}

impl std::str::FromStr for Boundary {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "unknown" => Ok(Boundary::Unknown),
            "reflect" => Ok(Boundary::Reflect),
            // "circular" is the name earlier releases used.
            "periodic" | "circular" => Ok(Boundary::Periodic),
            _ => Err(format!(
                "unknown boundary `{s}` (expected unknown, reflect or periodic)"
            )),
        }
    }
}

/// One source of a padded sample: image index and weight. The remaining
/// weight `1 - w` goes to the fill constant.
#[derive(Clone, Copy, Debug)]
pub struct Tap {
    /// The mirrored sample (half-sample symmetric).
    pub idx: u32,
    pub w: f32,
    /// The point reflection `2 x[edge] - x[odd]` about the nearer edge
    /// sample (whole-sample antisymmetric: a linear extrapolation across the
    /// edge); `edge = odd = idx` inside the image.
    pub edge: u32,
    pub odd: u32,
}

impl Tap {
    fn inside(i: usize) -> Self {
        Tap {
            idx: i as u32,
            w: 1.0,
            edge: i as u32,
            odd: i as u32,
        }
    }
}

/// Padding of one axis.
#[derive(Clone, Debug)]
pub struct AxisPad {
    /// Image length.
    pub n: usize,
    /// Padded (FFT) length.
    pub padded: usize,
    /// Index of the image's first sample in the padded axis.
    pub off: usize,
    /// For every padded index, its tap (weight 1 inside the image).
    pub taps: Vec<Tap>,
}

impl AxisPad {
    /// No padding.
    pub fn circular(n: usize) -> Self {
        AxisPad {
            n,
            padded: n,
            off: 0,
            taps: (0..n).map(Tap::inside).collect(),
        }
    }

    /// Mirror + fade padding to `padded >= n + 2 (reflect_px + fade_px)`.
    ///
    /// # Panics
    /// If `padded` is too small.
    pub fn reflect(n: usize, padded: usize, reflect_px: usize, fade_px: usize) -> Self {
        let g = padded - n;
        assert!(
            g >= 2 * (reflect_px + fade_px),
            "gap too small for the padding"
        );
        let off = g / 2;
        let weight = |s: usize| -> f32 {
            if s < reflect_px {
                1.0
            } else if s < reflect_px + fade_px {
                let t = ((s - reflect_px) as f64 + 0.5) / fade_px as f64;
                (std::f64::consts::FRAC_PI_2 * t).cos().powi(2) as f32
            } else {
                0.0
            }
        };
        let taps = (0..padded)
            .map(|q| {
                if q >= off && q < off + n {
                    return Tap::inside(q - off);
                }
                // Distance past the end edge (circularly) and before the start edge.
                let after = (q + padded - off - n) % padded;
                let before = g - 1 - after;
                let last = n as i64 - 1;
                if after <= before {
                    Tap {
                        idx: mirror_index(n as i64 + after as i64, n) as u32,
                        w: weight(after),
                        edge: last as u32,
                        odd: (last - 1 - after as i64).clamp(0, last) as u32,
                    }
                } else {
                    Tap {
                        idx: mirror_index(-1 - before as i64, n) as u32,
                        w: weight(before),
                        edge: 0,
                        odd: (1 + before as i64).clamp(0, last) as u32,
                    }
                }
            })
            .collect();
        AxisPad {
            n,
            padded,
            off,
            taps,
        }
    }
}

/// Padding of both axes plus the fill constant.
#[derive(Clone, Debug)]
pub struct Geometry {
    pub y: AxisPad,
    pub x: AxisPad,
}

impl Geometry {
    /// The geometry for an `h x w` image and a kernel of radius `r` (pixels).
    /// `min_gap` asks for at least that much padding per axis (tiles use it
    /// to keep the wrap-around far from their core).
    pub fn new(
        h: usize,
        w: usize,
        kernel_radius: usize,
        boundary: Boundary,
        min_gap: usize,
    ) -> Self {
        match boundary {
            Boundary::Periodic => Geometry {
                y: AxisPad::circular(h),
                x: AxisPad::circular(w),
            },
            Boundary::Reflect | Boundary::Unknown => {
                let (rp, fp) = pad_widths(kernel_radius);
                let gap = (2 * (rp + fp)).max(min_gap);
                Geometry {
                    y: AxisPad::reflect(h, fast_size(h + gap), rp, fp),
                    x: AxisPad::reflect(w, fast_size(w + gap), rp, fp),
                }
            }
        }
    }

    /// Writes padded row `q` of `plane` (row-major `h x w`) into `row`, with
    /// fill constant `c`.
    pub fn fill_row<T: Real>(&self, plane: &[f32], c: f32, q: usize, row: &mut [T]) {
        self.fill_row_with(plane, c, q, row, false);
    }

    /// [`Geometry::fill_row`] with the point reflection (`2 x[edge] -
    /// x[odd]`, a linear extrapolation across each edge) instead of the
    /// mirror, faded the same way: the starting extension of an unknown
    /// boundary, which keeps the image's gradient across the frame's edge
    /// (the mirror sets it to zero there).
    pub fn fill_row_odd<T: Real>(&self, plane: &[f32], c: f32, q: usize, row: &mut [T]) {
        self.fill_row_with(plane, c, q, row, true);
    }

    fn fill_row_with<T: Real>(&self, plane: &[f32], c: f32, q: usize, row: &mut [T], odd: bool) {
        let (w, offx) = (self.x.n, self.x.off);
        let ty = self.y.taps[q];
        let line = |i: u32| &plane[i as usize * w..(i as usize + 1) * w];
        let img = &mut row[offx..offx + w];
        let (a, b) = (ty.w, (1.0 - ty.w) * c);
        if !odd || ty.edge == ty.odd {
            for (d, &s) in img.iter_mut().zip(line(ty.idx)) {
                *d = T::of32(a * s + b);
            }
        } else {
            for ((d, &e), &o) in img.iter_mut().zip(line(ty.edge)).zip(line(ty.odd)) {
                *d = T::of32(a * (2.0 * e - o) + b);
            }
        }
        let cy = T::of32(c);
        for (q, t) in self.x.taps.iter().enumerate() {
            if q >= offx && q < offx + w {
                continue;
            }
            let v = if odd {
                T::of64(2.0) * row[offx + t.edge as usize] - row[offx + t.odd as usize]
            } else {
                row[offx + t.idx as usize]
            };
            row[q] = T::of32(t.w) * v + T::of32(1.0 - t.w) * cy;
        }
    }
}

impl Geometry {
    /// Padded grid shape `(height, width)`.
    pub fn padded_shape(&self) -> (usize, usize) {
        (self.y.padded, self.x.padded)
    }

    /// Frame shape `(height, width)`.
    pub fn frame_shape(&self) -> (usize, usize) {
        (self.y.n, self.x.n)
    }

    /// Offset `(row, col)` of the frame's first pixel in the padded grid.
    pub fn frame_offset(&self) -> (usize, usize) {
        (self.y.off, self.x.off)
    }

    /// The frame `plane` extended to the padded grid (row-major, working
    /// precision) by this geometry's padding, with far constant `fill`.
    pub fn pad<T: Real>(&self, plane: &Plane, fill: f32) -> Vec<T> {
        self.pad_with(plane, fill, false)
    }

    /// [`Geometry::pad`] with the point reflection across each edge
    /// ([`Geometry::fill_row_odd`]) instead of the mirror.
    pub fn pad_odd<T: Real>(&self, plane: &Plane, fill: f32) -> Vec<T> {
        self.pad_with(plane, fill, true)
    }

    fn pad_with<T: Real>(&self, plane: &Plane, fill: f32, odd: bool) -> Vec<T> {
        let data = plane.as_standard_layout();
        let data = data.as_slice().expect("standard layout");
        let (ph, pw) = self.padded_shape();
        let mut out = vec![T::zero(); ph * pw];
        out.par_chunks_mut(pw).enumerate().for_each(|(q, row)| {
            if odd {
                self.fill_row_odd(data, fill, q, row)
            } else {
                self.fill_row(data, fill, q, row)
            }
        });
        out
    }

    /// The frame crop of a padded array.
    pub fn crop<T: Real>(&self, padded: &[T]) -> Plane {
        let (h, w) = self.frame_shape();
        let (oy, ox) = self.frame_offset();
        let pw = self.x.padded;
        Array2::from_shape_fn((h, w), |(i, j)| padded[(i + oy) * pw + j + ox].to_f32())
    }

    /// Weights on the padded grid: `weights` (clamped to `[0, 1]`, 1 without)
    /// on the frame, `outside` beyond it.
    pub fn frame_weights<T: Real>(&self, weights: Option<&Plane>, outside: T) -> Vec<T> {
        let (ph, pw) = self.padded_shape();
        let (oy, ox) = self.frame_offset();
        let (h, w) = self.frame_shape();
        let mut m = vec![outside; ph * pw];
        m.par_chunks_mut(pw).enumerate().for_each(|(i, row)| {
            if i < oy || i >= oy + h {
                return;
            }
            for j in 0..w {
                row[ox + j] = match weights {
                    Some(wt) => T::of32(wt[[i - oy, j]].clamp(0.0, 1.0)),
                    None => T::one(),
                };
            }
        });
        m
    }

    /// The padded-grid indices (row-major) of the frame pixels set in `mask`.
    pub fn padded_indices(&self, mask: &Array2<bool>) -> Vec<usize> {
        let pw = self.x.padded;
        let (oy, ox) = self.frame_offset();
        mask.indexed_iter()
            .filter(|(_, v)| **v)
            .map(|((i, j), _)| (i + oy) * pw + j + ox)
            .collect()
    }
}

/// Mirror and fade widths for a kernel radius `r`: the mirror covers `2 r`
/// (the pixels the blur pulled in from outside the frame, and as much again
/// so that the fade is out of reach of the frame's edge pixels), the fade
/// `2 r`, at least 16 pixels so that it stays smooth for tiny kernels.
pub(crate) fn pad_widths(kernel_radius: usize) -> (usize, usize) {
    ((2 * kernel_radius).max(1), (2 * kernel_radius).max(16))
}

/// The padding gap per axis that `solver` asks of [`Geometry::new`] (which
/// pads at least the mirror and fade, `2 (reflect_px + fade_px)`), for a
/// kernel of radius `kernel_radius` and the solver's reach `reach()`:
///
/// - With [`Boundary::Periodic`], none.
/// - With [`Boundary::Unknown`] and the sparse prior or the least-squares
///   (Wiener) solve, the mirror and fade alone: a margin of `4 r` beyond
///   each edge (`r` the kernel radius). The data term sees only the frame,
///   whose observations see `r` beyond it, so no filter reach has to fit
///   in the margin. Measured on the four 320 x 320 captures of the edge
///   test (R 8 to 14, `examples/edge_ring`): margins per axis from `3 r`
///   to `12 r` give rings and interiors equal to 0.01 dB (the previous
///   margin, the reach plus the mirror and fade, was `10 r` at R 8);
///   `2 r` loses 0.16 to 0.60 dB in the ring.
/// - Otherwise the reach plus the mirror and fade, so that the far side of
///   the FFT wrap is out of the filter's reach (with `Unknown`,
///   Richardson-Lucy's and BM3D's extension takes part in their steps).
pub(crate) fn solver_gap(
    boundary: Boundary,
    kernel_radius: usize,
    solver: &crate::method::Solver,
    reach: impl FnOnce() -> usize,
) -> usize {
    use crate::method::Solver;
    match boundary {
        Boundary::Periodic => 0,
        Boundary::Unknown if matches!(solver, Solver::Sparse(_) | Solver::Wiener(_)) => 0,
        Boundary::Reflect | Boundary::Unknown => {
            let (rp, fp) = pad_widths(kernel_radius);
            reach() + rp + fp
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect_padding_is_continuous_and_local() {
        let a = AxisPad::reflect(10, 40, 3, 4);
        // inside: identity
        for i in 0..10 {
            assert_eq!(a.taps[a.off + i].idx as usize, i);
        }
        // just past the end: mirrored, full weight
        assert_eq!(a.taps[a.off + 10].idx, 9);
        assert_eq!(a.taps[a.off + 12].idx, 7);
        assert_eq!(a.taps[a.off + 12].w, 1.0);
        // just before the start (circularly): mirrored
        assert_eq!(a.taps[a.off - 1].idx, 0);
        assert_eq!(a.taps[a.off - 3].idx, 2);
        // the middle of the gap is the constant
        let mid = (a.off + 10 + 15) % 40;
        assert_eq!(a.taps[mid].w, 0.0);
        // weights fall monotonically through the fade
        let ws: Vec<f32> = (3..7).map(|s| a.taps[a.off + 10 + s].w).collect();
        assert!(ws.windows(2).all(|p| p[1] < p[0]) && ws[0] < 1.0 && ws[3] > 0.0);
    }
}
