//! The parameters as the front ends receive them, and their one naming.
//!
//! The library names every parameter in its messages in snake case
//! (`focus_offset`, `camera_crop`, `noise_weights`): the Python package's
//! keywords, as they stand. The command line spells the same names as its
//! flags ([`flag_message`]: `--focus-offset`). What is decided from more
//! than one parameter is decided here once for both front ends: the method
//! with the noise-weights rule ([`deblur_method`]) and the side of a kernel
//! ([`kernel_sizing`]).

use ipsf_core::{Error, Limits, Result};
use ipsf_psf::Sizing;
use ipsf_restore::noise::PoissonGaussian;
use ipsf_restore::{Method, MethodKind};

/// The parameters of `deblur` that the library's messages name (the
/// kernel source, the motion, the method), in snake case.
pub const DEBLUR_PARAMETERS: [&str; 18] = [
    "velocity_px_per_s",
    "velocity_mm_per_s",
    "exposure_s",
    "mu_map",
    "angle_map",
    "focus_offset",
    "camera_crop",
    "depth_mm",
    "noise_sigma",
    "noise_weights",
    "full_well",
    "read_noise",
    "kernel",
    "radius",
    "camera",
    "angle",
    "mu",
    "nsr",
];

/// The message of a parameter error with the parameters spelled as
/// command-line flags, for an [`Error::Invalid`] that names one of
/// `parameters`: `--flag message`, where every whole word of the message
/// that is one of `parameters` is spelled as its flag too (`focus_offset`
/// -> `--focus-offset`; `mu` in "must" stays as it is). A message that
/// starts with "give " (a choice between parameters) is not prefixed.
/// `None` for any other error (a file, the kernel field), which the
/// command line prints as it is.
pub fn flag_message(e: &Error, parameters: &[&str]) -> Option<String> {
    let Error::Invalid { what, message } = e else {
        return None;
    };
    if !parameters.contains(&what.as_str()) {
        return None;
    }
    let flag = |w: &str| format!("--{}", w.replace('_', "-"));
    let mut text = String::with_capacity(message.len() + 16);
    let mut word = String::new();
    let flush = |word: &mut String, text: &mut String| {
        if parameters.contains(&word.as_str()) {
            text.push_str(&flag(word));
        } else {
            text.push_str(word);
        }
        word.clear();
    };
    for c in message.chars() {
        if c.is_ascii_alphanumeric() || c == '_' {
            word.push(c);
        } else {
            flush(&mut word, &mut text);
            text.push(c);
        }
    }
    flush(&mut word, &mut text);
    if !message.starts_with("give ") {
        text = format!("{} {text}", flag(what));
    }
    Some(text)
}

/// The deblurring method of the front ends' parameters: the noise weights
/// (`noise_weights`) weight by the fitted noise, so they do not apply with
/// a given `noise_sigma`; then [`Method::from_flags`].
///
/// # Errors
/// [`Error::Invalid`] naming `noise_weights` with `noise_sigma`, else as
/// [`Method::from_flags`].
pub fn deblur_method(
    kind: Option<MethodKind>,
    nsr: Option<f64>,
    noise_sigma: Option<f64>,
    iterations: Option<i64>,
    noise_weights: bool,
) -> Result<Method> {
    if noise_weights && noise_sigma.is_some() {
        return Err(Error::invalid(
            "noise_weights",
            "weights by the fitted noise; it does not apply with noise_sigma",
        ));
    }
    Method::from_flags(kind, nsr, noise_sigma, iterations)
}

/// The sensor's noise of the front ends' `full_well` (electrons) and
/// `read_noise` (raw `[0, 1]` scale): the Poisson-Gaussian model `a = 1 /
/// full_well`, `b = read_noise^2` ([`crate::DeblurRequest::sensor_noise`]);
/// `None` when neither is given.
///
/// # Errors
/// [`Error::Invalid`] naming `full_well` or `read_noise` when only one is
/// given, when the full well is not a finite number `> 0` or the read noise
/// not a finite number `>= 0`, or when `noise_sigma` or `nsr` is given too.
pub fn sensor_noise(
    full_well: Option<f64>,
    read_noise: Option<f64>,
    noise_sigma: Option<f64>,
    nsr: Option<f64>,
) -> Result<Option<PoissonGaussian>> {
    let (e, s) = match (full_well, read_noise) {
        (None, None) => return Ok(None),
        (Some(e), Some(s)) => (e, s),
        (Some(_), None) => {
            return Err(Error::invalid("full_well", "needs read_noise too"));
        }
        (None, Some(_)) => {
            return Err(Error::invalid("read_noise", "needs full_well too"));
        }
    };
    if noise_sigma.is_some() || nsr.is_some() {
        return Err(Error::invalid(
            "full_well",
            "gives the noise; it does not apply with noise_sigma or nsr",
        ));
    }
    if !(e.is_finite() && e > 0.0) {
        return Err(Error::invalid(
            "full_well",
            format!("must be a number of electrons > 0, got {e}"),
        ));
    }
    if !(s.is_finite() && s >= 0.0) {
        return Err(Error::invalid(
            "read_noise",
            format!("must be >= 0 on the raw [0, 1] scale, got {s}"),
        ));
    }
    Ok(Some(PoissonGaussian {
        a: 1.0 / e,
        b: s * s,
    }))
}

