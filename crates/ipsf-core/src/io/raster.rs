//! PNG, JPEG and TIFF decoding; PNG and TIFF encoding.
//!
//! PNG and JPEG go through the `image` crate, TIFF through the `tiff` crate
//! directly (it exposes the sample format, so 32-bit float TIFF is read and
//! written exactly). Integer samples are scaled to `[0, 1]` by dividing by
//! 255 or 65535; float samples are kept as they are. Alpha channels are
//! dropped (not composited). Image dimensions are checked against
//! [`Limits`] from the header, before the pixel data are decoded.

use std::io::{BufRead, Read, Seek, Write};
use std::path::Path;

use image::{DynamicImage, ExtendedColorType, ImageDecoder, ImageEncoder};
use ndarray::Array2;
use rayon::prelude::*;

use crate::{Error, Image, Limits, Plane, Result};

/// Errors unless a `width x height` image fits `limits`.
pub(crate) fn check_pixels(path: &Path, width: u64, height: u64, limits: &Limits) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::format(
            path,
            format!("empty image ({width} x {height} pixels)"),
        ));
    }
    let px = width.saturating_mul(height);
    if px > limits.max_pixels {
        return Err(Error::too_large(
            path.display().to_string(),
            format!(
                "image of {width} x {height} = {px} pixels exceeds the limit of {} pixels",
                limits.max_pixels
            ),
        ));
    }
    Ok(())
}

/// Splits interleaved samples (`stride` per pixel) into the first `keep`
/// channel planes, converting each sample with `f`.
fn deinterleave<T: Copy + Sync>(
    data: &[T],
    width: usize,
    height: usize,
    stride: usize,
    keep: usize,
    f: impl Fn(T) -> f32 + Sync,
) -> Vec<Plane> {
    debug_assert_eq!(data.len(), width * height * stride);
    (0..keep)
        .map(|c| {
            let mut v = vec![0f32; width * height];
            v.par_chunks_mut(width)
                .zip(data.par_chunks(width * stride))
                .for_each(|(out, row)| {
                    for (o, px) in out.iter_mut().zip(row.chunks_exact(stride)) {
                        *o = f(px[c]);
                    }
                });
            Array2::from_shape_vec((height, width), v).expect("length matches the shape")
        })
        .collect()
}

fn scale8(v: u8) -> f32 {
    f32::from(v) / 255.0
}

fn scale16(v: u16) -> f32 {
    f32::from(v) / 65535.0
}

/// Decodes a PNG stream. `path` only names the source in errors.
pub(crate) fn decode_png(r: impl BufRead + Seek, path: &Path, limits: &Limits) -> Result<Image> {
    let mut il = image::Limits::default();
    // Room for the largest decoded buffer at the pixel limit: RGBA, 16 bit.
    il.max_alloc = Some(limits.max_pixels.saturating_mul(8).saturating_add(1 << 26));
    let dec = image::codecs::png::PngDecoder::with_limits(r, il)
        .map_err(|e| Error::format(path, format!("not a readable PNG file: {e}")))?;
    let (w, h) = dec.dimensions();
    check_pixels(path, u64::from(w), u64::from(h), limits)?;
    let img = DynamicImage::from_decoder(dec)
        .map_err(|e| Error::format(path, format!("corrupt PNG data: {e}")))?;
    let (w, h) = (w as usize, h as usize);
    let planes = match img {
        DynamicImage::ImageLuma8(b) => deinterleave(b.as_raw(), w, h, 1, 1, scale8),
        DynamicImage::ImageLumaA8(b) => deinterleave(b.as_raw(), w, h, 2, 1, scale8),
        DynamicImage::ImageRgb8(b) => deinterleave(b.as_raw(), w, h, 3, 3, scale8),
        DynamicImage::ImageRgba8(b) => deinterleave(b.as_raw(), w, h, 4, 3, scale8),
        DynamicImage::ImageLuma16(b) => deinterleave(b.as_raw(), w, h, 1, 1, scale16),
        DynamicImage::ImageLumaA16(b) => deinterleave(b.as_raw(), w, h, 2, 1, scale16),
        DynamicImage::ImageRgb16(b) => deinterleave(b.as_raw(), w, h, 3, 3, scale16),
        DynamicImage::ImageRgba16(b) => deinterleave(b.as_raw(), w, h, 4, 3, scale16),
        DynamicImage::ImageRgb32F(b) => deinterleave(b.as_raw(), w, h, 3, 3, |v| v),
        DynamicImage::ImageRgba32F(b) => deinterleave(b.as_raw(), w, h, 4, 3, |v| v),
        other => {
            return Err(Error::format(
                path,
                format!("unsupported PNG colour type {:?}", other.color()),
            ));
        }
    };
    Ok(Image::from_planes(planes))
}

