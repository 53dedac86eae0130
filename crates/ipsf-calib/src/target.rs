//! The printable calibration target: layout, generation from a seed, and
//! validation of a target file.
//!
//! A target of `W x H` cells (one image pixel per cell, 0 = black, 1 =
//! white) has, with the unit `u = max(3, min(W, H) / 24)` cells:
//!
//! - a white margin of `u / 2` cells all round;
//! - four black **fiducial discs** of radius `u`, one in each corner, centred
//!   `u/2 + 3u/2` cells from the two nearest edges (the registration
//!   anchors; their centroids map to the discs' centres);
//! - along each side, between the discs, a band of **flat patches**
//!   (squares of side `2u`), alternately white and black, the ones next to
//!   a disc always white so that no black patch touches a fiducial: the
//!   black and white levels for the illumination fit;
//! - inside, after a white gap of `u / 2`, the **noise area**: independent
//!   Bernoulli(1/2) cells, broadband content for which the kernel estimate
//!   is well posed (Delbracio, Muse, Almansa and Morel 2012, "The
//!   non-parametric sub-pixel local point spread function estimation is a
//!   well posed problem", IJCV 96(2), doi:10.1007/s11263-011-0460-0).
//!
//! The cells come from a ChaCha8 stream seeded with the seed, drawn row by
//! row, so a seed gives the same target on every machine.

use ndarray::Array2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::CalibError;
use ipsf_core::Image;

/// Smallest side of a target, cells (the unit is then 3 cells).
pub const MIN_SIDE_CELLS: usize = 72;

/// Largest side of a target, cells (a 16384-cell side prints at 0.1 mm per
/// cell on 1.6 m of paper; larger is a mistake).
pub const MAX_SIDE_CELLS: usize = 16384;

/// By default, targets are 1024 x 768 cells: at 1 to 4 sensor pixels per
/// cell, a shot in which the target fills half the frame has 1.5 to 25
/// megapixels.
pub const DEFAULT_SIZE_CELLS: (usize, usize) = (1024, 768);

/// An axis-aligned rectangle of cells, `[x0, x1) x [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellRect {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

impl CellRect {
    /// Width in cells.
    pub fn width(&self) -> usize {
        self.x1 - self.x0
    }
    /// Height in cells.
    pub fn height(&self) -> usize {
        self.y1 - self.y0
    }
    fn contains(&self, x: usize, y: usize) -> bool {
        (self.x0..self.x1).contains(&x) && (self.y0..self.y1).contains(&y)
    }
}

/// A flat patch: a square of one level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Patch {
    /// The patch's cells.
    pub rect: CellRect,
    /// `true` for black (0), `false` for white (1).
    pub black: bool,
}

/// Where everything sits on a target of a given size (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Width in cells.
    pub width_cells: usize,
    /// Height in cells.
    pub height_cells: usize,
    /// The unit `u`, cells.
    pub unit_cells: usize,
    /// Fiducial disc radius, cells (the cells whose centres lie within it
    /// are black).
    pub fiducial_radius_cells: f64,
    /// Fiducial centres `(x, y)` in cell coordinates (cell centres at
    /// integers): top-left, top-right, bottom-right, bottom-left.
    pub fiducials: [(f64, f64); 4],
    /// The flat patches.
    pub patches: Vec<Patch>,
    /// The Bernoulli noise area.
    pub noise: CellRect,
}

