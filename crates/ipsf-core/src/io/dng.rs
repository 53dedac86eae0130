//! DNG (Adobe Digital Negative) input: raw Bayer or linear data to linear
//! RGB.
//!
//! The file is parsed and its raw image decompressed by the `rawler` crate
//! (uncompressed strips and tiles, lossless JPEG strips and tiles, lossy
//! JPEG tiles, 8- and 16-bit JPEG XL tiles; also deflate, which no fixture
//! here tests). Compression 7 tiles or strips that hold sequential DCT
//! JPEG (12-bit, the lossy modes of cinema cameras) are decoded here
//! ([`super::dct`], libjpeg-turbo's arithmetic) into an uncompressed copy
//! of the file that rawler reads. rawler is LGPL-2.1 licensed, so it is an
//! optional dependency behind the `dng` cargo feature (on by default in
//! the `ipsf` command; see the README on what that means for
//! redistribution). Without the feature, reading a `.dng` file is an error
//! that says so. Before rawler sees the file, its TIFF structure is walked
//! here and every image, tile and strip it announces is checked against
//! the limits, and so is the frame size each JPEG (lossless or lossy) or
//! JPEG XL tile or strip declares (rawler allocates what they say); JPEG XL
//! at other depths than 8 and 16 bits (10-bit phone files) is refused by
//! name there, before rawler's decoder would stop on it.
//!
//! # From raw values to linear RGB
//!
//! For the raw value `v` (after the LinearizationTable, if any) of a pixel
//! whose filter colour is `c` (its place in the 2 x 2 tile `q`):
//!
//! 1. `u = (v - black[q]) / (white - black[q])`, with `black` the DNG
//!    `BlackLevel` (per tile position when `BlackLevelRepeatDim` is 2 x 2,
//!    one value when it is 1 x 1) and `white` the `WhiteLevel` (default
//!    `2^BitsPerSample - 1`);
//! 2. white balance as shot: `u *= wb[c]` with `wb[c] = 1 / AsShotNeutral[c]`,
//!    scaled so the smallest factor is 1 (`wb = 1` without the tag);
//! 3. clip to `[0, 1]`, as dcraw's default highlight mode does: a pixel at
//!    the white level is at 1 (saturated) in every channel it touches, and
//!    white balance does not push unclipped colours past it;
//! 4. demosaic with Malvar-He-Cutler ([`crate::demosaic::malvar_he_cutler`])
//!    and clip to `[0, 1]` again (the filters' negative taps can overshoot).
//!
//! A LinearRaw DNG (PhotometricInterpretation 34892, three samples per
//! pixel) takes steps 1 to 3 per sample, `c` being the sample's channel and
//! `black[c]` its level; it is not demosaiced.
//!
//! The result is in the camera's own linear RGB (no colour matrix is
//! applied: deblurring needs linear light, not a particular colour space),
//! cropped to the DNG `ActiveArea` when the file has one (the CFA and
//! black-level patterns start at its top-left corner, as the DNG
//! specification defines them), then to the `DefaultCropOrigin` and
//! `DefaultCropSize` (relative to the active area) after demosaicing, so
//! that the crop's border pixels are interpolated from their neighbours.
//! Only 2 x 2 Bayer mosaics (RGGB, BGGR, GRBG, GBRG) and LinearRaw images
//! are accepted; X-Trans and other filter arrays and other sample counts
//! are refused with one-line errors that name them. Lossy DNG (Compression
//! 34892: 8-bit baseline JPEG tiles of a LinearRaw image, as Adobe's
//! converter writes them, in a SubIFD) has its sequential tiles decoded
//! here as libjpeg-turbo decodes them ([`super::dct::decode_rgb8`]) into
//! the uncompressed copy rawler reads (progressive tiles are left to
//! rawler and the `image` crate, whose decoder was one or two 8-bit levels
//! from libjpeg's on sequential tiles).

use std::path::Path;

use crate::demosaic::Cfa;
use crate::{Error, Image, Limits, Plane, Result};

/// What a DNG's raw image holds, after black/white scaling and white
/// balance, before demosaicing.
#[derive(Clone, Debug, PartialEq)]
pub struct Mosaic {
    /// Scaled, white-balanced and clipped values in `[0, 1]`, `[y][x]`.
    pub data: Plane,
    /// The colour filter pattern of `data` (its origin is the top-left of
    /// the active area, as the DNG specification defines it).
    pub cfa: Cfa,
    /// Black level per tile position, in reading order, raw units.
    pub black: [f32; 4],
    /// White level, raw units.
    pub white: f32,
    /// White-balance factors applied to R, G, B (smallest 1).
    pub wb: [f32; 3],
    /// The DNG default crop inside `data`, if the file has one that is not
    /// the whole of it.
    pub default_crop: Option<Crop>,
}

/// A rectangle of photosites or pixels: rows `y..y + height`, columns
/// `x..x + width`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Crop {
    pub y: usize,
    pub x: usize,
    pub height: usize,
    pub width: usize,
}

/// What a LinearRaw DNG holds, after black/white scaling and white balance.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearRaw {
    /// Scaled, white-balanced and clipped R, G, B values in `[0, 1]`.
    pub rgb: Image,
    /// Black level per sample (R, G, B), raw units.
    pub black: [f32; 3],
    /// White level, raw units.
    pub white: f32,
    /// White-balance factors applied to R, G, B (smallest 1).
    pub wb: [f32; 3],
    /// The DNG default crop inside `rgb`, if the file has one that is not
    /// the whole of it.
    pub default_crop: Option<Crop>,
}

/// The raw image of a DNG: a Bayer mosaic or linear RGB.
#[derive(Clone, Debug, PartialEq)]
pub enum DngRaw {
    Mosaic(Mosaic),
    Linear(LinearRaw),
}

