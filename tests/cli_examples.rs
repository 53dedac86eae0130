//! The README's worked examples, run as written: `examples/real/run.sh`
//! (target -> the simulated camera's shot -> calibrate -> deblur ->
//! metrics).

use std::path::{Path, PathBuf};
use std::process::Command;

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

/// PSNR of the line `NAME PSNR  X dB` that the script's metrics print.
fn psnr_of(stdout: &str, name: &str) -> f64 {
    let line = stdout
        .lines()
        .find(|l| l.starts_with(name) && l.contains("PSNR"))
        .unwrap_or_else(|| panic!("no PSNR line for {name} in {stdout}"));
    line.split_whitespace()
        .skip_while(|w| *w != "PSNR")
        .nth(1)
        .unwrap()
        .parse()
        .unwrap()
}

/// `sh examples/real/run.sh OUT` as the README gives it: every step exits
/// 0, the calibration report is one JSON object, and the calibrated kernel
/// deblurs the camera's photograph better than the ideal model kernel and
/// within 0.7 dB of the camera's true kernel (the README's claims for this
/// camera: 0.5 dB above the ideal kernel at least).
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
    let (cal, ideal, truth) = (
        psnr_of(&stdout, "calibrated"),
        psnr_of(&stdout, "ideal"),
        psnr_of(&stdout, "true_kernel"),
    );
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
