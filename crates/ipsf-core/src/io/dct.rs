//! A decoder for sequential DCT JPEG streams of 8 and 12 bits per sample
//! (ITU T.81 processes 1 and 2: baseline and extended sequential, Huffman
//! coding) that gives libjpeg-turbo's samples: for the 12-bit tiles of
//! DNG's Compression 7 in the lossy modes of cinema cameras (no crate the
//! project can use reads 12-bit DCT JPEG), and for 8-bit JPEG files, whose
//! colour the `image` crate's decoder gives up to 4 levels away from
//! libjpeg's (its IDCT, chroma upsampling and colour conversion differ).
//! Written to the standard and to libjpeg-turbo's arithmetic:
//!
//! - markers as Annex B defines them (DQT with 8- or 16-bit tables, DHT,
//!   SOF0 / SOF1, DRI, SOS; restart markers between intervals; APP14
//!   Adobe for the colour transform: three components are YCbCr unless it
//!   says 0);
//! - Huffman decoding as F.2.2.3 (canonical codes, `MAXCODE` / `VALPTR`),
//!   with the stuffed zero byte after every `0xFF` of the entropy-coded data;
//! - DC differences and AC run-lengths as F.2.2.1 and F.2.2.2 (EXTEND);
//! - the inverse DCT of A.3.3 in libjpeg's accurate integer form
//!   (`jpeg_idct_islow`: Loeffler, Ligtenberg and Moschytz's 12-multiply
//!   factorisation in 13-bit fixed point, 2 extra bits in the first pass at
//!   8 bits, 1 at 12), with its output range limiting;
//! - chroma subsampled 2 x 1 or 2 x 2 upsampled by libjpeg's "fancy"
//!   triangle filters (`h2v1_fancy_upsample`, `h2v2_fancy_upsample`), and
//!   YCbCr converted to RGB with its 16-bit fixed-point tables (JFIF's
//!   ITU-R BT.601 full-range equations).
//!
//! Streams of other kinds (progressive, arithmetic-coded, CMYK, other
//! sampling factors) are left to the caller's other decoder ([`probe`]).

/// The zig-zag order of Figure A.6: `ZIGZAG[k]` is the natural (row-major)
/// index of the `k`-th coefficient in the coded order.
const ZIGZAG: [usize; 64] = [
    0, 1, 8, 16, 9, 2, 3, 10, 17, 24, 32, 25, 18, 11, 4, 5, 12, 19, 26, 33, 40, 48, 41, 34, 27, 20,
    13, 6, 7, 14, 21, 28, 35, 42, 49, 56, 57, 50, 43, 36, 29, 22, 15, 23, 30, 37, 44, 51, 58, 59,
    52, 45, 38, 31, 39, 46, 53, 60, 61, 54, 47, 55, 62, 63,
];

/// A Huffman table as F.2.2.3 decodes with it.
#[derive(Clone, Debug)]
struct Huffman {
    /// Largest code of each length 1..=16 (`-1`: no code of that length).
    maxcode: [i32; 17],
    /// Index into `values` of the first code of each length, minus that code.
    valptr: [i32; 17],
    values: Vec<u8>,
}

impl Huffman {
    /// The table of a DHT segment's 16 counts and its symbols (C.2).
    fn new(counts: &[u8; 16], values: Vec<u8>) -> Result<Huffman, String> {
        let total: usize = counts.iter().map(|&c| usize::from(c)).sum();
        if total != values.len() || total > 256 {
            return Err("a Huffman table whose counts do not match its symbols".into());
        }
        let (mut maxcode, mut valptr) = ([-1i32; 17], [0i32; 17]);
        let (mut code, mut k) = (0i32, 0i32);
        for len in 1..=16 {
            let n = i32::from(counts[len - 1]);
            if n > 0 {
                valptr[len] = k - code;
                code += n;
                k += n;
                maxcode[len] = code - 1;
            }
            if code > (1 << len) {
                return Err("a Huffman table with more codes than its lengths allow".into());
            }
            code <<= 1;
        }
        Ok(Huffman {
            maxcode,
            valptr,
            values,
        })
    }
}

/// The entropy-coded data's bits, most significant first, without the
/// stuffed zero bytes; past a marker (or the end) it reads zero bits and
/// counts them, so a truncated scan is an error, not a loop.
struct Bits<'a> {
    s: &'a [u8],
    pos: usize,
    acc: u32,
    n: u32,
    /// Bits read past the end of the entropy-coded segment.
    past: u32,
}

