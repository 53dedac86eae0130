//! Space-variant model and deconvolution: adjoint, slow direct reference,
//! constant field against the shift-invariant path, seams, bad fields.

use crate::common::*;
use ipsf_core::Plane;
use ipsf_core::fft::convolve_circular_direct;
use ipsf_restore::{
    Boundary, Deconvolver, Kernel, KernelField, Method, Noise, SpaceVariantBlur,
    SpaceVariantDeconvolver, WienerNsr,
};
use ndarray::{Array2, s};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A sampled anisotropic Gaussian (`sx` along x, `sy` along y), `n x n`, sum 1.
fn streak(sx: f64, sy: f64, n: usize) -> Array2<f64> {
    let c = (n / 2) as f64;
    let k = Array2::from_shape_fn((n, n), |(i, j)| {
        let (y, x) = (i as f64 - c, j as f64 - c);
        (-(x * x) / (2.0 * sx * sx) - (y * y) / (2.0 * sy * sy)).exp()
    });
    let t = k.sum();
    k / t
}

/// A random positive kernel, `n x n`, sum 1.
fn random_kernel(n: usize, rng: &mut ChaCha8Rng) -> Array2<f64> {
    let k = Array2::from_shape_fn((n, n), |_| rng.random::<f64>() + 0.05);
    let t = k.sum();
    k / t
}

fn random_field(frame: (usize, usize), grid: (usize, usize), n: usize, seed: u64) -> KernelField {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let ks = (0..grid.0 * grid.1)
        .map(|_| random_kernel(n, &mut rng))
        .collect();
    KernelField::new(frame, grid, ks).unwrap()
}

fn max_abs_diff(a: &Plane, b: &Plane) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).abs())
        .fold(0.0, f64::max)
}

/// `<A x, y> = <x, A^T y>` to rounding, on the padded grid of both
/// boundaries and several grids (including one cell, and windows whose
/// patches wrap around the grid).
#[test]
fn adjoint_identity_holds_to_rounding() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (frame, grid, b) in [
        ((40, 52), (3, 4), Boundary::Reflect),
        ((33, 29), (2, 3), Boundary::Periodic),
        ((24, 24), (1, 1), Boundary::Periodic),
        ((30, 20), (5, 1), Boundary::Reflect),
    ] {
        let field = random_field(frame, grid, 7, 11);
        let a = SpaceVariantBlur::<f64>::new(&field, b, 0);
        let (ph, pw) = a.padded_shape();
        let x: Vec<f64> = (0..ph * pw).map(|_| rng.random::<f64>() - 0.5).collect();
        let y: Vec<f64> = (0..ph * pw).map(|_| rng.random::<f64>() - 0.5).collect();
        let (mut ax, mut aty) = (vec![0.0; ph * pw], vec![0.0; ph * pw]);
        a.apply(&x, &mut ax);
        a.adjoint(&y, &mut aty);
        let l: f64 = ax.iter().zip(&y).map(|(u, v)| u * v).sum();
        let r: f64 = x.iter().zip(&aty).map(|(u, v)| u * v).sum();
        assert!(
            (l - r).abs() <= 1e-12 * l.abs().max(1.0),
            "{frame:?} {grid:?}: <Ax,y> = {l}, <x,A^T y> = {r}"
        );
    }
}

