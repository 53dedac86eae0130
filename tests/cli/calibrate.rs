//! `ipsf target` and `ipsf calibrate` from the command line: determinism of
//! the target, a calibration on a simulated shot (checked against the
//! simulated camera's own kernel), the bad-input cases (one-line errors,
//! exit 1 or 2, nothing written), and the README's worked example
//! `examples/real/run.sh` (target -> the simulated camera's shot ->
//! calibrate -> deblur -> metrics), run as written.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::camera::{Aberration, Capture, View};
use assert_cmd::Command;
use ipsf::calib::Target;
use ipsf::core::io::{SampleFormat, WriteOptions, read_image, read_kernel, write_image};
use ipsf::core::{Image, Limits, Plane};

fn ipsf(args: &[&str]) -> Output {
    Command::cargo_bin("ipsf")
        .unwrap()
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a one-line error with `code` containing `needle`.
fn fails(o: &Output, code: i32, needle: &str) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "not one line: {e}");
    assert!(e.contains(needle), "'{needle}' not in: {e}");
}

const ABERRATION: Aberration = Aberration {
    radius_px: 4.5,
    focus_offset: 0.25,
    spherical: 0.7,
    tilt: (0.3, -0.2),
    soft_sigma_px: 0.5,
    decentre_px: (0.4, -0.3),
};

/// A shot of `target` at `px_per_cell` in a `w x h` frame, 8-bit sRGB PNG.
fn shot(target: &Target, px_per_cell: f64, frame: (usize, usize), path: &Path) {
    let (w, h) = frame;
    let (wc, hc) = (
        target.layout.width_cells as f64,
        target.layout.height_cells as f64,
    );
    let view = View {
        px_per_cell,
        rot_deg: 2.0,
        centre: (0.5 * w as f64 + 0.3, 0.5 * h as f64 - 0.2),
        persp: (1e-4, -1e-4),
        target_centre: (0.5 * (wc - 1.0), 0.5 * (hc - 1.0)),
    };
    let n = 25;
    let scene = crate::camera::render_scene(target, &view, w, h, n / 2, 0.6);
    let z = crate::camera::convolve_valid(&scene, &ABERRATION.kernel(n, (0.0, 0.0)));
    let cap = Capture {
        full_well_e: 8000.0,
        read_sigma: 0.002,
        bits: 8,
        srgb: true,
        overexpose: 1.0,
        seed: 3,
    };
    let stored = crate::camera::expose(&z, &cap);
    let _ = write_image(
        path,
        &Image::gray(stored),
        &WriteOptions::with_sample_format(SampleFormat::U8),
    )
    .unwrap();
}