impl<'a> Bits<'a> {
    fn new(s: &'a [u8], pos: usize) -> Self {
        Bits {
            s,
            pos,
            acc: 0,
            n: 0,
            past: 0,
        }
    }

    fn bit(&mut self) -> Result<u32, String> {
        if self.n == 0 {
            let byte = match self.s.get(self.pos) {
                Some(0xFF) if self.s.get(self.pos + 1) == Some(&0x00) => {
                    self.pos += 2;
                    0xFF
                }
                Some(0xFF) | None => {
                    // A marker (or the end): zero bits, a few at most.
                    self.past += 8;
                    if self.past > 64 {
                        return Err("the entropy-coded data end before the scan does".into());
                    }
                    0
                }
                Some(&b) => {
                    self.pos += 1;
                    b
                }
            };
            self.acc = u32::from(byte);
            self.n = 8;
        }
        self.n -= 1;
        Ok((self.acc >> self.n) & 1)
    }

    fn bits(&mut self, count: u32) -> Result<u32, String> {
        let mut v = 0;
        for _ in 0..count {
            v = (v << 1) | self.bit()?;
        }
        Ok(v)
    }

    /// DECODE of F.2.2.3.
    fn decode(&mut self, h: &Huffman) -> Result<u8, String> {
        let mut code = self.bit()? as i32;
        for len in 1..=16 {
            if code <= h.maxcode[len] {
                let i = (h.valptr[len] + code) as usize;
                return h
                    .values
                    .get(i)
                    .copied()
                    .ok_or_else(|| "a Huffman code outside its table".to_string());
            }
            code = (code << 1) | self.bit()? as i32;
        }
        Err("a Huffman code longer than 16 bits".into())
    }

    /// RECEIVE and EXTEND of F.2.2.1: the signed value of `s` bits.
    fn receive_extend(&mut self, s: u8) -> Result<i32, String> {
        if s == 0 {
            return Ok(0);
        }
        if s > 16 {
            return Err(format!("a coefficient category of {s} bits"));
        }
        let v = self.bits(u32::from(s))? as i32;
        Ok(if v < 1 << (s - 1) {
            v - (1 << s) + 1
        } else {
            v
        })
    }

    /// Moves past the restart marker that ends an interval (the rest of
    /// the current byte is padding), or fails when there is none.
    fn restart(&mut self) -> Result<(), String> {
        self.n = 0;
        self.past = 0;
        match (self.s.get(self.pos), self.s.get(self.pos + 1)) {
            (Some(0xFF), Some(m)) if (0xD0..=0xD7).contains(m) => {
                self.pos += 2;
                Ok(())
            }
            _ => Err("a restart marker is missing".into()),
        }
    }
}

/// One frame component and its decoded samples.
#[derive(Clone, Debug)]
struct Component {
    id: u8,
    /// Sampling factors (1 or 2).
    h: usize,
    v: usize,
    quant: usize,
    /// Blocks per row and rows of blocks of its plane (whole MCUs).
    blocks_w: usize,
    blocks_h: usize,
    /// Its real (downsampled) width and height:
    /// `ceil(X h / h_max)`, `ceil(Y v / v_max)`.
    width: usize,
    height: usize,
    /// Samples, `blocks_h * 8` rows of `blocks_w * 8`.
    samples: Vec<i32>,
}

/// A decoded frame: its components' planes, before upsampling and colour
/// conversion.
#[derive(Clone, Debug)]
struct Frame {
    precision: u8,
    width: usize,
    height: usize,
    comps: Vec<Component>,
    /// The APP14 Adobe marker's colour transform (0: none, 1: YCbCr).
    adobe_transform: Option<u8>,
}

/// `FIX(x)` of libjpeg's islow IDCT: `round(x 2^13)` (`CONST_BITS` 13).
const FIX_0_298631336: i64 = 2446;
const FIX_0_390180644: i64 = 3196;
const FIX_0_541196100: i64 = 4433;
const FIX_0_765366865: i64 = 6270;
const FIX_0_899976223: i64 = 7373;
const FIX_1_175875602: i64 = 9633;
const FIX_1_501321110: i64 = 12299;
const FIX_1_847759065: i64 = 15137;
const FIX_1_961570560: i64 = 16069;
const FIX_2_053119869: i64 = 16819;
const FIX_2_562915447: i64 = 20995;
const FIX_3_072711026: i64 = 25172;
const CONST_BITS: u32 = 13;

