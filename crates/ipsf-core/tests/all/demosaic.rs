//! Malvar-He-Cutler demosaicing against a slow reference that convolves
//! with the paper's 5 x 5 filters written out in full, on known patterns.

use ipsf_core::demosaic::{Cfa, malvar_he_cutler};
use ipsf_core::{Image, Plane};
use ndarray::Array2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The four filters of Malvar, He and Cutler 2004 (Fig. 2), times 8.
const G_AT_RB: [[f64; 5]; 5] = [
    [0.0, 0.0, -1.0, 0.0, 0.0],
    [0.0, 0.0, 2.0, 0.0, 0.0],
    [-1.0, 2.0, 4.0, 2.0, -1.0],
    [0.0, 0.0, 2.0, 0.0, 0.0],
    [0.0, 0.0, -1.0, 0.0, 0.0],
];
const ROWMATE_AT_G: [[f64; 5]; 5] = [
    [0.0, 0.0, 0.5, 0.0, 0.0],
    [0.0, -1.0, 0.0, -1.0, 0.0],
    [-1.0, 4.0, 5.0, 4.0, -1.0],
    [0.0, -1.0, 0.0, -1.0, 0.0],
    [0.0, 0.0, 0.5, 0.0, 0.0],
];
const OPPOSITE: [[f64; 5]; 5] = [
    [0.0, 0.0, -1.5, 0.0, 0.0],
    [0.0, 2.0, 0.0, 2.0, 0.0],
    [-1.5, 0.0, 6.0, 0.0, -1.5],
    [0.0, 2.0, 0.0, 2.0, 0.0],
    [0.0, 0.0, -1.5, 0.0, 0.0],
];

fn transpose(k: [[f64; 5]; 5]) -> [[f64; 5]; 5] {
    let mut t = [[0.0; 5]; 5];
    for i in 0..5 {
        for j in 0..5 {
            t[i][j] = k[j][i];
        }
    }
    t
}

/// Slow reference: per pixel, pick the filter for (site colour, wanted
/// colour) and correlate with the mirrored mosaic in f64.
fn reference(m: &Plane, cfa: Cfa) -> [Array2<f64>; 3] {
    let (h, w) = m.dim();
    let mir = |i: isize, n: usize| -> usize {
        let n = n as isize;
        (if i < 0 {
            -i
        } else if i >= n {
            2 * (n - 1) - i
        } else {
            i
        }) as usize
    };
    let mut out = [
        Array2::zeros((h, w)),
        Array2::zeros((h, w)),
        Array2::zeros((h, w)),
    ];
    for y in 0..h {
        for x in 0..w {
            let site = cfa.colour_at(y, x);
            for (c, o) in out.iter_mut().enumerate() {
                let k = if c == site {
                    None
                } else if site == 1 {
                    // Green site: the horizontal neighbours' colour uses the
                    // row filter, the other colour its transpose.
                    if cfa.colour_at(y, x + 1) == c {
                        Some(ROWMATE_AT_G)
                    } else {
                        Some(transpose(ROWMATE_AT_G))
                    }
                } else if c == 1 {
                    Some(G_AT_RB)
                } else {
                    Some(OPPOSITE)
                };
                o[[y, x]] = match k {
                    None => f64::from(m[[y, x]]),
                    Some(k) => {
                        let mut s = 0.0;
                        for (i, row) in k.iter().enumerate() {
                            for (j, &kv) in row.iter().enumerate() {
                                let yy = mir(y as isize + i as isize - 2, h);
                                let xx = mir(x as isize + j as isize - 2, w);
                                s += kv * f64::from(m[[yy, xx]]);
                            }
                        }
                        s / 8.0
                    }
                };
            }
        }
    }
    out
}

fn mosaic_of(rgb: &[Array2<f64>; 3], cfa: Cfa) -> Plane {
    let (h, w) = rgb[0].dim();
    Array2::from_shape_fn((h, w), |(y, x)| rgb[cfa.colour_at(y, x)][[y, x]] as f32)
}

fn max_diff(img: &Image, want: &[Array2<f64>; 3], border: usize) -> f64 {
    let (h, w) = img.dim();
    let mut worst = 0.0f64;
    for (plane, want) in img.planes().iter().zip(want) {
        for y in border..h - border {
            for x in border..w - border {
                worst = worst.max((f64::from(plane[[y, x]]) - want[[y, x]]).abs());
            }
        }
    }
    worst
}

#[test]
fn fast_equals_the_filters_written_out_on_random_mosaics() {
    let mut rng = ChaCha8Rng::seed_from_u64(2004);
    for cfa in [Cfa::Rggb, Cfa::Bggr, Cfa::Grbg, Cfa::Gbrg] {
        for (h, w) in [(3, 3), (4, 7), (9, 6), (17, 12)] {
            let m = Array2::from_shape_fn((h, w), |_| rng.random::<f32>());
            let got = malvar_he_cutler(&m, cfa).unwrap();
            let want = reference(&m, cfa);
            let d = max_diff(&got, &want, 0);
            assert!(d < 2e-6, "{cfa} {h}x{w}: {d}");
        }
    }
}

