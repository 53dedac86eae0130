//! `edge_ring [FIRST] [STEPS] [TOL]`: the outer ring and the interior (PSNR,
//! dB) of the default method with unknown boundaries on the four captures of
//! the test `unknown_boundaries_keep_the_frame_edge` (320 x 320, R 8 to 14,
//! content beyond the frame), as the library runs it and with the masked
//! normal equations of every x-step solved by conjugate gradients to
//! convergence (FIRST steps in the first x-step, STEPS in each later one,
//! relative residual TOL; defaults 300, 100, 1e-7). The converged solve is
//! the model's own optimum, so its ring is what any solver of that model
//! reaches.
#[path = "../tests/all/common/mod.rs"]
mod common;
use common::*;
use ipsf_core::Plane;
use ipsf_restore::{Boundary, CgPolicy, Deconvolver, Kernel, Method, Noise};

fn ring_psnr(x: &Plane, truth: &Plane, b: usize) -> (f64, f64) {
    let (h, w) = x.dim();
    let (mut se_ring, mut n_ring, mut se_in, mut n_in) = (0.0, 0usize, 0.0, 0usize);
    for ((i, j), &v) in x.indexed_iter() {
        let e = (v as f64 - truth[[i, j]] as f64).powi(2);
        if i < b || j < b || i >= h - b || j >= w - b {
            se_ring += e;
            n_ring += 1;
        } else {
            se_in += e;
            n_in += 1;
        }
    }
    let p = |se: f64, n: usize| 10.0 * (n as f64 / se).log10();
    (p(se_ring, n_ring), p(se_in, n_in))
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let first: usize = a.get(1).map_or(300, |v| v.parse().unwrap());
    let steps: usize = a.get(2).map_or(100, |v| v.parse().unwrap());
    let tol: f64 = a.get(3).map_or(1e-7, |v| v.parse().unwrap());
    let cases = [
        (8.0, 0.002, 0u64),
        (10.0, 0.005, 1),
        (12.0, 0.01, 2),
        (14.0, 0.002, 3),
    ];
    let n = 320;
    for (radius, sigma, seed) in cases {
        let k = ipsf_kernel(radius);
        let r = k.nrows() / 2;
        let sharp = if seed % 2 == 0 {
            smooth_texture(n + 2 * r, 100 + seed)
        } else {
            dead_leaves(n + 2 * r, 100 + seed)
        };
        let truth = crop(&sharp, r);
        let y = add_noise(&convolve_valid(&sharp, &k), sigma, 200 + seed);
        let k = Kernel::new(k).unwrap();
        let noise = Noise::Sigma(sigma);
        let hl = Method::HyperLaplacian { noise };
        let mut d = Deconvolver::<f32>::new(y.dim(), &k, Boundary::Unknown).unwrap();
        let t = std::time::Instant::now();
        let base = ring_psnr(&d.run(&y, &hl).unwrap(), &truth, r);
        let t0 = t.elapsed().as_secs_f64();
        d.cg = Some(CgPolicy {
            first_steps: first,
            steps,
            tolerance: tol,
        });
        let t = std::time::Instant::now();
        let conv = ring_psnr(&d.run(&y, &hl).unwrap(), &truth, r);
        let t1 = t.elapsed().as_secs_f64();
        println!(
            "R {radius}: default {:.2}/{:.2} ({t0:.2}s)  converged {:.2}/{:.2} ({t1:.2}s)",
            base.0, base.1, conv.0, conv.1
        );
    }
}