/// `(x + 2^(n-1)) >> n`, libjpeg's DESCALE (arithmetic shift).
fn descale(x: i64, n: u32) -> i64 {
    (x + (1 << (n - 1))) >> n
}

/// One 8-point pass of the islow IDCT on `v` (dequantised coefficients or
/// the first pass's output): the even part from `v[0], v[2], v[4], v[6]`,
/// the odd part from the rest, returning the 8 outputs before descaling,
/// scaled by `2^CONST_BITS`.
fn idct_1d(v: [i64; 8]) -> [i64; 8] {
    let z1 = (v[2] + v[6]) * FIX_0_541196100;
    let tmp2 = z1 - v[6] * FIX_1_847759065;
    let tmp3 = z1 + v[2] * FIX_0_765366865;
    let tmp0 = (v[0] + v[4]) << CONST_BITS;
    let tmp1 = (v[0] - v[4]) << CONST_BITS;
    let (tmp10, tmp13, tmp11, tmp12) = (tmp0 + tmp3, tmp0 - tmp3, tmp1 + tmp2, tmp1 - tmp2);
    let (t0, t1, t2, t3) = (v[7], v[5], v[3], v[1]);
    let (z1, z2, z3, z4) = (t0 + t3, t1 + t2, t0 + t2, t1 + t3);
    let z5 = (z3 + z4) * FIX_1_175875602;
    let (t0, t1, t2, t3) = (
        t0 * FIX_0_298631336,
        t1 * FIX_2_053119869,
        t2 * FIX_3_072711026,
        t3 * FIX_1_501321110,
    );
    let (z1, z2) = (-z1 * FIX_0_899976223, -z2 * FIX_2_562915447);
    let (z3, z4) = (-z3 * FIX_1_961570560 + z5, -z4 * FIX_0_390180644 + z5);
    let (t0, t1, t2, t3) = (t0 + z1 + z3, t1 + z2 + z4, t2 + z2 + z3, t3 + z1 + z4);
    [
        tmp10 + t3,
        tmp11 + t2,
        tmp12 + t1,
        tmp13 + t0,
        tmp13 - t0,
        tmp12 - t1,
        tmp11 - t2,
        tmp10 - t3,
    ]
}

/// libjpeg's islow inverse DCT of one block of dequantised coefficients
/// (natural order) to samples of `precision` bits, with its range limit:
/// an output `x` (before the level shift) is taken modulo `4 2^P` into
/// `[-2 2^P, 2 2^P)` and then clamped, as its `range_limit[x & RANGE_MASK]`
/// table does.
fn idct_islow(f: &[i64; 64], precision: u8, out: &mut [i32; 64]) {
    let pass1: u32 = if precision == 8 { 2 } else { 1 };
    let mut ws = [0i64; 64];
    for u in 0..8 {
        let col: [i64; 8] = std::array::from_fn(|v| f[v * 8 + u]);
        let r = idct_1d(col);
        for (v, &x) in r.iter().enumerate() {
            ws[v * 8 + u] = descale(x, CONST_BITS - pass1);
        }
    }
    let range = 1i64 << precision;
    let (center, max) = (range / 2, range - 1);
    for y in 0..8 {
        let row: [i64; 8] = std::array::from_fn(|u| ws[y * 8 + u]);
        let r = idct_1d(row);
        for (x, &val) in r.iter().enumerate() {
            let v = descale(val, CONST_BITS + pass1 + 3);
            let wrapped = v & (4 * range - 1);
            let v = if wrapped < 2 * range {
                wrapped
            } else {
                wrapped - 4 * range
            };
            out[y * 8 + x] = (v + center).clamp(0, max) as i32;
        }
    }
}

/// What [`probe`] finds before a stream's scan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Probe {
    /// The frame header's marker (`0xC0` baseline, `0xC1`, ...).
    pub sof: u8,
    pub precision: u8,
    pub width: u32,
    pub height: u32,
    pub components: u8,
    /// Sampling factors `(h, v)` of the first component and whether every
    /// other component is 1 x 1.
    pub luma_sampling: (u8, u8),
    pub others_1x1: bool,
}