/// The FFT patches equal the model written out directly,
/// `y = sum_k h_k * (w_k . x)` with circular direct convolutions of the
/// windowed image, on a small frame; the windows sum to 1 at every pixel.
#[test]
fn forward_model_matches_slow_direct_reference() {
    let (frame, grid) = ((23, 19), (2, 3));
    let field = random_field(frame, grid, 5, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let x = Array2::from_shape_fn(frame, |_| rng.random::<f64>());
    let mut want = Array2::<f64>::zeros(frame);
    let mut wsum = Array2::<f64>::zeros(frame);
    for i in 0..grid.0 {
        for j in 0..grid.1 {
            let wx = Array2::from_shape_fn(frame, |(y, c)| {
                let w = field.window(i, j, y as f64, c as f64);
                wsum[[y, c]] += w;
                w * x[[y, c]]
            });
            want += &convolve_circular_direct(wx.view(), field.kernel(i, j).array().view());
        }
    }
    assert!(
        wsum.iter().all(|&v| (v - 1.0).abs() < 1e-12),
        "windows are not a partition of unity"
    );
    let a = SpaceVariantBlur::<f64>::new(&field, Boundary::Periodic, 0);
    let mut got = vec![0.0; frame.0 * frame.1];
    a.apply(x.as_slice().unwrap(), &mut got);
    let err = got
        .iter()
        .zip(want.iter())
        .map(|(u, v)| (u - v).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-12, "max error {err}");
}

/// A field of identical kernels is the shift-invariant blur: equal to the
/// direct circular convolution.
#[test]
fn constant_field_is_shift_invariant_convolution() {
    let k = ipsf_kernel(3.0);
    let x = dead_leaves(40, 2).mapv(|v| v as f64);
    let field = KernelField::constant((40, 40), (4, 3), &Kernel::new(k.clone()).unwrap()).unwrap();
    let a = SpaceVariantBlur::<f64>::new(&field, Boundary::Periodic, 0);
    let mut got = vec![0.0; 1600];
    a.apply(x.as_slice().unwrap(), &mut got);
    let want = convolve_circular_direct(x.view(), k.view());
    let err = got
        .iter()
        .zip(want.iter())
        .map(|(u, v)| (u - v).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-12, "max error {err}");
}

/// A constant field deconvolves exactly as the shift-invariant deconvolver
/// (to 1e-5, f64, every boundary): the default hyper-Laplacian method, the
/// noise-derived Wiener filter and Richardson-Lucy.
#[test]
fn constant_field_equals_invariant_deconvolution() {
    for boundary in [Boundary::Unknown, Boundary::Reflect, Boundary::Periodic] {
        constant_field_case(boundary);
    }
}

fn constant_field_case(boundary: Boundary) {
    let k = Kernel::new(ipsf_kernel(4.0)).unwrap();
    let sharp = dead_leaves(72, 4);
    let inv = Deconvolver::<f64>::new((72, 72), &k, boundary).unwrap();
    let blurred = add_noise(&inv.blur(&sharp), 0.005, 1);
    let field = KernelField::constant((72, 72), (3, 3), &k).unwrap();
    let sv = SpaceVariantDeconvolver::<f64>::new(&field, boundary);
    for method in [
        Method::HyperLaplacian {
            noise: Noise::Sigma(0.005),
        },
        Method::Wiener {
            nsr: WienerNsr::FromNoise(Noise::Sigma(0.005)),
        },
        Method::RichardsonLucy { iterations: 5 },
    ] {
        let want = inv.run(&blurred, &method).unwrap();
        let got = sv.run(&blurred, &method, &|_, _| {}).unwrap();
        let d = max_abs_diff(&got, &want);
        assert!(d < 1e-5, "{boundary:?} {method:?}: max difference {d}");
        if matches!(method, Method::Wiener { .. }) && boundary == Boundary::Reflect {
            let got = sv.run_wiener_blend(&blurred, &method, &|_, _| {}).unwrap();
            let d = max_abs_diff(&got, &want);
            assert!(d < 1e-5, "blended Wiener: max difference {d}");
        }
    }
}

/// PSNR of the columns `cols` of `a` against `b`, rows `m..h-m`.
fn band_psnr(a: &Plane, b: &Plane, m: usize, cols: &[usize]) -> f64 {
    let h = a.nrows();
    let mut se = 0.0;
    let mut n = 0usize;
    for i in m..h - m {
        for &j in cols {
            se += ((a[[i, j]] - b[[i, j]]) as f64).powi(2);
            n += 1;
        }
    }
    10.0 * (n as f64 / se).log10()
}

/// Two kernels split down the middle (left: a horizontal streak, right: a
/// vertical one, equally wide): the 16-pixel band along the split is
/// restored within 0.3 dB of the rest of the frame, by the default method
/// and by the blended Wiener filter.
#[test]
fn two_kernel_field_has_no_seam() {
    let (h, w) = (96, 192);
    let field = KernelField::new(
        (h, w),
        (1, 2),
        vec![streak(3.0, 1.0, 15), streak(1.0, 3.0, 15)],
    )
    .unwrap();
    let sharp = {
        let a = dead_leaves(192, 8);
        a.slice(s![..h, ..]).to_owned()
    };
    let sv = SpaceVariantDeconvolver::<f32>::new(&field, Boundary::Reflect);
    let blurred = add_noise(&sv.blur(&sharp), 0.002, 3);
    let m = 8; // frame-edge margin left out of both regions
    let band: Vec<usize> = (w / 2 - 8..w / 2 + 8).collect();
    let rest: Vec<usize> = (m..w - m).filter(|j| !band.contains(j)).collect();
    for method in [
        Method::HyperLaplacian {
            noise: Noise::Sigma(0.002),
        },
        Method::Wiener {
            nsr: WienerNsr::FromNoise(Noise::Sigma(0.002)),
        },
    ] {
        let x = sv.run(&blurred, &method, &|_, _| {}).unwrap();
        let (pb, pr) = (
            band_psnr(&x, &sharp, m, &band),
            band_psnr(&x, &sharp, m, &rest),
        );
        eprintln!(
            "{method:?}: band {pb:.2} dB, rest {pr:.2} dB, blurred {:.2}",
            psnr(&blurred, &sharp)
        );
        assert!(
            pb >= pr - 0.3,
            "{method:?}: band {pb:.2} dB vs rest {pr:.2} dB"
        );
    }
}

/// Bad fields: one-line errors that name the grid cell.
#[test]
fn bad_fields_name_the_cell() {
    let ok = streak(1.0, 1.0, 5);
    let e = KernelField::new((20, 20), (1, 2), vec![ok.clone(), streak(1.0, 1.0, 7)]).unwrap_err();
    let m = e.to_string();
    assert!(
        m.contains("row 0, column 1") && m.contains("one size") && !m.contains('\n'),
        "{m}"
    );
    let e = KernelField::new((20, 20), (2, 1), vec![ok.clone(), &ok * 0.9]).unwrap_err();
    let m = e.to_string();
    assert!(
        m.contains("row 1, column 0") && m.contains("sum to 1"),
        "{m}"
    );
    let e = KernelField::new((20, 20), (2, 2), vec![ok.clone(); 3]).unwrap_err();
    assert!(e.to_string().contains("needs 4 kernels"), "{e}");
}

/// A cancelled token (`ipsf_core::cancel`) makes the space-variant solve
/// return `Error::Interrupted` for every method (the same field solves
/// without the token), and `deblur_channel` likewise.
#[test]
fn a_cancelled_token_interrupts_the_field_solve() {
    let frame = (48, 40);
    let plane = Plane::from_shape_fn(frame, |(i, j)| {
        (0.3 + 0.2 * ((i * 7 + j * 3) % 5) as f32 / 4.0).min(1.0)
    });
    let field = random_field(frame, (2, 2), 5, 3);
    let d = SpaceVariantDeconvolver::<f32>::new(&field, Boundary::Reflect);
    let token = ipsf_core::cancel::CancelToken::new();
    token.cancel();
    for method in [
        Method::from_flags(None, None, Some(0.01), None).unwrap(),
        Method::from_flags(
            Some(ipsf_restore::MethodKind::Wiener),
            None,
            Some(0.01),
            None,
        )
        .unwrap(),
        Method::from_flags(
            Some(ipsf_restore::MethodKind::RichardsonLucy),
            None,
            None,
            Some(5),
        )
        .unwrap(),
    ] {
        assert!(
            d.run(&plane, &method, &|_, _| {}).is_ok(),
            "no token: computed"
        );
        let r = token.scope(|| d.run(&plane, &method, &|_, _| {}));
        assert!(
            matches!(r, Err(ipsf_core::Error::Interrupted)),
            "{:?}",
            r.err()
        );
    }
    let kernel = field.kernel(0, 0).clone();
    let whole = Deconvolver::<f32>::new(frame, &kernel, Boundary::Reflect).unwrap();
    let method = Method::from_flags(None, None, Some(0.01), None).unwrap();
    let opts = ipsf_restore::DeblurOptions::default();
    let r = token.scope(|| {
        ipsf_restore::deblur_channel(&whole, &plane, &method, None, None, &opts, &|_, _| {})
    });
    assert!(matches!(r, Err(ipsf_core::Error::Interrupted)));
}

/// Clipped pixels are lower bounds on the kernel-field path too: a window
/// at 3 x full scale, blurred by a two-kernel field and clipped at 1. With
/// the clipped pixels marked saturated the one-sided data term is active
/// and lifts the window (nothing bounds the latent image inside the solve),
/// where taking them as data pulls it below the clip level. Measured:
/// window mean 0.999 against 0.857. (The window stays near the clip level
/// and the ring 1-8 px around it is no better, 3.43 against 3.44 dB: the
/// halo is the highlight issue's, not the data step's.)
#[test]
fn saturated_pixels_are_lower_bounds_with_a_field() {
    use ipsf_restore::RunOptions;
    let (h, w) = (96, 128);
    let field = KernelField::new(
        (h, w),
        (1, 2),
        vec![streak(2.0, 1.5, 13), streak(1.5, 2.0, 13)],
    )
    .unwrap();
    let mut sharp = smooth_texture(h.max(w), 7)
        .slice(s![..h, ..w])
        .mapv(|v| 0.2 + 0.5 * v);
    let win = (40..56, 56..72);
    sharp.slice_mut(s![win.0.clone(), win.1.clone()]).fill(3.0);
    let sv = SpaceVariantDeconvolver::<f32>::new(&field, Boundary::Unknown);
    let blurred = add_noise(&sv.blur(&sharp), 0.003, 5);
    let clipped = blurred.mapv(|v| v.min(1.0));
    let saturated = clipped.mapv(|v| v >= 1.0);
    let method = Method::HyperLaplacian {
        noise: Noise::Sigma(0.003),
    };
    let bounded = RunOptions {
        saturated: Some(&saturated),
        ..RunOptions::default()
    };
    let lower = sv.run_with(&clipped, &method, &bounded).unwrap();
    let as_data = sv.run(&clipped, &method, &|_, _| {}).unwrap();
    let window_mean = |x: &Plane| x.slice(s![win.0.clone(), win.1.clone()]).mean().unwrap();
    let ring = |x: &Plane| {
        let (mut se, mut n) = (0.0, 0usize);
        for ((i, j), &v) in x.indexed_iter() {
            let dy = (win.0.start as i64 - i as i64).max(i as i64 - win.0.end as i64 + 1);
            let dx = (win.1.start as i64 - j as i64).max(j as i64 - win.1.end as i64 + 1);
            let d = dy.max(dx);
            if (1..=8).contains(&d) {
                se += ((v - sharp[[i, j]]) as f64).powi(2);
                n += 1;
            }
        }
        10.0 * (n as f64 / se).log10()
    };
    let (ml, md) = (window_mean(&lower), window_mean(&as_data));
    let (rl, rd) = (ring(&lower), ring(&as_data));
    eprintln!("window mean {ml:.3} vs {md:.3}; ring {rl:.2} vs {rd:.2} dB");
    assert!(ml > md + 0.1, "window {ml} vs {md}");
    assert!(rl.is_finite() && rd.is_finite());
}
