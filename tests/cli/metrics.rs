//! `ipsf metrics` end to end: output formats, known values, bad inputs.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use ipsf::core::Image;
use ipsf::core::io::{WriteOptions, write_image, write_image_npy};
use ndarray::Array2;

fn ipsf() -> Command {
    Command::cargo_bin("ipsf").unwrap()
}

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("crates/ipsf-metrics/tests/data")
        .join(name)
}

/// A 20 x 24 grey image with levels k / 256 (exact in f32).
fn levels() -> Array2<f32> {
    Array2::from_shape_fn((20, 24), |(y, x)| ((7 * y + 3 * x) % 200) as f32 / 256.0)
}

fn json_of(out: &[u8]) -> serde_json::Value {
    let s = std::str::from_utf8(out).unwrap();
    assert_eq!(s.lines().count(), 1, "one JSON line: {s}");
    serde_json::from_str(s).unwrap()
}

/// Runs `ipsf metrics` expecting failure with `code`; returns stderr, which
/// must be one line without a panic.
fn fails(args: &[&Path], extra: &[&str], code: i32) -> String {
    let out = ipsf()
        .arg("metrics")
        .args(args)
        .args(extra)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(code), "{out:?}");
    assert!(out.stdout.is_empty());
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn json_matches_scikit_image_golden_values() {
    let text = std::fs::read_to_string(golden("golden.json")).unwrap();
    let g: serde_json::Value = serde_json::from_str(&text).unwrap();
    for name in ["rgb_noise", "grey_crop"] {
        let want = &g["cases"][name];
        let crop = want["crop"].as_u64().unwrap().to_string();
        let out = ipsf()
            .arg("metrics")
            .arg(golden(&format!("{name}_ref.npy")))
            .arg(golden(&format!("{name}_test.npy")))
            .args(["--json", "--crop", &crop])
            .output()
            .unwrap();
        assert!(out.status.success(), "{out:?}");
        let j = json_of(&out.stdout);
        for key in ["psnr", "ssim", "mse"] {
            let (a, b) = (j[key].as_f64().unwrap(), want[key].as_f64().unwrap());
            assert!((a - b).abs() < 1e-4, "{name} {key}: {a} vs {b}");
        }
        assert_eq!(j["identical"], false);
        assert_eq!(
            j["channels"].as_u64().unwrap() as usize,
            want["ssim_per_channel"].as_array().unwrap().len()
        );
        assert_eq!(j["crop"].as_u64().unwrap().to_string(), crop);
    }
}

#[test]
fn known_psnr_of_a_constant_offset_across_formats() {
    let dir = tempfile::tempdir().unwrap();
    let a = levels();
    // Offset 1/16: MSE = 1/256, PSNR = 10 log10(256) = 24.0824 dB.
    let b = a.mapv(|v| v + 1.0 / 16.0);
    let ra = dir.path().join("a.npy");
    let rb = dir.path().join("b.npy");
    write_image_npy(&ra, &Image::gray(a.clone())).unwrap();
    write_image_npy(&rb, &Image::gray(b.clone())).unwrap();
    let out = ipsf()
        .arg("metrics")
        .arg(&ra)
        .arg(&rb)
        .arg("--json")
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let j = json_of(&out.stdout);
    assert!((j["psnr"].as_f64().unwrap() - 24.082399653118497).abs() < 1e-9);
    assert!((j["mse"].as_f64().unwrap() - 1.0 / 256.0).abs() < 1e-15);
    // The same images as 16-bit PNG: k/256 and k/256 + 1/16 quantise to
    // levels within 1/131070 of the values, so PSNR moves by < 0.01 dB.
    let pa = dir.path().join("a.png");
    let pb = dir.path().join("b.png");
    let _ = write_image(&pa, &Image::gray(a), &WriteOptions::default()).unwrap();
    let _ = write_image(&pb, &Image::gray(b), &WriteOptions::default()).unwrap();
    let out = ipsf()
        .arg("metrics")
        .arg(&pa)
        .arg(&rb)
        .arg("--json")
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let p = json_of(&out.stdout)["psnr"].as_f64().unwrap();
    assert!((p - 24.0824).abs() < 0.01, "{p}");
    // Human output.
    ipsf()
        .arg("metrics")
        .arg(&ra)
        .arg(&rb)
        .assert()
        .success()
        .stdout(predicates::str::contains("PSNR  24.0824 dB"))
        .stdout(predicates::str::contains("SSIM  "))
        .stdout(predicates::str::contains("grey, 20 x 24 px"));
}

