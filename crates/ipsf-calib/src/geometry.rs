//! Plane projective maps (homographies) and rendering of the target as the
//! sensor sees it.
//!
//! A [`Homography`] maps target cell coordinates `(u, v)` (cell centres at
//! integers) to sensor pixel coordinates `(x, y)` (pixel centres at
//! integers): `(x, y) = ((h0 u + h1 v + h2) / d, (h3 u + h4 v + h5) / d)`
//! with `d = h6 u + h7 v + h8`.

use ndarray::Array2;
use rayon::prelude::*;

/// A plane projective map, row-major 3 x 3 (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography(pub [f64; 9]);

impl Homography {
    /// The map `(u, v) -> (x, y)`.
    pub fn apply(&self, u: f64, v: f64) -> (f64, f64) {
        let h = &self.0;
        let d = h[6] * u + h[7] * v + h[8];
        (
            (h[0] * u + h[1] * v + h[2]) / d,
            (h[3] * u + h[4] * v + h[5]) / d,
        )
    }

    /// The inverse map, or `None` when the matrix is singular.
    pub fn inverse(&self) -> Option<Homography> {
        let m = &self.0;
        let c = [
            m[4] * m[8] - m[5] * m[7],
            m[2] * m[7] - m[1] * m[8],
            m[1] * m[5] - m[2] * m[4],
            m[5] * m[6] - m[3] * m[8],
            m[0] * m[8] - m[2] * m[6],
            m[2] * m[3] - m[0] * m[5],
            m[3] * m[7] - m[4] * m[6],
            m[1] * m[6] - m[0] * m[7],
            m[0] * m[4] - m[1] * m[3],
        ];
        let det = m[0] * c[0] + m[1] * c[3] + m[2] * c[6];
        let scale = m.iter().map(|v| v.abs()).fold(0.0, f64::max).powi(3);
        if !(det.abs() > 1e-14 * scale) {
            return None;
        }
        Some(Homography(c.map(|v| v / det)))
    }

    /// This map followed by the translation `(dx, dy)` of the sensor
    /// plane: `(x, y) -> (x + dx, y + dy)`.
    pub fn translated(&self, dx: f64, dy: f64) -> Homography {
        let mut h = self.0;
        for k in 0..3 {
            h[k] += dx * self.0[6 + k];
            h[3 + k] += dy * self.0[6 + k];
        }
        Homography(h)
    }

    /// Local scale `sqrt(|det J|)` of the map at `(u, v)`: sensor pixels
    /// per cell there.
    pub fn scale_at(&self, u: f64, v: f64) -> f64 {
        let e = 0.5;
        let (x0, y0) = self.apply(u - e, v);
        let (x1, y1) = self.apply(u + e, v);
        let (x2, y2) = self.apply(u, v - e);
        let (x3, y3) = self.apply(u, v + e);
        ((x1 - x0) * (y3 - y2) - (y1 - y0) * (x3 - x2)).abs().sqrt()
    }

    /// The least-squares homography taking each `src[i]` to `dst[i]`
    /// (at least 4 pairs): the direct linear transform with `h8 = 1` on
    /// Hartley-normalised points (Hartley and Zisserman, "Multiple View
    /// Geometry", 2nd ed., Alg. 4.2). `None` for degenerate points.
    pub fn fit(src: &[(f64, f64)], dst: &[(f64, f64)]) -> Option<Homography> {
        assert_eq!(src.len(), dst.len(), "point lists differ in length");
        if src.len() < 4 {
            return None;
        }
        let (ts, ns) = normaliser(src)?;
        let (td, nd) = normaliser(dst)?;
        // Normal equations of the 2n x 8 system.
        let mut ata = [0.0f64; 64];
        let mut atb = [0.0f64; 8];
        for (&(u, v), &(x, y)) in ns.iter().zip(&nd) {
            let rows = [
                ([u, v, 1.0, 0.0, 0.0, 0.0, -u * x, -v * x], x),
                ([0.0, 0.0, 0.0, u, v, 1.0, -u * y, -v * y], y),
            ];
            for (r, b) in rows {
                for i in 0..8 {
                    atb[i] += r[i] * b;
                    for j in 0..8 {
                        ata[8 * i + j] += r[i] * r[j];
                    }
                }
            }
        }
        let h = solve_dense(&mut ata, &mut atb, 8)?;
        let hn = [h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0];
        // Undo the normalisations: H = Td^-1 Hn Ts.
        let m = mul(&mul(&inv_similarity(&td), &hn), &ts);
        Some(Homography(m.map(|v| v / m[8])))
    }
}