/// Decodes a baseline or progressive JPEG stream (8-bit grey or colour):
/// sequential grey and YCbCr streams as libjpeg-turbo does
/// ([`super::dct::decode_rgb8`]), others (progressive; CMYK and YCCK,
/// converted to RGB) by the `image` crate. `path` only names the source in
/// errors. The header's size is checked against `limits` before the pixels
/// are decoded.
pub(crate) fn decode_jpeg(
    mut r: impl BufRead + Seek,
    path: &Path,
    limits: &Limits,
) -> Result<Image> {
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes).map_err(|e| Error::io(path, e))?;
    if let Some(p) = super::dct::probe(&bytes).filter(super::dct::Probe::is_rgb8_supported) {
        check_pixels(path, u64::from(p.width), u64::from(p.height), limits)?;
        let (w, h, planes) = super::dct::decode_rgb8(&bytes, limits.max_pixels)
            .map_err(|m| Error::format(path, format!("corrupt JPEG data: {m}")))?;
        return Ok(Image::from_planes(
            planes
                .iter()
                .flat_map(|p| deinterleave(p, w, h, 1, 1, scale8))
                .collect(),
        ));
    }
    let r = std::io::Cursor::new(bytes);
    // The decoder's messages may span lines; an error is one line.
    let line = |e: image::ImageError| e.to_string().replace('\n', " ");
    let dec = image::codecs::jpeg::JpegDecoder::new(r)
        .map_err(|e| Error::format(path, format!("not a readable JPEG file: {}", line(e))))?;
    let (w, h) = dec.dimensions();
    check_pixels(path, u64::from(w), u64::from(h), limits)?;
    let img = super::quiet_catch(|| DynamicImage::from_decoder(dec))
        .map_err(|_| {
            Error::format(
                path,
                "corrupt JPEG data: the image crate's decoder stopped on it (a panic)",
            )
        })?
        .map_err(|e| Error::format(path, format!("corrupt JPEG data: {}", line(e))))?;
    let (w, h) = (w as usize, h as usize);
    let planes = match img {
        DynamicImage::ImageLuma8(b) => deinterleave(b.as_raw(), w, h, 1, 1, scale8),
        DynamicImage::ImageLumaA8(b) => deinterleave(b.as_raw(), w, h, 2, 1, scale8),
        DynamicImage::ImageRgb8(b) => deinterleave(b.as_raw(), w, h, 3, 3, scale8),
        DynamicImage::ImageRgba8(b) => deinterleave(b.as_raw(), w, h, 4, 3, scale8),
        other => {
            return Err(Error::format(
                path,
                format!("unsupported JPEG colour type {:?}", other.color()),
            ));
        }
    };
    Ok(Image::from_planes(planes))
}

/// Decodes the first image of a TIFF stream. `path` only names the source
/// in errors.
pub(crate) fn decode_tiff(r: impl Read + Seek, path: &Path, limits: &Limits) -> Result<Image> {
    use tiff::ColorType as C;
    use tiff::decoder::DecodingResult as D;
    let terr = |what: &str, e: tiff::TiffError| Error::format(path, format!("{what}: {e}"));
    let mut tl = tiff::decoder::Limits::default();
    // Room for the largest decoded buffer at the pixel limit: 4 samples of
    // 8 bytes (f64 RGBA).
    tl.decoding_buffer_size =
        usize::try_from(limits.max_pixels.saturating_mul(32)).unwrap_or(usize::MAX);
    // A strip or tile is read whole before it is decoded: one strip may be
    // the whole image (writers such as tifffile store it so), beyond the
    // tiff crate's default of 128 MiB at 24 MP in 16-bit RGB.
    tl.intermediate_buffer_size = tl.decoding_buffer_size;
    let mut dec = tiff::decoder::Decoder::new(r)
        .map_err(|e| terr("not a readable TIFF file", e))?
        .with_limits(tl);
    let (w, h) = dec.dimensions().map_err(|e| terr("bad TIFF header", e))?;
    check_pixels(path, u64::from(w), u64::from(h), limits)?;
    let ct = dec.colortype().map_err(|e| terr("bad TIFF header", e))?;
    let (stride, keep, bits) = match ct {
        C::Gray(b) => (1, 1, b),
        C::GrayA(b) => (2, 1, b),
        C::RGB(b) => (3, 3, b),
        C::RGBA(b) => (4, 3, b),
        other => {
            return Err(Error::format(
                path,
                format!("unsupported TIFF colour type {other:?}; need grey or RGB"),
            ));
        }
    };
    if !matches!(bits, 8 | 16 | 32 | 64) {
        return Err(Error::format(
            path,
            format!("unsupported TIFF bit depth {bits}; need 8, 16 or 32-bit float"),
        ));
    }
    let data = dec.read_image().map_err(|e| terr("corrupt TIFF data", e))?;
    let (w, h) = (w as usize, h as usize);
    let need = w * h * stride;
    let len_ok = |n: usize| {
        if n == need {
            Ok(())
        } else {
            Err(Error::format(
                path,
                format!("TIFF data hold {n} samples, expected {need} ({w} x {h} x {stride})"),
            ))
        }
    };
    let planes = match data {
        D::U8(v) => {
            len_ok(v.len())?;
            deinterleave(&v, w, h, stride, keep, scale8)
        }
        D::U16(v) => {
            len_ok(v.len())?;
            deinterleave(&v, w, h, stride, keep, scale16)
        }
        D::F32(v) => {
            len_ok(v.len())?;
            deinterleave(&v, w, h, stride, keep, |x| x)
        }
        D::F64(v) => {
            len_ok(v.len())?;
            deinterleave(&v, w, h, stride, keep, |x| x as f32)
        }
        _ => {
            return Err(Error::format(
                path,
                format!(
                    "unsupported TIFF sample format ({bits}-bit {ct:?}); \
                     need unsigned 8/16-bit integers or 32/64-bit floats"
                ),
            ));
        }
    };
    Ok(Image::from_planes(planes))
}

