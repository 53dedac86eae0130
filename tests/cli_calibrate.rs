//! `ipsf target` and `ipsf calibrate` from the command line: determinism of
//! the target, a calibration on a simulated shot (checked against the
//! simulated camera's own kernel), and the bad-input cases of issue 12
//! (one-line errors, exit 1 or 2, nothing written).

#[path = "../crates/ipsf-calib/tests/common/mod.rs"]
mod camera;

use std::path::Path;
use std::process::Output;

use assert_cmd::Command;
use camera::{Aberration, Capture, View};
use ipsf::calib::Target;
use ipsf::core::io::{SampleFormat, WriteOptions, read_kernel, write_image};
use ipsf::core::{Image, Limits};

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
    let scene = camera::render_scene(target, &view, w, h, n / 2, 0.6);
    let z = camera::convolve_valid(&scene, &ABERRATION.kernel(n, (0.0, 0.0)));
    let cap = Capture {
        full_well_e: 8000.0,
        read_sigma: 0.002,
        bits: 8,
        srgb: true,
        overexpose: 1.0,
        seed: 3,
    };
    let stored = camera::expose(&z, &cap);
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
    let c_est = camera::centroid(&est);
    let c_true = camera::centroid(&ABERRATION.kernel(25, (0.0, 0.0)));
    let (_, l1) = camera::align(&est, (c_est.0 - c_true.0, c_est.1 - c_true.1), |e| {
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
