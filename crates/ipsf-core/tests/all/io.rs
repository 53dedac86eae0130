//! File I/O: round trips for every format, golden files written by NumPy,
//! Pillow and tifffile (see `tools/io_golden.py`), every bad input, limits
//! and atomic writes.

use std::path::{Path, PathBuf};

use ipsf_core::io::{
    self, ImageFormat, SampleFormat, WriteOptions, read_image, read_kernel, read_npy_f64,
    write_image, write_image_npy, write_kernel_npy, write_npy_f64,
};
use ipsf_core::{Error, Image, Limits};
use ndarray::{Array2, array};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn lim() -> Limits {
    Limits::default()
}

/// A deterministic test image with values in `[0, 1]`, including both ends.
fn test_image(h: usize, w: usize, channels: usize, seed: u64) -> Image {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let planes = (0..channels)
        .map(|_| {
            let mut p = Array2::from_shape_fn((h, w), |_| rng.random::<f32>());
            p[[0, 0]] = 0.0;
            p[[h - 1, w - 1]] = 1.0;
            p
        })
        .collect();
    Image::from_planes(planes)
}

fn max_abs_diff(a: &Image, b: &Image) -> f32 {
    assert_eq!(a.channels(), b.channels());
    assert_eq!(a.dim(), b.dim());
    a.planes()
        .iter()
        .zip(b.planes())
        .flat_map(|(p, q)| p.iter().zip(q.iter()).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f32::max)
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

// ---------------------------------------------------------------- round trips

#[test]
fn npy_image_round_trip_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    for c in [1, 3] {
        let img = test_image(7, 5, c, c as u64);
        let p = dir.path().join(format!("i{c}.npy"));
        let r = write_image(&p, &img, &WriteOptions::default()).unwrap();
        assert_eq!((r.clipped, r.sample_format), (0, SampleFormat::F32));
        assert_eq!(read_image(&p, &lim()).unwrap(), img);
    }
}

#[test]
fn npy_keeps_values_outside_unit_range() {
    let dir = tempfile::tempdir().unwrap();
    let img = Image::gray(array![[-0.5f32, 2.0], [1e-30, 7.25]]);
    let p = dir.path().join("x.npy");
    write_image_npy(&p, &img).unwrap();
    assert_eq!(read_image(&p, &lim()).unwrap(), img);
}

#[test]
fn kernel_npy_round_trip_is_exact_f64() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let k = Array2::from_shape_fn((9, 9), |_| rng.random::<f64>() * 1e-3 + 1e-17);
    let p = dir.path().join("k.npy");
    write_kernel_npy(&p, &k).unwrap();
    assert_eq!(read_kernel(&p, &lim()).unwrap(), k);
    // The generic f64 reader sees the same array.
    let a = read_npy_f64(&p, &lim()).unwrap();
    assert_eq!(a.shape(), &[9, 9]);
    assert_eq!(a.into_dimensionality::<ndarray::Ix2>().unwrap(), k);
}

#[test]
fn f64_2d_writer_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let a = array![[0.1, 0.2, 0.3], [f64::MAX, f64::MIN_POSITIVE, -0.0]];
    let p = dir.path().join("mu.npy");
    write_npy_f64(&p, a.view()).unwrap();
    let b = read_npy_f64(&p, &lim()).unwrap();
    assert_eq!(b.into_dimensionality::<ndarray::Ix2>().unwrap(), a);
}

#[test]
fn tiff_f32_round_trip_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    for c in [1, 3] {
        let mut img = test_image(6, 11, c, 10 + c as u64);
        // Float TIFF keeps values outside [0, 1].
        img.planes_mut()[0][[1, 1]] = -0.25;
        img.planes_mut()[0][[2, 1]] = 3.5;
        let p = dir.path().join(format!("f{c}.tiff"));
        let r = write_image(
            &p,
            &img,
            &WriteOptions::with_sample_format(SampleFormat::F32),
        )
        .unwrap();
        assert_eq!(r.clipped, 0);
        assert_eq!(read_image(&p, &lim()).unwrap(), img);
    }
}

