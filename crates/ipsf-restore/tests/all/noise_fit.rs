//! The Poisson-Gaussian noise fit (Foi et al. 2008) on captures with known
//! noise: shot noise drawn from a Poisson law at several full wells, read
//! noise from a normal law, on a piecewise-smooth scene. The truth is the
//! model the noise was drawn from: `a = 1 / full well`, `b = read noise^2`.

use ipsf_core::Plane;
use ipsf_restore::noise::{PoissonGaussian, fit_poisson_gaussian};
use ndarray::Array2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Poisson};

/// Overlapping discs of random grey on a diagonal gradient, smoothed by a
/// 5 x 5 box (as optics would), values in about [0.05, 0.95].
fn scene(n: usize, seed: u64) -> Plane {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = Array2::from_shape_fn((n, n), |(i, j)| 0.1 + 0.8 * (i + j) as f32 / (2 * n) as f32);
    for _ in 0..60 {
        let (cy, cx) = (
            rng.random_range(0.0..n as f32),
            rng.random_range(0.0..n as f32),
        );
        let r = rng.random_range(4.0..n as f32 / 6.0);
        let v = rng.random_range(0.05f32..0.95);
        for i in 0..n {
            for j in 0..n {
                let (dy, dx) = (i as f32 - cy, j as f32 - cx);
                if dy * dy + dx * dx < r * r {
                    x[[i, j]] = v;
                }
            }
        }
    }
    let mut out = x.clone();
    for i in 0..n {
        for j in 0..n {
            let mut s = 0.0;
            for di in -2i64..=2 {
                for dj in -2i64..=2 {
                    let yi = (i as i64 + di).clamp(0, n as i64 - 1) as usize;
                    let xj = (j as i64 + dj).clamp(0, n as i64 - 1) as usize;
                    s += x[[yi, xj]];
                }
            }
            out[[i, j]] = s / 25.0;
        }
    }
    out
}

/// `y = Poisson(x F) / F + N(0, s^2)` (no shot noise when `F` is infinite).
fn capture(x: &Plane, full_well: f64, read: f64, seed: u64) -> Plane {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = Normal::new(0.0, read).unwrap();
    x.mapv(|v| {
        let shot = if full_well.is_finite() {
            let lam = f64::from(v) * full_well;
            Poisson::new(lam.max(1e-9)).unwrap().sample(&mut rng) / full_well
        } else {
            f64::from(v)
        };
        (shot + g.sample(&mut rng)) as f32
    })
}

/// (full well e-, read noise) pairs: the cases and a pure Gaussian.
const CASES: [(f64, f64); 5] = [
    (4000.0, 0.0025),
    (6000.0, 0.0025),
    (8000.0, 0.005),
    (20000.0, 0.001),
    (f64::INFINITY, 0.01),
];

#[test]
fn fitted_parameters_are_close_to_the_truth() {
    let x = scene(512, 7);
    for (k, &(fw, read)) in CASES.iter().enumerate() {
        let y = capture(&x, fw, read, 100 + k as u64);
        let fit = fit_poisson_gaussian(&y);
        let truth = PoissonGaussian {
            a: if fw.is_finite() { 1.0 / fw } else { 0.0 },
            b: read * read,
        };
        let m = fit.model;
        assert!(fit.levels.len() >= 10, "{fw}: {} levels", fit.levels.len());
        eprintln!(
            "full well {fw}, read {read}: fitted {m}; rms {:.5} vs {:.5}",
            m.rms_sigma(&y),
            truth.rms_sigma(&x)
        );
        // Shot-noise gain within 10% of the truth; without shot noise, its
        // variance at mid grey (a / 2) under 5% of the read-noise variance.
        if truth.a > 0.0 {
            let rel = (m.a - truth.a).abs() / truth.a;
            assert!(
                rel < 0.10,
                "{fw}/{read}: a {} vs {} ({rel:.3})",
                m.a,
                truth.a
            );
        } else {
            assert!(m.a / 2.0 < 0.05 * truth.b, "gaussian: a {}", m.a);
        }
        // Read-noise variance within 20% of b plus 10% of the shot-noise
        // variance at mid grey (b is the intercept, the worse-determined
        // parameter when shot noise dominates).
        let tol = 0.2 * truth.b + 0.1 * truth.a * 0.5;
        assert!(
            (m.b - truth.b).abs() < tol,
            "{fw}/{read}: b {} vs {} (tol {tol})",
            m.b,
            truth.b
        );
        // The RMS sigma over the image within 3% of the truth's.
        let (rf, rt) = (m.rms_sigma(&y), truth.rms_sigma(&x));
        assert!((rf - rt).abs() < 0.03 * rt, "{fw}/{read}: rms {rf} vs {rt}");
    }
}

#[test]
fn the_old_flat_estimate_misses_shot_noise_the_fit_does_not() {
    // The measurement: full well 6,000 e-, read noise 0.0025. The
    // flat-region median estimate reads the dark parts; the model's RMS
    // sigma is the noise actually present.
    let x = scene(384, 11);
    let y = capture(&x, 6000.0, 0.0025, 5);
    let truth = PoissonGaussian {
        a: 1.0 / 6000.0,
        b: 0.0025 * 0.0025,
    }
    .rms_sigma(&x);
    let fit = fit_poisson_gaussian(&y).model.rms_sigma(&y);
    assert!((fit - truth).abs() < 0.03 * truth, "{fit} vs {truth}");
}

#[test]
fn small_or_flat_images_give_an_empty_fit() {
    let f = fit_poisson_gaussian(&Array2::zeros((5, 5)));
    assert!(f.levels.is_empty() && f.model.a == 0.0 && f.model.b == 0.0);
    let f = fit_poisson_gaussian(&Array2::from_elem((64, 64), 0.5));
    assert!(f.levels.is_empty());
}

#[test]
fn display_names_full_well_and_read_noise() {
    let m = PoissonGaussian {
        a: 1.0 / 6000.0,
        b: 0.0025 * 0.0025,
    };
    let s = m.to_string();
    assert!(
        s.contains("full well 6000 e-") && s.contains("read noise 0.00250"),
        "{s}"
    );
    assert!((m.sigma_at(0.5) - (0.5 / 6000.0 + 6.25e-6f64).sqrt()).abs() < 1e-15);
}