/// A similarity (as 3 x 3) moving the points' centroid to 0 and their mean
/// distance to sqrt 2, and the moved points.
/// A 3 x 3 matrix and the points it moved.
type Normalised = ([f64; 9], Vec<(f64, f64)>);

fn normaliser(p: &[(f64, f64)]) -> Option<Normalised> {
    let n = p.len() as f64;
    let (mx, my) = p
        .iter()
        .fold((0.0, 0.0), |a, q| (a.0 + q.0 / n, a.1 + q.1 / n));
    let d = p.iter().map(|q| (q.0 - mx).hypot(q.1 - my)).sum::<f64>() / n;
    if !(d > 0.0 && d.is_finite()) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / d;
    let t = [s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0];
    Some((
        t,
        p.iter().map(|q| (s * (q.0 - mx), s * (q.1 - my))).collect(),
    ))
}

fn inv_similarity(t: &[f64; 9]) -> [f64; 9] {
    let s = t[0];
    [
        1.0 / s,
        0.0,
        -t[2] / s,
        0.0,
        1.0 / s,
        -t[5] / s,
        0.0,
        0.0,
        1.0,
    ]
}

fn mul(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    let mut c = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            c[3 * i + j] = (0..3).map(|k| a[3 * i + k] * b[3 * k + j]).sum();
        }
    }
    c
}

