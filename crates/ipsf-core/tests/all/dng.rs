//! DNG input: fixtures written by tools/dng_fixtures.py (its own TIFF and
//! lossless-JPEG writer) are read back with the levels, white balance, CFA
//! pattern and crops they were written with, and with the values the DNG
//! definitions give at every photosite (every pixel of the LinearRaw file),
//! which the script checked against LibRaw (rawpy 0.28.0, LibRaw 0.22.2,
//! tests/data/dng/READER.txt) to 1e-6; bad, truncated, unsupported and
//! over-limit files give one-line errors.

use std::path::{Path, PathBuf};

use ipsf_core::demosaic::Cfa;
use ipsf_core::io::dng::{Crop, DngRaw, read_dng_raw, read_mosaic};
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

/// The largest difference between `got` (f32) and the fixture's expected
/// values, after `NAME.expected.npy`'s shape is checked.
fn worst_difference<'a>(name: &str, shape: &[usize], got: impl Iterator<Item = &'a f32>) -> f64 {
    let p = data(&format!("{name}.expected.npy"));
    let bytes = std::fs::read(&p).unwrap();
    let want = ipsf_core::io::decode_image_bytes(&bytes, ImageFormat::Npy, &p, &Limits::default());
    // Expected mosaics are (H, W) arrays, expected linear images (H, W, 3).
    let want: Vec<f64> = match shape.len() {
        2 => {
            let w = read_npy_f64(&p, &Limits::default()).unwrap();
            assert_eq!(w.shape(), shape, "{name}");
            w.iter().copied().collect()
        }
        _ => {
            let img = want.unwrap();
            assert_eq!([img.height(), img.width(), img.channels()], shape, "{name}");
            let (h, w) = img.dim();
            let mut v = Vec::with_capacity(h * w * 3);
            for y in 0..h {
                for x in 0..w {
                    for c in 0..3 {
                        v.push(f64::from(img.planes()[c][[y, x]]));
                    }
                }
            }
            v
        }
    };
    let got: Vec<f64> = got.map(|v| f64::from(*v)).collect();
    assert_eq!(got.len(), want.len(), "{name}");
    got.iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

/// The mosaic of `name` (its default crop applied) against the fixture's
/// expected values: within 1e-6 at every photosite (both sides are f32
/// arithmetic of the same definitions; measured at most 6e-8).
fn assert_matches_expected(name: &str) {
    let m = mosaic(name);
    let data = match m.default_crop {
        Some(c) => m
            .data
            .slice(ndarray::s![c.y..c.y + c.height, c.x..c.x + c.width])
            .to_owned(),
        None => m.data.clone(),
    };
    let worst = worst_difference(name, data.shape(), data.iter());
    eprintln!("{name}: largest difference {worst:.1e}");
    assert!(worst < 1e-6, "{name}: worst {worst}");
}

#[test]
fn every_bayer_variant_matches_the_reader_at_every_photosite() {
    for (name, cfa) in [
        ("rggb", Cfa::Rggb),
        ("bggr_active", Cfa::Bggr),
        ("grbg", Cfa::Grbg),
        ("gbrg_black1", Cfa::Gbrg),
        ("rggb_crop", Cfa::Rggb),
        ("grbg_linearized", Cfa::Grbg),
        ("bggr_ljpeg_tiles", Cfa::Bggr),
        ("gbrg_ljpeg_pred6", Cfa::Gbrg),
        ("rggb_ljpeg_strip", Cfa::Rggb),
        ("rggb_jxl_tiles", Cfa::Rggb),
    ] {
        assert_eq!(mosaic(name).cfa, cfa, "{name}");
        assert_matches_expected(name);
    }
}

#[test]
fn black_level_repeat_1x1_is_one_level_for_every_photosite() {
    let m = mosaic("gbrg_black1");
    assert_eq!(m.black, [600.0; 4]);
    assert_eq!(m.white, 15000.0);
}

#[test]
fn linearization_table_maps_stored_indices_to_raw_values() {
    // Stored indices below 4096 into a table up to 16383: without the
    // table, the values would be at most 4095 / 16383 of the range.
    let m = mosaic("grbg_linearized");
    let max = m.data.iter().cloned().fold(0.0f32, f32::max);
    assert_eq!(max, 1.0, "the saturated corner reaches the white level");
    assert_matches_expected("grbg_linearized");
}

#[test]
fn default_crop_is_applied_after_demosaicing() {
    // ActiveArea (2, 2, 32, 48), DefaultCropOrigin (3, 1), size 36 x 26.
    let m = mosaic("rggb_crop");
    assert_eq!(m.data.dim(), (30, 46));
    assert_eq!(
        m.default_crop,
        Some(Crop {
            y: 1,
            x: 3,
            height: 26,
            width: 36
        })
    );
    let img = read_image(data("rggb_crop.dng"), &Limits::default()).unwrap();
    assert_eq!(img.dim(), (26, 36));
    // The crop of the demosaiced active area, not a demosaiced crop.
    let p = data("rggb_crop.dng");
    let bytes = std::fs::read(&p).unwrap();
    let full = ipsf_core::demosaic::malvar_he_cutler(&m.data, m.cfa).unwrap();
    for (c, plane) in img.planes().iter().enumerate() {
        let want = full.planes()[c].slice(ndarray::s![1..27, 3..39]);
        for (a, b) in plane.iter().zip(want.iter()) {
            assert_eq!(*a, b.clamp(0.0, 1.0));
        }
    }
    let (_, clipped) =
        ipsf_core::io::dng::decode_dng_with_clipping(&bytes, &p, &Limits::default()).unwrap();
    assert_eq!(clipped.dim(), (26, 36));
}

#[test]
fn linear_raw_matches_the_reader_at_every_pixel() {
    let p = data("linear_raw.dng");
    let bytes = std::fs::read(&p).unwrap();
    let DngRaw::Linear(l) = read_dng_raw(&bytes, &p, &Limits::default()).unwrap() else {
        panic!("a LinearRaw file reads as linear RGB");
    };
    assert_eq!(l.black, [120.0; 3]);
    assert_eq!(l.white, 16383.0);
    for (g, w) in l.wb.iter().zip([1.0 / 0.6, 1.0, 1.0 / 0.75]) {
        assert!((g - w).abs() < 1e-4, "{:?}", l.wb);
    }
    // Interleaved as the expected (H, W, 3) array.
    let (h, w) = l.rgb.dim();
    let mut v = Vec::with_capacity(h * w * 3);
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                v.push(l.rgb.planes()[c][[y, x]]);
            }
        }
    }
    let worst = worst_difference("linear_raw", &[h, w, 3], v.iter());
    eprintln!("linear_raw: largest difference {worst:.1e}");
    assert!(worst < 1e-6, "worst {worst}");
    // read_image returns it as it is (no demosaicing), and read_mosaic
    // refuses it by name.
    let img = read_image(&p, &Limits::default()).unwrap();
    assert_eq!(img, l.rgb);
    let e = read_mosaic(&bytes, &p, &Limits::default()).unwrap_err();
    assert!(e.to_string().contains("LinearRaw"), "{e}");
    let (_, clipped) =
        ipsf_core::io::dng::decode_dng_with_clipping(&bytes, &p, &Limits::default()).unwrap();
    assert!(clipped[[0, 0]] && !clipped[[h - 1, w - 1]]);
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
    assert_eq!(m.data.dim(), (30, 46));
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
    assert_eq!(img.dim(), (32, 48));
    // The fixture scene is R = 0.2 + 0.5 x / w (linear light) away from the
    // clipped corner; demosaicing reproduces the ramp up to the raw
    // quantisation (one level in 16383) and interpolation at the border.
    let r = &img.planes()[0];
    for y in 12..28 {
        for x in 16..44 {
            let want = 0.2 + 0.5 * x as f32 / 48.0;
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

/// A lossless-JPEG strip whose first frame header fits its strip but which
/// hides a second one, declaring 975 million samples, in the bytes after
/// its Huffman table (found by the `dng` fuzz target: rawler's parser reads
/// that header and asked for 1.9 GB) is refused before rawler runs.
#[test]
fn a_hidden_lossless_jpeg_frame_is_refused() {
    let f = "bad_ljpeg_hidden_frame.dng";
    let e = read_image(data(f), &Limits::default()).unwrap_err();
    let m = one_line_format_error(&e, &data(f).display().to_string());
    assert!(m.contains("declares") && m.contains("samples"), "{m}");
}

#[test]
fn unsupported_filter_arrays_and_layouts_are_refused() {
    for (f, needle) in [
        ("bad_cfa_rgbg.dng", "colour filter array"),
        ("bad_cfa_3x3.dng", "a 3 x 3 pattern"),
        ("bad_cfa_xtrans.dng", "a 6 x 6 pattern (X-Trans)"),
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

/// `bytes` with the value of the first IFD entry of `tag` (SHORT, count 1,
/// little-endian, as tools/dng_fixtures.py writes them) set to `value`.
fn with_short_tag(mut bytes: Vec<u8>, tag: u16, value: u16) -> Vec<u8> {
    let mut entry = tag.to_le_bytes().to_vec();
    entry.extend_from_slice(&[3, 0, 1, 0, 0, 0]);
    let at = bytes
        .windows(entry.len())
        .position(|w| w == entry.as_slice())
        .expect("the tag is in the file");
    bytes[at + 8..at + 10].copy_from_slice(&value.to_le_bytes());
    bytes
}

/// Lossy DNG (Compression 34892, 8-bit baseline JPEG tiles of a LinearRaw
/// image in the SubIFD of a preview, LinearizationTable to 16 bits, chroma
/// 4:4:4 and 4:2:0): the values the DNG definitions give to the samples
/// libjpeg-turbo (Pillow) decodes from each tile, to f32 rounding (the
/// tiles are decoded by io::dct, which follows libjpeg-turbo's arithmetic;
/// the `image` crate's decoder, rawler's, was 1.07e-2 and 2.44e-2 away).
/// LibRaw's values are 1.4e-2 and 1.7e-2 from them (one and two 8-bit
/// levels at the table's steepest point, times the white balance).
#[test]
fn lossy_dng_matches_libjpeg() {
    for name in ["lossy_linear_raw", "lossy_linear_raw_420"] {
        let p = data(&format!("{name}.dng"));
        let raw = read_dng_raw(&std::fs::read(&p).unwrap(), &p, &Limits::default()).unwrap();
        let DngRaw::Linear(l) = raw else {
            panic!("{name}: a LinearRaw image")
        };
        let (h, w) = l.rgb.dim();
        assert_eq!((h, w), (32, 48), "{name}");
        let planes = l.rgb.planes();
        let v: Vec<f32> = (0..h * w * 3)
            .map(|k| planes[k % 3][[k / 3 / w, k / 3 % w]])
            .collect();
        let worst = worst_difference(name, &[h, w, 3], v.iter());
        eprintln!("{name}: largest difference {worst:.2e}");
        assert!(worst < 1e-6, "{name}: {worst}");
    }
}

/// 12-bit extended-sequential DCT JPEG tiles in Compression 7 (the lossy
/// modes of cinema cameras; each 16 x 16 tile one frame of 8 lines of 32
/// samples, written by libjpeg-turbo through imagecodecs at quality 90):
/// the photosites libjpeg-turbo decodes from each tile, scaled by the
/// levels and white balance, to f32 rounding (io::dct follows its 12-bit
/// islow IDCT; with an f64 IDCT they were one level, 5.2e-4, apart).
/// LibRaw 0.22.2 reads such a file as lossless and is wrong by up to 1.0.
#[test]
fn twelve_bit_dct_tiles_match_libjpeg() {
    let m = mosaic("gbrg_dct12_tiles");
    assert_eq!((m.cfa, m.white), (Cfa::Gbrg, 4095.0));
    let worst = worst_difference("gbrg_dct12_tiles", m.data.shape(), m.data.iter());
    eprintln!("gbrg_dct12_tiles: largest difference {worst:.2e}");
    assert!(worst < 1e-6, "{worst}");
}

/// JPEG XL tiles (DNG 1.7) at 10 bits per sample, as recent phones write
/// them (written by libjxl through imagecodecs, tools/dng_fixtures.py), are
/// refused by name before rawler's decoder, which renders 8- and 16-bit
/// JPEG XL only, is reached (16-bit tiles decode: `rggb_jxl_tiles` above);
/// a tile whose header is not JPEG XL is refused too.
#[test]
fn ten_bit_jpeg_xl_tiles_are_refused_by_name() {
    let bytes = std::fs::read(data("bad_jxl_10bit.dng")).unwrap();
    let e = decode_image_bytes(&bytes, ImageFormat::Dng, "x.dng", &Limits::default()).unwrap_err();
    let m = one_line_format_error(&e, "x.dng");
    assert!(
        m.contains(
            "JPEG XL tile or strip 0: 10-bit samples; JPEG XL raw data are read at 8 and 16"
        ),
        "{m}"
    );
    let bytes = with_short_tag(std::fs::read(data("rggb.dng")).unwrap(), 259, 52546);
    let e = decode_image_bytes(&bytes, ImageFormat::Dng, "y.dng", &Limits::default()).unwrap_err();
    let m = one_line_format_error(&e, "y.dng");
    assert!(
        m.contains("JPEG XL tile or strip 0: not a JPEG XL stream"),
        "{m}"
    );
}

#[test]
fn a_lossy_dng_without_jpeg_tiles_is_refused_by_name() {
    let bytes = with_short_tag(std::fs::read(data("rggb.dng")).unwrap(), 259, 34892);
    let e = decode_image_bytes(&bytes, ImageFormat::Dng, "l.dng", &Limits::default()).unwrap_err();
    let m = one_line_format_error(&e, "l.dng");
    assert!(m.contains("is not a lossy JPEG stream"), "{m}");
}

/// The error reading fixture `name` with its first JPEG frame header (marker
/// `sof`) claiming 65535 x 65535 samples per component.
fn huge_frame_error(name: &str, sof: u8) -> String {
    let mut bytes = std::fs::read(data(name)).unwrap();
    let at = bytes
        .windows(2)
        .position(|w| w == [0xFF, sof])
        .expect("a JPEG frame header");
    bytes[at + 5..at + 9].copy_from_slice(&[0xFF, 0xFF, 0xFF, 0xFF]);
    let e = decode_image_bytes(&bytes, ImageFormat::Dng, "t.dng", &Limits::default()).unwrap_err();
    one_line_format_error(&e, "t.dng")
}

#[test]
fn a_lossy_jpeg_tile_declaring_a_huge_frame_is_refused_before_decoding() {
    // The first tile's baseline frame header claims 65535 x 65535 x 3
    // samples for a 16 x 16 tile.
    let m = huge_frame_error("lossy_linear_raw.dng", 0xC0);
    assert!(
        m.contains("lossy-JPEG tile or strip 0 declares 12884508675 samples"),
        "{m}"
    );
}

#[test]
fn a_lossless_jpeg_tile_declaring_a_huge_frame_is_refused_before_decoding() {
    // The first tile's frame header claims 65535 x 65535 x 2 samples (8 GB
    // as rawler would allocate it) for a 16 x 16 tile.
    let m = huge_frame_error("bggr_ljpeg_tiles.dng", 0xC3);
    assert!(m.contains("declares 8589672450 samples"), "{m}");
}

#[test]
fn a_tile_over_the_pixel_limit_is_refused() {
    // TileWidth = 65535 for a 48-wide image: a tile over the 1000-pixel limit.
    let bytes = std::fs::read(data("bggr_ljpeg_tiles.dng")).unwrap();
    let mut entry = 322u16.to_le_bytes().to_vec();
    entry.extend_from_slice(&[4, 0, 1, 0, 0, 0]);
    let at = bytes
        .windows(entry.len())
        .position(|w| w == entry.as_slice())
        .expect("TileWidth");
    let mut bytes = bytes;
    bytes[at + 8..at + 12].copy_from_slice(&65535u32.to_le_bytes());
    let small = Limits {
        max_pixels: 100_000,
        ..Limits::BUILTIN
    };
    let e = decode_image_bytes(&bytes, ImageFormat::Dng, "t.dng", &small).unwrap_err();
    assert!(matches!(e, Error::TooLarge { .. }), "{e}");
}