/// Integer samples of a quantised image, interleaved, with the count of
/// values that were outside `[0, 1]` or NaN and were clipped.
pub(crate) struct Quantised<T> {
    pub samples: Vec<T>,
    pub clipped: u64,
    pub nonfinite: u64,
}

/// Clips `x` to `[0, 1]` (NaN to 0), counting what was changed, and
/// returns `round(x * max)`.
fn quantise(x: f32, max: f64, clipped: &mut u64, nonfinite: &mut u64) -> f64 {
    let c = if x.is_nan() {
        *clipped += 1;
        *nonfinite += 1;
        0.0
    } else if x < 0.0 {
        *clipped += 1;
        if x.is_infinite() {
            *nonfinite += 1;
        }
        0.0
    } else if x > 1.0 {
        *clipped += 1;
        if x.is_infinite() {
            *nonfinite += 1;
        }
        1.0
    } else {
        f64::from(x)
    };
    (c * max).round()
}

/// Interleaves and quantises the planes of `img` to `max` (255 or 65535).
pub(crate) fn quantise_image<T: Copy + Default + Send>(
    img: &Image,
    max: f64,
    cast: impl Fn(f64) -> T + Sync,
) -> Quantised<T> {
    let (h, w) = img.dim();
    let planes = img.planes();
    let c = planes.len();
    let mut samples = vec![T::default(); h * w * c];
    // Row by row in parallel; each row returns its (clipped, non-finite) counts.
    let (clipped, nonfinite) = samples
        .par_chunks_mut(w * c)
        .enumerate()
        .map(|(y, out)| {
            let (mut clipped, mut nonfinite) = (0, 0);
            for (p, plane) in planes.iter().enumerate() {
                let row = plane.row(y);
                for (x, &v) in row.iter().enumerate() {
                    out[x * c + p] = cast(quantise(v, max, &mut clipped, &mut nonfinite));
                }
            }
            (clipped, nonfinite)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    Quantised {
        samples,
        clipped,
        nonfinite,
    }
}

/// The planes of `img`, interleaved, as `f32`.
pub(crate) fn interleave_f32(img: &Image) -> Vec<f32> {
    let (h, w) = img.dim();
    let planes = img.planes();
    let c = planes.len();
    let mut v = vec![0f32; h * w * c];
    v.par_chunks_mut(w * c).enumerate().for_each(|(y, out)| {
        for (p, plane) in planes.iter().enumerate() {
            for (x, &s) in plane.row(y).iter().enumerate() {
                out[x * c + p] = s;
            }
        }
    });
    v
}

/// Encodes 8-bit (`sixteen == false`) or 16-bit samples as PNG.
pub(crate) fn encode_png(
    w: &mut impl Write,
    width: u32,
    height: u32,
    channels: usize,
    bytes_native_endian: &[u8],
    sixteen: bool,
) -> std::io::Result<()> {
    let ct = match (channels, sixteen) {
        (1, false) => ExtendedColorType::L8,
        (3, false) => ExtendedColorType::Rgb8,
        (1, true) => ExtendedColorType::L16,
        (3, true) => ExtendedColorType::Rgb16,
        _ => unreachable!("channel count checked by the caller"),
    };
    image::codecs::png::PngEncoder::new(w)
        .write_image(bytes_native_endian, width, height, ct)
        .map_err(std::io::Error::other)
}
