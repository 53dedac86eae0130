//! NumPy `.npy` files: little-endian `f32` / `f64` arrays in C order.
//!
//! The format (NumPy Enhancement Proposal 1, "A simple file format for
//! NumPy arrays", and `numpy.lib.format`):
//!
//! ```text
//! magic   "\x93NUMPY"                      6 bytes
//! version major, minor                     2 bytes (1.0, 2.0 or 3.0)
//! hlen    header length, little endian     u16 for 1.0, u32 for 2.0 / 3.0
//! header  Python dict literal, ASCII (3.0: UTF-8), padded with spaces and
//!         ended by '\n' so that the data start at a multiple of 64 bytes:
//!         {'descr': '<f8', 'fortran_order': False, 'shape': (3, 4), }
//! data    the elements in C (row-major) order
//! ```
//!
//! Reading accepts versions 1.0, 2.0 and 3.0, dtypes `<f4` and `<f8` (and
//! `=f4`/`=f8`, native order, which NumPy itself never writes), and C order
//! only. Writing produces version 1.0 (2.0 only if the header would not fit
//! a 1.0 header, which needs an absurd rank) exactly as `numpy.save` does.
//!
//! Every size in the header is checked against [`Limits`] before any array
//! memory is allocated, and the data length is checked against the shape.
//!
//! Hand-written rather than `npyz` or `ndarray-npy`, by measurement
//! (against npyz 0.9.1 with these limits checked from its header before
//! the data): npyz did not panic on 20,000 mutants of `tests/data/*.npy`,
//! but it reads a big-endian `>f8` file that this reader
//! refuses with a message naming the fix (the `bad_*.npy` golden files),
//! and its errors are not one clear line: "failed to fill whole buffer"
//! for truncated data (here: the shape, the bytes needed and found), a
//! seven-line parser trace for a `;` in the header dict (here: "expected
//! ':' at byte 8"). The header checks and their messages would stay here
//! around it, and only the byte reading would move; reading a
//! 4096 x 4096 `<f4` file as `f64` took 0.262 s with npyz against 0.205 s
//! here (best of 5). `ndarray-npy` 0.11 needs rustc 1.88, above this
//! workspace's `rust-version` 1.85.

use std::io::{self, Read, Write};
use std::path::Path;

use ndarray::{ArrayD, ArrayView, Dimension, IxDyn};

use crate::{Error, Limits, Result};

/// The magic string at the start of every `.npy` file.
pub const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// Longest header accepted on reading, in bytes. NumPy's own `np.load`
/// refuses headers over 10 000 bytes unless told otherwise; this is a
/// generous bound against a crafted header length.
pub const MAX_HEADER_LEN: usize = 65_536;

/// Element type of an `.npy` array this crate reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NpyDtype {
    /// Little-endian IEEE 754 binary32, descr `<f4`.
    F32,
    /// Little-endian IEEE 754 binary64, descr `<f8`.
    F64,
}

impl NpyDtype {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            NpyDtype::F32 => 4,
            NpyDtype::F64 => 8,
        }
    }

    /// The NumPy `descr` string.
    pub fn descr(self) -> &'static str {
        match self {
            NpyDtype::F32 => "<f4",
            NpyDtype::F64 => "<f8",
        }
    }
}

/// The parsed header of an `.npy` file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NpyHeader {
    /// Format version `(major, minor)`.
    pub version: (u8, u8),
    /// Element type.
    pub dtype: NpyDtype,
    /// Array shape, outermost axis first.
    pub shape: Vec<usize>,
}

impl NpyHeader {
    /// Number of elements (the product of the shape; 1 for rank 0), or
    /// `None` on overflow.
    pub fn len(&self) -> Option<usize> {
        self.shape
            .iter()
            .try_fold(1usize, |acc, &d| acc.checked_mul(d))
    }

    /// Whether the array has no elements (or the size overflows).
    pub fn is_empty(&self) -> bool {
        self.len().is_none_or(|n| n == 0)
    }
}

/// The elements of an `.npy` array, in C order, in the file's type.
#[derive(Clone, Debug, PartialEq)]
pub enum NpyData {
    /// `<f4` elements.
    F32(Vec<f32>),
    /// `<f8` elements.
    F64(Vec<f64>),
}