impl Layout {
    /// The layout of a `width x height` cell target.
    ///
    /// # Errors
    /// [`CalibError::Invalid`] when a side is below [`MIN_SIDE_CELLS`] or
    /// above [`MAX_SIDE_CELLS`].
    pub fn new(width_cells: usize, height_cells: usize) -> Result<Layout, CalibError> {
        for (name, v) in [("width", width_cells), ("height", height_cells)] {
            if !(MIN_SIDE_CELLS..=MAX_SIDE_CELLS).contains(&v) {
                return Err(CalibError::Invalid(format!(
                    "target {name} must be {MIN_SIDE_CELLS} to {MAX_SIDE_CELLS} cells, got {v}"
                )));
            }
        }
        let (w, h) = (width_cells, height_cells);
        let u = (w.min(h) / 24).max(3);
        let m = (u / 2).max(1);
        // Disc centre on a cell centre, so the black cells are symmetric
        // about it and their centroid is the centre.
        let c = m + (3 * u) / 2;
        let (cx0, cx1) = (c as f64, (w - 1 - c) as f64);
        let (cy0, cy1) = (c as f64, (h - 1 - c) as f64);
        let fiducials = [(cx0, cy0), (cx1, cy0), (cx1, cy1), (cx0, cy1)];
        let band0 = m + u / 2;
        let inner = m + 3 * u;
        let noise = CellRect {
            x0: inner,
            y0: inner,
            x1: w - inner,
            y1: h - inner,
        };
        let side = 2 * u;
        let mut patches = Vec::new();
        // Patches along a side: `count` squares centred on the span
        // [lo, hi), at fixed cross-position `cross0`.
        let mut band = |lo: usize, hi: usize, horizontal: bool, cross0: usize| {
            let count = (hi - lo) / side;
            let start = lo + ((hi - lo) - count * side) / 2;
            for k in 0..count {
                let a = start + k * side;
                let rect = if horizontal {
                    CellRect {
                        x0: a,
                        y0: cross0,
                        x1: a + side,
                        y1: cross0 + side,
                    }
                } else {
                    CellRect {
                        x0: cross0,
                        y0: a,
                        x1: cross0 + side,
                        y1: a + side,
                    }
                };
                patches.push(Patch {
                    rect,
                    black: k % 2 == 1 && k + 1 != count,
                });
            }
        };
        band(noise.x0, noise.x1, true, band0);
        band(noise.x0, noise.x1, true, h - band0 - side);
        band(noise.y0, noise.y1, false, band0);
        band(noise.y0, noise.y1, false, w - band0 - side);
        Ok(Layout {
            width_cells: w,
            height_cells: h,
            unit_cells: u,
            fiducial_radius_cells: u as f64,
            fiducials,
            patches,
            noise,
        })
    }

    /// The value of a cell fixed by the layout (0 black, 1 white), or `None`
    /// for a cell of the noise area.
    pub fn fixed_value(&self, x: usize, y: usize) -> Option<f32> {
        if self.noise.contains(x, y) {
            return None;
        }
        let r2 = self.fiducial_radius_cells * self.fiducial_radius_cells;
        for &(cx, cy) in &self.fiducials {
            let (dx, dy) = (x as f64 - cx, y as f64 - cy);
            if dx * dx + dy * dy <= r2 {
                return Some(0.0);
            }
        }
        for p in &self.patches {
            if p.black && p.rect.contains(x, y) {
                return Some(0.0);
            }
        }
        Some(1.0)
    }
}

/// A calibration target: its layout and its cells.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    /// Where the fiducials, patches and noise area are.
    pub layout: Layout,
    /// Cell values `[y][x]`, 0 (black) or 1 (white).
    pub cells: Array2<f32>,
}

impl Target {
    /// The target of `width x height` cells for `seed` (module docs).
    ///
    /// # Errors
    /// As [`Layout::new`].
    pub fn generate(
        width_cells: usize,
        height_cells: usize,
        seed: u64,
    ) -> Result<Target, CalibError> {
        let layout = Layout::new(width_cells, height_cells)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut cells = Array2::<f32>::zeros((height_cells, width_cells));
        for ((y, x), v) in cells.indexed_iter_mut() {
            *v = match layout.fixed_value(x, y) {
                Some(f) => f,
                None => f32::from(u8::from(rng.random_bool(0.5))),
            };
        }
        Ok(Target { layout, cells })
    }

    /// The target that an image shows cell for cell, after checking that it
    /// is one: grey (or RGB with equal channels), only values 0 and 1, every
    /// cell the layout fixes as it should be, and a noise area between 30 %
    /// and 70 % black.
    ///
    /// # Errors
    /// [`CalibError::NotATarget`] naming `name` and the first check that
    /// failed.
    pub fn from_image(image: &Image, name: &str) -> Result<Target, CalibError> {
        let not = |why: String| CalibError::NotATarget {
            name: name.to_string(),
            why,
        };
        let planes = image.planes();
        if planes.len() == 3 && (planes[0] != planes[1] || planes[0] != planes[2]) {
            return Err(not(
                "it is a colour image, a target is black and white".into()
            ));
        }
        let cells = planes[0].clone();
        let (h, w) = cells.dim();
        if w.min(h) < MIN_SIDE_CELLS || w.max(h) > MAX_SIDE_CELLS {
            return Err(not(format!(
                "{w} x {h} pixels; a target has {MIN_SIDE_CELLS} to {MAX_SIDE_CELLS} cells a side"
            )));
        }
        let grey = cells.iter().filter(|&&v| v != 0.0 && v != 1.0).count();
        if grey > 0 {
            return Err(not(format!(
                "{grey} of {} pixels are neither black nor white (is it a photograph?)",
                w * h
            )));
        }
        let layout = Layout::new(w, h)?;
        let mut wrong = 0usize;
        let mut black = 0usize;
        for ((y, x), &v) in cells.indexed_iter() {
            match layout.fixed_value(x, y) {
                Some(f) if f != v => wrong += 1,
                Some(_) => {}
                None => black += usize::from(v == 0.0),
            }
        }
        if wrong > 0 {
            return Err(not(format!(
                "{wrong} cells of the fiducials, patches or margins differ from the layout"
            )));
        }
        let n = layout.noise.width() * layout.noise.height();
        let frac = black as f64 / n as f64;
        if !(0.3..=0.7).contains(&frac) {
            return Err(not(format!(
                "its noise area is {:.0} % black, not random cells",
                100.0 * frac
            )));
        }
        Ok(Target { layout, cells })
    }