/// Decodes a DNG file held in memory to linear RGB (see the module docs).
/// `path` only labels errors.
///
/// # Errors
/// [`Error::Format`] for a file that is not a readable DNG, is truncated,
/// or has an unsupported filter array or layout; [`Error::TooLarge`] when
/// the raw image exceeds `limits` (checked from the metadata, before the
/// pixels are decoded).
pub fn decode_dng(bytes: &[u8], path: &Path, limits: &Limits) -> Result<Image> {
    decode_dng_with_clipping(bytes, path, limits).map(|(img, _)| img)
}

/// Half-width of the Malvar-He-Cutler filters (5 x 5): how far a photosite
/// reaches into the demosaiced image.
const DEMOSAIC_REACH_PX: usize = 2;

/// [`decode_dng`], and the pixels whose values depend on a clipped
/// photosite: a photosite is clipped when its scaled, white-balanced value
/// reached 1 (at or above the white level, or pushed past it by the white
/// balance: step 3 of the module docs), and every demosaiced pixel within
/// the filters' 5 x 5 support of one is marked, in all three channels
/// (each filter mixes the colours of its support).
///
/// # Errors
/// As [`decode_dng`].
pub fn decode_dng_with_clipping(
    bytes: &[u8],
    path: &Path,
    limits: &Limits,
) -> Result<(Image, ndarray::Array2<bool>)> {
    decode_dng_with_sensor(bytes, path, limits).map(|(img, clipped, _)| (img, clipped))
}

/// The photosites behind a decoded DNG image: what a noise model at the
/// photosites needs (the noise of a demosaiced image is not white and not
/// the sensor's).
#[derive(Clone, Debug, PartialEq)]
pub struct Sensor {
    /// White-balance factors applied to R, G, B (smallest 1): a value `v`
    /// on the raw `[0, 1]` scale (step 1 of the module docs) is `wb[c] v`
    /// in the decoded image.
    pub wb: [f32; 3],
    /// For a Bayer DNG: the scaled, white-balanced and clipped photosites of
    /// the active area ([`Mosaic::data`]) and their pattern; `None` for a
    /// LinearRaw DNG, whose decoded samples are its photosites' own values.
    pub mosaic: Option<(Plane, Cfa)>,
}

/// [`decode_dng_with_clipping`], and the [`Sensor`] the image came from.
///
/// # Errors
/// As [`decode_dng`].
pub fn decode_dng_with_sensor(
    bytes: &[u8],
    path: &Path,
    limits: &Limits,
) -> Result<(Image, ndarray::Array2<bool>, Sensor)> {
    let (img, clipped, crop, sensor) = match read_dng_raw(bytes, path, limits)? {
        DngRaw::Mosaic(m) => {
            let mut img = crate::demosaic::malvar_he_cutler(&m.data, m.cfa)
                .map_err(|e| Error::format(path, e.to_string()))?;
            for p in img.planes_mut() {
                p.mapv_inplace(|v| v.clamp(0.0, 1.0));
            }
            let clipped = dilate(&m.data.mapv(|v| v >= 1.0), DEMOSAIC_REACH_PX);
            let sensor = Sensor {
                wb: m.wb,
                mosaic: Some((m.data, m.cfa)),
            };
            (img, clipped, m.default_crop, sensor)
        }
        DngRaw::Linear(l) => {
            let (h, w) = l.rgb.dim();
            let planes = l.rgb.planes();
            let clipped = ndarray::Array2::from_shape_fn((h, w), |(y, x)| {
                planes.iter().any(|p| p[[y, x]] >= 1.0)
            });
            let sensor = Sensor {
                wb: l.wb,
                mosaic: None,
            };
            (l.rgb, clipped, l.default_crop, sensor)
        }
    };
    Ok(match crop {
        None => (img, clipped, sensor),
        Some(c) => {
            let rows = c.y..c.y + c.height;
            let cols = c.x..c.x + c.width;
            let planes = img
                .planes()
                .iter()
                .map(|p| p.slice(ndarray::s![rows.clone(), cols.clone()]).to_owned())
                .collect();
            (
                Image::from_planes(planes),
                clipped.slice(ndarray::s![rows, cols]).to_owned(),
                sensor,
            )
        }
    })
}

/// `mask` dilated by a square of half-width `r` (Chebyshev distance <= r),
/// as two separable passes of a running count.
fn dilate(mask: &ndarray::Array2<bool>, r: usize) -> ndarray::Array2<bool> {
    let (h, w) = mask.dim();
    let pass = |src: &ndarray::Array2<bool>, along_rows: bool| {
        let mut out = ndarray::Array2::from_elem((h, w), false);
        let (outer, inner) = if along_rows { (h, w) } else { (w, h) };
        for a in 0..outer {
            let at = |b: usize| if along_rows { (a, b) } else { (b, a) };
            // Last set index seen, so "a set index within r" is one comparison.
            let mut last: Option<usize> = None;
            let mut next = (0..inner).find(|&b| src[at(b)]);
            for b in 0..inner {
                if src[at(b)] {
                    last = Some(b);
                }
                if next.is_some_and(|n| n < b) {
                    next = (b..inner).find(|&c| src[at(c)]);
                }
                let near_last = last.is_some_and(|l| b - l <= r);
                let near_next = next.is_some_and(|n| n - b <= r);
                out[at(b)] = near_last || near_next;
            }
        }
        out
    };
    pass(&pass(mask, true), false)
}

/// Reads a DNG's Bayer mosaic, scaled to `[0, 1]` and white-balanced
/// (steps 1 to 3 of the module docs).
///
/// # Errors
/// As [`decode_dng`], and [`Error::Format`] for a LinearRaw DNG (it holds
/// no mosaic; [`read_dng_raw`] reads it).
pub fn read_mosaic(bytes: &[u8], path: &Path, limits: &Limits) -> Result<Mosaic> {
    match read_dng_raw(bytes, path, limits)? {
        DngRaw::Mosaic(m) => Ok(m),
        DngRaw::Linear(_) => Err(Error::format(
            path,
            "a LinearRaw DNG (already demosaiced) holds no Bayer mosaic",
        )),
    }
}