impl NpyData {
    /// The elements converted to `f64` (exact for both types).
    pub fn into_f64(self) -> Vec<f64> {
        match self {
            NpyData::F32(v) => v.into_iter().map(f64::from).collect(),
            NpyData::F64(v) => v,
        }
    }

    /// The elements converted to `f32` (rounded to nearest for `f64`).
    pub fn into_f32(self) -> Vec<f32> {
        match self {
            NpyData::F32(v) => v,
            NpyData::F64(v) => v.into_iter().map(|x| x as f32).collect(),
        }
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        match self {
            NpyData::F32(v) => v.len(),
            NpyData::F64(v) => v.len(),
        }
    }

    /// Whether there are no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// An element type that can be written to `.npy`: `f32` or `f64`.
pub trait NpyElement: Copy {
    /// The NumPy `descr` of this type.
    const DESCR: &'static str;
    /// Appends the little-endian bytes of `self` to `out`.
    fn put_le(self, out: &mut Vec<u8>);
}

impl NpyElement for f32 {
    const DESCR: &'static str = "<f4";
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl NpyElement for f64 {
    const DESCR: &'static str = "<f8";
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

fn bad(path: &Path, msg: impl Into<String>) -> Error {
    Error::format(path, msg)
}

/// Reads into `buf` until it is full or the input ends; returns the number
/// of bytes read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Reads and parses the magic, version and header of an `.npy` stream,
/// leaving `r` at the first data byte. `path` only names the source in
/// errors.
///
/// # Errors
/// [`Error::Format`] for a bad magic string, an unknown version, a header
/// that is too long, not ASCII/UTF-8 or not the dict NumPy writes, an
/// unsupported dtype (anything but little-endian `f4`/`f8`; big-endian is
/// named as such), or Fortran order; [`Error::Io`] when reading fails.
pub fn read_header(r: &mut impl Read, path: &Path) -> Result<NpyHeader> {
    let mut pre = [0u8; 8];
    let n = read_full(r, &mut pre).map_err(|e| Error::io(path, e))?;
    if n < 8 || &pre[..6] != MAGIC {
        return Err(bad(
            path,
            "not a .npy file (missing the \\x93NUMPY magic string)",
        ));
    }
    let version = (pre[6], pre[7]);
    let hlen = match version {
        (1, 0) => {
            let mut b = [0u8; 2];
            if read_full(r, &mut b).map_err(|e| Error::io(path, e))? < 2 {
                return Err(bad(path, "truncated .npy header"));
            }
            u16::from_le_bytes(b) as usize
        }
        (2, 0) | (3, 0) => {
            let mut b = [0u8; 4];
            if read_full(r, &mut b).map_err(|e| Error::io(path, e))? < 4 {
                return Err(bad(path, "truncated .npy header"));
            }
            u32::from_le_bytes(b) as usize
        }
        (a, b) => {
            return Err(bad(
                path,
                format!("unsupported .npy format version {a}.{b} (need 1.0, 2.0 or 3.0)"),
            ));
        }
    };
    if hlen > MAX_HEADER_LEN {
        return Err(bad(
            path,
            format!(".npy header of {hlen} bytes is longer than the {MAX_HEADER_LEN} accepted"),
        ));
    }
    let mut text = vec![0u8; hlen];
    if read_full(r, &mut text).map_err(|e| Error::io(path, e))? < hlen {
        return Err(bad(path, "truncated .npy header"));
    }
    let text = if version.0 >= 3 {
        std::str::from_utf8(&text)
            .map_err(|_| bad(path, ".npy header is not UTF-8"))?
            .to_owned()
    } else {
        if !text.is_ascii() {
            return Err(bad(path, ".npy header is not ASCII"));
        }
        String::from_utf8(text).expect("ASCII is UTF-8")
    };
    let dict = parse_dict(&text).map_err(|m| bad(path, format!("bad .npy header: {m}")))?;
    let (descr, fortran, shape) = dict;
    if fortran {
        return Err(bad(
            path,
            "Fortran-order (column-major) .npy arrays are not supported; \
             save a C-order array (numpy.ascontiguousarray)",
        ));
    }
    let dtype = match descr.as_str() {
        "<f4" | "=f4" => NpyDtype::F32,
        "<f8" | "=f8" => NpyDtype::F64,
        d if d.starts_with('>') => {
            return Err(bad(
                path,
                format!(
                    "big-endian dtype '{d}' is not supported; \
                     save little-endian '<f4' or '<f8' (array.astype('<f8'))"
                ),
            ));
        }
        d => {
            return Err(bad(
                path,
                format!("dtype '{d}' is not supported; need float32 '<f4' or float64 '<f8'"),
            ));
        }
    };
    Ok(NpyHeader {
        version,
        dtype,
        shape,
    })
}

/// The three header fields: `descr`, `fortran_order`, `shape`.
type HeaderDict = (String, bool, Vec<usize>);

/// Parses the Python dict literal of an `.npy` header (the subset NumPy
/// writes: string keys; string, boolean and integer-tuple values).
fn parse_dict(s: &str) -> std::result::Result<HeaderDict, String> {
    let mut p = Parser {
        s: s.as_bytes(),
        i: 0,
    };
    let mut descr = None;
    let mut fortran = None;
    let mut shape = None;
    p.ws();
    p.expect(b'{')?;
    loop {
        p.ws();
        if p.eat(b'}') {
            break;
        }
        let key = p.string()?;
        p.ws();
        p.expect(b':')?;
        p.ws();
        match key.as_str() {
            "descr" if descr.is_none() => {
                if p.peek() == Some(b'[') {
                    return Err("structured dtypes are not supported".into());
                }
                descr = Some(p.string()?);
            }
            "fortran_order" if fortran.is_none() => fortran = Some(p.boolean()?),
            "shape" if shape.is_none() => shape = Some(p.tuple()?),
            "descr" | "fortran_order" | "shape" => return Err(format!("key '{key}' repeated")),
            _ => return Err(format!("unexpected key '{key}'")),
        }
        p.ws();
        if p.eat(b',') {
            continue;
        }
        p.ws();
        p.expect(b'}')?;
        break;
    }
    p.ws();
    if p.i != p.s.len() {
        return Err("text after the closing '}'".into());
    }
    Ok((
        descr.ok_or("missing key 'descr'")?,
        fortran.ok_or("missing key 'fortran_order'")?,
        shape.ok_or("missing key 'shape'")?,
    ))
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn ws(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.i += 1;
        }
    }

    fn eat(&mut self, c: u8) -> bool {
        if self.peek() == Some(c) {
            self.i += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, c: u8) -> std::result::Result<(), String> {
        if self.eat(c) {
            Ok(())
        } else {
            Err(format!("expected '{}' at byte {}", char::from(c), self.i))
        }
    }

    fn string(&mut self) -> std::result::Result<String, String> {
        let q = match self.peek() {
            Some(q @ (b'\'' | b'"')) => q,
            _ => return Err(format!("expected a quoted string at byte {}", self.i)),
        };
        self.i += 1;
        let start = self.i;
        while let Some(c) = self.peek() {
            if c == q {
                let v = String::from_utf8_lossy(&self.s[start..self.i]).into_owned();
                self.i += 1;
                return Ok(v);
            }
            if c == b'\\' {
                return Err("escapes in header strings are not supported".into());
            }
            self.i += 1;
        }
        Err("unterminated string".into())
    }

    fn boolean(&mut self) -> std::result::Result<bool, String> {
        let rest = &self.s[self.i..];
        if rest.starts_with(b"True") {
            self.i += 4;
            Ok(true)
        } else if rest.starts_with(b"False") {
            self.i += 5;
            Ok(false)
        } else {
            Err(format!("expected True or False at byte {}", self.i))
        }
    }

    fn tuple(&mut self) -> std::result::Result<Vec<usize>, String> {
        self.expect(b'(')?;
        let mut v = Vec::new();
        loop {
            self.ws();
            if self.eat(b')') {
                break;
            }
            let start = self.i;
            while matches!(self.peek(), Some(b'0'..=b'9')) {
                self.i += 1;
            }
            if start == self.i {
                return Err(format!(
                    "expected a non-negative integer at byte {}",
                    self.i
                ));
            }
            let digits = std::str::from_utf8(&self.s[start..self.i]).expect("digits are ASCII");
            let d: usize = digits
                .parse()
                .map_err(|_| format!("dimension {digits} is too large"))?;
            // Python 2 wrote long integers with an 'L' suffix.
            self.eat(b'L');
            v.push(d);
            if v.len() > 32 {
                return Err("more than 32 dimensions".into());
            }
            self.ws();
            if self.eat(b',') {
                continue;
            }
            self.ws();
            self.expect(b')')?;
            break;
        }
        Ok(v)
    }
}

/// Reads the elements that `header` announces from `r`, then checks that
/// the stream ends there. The caller must have checked the size against
/// its limits: this allocates `header.len()` elements.
///
/// # Errors
/// [`Error::Format`] when the data are shorter than the shape needs or
/// followed by extra bytes; [`Error::Io`] when reading fails.
pub fn read_data(r: &mut impl Read, header: &NpyHeader, path: &Path) -> Result<NpyData> {
    let n = header
        .len()
        .ok_or_else(|| bad(path, format!("shape {:?} overflows", header.shape)))?;
    let size = header.dtype.size();
    let expected = n
        .checked_mul(size)
        .ok_or_else(|| bad(path, format!("shape {:?} overflows", header.shape)))?;
    // Convert in chunks so the raw bytes are never held twice.
    const CHUNK_BYTES: usize = 1 << 20;
    let mut buf = vec![0u8; CHUNK_BYTES.min(expected)];
    let mut done = 0usize;
    let mut data = match header.dtype {
        NpyDtype::F32 => NpyData::F32(Vec::with_capacity(n)),
        NpyDtype::F64 => NpyData::F64(Vec::with_capacity(n)),
    };
    while done < expected {
        let want = (expected - done).min(buf.len());
        let got = read_full(r, &mut buf[..want]).map_err(|e| Error::io(path, e))?;
        if got < want {
            return Err(bad(
                path,
                format!(
                    "truncated .npy data: shape {:?} of {} needs {expected} bytes, found {}",
                    header.shape,
                    header.dtype.descr(),
                    done + got
                ),
            ));
        }
        match &mut data {
            NpyData::F32(v) => v.extend(
                buf[..want]
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))),
            ),
            NpyData::F64(v) => v.extend(
                buf[..want]
                    .chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))),
            ),
        }
        done += want;
    }
    let mut extra = [0u8; 1];
    if read_full(r, &mut extra).map_err(|e| Error::io(path, e))? > 0 {
        return Err(bad(
            path,
            format!(
                "unexpected bytes after the {expected} data bytes of shape {:?}",
                header.shape
            ),
        ));
    }
    Ok(data)
}