/// The sizing of a kernel whose side a front end was given (`size`, in
/// px; `None`: the smallest odd side that holds the whole support).
///
/// # Errors
/// [`Error::Invalid`] naming `size` for a side that is not odd and
/// positive or exceeds `limits.max_kernel_side`.
pub fn kernel_sizing(size: Option<i64>, limits: Limits) -> Result<Sizing> {
    let size = match size {
        None => None,
        Some(n) if n <= 0 || n % 2 == 0 => {
            return Err(Error::invalid(
                "size",
                format!("must be an odd positive number, got {n}"),
            ));
        }
        Some(n) if n as u64 > limits.max_kernel_side as u64 => {
            return Err(Error::invalid(
                "size",
                format!(
                    "{n} exceeds the kernel side limit {}",
                    limits.max_kernel_side
                ),
            ));
        }
        Some(n) => Some(n as usize),
    };
    Ok(Sizing { size, limits })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_errors_are_spelled_as_flags() {
        let e = Error::invalid("mu", "must be >= 0 (reverse the motion with angle), got -1");
        assert_eq!(
            flag_message(&e, &DEBLUR_PARAMETERS).unwrap(),
            "--mu must be >= 0 (reverse the motion with --angle), got -1"
        );
        let e = Error::invalid("kernel", "give exactly one of kernel, radius or camera");
        assert_eq!(
            flag_message(&e, &DEBLUR_PARAMETERS).unwrap(),
            "give exactly one of --kernel, --radius or --camera"
        );
        let e = Error::invalid("kernel field", "cell (row 0, column 1): mu");
        assert_eq!(flag_message(&e, &DEBLUR_PARAMETERS), None);
    }

    #[test]
    fn noise_weights_need_the_fitted_noise() {
        let e = deblur_method(None, None, Some(0.01), None, true).unwrap_err();
        assert_eq!(
            flag_message(&e, &DEBLUR_PARAMETERS).unwrap(),
            "--noise-weights weights by the fitted noise; it does not apply with --noise-sigma"
        );
        assert!(deblur_method(None, None, None, None, true).is_ok());
    }

    #[test]
    fn the_sensor_noise_needs_both_parts_and_no_other_noise() {
        let m = sensor_noise(Some(4000.0), Some(0.002), None, None)
            .unwrap()
            .unwrap();
        assert_eq!((m.a, m.b), (1.0 / 4000.0, 0.002 * 0.002));
        assert_eq!(sensor_noise(None, None, Some(0.01), None).unwrap(), None);
        let msg = |r: Result<Option<PoissonGaussian>>| {
            flag_message(&r.unwrap_err(), &DEBLUR_PARAMETERS).unwrap()
        };
        assert_eq!(
            msg(sensor_noise(Some(4000.0), None, None, None)),
            "--full-well needs --read-noise too"
        );
        assert_eq!(
            msg(sensor_noise(Some(0.0), Some(0.0), None, None)),
            "--full-well must be a number of electrons > 0, got 0"
        );
        assert_eq!(
            msg(sensor_noise(Some(1e3), Some(-1.0), None, None)),
            "--read-noise must be >= 0 on the raw [0, 1] scale, got -1"
        );
        assert_eq!(
            msg(sensor_noise(Some(1e3), Some(0.0), Some(0.01), None)),
            "--full-well gives the noise; it does not apply with --noise-sigma or --nsr"
        );
    }

    #[test]
    fn kernel_sides_are_odd_and_bounded() {
        let limits = Limits::default();
        assert_eq!(kernel_sizing(Some(15), limits).unwrap().size, Some(15));
        assert_eq!(kernel_sizing(None, limits).unwrap().size, None);
        for n in [0, -3, 4] {
            let e = kernel_sizing(Some(n), limits).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("size: must be an odd positive number, got {n}")
            );
        }
        let big = (limits.max_kernel_side as i64 + 1) | 1;
        let e = kernel_sizing(Some(big), limits).unwrap_err();
        assert_eq!(
            flag_message(&e, &["size"]).unwrap(),
            format!(
                "--size {big} exceeds the kernel side limit {}",
                limits.max_kernel_side
            )
        );
    }
}
