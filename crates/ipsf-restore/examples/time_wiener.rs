//! `time_wiener IN.npy K.npy NSR`: times the library's Wiener deconvolution
//! (mirror + fade boundaries included, file I/O excluded; best of 3) and one
//! bare forward + inverse real 2-D FFT of the padded size. Prints
//! `padded H W`, `wiener S`, `fft_pair S`.
use ipsf_core::Limits;
use ipsf_core::io::{read_image, read_kernel};
use ipsf_restore::{Boundary, Deconvolver, Kernel, Nsr, Solver, time_fft_pair};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let img = read_image(&a[1], &Limits::default()).expect("image");
    let k = Kernel::new(read_kernel(&a[2], &Limits::default()).expect("kernel")).expect("kernel");
    let nsr: f64 = a[3].parse().expect("nsr");
    let d = Deconvolver::<f32>::new(img.dim(), &k, Boundary::Reflect).expect("plan");
    let (ph, pw) = d.padded_shape(&Solver::Wiener(Nsr::Constant(nsr)));
    println!("padded {ph} {pw}");
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = std::time::Instant::now();
        for p in img.planes() {
            std::hint::black_box(d.wiener(p, Nsr::Constant(nsr)));
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    println!("wiener {best:.4}");
    let f = time_fft_pair(ph, pw, 3) * img.channels() as f64;
    println!("fft_pair {f:.4}");
}
