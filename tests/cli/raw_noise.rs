//! The noise model of a raw file at its photosites: Bayer DNGs written here
//! with a known full well and read noise (Poisson photo-electrons plus
//! Gaussian read noise at each photosite, then black and white levels and
//! the as-shot neutral a camera writes), read back as `ipsf deblur` reads
//! them.

use std::path::Path;

use assert_cmd::Command;
use ipsf::core::io::read_npy_f64;
use ipsf::core::{Image, Limits, Plane};
use ipsf::pipeline::noise::estimate_photo;
use ipsf::pipeline::{Photo, Saturation};
use ndarray::Array2;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal, Poisson};

/// Raw black and white levels of the files (a 14-bit sensor with a
/// pedestal): the raw `[0, 1]` scale is `(v - BLACK) / (WHITE - BLACK)`.
const BLACK: u16 = 512;
const WHITE: u16 = 16383;

/// A TIFF field's type code, count and value bytes.
type Field = (u16, usize, Vec<u8>);

/// A little-endian Bayer DNG of one uncompressed strip of 16-bit photosites,
/// with the tags `tools/dng_fixtures.py` writes for its strip fixtures:
/// CFA tile `tile` (0 red, 1 green, 2 blue, reading order), one black level,
/// the white level and the as-shot neutral.
fn bayer_dng(raw: &Array2<u16>, tile: [u8; 4], neutral: [f64; 3]) -> Vec<u8> {
    let (h, w) = raw.dim();
    let pixels: Vec<u8> = raw.iter().flat_map(|v| v.to_le_bytes()).collect();
    let shorts = |v: &[u16]| {
        (
            3u16,
            v.len(),
            v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        )
    };
    let longs = |v: &[u32]| {
        (
            4u16,
            v.len(),
            v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        )
    };
    let bytes = |v: &[u8]| (1u16, v.len(), v.to_vec());
    let ascii = |s: &str| {
        let mut b = s.as_bytes().to_vec();
        b.push(0);
        (2u16, b.len(), b)
    };
    let rational = |v: &[(i64, i64)], code: u16| {
        let b = v
            .iter()
            .flat_map(|&(n, d)| {
                let (n, d) = (n as u32, d as u32);
                n.to_le_bytes().into_iter().chain(d.to_le_bytes())
            })
            .collect();
        (code, v.len(), b)
    };
    let identity: Vec<(i64, i64)> = (0..9)
        .map(|i| (if i % 4 == 0 { 10000 } else { 0 }, 10000))
        .collect();
    let neutral: Vec<(i64, i64)> = neutral
        .iter()
        .map(|n| ((n * 10000.0).round() as i64, 10000))
        .collect();
    let data_at = 8u32;
    let mut tags: Vec<(u16, Field)> = vec![
        (254, longs(&[0])),
        (256, longs(&[w as u32])),
        (257, longs(&[h as u32])),
        (258, shorts(&[16])),
        (259, shorts(&[1])),
        (262, shorts(&[32803])),
        (271, ascii("ipsf")),
        (272, ascii("noise test")),
        (273, longs(&[data_at])),
        (274, shorts(&[1])),
        (277, shorts(&[1])),
        (278, longs(&[h as u32])),
        (279, longs(&[pixels.len() as u32])),
        (284, shorts(&[1])),
        (33421, shorts(&[2, 2])),
        (33422, bytes(&tile)),
        (50706, bytes(&[1, 4, 0, 0])),
        (50707, bytes(&[1, 1, 0, 0])),
        (50708, ascii("ipsf noise test")),
        (50714, shorts(&[BLACK])),
        (50717, shorts(&[WHITE])),
        (50721, rational(&identity, 10)),
        (50728, rational(&neutral, 5)),
        (50778, shorts(&[21])),
    ];
    tags.sort_by_key(|t| t.0);
    let ifd_at = data_at as usize + pixels.len();
    let mut extra_at = ifd_at + 2 + 12 * tags.len() + 4;
    let mut ifd = (tags.len() as u16).to_le_bytes().to_vec();
    let mut extra = Vec::new();
    for (tag, (code, count, payload)) in &tags {
        ifd.extend(tag.to_le_bytes());
        ifd.extend(code.to_le_bytes());
        ifd.extend((*count as u32).to_le_bytes());
        if payload.len() <= 4 {
            let mut v = payload.clone();
            v.resize(4, 0);
            ifd.extend(v);
        } else {
            ifd.extend((extra_at as u32).to_le_bytes());
            extra.extend(payload);
            if extra.len() % 2 == 1 {
                extra.push(0);
            }
            extra_at = ifd_at + 2 + 12 * tags.len() + 4 + extra.len();
        }
    }
    ifd.extend(0u32.to_le_bytes());
    let mut out = b"II*\0".to_vec();
    out.extend((ifd_at as u32).to_le_bytes());
    out.extend(pixels);
    out.extend(ifd);
    out.extend(extra);
    out
}

