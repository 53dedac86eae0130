//! `ipsf deblur` end to end: formats, shape, noise report, clipping report,
//! validation errors.

use assert_cmd::Command;
use ipsf::core::io::{WriteOptions, read_image, write_image, write_image_npy, write_kernel_npy};
use ipsf::core::{Image, Kernel, Limits, Plane};
use ndarray::Array2;

/// Static IPSF `(1/(pi R))(1/r - 1/R)` by 16 x 16 supersampling, sum 1.
fn ipsf_kernel(radius_px: f64) -> Kernel {
    let half = (radius_px + 0.5).ceil() as usize;
    let n = 2 * half + 1;
    let s = 16;
    let mut k = Array2::<f64>::zeros((n, n));
    for i in 0..n {
        for j in 0..n {
            for a in 0..s {
                for b in 0..s {
                    let y = i as f64 - half as f64 - 0.5 + (a as f64 + 0.5) / s as f64;
                    let x = j as f64 - half as f64 - 0.5 + (b as f64 + 0.5) / s as f64;
                    let r = (x * x + y * y).sqrt();
                    if r < radius_px {
                        k[[i, j]] += 1.0 / r - 1.0 / radius_px;
                    }
                }
            }
        }
    }
    let sum = k.sum();
    k / sum
}

/// Blocks of grey levels (a non-periodic test card), blurred directly.
fn blurred_card(n: usize, k: &Kernel) -> (Plane, Plane) {
    let m = k.nrows();
    let c = m / 2;
    let big = Array2::from_shape_fn((n + 2 * c, n + 2 * c), |(i, j)| {
        0.15 + 0.7 * (((i / 9) * 7 + (j / 13) * 3) % 5) as f32 / 4.0
    });
    let blurred = Array2::from_shape_fn((n, n), |(i, j)| {
        let mut acc = 0.0f64;
        for a in 0..m {
            for b in 0..m {
                acc += k[[a, b]] * big[[i + 2 * c - a, j + 2 * c - b]] as f64;
            }
        }
        acc as f32
    });
    let sharp = big.slice(ndarray::s![c..c + n, c..c + n]).to_owned();
    (sharp, blurred)
}

/// PSNR in dB, data range 1 (the project's metric).
fn psnr(a: &Plane, b: &Plane) -> f64 {
    ipsf::metrics::psnr(&Image::gray(a.clone()), &Image::gray(b.clone())).unwrap()
}

fn ipsf() -> Command {
    Command::cargo_bin("ipsf").unwrap()
}

#[test]
fn deblurs_npy_and_png_with_every_method() {
    let dir = tempfile::tempdir().unwrap();
    let k = ipsf_kernel(4.0);
    let (sharp, blurred) = blurred_card(96, &k);
    let kp = dir.path().join("k.npy");
    write_kernel_npy(&kp, &k).unwrap();
    let inp = dir.path().join("in.npy");
    write_image_npy(&inp, &Image::gray(blurred.clone())).unwrap();
    let png_in = dir.path().join("in.png");
    let _ = write_image(
        &png_in,
        &Image::gray(blurred.clone()),
        &WriteOptions::default(),
    )
    .unwrap();
    let before = psnr(&blurred, &sharp);
    for (method, extra) in [
        ("wiener", vec!["--nsr", "1e-3"]),
        ("wiener", vec!["--noise-sigma", "0.002"]),
        ("hyper-laplacian", vec![]),
        ("tv", vec!["--noise-sigma", "0.002"]),
        ("richardson-lucy", vec!["--iterations", "20"]),
        ("bm3d", vec!["--noise-sigma", "0.002"]),
    ] {
        let out = dir.path().join(format!("out-{method}.npy"));
        let a = ipsf()
            .arg("deblur")
            .arg(&inp)
            .arg("--kernel")
            .arg(&kp)
            .args(["--method", method])
            .args(&extra)
            .arg("--out")
            .arg(&out)
            .assert()
            .success();
        let stderr = String::from_utf8_lossy(&a.get_output().stderr).to_string();
        if extra.is_empty() {
            assert!(stderr.contains("estimated noise sigma"), "{stderr}");
        }
        let img = read_image(&out, &Limits::default()).unwrap();
        assert_eq!(img.dim(), sharp.dim());
        let after = psnr(&img.planes()[0], &sharp);
        assert!(
            after > before + 3.0,
            "{method} {extra:?}: {before:.2} -> {after:.2} dB"
        );
    }
    // PNG in, PNG (16-bit) out, same shape.
    let out = dir.path().join("out.png");
    ipsf()
        .arg("deblur")
        .arg(&png_in)
        .arg("--kernel")
        .arg(&kp)
        .args(["--method", "wiener"])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    assert_eq!(
        read_image(&out, &Limits::default()).unwrap().dim(),
        (96, 96)
    );
}

