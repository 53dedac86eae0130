//! A simulated "real" camera for the worked example of `examples/real/`:
//! its blur is not the model IPSF (edge-bright discs, a pupil tilt, 0.5 px
//! Gaussian softening, decentred), it is lit unevenly with stray light, has
//! Poisson-Gaussian noise and stores sRGB 8-bit PNG files.
//!
//! ```text
//! cargo run --release -p ipsf-calib --example real_camera -- TARGET.png OUTDIR
//! ```
//!
//! Writes `OUTDIR/shot.png` (the camera's photograph of the target),
//! `OUTDIR/photo.png` (a photograph of a dead-leaves scene, sRGB 8-bit),
//! `OUTDIR/sharp.png` (that scene without blur, sRGB 8-bit, for the
//! metrics) and `OUTDIR/true_kernel.npy` (the camera's kernel).

#[path = "../tests/common/mod.rs"]
mod camera;

use camera::{Aberration, Capture, View};
use ipsf_calib::Target;
use ipsf_core::io::{SampleFormat, WriteOptions, read_image, write_image, write_kernel_npy};
use ipsf_core::{Image, Limits};

/// The camera's kernel parameters (R = 5 px, F = 0.3).
const CAMERA: Aberration = Aberration {
    radius_px: 5.0,
    focus_offset: 0.3,
    spherical: 0.8,
    tilt: (0.35, -0.2),
    soft_sigma_px: 0.5,
    decentre_px: (0.6, -0.35),
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 3 {
        eprintln!("usage: real_camera TARGET.png OUTDIR");
        std::process::exit(2);
    }
    let img = read_image(&args[1], &Limits::default())?;
    let target = Target::from_image(&img, &args[1])?;
    let out = std::path::Path::new(&args[2]);
    std::fs::create_dir_all(out)?;
    let n = 31;
    let k = CAMERA.kernel(n, (0.0, 0.0));
    write_kernel_npy(out.join("true_kernel.npy"), &k)?;
    let (wc, hc) = (
        target.layout.width_cells as f64,
        target.layout.height_cells as f64,
    );
    // 2 px per cell, rotated 3 degrees, a little perspective, filling about
    // 65 % of the frame.
    let px_per_cell = 2.0;
    let (w, h) = (
        (wc * px_per_cell / 0.8) as usize,
        (hc * px_per_cell / 0.8) as usize,
    );
    let view = View {
        px_per_cell,
        rot_deg: 3.0,
        centre: (0.5 * w as f64 + 1.3, 0.5 * h as f64 - 2.4),
        persp: (2.5e-4 * 150.0 / wc, -1.5e-4 * 150.0 / wc),
        target_centre: (0.5 * (wc - 1.0), 0.5 * (hc - 1.0)),
    };
    let u8 = WriteOptions::with_sample_format(SampleFormat::U8);
    let scene = camera::render_scene(&target, &view, w, h, n / 2, 0.35);
    let z = camera::convolve_valid(&scene, &k);
    let cap = Capture {
        full_well_e: 6000.0,
        read_sigma: 0.002,
        bits: 8,
        srgb: true,
        overexpose: 1.0,
        seed: 21,
    };
    let _ = write_image(
        out.join("shot.png"),
        &Image::gray(camera::expose(&z, &cap)),
        &u8,
    )?;
    // A photograph: dead leaves, blurred by the same kernel, noise, sRGB 8-bit.
    let (ph, pw) = (384, 384);
    let m = n / 2;
    let leaves = camera::leaves(ph + 2 * m, pw + 2 * m, 900, 7);
    let blurred = camera::convolve_valid(&leaves, &k);
    let flat = Capture {
        full_well_e: 20000.0,
        read_sigma: 0.002,
        bits: 8,
        srgb: true,
        overexpose: 1.0,
        seed: 8,
    };
    let photo = camera::expose_flat(&blurred, &flat);
    let _ = write_image(out.join("photo.png"), &Image::gray(photo), &u8)?;
    let sharp = leaves
        .slice(ndarray::s![m..m + ph, m..m + pw])
        .mapv(|v| ((camera::srgb_encode(v) * 255.0).round() / 255.0) as f32);
    let _ = write_image(out.join("sharp.png"), &Image::gray(sharp), &u8)?;
    eprintln!(
        "wrote {}/shot.png ({w} x {h}), photo.png, sharp.png, true_kernel.npy",
        out.display()
    );
    Ok(())
}
