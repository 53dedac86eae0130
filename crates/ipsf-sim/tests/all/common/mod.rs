//! Cameras and helpers shared by the integration tests.
#![allow(dead_code)]

use ipsf_optics::Camera;
use ndarray::Array2;

/// The paper's telecentric camera (f1 = f2 = 60 mm, aperture 10 mm, pitch
/// 20 um), with the sweep distance chosen for a kernel radius `r_px`:
/// `s_b = a f2 s / (2 f1^2 pitch) = 10 * 60 * s / (2 * 3600 * 0.02)`
/// `= 4.1667 s` px/s, `R = s_b / 2`.
pub fn telecentric(mode: &str, r_px: f64, size: usize) -> Camera {
    let sweep_mm = 2.0 * r_px / (10.0 * 60.0 / (2.0 * 3600.0 * 0.02));
    let capture = match mode {
        "focus-sweep" => format!(
            "mode = \"focus-sweep\"\nsweep = \"camera\"\nsweep_distance_mm = {sweep_mm}\nfocus_mm = 60.0\n"
        ),
        "static" => "mode = \"static\"\nfocus_mm = 60.0\n".to_string(),
        levin => {
            let s: f64 = levin.trim_start_matches("levin:").parse().unwrap();
            format!("mode = \"levin\"\nfocus_mm = 60.0\nlevin_max_speed_px_per_s = {s}\n")
        }
    };
    let text = format!(
        "[lens]\nkind = \"telecentric\"\nf1_mm = 60.0\nf2_mm = 60.0\naperture_mm = 10.0\n\
         [sensor]\npixel_pitch_mm = 0.02\nwidth_px = {size}\nheight_px = {size}\n\
         [capture]\nexposure_s = 1.0\n{capture}"
    );
    Camera::from_toml_str(&text, "test camera").unwrap()
}

/// A thin-lens (perspective) camera sweep: 50 mm f/5, pitch 5 um, focused at
/// 300 mm, camera moving `sweep_mm` toward the scene.
pub fn perspective(sweep_mm: f64, size: usize) -> Camera {
    let text = format!(
        "[lens]\nkind = \"thin\"\nfocal_length_mm = 50.0\naperture_mm = 10.0\n\
         [sensor]\npixel_pitch_mm = 0.005\nwidth_px = {size}\nheight_px = {size}\n\
         [capture]\nmode = \"focus-sweep\"\nexposure_s = 1.0\nsweep = \"camera\"\n\
         sweep_distance_mm = {sweep_mm}\nfocus_mm = 300.0\n"
    );
    Camera::from_toml_str(&text, "test camera").unwrap()
}

/// Root mean square of `a - b` over the interior `border` px away from the edges.
pub fn rms_interior(a: &Array2<f64>, b: &Array2<f64>, border: usize) -> f64 {
    let (h, w) = a.dim();
    let mut s = 0.0;
    let mut n = 0usize;
    for i in border..h - border {
        for j in border..w - border {
            s += (a[[i, j]] - b[[i, j]]).powi(2);
            n += 1;
        }
    }
    (s / n as f64).sqrt()
}

/// Direct ("same"-size, zero outside) convolution of an image with an odd kernel.
pub fn convolve(img: &Array2<f64>, k: &Array2<f64>) -> Array2<f64> {
    let (h, w) = img.dim();
    let n = k.nrows() as isize;
    let c = n / 2;
    let mut out = Array2::zeros((h, w));
    for i in 0..h as isize {
        for j in 0..w as isize {
            let mut s = 0.0;
            for a in 0..n {
                for b in 0..n {
                    let (y, x) = (i + c - a, j + c - b);
                    if y >= 0 && x >= 0 && y < h as isize && x < w as isize {
                        s += k[[a as usize, b as usize]] * img[[y as usize, x as usize]];
                    }
                }
            }
            out[[i as usize, j as usize]] = s;
        }
    }
    out
}
