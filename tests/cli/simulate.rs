//! `ipsf simulate` end to end: the output files, meta.json against the
//! arrays, reproducibility from the seed, and a bad scene file.

use std::path::Path;

use assert_cmd::Command;
use ipsf::core::Limits;
use ipsf::core::io::read_npy_f64;

fn ipsf() -> Command {
    Command::cargo_bin("ipsf").unwrap()
}

fn scene_path() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/static_uniform.toml")
}

fn simulate(out: &Path, seed: &str) {
    ipsf()
        .arg("simulate")
        .arg(scene_path())
        .arg("--out")
        .arg(out)
        .args(["--size", "64", "--seed", seed])
        .assert()
        .success();
}

#[test]
fn writes_every_output_and_meta_matches_the_arrays() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cap");
    simulate(&out, "11");
    for f in [
        "observed.png",
        "observed.npy",
        "sharp.npy",
        "kernel.npy",
        "mu_map.npy",
        "mu_map.png",
        "angle_map.npy",
        "meta.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["seed"].as_u64(), Some(11));
    // The scene file's values (noise_sigma = 0.005; the paper camera's
    // focus-sweep kernel radius R = 22.9 px).
    assert!((meta["noise_sigma"].as_f64().unwrap() - 0.005).abs() < 1e-12);
    let r = meta["radius_px"].as_f64().unwrap();
    assert!((r - 22.9).abs() < 0.05, "radius_px {r}");
    let mu = read_npy_f64(out.join("mu_map.npy"), &Limits::default()).unwrap();
    let mu_max = mu.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    // A static scene: mu is 0 everywhere.
    assert_eq!(meta["mu_max"].as_f64(), Some(mu_max));
    // Nothing moves: the direction map is 0 everywhere, of the frame's shape.
    let angle = read_npy_f64(out.join("angle_map.npy"), &Limits::default()).unwrap();
    assert_eq!(angle.shape(), mu.shape());
    assert!(angle.iter().all(|&a| a == 0.0));
    let obs = read_npy_f64(out.join("observed.npy"), &Limits::default()).unwrap();
    assert_eq!(obs.shape(), &[64, 64]);
    // The kernel is normalised (sums to 1).
    let k = read_npy_f64(out.join("kernel.npy"), &Limits::default()).unwrap();
    assert!((k.sum() - 1.0).abs() < 1e-6, "kernel sum {}", k.sum());
}

#[test]
fn same_seed_gives_identical_observed() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    simulate(&a, "5");
    simulate(&b, "5");
    simulate(&c, "6");
    let read = |d: &Path| std::fs::read(d.join("observed.npy")).unwrap();
    assert_eq!(read(&a), read(&b));
    // A different seed gives different noise.
    assert_ne!(read(&a), read(&c));
}

#[test]
fn bad_scene_fails_with_one_line_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("bad.toml");
    std::fs::write(&scene, "seed = \"not a number\"\n[[objects]]\nname = 3\n").unwrap();
    let out = dir.path().join("out");
    let assert = ipsf()
        .arg("simulate")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .assert()
        .failure();
    let stderr = String::from_utf8(assert.get_output().stderr.clone()).unwrap();
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("bad.toml"), "{stderr}");
    let empty = !out.exists() || std::fs::read_dir(&out).unwrap().next().is_none();
    assert!(empty, "output written for a bad scene");
}
