//! Bounded mutation fuzzing of the `.npy`, PNG, TIFF, JPEG and DNG readers.
//!
//! Valid files of every supported kind (written by NumPy, Pillow and
//! tifffile, see `tools/io_golden.py`, `tools/jpeg_fixtures.py` and
//! `tools/dng_fixtures.py`, and by this crate's writers) are
//! mutated with a fixed-seed ChaCha generator: bit flips, byte overwrites
//! with boundary values, 16/32-bit words set to extremes (header lengths,
//! dimensions, offsets), truncation, insertion and splicing. Each mutant is
//! decoded under tight [`Limits`]; the property is that the reader returns
//! (never panics), and that an accepted image respects the limits and is
//! finite.
//!
//! CI runs `CI_CASES` mutants per format. The `#[ignore]`d test runs
//! `IPSF_FUZZ_CASES` (default 1,000,000) per format in release mode:
//! `IPSF_FUZZ_CASES=1000000 cargo test --release -p ipsf-core --test
//! fuzz_readers -- --ignored --nocapture`. The coverage-guided targets
//! are in `fuzz/` (cargo-fuzz).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use ipsf_core::io::{ImageFormat, SampleFormat, WriteOptions, decode_image_bytes, write_image};
use ipsf_core::{Image, Limits};
use ndarray::Array2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mutants per format in the CI test.
const CI_CASES: u64 = 20_000;

/// Tight limits so that an accepted mutant can never be large.
const LIMITS: Limits = Limits {
    max_pixels: 1 << 16,
    max_kernel_side: 257,
};

fn seeds(format: ImageFormat) -> Vec<Vec<u8>> {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let (data, ext): (_, &[&str]) = match format {
        ImageFormat::Npy => (data, &["npy"]),
        ImageFormat::Png => (data, &["png"]),
        ImageFormat::Tiff => (data, &["tif", "tiff"]),
        ImageFormat::Jpeg => (data.join("jpeg"), &["jpg"]),
        ImageFormat::Dng => (data.join("dng"), &["dng"]),
    };
    let mut out: Vec<Vec<u8>> = std::fs::read_dir(&data)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| ext.contains(&e))
        })
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    // Files from this crate's writers, every sample format and channel count.
    let dir = tempfile::tempdir().unwrap();
    let sfs: &[SampleFormat] = match format {
        ImageFormat::Npy => &[SampleFormat::F32],
        ImageFormat::Png => &[SampleFormat::U8, SampleFormat::U16],
        ImageFormat::Tiff => &[SampleFormat::U8, SampleFormat::U16, SampleFormat::F32],
        ImageFormat::Jpeg | ImageFormat::Dng => &[],
    };
    let name = match format {
        ImageFormat::Npy => "s.npy",
        ImageFormat::Png => "s.png",
        _ => "s.tif",
    };
    for &sf in sfs {
        for c in [1, 3] {
            let planes = (0..c)
                .map(|k| Array2::from_shape_fn((5, 7), |(y, x)| ((y * 7 + x + k) % 9) as f32 / 8.0))
                .collect();
            let p = dir.path().join(name);
            let _ = write_image(
                &p,
                &Image::from_planes(planes),
                &WriteOptions::with_sample_format(sf),
            )
            .unwrap();
            out.push(std::fs::read(&p).unwrap());
        }
    }
    assert!(out.len() >= 3, "seed files for {format:?}");
    out
}

/// One random mutation (or a few) of `seed`.
fn mutate(rng: &mut ChaCha8Rng, seed: &[u8], others: &[Vec<u8>]) -> Vec<u8> {
    let mut v = seed.to_vec();
    let rounds = rng.random_range(1..=4);
    for _ in 0..rounds {
        if v.is_empty() {
            v.push(rng.random());
            continue;
        }
        // Headers are where the interesting decisions are: bias positions
        // towards the first 128 bytes half of the time.
        let pos = |rng: &mut ChaCha8Rng, len: usize| {
            if rng.random_bool(0.5) {
                rng.random_range(0..len.min(128))
            } else {
                rng.random_range(0..len)
            }
        };
        match rng.random_range(0..8) {
            0 => {
                let i = pos(rng, v.len());
                v[i] ^= 1 << rng.random_range(0..8);
            }
            1 => {
                let i = pos(rng, v.len());
                v[i] = *[0u8, 1, 0x7f, 0x80, 0xff, b'(', b')', b',', b'\'', b'9']
                    .get(rng.random_range(0..10))
                    .unwrap();
            }
            2 => {
                // A 16- or 32-bit word set to an extreme, either endianness.
                let w = if rng.random_bool(0.5) { 2 } else { 4 };
                if v.len() >= w {
                    let i = pos(rng, v.len() - w + 1);
                    let val: u32 = *[0, 1, 0xffff, 0x7fff_ffff, 0xffff_ffff, 65_537]
                        .get(rng.random_range(0..6))
                        .unwrap();
                    let bytes = if rng.random_bool(0.5) {
                        val.to_le_bytes()
                    } else {
                        val.to_be_bytes()
                    };
                    let b = if w == 2 {
                        if rng.random_bool(0.5) {
                            &bytes[..2]
                        } else {
                            &bytes[2..]
                        }
                    } else {
                        &bytes[..]
                    };
                    v[i..i + w].copy_from_slice(b);
                }
            }
            3 => {
                let n = rng.random_range(0..v.len());
                v.truncate(n);
            }
            4 => {
                let i = pos(rng, v.len());
                let n = rng.random_range(1..=16);
                let ins: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                v.splice(i..i, ins);
            }
            5 => {
                let i = pos(rng, v.len());
                let n = rng.random_range(1..=16).min(v.len() - i);
                v.drain(i..i + n);
            }
            6 => {
                // Splice the tail of another seed.
                let o = &others[rng.random_range(0..others.len())];
                if !o.is_empty() {
                    let i = pos(rng, v.len());
                    let j = rng.random_range(0..o.len());
                    v.truncate(i);
                    v.extend_from_slice(&o[j..]);
                }
            }
            _ => {
                // Digits in an ASCII header become huge numbers.
                if let Some(i) = v.iter().take(128).position(|b| b.is_ascii_digit()) {
                    let big = b"99999999999";
                    v.splice(i..i + 1, big.iter().copied());
                }
            }
        }
    }
    v
}