/// Reads a whole `.npy` stream whose shape `check` accepts. `check` runs on
/// the header before any array memory is allocated.
pub(crate) fn read_checked(
    r: &mut impl Read,
    path: &Path,
    check: impl FnOnce(&NpyHeader) -> Result<()>,
) -> Result<(NpyHeader, NpyData)> {
    let header = read_header(r, path)?;
    check(&header)?;
    let data = read_data(r, &header, path)?;
    Ok((header, data))
}

/// Reads any `.npy` array of rank 1 to 3 as `f64`.
///
/// The total number of elements must not exceed `3 * limits.max_pixels`
/// (a colour image at the pixel limit); it is checked from the header
/// before allocating.
///
/// # Errors
/// The errors of [`read_header`] and [`read_data`]; [`Error::TooLarge`]
/// when the array exceeds the limit; [`Error::Format`] for rank 0 or above 3
/// and for empty arrays.
pub fn read_npy_f64(path: impl AsRef<Path>, limits: &Limits) -> Result<ArrayD<f64>> {
    let path = path.as_ref();
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut r = io::BufReader::new(file);
    let (header, data) = read_checked(&mut r, path, |h| {
        if h.shape.is_empty() || h.shape.len() > 3 {
            return Err(bad(
                path,
                format!(
                    "array of rank {} (shape {:?}); need rank 1 to 3",
                    h.shape.len(),
                    h.shape
                ),
            ));
        }
        check_elements(path, h, limits.max_pixels.saturating_mul(3))
    })?;
    Ok(
        ArrayD::from_shape_vec(IxDyn(&header.shape), data.into_f64())
            .expect("data length matches the shape"),
    )
}

