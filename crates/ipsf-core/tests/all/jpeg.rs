//! JPEG input against Pillow's (libjpeg's) decoding of the same files
//! (tools/jpeg_fixtures.py), size limits, and corrupt or truncated files.

use std::path::{Path, PathBuf};

use ipsf_core::io::{ImageFormat, decode_image_bytes, read_image};
use ipsf_core::{Error, Limits};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/jpeg")
        .join(name)
}

/// Pillow's decoded levels (uint8 .npy) as f64, and their shape.
fn expected(name: &str) -> (Vec<f64>, Vec<usize>) {
    // The expected files are uint8; read them as raw bytes after the header.
    let bytes = std::fs::read(data(name)).unwrap();
    let hl = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + hl]).unwrap();
    assert!(header.contains("'|u1'"), "{header}");
    let shape: Vec<usize> = header
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap()
        .split(',')
        .filter_map(|t| t.trim().parse().ok())
        .collect();
    (
        bytes[10 + hl..].iter().map(|&b| f64::from(b)).collect(),
        shape,
    )
}

fn check(name: &str, tol_levels: f64) {
    let img = read_image(data(&format!("{name}.jpg")), &Limits::default()).unwrap();
    let (want, shape) = expected(&format!("{name}.expected.npy"));
    let (h, w) = img.dim();
    assert_eq!((h, w), (shape[0], shape[1]));
    let c = img.channels();
    assert_eq!(c, shape.get(2).copied().unwrap_or(1));
    let mut worst = 0.0f64;
    for y in 0..h {
        for x in 0..w {
            for (k, p) in img.planes().iter().enumerate() {
                let got = f64::from(p[[y, x]]) * 255.0;
                worst = worst.max((got - want[(y * w + x) * c + k]).abs());
            }
        }
    }
    assert!(worst <= tol_levels, "{name}: worst {worst} levels");
}

#[test]
fn grey_flat_blocks_decode_exactly() {
    check("grey", 1e-3);
}

#[test]
fn colour_flat_blocks_decode_as_libjpeg_does() {
    // The sequential decoder follows libjpeg-turbo's arithmetic (io::dct).
    check("colour", 1e-3);
}

/// Photograph-like colour at quality 90, 77 x 53 px (partial blocks and
/// MCUs), chroma 4:2:0 (also with restart markers every 3 MCUs), 4:2:2 and
/// 4:4:4: every value as libjpeg-turbo (Pillow) decodes it, to the level
/// (the `image` crate's decoder was up to 4 levels away, 10.6 % of the
/// 4:2:0 values by more than one).
#[test]
fn subsampled_colour_decodes_as_libjpeg_does() {
    for name in [
        "colour_420",
        "colour_420_restarts",
        "colour_422",
        "colour_444",
    ] {
        check(name, 1e-3);
    }
}

#[test]
fn progressive_ramp_matches_libjpeg_within_one_level() {
    check("ramp_progressive", 1.0 + 1e-3);
}

/// A 40 x 24 baseline JPEG whose chroma is sampled 2 x 1 above its luma,
/// found by the `jpeg` fuzz target: the `image` crate's decoder (zune-jpeg
/// 0.5.15) panics in its IDCT on it. The reader gives one line instead.
#[test]
fn a_decoder_panic_is_a_one_line_error() {
    let p = data("bad_zune_idct_panic.jpg");
    match read_image(&p, &Limits::default()) {
        Ok(img) => assert_eq!(img.dim(), (24, 40)),
        Err(e) => {
            let m = e.to_string();
            assert!(
                matches!(e, Error::Format { .. }) && !m.contains('\n'),
                "{m}"
            );
        }
    }
}

#[test]
fn extensions_pick_jpeg() {
    assert_eq!(ImageFormat::from_path("a.JPG").unwrap(), ImageFormat::Jpeg);
    assert_eq!(ImageFormat::from_path("a.jpeg").unwrap(), ImageFormat::Jpeg);
    assert!(!ImageFormat::Jpeg.is_writable());
}

#[test]
fn over_limit_is_refused_before_decoding() {
    let bytes = std::fs::read(data("grey.jpg")).unwrap();
    let tiny = Limits {
        max_pixels: 100,
        ..Limits::BUILTIN
    };
    let e = decode_image_bytes(&bytes, ImageFormat::Jpeg, "g.jpg", &tiny).unwrap_err();
    assert!(matches!(e, Error::TooLarge { .. }), "{e}");
    assert!(e.to_string().contains("exceeds the limit"), "{e}");
}

#[test]
fn truncated_and_corrupt_files_give_one_line_errors() {
    let bytes = std::fs::read(data("colour.jpg")).unwrap();
    for cut in [0, 2, 20, 100, bytes.len() / 2, bytes.len() - 2] {
        let r = decode_image_bytes(
            &bytes[..cut],
            ImageFormat::Jpeg,
            "t.jpg",
            &Limits::default(),
        );
        if let Err(e) = r {
            let m = e.to_string();
            assert!(m.starts_with("t.jpg: "), "{m}");
            assert!(!m.contains('\n'), "{m}");
        }
    }
    // Headers alone or nothing at all are always refused.
    for cut in [0, 2, 20] {
        assert!(
            decode_image_bytes(
                &bytes[..cut],
                ImageFormat::Jpeg,
                "t.jpg",
                &Limits::default()
            )
            .is_err()
        );
    }
    let e = decode_image_bytes(
        b"not a jpeg",
        ImageFormat::Jpeg,
        "n.jpg",
        &Limits::default(),
    )
    .unwrap_err();
    assert!(matches!(e, Error::Format { .. }), "{e}");
}
