//! File formats: `.npy`, PNG and TIFF, written atomically; JPEG and DNG read.
//!
//! # Reading
//!
//! [`read_image`] picks the format from the file extension (`.npy`,
//! `.png`, `.tif`, `.tiff`, `.jpg`, `.jpeg`, `.dng`, any letter case) and
//! returns an [`Image`] of `f32` planes:
//!
//! | format | accepted | intensity |
//! | --- | --- | --- |
//! | `.npy` | `<f4`/`<f8`, C order, shape `(H, W)`, `(H, W, 1)` or `(H, W, 3)` | as stored (`f64` rounded to `f32`) |
//! | PNG | 8/16-bit grey, grey+alpha, RGB, RGBA, palette | `v / 255`, `v / 65535` |
//! | TIFF | 8/16-bit unsigned, 32/64-bit float; grey, RGB, with or without alpha | `v / 255`, `v / 65535`, floats as stored |
//! | JPEG | 8-bit grey or colour (baseline, progressive; CMYK converted to RGB) | `v / 255` |
//! | DNG | 2 x 2 Bayer mosaics (cargo feature `dng`), see [`dng`] | linear RGB: black and white levels, white balance as shot, Malvar-He-Cutler demosaic |
//!
//! Alpha is dropped. Only the first image of a multi-page TIFF is read.
//! Images must be finite (no NaN or infinity). Sizes are checked against
//! [`Limits`] from the header, before the pixel data are allocated.
//! Kernels are read with [`read_kernel`] as `f64`.
//!
//! # Writing
//!
//! Every writer goes through [`write_atomic`]: a temporary file in the
//! destination's folder, `fsync`, rename. [`write_image`] writes `.npy` as
//! `f32` (exact), PNG as 8 or 16 bit (16 by default) and TIFF as 8 or 16-bit
//! integers (16 by default) or 32-bit float (exact). Integer formats clip
//! to `[0, 1]` and round to the nearest level, `round(clip(x) * 255)` or
//! `round(clip(x) * 65535)`; the returned [`WriteReport`] says how many
//! values were clipped so a command can tell the user.
//!
//! # Errors
//!
//! Every error names the file. A bad extension is [`Error::Invalid`] (a
//! usage error); bad contents are [`Error::Format`]; over-limit sizes are
//! [`Error::TooLarge`]; failed reads and writes are [`Error::Io`].

mod atomic;
mod dct;
pub mod dng;
pub mod npy;
mod raster;

use std::io::Cursor;
use std::path::Path;
use std::str::FromStr;

use ndarray::{Array2, ArrayView2, ArrayView3};

pub use atomic::{
    AtomicWriter, ensure_distinct, remove_pending_temporaries, write_atomic, write_bytes_atomic,
    write_json_atomic, write_text_atomic,
};
pub use npy::{NpyData, NpyDtype, NpyElement, NpyHeader, read_npy_f64, write_npy};

use crate::{Error, Image, Kernel, Limits, Plane, Result};

/// An image file format, chosen by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// NumPy `.npy`.
    Npy,
    /// PNG (`.png`).
    Png,
    /// TIFF (`.tif`, `.tiff`).
    Tiff,
    /// JPEG (`.jpg`, `.jpeg`), read only.
    Jpeg,
    /// Adobe DNG raw files (`.dng`), read only.
    Dng,
}

impl ImageFormat {
    /// Whether [`write_image`] can write this format (JPEG and DNG are
    /// inputs only).
    pub fn is_writable(self) -> bool {
        matches!(
            self,
            ImageFormat::Npy | ImageFormat::Png | ImageFormat::Tiff
        )
    }
}

impl ImageFormat {
    /// The format of `path` from its extension (case-insensitive).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the path when the extension is missing or
    /// not one of `.npy`, `.png`, `.tif`, `.tiff`, `.jpg`, `.jpeg`, `.dng`.
    pub fn from_path(path: impl AsRef<Path>) -> Result<ImageFormat> {
        let path = path.as_ref();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("npy") => Ok(ImageFormat::Npy),
            Some("png") => Ok(ImageFormat::Png),
            Some("tif" | "tiff") => Ok(ImageFormat::Tiff),
            Some("jpg" | "jpeg") => Ok(ImageFormat::Jpeg),
            Some("dng") => Ok(ImageFormat::Dng),
            Some(e) => Err(Error::invalid(
                path.display().to_string(),
                format!(
                    "unknown image file extension '.{e}' (use .npy, .png, .tif, .tiff, .jpg or .dng)"
                ),
            )),
            None => Err(Error::invalid(
                path.display().to_string(),
                "no file extension; use .npy, .png, .tif, .tiff, .jpg or .dng",
            )),
        }
    }
}

