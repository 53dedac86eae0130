//! `ipsf kernel` end to end: each output format against the library, the
//! truncation note, Levin kernels, and refused input (exit code 2, one-line
//! message, no output file).

use std::path::Path;

use assert_cmd::Command;
use ipsf::core::{Kernel, Limits};
use ipsf::psf::{Levin, LinearMotion, NumericOptions, Sizing};
use predicates::prelude::*;

fn ipsf() -> Command {
    Command::cargo_bin("ipsf").unwrap()
}

fn read(path: &Path) -> Kernel {
    ipsf::core::io::read_kernel(path, &Limits::default()).unwrap()
}

fn max_diff(a: &Kernel, b: &Kernel) -> f64 {
    assert_eq!(a.dim(), b.dim());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn npy_equals_the_library_kernel() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("k.npy");
    ipsf()
        .args([
            "kernel",
            "--radius",
            "6",
            "--mu",
            "0.8",
            "--angle",
            "30",
            "--focus-offset",
            "-0.5",
        ])
        .arg("--out")
        .arg(&out)
        .assert()
        .success()
        .stderr(predicate::str::is_empty());
    let k = read(&out);
    let m = LinearMotion {
        radius_px: 6.0,
        mu: 0.8,
        angle_deg: 30.0,
        focus_offset: -0.5,
    };
    let want = ipsf::psf::ipsf_analytic(&m, &Sizing::auto())
        .unwrap()
        .kernel;
    assert_eq!(max_diff(&k, &want), 0.0);
    assert!((k.sum() - 1.0).abs() < 1e-12);
    // The file is NumPy 1.0, little-endian f64, C order.
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let header = String::from_utf8_lossy(&bytes[10..128]);
    assert!(header.contains("'descr': '<f8'") && header.contains("'fortran_order': False"));
}

#[test]
fn numeric_method_and_equals_form_of_negative_values() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("k.npy");
    ipsf()
        .args([
            "kernel",
            "--radius",
            "4",
            "--mu",
            "1.2",
            "--angle=-45",
            "--focus-offset=-0.25",
            "--method",
            "numeric",
        ])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let m = LinearMotion {
        radius_px: 4.0,
        mu: 1.2,
        angle_deg: -45.0,
        focus_offset: -0.25,
    };
    let numeric = ipsf::psf::ipsf_numeric_linear(&m, &Sizing::auto(), &NumericOptions::default())
        .unwrap()
        .kernel;
    assert_eq!(max_diff(&read(&out), &numeric), 0.0);
}

#[test]
fn csv_and_png_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, png, npy) = (
        dir.path().join("k.csv"),
        dir.path().join("k.png"),
        dir.path().join("k.npy"),
    );
    for out in [&csv, &png, &npy] {
        ipsf()
            .args(["kernel", "--radius", "3.5", "--mu", "0.5", "--angle", "90"])
            .arg("--out")
            .arg(out)
            .assert()
            .success();
    }
    let k = read(&npy);
    let n = k.nrows();
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), n);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), n);
        for (j, v) in row.iter().enumerate() {
            assert_eq!(*v, k[[i, j]]);
        }
    }
    let img = ipsf::core::io::read_image(&png, &Limits::default()).unwrap();
    assert_eq!(img.dim(), (n, n));
    // Brightest at the kernel's maximum, black where the kernel is 0.
    let p = &img.planes()[0];
    let c = n / 2;
    assert_eq!(p[[c, c]], 1.0);
    assert_eq!(p[[0, 0]], 0.0);
}

#[test]
fn truncation_prints_the_cut_mass() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("k.npy");
    let m = LinearMotion::static_point(10.0);
    let cut = ipsf::psf::ipsf_analytic(&m, &Sizing::fixed(9))
        .unwrap()
        .cut_fraction;
    let assert = ipsf()
        .args(["kernel", "--radius", "10", "--size", "9"])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let stderr = String::from_utf8_lossy(&assert.get_output().stderr).to_string();
    assert!(
        stderr.contains(&format!("{cut:.6}")) && stderr.contains("21 x 21"),
        "{stderr}"
    );
    let k = read(&out);
    assert_eq!(k.dim(), (9, 9));
    assert!((k.sum() - 1.0).abs() < 1e-12);
    // A size that holds the support prints nothing.
    ipsf()
        .args(["kernel", "--radius", "10", "--size", "25"])
        .arg("--out")
        .arg(&out)
        .assert()
        .success()
        .stderr(predicate::str::is_empty());
}