impl Probe {
    /// Whether [`decode_rgb8`] decodes this stream: sequential Huffman
    /// (SOF0, SOF1), 8-bit, grey or three components with chroma at full
    /// resolution or subsampled 2 x 1 or 2 x 2.
    pub fn is_rgb8_supported(&self) -> bool {
        matches!(self.sof, 0xC0 | 0xC1)
            && self.precision == 8
            && (self.components == 1
                || (self.components == 3
                    && self.others_1x1
                    && matches!(self.luma_sampling, (1, 1) | (2, 1) | (2, 2))))
    }
}

/// The frame header of a JPEG stream, read without decoding; `None` when
/// there is none before the first scan or the stream is malformed there.
pub fn probe(s: &[u8]) -> Option<Probe> {
    if s.get(..2)? != [0xFF, 0xD8] {
        return None;
    }
    let mut i = 2;
    loop {
        while *s.get(i)? == 0xFF && *s.get(i + 1)? == 0xFF {
            i += 1;
        }
        if *s.get(i)? != 0xFF {
            return None;
        }
        let marker = *s.get(i + 1)?;
        i += 2;
        if marker == 0xDA || marker == 0xD9 {
            return None;
        }
        let len = usize::from(u16::from_be_bytes([*s.get(i)?, *s.get(i + 1)?]));
        if (0xC0..=0xCF).contains(&marker) && !matches!(marker, 0xC4 | 0xC8 | 0xCC) {
            let seg = s.get(i + 2..i + len)?;
            let nf = *seg.get(5)?;
            let hv = |c: usize| seg.get(7 + 3 * c).copied();
            let first = hv(0)?;
            let others_1x1 = (1..usize::from(nf)).all(|c| hv(c) == Some(0x11));
            return Some(Probe {
                sof: marker,
                precision: seg[0],
                height: u32::from(u16::from_be_bytes([*seg.get(1)?, *seg.get(2)?])),
                width: u32::from(u16::from_be_bytes([*seg.get(3)?, *seg.get(4)?])),
                components: nf,
                luma_sampling: (first >> 4, first & 15),
                others_1x1,
            });
        }
        i += len;
    }
}

