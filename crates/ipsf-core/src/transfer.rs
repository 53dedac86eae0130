//! Transfer functions: how a file's values encode linear light.
//!
//! Deblurring, noise estimation and calibration work on linear intensities
//! (proportional to the light that reached the sensor). Photographs are
//! usually stored gamma-encoded; [`Transfer::decode`] turns stored values
//! into linear ones, [`Transfer::encode`] turns linear values back.
//!
//! | name | decode (stored `V` -> linear `L`) | encode (`L` -> `V`) |
//! | --- | --- | --- |
//! | `linear` | `L = V` | `V = L` |
//! | `srgb` | IEC 61966-2-1: `L = V / 12.92` for `V <= 0.04045`, else `((V + 0.055) / 1.055)^2.4` | `V = 12.92 L` for `L <= 0.0031308`, else `1.055 L^(1/2.4) - 0.055` |
//! | `gamma:G` | `L = V^G` | `V = L^(1/G)` |
//!
//! The sRGB constants are the standard's own (IEC 61966-2-1:1999, section
//! 5.2 and 5.3); the two pieces of the standard's curves meet to within
//! `3e-8` at their breakpoints (the standard rounds the breakpoints; the
//! decode and encode breakpoints, `0.04045` and `0.0031308 * 12.92 =
//! 0.040449936`, differ by `6.4e-8`).
//!
//! # Values outside `[0, 1]`
//!
//! Every curve is extended to negative values by odd symmetry,
//! `f(-v) = -f(v)` (as scRGB does for sRGB), so that a deblurred image with
//! small undershoots encodes without NaN; values above 1 follow the same
//! formula as values below (the power law continues). Writers clip to
//! `[0, 1]` afterwards.

use std::fmt;
use std::str::FromStr;

use crate::{Error, Image, Result};

/// A transfer function (see the module docs for the formulas).
///
/// Parsed from `linear`, `srgb` or `gamma:G` (G a finite number > 0; for
/// example `gamma:2.2`) with [`str::parse`]; [`fmt::Display`] writes the
/// same spelling back.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Transfer {
    /// Stored values are linear (the default for every format).
    #[default]
    Linear,
    /// The sRGB curves of IEC 61966-2-1.
    Srgb,
    /// A pure power law: linear = stored^G.
    Gamma(f64),
}

/// sRGB decode (stored value to linear light), IEC 61966-2-1:1999 eq. (5.2),
/// extended to negative values by odd symmetry.
pub fn srgb_decode(v: f64) -> f64 {
    let a = v.abs();
    // Breakpoint 0.04045, linear slope 1/12.92, offset 0.055, exponent 2.4:
    // the standard's constants.
    let l = if a <= 0.040_45 {
        a / 12.92
    } else {
        ((a + 0.055) / 1.055).powf(2.4)
    };
    l.copysign(v)
}

/// sRGB encode (linear light to stored value), IEC 61966-2-1:1999 eq. (5.3),
/// extended to negative values by odd symmetry.
pub fn srgb_encode(l: f64) -> f64 {
    let a = l.abs();
    // Breakpoint 0.0031308, slope 12.92, offset 0.055, exponent 1/2.4.
    let v = if a <= 0.003_130_8 {
        12.92 * a
    } else {
        1.055 * a.powf(1.0 / 2.4) - 0.055
    };
    v.copysign(l)
}

impl Transfer {
    /// Stored value to linear light.
    pub fn decode(self, v: f64) -> f64 {
        match self {
            Transfer::Linear => v,
            Transfer::Srgb => srgb_decode(v),
            Transfer::Gamma(g) => v.abs().powf(g).copysign(v),
        }
    }

    /// Linear light to stored value (the inverse of [`Transfer::decode`]).
    pub fn encode(self, l: f64) -> f64 {
        match self {
            Transfer::Linear => l,
            Transfer::Srgb => srgb_encode(l),
            Transfer::Gamma(g) => l.abs().powf(1.0 / g).copysign(l),
        }
    }

    /// Whether this is [`Transfer::Linear`] (decoding changes nothing).
    pub fn is_linear(self) -> bool {
        self == Transfer::Linear
    }

    /// Decodes every value of `image` in place (stored to linear).
    pub fn decode_image(self, image: &mut Image) {
        if self.is_linear() {
            return;
        }
        for p in image.planes_mut() {
            p.mapv_inplace(|v| self.decode(f64::from(v)) as f32);
        }
    }

