//! Times the Poisson-Gaussian noise fit on a 12-megapixel frame.
//!
//! `cargo run --release -p ipsf-restore --example bench_noise_fit [WIDTH HEIGHT]`
//! (default 4000 x 3000). The frame is a smooth ramp with discs plus
//! Poisson-Gaussian noise (full well 6000 e-, read noise 0.0025); prints the
//! wall time of each of five fits and the fitted model.

use std::time::Instant;

use ipsf_restore::noise::fit_poisson_gaussian;
use ndarray::Array2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (w, h) = (
        args.first().copied().unwrap_or(4000),
        args.get(1).copied().unwrap_or(3000),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let n = Normal::new(0.0, 1.0).unwrap();
    // Shot noise by its normal approximation (var y / F), read noise added.
    let (fw, read) = (6000.0f64, 0.0025f64);
    let y = Array2::from_shape_fn((h, w), |(i, j)| {
        let (cx, cy) = ((j % 500) as f64 - 250.0, (i % 500) as f64 - 250.0);
        let x = if cx * cx + cy * cy < 150.0 * 150.0 {
            0.8
        } else {
            0.1 + 0.6 * (i + j) as f64 / (h + w) as f64
        };
        (x + (x / fw + read * read).sqrt() * n.sample(&mut rng)) as f32
    });
    println!("{w} x {h} = {:.1} MP", (w * h) as f64 / 1e6);
    for _ in 0..5 {
        let t = Instant::now();
        let fit = fit_poisson_gaussian(&y);
        println!(
            "fit {:.3} s: {} ({} levels)",
            t.elapsed().as_secs_f64(),
            fit.model,
            fit.levels.len()
        );
    }
}