/// Decodes the frame of a sequential DCT JPEG stream (see the module docs)
/// whose frame holds at most `max_samples` samples (checked before anything
/// is allocated).
fn decode_frame(s: &[u8], max_samples: u64) -> Result<Frame, String> {
    if s.get(..2) != Some(&[0xFF, 0xD8]) {
        return Err("no JPEG start-of-image marker".into());
    }
    let mut quant = [[0u16; 64]; 4];
    let mut dc: [Option<Huffman>; 4] = Default::default();
    let mut ac: [Option<Huffman>; 4] = Default::default();
    let mut frame: Option<Frame> = None;
    let mut adobe_transform = None;
    let mut restart_interval = 0usize;
    let mut decoded_any = false;
    let mut i = 2;
    loop {
        // The next marker (fill bytes 0xFF may precede it).
        while s.get(i) == Some(&0xFF) && s.get(i + 1) == Some(&0xFF) {
            i += 1;
        }
        let (Some(&0xFF), Some(&marker)) = (s.get(i), s.get(i + 1)) else {
            return Err("a JPEG marker is missing".into());
        };
        i += 2;
        if marker == 0xD9 {
            break;
        }
        let len = usize::from(u16::from_be_bytes([
            *s.get(i).ok_or("truncated JPEG stream")?,
            *s.get(i + 1).ok_or("truncated JPEG stream")?,
        ]));
        let seg = s
            .get(i + 2..i + len.max(2))
            .ok_or("a JPEG segment past the end of its stream")?;
        match marker {
            0xDB => {
                let mut k = 0;
                while k < seg.len() {
                    let (pq, tq) = (seg[k] >> 4, usize::from(seg[k] & 15));
                    if tq > 3 || pq > 1 {
                        return Err(format!("a quantisation table {tq} of precision {pq}"));
                    }
                    let size = if pq == 0 { 1 } else { 2 };
                    let vals = seg
                        .get(k + 1..k + 1 + 64 * size)
                        .ok_or("a truncated quantisation table")?;
                    for z in 0..64 {
                        quant[tq][ZIGZAG[z]] = if pq == 0 {
                            u16::from(vals[z])
                        } else {
                            u16::from_be_bytes([vals[2 * z], vals[2 * z + 1]])
                        };
                    }
                    k += 1 + 64 * size;
                }
            }
            0xC4 => {
                let mut k = 0;
                while k < seg.len() {
                    let (tc, th) = (seg[k] >> 4, usize::from(seg[k] & 15));
                    if tc > 1 || th > 3 {
                        return Err(format!("a Huffman table of class {tc}, id {th}"));
                    }
                    let counts: [u8; 16] = seg
                        .get(k + 1..k + 17)
                        .ok_or("a truncated Huffman table")?
                        .try_into()
                        .expect("16 counts");
                    let n: usize = counts.iter().map(|&c| usize::from(c)).sum();
                    let values = seg
                        .get(k + 17..k + 17 + n)
                        .ok_or("a truncated Huffman table")?
                        .to_vec();
                    let table = Huffman::new(&counts, values)?;
                    if tc == 0 {
                        dc[th] = Some(table);
                    } else {
                        ac[th] = Some(table);
                    }
                    k += 17 + n;
                }
            }
            0xEE if seg.len() >= 12 && seg.starts_with(b"Adobe") => {
                adobe_transform = Some(seg[11]);
            }
            0xC0 | 0xC1 => {
                if frame.is_some() {
                    return Err("a second frame header".into());
                }
                if seg.len() < 6 {
                    return Err("a truncated frame header".into());
                }
                let precision = seg[0];
                if !(precision == 8 || precision == 12) {
                    return Err(format!("a DCT frame of {precision}-bit precision"));
                }
                let height = usize::from(u16::from_be_bytes([seg[1], seg[2]]));
                let width = usize::from(u16::from_be_bytes([seg[3], seg[4]]));
                let nf = usize::from(seg[5]);
                if height == 0 || width == 0 || nf == 0 || nf > 4 || seg.len() < 6 + 3 * nf {
                    return Err(format!(
                        "a frame of {height} lines of {width} samples, {nf} components"
                    ));
                }
                let total = (height * width * nf) as u64;
                if total > max_samples {
                    return Err(format!(
                        "the frame declares {total} samples, at most {max_samples} are read"
                    ));
                }
                let mut comps = Vec::with_capacity(nf);
                for c in 0..nf {
                    let (id, hv, tq) = (seg[6 + 3 * c], seg[7 + 3 * c], seg[8 + 3 * c]);
                    let (h, v) = (usize::from(hv >> 4), usize::from(hv & 15));
                    if !(1..=2).contains(&h) || !(1..=2).contains(&v) {
                        return Err(format!(
                            "component {id} has sampling factors {h} x {v}; 1 and 2 are read"
                        ));
                    }
                    if tq > 3 {
                        return Err(format!("component {id} uses quantisation table {tq}"));
                    }
                    comps.push(Component {
                        id,
                        h,
                        v,
                        quant: usize::from(tq),
                        blocks_w: 0,
                        blocks_h: 0,
                        width: 0,
                        height: 0,
                        samples: Vec::new(),
                    });
                }
                let hmax = comps.iter().map(|c| c.h).max().unwrap_or(1);
                let vmax = comps.iter().map(|c| c.v).max().unwrap_or(1);
                let (mcux, mcuy) = (width.div_ceil(8 * hmax), height.div_ceil(8 * vmax));
                for c in &mut comps {
                    c.blocks_w = mcux * c.h;
                    c.blocks_h = mcuy * c.v;
                    c.width = (width * c.h).div_ceil(hmax);
                    c.height = (height * c.v).div_ceil(vmax);
                    c.samples = vec![0; c.blocks_w * 8 * c.blocks_h * 8];
                }
                frame = Some(Frame {
                    precision,
                    width,
                    height,
                    comps,
                    adobe_transform: None,
                });
            }
            0xC2 | 0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => {
                return Err(format!(
                    "a JPEG frame of type SOF{}; only sequential Huffman DCT (SOF0, SOF1) is read",
                    marker - 0xC0
                ));
            }
            0xDD => {
                if seg.len() < 2 {
                    return Err("a truncated restart interval".into());
                }
                restart_interval = usize::from(u16::from_be_bytes([seg[0], seg[1]]));
            }
            0xDA => {
                let f = frame.as_mut().ok_or("a scan before its frame header")?;
                let ns = usize::from(*seg.first().ok_or("a truncated scan header")?);
                if ns == 0 || ns > f.comps.len() || seg.len() < 1 + 2 * ns + 3 {
                    return Err(format!("a scan of {ns} components"));
                }
                // (index in the frame, DC table, AC table) per scan component.
                let mut scan = Vec::with_capacity(ns);
                for k in 0..ns {
                    let (id, t) = (seg[1 + 2 * k], seg[2 + 2 * k]);
                    let c = f
                        .comps
                        .iter()
                        .position(|c| c.id == id)
                        .ok_or_else(|| format!("a scan of component {id}, not in the frame"))?;
                    let (td, ta) = (usize::from(t >> 4), usize::from(t & 15));
                    let d = dc.get(td).and_then(Option::as_ref);
                    let a = ac.get(ta).and_then(Option::as_ref);
                    let (Some(d), Some(a)) = (d, a) else {
                        return Err(format!("component {id} uses an undefined Huffman table"));
                    };
                    scan.push((c, d.clone(), a.clone()));
                }
                let (ss, se) = (seg[1 + 2 * ns], seg[2 + 2 * ns]);
                if ss != 0 || se != 63 {
                    return Err(format!(
                        "a scan of coefficients {ss} to {se}; a sequential scan has 0 to 63"
                    ));
                }
                let mut bits = Bits::new(s, i + len);
                decode_scan(f, &scan, &quant, restart_interval, &mut bits)?;
                decoded_any = true;
                i = bits.pos;
                continue;
            }
            // APPn, COM and other segments with a length: skipped.
            _ => {}
        }
        i += len;
    }
    let mut frame = frame.ok_or("no frame header")?;
    if !decoded_any {
        return Err("no scan".into());
    }
    frame.adobe_transform = adobe_transform;
    Ok(frame)
}