/// The scene in decoded (white-balanced) units, R, G, B: the top two thirds
/// smooth ramps over the whole range (where a noise fit finds its flat
/// levels), the bottom third blocks of grey levels (edges to deblur).
fn scene(n: usize) -> [Plane; 3] {
    std::array::from_fn(|c| {
        Plane::from_shape_fn((n, n), |(y, x)| {
            let v = if y < 2 * n / 3 {
                0.04 + 0.92 * x as f32 / (n - 1) as f32
            } else {
                0.1 + 0.8 * (((y / 11) * 7 + (x / 17) * 3) % 5) as f32 / 4.0
            };
            // A slightly coloured scene: the channels differ a little.
            v * (1.0 - 0.08 * c as f32) + 0.03 * c as f32
        })
    })
}

/// `plane` blurred by `kernel` (odd side), edges extended.
fn blur(plane: &Plane, kernel: &Array2<f64>) -> Plane {
    let (h, w) = plane.dim();
    let m = kernel.nrows();
    let c = (m / 2) as isize;
    Plane::from_shape_fn((h, w), |(i, j)| {
        let mut acc = 0.0f64;
        for a in 0..m {
            for b in 0..m {
                let y = (i as isize + c - a as isize).clamp(0, h as isize - 1) as usize;
                let x = (j as isize + c - b as isize).clamp(0, w as isize - 1) as usize;
                acc += kernel[[a, b]] * f64::from(plane[[y, x]]);
            }
        }
        acc as f32
    })
}

/// The photosites of `decoded` (R, G, B planes in decoded units) through a
/// sensor of full well `full_well_e` and read noise `read_noise` (raw
/// `[0, 1]` scale) behind CFA `tile` and white balance `wb`: at each
/// photosite of colour `c`, `u = decoded_c / wb_c` on the raw scale,
/// `Poisson(F u) / F + N(0, read_noise^2)`, stored as raw values.
fn expose(
    decoded: &[Plane; 3],
    tile: [u8; 4],
    wb: [f64; 3],
    full_well_e: f64,
    read_noise: f64,
    seed: u64,
) -> Array2<u16> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let read = Normal::new(0.0, read_noise).unwrap();
    let (h, w) = decoded[0].dim();
    let scale = f64::from(WHITE - BLACK);
    Array2::from_shape_fn((h, w), |(y, x)| {
        let c = tile[(y % 2) * 2 + x % 2] as usize;
        let u = f64::from(decoded[c][[y, x]]) / wb[c];
        let electrons = Poisson::new((full_well_e * u).max(1e-9))
            .unwrap()
            .sample(&mut rng);
        let v = electrons / full_well_e + read.sample(&mut rng);
        (f64::from(BLACK) + v * scale).round().clamp(0.0, 65535.0) as u16
    })
}

/// White balance of an as-shot neutral, as a DNG reader applies it:
/// `1 / neutral`, scaled so the smallest factor is 1.
fn wb_of(neutral: [f64; 3]) -> [f64; 3] {
    let inv = neutral.map(|n| 1.0 / n);
    let min = inv.iter().copied().fold(f64::INFINITY, f64::min);
    inv.map(|g| g / min)
}

/// A noisy Bayer DNG of the blurred scene, and the white balance it carries.
fn noisy_dng(
    path: &Path,
    n: usize,
    kernel: &Array2<f64>,
    tile: [u8; 4],
    neutral: [f64; 3],
    sensor: (f64, f64),
    seed: u64,
) -> [f64; 3] {
    let wb = wb_of(neutral);
    let blurred = scene(n).map(|p| blur(&p, kernel));
    let raw = expose(&blurred, tile, wb, sensor.0, sensor.1, seed);
    std::fs::write(path, bayer_dng(&raw, tile, neutral)).unwrap();
    wb
}

/// The sigma of the curve `sqrt(y / full_well + read_noise^2)` at `y`.
fn sigma_at(full_well_e: f64, read_noise: f64, y: f64) -> f64 {
    (y / full_well_e + read_noise * read_noise).sqrt()
}