#[test]
fn levin_kernel_of_a_static_object() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("levin.npy");
    ipsf()
        .args(["kernel", "--levin", "--max-speed", "20"])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let k = read(&out);
    // Support [-a/4, 0] = [-5, 0]: an 11 x 11 kernel, mass on the centre
    // row from column 0 (x = -5) to column 5 (x = 0).
    assert_eq!(k.dim(), (11, 11));
    for ((i, j), &v) in k.indexed_iter() {
        assert_eq!(v > 0.0, i == 5 && j <= 5, "({i},{j}) = {v}");
    }
    // Column 5 (x in [-1/2, 1/2]): the time with 20 t^2 <= 1/2.
    assert!((k[[5, 5]] - 2.0 * (0.5f64 / 20.0).sqrt()).abs() < 1e-14);
    let with_disc = dir.path().join("levin_b.npy");
    ipsf()
        .args([
            "kernel",
            "--levin",
            "--max-speed",
            "20",
            "--object-speed=-5",
            "--radius-static",
            "2",
        ])
        .arg("--out")
        .arg(&with_disc)
        .assert()
        .success();
    let p = Levin {
        max_speed_px: 20.0,
        object_speed_px: -5.0,
        static_radius_px: 2.0,
    };
    assert_eq!(
        max_diff(
            &read(&with_disc),
            &ipsf::psf::levin(&p, &Sizing::auto()).unwrap().kernel
        ),
        0.0
    );
}

#[test]
fn pillbox_kernel() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.npy");
    ipsf()
        .args(["kernel", "--pillbox", "--radius", "2.5"])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    assert_eq!(
        max_diff(
            &read(&out),
            &ipsf::psf::pillbox(2.5, &Sizing::auto()).unwrap().kernel
        ),
        0.0
    );
}

#[test]
fn bad_input_is_refused_with_exit_code_2_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("k.npy");
    let cases: &[(&[&str], &str)] = &[
        (&["--radius", "0"], "--radius must be > 0"),
        (&["--radius", "-3"], "--radius must be > 0"),
        (&["--radius", "nan"], "--radius must be a finite number"),
        (
            &["--radius", "3", "--focus-offset", "1.5"],
            "--focus-offset must be in [-1, 1]",
        ),
        (&["--radius", "3", "--mu", "-1"], "--mu must be >= 0"),
        (
            &["--radius", "3", "--mu", "inf"],
            "--mu must be a finite number",
        ),
        (
            &["--radius", "3", "--size", "8"],
            "--size must be an odd positive number",
        ),
        (
            &["--radius", "3", "--size", "-3"],
            "--size must be an odd positive number",
        ),
        (
            &["--radius", "3", "--size", "99999"],
            "exceeds the kernel side limit",
        ),
        (&["--radius", "100000"], "more than the limit"),
        (&["--mu", "0.5"], "give --radius"),
        (&["--levin"], "--levin needs --max-speed"),
        (&["--levin", "--max-speed", "0"], "--max-speed must be > 0"),
        (
            &["--levin", "--max-speed", "10", "--mu", "0.5"],
            "--mu does not apply to --levin",
        ),
        (
            &["--radius", "3", "--object-speed", "2"],
            "--object-speed applies only with --levin",
        ),
        (
            &["--levin", "--max-speed", "10", "--radius-static", "-1"],
            "--radius-static must be >= 0",
        ),
    ];
    for (args, msg) in cases {
        ipsf()
            .arg("kernel")
            .args(*args)
            .arg("--out")
            .arg(&out)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(*msg))
            .stderr(predicate::function(|s: &str| s.lines().count() == 1));
        assert!(!out.exists(), "{args:?} left an output file");
    }
    ipsf()
        .args(["kernel", "--radius", "3", "--out"])
        .arg(dir.path().join("k.txt"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("use a .npy, .png or .csv"));
    // An unwritable destination is a runtime error (exit 1) naming the file.
    ipsf()
        .args(["kernel", "--radius", "3", "--out"])
        .arg(dir.path().join("missing/k.npy"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("missing/k.npy"));
}