/// Sample type of a written image file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SampleFormat {
    /// 8-bit unsigned integers, `round(clip(x) * 255)` (PNG, TIFF).
    U8,
    /// 16-bit unsigned integers, `round(clip(x) * 65535)` (PNG, TIFF).
    U16,
    /// 32-bit IEEE floats, exact (TIFF, `.npy`).
    F32,
}

impl FromStr for SampleFormat {
    type Err = String;

    /// Parses `8`, `16` or `f32` (also `32f`, `float`).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "8" | "u8" => Ok(SampleFormat::U8),
            "16" | "u16" => Ok(SampleFormat::U16),
            "f32" | "32f" | "float" | "32" => Ok(SampleFormat::F32),
            _ => Err(format!("unknown sample format '{s}' (use 8, 16 or f32)")),
        }
    }
}

impl std::fmt::Display for SampleFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SampleFormat::U8 => "8",
            SampleFormat::U16 => "16",
            SampleFormat::F32 => "f32",
        })
    }
}

/// Options of [`write_image`].
///
/// By default, the sample format is the format's default: 16-bit for PNG
/// and TIFF, `f32` for `.npy`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// Sample format, or `None` for the file format's default.
    pub sample_format: Option<SampleFormat>,
}

impl WriteOptions {
    /// Options with the given sample format.
    pub fn with_sample_format(sample_format: SampleFormat) -> Self {
        WriteOptions {
            sample_format: Some(sample_format),
        }
    }
}

/// What [`write_image`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[must_use]
pub struct WriteReport {
    /// File format written.
    pub format: ImageFormat,
    /// Sample format written.
    pub sample_format: SampleFormat,
    /// Number of values written (pixels x channels).
    pub values: u64,
    /// Values outside `[0, 1]` (or NaN) that were clipped; always 0 for
    /// float formats, which store values as they are.
    pub clipped: u64,
    /// Of the clipped values, how many were NaN or infinite.
    pub nonfinite: u64,
}

impl WriteReport {
    /// A one-line note about clipping for the user, or `None` when nothing
    /// was clipped, e.g. `"out.png: clipped 12 of 30000 values (0.04%) to [0, 1]"`.
    pub fn clipping_note(&self, path: impl AsRef<Path>) -> Option<String> {
        if self.clipped == 0 {
            return None;
        }
        let pct = 100.0 * self.clipped as f64 / self.values.max(1) as f64;
        let nf = if self.nonfinite > 0 {
            format!(", {} of them NaN or infinite", self.nonfinite)
        } else {
            String::new()
        };
        Some(format!(
            "{}: clipped {} of {} values ({pct:.2}%) to [0, 1]{nf}",
            path.as_ref().display(),
            self.clipped,
            self.values
        ))
    }
}

/// Reads an image from a `.npy`, PNG or TIFF file (by extension).
///
/// See the module docs for what each format accepts and how intensities
/// are scaled.
///
/// # Errors
/// [`Error::Invalid`] for an unknown extension; [`Error::Io`] when the file
/// cannot be opened or read; [`Error::Format`] for contents that are not a
/// supported image (bad magic, truncated, unsupported dtype, colour type,
/// bit depth, rank or shape) or that hold NaN or infinity;
/// [`Error::TooLarge`] when the header announces more than
/// `limits.max_pixels` pixels.
pub fn read_image(path: impl AsRef<Path>, limits: &Limits) -> Result<Image> {
    read_decoded(path, limits).map(|d| d.image)
}

/// An image as [`read_decoded`] reads it, with what its file says beyond
/// the values.
#[derive(Clone, Debug, PartialEq)]
pub struct Decoded {
    /// The image, as [`read_image`] returns it (stored values: no transfer
    /// function applied).
    pub image: Image,
    /// The file's format.
    pub format: ImageFormat,
    /// For a DNG: the pixels that depend on a clipped photosite, in every
    /// channel ([`dng::decode_dng_with_clipping`]). `None` for other formats,
    /// whose clipped pixels are those at the top of the scale.
    pub sensor_clipped: Option<Array2<bool>>,
    /// For a DNG: its photosites and white balance ([`dng::Sensor`]), for a
    /// noise model at the photosites. `None` for other formats.
    pub sensor: Option<dng::Sensor>,
}

