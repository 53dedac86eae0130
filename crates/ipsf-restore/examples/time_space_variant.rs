//! `time_space_variant [SIZE] [GRID]`: times the default method (hyper-
//! Laplacian, sigma 0.005) on a SIZE x SIZE synthetic image (default 2048)
//! with one 31 x 31 Gaussian kernel against the space-variant deconvolver
//! with a GRID x GRID field (default 8) of 31 x 31 Gaussians whose width
//! grows away from the centre, side by side in one run, each once, planning
//! included (wall seconds; run under `/usr/bin/time -v` for CPU time).
//! Prints `single S`, `field S` and `ratio R`.
use ipsf_core::Plane;
use ipsf_restore::{
    Boundary, Deconvolver, Kernel, KernelField, Method, Noise, SpaceVariantDeconvolver,
};
use ndarray::Array2;

fn gaussian(s: f64, n: usize) -> Array2<f64> {
    let c = (n / 2) as f64;
    let k = Array2::from_shape_fn((n, n), |(i, j)| {
        let (y, x) = (i as f64 - c, j as f64 - c);
        (-(x * x + y * y) / (2.0 * s * s)).exp()
    });
    let t = k.sum();
    k / t
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).map_or(2048, |s| s.parse().expect("SIZE"));
    let g: usize = a.get(2).map_or(8, |s| s.parse().expect("GRID"));
    // A deterministic texture: sum of incommensurate sinusoids and steps.
    let img = Plane::from_shape_fn((n, n), |(i, j)| {
        let (y, x) = (i as f32, j as f32);
        let v = 0.5
            + 0.2 * (0.031 * x).sin() * (0.017 * y).cos()
            + 0.15 * ((x * 0.0071 + y * 0.013).floor() % 2.0);
        v.clamp(0.0, 1.0)
    });
    let method = Method::HyperLaplacian {
        noise: Noise::Sigma(0.005),
    };
    let centre = Kernel::new(gaussian(3.0, 31)).expect("kernel");
    let t = std::time::Instant::now();
    let d = Deconvolver::<f32>::new((n, n), &centre, Boundary::Reflect).expect("plan");
    std::hint::black_box(d.run(&img, &method).expect("run"));
    let single = t.elapsed().as_secs_f64();
    println!("single {single:.3}");
    let field = KernelField::from_fn((n, n), (g, g), |y, x| {
        let r = ((y - n as f64 / 2.0).powi(2) + (x - n as f64 / 2.0).powi(2)).sqrt() / n as f64;
        Ok(gaussian(3.0 + 3.0 * r, 31))
    })
    .expect("field");
    let t = std::time::Instant::now();
    let sv = SpaceVariantDeconvolver::<f32>::new(&field, Boundary::Reflect);
    std::hint::black_box(sv.run(&img, &method, &|_, _| {}).expect("run"));
    let fieldt = t.elapsed().as_secs_f64();
    println!("field {fieldt:.3}");
    println!("ratio {:.2}", fieldt / single);
}