/// Full wells of 1,000 to 30,000 e- and read noise 0.001 to 0.01 at the
/// photosites, RGGB and GBRG, several as-shot neutrals, 2048 x 2048
/// photosites: the fit at the photosites reports each channel's full well
/// within 25 % of the truth in the decoded units (full well over the
/// white-balance gain) and its curve within 10 % at the 10, 50 and 90 %
/// signal levels (measured: within 7.7 % and 2.2 %; at 640 x 640 one
/// channel's full well, read-noise dominated, was 83 % off).
#[test]
fn raw_noise_is_fitted_at_the_photosites() {
    let dir = tempfile::tempdir().unwrap();
    let delta = Array2::from_elem((1, 1), 1.0);
    let cases = [
        ([0u8, 1, 1, 2], [0.5, 1.0, 0.7], 1000.0, 0.01),
        ([1, 2, 0, 1], [0.45, 1.0, 0.62], 30000.0, 0.001),
        ([1, 2, 0, 1], [0.8, 1.0, 0.5], 1000.0, 0.001),
        ([0, 1, 1, 2], [0.6, 1.0, 0.9], 30000.0, 0.01),
        ([0, 1, 1, 2], [1.0, 1.0, 1.0], 5000.0, 0.003),
    ];
    for (k, (tile, neutral, full_well, read_noise)) in cases.into_iter().enumerate() {
        let path = dir.path().join(format!("noisy{k}.dng"));
        let wb = noisy_dng(
            &path,
            2048,
            &delta,
            tile,
            neutral,
            (full_well, read_noise),
            k as u64,
        );
        let photo = Photo::read(
            &path,
            Default::default(),
            Saturation::default(),
            &Limits::default(),
        )
        .unwrap();
        let fits = estimate_photo(&photo);
        for (c, (n, _)) in fits.iter().enumerate() {
            let what = format!("case {k}, channel {c}: {n:?}");
            let true_fw = full_well / wb[c];
            let true_read = read_noise * wb[c];
            let fw = n.full_well_e.expect(&what);
            let rn = n.read_noise.expect(&what);
            eprintln!(
                "case {k} channel {c}: full well {:+.1} %, read noise {:+.1} %",
                100.0 * (fw / true_fw - 1.0),
                100.0 * (rn / true_read - 1.0)
            );
            assert!(
                (fw / true_fw - 1.0).abs() <= 0.25,
                "{what}: truth {true_fw}"
            );
            for y in [0.1, 0.5, 0.9] {
                let (got, want) = (sigma_at(fw, rn, y), sigma_at(true_fw, true_read, y));
                eprintln!("  sigma at {y}: {:+.1} %", 100.0 * (got / want - 1.0));
                assert!(
                    (got / want - 1.0).abs() <= 0.10,
                    "{what}: sigma at {y} {got} against {want}"
                );
            }
        }
    }
}

/// PSNR in dB, data range 1 (the project's metric), over the planes.
fn psnr(a: &Image, b: &Image) -> f64 {
    ipsf::metrics::psnr(a, b).unwrap()
}

/// `ipsf deblur raw.dng --json` as the README runs it: the report gives the
/// photosites' full well per channel (within 25 % of the truth over the
/// white-balance gain), and deblurring with the fitted noise loses at most
/// 0.3 dB against the same command given the sensor's true noise
/// (`--full-well E --read-noise S`). Measured on 640 x 640 photosites (full
/// well 2,000 e-, read noise 0.003, GBRG, IPSF of radius 3 px): full wells
/// within 0.3 %, 30.638 dB fitted against 30.620 dB given.
#[test]
fn readme_raw_noise_lines_fit_and_deblur_as_the_true_curve() {
    let dir = tempfile::tempdir().unwrap();
    let (full_well, read_noise) = (2000.0, 0.003);
    let neutral = [0.55, 1.0, 0.75];
    let kp = dir.path().join("k.npy");
    Command::cargo_bin("ipsf")
        .unwrap()
        .args(["kernel", "--radius", "3", "--out"])
        .arg(&kp)
        .assert()
        .success();
    let kernel = read_npy_f64(&kp, &Limits::default())
        .unwrap()
        .into_dimensionality::<ndarray::Ix2>()
        .unwrap();
    let dng = dir.path().join("raw.dng");
    let wb = noisy_dng(
        &dng,
        640,
        &kernel,
        [1, 2, 0, 1],
        neutral,
        (full_well, read_noise),
        7,
    );
    let sharp = Image::from_planes(scene(640).to_vec());
    let run = |extra: &[&str], name: &str| {
        let out = dir.path().join(name);
        let a = Command::cargo_bin("ipsf")
            .unwrap()
            .arg("deblur")
            .arg(&dng)
            .args(["--kernel"])
            .arg(&kp)
            .args(extra)
            .arg("--json")
            .arg("--out")
            .arg(&out)
            .assert()
            .success();
        let report: serde_json::Value =
            serde_json::from_slice(&a.get_output().stdout).expect("one JSON object");
        let img = ipsf::core::io::read_image(&out, &Limits::default()).unwrap();
        (report, psnr(&sharp, &img))
    };
    let (fitted, db_fitted) = run(&[], "fitted.npy");
    let given = ["--full-well", "2000", "--read-noise", "0.003"];
    let (truth, db_truth) = run(&given, "given.npy");
    for c in 0..3 {
        let fw = fitted["noise"][c]["full_well_e"].as_f64().unwrap();
        let true_fw = full_well / wb[c];
        assert!(
            (fw / true_fw - 1.0).abs() <= 0.25,
            "channel {c}: {fw} against {true_fw}"
        );
        let given_fw = truth["noise"][c]["full_well_e"].as_f64().unwrap();
        // The white balance is an f32 (about 1e-7 of the gain).
        assert!((given_fw / true_fw - 1.0).abs() < 1e-6, "{given_fw}");
        assert_eq!(truth["noise"][c]["estimated"], false);
    }
    eprintln!("fitted {db_fitted:.3} dB, true curve {db_truth:.3} dB");
    for c in 0..3 {
        eprintln!("channel {c}: {}", fitted["noise"][c]);
    }
    assert!(
        db_fitted >= db_truth - 0.3,
        "fitted {db_fitted:.2} dB against {db_truth:.2} dB with the true curve"
    );
}