/// [`read_image`], and the format and (for a DNG) the clipped pixels.
///
/// # Errors
/// As [`read_image`].
pub fn read_decoded(path: impl AsRef<Path>, limits: &Limits) -> Result<Decoded> {
    let path = path.as_ref();
    let format = ImageFormat::from_path(path)?;
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = std::io::BufReader::new(file);
    if format == ImageFormat::Dng {
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut reader, &mut bytes).map_err(|e| Error::io(path, e))?;
        let (image, clipped, sensor) = dng::decode_dng_with_sensor(&bytes, path, limits)?;
        check_finite_image(&image, path)?;
        return Ok(Decoded {
            image,
            format,
            sensor_clipped: Some(clipped),
            sensor: Some(sensor),
        });
    }
    Ok(Decoded {
        image: decode_image(reader, format, path, limits)?,
        format,
        sensor_clipped: None,
        sensor: None,
    })
}

/// Runs `f` with the panic hook silenced and catches a panic in it: for
/// third-party decoders that may panic on malformed input (rawler catches
/// its own; the `image` crate's JPEG decoder, zune-jpeg 0.5, panics in its
/// IDCT on some sampling layouts), so that a corrupt file gives one line.
/// Calls are serialised so the hook is restored correctly.
fn quiet_catch<T>(f: impl FnOnce() -> T) -> std::thread::Result<T> {
    use std::sync::Mutex;
    static LOCK: Mutex<()> = Mutex::new(());
    let _guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    std::panic::set_hook(previous);
    out
}

/// Decodes an image held in memory; `name` only labels errors. This is
/// [`read_image`] without the file system (used by the fuzz tests).
///
/// # Errors
/// As [`read_image`], less the extension and file errors.
pub fn decode_image_bytes(
    bytes: &[u8],
    format: ImageFormat,
    name: impl AsRef<Path>,
    limits: &Limits,
) -> Result<Image> {
    decode_image(Cursor::new(bytes), format, name.as_ref(), limits)
}

fn decode_image(
    mut r: impl std::io::BufRead + std::io::Seek,
    format: ImageFormat,
    path: &Path,
    limits: &Limits,
) -> Result<Image> {
    let img = match format {
        ImageFormat::Npy => npy_image(&mut r, path, limits)?,
        ImageFormat::Png => raster::decode_png(r, path, limits)?,
        ImageFormat::Tiff => raster::decode_tiff(r, path, limits)?,
        ImageFormat::Jpeg => raster::decode_jpeg(r, path, limits)?,
        ImageFormat::Dng => {
            let mut bytes = Vec::new();
            r.read_to_end(&mut bytes).map_err(|e| Error::io(path, e))?;
            dng::decode_dng(&bytes, path, limits)?
        }
    };
    check_finite_image(&img, path)?;
    Ok(img)
}

fn check_finite_image(img: &Image, path: &Path) -> Result<()> {
    use rayon::prelude::*;
    for (c, p) in img.planes().iter().enumerate() {
        // The common case, every value finite, scanned in parallel.
        if p.as_slice()
            .is_some_and(|s| s.par_iter().all(|v| v.is_finite()))
        {
            continue;
        }
        if let Some(((y, x), v)) = p.indexed_iter().find(|(_, v)| !v.is_finite()) {
            let n = p.iter().filter(|v| !v.is_finite()).count();
            let chan = if img.channels() > 1 {
                format!(", channel {c}")
            } else {
                String::new()
            };
            return Err(Error::format(
                path,
                format!(
                    "image holds {n} non-finite value(s) in a plane; first {v} at row {y}, column {x}{chan}"
                ),
            ));
        }
    }
    Ok(())
}

fn npy_image(r: &mut impl std::io::Read, path: &Path, limits: &Limits) -> Result<Image> {
    let (header, data) = npy::read_checked(r, path, |h| {
        let (hh, ww) = match h.shape[..] {
            [hh, ww] | [hh, ww, 1 | 3] => (hh, ww),
            _ => {
                return Err(Error::format(
                    path,
                    format!(
                        "image array of shape {:?}; need (H, W), (H, W, 1) or (H, W, 3)",
                        h.shape
                    ),
                ));
            }
        };
        raster::check_pixels(path, hh as u64, ww as u64, limits)
    })?;
    let (h, w) = (header.shape[0], header.shape[1]);
    let c = header.shape.get(2).copied().unwrap_or(1);
    let v = data.into_f32();
    let planes: Vec<Plane> = if c == 1 {
        vec![Array2::from_shape_vec((h, w), v).expect("length matches the shape")]
    } else {
        (0..c)
            .map(|k| {
                let p: Vec<f32> = v[k..].iter().step_by(c).copied().collect();
                Array2::from_shape_vec((h, w), p).expect("length matches the shape")
            })
            .collect()
    };
    Ok(Image::from_planes(planes))
}

