//! DNG (Adobe Digital Negative) input: raw Bayer data to linear RGB.
//!
//! The file is parsed and its raw image decompressed by the `rawler` crate
//! (uncompressed, lossless JPEG, deflate and JPEG XL DNGs). It is LGPL-2.1
//! licensed, so it is an optional dependency behind the `dng` cargo
//! feature (on by default in the `ipsf` command; see the README on what
//! that means for redistribution). Without the feature, reading a `.dng`
//! file is an error that says so.
//!
//! # From raw values to linear RGB
//!
//! For the raw value `v` of a pixel whose filter colour is `c` (its place
//! in the 2 x 2 tile `q`):
//!
//! 1. `u = (v - black[q]) / (white - black[q])`, with `black` the DNG
//!    `BlackLevel` (per tile position when `BlackLevelRepeatDim` says so)
//!    and `white` the `WhiteLevel` (default `2^BitsPerSample - 1`);
//! 2. white balance as shot: `u *= wb[c]` with `wb[c] = 1 / AsShotNeutral[c]`,
//!    scaled so the smallest factor is 1 (`wb = 1` without the tag);
//! 3. clip to `[0, 1]`, as dcraw's default highlight mode does: a pixel at
//!    the white level is at 1 (saturated) in every channel it touches, and
//!    white balance does not push unclipped colours past it;
//! 4. demosaic with Malvar-He-Cutler ([`crate::demosaic::malvar_he_cutler`])
//!    and clip to `[0, 1]` again (the filters' negative taps can overshoot).
//!
//! The result is in the camera's own linear RGB (no colour matrix is
//! applied: deblurring needs linear light, not a particular colour space),
//! cropped to the DNG `ActiveArea` when the file has one (the CFA and
//! black-level patterns start at its top-left corner, as the DNG
//! specification defines them). Only 2 x 2 Bayer
//! mosaics (RGGB, BGGR, GRBG, GBRG) are accepted; linear (demosaiced),
//! X-Trans and other filter arrays are refused with one-line errors.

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
    let m = read_mosaic(bytes, path, limits)?;
    let mut img = crate::demosaic::malvar_he_cutler(&m.data, m.cfa)
        .map_err(|e| Error::format(path, e.to_string()))?;
    for p in img.planes_mut() {
        p.mapv_inplace(|v| v.clamp(0.0, 1.0));
    }
    let clipped = dilate(&m.data.mapv(|v| v >= 1.0), DEMOSAIC_REACH_PX);
    Ok((img, clipped))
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
/// As [`decode_dng`].
#[cfg(feature = "dng")]
pub fn read_mosaic(bytes: &[u8], path: &Path, limits: &Limits) -> Result<Mosaic> {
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
    for (w, h, spp) in
        check_tiff_structure(bytes).map_err(|m| fmt(format!("not a readable DNG file: {m}")))?
    {
        if spp > 4 {
            return Err(fmt(format!(
                "unsupported DNG layout: {spp} samples per pixel"
            )));
        }
        super::raster::check_pixels(path, u64::from(w), u64::from(h), limits)?;
    }
    let src = RawSource::new_from_slice(bytes);
    let params = RawDecodeParams::default();
    let raw = quiet_panics(|| rawler::decode(&src, &params))
        .map_err(|e| fmt(format!("not a readable DNG file: {}", one_line(&e))))?;
    if raw.cpp != 1 {
        return Err(fmt(format!(
            "unsupported DNG layout: {} samples per pixel (only Bayer mosaics are read)",
            raw.cpp
        )));
    }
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
                (2, 2, Some(cfa)) => cfa,
                _ => {
                    return Err(fmt(format!(
                        "unsupported colour filter array '{}' ({} x {}); need a 2 x 2 Bayer \
                         pattern (RGGB, BGGR, GRBG or GBRG)",
                        rc.name, rc.width, rc.height
                    )));
                }
            }
        }
        other => {
            return Err(fmt(format!(
                "unsupported DNG photometric interpretation {other:?}; only CFA (Bayer) raw \
                 data are read"
            )));
        }
    };
    let (w, h) = (raw.width, raw.height);
    let values: Vec<f32> = match &raw.data {
        RawImageData::Integer(v) => v.iter().map(|&s| f32::from(s)).collect(),
        RawImageData::Float(v) => v.clone(),
    };
    if values.len() != w * h {
        return Err(fmt(format!(
            "DNG raw data hold {} samples, expected {w} x {h}",
            values.len()
        )));
    }
    // Black level at each tile position (reading order).
    let bl = &raw.blacklevel;
    let black_at = |y: usize, x: usize| -> f32 {
        if bl.levels.is_empty() || bl.width == 0 || bl.height == 0 {
            0.0
        } else {
            let i = ((y % bl.height) * bl.width + (x % bl.width)) * bl.cpp.max(1);
            bl.levels.get(i).map_or(0.0, |r| r.as_f32())
        }
    };
    let black = [
        black_at(0, 0),
        black_at(0, 1),
        black_at(1, 0),
        black_at(1, 1),
    ];
    let white = raw.whitelevel.0.first().copied().unwrap_or(u16::MAX as u32) as f32;
    if black.iter().any(|&b| !(b.is_finite() && b < white)) {
        return Err(fmt(format!(
            "DNG black level {black:?} is not below the white level {white}"
        )));
    }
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
    // The DNG specification puts the origin of CFAPattern and of the
    // BlackLevel repeat pattern at the top-left corner of the ActiveArea.
    // rawler reports the CFA from the full frame's corner (it shifts the
    // tag's pattern by the crop), so it is shifted back; the black levels
    // are as the tag gives them.
    let cfa = cfa.shifted(y0, x0);
    let mut gain = [[0.0f32; 2]; 4];
    for (q, g) in gain.iter_mut().enumerate() {
        let (ty, tx) = (q / 2, q % 2);
        let b = black_at(ty, tx);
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
    Ok(Mosaic {
        data,
        cfa,
        black,
        white,
        wb,
    })
}