fn make_target(dir: &Path, name: &str, seed: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    let o = ipsf(&[
        "target",
        "--out",
        s(&p),
        "--size",
        "150x112",
        "--seed",
        seed,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    p
}

#[test]
fn target_is_deterministic_per_seed_and_readable_as_a_target() {
    let d = tempfile::tempdir().unwrap();
    let a = make_target(d.path(), "a.png", "4");
    let b = make_target(d.path(), "b.png", "4");
    let c = make_target(d.path(), "c.png", "5");
    let (ba, bb, bc) = (
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        std::fs::read(&c).unwrap(),
    );
    assert_eq!(ba, bb);
    assert_ne!(ba, bc);
    let img = ipsf::core::io::read_image(&a, &Limits::default()).unwrap();
    assert_eq!(img.dim(), (112, 150));
    assert_eq!(
        Target::from_image(&img, "a").unwrap(),
        Target::generate(150, 112, 4).unwrap()
    );
}

#[test]
fn target_bad_arguments_are_usage_errors() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("t.png");
    fails(
        &ipsf(&["target", "--out", s(&out), "--size", "10x10"]),
        2,
        "--size",
    );
    fails(
        &ipsf(&["target", "--out", s(&out), "--size", "abc"]),
        2,
        "--size",
    );
    fails(
        &ipsf(&["target", "--out", s(&out), "--seed", "-1"]),
        2,
        "--seed",
    );
    fails(
        &ipsf(&["target", "--out", s(&d.path().join("t.npy"))]),
        2,
        ".png",
    );
    assert!(!out.exists());
}

#[test]
fn calibrate_recovers_the_simulated_kernel_and_reports_json() {
    let d = tempfile::tempdir().unwrap();
    let t = make_target(d.path(), "t.png", "9");
    let target = Target::generate(150, 112, 9).unwrap();
    let sh = d.path().join("shot.png");
    shot(&target, 2.0, (350, 280), &sh);
    let k = d.path().join("k.npy");
    let png = d.path().join("k.png");
    let o = ipsf(&[
        "calibrate",
        s(&sh),
        "--target",
        s(&t),
        "--out",
        s(&k),
        "--size",
        "25",
        "--transfer",
        "srgb",
        "--json",
        "--png",
        s(&png),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "l1_from_model",
        "mass_outside_model",
        "residual_rms",
        "coverage",
    ] {
        assert!(j[key].is_number(), "{key} missing in {j}");
    }
    let r = j["model"]["radius_px"].as_f64().unwrap();
    assert!(j["model"]["focus_offset"].is_number());
    // The model fit lands near the simulated sweep radius.
    assert!((r - ABERRATION.radius_px).abs() < 1.0, "R {r}");
    assert!((j["coverage"].as_f64().unwrap() - 300.0 * 224.0 / (350.0 * 280.0)).abs() < 0.02);
    let est = read_kernel(&k, &Limits::default()).unwrap();
    assert_eq!(est.dim(), (25, 25));
    assert!((est.sum() - 1.0).abs() < 1e-9 && est.iter().all(|&v| v >= 0.0));
    // Against the simulated camera's kernel, translation removed.
    let c_est = crate::camera::centroid(&est);
    let c_true = crate::camera::centroid(&ABERRATION.kernel(25, (0.0, 0.0)));
    let (_, l1) = crate::camera::align(&est, (c_est.0 - c_true.0, c_est.1 - c_true.1), |e| {
        ABERRATION.kernel(25, e)
    });
    assert!(l1 < 0.10, "L1 {l1}");
    assert!(png.exists());
}

/// Runs a calibration expected to fail with exit 1 and `needle`, and checks
/// that no kernel was written.
fn calibrate_fails(shot: &Path, target: &Path, needle: &str, d: &Path) {
    let k = d.join("k.npy");
    let o = ipsf(&[
        "calibrate",
        s(shot),
        "--target",
        s(target),
        "--out",
        s(&k),
        "--transfer",
        "srgb",
    ]);
    fails(&o, 1, needle);
    assert!(!k.exists(), "a kernel was written");
}

#[test]
fn calibrate_bad_input_one_line_errors_and_nothing_written() {
    let d = tempfile::tempdir().unwrap();
    let t = make_target(d.path(), "t.png", "9");
    let other = make_target(d.path(), "other.png", "10");
    let target = Target::generate(150, 112, 9).unwrap();
    let sh = d.path().join("shot.png");
    shot(&target, 2.0, (350, 280), &sh);
    // A shot without the target: smooth grey with a little noise.
    let blank = d.path().join("blank.png");
    let plane = ndarray::Array2::from_shape_fn((280, 350), |(i, j)| {
        0.4 + 0.1 * ((i * 7 + j * 13) % 5) as f32 / 5.0
    });
    let _ = write_image(
        &blank,
        &Image::gray(plane),
        &WriteOptions::with_sample_format(SampleFormat::U8),
    )
    .unwrap();
    calibrate_fails(&blank, &t, "target not found", d.path());
    // Target and shot swapped.
    calibrate_fails(&t, &sh, "swapped", d.path());
    // A target of another seed.
    calibrate_fails(&sh, &other, "does not show this target", d.path());
    // Usage errors: exit 2.
    let k = d.path().join("k.npy");
    for (flag, val) in [
        ("--size", "24"),
        ("--size", "1"),
        ("--transfer", "gamma:-1"),
    ] {
        let o = ipsf(&[
            "calibrate",
            s(&sh),
            "--target",
            s(&t),
            "--out",
            s(&k),
            flag,
            val,
        ]);
        fails(&o, 2, flag.trim_start_matches('-'));
    }
    let o = ipsf(&[
        "calibrate",
        s(&sh),
        "--target",
        s(&t),
        "--out",
        s(&d.path().join("k.png")),
    ]);
    fails(&o, 2, ".npy");
    let o = ipsf(&["calibrate", s(&sh), "--target", s(&t), "--out", s(&sh)]);
    assert_ne!(o.status.code(), Some(0));
    assert!(!k.exists());
    // The shot is unchanged by all of this.
    let again = d.path().join("again.png");
    shot(&target, 2.0, (350, 280), &again);
    assert_eq!(std::fs::read(&sh).unwrap(), std::fs::read(&again).unwrap());
}

#[test]
fn calibrate_refuses_a_target_covering_too_little_of_the_frame() {
    let d = tempfile::tempdir().unwrap();
    let t = make_target(d.path(), "t.png", "9");
    let target = Target::generate(150, 112, 9).unwrap();
    let small = d.path().join("small.png");
    shot(&target, 2.0, (600, 450), &small);
    calibrate_fails(&small, &t, "of the frame", d.path());
}

// ---------------------------------------------------------------------
// The README's worked example.
// ---------------------------------------------------------------------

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
        let status = std::process::Command::new(env!("CARGO"))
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
    let run = std::process::Command::new("sh")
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
