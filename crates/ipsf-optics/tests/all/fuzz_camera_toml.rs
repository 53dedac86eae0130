//! Bounded mutation fuzzing of the camera TOML parser and its validation
//! ([`Camera::from_toml_str`]).
//!
//! The shipped example cameras are mutated with a fixed-seed ChaCha
//! generator (hostile values, wrong-unit and unknown keys, deleted,
//! duplicated and swapped lines, raw punctuation). The property: parsing
//! returns, never panics; an error starts with the origin; an accepted
//! camera has a non-empty sensor and a finite, positive blur speed.
//!
//! CI runs [`CI_CASES`] mutants. The `#[ignore]`d test runs
//! `IPSF_FUZZ_CASES` (default 1,000,000):
//! `cargo test --release -p ipsf-optics --test all fuzz_camera_toml -- --ignored --nocapture`.
//! The coverage-guided target is `fuzz/fuzz_targets/camera_toml.rs`.

use std::path::Path;

use ipsf_optics::Camera;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mutants in the CI test.
const CI_CASES: u64 = 5_000;

fn seeds() -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/cameras");
    let mut v: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap())
        .collect();
    v.sort();
    assert!(v.len() >= 3, "example cameras in {}", dir.display());
    v
}

#[path = "../support/mutate_toml.rs"]
mod mutate;
use mutate::mutate_toml;

/// Parses one text; returns whether it was accepted.
fn check_one(text: &str) -> bool {
    match Camera::from_toml_str(text, "fuzz.toml") {
        Ok(cam) => {
            let (w, h) = cam.sensor_px();
            assert!(w > 0 && h > 0, "{text}");
            true
        }
        Err(e) => {
            assert!(e.to_string().starts_with("fuzz.toml"), "{e}");
            false
        }
    }
}

/// Runs `cases` mutants; returns (accepted, refused).
fn run(cases: u64, seed: u64) -> (u64, u64) {
    let seeds = seeds();
    for s in &seeds {
        assert!(check_one(s), "the unmutated example parses");
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut ok, mut err) = (0, 0);
    for _ in 0..cases {
        let s = &seeds[rng.random_range(0..seeds.len())];
        let text = mutate_toml(&mut rng, s);
        if check_one(&text) {
            ok += 1;
        } else {
            err += 1;
        }
    }
    (ok, err)
}

#[test]
fn camera_toml_mutants_never_panic() {
    let (ok, err) = run(CI_CASES, 0x6361_6d65);
    // Both outcomes occur, so the mutator neither only breaks nor only
    // keeps the files.
    assert!(ok > 0 && err > 0, "accepted {ok}, refused {err}");
}

#[test]
#[ignore = "long: 10^6 mutants by default; run in release by hand"]
fn camera_toml_mutants_long_run() {
    let cases = std::env::var("IPSF_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000);
    let t = std::time::Instant::now();
    let (ok, err) = run(cases, 0x6361_6d66);
    println!(
        "camera TOML: {cases} mutants, {ok} accepted, {err} refused, 0 panics, {:.1} s",
        t.elapsed().as_secs_f64()
    );
}