/// Reads a kernel as `f64`.
///
/// `.npy` files must hold a 2-D `f32` or `f64` array; PNG and TIFF files
/// must be grey (intensities scaled as in [`read_image`]). Each side must
/// be at most `limits.max_kernel_side`, checked before allocating, and
/// every element finite. The kernel is returned as stored: it is neither
/// checked for odd size nor normalised (that is the caller's policy).
///
/// # Errors
/// As [`read_image`]; [`Error::Format`] for a rank other than 2 or a colour
/// image; [`Error::TooLarge`] for a side over the limit.
pub fn read_kernel(path: impl AsRef<Path>, limits: &Limits) -> Result<Kernel> {
    let path = path.as_ref();
    let side = limits.max_kernel_side;
    let too_big = |h: usize, w: usize| {
        Error::too_large(
            path.display().to_string(),
            format!("kernel of {h} x {w} elements exceeds the limit of {side} per side"),
        )
    };
    let k = match ImageFormat::from_path(path)? {
        ImageFormat::Npy => {
            let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
            let mut r = std::io::BufReader::new(file);
            let (header, data) = npy::read_checked(&mut r, path, |h| match h.shape[..] {
                [hh, ww] if hh == 0 || ww == 0 => Err(Error::format(
                    path,
                    format!("empty kernel (shape {:?})", h.shape),
                )),
                [hh, ww] if hh > side || ww > side => Err(too_big(hh, ww)),
                [_, _] => Ok(()),
                _ => Err(Error::format(
                    path,
                    format!("kernel array of shape {:?}; need a 2-D array", h.shape),
                )),
            })?;
            Array2::from_shape_vec((header.shape[0], header.shape[1]), data.into_f64())
                .expect("length matches the shape")
        }
        _ => {
            let side64 = side as u64;
            let lim = Limits {
                max_pixels: side64.saturating_mul(side64),
                ..*limits
            };
            let img = read_image(path, &lim)?;
            if img.channels() != 1 {
                return Err(Error::format(
                    path,
                    format!("kernel image has {} channels; need grey", img.channels()),
                ));
            }
            let (h, w) = img.dim();
            if h > side || w > side {
                return Err(too_big(h, w));
            }
            img.planes()[0].mapv(f64::from)
        }
    };
    if let Some(((y, x), v)) = k.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(Error::format(
            path,
            format!("kernel holds a non-finite value {v} at row {y}, column {x}"),
        ));
    }
    Ok(k)
}

/// Writes a kernel as a 2-D `f64` `.npy` file, atomically.
///
/// # Errors
/// [`Error::Io`] naming `path` when the file cannot be written.
pub fn write_kernel_npy(path: impl AsRef<Path>, kernel: &Kernel) -> Result<()> {
    write_npy(path, &kernel.view())
}

/// Writes any 2-D `f64` array (a mu map, a spectrum) as `.npy`, atomically.
///
/// # Errors
/// [`Error::Io`] naming `path` when the file cannot be written.
pub fn write_npy_f64(path: impl AsRef<Path>, array: ArrayView2<f64>) -> Result<()> {
    write_npy(path, &array)
}

/// Writes an image as `f32` `.npy`, atomically: shape `(H, W)` for grey,
/// `(H, W, C)` (channels last) for colour. Values are stored exactly.
///
/// # Errors
/// [`Error::Io`] naming `path` when the file cannot be written.
pub fn write_image_npy(path: impl AsRef<Path>, image: &Image) -> Result<()> {
    if image.channels() == 1 {
        write_npy(path, &image.planes()[0].view())
    } else {
        let (h, w) = image.dim();
        let v = raster::interleave_f32(image);
        let a =
            ArrayView3::from_shape((h, w, image.channels()), &v).expect("length matches the shape");
        write_npy(path, &a)
    }
}