/// Without the `dng` feature: an error saying DNG support is not built in.
///
/// # Errors
/// Always [`Error::Format`].
#[cfg(not(feature = "dng"))]
pub fn read_mosaic(_bytes: &[u8], path: &Path, _limits: &Limits) -> Result<Mosaic> {
    Err(Error::format(
        path,
        "DNG input is not built into this ipsf (enable the cargo feature `dng`)",
    ))
}

/// Walks the TIFF structure of a DNG (the IFD chain, SubIFDs and the EXIF
/// IFD) and checks that every entry's data lie inside the file, that the
/// entry types are TIFF 6 types, and that there are at most 64 IFDs of at
/// most 4096 entries. rawler trusts the counts it reads (an entry claiming
/// 2^32 rationals makes it ask for 32 GB, which aborts the process), so
/// this bounds everything it allocates while parsing by the file's size.
/// Returns `(ImageWidth, ImageLength, SamplesPerPixel)` of every IFD that
/// has both dimensions, for the caller to check against its limits.
#[cfg(feature = "dng")]
fn check_tiff_structure(b: &[u8]) -> std::result::Result<Vec<(u32, u32, u32)>, String> {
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
    let truncated = || "truncated TIFF structure".to_string();
    let mut pending = vec![u32_at(4).ok_or_else(truncated)? as usize];
    let mut seen = std::collections::HashSet::new();
    let mut images = Vec::new();
    while let Some(off) = pending.pop() {
        let (mut w, mut h, mut spp) = (None, None, 1);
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
            // ImageWidth, ImageLength, SamplesPerPixel: SHORT or LONG, one value.
            if matches!(tag, 256 | 257 | 277) {
                let v = match typ {
                    3 => u16_at(e + 8),
                    4 => u32_at(e + 8),
                    _ => None,
                }
                .ok_or_else(|| format!("tag {tag} is not a SHORT or LONG"))?;
                match tag {
                    256 => w = Some(v),
                    257 => h = Some(v),
                    _ => spp = v,
                }
            }
            // SubIFDs (330) and the EXIF IFD (34665) hold IFD offsets.
            if matches!(tag, 330 | 34665) && matches!(typ, 4 | 13) {
                for i in 0..count.min(64) as usize {
                    pending.push(u32_at(data as usize + 4 * i).ok_or_else(truncated)? as usize);
                }
            }
        }
        if let (Some(w), Some(h)) = (w, h) {
            images.push((w, h, spp));
        }
        pending.push(u32_at(off + 2 + 12 * n).ok_or_else(truncated)? as usize);
    }
    Ok(images)
}

/// The first line of an error's message (rawler appends a bug-report line
/// to some of them).
#[cfg(feature = "dng")]
fn one_line(e: &impl std::fmt::Display) -> String {
    let s = e.to_string();
    s.lines().next().unwrap_or("").trim().to_string()
}

/// Runs `f` with the panic message printer silenced. rawler catches its
/// decoders' panics (malformed files) and returns them as errors, but the
/// default panic hook would still print a message; a corrupt file must give
/// one line. Calls are serialised so the hook is restored correctly.
#[cfg(feature = "dng")]
fn quiet_panics<T>(f: impl FnOnce() -> T) -> T {
    use std::sync::Mutex;
    static LOCK: Mutex<()> = Mutex::new(());
    let _guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    std::panic::set_hook(previous);
    out.unwrap_or_else(|p| std::panic::resume_unwind(p))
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