/// Decodes `bytes`; returns whether they were accepted. Panics (a test
/// failure) when an accepted image breaks the limits or is not finite.
fn check_one(format: ImageFormat, bytes: &[u8]) -> bool {
    match decode_image_bytes(bytes, format, "fuzz", &LIMITS) {
        Ok(img) => {
            let (h, w) = img.dim();
            assert!(h > 0 && w > 0);
            assert!((h * w) as u64 <= LIMITS.max_pixels);
            assert!(img.channels() == 1 || img.channels() == 3);
            assert!(img.planes().iter().all(|p| p.iter().all(|v| v.is_finite())));
            true
        }
        Err(e) => {
            // Every error names its source.
            assert!(e.to_string().contains("fuzz"), "{e}");
            false
        }
    }
}

/// Runs `cases` mutants of `format`'s seeds; returns (accepted, refused).
fn run(format: ImageFormat, cases: u64, seed: u64) -> (u64, u64) {
    let seeds = seeds(format);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut ok, mut err) = (0, 0);
    // Most seeds decode (the `bad_*.npy` ones are refused by design and
    // kept as seeds: one flipped byte may make them valid).
    let good = seeds
        .iter()
        .filter(|s| decode_image_bytes(s, format, "seed", &LIMITS).is_ok())
        .count();
    assert!(
        good >= 3,
        "{format:?}: {good} of {} seeds decode",
        seeds.len()
    );
    for case in 0..cases {
        let s = &seeds[rng.random_range(0..seeds.len())];
        let m = mutate(&mut rng, s, &seeds);
        match catch_unwind(AssertUnwindSafe(|| check_one(format, &m))) {
            Ok(true) => ok += 1,
            Ok(false) => err += 1,
            Err(_) => {
                let hex: String = m.iter().map(|b| format!("{b:02x}")).collect();
                panic!("{format:?} reader panicked on case {case} (seed {seed}); input hex: {hex}");
            }
        }
    }
    (ok, err)
}

#[test]
fn npy_reader_survives_mutants() {
    let (ok, err) = run(ImageFormat::Npy, CI_CASES, 1);
    assert_eq!(ok + err, CI_CASES);
    assert!(err > 0);
}

#[test]
fn png_reader_survives_mutants() {
    let (ok, err) = run(ImageFormat::Png, CI_CASES, 2);
    assert_eq!(ok + err, CI_CASES);
    assert!(err > 0);
}

#[test]
fn tiff_reader_survives_mutants() {
    let (ok, err) = run(ImageFormat::Tiff, CI_CASES, 3);
    assert_eq!(ok + err, CI_CASES);
    assert!(err > 0);
}

#[test]
fn jpeg_reader_survives_mutants() {
    let (ok, err) = run(ImageFormat::Jpeg, CI_CASES, 4);
    assert_eq!(ok + err, CI_CASES);
    assert!(err > 0);
}

#[cfg(feature = "dng")]
#[test]
fn dng_reader_survives_mutants() {
    let (ok, err) = run(ImageFormat::Dng, CI_CASES, 5);
    assert_eq!(ok + err, CI_CASES);
    assert!(err > 0);
}

#[test]
#[ignore = "long fuzz run; set IPSF_FUZZ_CASES and use --release"]
fn long_fuzz_run() {
    let cases: u64 = std::env::var("IPSF_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    for (format, seed) in [
        (ImageFormat::Npy, 11),
        (ImageFormat::Png, 12),
        (ImageFormat::Tiff, 13),
        (ImageFormat::Jpeg, 14),
        #[cfg(feature = "dng")]
        (ImageFormat::Dng, 15),
    ] {
        let t = std::time::Instant::now();
        let (ok, err) = run(format, cases, seed);
        println!(
            "{format:?}: {cases} mutants, {ok} accepted, {err} refused, no panic ({:.1} s)",
            t.elapsed().as_secs_f64()
        );
    }
}