/// Reads a DNG's raw image: a Bayer mosaic or LinearRaw RGB, scaled to
/// `[0, 1]` and white-balanced (steps 1 to 3 of the module docs), cropped
/// to the active area, with the default crop to apply after demosaicing.
///
/// # Errors
/// As [`decode_dng`].
#[cfg(feature = "dng")]
pub fn read_dng_raw(bytes: &[u8], path: &Path, limits: &Limits) -> Result<DngRaw> {
    use rawler::RawImageData;
    use rawler::decoders::RawDecodeParams;
    use rawler::rawimage::RawPhotometricInterpretation;
    use rawler::rawsource::RawSource;

    let fmt = |m: String| Error::format(path, m);
    if bytes.len() < 8 || !(bytes.starts_with(b"II*\0") || bytes.starts_with(b"MM\0*")) {
        return Err(fmt("not a DNG file (no TIFF header)".into()));
    }
    // Every image the file holds is checked against the limits here, from
    // the tags, before rawler allocates anything.
    let images =
        check_tiff_structure(bytes).map_err(|m| fmt(format!("not a readable DNG file: {m}")))?;
    for im in &images {
        if !matches!(im.samples, 1 | 3) {
            return Err(fmt(format!(
                "unsupported DNG layout: {} samples per pixel (Bayer mosaics have 1, LinearRaw 3)",
                im.samples
            )));
        }
        super::raster::check_pixels(path, u64::from(im.width), u64::from(im.height), limits)?;
        if let Some((tw, th)) = im.tile {
            super::raster::check_pixels(path, u64::from(tw), u64::from(th), limits)?;
        }
        if let Some(m) = &im.block_error {
            return Err(fmt(format!("not a readable DNG file: {m}")));
        }
    }
    // The raw image rawler decodes: the first IFD marked as the main image.
    if let Some(raw_ifd) = images.iter().find(|im| im.main) {
        if let Some((r, c)) = raw_ifd.cfa_dim.filter(|&d| d != (2, 2)) {
            let what = if (r, c) == (6, 6) { " (X-Trans)" } else { "" };
            return Err(fmt(format!(
                "unsupported colour filter array: a {r} x {c} pattern{what}; need a 2 x 2 \
                 Bayer pattern (RGGB, BGGR, GRBG or GBRG)"
            )));
        }
    }
    // rawler applies a LinearizationTable with dithering between its
    // entries; the DNG specification maps each stored value to its entry.
    // So the table's tag is renamed (to a tag no reader knows) in a copy
    // that rawler decodes, and the exact lookup is done here.
    let main = images.iter().find(|im| im.main);
    let table = main.and_then(|im| im.linearization.clone());
    let dct = main.and_then(|im| im.dct.as_ref());
    let le = bytes.starts_with(b"II");
    let mut copy = None;
    if let Some((entry, _)) = &table {
        let renamed = if le {
            UNKNOWN_TAG.to_le_bytes()
        } else {
            UNKNOWN_TAG.to_be_bytes()
        };
        let c = copy.get_or_insert_with(|| bytes.to_vec());
        c[*entry..*entry + 2].copy_from_slice(&renamed);
    }
    if let Some(layout) = dct {
        let c = copy.get_or_insert_with(|| bytes.to_vec());
        decode_dct_blocks(c, layout, le)
            .map_err(|m| fmt(format!("not a readable DNG file: {m}")))?;
    }
    let to_decode = copy.as_deref().unwrap_or(bytes);
    let src = RawSource::new_from_slice(to_decode);
    let params = RawDecodeParams::default();
    let mut raw = quiet_panics(|| rawler::decode(&src, &params))
        .map_err(|e| fmt(format!("not a readable DNG file: {}", one_line(&e))))?;
    if let Some((_, table)) = &table {
        match &mut raw.data {
            RawImageData::Integer(v) => {
                let last = table.len() - 1;
                v.iter_mut()
                    .for_each(|s| *s = table[usize::from(*s).min(last)]);
            }
            RawImageData::Float(_) => {
                return Err(fmt(
                    "a LinearizationTable with floating-point samples; the table applies to \
                     integer samples"
                        .into(),
                ));
            }
        }
    }
    let linear = match (&raw.photometric, raw.cpp) {
        (RawPhotometricInterpretation::Cfa(_), 1) => false,
        (RawPhotometricInterpretation::LinearRaw, 3) => true,
        (RawPhotometricInterpretation::Cfa(_) | RawPhotometricInterpretation::LinearRaw, n) => {
            return Err(fmt(format!(
                "unsupported DNG layout: {n} samples per pixel (Bayer mosaics have 1, LinearRaw 3)"
            )));
        }
        (other, _) => {
            return Err(fmt(format!(
                "unsupported DNG photometric interpretation {other:?}; only CFA (Bayer) and \
                 LinearRaw data are read"
            )));
        }
    };
    let cfa = match &raw.photometric {
        RawPhotometricInterpretation::Cfa(c) => {
            let rc = &c.cfa;
            let tile = [
                rc.color_at(0, 0),
                rc.color_at(0, 1),
                rc.color_at(1, 0),
                rc.color_at(1, 1),
            ];
            match (rc.width, rc.height, Cfa::from_tile(tile)) {
                (2, 2, Some(cfa)) => Some(cfa),
                _ => {
                    return Err(fmt(format!(
                        "unsupported colour filter array '{}' ({} x {}); need a 2 x 2 Bayer \
                         pattern (RGGB, BGGR, GRBG or GBRG)",
                        rc.name, rc.width, rc.height
                    )));
                }
            }
        }
        _ => None,
    };
    let (w, h, cpp) = (raw.width, raw.height, raw.cpp);
    let values: Vec<f32> = match &raw.data {
        RawImageData::Integer(v) => v.iter().map(|&s| f32::from(s)).collect(),
        RawImageData::Float(v) => v.clone(),
    };
    if values.len() != w * h * cpp {
        return Err(fmt(format!(
            "DNG raw data hold {} samples, expected {w} x {h} x {cpp}",
            values.len()
        )));
    }
    // Black level at each tile position (reading order) and sample.
    let bl = &raw.blacklevel;
    let black_at = |y: usize, x: usize, c: usize| -> f32 {
        if bl.levels.is_empty() || bl.width == 0 || bl.height == 0 {
            0.0
        } else {
            let i = ((y % bl.height) * bl.width + (x % bl.width)) * bl.cpp.max(1) + c;
            bl.levels.get(i).map_or(0.0, |r| r.as_f32())
        }
    };
    let white = match dct {
        // The copy's samples are 16-bit: without a WhiteLevel tag the
        // default is the file's own depth's.
        Some(l) if !l.has_white_level => ((1u64 << l.bits.min(16)) - 1) as f32,
        _ => raw.whitelevel.0.first().copied().unwrap_or(u16::MAX as u32) as f32,
    };
    let neutral_wb = raw.wb_coeffs;
    let mut wb = [1.0f32; 3];
    if neutral_wb[..3].iter().all(|v| v.is_finite() && *v > 0.0) {
        let min = neutral_wb[..3]
            .iter()
            .cloned()
            .fold(f32::INFINITY, f32::min);
        for c in 0..3 {
            wb[c] = neutral_wb[c] / min;
        }
    }
    // Crop to the active area.
    let (y0, x0, ch, cw) = match raw.active_area {
        Some(r) if r.d.w >= 3 && r.d.h >= 3 && r.p.x + r.d.w <= w && r.p.y + r.d.h <= h => {
            (r.p.y, r.p.x, r.d.h, r.d.w)
        }
        _ => (0, 0, h, w),
    };
    if ch < 3 || cw < 3 {
        return Err(fmt(format!("DNG raw image of {cw} x {ch} is too small")));
    }
    // The default crop, which rawler gives in the full frame's coordinates;
    // one that does not lie inside the active area is ignored (as the
    // specification's readers do with an invalid crop).
    let default_crop = raw.crop_area.and_then(|r| {
        let (cy, cx) = (r.p.y.checked_sub(y0)?, r.p.x.checked_sub(x0)?);
        let fits = r.d.h >= 3 && r.d.w >= 3 && cy + r.d.h <= ch && cx + r.d.w <= cw;
        let whole = (cy, cx, r.d.h, r.d.w) == (0, 0, ch, cw);
        (fits && !whole).then_some(Crop {
            y: cy,
            x: cx,
            height: r.d.h,
            width: r.d.w,
        })
    });
    if linear {
        let black = [black_at(0, 0, 0), black_at(0, 0, 1), black_at(0, 0, 2)];
        if black.iter().any(|&b| !(b.is_finite() && b < white)) {
            return Err(fmt(format!(
                "DNG black level {black:?} is not below the white level {white}"
            )));
        }
        let planes = (0..3)
            .map(|c| {
                let k = wb[c] / (white - black[c]);
                Plane::from_shape_fn((ch, cw), |(y, x)| {
                    let v = values[((y0 + y) * w + x0 + x) * 3 + c];
                    ((v - black[c]) * k).clamp(0.0, 1.0)
                })
            })
            .collect();
        return Ok(DngRaw::Linear(LinearRaw {
            rgb: Image::from_planes(planes),
            black,
            white,
            wb,
            default_crop,
        }));
    }
    let cfa = cfa.expect("a CFA image has its pattern");
    let black = [
        black_at(0, 0, 0),
        black_at(0, 1, 0),
        black_at(1, 0, 0),
        black_at(1, 1, 0),
    ];
    if black.iter().any(|&b| !(b.is_finite() && b < white)) {
        return Err(fmt(format!(
            "DNG black level {black:?} is not below the white level {white}"
        )));
    }
    // The DNG specification puts the origin of CFAPattern and of the
    // BlackLevel repeat pattern at the top-left corner of the ActiveArea.
    // rawler reports the CFA from the full frame's corner (it shifts the
    // tag's pattern by the crop), so it is shifted back; the black levels
    // are as the tag gives them.
    let cfa = cfa.shifted(y0, x0);
    let mut gain = [[0.0f32; 2]; 4];
    for (q, g) in gain.iter_mut().enumerate() {
        let (ty, tx) = (q / 2, q % 2);
        let b = black[q];
        let c = cfa.colour_at(ty, tx);
        *g = [b, wb[c] / (white - b)];
    }
    let mut data = Plane::zeros((ch, cw));
    for (y, mut row) in data.rows_mut().into_iter().enumerate() {
        let src = &values[(y0 + y) * w + x0..(y0 + y) * w + x0 + cw];
        for (x, (o, &v)) in row.iter_mut().zip(src).enumerate() {
            let [b, k] = gain[(y & 1) * 2 + (x & 1)];
            *o = ((v - b) * k).clamp(0.0, 1.0);
        }
    }
    Ok(DngRaw::Mosaic(Mosaic {
        data,
        cfa,
        black,
        white,
        wb,
        default_crop,
    }))
}