/// The blocks of one scan (F.2.2): interleaved (each MCU holds `h x v`
/// blocks of every scan component) or, with one component, its blocks in
/// raster order over its real size.
fn decode_scan(
    f: &mut Frame,
    scan: &[(usize, Huffman, Huffman)],
    quant: &[[u16; 64]; 4],
    restart_interval: usize,
    bits: &mut Bits<'_>,
) -> Result<(), String> {
    let precision = f.precision;
    let hmax = f.comps.iter().map(|c| c.h).max().unwrap_or(1);
    let vmax = f.comps.iter().map(|c| c.v).max().unwrap_or(1);
    // (MCUs across, MCUs down, blocks of each MCU: (scan index, bx, by) offsets).
    let (mcus_w, mcus_h, layout): (usize, usize, Vec<(usize, usize, usize)>) = if scan.len() == 1 {
        let c = &f.comps[scan[0].0];
        (c.width.div_ceil(8), c.height.div_ceil(8), vec![(0, 0, 0)])
    } else {
        let mut l = Vec::new();
        for (k, (c, _, _)) in scan.iter().enumerate() {
            let comp = &f.comps[*c];
            for by in 0..comp.v {
                for bx in 0..comp.h {
                    l.push((k, bx, by));
                }
            }
        }
        (f.width.div_ceil(8 * hmax), f.height.div_ceil(8 * vmax), l)
    };
    let mut pred = vec![0i32; scan.len()];
    let mut coef = [0i32; 64];
    let mut block = [0i32; 64];
    for mcu in 0..mcus_w * mcus_h {
        if restart_interval > 0 && mcu > 0 && mcu % restart_interval == 0 {
            bits.restart()?;
            pred.iter_mut().for_each(|p| *p = 0);
        }
        let (my, mx) = (mcu / mcus_w, mcu % mcus_w);
        for &(k, bx, by) in &layout {
            let (c, d, a) = &scan[k];
            coef.iter_mut().for_each(|v| *v = 0);
            let t = bits.decode(d)?;
            pred[k] += bits.receive_extend(t)?;
            coef[0] = pred[k];
            let mut z = 1;
            while z < 64 {
                let rs = bits.decode(a)?;
                let (r, sz) = (usize::from(rs >> 4), rs & 15);
                if sz == 0 {
                    if r == 15 {
                        z += 16;
                        continue;
                    }
                    break;
                }
                z += r;
                if z > 63 {
                    return Err("an AC run past the end of a block".into());
                }
                coef[ZIGZAG[z]] = bits.receive_extend(sz)?;
                z += 1;
            }
            let comp = &mut f.comps[*c];
            let q = &quant[comp.quant];
            let deq: [i64; 64] = std::array::from_fn(|n| i64::from(coef[n]) * i64::from(q[n]));
            idct_islow(&deq, precision, &mut block);
            let (bcol, brow) = if scan.len() == 1 {
                (mx, my)
            } else {
                (mx * comp.h + bx, my * comp.v + by)
            };
            if bcol >= comp.blocks_w || brow >= comp.blocks_h {
                continue;
            }
            let stride = comp.blocks_w * 8;
            for y in 0..8 {
                let row = (brow * 8 + y) * stride + bcol * 8;
                comp.samples[row..row + 8].copy_from_slice(&block[y * 8..y * 8 + 8]);
            }
        }
    }
    Ok(())
}

