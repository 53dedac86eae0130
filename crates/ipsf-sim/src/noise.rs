//! Sensor noise: Poisson shot noise, Gaussian read noise, clipping and
//! quantisation, reproducible bit for bit from a seed.

use ndarray::Array2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Poisson};

use crate::model::Noise;

/// Salt mixed into the scene seed for the noise stream, so that noise and
/// textures draw from independent streams.
const NOISE_SALT: u64 = 0x6E6F_6973_6521; // "noise!"

/// Applies `noise` to a clean capture (linear, `[0, 1]` scale), in order:
///
/// 1. shot noise, if `full_well_electrons = W` is set: the pixel holds
///    `Poisson(W x)` electrons, read back as `electrons / W`;
/// 2. read noise: `+ N(0, sigma^2)`;
/// 3. clipping to `[0, 1]` (the sensor cannot go below 0 or past full well);
/// 4. quantisation to `2^b - 1` levels if `bit_depth = b`:
///    `round(x (2^b - 1)) / (2^b - 1)`.
///
/// Random numbers come from one ChaCha8 stream seeded with `seed` (salted),
/// drawn in row-major pixel order on one thread, so the result is the same
/// bit for bit on every machine and any number of threads.
pub fn apply_noise(clean: &Array2<f64>, noise: &Noise, seed: u64) -> Array2<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ NOISE_SALT);
    let normal = (noise.sigma > 0.0)
        .then(|| Normal::new(0.0, noise.sigma).expect("sigma is finite and >= 0"));
    let levels = noise.bit_depth.map(|b| ((1u32 << b) - 1) as f64);
    clean.mapv(|x| {
        let mut v = x.max(0.0);
        if let Some(w) = noise.full_well_electrons {
            let lambda = v * w;
            v = if lambda > 0.0 {
                Poisson::new(lambda)
                    .expect("lambda is positive and finite")
                    .sample(&mut rng)
                    / w
            } else {
                0.0
            };
        }
        if let Some(n) = &normal {
            v += n.sample(&mut rng);
        }
        v = v.clamp(0.0, 1.0);
        if let Some(l) = levels {
            v = (v * l).round() / l;
        }
        v as f32
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(v: f64) -> Array2<f64> {
        Array2::from_elem((200, 200), v)
    }

    #[test]
    fn read_noise_has_the_requested_sigma() {
        let n = Noise {
            sigma: 0.02,
            ..Noise::default()
        };
        let out = apply_noise(&flat(0.5), &n, 7);
        let m = out.iter().map(|&v| v as f64).sum::<f64>() / 40000.0;
        let var = out.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>() / 40000.0;
        // Standard error of the sample sd with 40000 samples: ~0.35 %.
        assert!((var.sqrt() - 0.02).abs() < 0.02 * 0.02, "sd {}", var.sqrt());
        assert!((m - 0.5).abs() < 3.0 * 0.02 / 200.0);
    }

    #[test]
    fn shot_noise_variance_is_mean_over_full_well() {
        // Poisson: var(e / W) = x / W.
        let n = Noise {
            full_well_electrons: Some(1000.0),
            ..Noise::default()
        };
        let out = apply_noise(&flat(0.3), &n, 1);
        let m = out.iter().map(|&v| v as f64).sum::<f64>() / 40000.0;
        let var = out.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>() / 40000.0;
        assert!(
            (var - 0.3 / 1000.0).abs() < 0.3 / 1000.0 * 0.03,
            "var {var}"
        );
    }

    #[test]
    fn quantisation_gives_levels_and_seed_reproduces() {
        let n = Noise {
            sigma: 0.01,
            full_well_electrons: Some(5000.0),
            bit_depth: Some(8),
        };
        let a = apply_noise(&flat(0.4), &n, 3);
        let b = apply_noise(&flat(0.4), &n, 3);
        let c = apply_noise(&flat(0.4), &n, 4);
        assert_eq!(a, b);
        assert_ne!(a, c);
        for &v in a.iter() {
            let l = v as f64 * 255.0;
            assert!((l - l.round()).abs() < 1e-4);
        }
    }

    #[test]
    fn no_noise_is_identity_inside_range() {
        let clean = Array2::from_shape_fn((5, 7), |(i, j)| (i * 7 + j) as f64 / 40.0);
        let out = apply_noise(&clean, &Noise::default(), 0);
        for (a, b) in out.iter().zip(clean.iter()) {
            assert_eq!(*a, *b as f32);
        }
    }
}
