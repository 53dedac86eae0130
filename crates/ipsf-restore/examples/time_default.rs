//! `time_default [N] [R] [SIGMA]`: times the default method (hyper-Laplacian
//! prior, the library's default boundary) on one N x N grey plane (default
//! 2048, R = 8 px, sigma = 0.01): a seeded dead-leaves-like scene blurred by
//! the static IPSF of radius R plus Gaussian noise. Best of 3 runs of
//! `Deconvolver::run` (planning excluded, as every run after the first
//! reuses it). Prints `boundary B`, `default S`.
use ipsf_core::Plane;
use ipsf_restore::{Boundary, Deconvolver, Kernel, Method, Noise};
use ndarray::Array2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The static IPSF `k(r) = (1/(pi R)) (1/r - 1/R)`, 8 x 8 midpoint
/// supersampling per pixel (timing only), sum 1.
fn ipsf(radius: f64) -> Kernel {
    let half = (radius + 0.5).ceil() as usize;
    let n = 2 * half + 1;
    let s = 8;
    let k = Array2::from_shape_fn((n, n), |(i, j)| {
        let mut acc = 0.0;
        for a in 0..s {
            for b in 0..s {
                let y = i as f64 - half as f64 - 0.5 + (a as f64 + 0.5) / s as f64;
                let x = j as f64 - half as f64 - 0.5 + (b as f64 + 0.5) / s as f64;
                let r = (x * x + y * y).sqrt();
                if r < radius {
                    acc += 1.0 / r - 1.0 / radius;
                }
            }
        }
        acc
    });
    let sum = k.sum();
    Kernel::new(k / sum).expect("kernel")
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).map_or(2048, |v| v.parse().expect("N"));
    let radius: f64 = a.get(2).map_or(8.0, |v| v.parse().expect("R"));
    let sigma: f64 = a.get(3).map_or(0.01, |v| v.parse().expect("SIGMA"));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut sharp = Plane::from_elem((n, n), 0.5);
    for _ in 0..n * n / 200 {
        let (cy, cx) = (
            rng.random::<f64>() * n as f64,
            rng.random::<f64>() * n as f64,
        );
        let r = 2.0 + rng.random::<f64>().powi(3) * n as f64 / 10.0;
        let g = 0.1 + 0.8 * rng.random::<f32>();
        let (y0, y1) = ((cy - r).max(0.0) as usize, ((cy + r) as usize + 1).min(n));
        let (x0, x1) = ((cx - r).max(0.0) as usize, ((cx + r) as usize + 1).min(n));
        for i in y0..y1 {
            for j in x0..x1 {
                if (i as f64 - cy).powi(2) + (j as f64 - cx).powi(2) < r * r {
                    sharp[[i, j]] = g;
                }
            }
        }
    }
    let k = ipsf(radius);
    let boundary = Boundary::default();
    let d = Deconvolver::<f32>::new((n, n), &k, boundary).expect("plan");
    let noise = Normal::new(0.0, sigma).expect("sigma");
    let y = d.blur(&sharp).mapv(|v| v + noise.sample(&mut rng) as f32);
    let method = Method::HyperLaplacian {
        noise: Noise::Sigma(sigma),
    };
    std::hint::black_box(d.run(&y, &method).expect("run"));
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = std::time::Instant::now();
        std::hint::black_box(d.run(&y, &method).expect("run"));
        best = best.min(t.elapsed().as_secs_f64());
    }
    println!("boundary {boundary:?}");
    println!("default {best:.4}");
}
