//! A decoder for sequential DCT JPEG streams of 8 to 12 bits per sample
//! (ITU T.81 processes 1 and 2: baseline and extended sequential, Huffman
//! coding), as DNG's Compression 7 holds them in the lossy modes of some
//! cinema cameras (12-bit, one component). No crate the project can use
//! reads 12-bit DCT JPEG (jpeg-decoder and zune-jpeg read 8-bit only), so it
//! is written here, to the standard:
//!
//! - markers as Annex B defines them (DQT with 8- or 16-bit tables, DHT,
//!   SOF0 / SOF1, DRI, SOS; restart markers between intervals);
//! - Huffman decoding as F.2.2.3 (canonical codes, `MAXCODE` / `VALPTR`),
//!   with the stuffed zero byte after every `0xFF` of the entropy-coded data;
//! - DC differences and AC run-lengths as F.2.2.1 and F.2.2.2 (EXTEND);
//! - dequantisation and the inverse DCT of A.3.3, in `f64`, then the level
//!   shift `2^(P-1)`, rounding and clamping to `[0, 2^P - 1]`.
//!
//! Every component must have sampling factors 1 x 1 (a DNG tile's
//! components are colour-filter samples, not subsampled chroma); the
//! decoded samples are returned interleaved by component in raster order,
//! the order in which a DNG tile holds them. libjpeg-turbo's 12-bit decoder
//! (integer IDCT) gives the same samples to within one level.

use std::f64::consts::PI;

/// A decoded frame: `lines x samples_per_line x components` samples,
/// interleaved by component, in raster order.
#[derive(Clone, Debug, PartialEq)]
pub struct DctFrame {
    /// Bits per sample (the frame's precision, 8 or 12).
    pub precision: u8,
    pub lines: usize,
    pub samples_per_line: usize,
    pub components: usize,
    pub samples: Vec<u16>,
}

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

    /// The position of the next marker after a restart interval, and the
    /// reader set past it: the rest of the current byte is dropped.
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

/// One frame component.
#[derive(Clone, Copy, Debug)]
struct Component {
    id: u8,
    quant: usize,
}

/// The basis `C(u) cos((2x + 1) u pi / 16) / 2` of the inverse DCT (A.3.3),
/// `[x][u]`.
fn idct_basis() -> [[f64; 8]; 8] {
    let mut b = [[0.0; 8]; 8];
    for (x, row) in b.iter_mut().enumerate() {
        for (u, v) in row.iter_mut().enumerate() {
            let c = if u == 0 {
                std::f64::consts::FRAC_1_SQRT_2
            } else {
                1.0
            };
            *v = 0.5 * c * ((2 * x + 1) as f64 * u as f64 * PI / 16.0).cos();
        }
    }
    b
}