/// Without the `dng` feature: an error saying DNG support is not built in.
///
/// # Errors
/// Always [`Error::Format`].
#[cfg(not(feature = "dng"))]
pub fn read_dng_raw(_bytes: &[u8], path: &Path, _limits: &Limits) -> Result<DngRaw> {
    Err(Error::format(
        path,
        "DNG input is not built into this ipsf (enable the cargo feature `dng`)",
    ))
}

/// What [`check_tiff_structure`] found out about one IFD that holds an
/// image.
#[cfg(feature = "dng")]
#[derive(Debug)]
struct IfdImage {
    width: u32,
    height: u32,
    samples: u32,
    /// `(TileWidth, TileLength)` of a tiled image.
    tile: Option<(u32, u32)>,
    /// NewSubFileType 0: a main image (rawler decodes the first such).
    main: bool,
    /// CFARepeatPatternDim (rows, columns).
    cfa_dim: Option<(u32, u32)>,
    /// Why a tile or strip cannot be decoded within its bounds, if so.
    block_error: Option<String>,
    /// The LinearizationTable entry: its offset in the file (of the
    /// 12-byte entry) and its values.
    linearization: Option<(usize, Vec<u16>)>,
    /// Sequential DCT JPEG tiles or strips decoded here, not by rawler
    /// (Compression 7 holding them in the lossy modes of cinema cameras,
    /// and sequential lossy-DNG tiles): what decoding them needs.
    dct: Option<DctLayout>,
}