/// Decodes a sequential DCT JPEG stream whose components are all sampled
/// 1 x 1 (a DNG tile's colour-filter samples), at most `max_samples`
/// samples: the frame's samples interleaved by component in raster order,
/// the order in which a DNG tile holds them.
///
/// # Errors
/// A one-line description of the first thing that is not a sequential
/// Huffman DCT stream of 8 or 12 bits with 1 x 1 components, or of a
/// truncated or corrupt one.
pub fn decode(s: &[u8], max_samples: u64) -> Result<Vec<u16>, String> {
    let f = decode_frame(s, max_samples)?;
    if let Some(c) = f.comps.iter().find(|c| c.h != 1 || c.v != 1) {
        return Err(format!(
            "component {} has sampling factors {} x {}; a tile's are 1 x 1",
            c.id, c.h, c.v
        ));
    }
    let nf = f.comps.len();
    let mut samples = vec![0u16; f.width * f.height * nf];
    for (k, c) in f.comps.iter().enumerate() {
        let stride = c.blocks_w * 8;
        for y in 0..f.height {
            for x in 0..f.width {
                samples[(y * f.width + x) * nf + k] = c.samples[y * stride + x] as u16;
            }
        }
    }
    Ok(samples)
}

/// A component's real samples upsampled to the frame's size by libjpeg's
/// fancy filters (see the module docs): 2 x 1 by `h2v1_fancy_upsample`,
/// 2 x 2 by `h2v2_fancy_upsample` (rows above the first and below the last
/// are the edge rows, as libjpeg's context rows are), 1 x 1 as it is.
fn upsample(c: &Component, hmax: usize, vmax: usize, width: usize, height: usize) -> Vec<i32> {
    let stride = c.blocks_w * 8;
    let at = |y: usize, x: usize| c.samples[y * stride + x];
    let (fw, fh) = (c.width, c.height);
    let mut out = vec![0i32; width * height];
    match (hmax / c.h, vmax / c.v) {
        (1, 1) => {
            for y in 0..height {
                for x in 0..width {
                    out[y * width + x] = at(y, x);
                }
            }
        }
        (2, 1) => {
            let mut row = vec![0i32; 2 * fw.max(2)];
            for y in 0..height {
                h2v1_row(&|x| at(y, x), fw, &mut row);
                out[y * width..(y + 1) * width].copy_from_slice(&row[..width]);
            }
        }
        _ => {
            // 2 x 2 (decode_rgb8 admits no other ratio): output rows 2r
            // (with the row above) and 2r + 1 (with the row below).
            let mut row = vec![0i32; 2 * fw.max(2)];
            for oy in 0..height {
                let r = oy / 2;
                let near = if oy % 2 == 0 {
                    r.saturating_sub(1)
                } else {
                    (r + 1).min(fh - 1)
                };
                let colsum = |x: usize| at(r, x) * 3 + at(near, x);
                let o = &mut row;
                let mut this = colsum(0);
                let mut next = colsum(1);
                o[0] = (this * 4 + 8) >> 4;
                o[1] = (this * 3 + next + 7) >> 4;
                let mut last = this;
                this = next;
                for i in 1..fw.saturating_sub(1) {
                    next = colsum(i + 1);
                    o[2 * i] = (this * 3 + last + 8) >> 4;
                    o[2 * i + 1] = (this * 3 + next + 7) >> 4;
                    last = this;
                    this = next;
                }
                let n = fw.max(2) - 1;
                o[2 * n] = (this * 3 + last + 8) >> 4;
                o[2 * n + 1] = (this * 4 + 7) >> 4;
                out[oy * width..(oy + 1) * width].copy_from_slice(&o[..width]);
            }
        }
    }
    out
}

