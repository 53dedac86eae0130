//! DNG input: fixtures written by tools/dng_fixtures.py (tifffile) are read
//! back with the levels, white balance and CFA pattern they were written
//! with, and the mosaic the DNG definitions give (computed by the script);
//! bad, truncated and unsupported files give one-line errors.
#![cfg(feature = "dng")]

use std::path::{Path, PathBuf};

use ipsf_core::demosaic::Cfa;
use ipsf_core::io::dng::read_mosaic;
use ipsf_core::io::{ImageFormat, decode_image_bytes, read_image, read_npy_f64};
use ipsf_core::{Error, Limits};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/dng")
        .join(name)
}

fn mosaic(name: &str) -> ipsf_core::io::dng::Mosaic {
    let p = data(&format!("{name}.dng"));
    read_mosaic(&std::fs::read(&p).unwrap(), &p, &Limits::default()).unwrap()
}

fn assert_matches_expected(name: &str) {
    let m = mosaic(name);
    let want = read_npy_f64(data(&format!("{name}.expected.npy")), &Limits::default()).unwrap();
    assert_eq!(m.data.shape(), want.shape(), "{name}");
    let worst = m
        .data
        .iter()
        .zip(want.iter())
        .map(|(a, b)| (f64::from(*a) - b).abs())
        .fold(0.0, f64::max);
    // Both sides in f32 arithmetic of the same definitions.
    assert!(worst < 1e-6, "{name}: worst {worst}");
}

#[test]
fn rggb_levels_white_balance_and_pattern() {
    let m = mosaic("rggb");
    assert_eq!(m.cfa, Cfa::Rggb);
    assert_eq!(m.black, [512.0, 520.0, 516.0, 524.0]);
    assert_eq!(m.white, 16383.0);
    // AsShotNeutral (0.5, 1, 0.8): factors 1/neutral scaled to a minimum of 1.
    for (g, w) in m.wb.iter().zip([2.0, 1.0, 1.25]) {
        assert!((g - w).abs() < 1e-4, "{:?}", m.wb);
    }
    assert_matches_expected("rggb");
    // The saturated corner is at 1 in every channel.
    assert!(m.data[[0, 0]] == 1.0 && m.data[[1, 1]] == 1.0 && m.data[[0, 1]] == 1.0);
}

#[test]
fn active_area_crop_keeps_the_pattern_origin() {
    // By the DNG specification, CFAPattern starts at the ActiveArea's
    // top-left corner: the crop is BGGR as the tag says.
    let m = mosaic("bggr_active");
    assert_eq!(m.cfa, Cfa::Bggr);
    assert_eq!(m.data.dim(), (14, 22));
    assert_eq!(m.white, 4095.0);
    for (g, w) in m.wb.iter().zip([0.5 / 0.6, 0.5, 1.0]) {
        assert!((g - w / 0.5).abs() < 1e-4, "{:?}", m.wb);
    }
    assert_matches_expected("bggr_active");
}

#[test]
fn grbg_without_black_and_neutral_balance() {
    let m = mosaic("grbg");
    assert_eq!(m.cfa, Cfa::Grbg);
    assert_eq!(m.black, [0.0; 4]);
    assert_eq!(m.wb, [1.0, 1.0, 1.0]);
    assert_matches_expected("grbg");
}

#[test]
fn read_image_demosaics_to_linear_rgb() {
    let img = read_image(data("rggb.dng"), &Limits::default()).unwrap();
    assert_eq!(img.channels(), 3);
    assert_eq!(img.dim(), (16, 24));
    // The fixture scene is R = 0.2 + 0.5 x / w (linear light) away from the
    // clipped corner; demosaicing reproduces the ramp up to the raw
    // quantisation (one level in 16383) and interpolation at the border.
    let r = &img.planes()[0];
    for y in 6..14 {
        for x in 8..22 {
            let want = 0.2 + 0.5 * x as f32 / 24.0;
            assert!((r[[y, x]] - want).abs() < 2e-3, "({y}, {x}) {}", r[[y, x]]);
        }
    }
    assert!(
        img.planes()
            .iter()
            .all(|p| p.iter().all(|v| (0.0..=1.0).contains(v)))
    );
}

fn one_line_format_error(e: &Error, name: &str) -> String {
    let m = e.to_string();
    assert!(matches!(e, Error::Format { .. }), "{m}");
    assert!(m.starts_with(name), "{m}");
    assert!(!m.contains('\n'), "{m}");
    m
}

#[test]
fn unsupported_filter_arrays_and_layouts_are_refused() {
    for (f, needle) in [
        ("bad_cfa_rgbg.dng", "colour filter array"),
        ("bad_cfa_3x3.dng", ""),
        ("bad_linear_raw.dng", ""),
    ] {
        let e = read_image(data(f), &Limits::default()).unwrap_err();
        let m = one_line_format_error(&e, &data(f).display().to_string());
        assert!(m.contains(needle), "{m}");
    }
}

#[test]
fn truncated_and_corrupt_files_give_one_line_errors() {
    let bytes = std::fs::read(data("rggb.dng")).unwrap();
    for cut in [0, 4, 8, 64, 200, bytes.len() / 2, bytes.len() - 1] {
        let e = decode_image_bytes(&bytes[..cut], ImageFormat::Dng, "t.dng", &Limits::default())
            .unwrap_err();
        one_line_format_error(&e, "t.dng");
    }
    let e = decode_image_bytes(
        b"II*\0garbage",
        ImageFormat::Dng,
        "g.dng",
        &Limits::default(),
    )
    .unwrap_err();
    one_line_format_error(&e, "g.dng");
}

#[test]
fn over_limit_is_refused_before_decoding() {
    let bytes = std::fs::read(data("rggb.dng")).unwrap();
    let tiny = Limits {
        max_pixels: 100,
        ..Limits::BUILTIN
    };
    let e = decode_image_bytes(&bytes, ImageFormat::Dng, "r.dng", &tiny).unwrap_err();
    assert!(matches!(e, Error::TooLarge { .. }), "{e}");
}