/// The README's `--method bm3d` line, as it is written there
/// (`ipsf deblur photo.png --radius 12 --method bm3d --noise-sigma 0.01
/// --out sharp.png`), on a 16-bit PNG of the restore crate's BM3D fixture
/// (a photograph's focus-sweep capture, R = 12 px, sigma 0.01, with its
/// sharp image; `tools/bm3d_golden.py`), against the default method on the
/// same file. Measured (16 px border cropped): bm3d 30.85 dB, default
/// 29.76 dB, capture 21.36 dB.
#[test]
fn readme_bm3d_line_beats_the_default() {
    let dir = tempfile::tempdir().unwrap();
    let data = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/crates/ipsf-restore/tests/data/bm3d"
    );
    let lim = Limits::default();
    let sharp = read_image(format!("{data}/camera_sharp.npy"), &lim).unwrap();
    let capture = read_image(format!("{data}/camera_capture.npy"), &lim).unwrap();
    let photo = dir.path().join("photo.png");
    let _ = write_image(&photo, &capture, &WriteOptions::default()).unwrap();
    let crop = |p: &Plane| p.slice(ndarray::s![16..144, 16..144]).to_owned();
    let mut score = Vec::new();
    for method in ["bm3d", "hyper-laplacian"] {
        let out = dir.path().join(format!("sharp-{method}.png"));
        ipsf()
            .current_dir(dir.path())
            .args(["deblur", "photo.png", "--radius", "12", "--method", method])
            .args(["--noise-sigma", "0.01", "--out"])
            .arg(&out)
            .assert()
            .success();
        let got = read_image(&out, &lim).unwrap();
        score.push(psnr(&crop(&got.planes()[0]), &crop(&sharp.planes()[0])));
    }
    eprintln!(
        "bm3d {:.2} dB, hyper-laplacian {:.2} dB",
        score[0], score[1]
    );
    // Measured 30.69 against 29.76 dB (30.85 with `--boundary reflect`,
    // the boundary this line ran with before unknown boundaries became the
    // default).
    assert!(score[0] >= score[1] + 0.9, "{score:?}");
}

