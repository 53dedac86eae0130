//! Bounded mutation fuzzing of the scene TOML parser ([`parse_scene`]).
//!
//! The shipped example scenes are mutated with a fixed-seed ChaCha
//! generator (hostile values, wrong-unit and unknown keys, deleted,
//! duplicated and swapped lines, raw punctuation), and parsed with their
//! relative camera paths resolved against `examples/`. The property:
//! parsing returns, never panics; an error names the origin. Scenes are
//! parsed, not rendered.
//!
//! CI runs [`CI_CASES`] mutants. The `#[ignore]`d test runs
//! `IPSF_FUZZ_CASES` (default 1,000,000):
//! `cargo test --release -p ipsf-sim --test all fuzz_scene_toml -- --ignored --nocapture`.
//! The coverage-guided target is `fuzz/fuzz_targets/scene_toml.rs`.

use std::path::{Path, PathBuf};

use ipsf_sim::{Overrides, parse_scene};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mutants in the CI test.
const CI_CASES: u64 = 3_000;

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

fn seeds() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(examples())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    v.sort();
    assert!(v.len() >= 2, "example scenes");
    v
}

#[path = "../../../ipsf-optics/tests/support/mutate_toml.rs"]
mod mutate;
use mutate::mutate_toml;

/// Parses one text; returns whether it was accepted.
fn check_one(text: &str, base: &Path) -> bool {
    match parse_scene(text, "fuzz.toml", base, &Overrides::default()) {
        Ok(_) => true,
        Err(e) => {
            assert!(
                e.to_string().contains("fuzz.toml"),
                "{e}\n--- text:\n{text}"
            );
            false
        }
    }
}

/// Runs `cases` mutants; returns (accepted, refused).
fn run(cases: u64, seed: u64) -> (u64, u64) {
    let seeds = seeds();
    let base = examples();
    for s in &seeds {
        assert!(check_one(s, &base), "the unmutated example parses");
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut ok, mut err) = (0, 0);
    for _ in 0..cases {
        let s = &seeds[rng.random_range(0..seeds.len())];
        let text = mutate_toml(&mut rng, s);
        if check_one(&text, &base) {
            ok += 1;
        } else {
            err += 1;
        }
    }
    (ok, err)
}

#[test]
fn scene_toml_mutants_never_panic() {
    let (ok, err) = run(CI_CASES, 0x7363_656e);
    assert!(ok > 0 && err > 0, "accepted {ok}, refused {err}");
}

#[test]
#[ignore = "long: 10^6 mutants by default; run in release by hand"]
fn scene_toml_mutants_long_run() {
    let cases = std::env::var("IPSF_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000);
    let t = std::time::Instant::now();
    let (ok, err) = run(cases, 0x7363_656f);
    println!(
        "scene TOML: {cases} mutants, {ok} accepted, {err} refused, 0 panics, {:.1} s",
        t.elapsed().as_secs_f64()
    );
}