/// Where a DNG's DCT JPEG tiles or strips and the tags that describe them
/// are: [`decode_dct_blocks`] decodes the blocks and writes a copy of the
/// file with them uncompressed, for rawler.
#[cfg(feature = "dng")]
#[derive(Debug)]
struct DctLayout {
    /// Compression 34892: 8-bit baseline JPEG of YCbCr colour (or grey),
    /// decoded to RGB as libjpeg does ([`super::dct::decode_rgb8`]);
    /// otherwise Compression 7's raw components ([`super::dct::decode`]).
    lossy: bool,
    /// `(offset, length)` of each tile or strip.
    blocks: Vec<(usize, usize)>,
    /// Samples each tile or strip holds.
    block_samples: u64,
    /// File offsets of the 12-byte entries of BitsPerSample, Compression,
    /// the tile or strip offsets and their byte counts.
    bits_entry: usize,
    compression_entry: usize,
    offsets_entry: usize,
    counts_entry: usize,
    /// BitsPerSample as the file gives it (the default white level is
    /// `2^bits - 1` when there is no WhiteLevel tag).
    bits: u32,
    has_white_level: bool,
}

/// Decodes the DCT JPEG tiles or strips of `layout` ([`super::dct::decode`]
/// for Compression 7, [`super::dct::decode_rgb8`] for 34892) and makes `file` (a copy of the DNG) describe them uncompressed: the
/// decoded samples, 16 bits each in the file's byte order and in the order
/// the frame gives them (a tile's frame need not have the tile's shape,
/// only its count of samples), are appended; the offsets and byte counts
/// become LONG arrays pointing at them; Compression becomes 1 and
/// BitsPerSample 16 (the default white level is kept by the caller).
///
/// # Errors
/// A one-line message for a block that does not decode or whose frame does
/// not hold its tile's or strip's count of samples.
#[cfg(feature = "dng")]
fn decode_dct_blocks(
    file: &mut Vec<u8>,
    layout: &DctLayout,
    le: bool,
) -> std::result::Result<(), String> {
    let u16b = |v: u16| if le { v.to_le_bytes() } else { v.to_be_bytes() };
    let u32b = |v: u32| if le { v.to_le_bytes() } else { v.to_be_bytes() };
    let offset =
        |n: usize| u32::try_from(n).map_err(|_| "the decoded file exceeds 4 GB".to_string());
    let mut at = Vec::with_capacity(layout.blocks.len());
    let mut len = Vec::with_capacity(layout.blocks.len());
    for (i, &(o, n)) in layout.blocks.iter().enumerate() {
        let block = &file[o..o + n];
        let samples: Vec<u16> = if layout.lossy {
            // The tile's pixels, their channels interleaved as the tile holds them.
            super::dct::decode_rgb8(block, layout.block_samples).map(|(w, h, planes)| {
                (0..w * h)
                    .flat_map(|k| planes.iter().map(move |p| u16::from(p[k])))
                    .collect()
            })
        } else {
            super::dct::decode(block, layout.block_samples)
        }
        .map_err(|m| format!("DCT JPEG tile or strip {i}: {m}"))?;
        if samples.len() as u64 != layout.block_samples {
            return Err(format!(
                "DCT JPEG tile or strip {i} holds {} samples, its tile or strip {}",
                samples.len(),
                layout.block_samples
            ));
        }
        if file.len() % 2 == 1 {
            file.push(0);
        }
        at.push(offset(file.len())?);
        len.push(offset(2 * samples.len())?);
        for v in samples {
            file.extend_from_slice(&u16b(v));
        }
    }
    // An entry's value: inline when it fits in 4 bytes, else a new array.
    let set_longs = |file: &mut Vec<u8>, entry: usize, values: &[u32]| {
        file[entry + 2..entry + 4].copy_from_slice(&u16b(4));
        let count = u32::try_from(values.len()).map_err(|_| "too many blocks".to_string())?;
        file[entry + 4..entry + 8].copy_from_slice(&u32b(count));
        if values.len() == 1 {
            file[entry + 8..entry + 12].copy_from_slice(&u32b(values[0]));
        } else {
            let array = offset(file.len())?;
            for &v in values {
                file.extend_from_slice(&u32b(v));
            }
            file[entry + 8..entry + 12].copy_from_slice(&u32b(array));
        }
        Ok::<(), String>(())
    };
    set_longs(file, layout.offsets_entry, &at)?;
    set_longs(file, layout.counts_entry, &len)?;
    // Compression 1 (SHORT, inline); BitsPerSample 16 for every sample.
    let c = layout.compression_entry;
    file[c + 2..c + 4].copy_from_slice(&u16b(3));
    file[c + 4..c + 8].copy_from_slice(&u32b(1));
    file[c + 8..c + 12].copy_from_slice(&[u16b(1), [0, 0]].concat());
    let e = layout.bits_entry;
    if e != 0 {
        let read_u32 = |s: &[u8]| {
            let a = [s[0], s[1], s[2], s[3]];
            if le {
                u32::from_le_bytes(a)
            } else {
                u32::from_be_bytes(a)
            }
        };
        let count = read_u32(&file[e + 4..e + 8]) as usize;
        let sixteens: Vec<u8> = (0..count).flat_map(|_| u16b(16)).collect();
        file[e + 2..e + 4].copy_from_slice(&u16b(3));
        if sixteens.len() <= 4 {
            let mut v = sixteens;
            v.resize(4, 0);
            file[e + 8..e + 12].copy_from_slice(&v);
        } else {
            let array = offset(file.len())?;
            file.extend_from_slice(&sixteens);
            file[e + 8..e + 12].copy_from_slice(&u32b(array));
        }
    }
    Ok(())
}

