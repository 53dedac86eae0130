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
use ipsf_restore::{Boundary, CgPolicy, Deconvolver, Kernel, Method, Noise};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let first: usize = a.get(1).map_or(300, |v| v.parse().unwrap());
    let steps: usize = a.get(2).map_or(100, |v| v.parse().unwrap());
    let tol: f64 = a.get(3).map_or(1e-7, |v| v.parse().unwrap());
    for c in edge_captures() {
        let (radius, y, truth, r) = (c.radius_px, &c.y, &c.truth, c.r);
        let k = Kernel::new(c.kernel).unwrap();
        let noise = Noise::Sigma(c.sigma);
        let hl = Method::HyperLaplacian { noise };
        let mut d = Deconvolver::<f32>::new(y.dim(), &k, Boundary::Unknown).unwrap();
        let t = std::time::Instant::now();
        let base = ring_psnr(&d.run(y, &hl).unwrap(), truth, r);
        let t0 = t.elapsed().as_secs_f64();
        d.cg = Some(CgPolicy {
            first_steps: first,
            steps,
            tolerance: tol,
        });
        let t = std::time::Instant::now();
        let conv = ring_psnr(&d.run(y, &hl).unwrap(), truth, r);
        let t1 = t.elapsed().as_secs_f64();
        println!(
            "R {radius}: default {:.2}/{:.2} ({t0:.2}s)  converged {:.2}/{:.2} ({t1:.2}s)",
            base.0, base.1, conv.0, conv.1
        );
    }
}