#[test]
fn integer_round_trips_are_within_half_a_level() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("png", SampleFormat::U8, 255.0f32),
        ("png", SampleFormat::U16, 65535.0),
        ("tif", SampleFormat::U8, 255.0),
        ("tif", SampleFormat::U16, 65535.0),
    ];
    for (ext, sf, levels) in cases {
        for c in [1, 3] {
            let img = test_image(13, 8, c, 100 + c as u64);
            let p = dir.path().join(format!("q{c}_{sf}.{ext}"));
            let r = write_image(&p, &img, &WriteOptions::with_sample_format(sf)).unwrap();
            assert_eq!(r.clipped, 0);
            assert_eq!(r.values, 13 * 8 * c as u64);
            let back = read_image(&p, &lim()).unwrap();
            let err = max_abs_diff(&img, &back);
            // Rounding to the nearest of `levels` steps: error <= 1/(2 levels),
            // plus f32 rounding of the division.
            assert!(
                err <= 0.5 / levels + 1e-7,
                "{ext} {sf} c={c}: max error {err}"
            );
            // Read values are exact multiples of 1/levels.
            for p in back.planes() {
                for &v in p {
                    let k = (v * levels).round();
                    assert!((v - k / levels).abs() < 1e-7);
                }
            }
            // A second round trip is lossless: the levels are fixed points.
            let p2 = dir.path().join(format!("r{c}_{sf}.{ext}"));
            let _ = write_image(&p2, &back, &WriteOptions::with_sample_format(sf)).unwrap();
            assert_eq!(read_image(&p2, &lim()).unwrap(), back);
        }
    }
}

#[test]
fn default_output_is_16_bit() {
    let dir = tempfile::tempdir().unwrap();
    let img = Image::gray(array![[0.0f32, 1.0 / 65535.0], [0.5, 1.0]]);
    for ext in ["png", "tiff"] {
        let p = dir.path().join(format!("d.{ext}"));
        let r = write_image(&p, &img, &WriteOptions::default()).unwrap();
        assert_eq!(r.sample_format, SampleFormat::U16);
        let back = read_image(&p, &lim()).unwrap();
        // 1/65535 survives only at 16 bit.
        assert_eq!(back.planes()[0][[0, 1]], 1.0 / 65535.0);
        assert_eq!(back.planes()[0][[1, 0]], 32768.0 / 65535.0);
    }
}

#[test]
fn clipping_is_counted_and_rounded() {
    let dir = tempfile::tempdir().unwrap();
    let img = Image::gray(array![
        [-0.1f32, 1.2, f32::NAN],
        [0.5, 1.0 / 255.0 * 0.49, 1.0 / 255.0 * 0.51],
        [f32::INFINITY, 0.0, 1.0]
    ]);
    let p = dir.path().join("c.png");
    let r = write_image(
        &p,
        &img,
        &WriteOptions::with_sample_format(SampleFormat::U8),
    )
    .unwrap();
    assert_eq!((r.clipped, r.nonfinite, r.values), (4, 2, 9));
    let note = r.clipping_note(&p).unwrap();
    assert!(
        note.contains("clipped 4 of 9") && note.contains("c.png"),
        "{note}"
    );
    let b = read_image(&p, &lim()).unwrap();
    let q = &b.planes()[0];
    // round(): 0.5 * 255 = 127.5 rounds away from zero to 128.
    let want =
        array![[0.0f32, 255.0, 0.0], [128.0, 0.0, 1.0], [255.0, 0.0, 255.0]].mapv(|v| v / 255.0);
    assert_eq!(q, &want);
    assert_eq!(io::WriteReport { clipped: 0, ..r }.clipping_note(&p), None);
}

// ------------------------------------------------------------ golden files

#[test]
fn writer_matches_numpy_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let a = array![[1.0, -2.5, 0.125], [3.0, 1e-300, std::f64::consts::PI]];
    let p = dir.path().join("a.npy");
    write_npy_f64(&p, a.view()).unwrap();
    assert_eq!(
        std::fs::read(&p).unwrap(),
        std::fs::read(data("f64_2x3.npy")).unwrap()
    );
    let img = Image::gray(array![[0.0f32, 0.25], [0.5, 1.0]]);
    let p = dir.path().join("b.npy");
    write_image_npy(&p, &img).unwrap();
    assert_eq!(
        std::fs::read(&p).unwrap(),
        std::fs::read(data("f32_2x2.npy")).unwrap()
    );
    // Colour is written channels-last, (H, W, 3), as NumPy stores it.
    let img = Image::from_planes(vec![
        array![[0.0f32, 0.25]],
        array![[0.5f32, 0.75]],
        array![[1.0f32, -1.0]],
    ]);
    let p = dir.path().join("c.npy");
    write_image_npy(&p, &img).unwrap();
    assert_eq!(
        std::fs::read(&p).unwrap(),
        std::fs::read(data("f32_1x2x3.npy")).unwrap()
    );
}