#[test]
fn colour_is_deblurred_per_channel_and_clipping_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let k = ipsf_kernel(3.0);
    let (_, b) = blurred_card(64, &k);
    let img = Image::from_planes(vec![b.clone(), b.mapv(|v| v + 0.2), b.mapv(|v| 0.5 * v)]);
    let inp = dir.path().join("in.npy");
    write_image_npy(&inp, &img).unwrap();
    let kp = dir.path().join("k.npy");
    write_kernel_npy(&kp, &k).unwrap();
    let out = dir.path().join("out.tif");
    let a = ipsf()
        .arg("deblur")
        .arg(&inp)
        .arg("--kernel")
        .arg(&kp)
        .args(["--method", "wiener", "--nsr", "1e-6"])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let stderr = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(stderr.contains("clipped"), "{stderr}");
    let got = read_image(&out, &Limits::default()).unwrap();
    assert_eq!(got.channels(), 3);
    // Channel 2 is channel 0 scaled by 0.5: deconvolution is linear.
    let (c0, c2) = (&got.planes()[0], &got.planes()[2]);
    let d = c0
        .iter()
        .zip(c2)
        .filter(|(a, _)| **a > 0.0 && **a < 1.0)
        .map(|(a, b)| (0.5 * a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(d < 2e-4, "{d}");
}

#[test]
fn bad_inputs_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let inp = dir.path().join("in.npy");
    write_image_npy(&inp, &Image::gray(Plane::from_elem((20, 20), 0.5))).unwrap();
    let even = dir.path().join("even.npy");
    write_kernel_npy(&even, &Array2::from_elem((4, 4), 1.0 / 16.0)).unwrap();
    let big = dir.path().join("big.npy");
    write_kernel_npy(&big, &Array2::from_elem((21, 21), 1.0 / 441.0)).unwrap();
    let good = dir.path().join("good.npy");
    write_kernel_npy(&good, &ipsf_kernel(2.0)).unwrap();
    let out = dir.path().join("out.npy");
    let run = |k: &std::path::Path, extra: &[&str], o: &std::path::Path| {
        ipsf()
            .arg("deblur")
            .arg(&inp)
            .arg("--kernel")
            .arg(k)
            .args(extra)
            .arg("--out")
            .arg(o)
            .assert()
    };
    let msg =
        |a: assert_cmd::assert::Assert| String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(msg(run(&even, &[], &out).code(2)).contains("odd square"));
    assert!(msg(run(&big, &[], &out).code(2)).contains("larger than the image"));
    assert!(
        msg(run(&good, &["--nsr", "-1", "--method", "wiener"], &out).code(2)).contains("--nsr")
    );
    assert!(msg(run(&good, &["--noise-sigma", "nan"], &out).code(2)).contains("--noise-sigma"));
    assert!(
        msg(run(
            &good,
            &["--nsr", "0.1", "--method", "hyper-laplacian"],
            &out
        )
        .code(2))
        .contains("wiener only")
    );
    assert!(msg(run(&good, &[], &inp).code(2)).contains("input"));
    assert!(!out.exists(), "no output on error");
    // A kernel that does not sum to 1 is normalised, with a warning.
    let twice = dir.path().join("twice.npy");
    write_kernel_npy(&twice, &(ipsf_kernel(2.0) * 2.0)).unwrap();
    assert!(
        msg(run(&twice, &["--method", "wiener", "--nsr", "0.01"], &out).success())
            .contains("normalised")
    );
}

/// A window at 3 x full scale, blurred and clipped at 1 (a float `.npy`
/// capture): the default method takes the clipped pixels as lower bounds
/// and nothing bounds the solve, so `--no-clip` writes the window above 1
/// (a float output keeps it); without it the output is clipped to [0, 1]
/// and the count reported.
#[test]
fn no_clip_keeps_a_highlight_above_full_scale() {
    let dir = tempfile::tempdir().unwrap();
    let k = ipsf_kernel(4.0);
    let m = k.nrows();
    let c = m / 2;
    let n = 96;
    let big = Array2::from_shape_fn((n + 2 * c, n + 2 * c), |(i, j)| {
        let (y, x) = (i as i64 - (n / 2 + c) as i64, j as i64 - (n / 2 + c) as i64);
        if y.abs() < 8 && x.abs() < 8 {
            3.0f32
        } else {
            0.3
        }
    });
    let blurred = Array2::from_shape_fn((n, n), |(i, j)| {
        let mut acc = 0.0f64;
        for a in 0..m {
            for b in 0..m {
                acc += k[[a, b]] * big[[i + 2 * c - a, j + 2 * c - b]] as f64;
            }
        }
        (acc as f32).min(1.0)
    });
    let inp = dir.path().join("in.npy");
    write_image_npy(&inp, &Image::gray(blurred)).unwrap();
    let kp = dir.path().join("k.npy");
    write_kernel_npy(&kp, &k).unwrap();
    let run = |out: &std::path::Path, extra: &[&str]| {
        let a = ipsf()
            .arg("deblur")
            .arg(&inp)
            .arg("--kernel")
            .arg(&kp)
            .args(["--noise-sigma", "0.002"])
            .args(extra)
            .arg("--out")
            .arg(out)
            .assert()
            .success();
        let stderr = String::from_utf8_lossy(&a.get_output().stderr).to_string();
        let img = read_image(out, &Limits::default()).unwrap();
        let max = img.planes()[0].iter().cloned().fold(f32::MIN, f32::max);
        (max, stderr)
    };
    let (free, _) = run(&dir.path().join("free.npy"), &["--no-clip"]);
    let (clipped, stderr) = run(&dir.path().join("clipped.npy"), &[]);
    assert!(free > 1.2, "--no-clip: the window peaks at {free}");
    assert!(clipped <= 1.0, "clipped output peaks at {clipped}");
    assert!(stderr.contains("clipped"), "{stderr}");
}
