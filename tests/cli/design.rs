//! `ipsf design` end to end: the shipped example cameras, JSON output checked
//! against hand-computed values, the mu map file, and refused input.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use predicates::prelude::*;

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/cameras")
        .join(name)
}

fn ipsf() -> Command {
    Command::cargo_bin("ipsf").unwrap()
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = ipsf()
        .arg("design")
        .args(args)
        .arg("--json")
        .assert()
        .success();
    serde_json::from_slice(&out.get_output().stdout).expect("one JSON object")
}

fn close(a: &serde_json::Value, b: f64, tol: f64) -> bool {
    let a = a.as_f64().unwrap_or(f64::NAN);
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn human_table_for_the_paper_camera() {
    ipsf()
        .arg("design")
        .arg(example("paper_telecentric.toml"))
        .assert()
        .success()
        // s_b = 10 * 60 * 11 / (2 * 3600 * 0.02) = 45.833 px/s, R = 22.917 px.
        .stdout(predicate::str::is_match(r"blur speed s_b\s+45\.833  px/s").unwrap())
        .stdout(predicate::str::is_match(r"kernel radius R = s_b T / 2\s+22\.917  px").unwrap())
        .stdout(predicate::str::contains("54.5 .. 65.5  mm"));
}

#[test]
fn json_for_the_paper_camera_by_hand() {
    let cam = example("paper_telecentric.toml");
    let v = json(&[cam.to_str().unwrap(), "--max-speed-px-per-s", "30"]);
    assert!(close(&v["s_b_px_per_s"], 6600.0 / 144.0, 1e-9), "{v}");
    assert!(close(&v["radius_px"], 3300.0 / 144.0, 1e-9));
    assert!(close(&v["focus_near_mm"], 54.5, 1e-12));
    assert!(close(&v["focus_far_mm"], 65.5, 1e-12));
    // s_b pitch / M = 45.8333 * 0.02 / 1 mm/s.
    assert!(close(&v["max_object_speed_mm_per_s"], 11.0 / 12.0, 1e-9));
    // mu = 30 / 45.8333; sweep for mu = 1: 30 / (45.8333 / 11) = 7.2 mm/s.
    assert!(close(&v["mu_max"], 30.0 * 144.0 / 6600.0, 1e-9));
    assert!(close(&v["required_sweep_speed_mm_per_s"], 7.2, 1e-12));
    assert!(v["perspective"].is_null());
    assert_eq!(v["config"]["lens"]["f1_mm"], 60.0);
}

#[test]
fn json_and_mu_map_for_a_perspective_lens() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mu.npy");
    let cam = example("thin_camera_sweep.toml");
    let v = json(&[
        cam.to_str().unwrap(),
        "--depth-mm",
        "300",
        "--mu-map",
        out.to_str().unwrap(),
    ]);
    // r_max = s_b / k = (100/3) / (50/275) = 183.333 px.
    assert!(
        close(&v["perspective"]["max_image_radius_px"], 550.0 / 3.0, 1e-9),
        "{v}"
    );
    let map = ipsf::core::io::read_npy_f64(&out, &ipsf::core::Limits::default()).unwrap();
    assert_eq!(map.shape(), &[480, 640]);
    // The corner pixel holds mu_max; mu grows with the radius k r / s_b.
    assert!(close(&v["mu_max"], map[[0, 0]], 1e-12));
    let r = 319.5f64.hypot(239.5);
    assert!(close(&v["mu_max"], r / (550.0 / 3.0), 1e-9));
}

#[test]
fn mu_map_needs_a_sweep_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let cam = dir.path().join("static.toml");
    let text = std::fs::read_to_string(example("paper_telecentric.toml"))
        .unwrap()
        .replace("mode = \"focus-sweep\"", "mode = \"static\"")
        .replace("sweep = \"camera\"\n", "")
        .replace("sweep_distance_mm = 11.0\n", "");
    std::fs::write(&cam, text).unwrap();
    let out = dir.path().join("mu.npy");
    ipsf()
        .arg("design")
        .arg(&cam)
        .arg("--mu-map")
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("no focus sweep"));
    assert!(!out.exists());
    // Without the map the static camera is described (s_b = 0, no mu).
    ipsf()
        .arg("design")
        .arg(&cam)
        .assert()
        .success()
        .stdout(predicate::str::contains("mu does not apply"))
        .stdout(predicate::str::contains("mu_max").not());
    let v = json(&[cam.to_str().unwrap()]);
    assert_eq!(v["s_b_px_per_s"], 0.0);
    assert!(v["mu_max"].is_null());
}

fn bad_camera(replace: (&str, &str)) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(example("paper_telecentric.toml")).unwrap();
    assert!(text.contains(replace.0));
    std::fs::write(&path, text.replace(replace.0, replace.1)).unwrap();
    (dir, path)
}

#[track_caller]
fn refused(replace: (&str, &str), needles: &[&str]) {
    let (_dir, path) = bad_camera(replace);
    let before = std::fs::read(&path).unwrap();
    let out = ipsf().arg("design").arg(&path).assert().code(1);
    let stderr = String::from_utf8(out.get_output().stderr.clone()).unwrap();
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("bad.toml"), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{n} not in {stderr}");
    }
    assert!(out.get_output().stdout.is_empty());
    assert_eq!(std::fs::read(&path).unwrap(), before);
}

#[test]
fn bad_camera_files_are_refused_naming_the_field() {
    refused(
        ("f2_mm = 60.0", "f2_mm = 60.0\nf3_mm = 1.0"),
        &["lens.f3_mm", "unknown field"],
    );
    refused(
        ("aperture_mm = 10.0\n", ""),
        &["lens.aperture_mm", "missing (or give lens.f_number)"],
    );
    refused(
        ("f1_mm = 60.0", "f1_mm = -60.0"),
        &["lens.f1_mm", "positive"],
    );
    refused(
        ("pixel_pitch_mm = 0.02", "pixel_pitch_mm = 0"),
        &["sensor.pixel_pitch_mm"],
    );
    refused(
        ("sweep_distance_mm = 11.0", "sweep_distance_mm = -11.0"),
        &["capture.sweep_distance_mm"],
    );
    refused(
        ("exposure_s = 1.0", "exposure_s = -1.0"),
        &["capture.exposure_s"],
    );
    refused(
        ("focus_mm = 60.0", "focus_mm = 130.0"),
        &["capture.focus_mm", "behind lens 2"],
    );
    refused(("width_px = 512", "width_px = 0"), &["sensor.width_px"]);
}

#[test]
fn missing_file_and_bad_options() {
    ipsf()
        .args(["design", "no/such/camera.toml"])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("no/such/camera.toml"));
    let cam = example("paper_telecentric.toml");
    // Negative values parse (both spellings) and are refused as usage errors.
    ipsf()
        .arg("design")
        .arg(&cam)
        .args(["--max-speed-px-per-s", "-5"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--max-speed-px-per-s"));
    ipsf()
        .arg("design")
        .arg(&cam)
        .arg("--depth-mm=-3")
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--depth-mm"));
    // A depth the camera sweep would run into (thin lens, f = 50 mm, the
    // camera advances 25 mm by the end of the exposure).
    ipsf()
        .arg("design")
        .arg(example("thin_camera_sweep.toml"))
        .args(["--depth-mm", "70"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("depth_mm"));
}