#[test]
fn reads_numpy_files() {
    let k = read_kernel(data("f64_2x3.npy"), &lim()).unwrap();
    assert_eq!(
        k,
        array![[1.0, -2.5, 0.125], [3.0, 1e-300, std::f64::consts::PI]]
    );
    // (1, 2, 3) is a 1 x 2 RGB image; pixel (0, 1) is (0.25, 0.75, -1).
    let img = read_image(data("f32_1x2x3.npy"), &lim()).unwrap();
    assert_eq!(img.channels(), 3);
    assert_eq!(img.dim(), (1, 2));
    let px: Vec<f32> = img.planes().iter().map(|p| p[[0, 1]]).collect();
    assert_eq!(px, vec![0.25, 0.75, -1.0]);
    // Format 2.0 header.
    let v2 = read_kernel(data("f64_v2.npy"), &lim()).unwrap();
    assert_eq!(v2, array![[0.0, 1.0], [2.0, 3.0]]);
    // f64 images are read as f32; f32 kernels as f64.
    let g = read_image(data("f64_v2.npy"), &lim()).unwrap();
    assert_eq!(g.planes()[0], array![[0.0f32, 1.0], [2.0, 3.0]]);
    let kf = read_kernel(data("f32_2x2.npy"), &lim()).unwrap();
    assert_eq!(kf, array![[0.0, 0.25], [0.5, 1.0]]);
}

#[test]
fn reads_pillow_and_tifffile_images() {
    let g8 = array![[0u16, 1, 128], [254, 255, 7]];
    let img = read_image(data("grey8_2x3.png"), &lim()).unwrap();
    assert_eq!(img.channels(), 1);
    assert_eq!(img.planes()[0], g8.mapv(|v| v as f32 / 255.0));

    let img = read_image(data("rgba8_2x3.png"), &lim()).unwrap();
    assert_eq!(img.channels(), 3, "alpha is dropped");
    assert_eq!(img.planes()[0], g8.mapv(|v| v as f32 / 255.0));
    assert_eq!(img.planes()[1], g8.mapv(|v| (255 - v) as f32 / 255.0));
    assert!(img.planes()[2].iter().all(|&v| v == 17.0 / 255.0));

    let g16 = array![[0u32, 1, 32768], [65534, 65535, 1000]];
    let img = read_image(data("grey16_2x3.tif"), &lim()).unwrap();
    assert_eq!(img.planes()[0], g16.mapv(|v| v as f32 / 65535.0));
    let img = read_image(data("rgb16_2x3.tif"), &lim()).unwrap();
    assert_eq!(img.channels(), 3);
    assert_eq!(img.planes()[1], g16.mapv(|v| (65535 - v) as f32 / 65535.0));
    assert!(img.planes()[2].iter().all(|&v| v == 12345.0 / 65535.0));

    let f = array![[0.0f32, -0.5, 1.5], [0.25, 1e-8, 3.0]];
    let img = read_image(data("grey_f32_2x3.tif"), &lim()).unwrap();
    assert_eq!(img.planes()[0], f);
    let img = read_image(data("rgb_f32_2x3.tif"), &lim()).unwrap();
    assert_eq!(img.planes()[0], f);
    assert_eq!(img.planes()[1], f.mapv(|v| v * 2.0));
    assert_eq!(img.planes()[2], f.mapv(|v| v - 1.0));
}

// -------------------------------------------------------------- bad inputs

fn err_of(r: ipsf_core::Result<impl std::fmt::Debug>) -> Error {
    r.expect_err("expected an error")
}

#[test]
fn bad_npy_files_are_refused_with_reasons() {
    let cases = [
        ("bad_big_endian.npy", "big-endian"),
        ("bad_fortran.npy", "Fortran"),
        ("bad_int32.npy", "'<i4' is not supported"),
        ("bad_complex.npy", "'<c16' is not supported"),
        ("bad_rank4.npy", "need (H, W), (H, W, 1) or (H, W, 3)"),
        ("bad_4chan.npy", "need (H, W), (H, W, 1) or (H, W, 3)"),
    ];
    for (name, want) in cases {
        let e = err_of(read_image(data(name), &lim()));
        let msg = e.to_string();
        assert!(matches!(e, Error::Format { .. }), "{name}: {e:?}");
        assert!(msg.contains(want) && msg.contains(name), "{name}: {msg}");
        assert!(!msg.contains('\n'));
    }
    let msg = err_of(read_kernel(data("bad_rank4.npy"), &lim())).to_string();
    assert!(msg.contains("need a 2-D array"), "{msg}");
    let msg = err_of(read_kernel(data("f32_1x2x3.npy"), &lim())).to_string();
    assert!(msg.contains("need a 2-D array"), "{msg}");
}