/// One row of `h2v1_fancy_upsample`: `w` input samples to `2 w` outputs.
fn h2v1_row(input: &dyn Fn(usize) -> i32, w: usize, out: &mut [i32]) {
    let v = input(0);
    out[0] = v;
    out[1] = (v * 3 + input(1) + 2) >> 2;
    for i in 1..w.saturating_sub(1) {
        let v = input(i) * 3;
        out[2 * i] = (v + input(i - 1) + 1) >> 2;
        out[2 * i + 1] = (v + input(i + 1) + 2) >> 2;
    }
    let n = w.max(2) - 1;
    let v = input(n);
    out[2 * n] = (v * 3 + input(n - 1) + 1) >> 2;
    out[2 * n + 1] = v;
}

/// Decodes an 8-bit sequential JPEG stream ([`Probe::is_rgb8_supported`])
/// of at most `max_pixels` pixels to grey or RGB samples as libjpeg-turbo
/// gives them (islow IDCT, fancy upsampling, its YCbCr conversion; three
/// components are RGB without conversion when an Adobe marker says so):
/// `(width, height, planes)`, one row-major plane per channel.
///
/// # Errors
/// As [`decode`].
pub fn decode_rgb8(s: &[u8], max_pixels: u64) -> Result<(usize, usize, Vec<Vec<u8>>), String> {
    let f = decode_frame(s, max_pixels.saturating_mul(3))?;
    if f.precision != 8 || !matches!(f.comps.len(), 1 | 3) {
        return Err(format!(
            "a {}-bit frame of {} components",
            f.precision,
            f.comps.len()
        ));
    }
    let (w, h) = (f.width, f.height);
    if (w * h) as u64 > max_pixels {
        return Err(format!("{w} x {h} pixels exceed the limit"));
    }
    let hmax = f.comps.iter().map(|c| c.h).max().unwrap_or(1);
    let vmax = f.comps.iter().map(|c| c.v).max().unwrap_or(1);
    for c in &f.comps {
        let ratio = (hmax / c.h, vmax / c.v);
        if hmax % c.h != 0 || vmax % c.v != 0 || !matches!(ratio, (1, 1) | (2, 1) | (2, 2)) {
            return Err(format!(
                "component {} is subsampled {} x {}; 2 x 1 and 2 x 2 are read",
                c.id, ratio.0, ratio.1
            ));
        }
    }
    let planes: Vec<Vec<i32>> = f
        .comps
        .iter()
        .map(|c| upsample(c, hmax, vmax, w, h))
        .collect();
    // Samples are in [0, 255] (the IDCT's range limit, the upsampling's
    // weighted means).
    let bytes = |p: &[i32]| p.iter().map(|&v| v as u8).collect::<Vec<u8>>();
    if planes.len() == 1 || f.adobe_transform == Some(0) {
        return Ok((w, h, planes.iter().map(|p| bytes(p)).collect()));
    }
    let mut out = vec![vec![0u8; w * h]; 3];
    // libjpeg's ycc_rgb_convert: SCALEBITS 16, FIX(x) = round(x 2^16).
    const ONE_HALF: i64 = 1 << 15;
    let fix = |x: f64| (x * 65536.0 + 0.5) as i64;
    let (cr_r, cb_b, cr_g, cb_g) = (fix(1.402), fix(1.772), fix(0.71414), fix(0.34414));
    for k in 0..w * h {
        let y = i64::from(planes[0][k]);
        let cb = i64::from(planes[1][k]) - 128;
        let cr = i64::from(planes[2][k]) - 128;
        let r = y + ((cr_r * cr + ONE_HALF) >> 16);
        let g = y + ((-cb_g * cb + ONE_HALF - cr_g * cr) >> 16);
        let b = y + ((cb_b * cb + ONE_HALF) >> 16);
        out[0][k] = r.clamp(0, 255) as u8;
        out[1][k] = g.clamp(0, 255) as u8;
        out[2][k] = b.clamp(0, 255) as u8;
    }
    Ok((w, h, out))
}
