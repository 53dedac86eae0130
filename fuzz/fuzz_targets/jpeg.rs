//! The JPEG loader on arbitrary bytes. Property: it returns, never panics, never
//! allocates past the limits; an accepted image is within them and finite.
#![no_main]

use std::path::Path;

use ipsf_core::Limits;
use ipsf_core::io::{ImageFormat, decode_image_bytes};
use libfuzzer_sys::fuzz_target;

/// Tight limits: an accepted image holds at most 2^20 pixels.
const LIMITS: Limits = Limits {
    max_pixels: 1 << 20,
    max_kernel_side: 1025,
};

fuzz_target!(|data: &[u8]| {
    let name = Path::new("fuzz.jpg");
    match decode_image_bytes(data, ImageFormat::Jpeg, name, &LIMITS) {
        Ok(img) => {
            let (h, w) = img.dim();
            assert!(h > 0 && w > 0 && (h * w) as u64 <= LIMITS.max_pixels);
            assert!(matches!(img.channels(), 1 | 3));
            assert!(img.planes().iter().all(|p| p.iter().all(|v| v.is_finite())));
        }
        Err(e) => {
            let m = e.to_string();
            assert!(m.contains("fuzz.jpg") && !m.contains('\n'), "{m}");
        }
    }
});