#[test]
fn truncated_and_padded_npy_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read(data("f64_2x3.npy")).unwrap();
    let p = dir.path().join("t.npy");
    std::fs::write(&p, &good[..good.len() - 3]).unwrap();
    let msg = err_of(read_kernel(&p, &lim())).to_string();
    assert!(
        msg.contains("truncated") && msg.contains("needs 48 bytes, found 45"),
        "{msg}"
    );
    std::fs::write(&p, &good[..50]).unwrap();
    let msg = err_of(read_kernel(&p, &lim())).to_string();
    assert!(msg.contains("truncated .npy header"), "{msg}");
    let mut long = good.clone();
    long.extend_from_slice(b"extra");
    std::fs::write(&p, &long).unwrap();
    let msg = err_of(read_kernel(&p, &lim())).to_string();
    assert!(msg.contains("unexpected bytes after"), "{msg}");
    std::fs::write(&p, b"GIF89a not an array at all").unwrap();
    let msg = err_of(read_image(&p, &lim())).to_string();
    assert!(msg.contains("not a .npy file"), "{msg}");
    std::fs::write(&p, b"").unwrap();
    let msg = err_of(read_image(&p, &lim())).to_string();
    assert!(msg.contains("not a .npy file"), "{msg}");
}

/// An `.npy` header announcing `shape` with no data behind it.
fn header_only(dir: &Path, shape: &[usize]) -> PathBuf {
    let p = dir.join(format!("h{}.npy", shape.len()));
    std::fs::write(&p, io::npy::header_bytes("<f4", shape)).unwrap();
    p
}

#[test]
fn limits_are_checked_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    // 10^6 x 10^6 x 3 f32 would be 12 TB: refused from the header.
    let p = header_only(dir.path(), &[1_000_000, 1_000_000, 3]);
    let e = err_of(read_image(&p, &lim()));
    assert!(matches!(e, Error::TooLarge { .. }), "{e:?}");
    assert!(e.to_string().contains("exceeds the limit"), "{e}");
    // A kernel side over the limit.
    let p = header_only(dir.path(), &[5000, 5000]);
    let e = err_of(read_kernel(&p, &lim()));
    assert!(matches!(e, Error::TooLarge { .. }), "{e:?}");
    // Overflowing products.
    let p = header_only(dir.path(), &[usize::MAX, usize::MAX]);
    assert!(matches!(
        err_of(read_image(&p, &lim())),
        Error::TooLarge { .. }
    ));
    let p = header_only(dir.path(), &[usize::MAX, 2, 3]);
    assert!(matches!(
        err_of(read_npy_f64(&p, &lim())),
        Error::TooLarge { .. }
    ));
    // A small custom limit applies to every format.
    let small = Limits {
        max_pixels: 5,
        max_kernel_side: 2,
    };
    for name in ["grey8_2x3.png", "grey16_2x3.tif", "f64_2x3.npy"] {
        let e = err_of(read_image(data(name), &small));
        assert!(matches!(e, Error::TooLarge { .. }), "{name}: {e:?}");
    }
    assert!(matches!(
        err_of(read_kernel(data("f64_2x3.npy"), &small)),
        Error::TooLarge { .. }
    ));
    assert!(matches!(
        err_of(read_kernel(data("grey8_2x3.png"), &small)),
        Error::TooLarge { .. }
    ));
    // Empty arrays.
    let p = header_only(dir.path(), &[0, 4]);
    assert!(err_of(read_image(&p, &lim())).to_string().contains("empty"));
}