/// Decodes a sequential DCT JPEG stream (see the module docs) whose frame
/// holds at most `max_samples` samples (checked before anything is
/// allocated).
///
/// # Errors
/// A one-line description of the first thing that is not a sequential
/// Huffman DCT stream of 8 to 12 bits, or of a truncated or corrupt one.
pub fn decode(s: &[u8], max_samples: u64) -> Result<DctFrame, String> {
    if s.get(..2) != Some(&[0xFF, 0xD8]) {
        return Err("no JPEG start-of-image marker".into());
    }
    let mut quant = [[0u16; 64]; 4];
    let mut dc: [Option<Huffman>; 4] = Default::default();
    let mut ac: [Option<Huffman>; 4] = Default::default();
    let mut frame: Option<(u8, usize, usize, Vec<Component>)> = None;
    let mut restart_interval = 0usize;
    let mut out: Vec<u16> = Vec::new();
    let mut decoded_any = false;
    let mut i = 2;
    let basis = idct_basis();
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
            0xC0 | 0xC1 => {
                if seg.len() < 6 {
                    return Err("a truncated frame header".into());
                }
                let precision = seg[0];
                if !(precision == 8 || precision == 12) {
                    return Err(format!("a DCT frame of {precision}-bit precision"));
                }
                let lines = usize::from(u16::from_be_bytes([seg[1], seg[2]]));
                let spl = usize::from(u16::from_be_bytes([seg[3], seg[4]]));
                let nf = usize::from(seg[5]);
                if lines == 0 || spl == 0 || nf == 0 || nf > 4 || seg.len() < 6 + 3 * nf {
                    return Err(format!(
                        "a frame of {lines} lines of {spl} samples, {nf} components"
                    ));
                }
                let total = (lines * spl * nf) as u64;
                if total > max_samples {
                    return Err(format!(
                        "the frame declares {total} samples, its tile or strip holds {max_samples}"
                    ));
                }
                let mut comps = Vec::with_capacity(nf);
                for c in 0..nf {
                    let (id, hv, tq) = (seg[6 + 3 * c], seg[7 + 3 * c], seg[8 + 3 * c]);
                    if hv != 0x11 {
                        return Err(format!(
                            "component {id} has sampling factors {} x {}; only 1 x 1 is read",
                            hv >> 4,
                            hv & 15
                        ));
                    }
                    if tq > 3 {
                        return Err(format!("component {id} uses quantisation table {tq}"));
                    }
                    comps.push(Component {
                        id,
                        quant: usize::from(tq),
                    });
                }
                out = vec![0u16; lines * spl * nf];
                frame = Some((precision, lines, spl, comps));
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
                let (precision, lines, spl, comps) =
                    frame.as_ref().ok_or("a scan before its frame header")?;
                let ns = usize::from(*seg.first().ok_or("a truncated scan header")?);
                if ns == 0 || ns > comps.len() || seg.len() < 1 + 2 * ns + 3 {
                    return Err(format!("a scan of {ns} components"));
                }
                // (index in the frame, DC table, AC table) per scan component.
                let mut scan = Vec::with_capacity(ns);
                for k in 0..ns {
                    let (id, t) = (seg[1 + 2 * k], seg[2 + 2 * k]);
                    let c = comps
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
                let nf = comps.len();
                let (bw, bh) = (spl.div_ceil(8), lines.div_ceil(8));
                let mut bits = Bits::new(s, i + len);
                let mut pred = vec![0i32; ns];
                let level = 1i32 << (precision - 1);
                let max = (1i32 << precision) - 1;
                let mut coef = [0i32; 64];
                for mcu in 0..bw * bh {
                    if restart_interval > 0 && mcu > 0 && mcu % restart_interval == 0 {
                        bits.restart()?;
                        pred.iter_mut().for_each(|p| *p = 0);
                    }
                    let (by, bx) = (mcu / bw, mcu % bw);
                    for (k, (c, d, a)) in scan.iter().enumerate() {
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
                        let q = &quant[comps[*c].quant];
                        let f: [f64; 64] =
                            std::array::from_fn(|n| f64::from(coef[n]) * f64::from(q[n]));
                        // Rows then columns of the separable inverse DCT.
                        let mut tmp = [0.0f64; 64];
                        for v in 0..8 {
                            for x in 0..8 {
                                tmp[v * 8 + x] =
                                    (0..8).map(|u| basis[x][u] * f[v * 8 + u]).sum::<f64>();
                            }
                        }
                        for (y, by_row) in basis.iter().enumerate() {
                            let row = by * 8 + y;
                            if row >= *lines {
                                break;
                            }
                            for x in 0..8 {
                                let col = bx * 8 + x;
                                if col >= *spl {
                                    break;
                                }
                                let v: f64 = (0..8).map(|v| by_row[v] * tmp[v * 8 + x]).sum();
                                let sample = (v.round() as i32 + level).clamp(0, max);
                                out[(row * spl + col) * nf + c] = sample as u16;
                            }
                        }
                    }
                }
                decoded_any = true;
                i = bits.pos;
                continue;
            }
            // APPn, COM and other segments with a length: skipped.
            _ => {}
        }
        i += len;
    }
    let (precision, lines, spl, comps) = frame.ok_or("no frame header")?;
    if !decoded_any {
        return Err("no scan".into());
    }
    Ok(DctFrame {
        precision,
        lines,
        samples_per_line: spl,
        components: comps.len(),
        samples: out,
    })
}
