//! Demosaicing of 2 x 2 Bayer mosaics: Malvar-He-Cutler.
//!
//! A Bayer sensor records one colour per pixel in a repeating 2 x 2 tile
//! ([`Cfa`]). [`malvar_he_cutler`] estimates the two missing colours of
//! every pixel with the linear filters of Malvar, He and Cutler 2004
//! ("High-quality linear interpolation for demosaicing of Bayer-patterned
//! color images", ICASSP 2004, doi:10.1109/ICASSP.2004.1326587): bilinear
//! interpolation of the missing colour corrected by a scaled Laplacian of
//! the colour that is present, which removes most of bilinear
//! interpolation's colour fringes. The filters (coefficients / 8):
//!
//! ```text
//! G at R or B          R at G (R row)        R at G (B row)        R at B (B at R)
//!  .  .  -1  .  .       .  . 1/2  .  .        .  .  -1  .  .        .   . -3/2  .   .
//!  .  .   2  .  .       . -1   . -1  .        . -1   4 -1  .        .   2   .   2   .
//! -1  2   4  2 -1      -1  4   5  4 -1      1/2  .   5  . 1/2     -3/2  .   6   . -3/2
//!  .  .   2  .  .       . -1   . -1  .        . -1   4 -1  .        .   2   .   2   .
//!  .  .  -1  .  .       .  . 1/2  .  .        .  .  -1  .  .        .   . -3/2  .   .
//! ```
//!
//! B at G uses the R-at-G filters with the roles of the rows swapped. Each
//! filter's taps sum to 1 (constant colour is kept) and the correction's
//! taps sum to 0 and are symmetric, so affine ramps in each colour are
//! reproduced exactly.
//!
//! # Boundaries
//!
//! The mosaic is extended by whole-sample mirroring (`-1 -> 1`, `-2 -> 2`),
//! which keeps the 2 x 2 colour pattern, so border pixels see a pattern of
//! the same colours as interior ones.

use std::fmt;
use std::str::FromStr;

use ndarray::Array2;
use rayon::prelude::*;

use crate::{Error, Image, Plane, Result};

/// A 2 x 2 Bayer colour filter array, named by its colours in reading order
/// (row 0 left to right, then row 1): `RGGB` has red at `(0, 0)` and blue
/// at `(1, 1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cfa {
    /// `R G / G B`.
    Rggb,
    /// `B G / G R`.
    Bggr,
    /// `G R / B G`.
    Grbg,
    /// `G B / R G`.
    Gbrg,
}

impl Cfa {
    /// The colour (0 red, 1 green, 2 blue) of pixel `(y, x)`.
    pub fn colour_at(self, y: usize, x: usize) -> usize {
        let tile = self.tile();
        tile[(y & 1) * 2 + (x & 1)]
    }

    /// Colours of the tile in reading order.
    pub fn tile(self) -> [usize; 4] {
        match self {
            Cfa::Rggb => [0, 1, 1, 2],
            Cfa::Bggr => [2, 1, 1, 0],
            Cfa::Grbg => [1, 0, 2, 1],
            Cfa::Gbrg => [1, 2, 0, 1],
        }
    }

    /// The pattern of a crop that starts at `(dy, dx)` of this one.
    pub fn shifted(self, dy: usize, dx: usize) -> Cfa {
        let t = self.tile();
        let at = |y: usize, x: usize| t[((y + dy) & 1) * 2 + ((x + dx) & 1)];
        Cfa::from_tile([at(0, 0), at(0, 1), at(1, 0), at(1, 1)])
            .expect("a shifted Bayer tile is a Bayer tile")
    }

    /// The Bayer pattern with these colours in reading order, or `None`
    /// when the tile is not one red, two diagonal greens and one blue.
    pub fn from_tile(tile: [usize; 4]) -> Option<Cfa> {
        [Cfa::Rggb, Cfa::Bggr, Cfa::Grbg, Cfa::Gbrg]
            .into_iter()
            .find(|c| c.tile() == tile)
    }
}

impl FromStr for Cfa {
    type Err = Error;

    /// Parses `RGGB`, `BGGR`, `GRBG` or `GBRG` (any letter case).
    fn from_str(s: &str) -> Result<Cfa> {
        match s.to_ascii_uppercase().as_str() {
            "RGGB" => Ok(Cfa::Rggb),
            "BGGR" => Ok(Cfa::Bggr),
            "GRBG" => Ok(Cfa::Grbg),
            "GBRG" => Ok(Cfa::Gbrg),
            _ => Err(Error::invalid(
                "cfa",
                format!("unsupported colour filter array '{s}' (need RGGB, BGGR, GRBG or GBRG)"),
            )),
        }
    }
}

impl fmt::Display for Cfa {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Cfa::Rggb => "RGGB",
            Cfa::Bggr => "BGGR",
            Cfa::Grbg => "GRBG",
            Cfa::Gbrg => "GBRG",
        })
    }
}

/// Whole-sample mirror of index `i` (which may be up to 2 outside) into
/// `0..n`: `-1 -> 1`, `n -> n - 2`. Needs `n >= 3`.
fn mirror(i: isize, n: usize) -> usize {
    let n = n as isize;
    let j = if i < 0 {
        -i
    } else if i >= n {
        2 * (n - 1) - i
    } else {
        i
    };
    j as usize
}