#[test]
fn nonfinite_values_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let img = Image::gray(array![[0.0f32, 0.5], [f32::NAN, 1.0]]);
    let p = dir.path().join("n.npy");
    write_image_npy(&p, &img).unwrap();
    let msg = err_of(read_image(&p, &lim())).to_string();
    assert!(
        msg.contains("non-finite") && msg.contains("row 1, column 0"),
        "{msg}"
    );
    let p = dir.path().join("n.tif");
    let _ = write_image(
        &p,
        &img,
        &WriteOptions::with_sample_format(SampleFormat::F32),
    )
    .unwrap();
    assert!(
        err_of(read_image(&p, &lim()))
            .to_string()
            .contains("non-finite")
    );
    let k = array![[0.0, f64::INFINITY]];
    let p = dir.path().join("k.npy");
    write_kernel_npy(&p, &k).unwrap();
    let msg = err_of(read_kernel(&p, &lim())).to_string();
    assert!(
        msg.contains("non-finite value inf at row 0, column 1"),
        "{msg}"
    );
}

#[test]
fn corrupt_png_and_tiff_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["grey8_2x3.png", "rgb16_2x3.tif"] {
        let good = std::fs::read(data(name)).unwrap();
        let ext = Path::new(name).extension().unwrap().to_str().unwrap();
        // Truncated at several points (a PNG cut inside its final IEND chunk
        // still holds all pixels and is accepted), and garbage.
        let mut variants: Vec<Vec<u8>> = [4, 12, 30, good.len() / 2]
            .iter()
            .map(|&n| good[..n].to_vec())
            .collect();
        variants.push(b"definitely not an image".to_vec());
        variants.push(Vec::new());
        for (i, bytes) in variants.iter().enumerate() {
            let p = dir.path().join(format!("c{i}.{ext}"));
            std::fs::write(&p, bytes).unwrap();
            let e = err_of(read_image(&p, &lim()));
            assert!(
                matches!(e, Error::Format { .. }),
                "{name} variant {i}: {e:?}"
            );
            assert!(e.to_string().contains(&format!("c{i}.{ext}")));
        }
    }
    // A PNG named .tif is reported as not a TIFF.
    let p = dir.path().join("wrong.tif");
    std::fs::copy(data("grey8_2x3.png"), &p).unwrap();
    let msg = err_of(read_image(&p, &lim())).to_string();
    assert!(msg.contains("not a readable TIFF"), "{msg}");
}

#[test]
fn unknown_extension_and_missing_file() {
    let e = err_of(read_image("photo.gif", &lim()));
    assert!(matches!(e, Error::Invalid { .. }));
    assert!(e.to_string().contains("'.gif'"), "{e}");
    assert!(matches!(
        err_of(ImageFormat::from_path("noext")),
        Error::Invalid { .. }
    ));
    assert_eq!(ImageFormat::from_path("A.TIFF").unwrap(), ImageFormat::Tiff);
    let e = err_of(read_image("/nonexistent-dir/x.png", &lim()));
    assert!(matches!(e, Error::Io { .. }));
    assert!(e.to_string().contains("/nonexistent-dir/x.png"), "{e}");
    let img = Image::gray(array![[0.5f32]]);
    let e = err_of(write_image("out.jpeg", &img, &WriteOptions::default()));
    assert!(matches!(e, Error::Invalid { .. }));
}

#[test]
fn impossible_write_options_are_refused_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let img = test_image(3, 3, 1, 1);
    let cases = [
        ("a.png", SampleFormat::F32),
        ("a.npy", SampleFormat::U8),
        ("a.npy", SampleFormat::U16),
    ];
    for (name, sf) in cases {
        let e = err_of(write_image(
            dir.path().join(name),
            &img,
            &WriteOptions::with_sample_format(sf),
        ));
        assert!(matches!(e, Error::Invalid { .. }), "{name} {sf}: {e:?}");
    }
    let two = Image::from_planes(vec![img.planes()[0].clone(), img.planes()[0].clone()]);
    assert!(write_image(dir.path().join("b.png"), &two, &WriteOptions::default()).is_err());
    assert!(names_in(dir.path()).is_empty());
}

#[test]
fn failed_image_write_keeps_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("out.png");
    std::fs::write(&p, b"previous result").unwrap();
    let img = test_image(3, 3, 1, 2);
    assert!(
        write_image(
            &p,
            &img,
            &WriteOptions::with_sample_format(SampleFormat::F32)
        )
        .is_err()
    );
    assert_eq!(std::fs::read(&p).unwrap(), b"previous result");
    assert_eq!(names_in(dir.path()), vec!["out.png"]);
    // A successful write replaces it and leaves no temporary file.
    let _ = write_image(&p, &img, &WriteOptions::default()).unwrap();
    assert_eq!(names_in(dir.path()), vec!["out.png"]);
    assert_eq!(read_image(&p, &lim()).unwrap().dim(), (3, 3));
}

