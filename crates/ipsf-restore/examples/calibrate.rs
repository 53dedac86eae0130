//! Calibration of the sparse prior's weight `lambda = c / sigma^2` and a
//! comparison with the best constant-NSR Wiener filter, on synthetic
//! focus-sweep captures (image * static IPSF + Gaussian noise).
//!
//! `cargo run --release -p ipsf-restore --example calibrate [ALPHA ...]`
//! prints PSNR (dB) per method, image, sigma and `c` (for each `alpha`,
//! default 2/3; `lambda = c sigma^-1.25`).

#[path = "../tests/all/common/mod.rs"]
mod common;

use common::*;
use ipsf_restore::{Boundary, Deconvolver, Kernel, Nsr, RunOptions, Solver, SparseParams};

fn main() {
    let n = 160;
    let kernel = ipsf_kernel(8.0);
    let r = kernel.nrows() / 2;
    let images: Vec<(&str, ipsf_core::Plane)> = vec![
        ("dead-leaves", dead_leaves(n + 2 * r, 1)),
        ("text", text_like(n + 2 * r, 2)),
        ("star", siemens_star(n + 2 * r, 24)),
    ];
    let cs = [4.0, 8.0, 16.0];
    let alphas: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let alphas = if alphas.is_empty() {
        vec![2.0 / 3.0]
    } else {
        alphas
    };
    for &sigma in &[0.005, 0.01, 0.02] {
        for (name, sharp) in &images {
            let truth = crop(sharp, r);
            let y = add_noise(&convolve_valid(sharp, &kernel), sigma, 7);
            let k = Kernel::new(kernel.clone()).unwrap();
            let d = Deconvolver::<f32>::new(y.dim(), &k, Boundary::Reflect).unwrap();
            let best_w = (0..40)
                .map(|e| 10f64.powf(-6.0 + 0.15 * e as f64))
                .map(|nsr| psnr(&d.wiener(&y, Nsr::Constant(nsr)), &truth))
                .fold(f64::MIN, f64::max);
            let l1 = ipsf_restore::laplacian_nsr_from_sigma(&y, &k, sigma);
            let wg = psnr(&d.wiener(&y, Nsr::Laplacian(l1)), &truth);
            let mut line = format!(
                "sigma {sigma:.3} {name:12} wiener-best {best_w:6.2} wiener-gradient {wg:6.2} |"
            );
            for &alpha in &alphas {
                for &c in &cs {
                    let mut p = SparseParams::for_noise(alpha, sigma);
                    p.lambda = c * sigma.powf(-1.25);
                    let x = d.solve(&y, &Solver::Sparse(p), &RunOptions::default());
                    line += &format!(" a{alpha:.2} c{c}: {:6.2}", psnr(&x, &truth));
                }
            }
            println!("{line}");
        }
    }
}
