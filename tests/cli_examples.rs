//! The README's worked examples, run as written: `examples/real/run.sh`
//! (target -> the simulated camera's shot -> calibrate -> deblur ->
//! metrics).

use std::path::{Path, PathBuf};
use std::process::Command;

use ipsf::core::io::read_image;
use ipsf::core::{Limits, Plane};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The ipsf-calib example `real_camera`, built beside the test binaries
/// (`cargo test --workspace` builds every example); built here when absent.
fn real_camera() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().unwrap().parent().unwrap();
    let path = profile_dir.join("examples").join("real_camera");
    if !path.exists() {
        let status = Command::new(env!("CARGO"))
            .args([
                "build",
                "--quiet",
                "-p",
                "ipsf-calib",
                "--example",
                "real_camera",
            ])
            .current_dir(repo())
            .status()
            .unwrap();
        assert!(status.success(), "building the real_camera example");
    }
    let dev = repo().join("target/debug/examples/real_camera");
    if path.exists() { path } else { dev }
}

/// PSNR (dB, data range 1) of `test` against `reference`, both `20` px in
/// from the border, at the best whole-pixel shift of `test` within +-2 px.
/// A calibrated kernel's centre is the registered target's position, which
/// the shot fixes only up to a translation (a kernel and a registration
/// that differ by one pixel explain the shot equally well), so a deblurred
/// photograph may sit a pixel off the scene.
fn aligned_psnr(reference: &Plane, test: &Plane) -> (f64, (i64, i64)) {
    let (h, w) = reference.dim();
    let m = 20i64;
    let mut best = (f64::NEG_INFINITY, (0, 0));
    for dy in -2i64..=2 {
        for dx in -2i64..=2 {
            let mut se = 0.0;
            let mut n = 0usize;
            for i in m..h as i64 - m {
                for j in m..w as i64 - m {
                    let d = f64::from(test[[(i + dy) as usize, (j + dx) as usize]])
                        - f64::from(reference[[i as usize, j as usize]]);
                    se += d * d;
                    n += 1;
                }
            }
            let p = -10.0 * (se / n as f64).log10();
            if p > best.0 {
                best = (p, (dy, dx));
            }
        }
    }
    best
}

/// Reads one channel of an image file.
fn plane(path: &Path) -> Plane {
    read_image(path, &Limits::default()).unwrap().planes()[0].clone()
}

/// `sh examples/real/run.sh OUT` as the README gives it: every step exits
/// 0, the calibration report is one JSON object, and the calibrated kernel
/// deblurs the camera's photograph at least 0.5 dB better than the ideal
/// model kernel and within 0.7 dB of the camera's true kernel (the
/// README's claims), each compared at its best whole-pixel alignment
/// ([`aligned_psnr`], on the sRGB 8-bit files). Measured: calibrated 31.24
/// dB, ideal 29.01 dB, true 31.21 dB; the calibrated result sits one pixel
/// off the scene on both axes (at no shift it is at 25.14 dB).
#[test]
fn real_camera_worked_example_runs_as_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("real");
    let run = Command::new("sh")
        .arg("examples/real/run.sh")
        .arg(&out)
        .env("IPSF", env!("CARGO_BIN_EXE_ipsf"))
        .env("REAL_CAMERA", real_camera())
        .current_dir(repo())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "run.sh failed: {stderr}\n{stdout}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("calibration.json")).unwrap()).unwrap();
    assert!(report["l1_from_model"].is_number(), "{report}");
    for f in [
        "calibrated.npy",
        "calibrated.png",
        "ideal.npy",
        "deblurred_calibrated.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let sharp = plane(&out.join("sharp.png"));
    let psnr = |k: &str| aligned_psnr(&sharp, &plane(&out.join(format!("deblurred_{k}.png"))));
    let ((cal, shift), (ideal, _), (truth, _)) =
        (psnr("calibrated"), psnr("ideal"), psnr("true_kernel"));
    eprintln!("calibrated result shifted by {shift:?} px");
    eprintln!("calibrated {cal:.2} dB, ideal {ideal:.2} dB, true {truth:.2} dB");
    assert!(
        cal >= ideal + 0.5,
        "calibrated {cal:.2} vs ideal {ideal:.2} dB"
    );
    assert!(
        cal >= truth - 0.7,
        "calibrated {cal:.2} vs true {truth:.2} dB"
    );
}