    /// The target as a grey image, one pixel per cell.
    pub fn to_image(&self) -> Image {
        Image::gray(self.cells.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_cells_other_seed_other_cells() {
        let a = Target::generate(120, 90, 7).unwrap();
        let b = Target::generate(120, 90, 7).unwrap();
        let c = Target::generate(120, 90, 8).unwrap();
        assert_eq!(a, b);
        let n = &a.layout.noise;
        let differ = (n.y0..n.y1)
            .flat_map(|y| (n.x0..n.x1).map(move |x| (y, x)))
            .filter(|&(y, x)| a.cells[[y, x]] != c.cells[[y, x]])
            .count();
        // Independent fair coins differ in half the cells.
        let frac = differ as f64 / (n.width() * n.height()) as f64;
        assert!((frac - 0.5).abs() < 0.05, "{frac}");
    }

    #[test]
    fn fiducial_cells_have_their_centroid_at_the_centre() {
        let t = Target::generate(200, 150, 1).unwrap();
        let r = t.layout.fiducial_radius_cells;
        for &(cx, cy) in &t.layout.fiducials {
            let (mut n, mut sx, mut sy) = (0.0, 0.0, 0.0);
            for ((y, x), &v) in t.cells.indexed_iter() {
                let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                if v == 0.0 && dx.hypot(dy) <= 1.5 * r {
                    n += 1.0;
                    sx += x as f64;
                    sy += y as f64;
                }
            }
            // Area of the digital disc against pi r^2 (Gauss circle problem:
            // the error is below the perimeter, 2 pi r).
            assert!((n - std::f64::consts::PI * r * r).abs() < 2.0 * std::f64::consts::PI * r);
            assert!((sx / n - cx).abs() < 1e-9 && (sy / n - cy).abs() < 1e-9);
        }
    }

    #[test]
    fn no_black_patch_touches_a_fiducial_and_both_levels_exist() {
        for (w, h) in [(72, 72), (100, 80), (1024, 768), (333, 97)] {
            let l = Layout::new(w, h).unwrap();
            assert!(l.patches.iter().any(|p| p.black), "{w}x{h}");
            assert!(l.patches.iter().any(|p| !p.black), "{w}x{h}");
            let reach = l.fiducial_radius_cells + l.unit_cells as f64 / 2.0;
            for p in l.patches.iter().filter(|p| p.black) {
                for &(cx, cy) in &l.fiducials {
                    let nx = cx.clamp(p.rect.x0 as f64, (p.rect.x1 - 1) as f64);
                    let ny = cy.clamp(p.rect.y0 as f64, (p.rect.y1 - 1) as f64);
                    assert!((nx - cx).hypot(ny - cy) >= reach - 1.0, "{w}x{h} {p:?}");
                }
            }
        }
    }

    #[test]
    fn a_generated_target_reads_back_and_a_photograph_does_not() {
        let t = Target::generate(96, 80, 3).unwrap();
        assert_eq!(Target::from_image(&t.to_image(), "t").unwrap(), t);
        let mut grey = t.cells.clone();
        grey[[40, 40]] = 0.5;
        let e = Target::from_image(&Image::gray(grey), "t").unwrap_err();
        assert!(e.to_string().contains("neither black nor white"), "{e}");
        let mut moved = t.cells.clone();
        moved[[2, 2]] = 0.0;
        let e = Target::from_image(&Image::gray(moved), "t").unwrap_err();
        assert!(e.to_string().contains("differ from the layout"), "{e}");
    }

    #[test]
    fn sizes_outside_the_range_are_refused() {
        assert!(Layout::new(71, 100).is_err());
        assert!(Layout::new(100, MAX_SIDE_CELLS + 1).is_err());
    }
}