#[test]
fn identical_images_report_infinite_psnr() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.npy");
    write_image_npy(&p, &Image::gray(levels())).unwrap();
    let out = ipsf()
        .arg("metrics")
        .arg(&p)
        .arg(&p)
        .arg("--json")
        .output()
        .unwrap();
    let j = json_of(&out.stdout);
    assert!(j["psnr"].is_null());
    assert_eq!(j["identical"], true);
    assert_eq!(j["ssim"].as_f64().unwrap(), 1.0);
    assert_eq!(j["mse"].as_f64().unwrap(), 0.0);
    ipsf()
        .arg("metrics")
        .arg(&p)
        .arg(&p)
        .assert()
        .success()
        .stdout(predicates::str::contains("PSNR  inf dB (identical images)"));
}

#[test]
fn crop_ignores_a_damaged_border() {
    let dir = tempfile::tempdir().unwrap();
    let a = levels();
    let mut b = a.clone();
    b.row_mut(0).fill(1.0);
    b.column_mut(23).fill(0.0);
    let (pa, pb) = (dir.path().join("a.npy"), dir.path().join("b.npy"));
    write_image_npy(&pa, &Image::gray(a)).unwrap();
    write_image_npy(&pb, &Image::gray(b)).unwrap();
    let run = |crop: &str| {
        let out = ipsf()
            .arg("metrics")
            .arg(&pa)
            .arg(&pb)
            .args(["--json", "--crop", crop])
            .output()
            .unwrap();
        json_of(&out.stdout)
    };
    assert_eq!(run("0")["identical"], false);
    let j = run("1");
    assert_eq!(j["identical"], true);
    assert_eq!(
        (j["height"].as_u64(), j["width"].as_u64()),
        (Some(18), Some(22))
    );
}

#[test]
fn bad_inputs_fail_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = d.join("good.npy");
    write_image_npy(&good, &Image::gray(levels())).unwrap();

    // Shape mismatch: runtime error naming both files.
    let other = d.join("other.npy");
    write_image_npy(&other, &Image::gray(Array2::zeros((20, 25)))).unwrap();
    let e = fails(&[&good, &other], &[], 1);
    assert!(
        e.contains("other.npy is 20 x 25 px") && e.contains("good.npy is 20 x 24 px"),
        "{e}"
    );

    // Grey against colour.
    let rgb = d.join("rgb.npy");
    write_image_npy(&rgb, &Image::from_planes(vec![levels(); 3])).unwrap();
    let e = fails(&[&good, &rgb], &[], 1);
    assert!(e.contains("3 channel(s)"), "{e}");

    // NaN in the test image.
    let mut n = levels();
    n[[4, 5]] = f32::NAN;
    let nan = d.join("nan.npy");
    write_image_npy(&nan, &Image::gray(n)).unwrap();
    let e = fails(&[&good, &nan], &[], 1);
    assert!(e.contains("nan.npy") && e.contains("non-finite"), "{e}");

    // Missing, truncated and wrongly typed files.
    let e = fails(&[&good, &d.join("missing.png")], &[], 1);
    assert!(e.contains("missing.png"), "{e}");
    let trunc = d.join("trunc.npy");
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(&trunc, &bytes[..bytes.len() - 10]).unwrap();
    let e = fails(&[&trunc, &good], &[], 1);
    assert!(e.contains("trunc.npy") && e.contains("truncated"), "{e}");
    let png = d.join("fake.png");
    std::fs::write(&png, b"not a png").unwrap();
    let e = fails(&[&png, &good], &[], 1);
    assert!(e.contains("fake.png"), "{e}");

    // Usage errors: unknown extension, crop too large, negative crop.
    let e = fails(&[&good, &d.join("x.gif")], &[], 2);
    assert!(e.contains("'.gif'"), "{e}");
    let e = fails(&[&good, &good], &["--crop", "5"], 2);
    assert!(e.contains("--crop 5 leaves 10 x 14 px"), "{e}");
    let out = ipsf()
        .arg("metrics")
        .arg(&good)
        .arg(&good)
        .args(["--crop", "-1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));

    // Images smaller than the SSIM window.
    let tiny = d.join("tiny.npy");
    write_image_npy(&tiny, &Image::gray(Array2::zeros((8, 30)))).unwrap();
    let e = fails(&[&tiny, &tiny], &[], 1);
    assert!(e.contains("8 x 30 px; SSIM needs at least 11 x 11"), "{e}");
}