/// Writes an image in the format of `path`'s extension, atomically.
///
/// Sample formats: `.npy` only `f32`; PNG 8 or 16 bit (default 16); TIFF 8
/// or 16 bit (default 16) or `f32`. Integer formats clip to `[0, 1]` (NaN
/// to 0) and round: `round(clip(x) * (2^bits - 1))`. Grey images (one
/// plane) and RGB images (three planes) are supported.
///
/// # Errors
/// [`Error::Invalid`] for an unknown extension, a sample format the file
/// format cannot hold, or a channel count other than 1 or 3 (PNG, TIFF);
/// [`Error::Io`] naming `path` when the file cannot be written. On error,
/// nothing is left at `path` (an existing file is unchanged).
pub fn write_image(
    path: impl AsRef<Path>,
    image: &Image,
    options: &WriteOptions,
) -> Result<WriteReport> {
    let path = path.as_ref();
    let format = ImageFormat::from_path(path)?;
    let (h, w) = image.dim();
    let channels = image.channels();
    let values = (h * w * channels) as u64;
    if !format.is_writable() {
        return Err(Error::invalid(
            path.display().to_string(),
            format!("{format:?} files are read, not written; write .png, .tif or .npy"),
        ));
    }
    let sample_format = options.sample_format.unwrap_or(match format {
        ImageFormat::Npy => SampleFormat::F32,
        _ => SampleFormat::U16,
    });
    let invalid = |msg: String| Error::invalid(path.display().to_string(), msg);
    let mut report = WriteReport {
        format,
        sample_format,
        values,
        clipped: 0,
        nonfinite: 0,
    };
    if format == ImageFormat::Npy {
        if sample_format != SampleFormat::F32 {
            return Err(invalid(format!(
                ".npy images are written as f32, not {sample_format}-bit"
            )));
        }
        write_image_npy(path, image)?;
        return Ok(report);
    }
    if channels != 1 && channels != 3 {
        return Err(invalid(format!(
            "cannot write a {channels}-channel image as PNG/TIFF; need 1 (grey) or 3 (RGB)"
        )));
    }
    let (wu, hu) = match (u32::try_from(w), u32::try_from(h)) {
        (Ok(a), Ok(b)) => (a, b),
        _ => {
            return Err(invalid(format!(
                "image of {w} x {h} is too large for PNG/TIFF"
            )));
        }
    };
    match (format, sample_format) {
        (ImageFormat::Png, SampleFormat::F32) => {
            return Err(invalid(
                "PNG cannot hold f32 samples; use 8 or 16 bit, or write .tif/.npy".into(),
            ));
        }
        (ImageFormat::Png, SampleFormat::U8) => {
            let q = raster::quantise_image(image, 255.0, |v| v as u8);
            (report.clipped, report.nonfinite) = (q.clipped, q.nonfinite);
            write_atomic(path, |f| {
                raster::encode_png(f, wu, hu, channels, &q.samples, false)
            })?;
        }
        (ImageFormat::Png, SampleFormat::U16) => {
            let q = raster::quantise_image(image, 65535.0, |v| v as u16);
            (report.clipped, report.nonfinite) = (q.clipped, q.nonfinite);
            let bytes: Vec<u8> = q.samples.iter().flat_map(|s| s.to_ne_bytes()).collect();
            write_atomic(path, |f| {
                raster::encode_png(f, wu, hu, channels, &bytes, true)
            })?;
        }
        (ImageFormat::Tiff, sf) => {
            use tiff::encoder::{TiffEncoder, colortype};
            let tiff_err = std::io::Error::other;
            let rgb = channels == 3;
            match sf {
                SampleFormat::U8 => {
                    let q = raster::quantise_image(image, 255.0, |v| v as u8);
                    (report.clipped, report.nonfinite) = (q.clipped, q.nonfinite);
                    write_atomic(path, |f| {
                        let mut enc = TiffEncoder::new(f).map_err(tiff_err)?;
                        if rgb {
                            enc.write_image::<colortype::RGB8>(wu, hu, &q.samples)
                        } else {
                            enc.write_image::<colortype::Gray8>(wu, hu, &q.samples)
                        }
                        .map_err(tiff_err)
                    })?;
                }
                SampleFormat::U16 => {
                    let q = raster::quantise_image(image, 65535.0, |v| v as u16);
                    (report.clipped, report.nonfinite) = (q.clipped, q.nonfinite);
                    write_atomic(path, |f| {
                        let mut enc = TiffEncoder::new(f).map_err(tiff_err)?;
                        if rgb {
                            enc.write_image::<colortype::RGB16>(wu, hu, &q.samples)
                        } else {
                            enc.write_image::<colortype::Gray16>(wu, hu, &q.samples)
                        }
                        .map_err(tiff_err)
                    })?;
                }
                SampleFormat::F32 => {
                    let v = raster::interleave_f32(image);
                    write_atomic(path, |f| {
                        let mut enc = TiffEncoder::new(f).map_err(tiff_err)?;
                        if rgb {
                            enc.write_image::<colortype::RGB32Float>(wu, hu, &v)
                        } else {
                            enc.write_image::<colortype::Gray32Float>(wu, hu, &v)
                        }
                        .map_err(tiff_err)
                    })?;
                }
            }
        }
        (ImageFormat::Npy | ImageFormat::Jpeg | ImageFormat::Dng, _) => {
            unreachable!("handled above")
        }
    }
    Ok(report)
}