/// The tag a LinearizationTable is renamed to before rawler decodes the
/// file (a private tag number no reader interprets).
#[cfg(feature = "dng")]
const UNKNOWN_TAG: u16 = 65000;

/// The most tiles or strips one image may have.
#[cfg(feature = "dng")]
const MAX_BLOCKS: u64 = 1 << 16;

/// Walks the TIFF structure of a DNG (the IFD chain, SubIFDs and the EXIF
/// IFD) and checks that every entry's data lie inside the file, that the
/// entry types are TIFF 6 types, and that there are at most 64 IFDs of at
/// most 4096 entries. rawler trusts the counts it reads (an entry claiming
/// 2^32 rationals makes it ask for 32 GB, which aborts the process), so
/// this bounds everything it allocates while parsing by the file's size.
/// For every IFD with both dimensions it returns what the caller checks
/// against its limits and supported layouts ([`IfdImage`]), having
/// checked that the tile and strip counts match the image (at most
/// [`MAX_BLOCKS`]) and that each JPEG (lossless or lossy) tile or strip declares a
/// frame no larger than its tile or strip (rawler allocates the frame the
/// JPEG header declares).
#[cfg(feature = "dng")]
fn check_tiff_structure(b: &[u8]) -> std::result::Result<Vec<IfdImage>, String> {
    let le = match b.get(..4) {
        Some(b"II*\0") => true,
        Some(b"MM\0*") => false,
        _ => return Err("no TIFF header".into()),
    };
    let u16_at = |o: usize| -> Option<u32> {
        let s = b.get(o..o + 2)?;
        Some(u32::from(if le {
            u16::from_le_bytes([s[0], s[1]])
        } else {
            u16::from_be_bytes([s[0], s[1]])
        }))
    };
    let u32_at = |o: usize| -> Option<u32> {
        let s = b.get(o..o + 4)?;
        let a = [s[0], s[1], s[2], s[3]];
        Some(if le {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        })
    };
    // Value `i` of an entry of SHORT or LONG type whose data are at `data`.
    let value_at = |typ: u32, data: u64, i: u64| -> Option<u32> {
        match typ {
            3 => u16_at((data + 2 * i) as usize),
            4 | 13 => u32_at((data + 4 * i) as usize),
            _ => None,
        }
    };
    let truncated = || "truncated TIFF structure".to_string();
    let mut pending = vec![u32_at(4).ok_or_else(truncated)? as usize];
    let mut seen = std::collections::HashSet::new();
    let mut images = Vec::new();
    while let Some(off) = pending.pop() {
        if off == 0 {
            continue;
        }
        if !seen.insert(off) {
            return Err(format!("IFD at offset {off} is referenced twice"));
        }
        if seen.len() > 64 {
            return Err("more than 64 IFDs".into());
        }
        let n = u16_at(off).ok_or_else(truncated)? as usize;
        if n == 0 || n > 4096 {
            return Err(format!("IFD at offset {off} has {n} entries"));
        }
        let (mut w, mut h, mut spp, mut subfile, mut compression) = (None, None, 1, 0, 1);
        let (mut tw, mut th, mut rows_per_strip, mut cfa_dim) = (None, None, None, None);
        // Entry offsets of BitsPerSample, Compression, block offsets and
        // counts; BitsPerSample; whether WhiteLevel is given.
        let (mut bits_entry, mut compression_entry, mut offsets_entry, mut counts_entry) =
            (0, 0, 0, 0);
        let (mut bits, mut has_white_level) = (16, false);
        // (type, data offset, count) of the offsets and byte counts.
        let (mut offsets, mut counts) = (None, None);
        let mut linearization = None;
        for k in 0..n {
            let e = off + 2 + 12 * k;
            let tag = u16_at(e).ok_or_else(truncated)?;
            let typ = u16_at(e + 2).ok_or_else(truncated)?;
            let count = u64::from(u32_at(e + 4).ok_or_else(truncated)?);
            let size: u64 = match typ {
                1 | 2 | 6 | 7 => 1,
                3 | 8 => 2,
                4 | 9 | 11 | 13 => 4,
                5 | 10 | 12 => 8,
                _ => return Err(format!("tag {tag} has unknown TIFF type {typ}")),
            };
            let len = count * size;
            let data = if len <= 4 {
                (e + 8) as u64
            } else {
                u64::from(u32_at(e + 8).ok_or_else(truncated)?)
            };
            if data + len > b.len() as u64 {
                return Err(format!(
                    "tag {tag} claims {len} bytes at offset {data}, past the end of the file ({} bytes)",
                    b.len()
                ));
            }
            let first = || {
                value_at(typ, data, 0).ok_or_else(|| format!("tag {tag} is not a SHORT or LONG"))
            };
            match tag {
                // ImageWidth, ImageLength, SamplesPerPixel, NewSubFileType,
                // Compression, RowsPerStrip, TileWidth, TileLength.
                256 => w = Some(first()?),
                257 => h = Some(first()?),
                277 => spp = first()?,
                254 => subfile = first()?,
                259 => {
                    compression = first()?;
                    compression_entry = e;
                }
                278 => rows_per_strip = Some(first()?),
                322 => tw = Some(first()?),
                323 => th = Some(first()?),
                273 | 324 => {
                    offsets = Some((typ, data, count));
                    offsets_entry = e;
                }
                279 | 325 => {
                    counts = Some((typ, data, count));
                    counts_entry = e;
                }
                258 => {
                    bits = first()?;
                    bits_entry = e;
                }
                50717 => has_white_level = true,
                // CFARepeatPatternDim: rows, columns.
                // LinearizationTable: at most 65536 SHORTs (a table for
                // every 16-bit stored value).
                50712 => {
                    if typ != 3 || count == 0 || count > 65536 {
                        return Err(format!(
                            "LinearizationTable of {count} values of TIFF type {typ} (need 1 to \
                             65536 SHORTs)"
                        ));
                    }
                    let table = (0..count)
                        .map(|i| value_at(typ, data, i).map(|v| v as u16))
                        .collect::<Option<Vec<u16>>>()
                        .ok_or_else(truncated)?;
                    linearization = Some((e, table));
                }
                33421 if count == 2 => {
                    cfa_dim = value_at(typ, data, 0).zip(value_at(typ, data, 1));
                }
                _ => {}
            }
            // SubIFDs (330) and the EXIF IFD (34665) hold IFD offsets.
            if matches!(tag, 330 | 34665) && matches!(typ, 4 | 13) {
                for i in 0..count.min(64) as usize {
                    pending.push(u32_at(data as usize + 4 * i).ok_or_else(truncated)? as usize);
                }
            }
        }
        if let (Some(w), Some(h)) = (w, h) {
            let tile = match (tw, th) {
                (Some(0), _) | (_, Some(0)) => return Err("a tile side of 0".into()),
                (Some(tw), Some(th)) => Some((tw, th)),
                _ => None,
            };
            // The tiles or strips the image needs, and each one's photosites.
            let (blocks, block_px) = match tile {
                Some((tw, th)) => (
                    u64::from(w).div_ceil(u64::from(tw)) * u64::from(h).div_ceil(u64::from(th)),
                    u64::from(tw) * u64::from(th),
                ),
                None => {
                    let rows = u64::from(rows_per_strip.unwrap_or(h).clamp(1, h.max(1)));
                    (u64::from(h).div_ceil(rows), u64::from(w) * rows)
                }
            };
            let mut block_error = None;
            let mut dct = None;
            if let (Some((ot, od, oc)), Some((ct, cd, cc))) = (offsets, counts) {
                // Block `i`: its offset, length and bytes (`None` past the end).
                let block_at = |i: u64| -> std::result::Result<_, String> {
                    let at = value_at(ot, od, i).ok_or_else(truncated)? as usize;
                    let len = value_at(ct, cd, i).ok_or_else(truncated)? as usize;
                    Ok((at, len, b.get(at..at.saturating_add(len))))
                };
                if oc != cc || oc > MAX_BLOCKS || oc < blocks {
                    block_error = Some(format!(
                        "{oc} tile or strip offsets and {cc} byte counts for an image of \
                         {blocks} (at most {MAX_BLOCKS})"
                    ));
                } else if compression == JPEG_XL {
                    // JPEG XL: each block's header read, its frame within its
                    // block and its bit depth one rawler decodes.
                    for i in 0..oc {
                        let (_, _, Some(block)) = block_at(i)? else {
                            block_error = Some(format!("tile or strip {i} lies past the end"));
                            break;
                        };
                        let holds = block_px * u64::from(spp);
                        if let Err(m) = jxl_block(block, holds) {
                            block_error = Some(format!("JPEG XL tile or strip {i}: {m}"));
                            break;
                        }
                    }
                } else if let Some((sof, kind)) = match compression {
                    7 => Some((LOSSLESS_SOF, "lossless")),
                    34892 => Some((BASELINE_SOF, "lossy")),
                    _ => None,
                } {
                    // JPEG: each block's frame within its block. Compression
                    // 7 may hold sequential DCT streams (lossy cinema-camera
                    // modes): decoded here, not by rawler.
                    let mut dct_blocks = Vec::new();
                    for i in 0..oc {
                        let (at, len, Some(block)) = block_at(i)? else {
                            block_error = Some(format!("tile or strip {i} lies past the end"));
                            break;
                        };
                        let frame = match jpeg_frame(block, sof) {
                            None if compression == 7 && (i == 0 || !dct_blocks.is_empty()) => {
                                let px = jpeg_frame(block, DCT_SOF);
                                if px.is_some() {
                                    dct_blocks.push((at, len));
                                }
                                px
                            }
                            px if compression == 34892 => {
                                // Sequential 8-bit tiles are decoded here as
                                // libjpeg decodes them; others by rawler.
                                let ours =
                                    super::dct::probe(block).is_some_and(|p| p.is_rgb8_supported());
                                if ours {
                                    dct_blocks.push((at, len));
                                }
                                px
                            }
                            px if dct_blocks.is_empty() => px,
                            _ => None,
                        };
                        match frame {
                            Some(px) if px <= block_px * u64::from(spp) => {}
                            Some(px) => {
                                block_error = Some(format!(
                                    "{kind}-JPEG tile or strip {i} declares {px} samples, \
                                     its tile or strip holds {}",
                                    block_px * u64::from(spp)
                                ));
                                break;
                            }
                            None => {
                                block_error =
                                    Some(format!("tile or strip {i} is not a {kind} JPEG stream"));
                                break;
                            }
                        }
                    }
                    let all = dct_blocks.len() as u64 == oc;
                    if block_error.is_none() && !dct_blocks.is_empty() && (compression == 7 || all)
                    {
                        dct = Some(DctLayout {
                            lossy: compression == 34892,
                            blocks: dct_blocks,
                            block_samples: block_px * u64::from(spp),
                            bits_entry,
                            compression_entry,
                            offsets_entry,
                            counts_entry,
                            bits,
                            has_white_level,
                        });
                    }
                }
            }
            images.push(IfdImage {
                width: w,
                height: h,
                samples: spp,
                tile,
                main: subfile == 0,
                cfa_dim,
                block_error,
                linearization,
                dct,
            });
        }
        pending.push(u32_at(off + 2 + 12 * n).ok_or_else(truncated)? as usize);
    }
    Ok(images)
}