/// Solves the `n x n` system `a x = b` (row-major `a`) by Gaussian
/// elimination with partial pivoting; `None` if it is singular.
pub(crate) fn solve_dense(a: &mut [f64], b: &mut [f64], n: usize) -> Option<Vec<f64>> {
    let scale = a.iter().map(|v| v.abs()).fold(0.0, f64::max);
    for col in 0..n {
        let piv =
            (col..n).max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))?;
        if !(a[piv * n + col].abs() > 1e-13 * scale) {
            return None;
        }
        if piv != col {
            for k in 0..n {
                a.swap(piv * n + k, col * n + k);
            }
            b.swap(piv, col);
        }
        for r in col + 1..n {
            let f = a[r * n + col] / a[col * n + col];
            if f != 0.0 {
                for k in col..n {
                    a[r * n + k] -= f * a[col * n + k];
                }
                b[r] -= f * b[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| a[r * n + k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r * n + r];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// A rectangle of sensor pixels, `[x0, x0 + width) x [y0, y0 + height)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    pub x0: usize,
    pub y0: usize,
    pub width: usize,
    pub height: usize,
}

impl PixelRect {
    /// The rectangle grown by `by` pixels on every side (`x0, y0 >= by`).
    pub fn grown(&self, by: usize) -> PixelRect {
        PixelRect {
            x0: self.x0 - by,
            y0: self.y0 - by,
            width: self.width + 2 * by,
            height: self.height + 2 * by,
        }
    }
}

/// Sub-samples per pixel side of [`render`]: 6 x 6 point samples estimate
/// each cell's share of a pixel to within 1/12 of the pixel's side along an
/// edge, and the edge errors of neighbouring pixels cancel on average.
pub const RENDER_SUBSAMPLES: usize = 6;

/// The target as the sensor sees it without blur: each pixel of `rect` is
/// the mean of the cells under it, from `s x s` point samples of the pixel
/// square mapped into the target through `h_inv` (sensor -> cells).
/// Samples outside the target read `outside`.
pub fn render(
    cells: &Array2<f32>,
    h_inv: &Homography,
    rect: PixelRect,
    s: usize,
    outside: f64,
) -> Array2<f64> {
    let (ch, cw) = cells.dim();
    let mut out = Array2::<f64>::zeros((rect.height, rect.width));
    let offsets: Vec<f64> = (0..s).map(|i| (i as f64 + 0.5) / s as f64 - 0.5).collect();
    let norm = 1.0 / (s * s) as f64;
    out.axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each(|(r, mut row)| {
            let y = (rect.y0 + r) as f64;
            for (c, v) in row.iter_mut().enumerate() {
                let x = (rect.x0 + c) as f64;
                let mut acc = 0.0;
                for &oy in &offsets {
                    for &ox in &offsets {
                        let (u, w) = h_inv.apply(x + ox, y + oy);
                        let (iu, iv) = (u.round(), w.round());
                        acc += if iu >= 0.0 && iv >= 0.0 && (iu as usize) < cw && (iv as usize) < ch
                        {
                            f64::from(cells[[iv as usize, iu as usize]])
                        } else {
                            outside
                        };
                    }
                }
                *v = acc * norm;
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_projective_map_and_inverse_undoes_it() {
        let h = Homography([1.9, 0.12, 30.0, -0.08, 2.1, 12.0, 1e-4, -2e-4, 1.0]);
        let src: Vec<(f64, f64)> = [
            (0.0, 0.0),
            (200.0, 5.0),
            (190.0, 150.0),
            (3.0, 140.0),
            (90.0, 70.0),
        ]
        .to_vec();
        let dst: Vec<(f64, f64)> = src.iter().map(|&(u, v)| h.apply(u, v)).collect();
        let g = Homography::fit(&src, &dst).unwrap();
        let inv = g.inverse().unwrap();
        for &(u, v) in &src {
            let (x, y) = g.apply(u, v);
            let (x0, y0) = h.apply(u, v);
            assert!((x - x0).abs() < 1e-8 && (y - y0).abs() < 1e-8);
            let (a, b) = inv.apply(x, y);
            assert!((a - u).abs() < 1e-8 && (b - v).abs() < 1e-8);
        }
        assert!(Homography::fit(&src[..3], &dst[..3]).is_none());
        let line: Vec<(f64, f64)> = (0..5).map(|i| (i as f64, 2.0 * i as f64)).collect();
        assert!(Homography::fit(&line, &dst).is_none());
    }

    #[test]
    fn render_of_a_uniform_scaling_gives_exact_cell_averages() {
        // At exactly 2 px per cell with pixel grid aligned to cell edges,
        // each pixel lies inside one cell: the render is the cells upsampled.
        let cells = Array2::from_shape_fn((10, 12), |(y, x)| ((x * 7 + y * 3) % 2) as f32);
        // Cell (u, v) covers [u-1/2, u+1/2]: x = 2u + 0.5 puts pixel edges
        // on cell edges.
        let h = Homography([2.0, 0.0, 0.5, 0.0, 2.0, 0.5, 0.0, 0.0, 1.0]);
        let r = render(
            &cells,
            &h.inverse().unwrap(),
            PixelRect {
                x0: 0,
                y0: 0,
                width: 24,
                height: 20,
            },
            4,
            1.0,
        );
        for ((y, x), &v) in r.indexed_iter() {
            assert_eq!(v, f64::from(cells[[y / 2, x / 2]]), "{x} {y}");
        }
        // Half a cell per pixel offset: pixels straddle two cells equally.
        let h = Homography([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        let shifted = Homography([1.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        let r = render(
            &cells,
            &shifted.inverse().unwrap(),
            PixelRect {
                x0: 1,
                y0: 0,
                width: 10,
                height: 10,
            },
            4,
            1.0,
        );
        let _ = h;
        for ((y, x), &v) in r.indexed_iter() {
            let want = 0.5 * f64::from(cells[[y, x]] + cells[[y, x + 1]]);
            assert!((v - want).abs() < 1e-12, "{x} {y} {v} {want}");
        }
    }
}