#[test]
fn affine_ramps_are_reproduced_exactly_in_the_interior() {
    // The correction terms are zero-sum and symmetric: affine colour ramps
    // (a different one per channel) come back exactly, away from the
    // 2-pixel mirrored border.
    let (h, w) = (12, 16);
    let rgb = [
        Array2::from_shape_fn((h, w), |(y, x)| 0.1 + 0.03 * x as f64 + 0.01 * y as f64),
        Array2::from_shape_fn((h, w), |(y, x)| 0.5 - 0.02 * x as f64 + 0.02 * y as f64),
        Array2::from_shape_fn((h, w), |(y, x)| 0.3 + 0.005 * x as f64 - 0.015 * y as f64),
    ];
    for cfa in [Cfa::Rggb, Cfa::Bggr, Cfa::Grbg, Cfa::Gbrg] {
        let got = malvar_he_cutler(&mosaic_of(&rgb, cfa), cfa).unwrap();
        let d = max_diff(&got, &rgb, 2);
        assert!(d < 1e-6, "{cfa}: {d}");
    }
}

#[test]
fn constant_colour_is_kept_everywhere() {
    let (h, w) = (7, 9);
    let rgb = [
        Array2::from_elem((h, w), 0.8),
        Array2::from_elem((h, w), 0.4),
        Array2::from_elem((h, w), 0.1),
    ];
    let got = malvar_he_cutler(&mosaic_of(&rgb, Cfa::Rggb), Cfa::Rggb).unwrap();
    assert!(max_diff(&got, &rgb, 0) < 1e-6);
}

#[test]
fn beats_bilinear_on_a_grey_sinusoid() {
    // The paper's point: the Laplacian correction cuts the error of
    // bilinear interpolation on detailed grey content.
    let (h, w) = (32, 32);
    let g = Array2::from_shape_fn((h, w), |(y, x)| {
        0.5 + 0.4 * ((x as f64) * 0.7).sin() * ((y as f64) * 0.45).cos()
    });
    let rgb = [g.clone(), g.clone(), g.clone()];
    let m = mosaic_of(&rgb, Cfa::Rggb);
    let mhc = malvar_he_cutler(&m, Cfa::Rggb).unwrap();
    // Bilinear: MHC's filters without the correction terms.
    let bil = {
        let (hh, ww) = m.dim();
        let at = |y: isize, x: isize| {
            let yy = y.clamp(0, hh as isize - 1) as usize;
            let xx = x.clamp(0, ww as isize - 1) as usize;
            f64::from(m[[yy, xx]])
        };
        let mut planes = [
            Array2::zeros((h, w)),
            Array2::zeros((h, w)),
            Array2::zeros((h, w)),
        ];
        for y in 0..h as isize {
            for x in 0..w as isize {
                let site = Cfa::Rggb.colour_at(y as usize, x as usize);
                let cross = (at(y - 1, x) + at(y + 1, x) + at(y, x - 1) + at(y, x + 1)) / 4.0;
                let diag =
                    (at(y - 1, x - 1) + at(y - 1, x + 1) + at(y + 1, x - 1) + at(y + 1, x + 1))
                        / 4.0;
                let hz = (at(y, x - 1) + at(y, x + 1)) / 2.0;
                let vt = (at(y - 1, x) + at(y + 1, x)) / 2.0;
                let v = at(y, x);
                let (r, gg, b) = match site {
                    0 => (v, cross, diag),
                    2 => (diag, cross, v),
                    _ if Cfa::Rggb.colour_at(y as usize, x as usize + 1) == 0 => (hz, v, vt),
                    _ => (vt, v, hz),
                };
                planes[0][[y as usize, x as usize]] = r;
                planes[1][[y as usize, x as usize]] = gg;
                planes[2][[y as usize, x as usize]] = b;
            }
        }
        planes
    };
    let mse = |img: &dyn Fn(usize, usize, usize) -> f64| {
        let mut s = 0.0;
        for c in 0..3 {
            for y in 2..h - 2 {
                for x in 2..w - 2 {
                    s += (img(c, y, x) - g[[y, x]]).powi(2);
                }
            }
        }
        s
    };
    let e_mhc = mse(&|c, y, x| f64::from(mhc.planes()[c][[y, x]]));
    let e_bil = mse(&|c, y, x| bil[c][[y, x]]);
    assert!(e_mhc < 0.5 * e_bil, "MHC {e_mhc} vs bilinear {e_bil}");
}

#[test]
fn too_small_is_an_error() {
    assert!(malvar_he_cutler(&Array2::zeros((2, 5)), Cfa::Rggb).is_err());
}
