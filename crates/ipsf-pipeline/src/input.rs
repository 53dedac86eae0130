//! Reading a photograph into linear light, with its saturated pixels.

use std::path::Path;
use std::str::FromStr;

use ipsf_core::io::dng::Sensor;
use ipsf_core::io::{Decoded, ImageFormat, read_decoded};
use ipsf_core::{Error, Image, Limits, Result, Transfer};
use ndarray::Array2;

/// Which stored values count as saturated (clipped by the sensor or the
/// file's range): their true value is unknown, so the deblurring leaves
/// them out of the data (weight 0) instead of fitting them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Saturation {
    /// Stored values at or above this level, on the file's `[0, 1]` scale
    /// (before the transfer function). The default, 1, is the format's
    /// maximum code for 8- and 16-bit files and the top of the scale for
    /// float files.
    Level(f32),
    /// Nothing is saturated: every value is data.
    Off,
}

impl Default for Saturation {
    fn default() -> Self {
        Saturation::Level(1.0)
    }
}

impl FromStr for Saturation {
    type Err = String;

    /// Parses a level in `(0, 1]` or `none`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s.eq_ignore_ascii_case("none") {
            return Ok(Saturation::Off);
        }
        match s.parse::<f32>() {
            Ok(v) if v > 0.0 && v <= 1.0 => Ok(Saturation::Level(v)),
            _ => Err(format!(
                "expected a level in (0, 1] on the file's scale, or none; got '{s}'"
            )),
        }
    }
}

impl std::fmt::Display for Saturation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Saturation::Level(v) => write!(f, "{v}"),
            Saturation::Off => f.write_str("none"),
        }
    }
}

/// A photograph in linear light, with the pixels whose values are unknown.
#[derive(Clone, Debug)]
pub struct Photo {
    /// Linear intensities (the stored values decoded by `transfer`).
    pub image: Image,
    /// How the stored values encoded light (the output is encoded back the
    /// same way unless the caller says otherwise).
    pub transfer: Transfer,
    /// Per channel, the saturated pixels (`true` = unknown); empty when
    /// none is saturated.
    pub saturated: Vec<Array2<bool>>,
    /// The file format, when read from a file.
    pub format: Option<ImageFormat>,
    /// For a DNG: the photosites and white balance the image was decoded
    /// from (the noise is fitted there: [`crate::noise::estimate_photo`]).
    pub sensor: Option<Sensor>,
}

impl Photo {
    /// Reads `path` ([`read_decoded`]), marks saturated pixels and decodes
    /// to linear light with `transfer`.
    ///
    /// A DNG holds linear raw data: `transfer` must be linear, and its
    /// saturated pixels are those that depend on a clipped photosite
    /// ([`ipsf_core::io::dng::decode_dng_with_clipping`]) as well as the
    /// values at or above `saturation`.
    ///
    /// # Errors
    /// The reader's errors; [`Error::Invalid`] naming `transfer` for a
    /// non-linear transfer function with a DNG.
    pub fn read(
        path: impl AsRef<Path>,
        transfer: Transfer,
        saturation: Saturation,
        limits: &Limits,
    ) -> Result<Photo> {
        let path = path.as_ref();
        if ImageFormat::from_path(path)? == ImageFormat::Dng && !transfer.is_linear() {
            return Err(dng_transfer_error(path, transfer));
        }
        let Decoded {
            image,
            format,
            sensor_clipped,
            sensor,
        } = read_decoded(path, limits)?;
        let mut photo = Photo::from_stored(image, transfer, saturation);
        photo.format = Some(format);
        photo.sensor = sensor;
        if let Some(clipped) = sensor_clipped {
            photo.add_saturated(&clipped);
        }
        Ok(photo)
    }

    /// A photograph from stored values already in memory (an array from
    /// Python): values at or above `saturation` are marked, then every
    /// value is decoded with `transfer`.
    pub fn from_stored(mut image: Image, transfer: Transfer, saturation: Saturation) -> Photo {
        let saturated = match saturation {
            Saturation::Off => Vec::new(),
            Saturation::Level(level) => {
                let masks: Vec<Array2<bool>> = image
                    .planes()
                    .iter()
                    .map(|p| p.mapv(|v| v >= level))
                    .collect();
                if masks.iter().any(|m| m.iter().any(|&v| v)) {
                    masks
                } else {
                    Vec::new()
                }
            }
        };
        transfer.decode_image(&mut image);
        Photo {
            image,
            transfer,
            saturated,
            format: None,
            sensor: None,
        }
    }

    /// Marks `mask` (`true` = unknown) as saturated in every channel.
    pub fn add_saturated(&mut self, mask: &Array2<bool>) {
        if !mask.iter().any(|&v| v) {
            return;
        }
        if self.saturated.is_empty() {
            self.saturated =
                vec![Array2::from_elem(self.image.dim(), false); self.image.channels()];
        }
        for m in &mut self.saturated {
            m.zip_mut_with(mask, |a, &b| *a |= b);
        }
    }

    /// Saturated pixels, summed over the channels.
    pub fn saturated_count(&self) -> u64 {
        self.saturated
            .iter()
            .map(|m| m.iter().filter(|&&v| v).count() as u64)
            .sum()
    }
}

fn dng_transfer_error(path: &Path, transfer: Transfer) -> Error {
    Error::invalid(
        "transfer",
        format!(
            "{}: a DNG holds linear raw data; --transfer {transfer} does not apply (leave it out)",
            path.display()
        ),
    )
}