/// The mosaic padded by 2 on every side (whole-sample mirror), row-major,
/// with its row stride.
fn pad2(m: &Plane) -> (Vec<f32>, usize) {
    let (h, w) = m.dim();
    let pw = w + 4;
    let mut out = vec![0.0f32; pw * (h + 4)];
    out.par_chunks_mut(pw).enumerate().for_each(|(py, row)| {
        let y = mirror(py as isize - 2, h);
        let src = m.row(y);
        for (px, v) in row.iter_mut().enumerate() {
            *v = src[mirror(px as isize - 2, w)];
        }
    });
    (out, pw)
}

/// Demosaics a Bayer mosaic into linear RGB with the Malvar-He-Cutler
/// filters (see the module docs; Malvar, He and Cutler 2004).
///
/// `mosaic[y][x]` holds the value of colour `cfa.colour_at(y, x)`. The
/// returned image has three planes (R, G, B) of the mosaic's shape; the
/// recorded colour of each pixel is kept as it is. Rows run in parallel.
///
/// # Errors
/// [`Error::Invalid`] when the mosaic is smaller than 3 x 3.
pub fn malvar_he_cutler(mosaic: &Plane, cfa: Cfa) -> Result<Image> {
    let (h, w) = mosaic.dim();
    if h < 3 || w < 3 {
        return Err(Error::invalid(
            "mosaic",
            format!("{h} x {w} is too small to demosaic (need at least 3 x 3)"),
        ));
    }
    let (p, pw) = pad2(mosaic);
    let mut rgb = vec![0.0f32; 3 * h * w];
    rgb.par_chunks_mut(3 * w).enumerate().for_each(|(y, out)| {
        // Row y of the mosaic is row y + 2 of the padded buffer.
        let c0 = (y + 2) * pw + 2;
        for x in 0..w {
            let i = c0 + x;
            let at = |dy: isize, dx: isize| p[(i as isize + dy * pw as isize + dx) as usize];
            let v = at(0, 0);
            // Shared sums: axial neighbours at 1 and 2, diagonals at 1.
            let n1 = at(-1, 0) + at(1, 0) + at(0, -1) + at(0, 1);
            let n2 = at(-2, 0) + at(2, 0) + at(0, -2) + at(0, 2);
            let d1 = at(-1, -1) + at(-1, 1) + at(1, -1) + at(1, 1);
            let h1 = at(0, -1) + at(0, 1);
            let v1 = at(-1, 0) + at(1, 0);
            let h2 = at(0, -2) + at(0, 2);
            let v2 = at(-2, 0) + at(2, 0);
            let colour = cfa.colour_at(y, x);
            let (r, g, b) = match colour {
                // At red or blue: green from the cross, the opposite colour
                // from the diagonals.
                0 | 2 => {
                    let g = (4.0 * v + 2.0 * n1 - n2) / 8.0;
                    let opp = (6.0 * v + 2.0 * d1 - 1.5 * n2) / 8.0;
                    if colour == 0 {
                        (v, g, opp)
                    } else {
                        (opp, g, v)
                    }
                }
                // At green: the colour of the row's neighbours from the
                // horizontal filter, the other from its transpose.
                _ => {
                    let horiz = (5.0 * v + 4.0 * h1 - d1 - h2 + 0.5 * v2) / 8.0;
                    let vert = (5.0 * v + 4.0 * v1 - d1 - v2 + 0.5 * h2) / 8.0;
                    // The horizontal neighbours' colour.
                    let row_colour = cfa.colour_at(y, x + 1);
                    if row_colour == 0 {
                        (horiz, v, vert)
                    } else {
                        (vert, v, horiz)
                    }
                }
            };
            out[3 * x] = r;
            out[3 * x + 1] = g;
            out[3 * x + 2] = b;
        }
    });
    let planes = (0..3)
        .map(|c| {
            let v: Vec<f32> = rgb[c..].iter().step_by(3).copied().collect();
            Array2::from_shape_vec((h, w), v).expect("length matches the shape")
        })
        .collect();
    Ok(Image::from_planes(planes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cfa_tiles_shift_and_parse() {
        assert_eq!(Cfa::Rggb.colour_at(0, 0), 0);
        assert_eq!(Cfa::Rggb.colour_at(3, 3), 2);
        assert_eq!(Cfa::Rggb.shifted(0, 1), Cfa::Grbg);
        assert_eq!(Cfa::Rggb.shifted(1, 0), Cfa::Gbrg);
        assert_eq!(Cfa::Rggb.shifted(1, 1), Cfa::Bggr);
        for c in [Cfa::Rggb, Cfa::Bggr, Cfa::Grbg, Cfa::Gbrg] {
            assert_eq!(c.to_string().parse::<Cfa>().unwrap(), c);
            assert_eq!(c.shifted(2, 2), c);
        }
        assert!("RGBG".parse::<Cfa>().is_err());
        assert_eq!(Cfa::from_tile([0, 0, 1, 2]), None);
    }

    #[test]
    fn mirror_keeps_parity() {
        for n in [3usize, 4, 7] {
            for i in -2..(n as isize + 2) {
                let j = mirror(i, n);
                assert!(j < n);
                assert_eq!((i - j as isize).rem_euclid(2), 0, "n {n} i {i}");
            }
        }
    }
}