/// DNG's Compression value for JPEG XL tiles and strips (DNG 1.7).
#[cfg(feature = "dng")]
const JPEG_XL: u32 = 52546;

/// Checks the header of a JPEG XL tile or strip that holds `holds` samples:
/// its image (width x height x colour channels) must fit in them, and its
/// samples must be 8 or 16 bits, the depths rawler's decoder renders (for
/// others it stops with `unimplemented!`: a 10-bit stream, as recent phones
/// write, is refused here by name instead). Only the header is parsed.
#[cfg(feature = "dng")]
fn jxl_block(block: &[u8], holds: u64) -> std::result::Result<(), String> {
    use jxl_oxide::{InitializeResult, JxlImage};
    let mut uninit = JxlImage::builder().build_uninit();
    uninit
        .feed_bytes(block)
        .map_err(|e| format!("not a JPEG XL stream ({})", one_line(&e)))?;
    let image = match uninit.try_init() {
        Ok(InitializeResult::Initialized(image)) => image,
        Ok(InitializeResult::NeedMoreData(_)) => {
            return Err("not a JPEG XL stream (its header is cut short)".into());
        }
        Err(e) => return Err(format!("not a JPEG XL stream ({})", one_line(&e))),
    };
    let header = image.image_header();
    let channels: u64 = if header.metadata.grayscale() { 1 } else { 3 };
    let samples = u64::from(header.size.width) * u64::from(header.size.height) * channels;
    if samples > holds {
        return Err(format!(
            "declares {samples} samples, the tile or strip holds {holds}"
        ));
    }
    let bits = header.metadata.bit_depth.bits_per_sample();
    if !matches!(bits, 8 | 16) {
        return Err(format!(
            "{bits}-bit samples; JPEG XL raw data are read at 8 and 16 bits per sample only"
        ));
    }
    Ok(())
}

