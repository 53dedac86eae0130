//! Writes a 12-megapixel (4000 x 3000) synthetic shot of a 1100 x 825 cell
//! target at 2.7 px per cell (55 % of the frame), for timing `ipsf
//! calibrate` with a 41 x 41 kernel (docs/PERFORMANCE.md):
//!
//! ```text
//! cargo run --release -p ipsf-calib --example bench_calibrate -- OUTDIR
//! /usr/bin/time -v target/release/ipsf calibrate OUTDIR/shot.png --target OUTDIR/target.png --out OUTDIR/k.npy
//! ```
//!
//! The shot is rendered through the library's own target rendering and
//! FFT blur (this is a timing input, not a test of accuracy): a Gaussian
//! kernel of sigma 2 px, a rotation of 2 degrees, 16-bit linear.

use ipsf_calib::{Homography, PixelRect, Target, blur_valid, render};
use ipsf_core::Image;
use ipsf_core::io::{SampleFormat, WriteOptions, write_image};
use ndarray::Array2;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .ok_or("usage: bench_calibrate OUTDIR")?;
    let out = std::path::Path::new(&out);
    std::fs::create_dir_all(out)?;
    let (wc, hc) = (1100, 825);
    let target = Target::generate(wc, hc, 1)?;
    let _ = write_image(
        out.join("target.png"),
        &target.to_image(),
        &WriteOptions::with_sample_format(SampleFormat::U8),
    )?;
    let (w, h) = (4000usize, 3000usize);
    let s = 2.7;
    let (sn, cs) = 2f64.to_radians().sin_cos();
    let (uc, vc) = (0.5 * (wc as f64 - 1.0), 0.5 * (hc as f64 - 1.0));
    let (cx, cy) = (0.5 * w as f64, 0.5 * h as f64);
    // x = c + s R (u - uc): as a homography.
    let hom = Homography([
        s * cs,
        s * sn,
        cx - s * (cs * uc + sn * vc),
        -s * sn,
        s * cs,
        cy - s * (-sn * uc + cs * vc),
        0.0,
        0.0,
        1.0,
    ]);
    let n = 13;
    let c = n / 2;
    let inv = hom.inverse().ok_or("singular")?;
    let sharp = render(
        &target.cells,
        &inv,
        PixelRect {
            x0: 0,
            y0: 0,
            width: w + 2 * c,
            height: h + 2 * c,
        },
        4,
        0.4,
    );
    let mut k = Array2::from_shape_fn((n, n), |(i, j)| {
        let (y, x) = (i as f64 - c as f64, j as f64 - c as f64);
        (-(x * x + y * y) / 8.0).exp()
    });
    let sum = k.sum();
    k.mapv_inplace(|v| v / sum);
    let z = blur_valid(&sharp, &k);
    // Shift by c: `sharp` started c px before the frame's origin.
    let shot = z.mapv(|v| (0.03 + 0.8 * v) as f32);
    let _ = write_image(
        out.join("shot.png"),
        &Image::gray(shot),
        &WriteOptions::with_sample_format(SampleFormat::U16),
    )?;
    eprintln!(
        "wrote {}/shot.png ({w} x {h}) and target.png",
        out.display()
    );
    Ok(())
}