    /// Encodes every value of `image` in place (linear to stored).
    pub fn encode_image(self, image: &mut Image) {
        if self.is_linear() {
            return;
        }
        for p in image.planes_mut() {
            p.mapv_inplace(|v| self.encode(f64::from(v)) as f32);
        }
    }
}

impl FromStr for Transfer {
    type Err = Error;

    /// Parses `linear`, `srgb` or `gamma:G` (case-insensitive names; G a
    /// finite number > 0).
    fn from_str(s: &str) -> Result<Transfer> {
        let bad = |m: String| Err(Error::invalid("transfer", m));
        let lower = s.trim().to_ascii_lowercase();
        match lower.as_str() {
            "linear" => Ok(Transfer::Linear),
            "srgb" => Ok(Transfer::Srgb),
            _ => match lower.strip_prefix("gamma:") {
                Some(g) => match g.trim().parse::<f64>() {
                    Ok(g) if g.is_finite() && g > 0.0 => Ok(Transfer::Gamma(g)),
                    _ => bad(format!(
                        "'{s}': the gamma must be a finite number > 0, as in gamma:2.2"
                    )),
                },
                None => bad(format!(
                    "unknown transfer function '{s}' (use linear, srgb or gamma:G)"
                )),
            },
        }
    }
}

impl fmt::Display for Transfer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Transfer::Linear => f.write_str("linear"),
            Transfer::Srgb => f.write_str("srgb"),
            Transfer::Gamma(g) => write!(f, "gamma:{g}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The standard's formulas, written out independently at points on
    /// both sides of each breakpoint.
    #[test]
    fn srgb_matches_the_standard_formulas() {
        for &v in &[
            0.0,
            0.01,
            0.04,
            0.040_45,
            0.0405,
            0.1,
            0.5,
            0.735_356_9,
            1.0,
        ] {
            let want: f64 = if v <= 0.040_45 {
                v / 12.92
            } else {
                ((v + 0.055f64) / 1.055).powf(2.4)
            };
            assert!((srgb_decode(v) - want).abs() <= 1e-15, "decode {v}");
        }
        // 0.5 linear encodes to 0.735356983... (a textbook value).
        assert!((srgb_encode(0.5) - 0.735_356_983_052_449_6).abs() < 1e-12);
        assert!((srgb_decode(0.735_356_983_052_449_6) - 0.5).abs() < 1e-12);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-15);
        assert!((srgb_decode(1.0) - 1.0).abs() < 1e-15);
        assert!((srgb_encode(0.002) - 12.92 * 0.002).abs() < 1e-15);
    }

    #[test]
    fn the_pieces_meet_at_the_breakpoints() {
        let lo = 0.040_45 / 12.92;
        let hi = ((0.040_45f64 + 0.055) / 1.055).powf(2.4);
        assert!((lo - hi).abs() < 2e-8, "{lo} {hi}");
        let lo = 12.92 * 0.003_130_8;
        let hi = 1.055 * 0.003_130_8f64.powf(1.0 / 2.4) - 0.055;
        assert!((lo - hi).abs() < 3e-8, "{lo} {hi}");
    }

    #[test]
    fn encode_inverts_decode_and_negatives_are_odd() {
        for t in [Transfer::Linear, Transfer::Srgb, Transfer::Gamma(2.2)] {
            for i in -100..=120 {
                let v = f64::from(i) / 100.0;
                let r = t.encode(t.decode(v));
                assert!((r - v).abs() < 1e-12, "{t} {v} -> {r}");
                assert_eq!(t.decode(-v), -t.decode(v));
            }
        }
        assert!((Transfer::Gamma(2.2).decode(0.5) - 0.5f64.powf(2.2)).abs() < 1e-15);
    }

    #[test]
    fn parses_and_displays() {
        assert_eq!("linear".parse::<Transfer>().unwrap(), Transfer::Linear);
        assert_eq!("sRGB".parse::<Transfer>().unwrap(), Transfer::Srgb);
        assert_eq!(
            "gamma:2.2".parse::<Transfer>().unwrap(),
            Transfer::Gamma(2.2)
        );
        assert_eq!(Transfer::Gamma(1.8).to_string(), "gamma:1.8");
        assert_eq!(
            Transfer::Srgb.to_string().parse::<Transfer>().unwrap(),
            Transfer::Srgb
        );
        for bad in [
            "",
            "rec709",
            "gamma",
            "gamma:",
            "gamma:0",
            "gamma:-1",
            "gamma:nan",
            "gamma:inf",
        ] {
            let e = bad.parse::<Transfer>().unwrap_err().to_string();
            assert!(e.starts_with("transfer: "), "{e}");
            assert!(!e.contains('\n'));
        }
    }
}