/// Errors unless the array is non-empty and has at most `max` elements.
pub(crate) fn check_elements(path: &Path, h: &NpyHeader, max: u64) -> Result<()> {
    match h.len() {
        Some(0) => Err(bad(path, format!("empty array (shape {:?})", h.shape))),
        Some(n) if (n as u64) <= max => Ok(()),
        _ => Err(Error::too_large(
            path.display().to_string(),
            format!(
                "array of shape {:?} exceeds the limit of {max} elements",
                h.shape
            ),
        )),
    }
}

/// The header bytes `numpy.save` writes for `descr` and `shape` (format
/// 1.0, or 2.0 when the header exceeds 65535 bytes), including magic,
/// version and length, padded so the data start at a multiple of 64.
pub fn header_bytes(descr: &str, shape: &[usize]) -> Vec<u8> {
    let dims = match shape {
        [d] => format!("({d},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {dims}, }}");
    // numpy.lib.format._wrap_header: pad with spaces so that
    // magic + version + length + header (ending in '\n') is a multiple of 64.
    let (version, len_bytes) = if dict.len() + 1 + 10 <= 65535 {
        (1u8, 2usize)
    } else {
        (2u8, 4usize)
    };
    let pre = MAGIC.len() + 2 + len_bytes;
    let pad = (64 - (pre + dict.len() + 1) % 64) % 64;
    dict.extend(std::iter::repeat_n(' ', pad));
    dict.push('\n');
    let mut out = Vec::with_capacity(pre + dict.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[version, 0]);
    if version == 1 {
        out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    } else {
        out.extend_from_slice(&(dict.len() as u32).to_le_bytes());
    }
    out.extend_from_slice(dict.as_bytes());
    out
}

/// Writes `array` as `.npy` (format 1.0, little-endian, C order) into `w`,
/// in logical row-major order whatever the array's memory layout.
pub fn write_npy_to<T: NpyElement, D: Dimension>(
    w: &mut impl Write,
    array: &ArrayView<T, D>,
) -> io::Result<()> {
    w.write_all(&header_bytes(T::DESCR, array.shape()))?;
    let mut buf = Vec::with_capacity(1 << 16);
    for &x in array.iter() {
        x.put_le(&mut buf);
        if buf.len() >= 1 << 16 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)
}

/// Writes `array` atomically to the file `path` as `.npy` (format 1.0,
/// little-endian `f32` or `f64`, C order).
///
/// # Errors
/// [`Error::Io`] naming `path` when the file cannot be written.
pub fn write_npy<T: NpyElement, D: Dimension>(
    path: impl AsRef<Path>,
    array: &ArrayView<T, D>,
) -> Result<()> {
    super::write_atomic(path, |w| write_npy_to(w, array))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    fn p() -> &'static Path {
        Path::new("t.npy")
    }

    fn with_header(dict: &str) -> Vec<u8> {
        let mut v = MAGIC.to_vec();
        v.extend_from_slice(&[1, 0]);
        v.extend_from_slice(&(dict.len() as u16).to_le_bytes());
        v.extend_from_slice(dict.as_bytes());
        v
    }

    #[test]
    fn parses_numpy_header_variants() {
        let h =
            read_header(
                &mut &with_header(
                    "{'descr': '<f8', 'fortran_order': False, 'shape': (3, 4), }   \n",
                )[..],
                p(),
            )
            .unwrap();
        assert_eq!(h.dtype, NpyDtype::F64);
        assert_eq!(h.shape, vec![3, 4]);
        // Double quotes, key order, no trailing comma, 1-tuple, Python 2 'L'.
        let h = read_header(
            &mut &with_header("{\"shape\": (5L,), \"fortran_order\": False, \"descr\": \"<f4\"}\n")
                [..],
            p(),
        )
        .unwrap();
        assert_eq!(h.dtype, NpyDtype::F32);
        assert_eq!(h.shape, vec![5]);
        // Rank 0.
        let h = read_header(
            &mut &with_header("{'descr': '<f8', 'fortran_order': False, 'shape': (), }\n")[..],
            p(),
        )
        .unwrap();
        assert!(h.shape.is_empty());
        assert_eq!(h.len(), Some(1));
    }

    #[test]
    fn header_errors_are_specific() {
        let cases = [
            (
                "{'descr': '>f8', 'fortran_order': False, 'shape': (2,), }",
                "big-endian",
            ),
            (
                "{'descr': '<i4', 'fortran_order': False, 'shape': (2,), }",
                "'<i4' is not supported",
            ),
            (
                "{'descr': '<f8', 'fortran_order': True, 'shape': (2,), }",
                "Fortran",
            ),
            (
                "{'descr': '<f8', 'shape': (2,), }",
                "missing key 'fortran_order'",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), 'x': 1}",
                "unexpected key",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (-2,), }",
                "non-negative integer",
            ),
            (
                "{'descr': [('a', '<f8')], 'fortran_order': False, 'shape': (2,), }",
                "structured",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (99999999999999999999999,), }",
                "too large",
            ),
            (
                "{'descr': '<f8', 'fortran_order': Maybe, 'shape': (2,), }",
                "True or False",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), } junk",
                "after the closing",
            ),
            ("{'descr': '<f8", "unterminated"),
        ];
        for (dict, want) in cases {
            let msg = read_header(&mut &with_header(dict)[..], p())
                .unwrap_err()
                .to_string();
            assert!(msg.contains(want) && msg.contains("t.npy"), "{dict}: {msg}");
        }
    }

    #[test]
    fn bad_magic_version_and_truncation() {
        let msg = read_header(&mut &b"PK\x03\x04not npy"[..], p())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("not a .npy file"), "{msg}");
        let msg = read_header(&mut &b"\x93NUMPY\x04\x00\x10\x00"[..], p())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("version 4.0"), "{msg}");
        let mut v = with_header("{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }");
        v.truncate(20);
        let msg = read_header(&mut &v[..], p()).unwrap_err().to_string();
        assert!(msg.contains("truncated .npy header"), "{msg}");
        // A 2.0 header announcing 4 GiB is refused before reading it.
        let msg = read_header(&mut &b"\x93NUMPY\x02\x00\xff\xff\xff\xff"[..], p())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("longer than"), "{msg}");
    }

    #[test]
    fn data_truncated_or_trailing() {
        let mut v = header_bytes("<f8", &[3]);
        v.extend_from_slice(&1.0f64.to_le_bytes());
        v.extend_from_slice(&2.0f64.to_le_bytes());
        let mut r = &v[..];
        let h = read_header(&mut r, p()).unwrap();
        let msg = read_data(&mut r, &h, p()).unwrap_err().to_string();
        assert!(msg.contains("needs 24 bytes, found 16"), "{msg}");

        v.extend_from_slice(&3.0f64.to_le_bytes());
        v.push(0);
        let mut r = &v[..];
        let h = read_header(&mut r, p()).unwrap();
        let msg = read_data(&mut r, &h, p()).unwrap_err().to_string();
        assert!(msg.contains("unexpected bytes after"), "{msg}");
    }

    #[test]
    fn header_layout_is_numpys() {
        let h = header_bytes("<f8", &[2, 3]);
        assert_eq!(h.len() % 64, 0);
        assert_eq!(&h[..8], b"\x93NUMPY\x01\x00");
        assert_eq!(u16::from_le_bytes([h[8], h[9]]) as usize, h.len() - 10);
        assert_eq!(*h.last().unwrap(), b'\n');
        let text = std::str::from_utf8(&h[10..]).unwrap();
        assert!(text.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }"));
        let h1 = header_bytes("<f4", &[7]);
        assert!(
            std::str::from_utf8(&h1[10..])
                .unwrap()
                .contains("'shape': (7,), }")
        );
    }

    #[test]
    fn writes_logical_order_of_transposed_views() {
        let a = array![[1.0f64, 2.0, 3.0], [4.0, 5.0, 6.0]];
        let t = a.t();
        let mut out = Vec::new();
        write_npy_to(&mut out, &t).unwrap();
        let mut r = &out[..];
        let h = read_header(&mut r, p()).unwrap();
        assert_eq!(h.shape, vec![3, 2]);
        let d = read_data(&mut r, &h, p()).unwrap().into_f64();
        assert_eq!(d, vec![1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
    }
}