/// The frame header marker of a lossless (process 14, Huffman) JPEG stream,
/// as DNG's Compression 7 holds them.
#[cfg(feature = "dng")]
const LOSSLESS_SOF: &[u8] = &[0xC3];

/// The frame header markers of the sequential DCT JPEG streams Compression 7
/// may hold instead of lossless ones ([`super::dct`]).
#[cfg(feature = "dng")]
const DCT_SOF: &[u8] = &[0xC0, 0xC1];

/// The frame header markers of the DCT JPEG streams a lossy DNG
/// (Compression 34892) holds: baseline, extended sequential and progressive
/// (Huffman), the processes the `image` crate's decoder reads.
#[cfg(feature = "dng")]
const BASELINE_SOF: &[u8] = &[0xC0, 0xC1, 0xC2];

/// The most samples (lines x samples per line x components) any frame
/// header with a marker in `sof` declares before the stream's scan; `None`
/// when the stream has no such header before its scan.
///
/// The markers are found as rawler's lossless-JPEG parser finds them,
/// since it allocates the frame of the last header it reads: after the
/// start of image, each next marker is the next `0xFF` followed by a byte
/// other than `0x00` and `0xFF`, wherever it lies (bytes between segments
/// are skipped); a frame header is read field by field (length, precision,
/// lines, samples per line, components, 3 bytes per component), a Huffman
/// table segment is passed over by its length, and any other marker by its
/// two bytes alone. So a second frame header hidden after a table, in bytes
/// a segment-length walk would jump over, is counted too (a 4 KB file found
/// by the fuzzer declared a 1.9 GB frame that way).
#[cfg(feature = "dng")]
fn jpeg_frame(s: &[u8], sof: &[u8]) -> Option<u64> {
    if s.get(..2)? != [0xFF, 0xD8] {
        return None;
    }
    let mut i = 2;
    let mut most: Option<u64> = None;
    loop {
        // The next marker: 0xFF then a byte that is neither 0x00 nor 0xFF.
        while *s.get(i)? != 0xFF || matches!(*s.get(i + 1)?, 0x00 | 0xFF) {
            i += 1;
        }
        let marker = s[i + 1];
        i += 2;
        match marker {
            m if sof.contains(&m) => {
                let y = u64::from(u16::from_be_bytes([*s.get(i + 3)?, *s.get(i + 4)?]));
                let x = u64::from(u16::from_be_bytes([*s.get(i + 5)?, *s.get(i + 6)?]));
                let nf = *s.get(i + 7)?;
                most = Some(most.unwrap_or(0).max(y * x * u64::from(nf)));
                i += 8 + 3 * usize::from(nf);
            }
            0xC4 => i += usize::from(u16::from_be_bytes([*s.get(i)?, *s.get(i + 1)?])),
            0xDA => return most,
            0xD9 => return None,
            _ => {}
        }
    }
}

/// The first line of an error's message (rawler appends a bug-report line
/// to some of them).
#[cfg(feature = "dng")]
fn one_line(e: &impl std::fmt::Display) -> String {
    let s = e.to_string();
    s.lines().next().unwrap_or("").trim().to_string()
}

/// Runs `f` with the panic message printer silenced ([`super::quiet_catch`]),
/// passing a panic on: rawler catches its decoders' panics (malformed
/// files) and returns them as errors, and a corrupt file must give one line.
#[cfg(feature = "dng")]
fn quiet_panics<T>(f: impl FnOnce() -> T) -> T {
    super::quiet_catch(f).unwrap_or_else(|p| std::panic::resume_unwind(p))
}

#[cfg(test)]
mod tests {
    use super::dilate;
    use ndarray::Array2;

    /// Dilation against its definition: set where any set pixel lies within
    /// Chebyshev distance r.
    #[test]
    fn dilate_is_the_chebyshev_neighbourhood() {
        let (h, w) = (13, 17);
        let mut m = Array2::from_elem((h, w), false);
        for &(y, x) in &[(0, 0), (6, 8), (12, 3), (5, 16), (6, 9)] {
            m[[y, x]] = true;
        }
        for r in 0..4 {
            let d = dilate(&m, r);
            for y in 0..h {
                for x in 0..w {
                    let want = m
                        .indexed_iter()
                        .any(|((i, j), &v)| v && i.abs_diff(y) <= r && j.abs_diff(x) <= r);
                    assert_eq!(d[[y, x]], want, "r = {r} at ({y}, {x})");
                }
            }
        }
        assert!(
            !dilate(&Array2::from_elem((4, 5), false), 2)
                .iter()
                .any(|&v| v)
        );
    }
}