#[test]
fn sample_format_parses() {
    assert_eq!("8".parse::<SampleFormat>().unwrap(), SampleFormat::U8);
    assert_eq!("16".parse::<SampleFormat>().unwrap(), SampleFormat::U16);
    assert_eq!("F32".parse::<SampleFormat>().unwrap(), SampleFormat::F32);
    assert!("12".parse::<SampleFormat>().is_err());
}

#[test]
fn reads_16_bit_png_palette_png_compressed_and_multipage_tiff() {
    let g16 = array![[0u32, 1, 32768], [65534, 65535, 1000]].mapv(|v| v as f32 / 65535.0);
    let img = read_image(data("grey16_2x3.png"), &lim()).unwrap();
    assert_eq!((img.channels(), &img.planes()[0]), (1, &g16));
    let img = read_image(data("grey16_deflate_2x3.tif"), &lim()).unwrap();
    assert_eq!(img.planes()[0], g16);
    // Only the first page of a multi-page TIFF is read.
    let img = read_image(data("pages_2x3.tif"), &lim()).unwrap();
    assert_eq!(img.planes()[0], g16);
    // A palette PNG expands to RGB; Pillow's own expansion is the truth.
    let img = read_image(data("palette_2x3.png"), &lim()).unwrap();
    let want = read_image(data("palette_2x3_rgb.npy"), &lim()).unwrap();
    assert_eq!(img, want);
}

/// A TIFF whose one strip is the whole image (as tifffile writes it) reads
/// when that strip is larger than the tiff crate's default buffer of
/// 128 MiB: 4736 x 4736 16-bit RGB (22 MP, a 134.6 MB strip).
#[test]
fn tiff_with_one_strip_larger_than_128_mib_reads() {
    let (w, h) = (4736u32, 4736u32);
    let n = (w * h * 3) as usize;
    let bytes = n * 2;
    assert!(bytes > 128 << 20);
    // Header, then the IFD at 8 (10 entries), BitsPerSample's three values,
    // then the strip.
    let entries: u16 = 10;
    let ifd_len = 2 + 12 * entries as usize + 4;
    let bps_at = 8 + ifd_len;
    let data_at = bps_at + 6;
    let mut f = Vec::with_capacity(data_at + bytes);
    f.extend_from_slice(b"II*\0");
    f.extend_from_slice(&8u32.to_le_bytes());
    f.extend_from_slice(&entries.to_le_bytes());
    let mut entry = |tag: u16, typ: u16, count: u32, value: u32| {
        f.extend_from_slice(&tag.to_le_bytes());
        f.extend_from_slice(&typ.to_le_bytes());
        f.extend_from_slice(&count.to_le_bytes());
        f.extend_from_slice(&value.to_le_bytes());
    };
    let (short, long) = (3u16, 4u16);
    entry(256, long, 1, w);
    entry(257, long, 1, h);
    entry(258, short, 3, bps_at as u32);
    entry(259, short, 1, 1); // no compression
    entry(262, short, 1, 2); // RGB
    entry(273, long, 1, data_at as u32);
    entry(277, short, 1, 3);
    entry(278, long, 1, h); // one strip
    entry(279, long, 1, bytes as u32);
    entry(284, short, 1, 1); // interleaved
    f.extend_from_slice(&0u32.to_le_bytes());
    for _ in 0..3 {
        f.extend_from_slice(&16u16.to_le_bytes());
    }
    // Sample s holds s mod 65521 (a prime: the pattern does not repeat
    // with the row length).
    for s in 0..n {
        f.extend_from_slice(&((s % 65521) as u16).to_le_bytes());
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("one_strip.tif");
    std::fs::write(&p, &f).unwrap();
    drop(f);
    let img = read_image(&p, &lim()).unwrap();
    assert_eq!(img.dim(), (h as usize, w as usize));
    for &(i, j, c) in &[
        (0usize, 0usize, 0usize),
        (1, 2, 1),
        (4735, 4735, 2),
        (2000, 3001, 1),
    ] {
        let s = (i * w as usize + j) * 3 + c;
        let want = (s % 65521) as f32 / 65535.0;
        assert_eq!(img.planes()[c][[i, j]], want, "({i}, {j}, {c})");
    }
}
