//! Every command against bad input: missing, unreadable, truncated or
//! corrupt files, wrong `.npy` dtype/rank/byte order, NaN and infinity,
//! zero/negative/absurd sizes, crafted headers claiming huge images,
//! TOML with unknown, mis-united or missing fields, outputs that would
//! replace inputs, and runs killed part way.
//!
//! The contract checked by [`common::assert_fails`]: exit code 2 for usage
//! errors and 1 for runtime errors, exactly one line on standard error that
//! names the file or field, and never a panic or a backtrace. Failed runs
//! must leave existing outputs untouched and no temporary file behind.
//!
//! Tests marked `#[ignore = "pending: ..."]` fail today because of the
//! command they exercise; the reason says what is wrong.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::common::*;
use ipsf::core::Limits;
use ipsf::core::io::read_image;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("crates/ipsf-core/tests/data")
        .join(name)
}

// ---------------------------------------------------------------- metrics

/// Runs `ipsf metrics REF TEST` where TEST is `bad` and REF a good image.
fn metrics_with(bad: &Path) -> std::process::Output {
    let dir = tempfile::tempdir().unwrap();
    let good = write_grey(&dir.path().join("good.png"), 32, 32);
    ipsf().args(["metrics", s(&good), s(bad)]).output().unwrap()
}

#[test]
fn metrics_missing_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nope.png");
    let line = assert_fails(&metrics_with(&p), 1, &["nope.png"]);
    assert!(line.to_lowercase().contains("no such file"), "{line}");
}

#[test]
fn metrics_unreadable_file_is_a_directory() {
    // Permission bits do not stop root (CI runs as root): a folder named
    // like an image cannot be read by anyone.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("folder.png");
    std::fs::create_dir(&p).unwrap();
    assert_fails(&metrics_with(&p), 1, &["folder.png"]);
}

#[cfg(unix)]
#[test]
fn metrics_unreadable_file_without_permission() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let p = write_grey(&dir.path().join("locked.png"), 32, 32);
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o000)).unwrap();
    if std::fs::read(&p).is_ok() {
        // Running as root: permissions are not enforced; nothing to test.
        return;
    }
    assert_fails(&metrics_with(&p), 1, &["locked.png"]);
}

#[test]
fn metrics_truncated_and_corrupt_files() {
    let dir = tempfile::tempdir().unwrap();
    for ext in ["png", "tif", "npy"] {
        let good = write_grey(&dir.path().join(format!("g.{ext}")), 32, 32);
        let bytes = std::fs::read(&good).unwrap();
        // Truncated: the first half, and the signature only.
        for (tag, cut) in [("half", bytes.len() / 2), ("sig", 4)] {
            let p = dir.path().join(format!("trunc_{tag}.{ext}"));
            std::fs::write(&p, &bytes[..cut]).unwrap();
            assert_fails(&metrics_with(&p), 1, &[&format!("trunc_{tag}.{ext}")]);
        }
        // Corrupt: text with the right extension; an empty file; the right
        // signature with garbage after it.
        let p = dir.path().join(format!("text.{ext}"));
        std::fs::write(&p, b"this is not an image\n").unwrap();
        assert_fails(&metrics_with(&p), 1, &[&format!("text.{ext}")]);
        let p = dir.path().join(format!("empty.{ext}"));
        std::fs::write(&p, b"").unwrap();
        assert_fails(&metrics_with(&p), 1, &[&format!("empty.{ext}")]);
        let mut garbled = bytes[..16.min(bytes.len())].to_vec();
        garbled.extend((0..500u32).map(|i| (i * 151 % 251) as u8));
        let p = dir.path().join(format!("garbled.{ext}"));
        std::fs::write(&p, &garbled).unwrap();
        assert_fails(&metrics_with(&p), 1, &[&format!("garbled.{ext}")]);
    }
}

#[test]
fn metrics_npy_wrong_dtype_rank_byte_order() {
    // NumPy-written files (see the io tests' data): int32, complex, rank 4,
    // 4 channels, big-endian, Fortran order.
    for (name, word) in [
        ("bad_int32.npy", "i4"),
        ("bad_complex.npy", "c"),
        ("bad_rank4.npy", "shape"),
        ("bad_4chan.npy", "shape"),
        ("bad_big_endian.npy", "endian"),
        ("bad_fortran.npy", "ortran"),
    ] {
        let line = assert_fails(&metrics_with(&data(name)), 1, &[name]);
        assert!(line.contains(word), "{name}: expected '{word}' in: {line}");
    }
    // Rank 1 and rank 0.
    let dir = tempfile::tempdir().unwrap();
    for (n, shape) in [("r1.npy", vec![16]), ("r0.npy", vec![])] {
        let p = dir.path().join(n);
        let count: usize = shape.iter().product();
        std::fs::write(&p, npy_bytes("<f4", &shape, &f32_bytes(&vec![0.5; count]))).unwrap();
        assert_fails(&metrics_with(&p), 1, &[n]);
    }
}

#[test]
fn metrics_nan_and_inf_in_arrays() {
    let dir = tempfile::tempdir().unwrap();
    for (name, bad) in [
        ("nan.npy", f32::NAN),
        ("inf.npy", f32::INFINITY),
        ("ninf.npy", f32::NEG_INFINITY),
    ] {
        let mut v = vec![0.5f32; 32 * 32];
        v[5 * 32 + 7] = bad;
        let p = dir.path().join(name);
        std::fs::write(&p, npy_bytes("<f4", &[32, 32], &f32_bytes(&v))).unwrap();
        let line = assert_fails(&metrics_with(&p), 1, &[name]);
        // The first bad value's position is named.
        assert!(
            line.contains("row 5") && line.contains("column 7"),
            "{line}"
        );
    }
    // The same in a float TIFF.
    let mut pl = plane(32, 32);
    pl[[3, 4]] = f32::NAN;
    let p = dir.path().join("nan.tif");
    let _ = ipsf::core::io::write_image(
        &p,
        &ipsf::core::Image::gray(pl),
        &ipsf::core::io::WriteOptions::with_sample_format(ipsf::core::io::SampleFormat::F32),
    )
    .unwrap();
    assert_fails(&metrics_with(&p), 1, &["nan.tif", "non-finite"]);
}

#[test]
fn metrics_zero_sized_and_mismatched_images() {
    let dir = tempfile::tempdir().unwrap();
    for (name, shape) in [("zero_h.npy", [0usize, 32]), ("zero_w.npy", [32, 0])] {
        let p = dir.path().join(name);
        std::fs::write(&p, npy_bytes("<f4", &shape, &[])).unwrap();
        assert_fails(&metrics_with(&p), 1, &[name]);
    }
    let small = write_grey(&dir.path().join("small.png"), 20, 24);
    assert_fails(&metrics_with(&small), 1, &["small.png", "20 x 24"]);
}

#[test]
fn metrics_unknown_extension_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("photo.gif");
    std::fs::write(&p, b"GIF89a").unwrap();
    assert_fails(&metrics_with(&p), 2, &["photo.gif", ".gif"]);
}

#[test]
fn metrics_truncated_jpeg_is_a_data_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("photo.jpg");
    std::fs::write(&p, b"\xff\xd8\xff").unwrap();
    assert_fails(&metrics_with(&p), 1, &["photo.jpg", "JPEG"]);
}

/// Peak resident memory of the finished children of this process, kB.
#[cfg(target_os = "linux")]
fn children_max_rss_kb() -> i64 {
    // SAFETY: getrusage fills the struct we pass.
    unsafe {
        let mut ru: libc_rusage::Rusage = std::mem::zeroed();
        libc_rusage::getrusage(libc_rusage::RUSAGE_CHILDREN, &mut ru);
        ru.ru_maxrss
    }
}

#[cfg(target_os = "linux")]
mod libc_rusage {
    //! The one libc call needed to read the children's peak memory.
    #[repr(C)]
    pub struct Rusage {
        pub ru_utime: [i64; 2],
        pub ru_stime: [i64; 2],
        pub ru_maxrss: i64,
        pub rest: [i64; 13],
    }
    pub const RUSAGE_CHILDREN: i32 = -1;
    unsafe extern "C" {
        pub fn getrusage(who: i32, usage: *mut Rusage) -> i32;
    }
}

#[test]
fn crafted_headers_claiming_100000_x_100000_fail_fast_in_little_memory() {
    let dir = tempfile::tempdir().unwrap();
    let files = [
        (
            "huge.npy",
            npy_bytes("<f4", &[100_000, 100_000], &[0u8; 64]),
        ),
        (
            "huge_rgb.npy",
            npy_bytes("<f8", &[100_000, 100_000, 3], &[0u8; 64]),
        ),
        ("huge.png", png_claiming(100_000, 100_000)),
        ("huge.tif", tiff_claiming(100_000, 100_000)),
    ];
    for (name, bytes) in &files {
        assert!(bytes.len() < 300, "{name} is a tiny file");
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let line = assert_fails(&metrics_with(&p), 1, &[name]);
        // 10^10 pixels against the 4 * 10^8 limit.
        assert!(line.contains("limit") || line.contains("exceeds"), "{line}");
        assert!(line.contains("100000"), "{line}");
    }
    // A claim just under the limit is refused by the limit too once the
    // user lowers it, and a small real image likewise.
    let good = write_grey(&dir.path().join("g.png"), 64, 64);
    let out = ipsf()
        .args(["--max-megapixels", "0.001", "metrics", s(&good), s(&good)])
        .output()
        .unwrap();
    assert_fails(&out, 1, &["g.png", "1000"]);
    let out = ipsf()
        .env("IPSF_MAX_PIXELS", "4095")
        .args(["metrics", s(&good), s(&good)])
        .output()
        .unwrap();
    assert_fails(&out, 1, &["g.png", "4095"]);
    // ... and accepted at the limit.
    let out = ipsf()
        .env("IPSF_MAX_PIXELS", "4096")
        .args(["metrics", "--json", s(&good), s(&good)])
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    #[cfg(target_os = "linux")]
    {
        // None of the runs above (all children of this test binary) came
        // near allocating the claimed 40 GB: the peak of any child is the
        // resident size of a small process (well under 200 MB).
        let kb = children_max_rss_kb();
        assert!(kb > 0 && kb < 200_000, "peak child RSS {kb} kB");
    }
}

#[test]
fn bad_limit_settings_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let good = write_grey(&dir.path().join("g.png"), 16, 16);
    for (flag, v) in [
        ("--max-megapixels", "0"),
        ("--max-megapixels", "-3"),
        ("--max-megapixels", "nan"),
        ("--max-kernel-side", "0"),
    ] {
        let out = ipsf()
            .args(["metrics", s(&good), s(&good), flag, v])
            .output()
            .unwrap();
        assert_fails(&out, 2, &[flag]);
    }
    for var in [Limits::ENV_MAX_PIXELS, Limits::ENV_MAX_KERNEL_SIDE] {
        let out = ipsf()
            .env(var, "lots")
            .args(["metrics", s(&good), s(&good)])
            .output()
            .unwrap();
        assert_fails(&out, 2, &[var, "lots"]);
    }
}

// ----------------------------------------------------------------- design

fn design_with_text(text: &str, extra: &[&str]) -> (std::process::Output, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cam.toml");
    std::fs::write(&p, text).unwrap();
    let out = ipsf().arg("design").arg(&p).args(extra).output().unwrap();
    (out, dir)
}

#[test]
fn design_missing_and_unreadable_camera_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = ipsf()
        .arg("design")
        .arg(dir.path().join("nope.toml"))
        .output()
        .unwrap();
    assert_fails(&out, 1, &["nope.toml"]);
    let out = ipsf().arg("design").arg(dir.path()).output().unwrap();
    assert_no_panic(&out);
    assert_ne!(out.status.code(), Some(0));
}

#[test]
fn design_toml_unknown_field_wrong_units_missing_field() {
    let cam = paper_camera_text();
    // A field in the wrong unit is an unknown field, named.
    let (out, _d) = design_with_text(&cam.replace("f1_mm = 60.0", "f1_m = 0.06"), &[]);
    assert_fails(&out, 1, &["cam.toml", "f1_m"]);
    let (out, _d) = design_with_text(
        &cam.replace("exposure_s = 1.0", "exposure_ms = 1000.0"),
        &[],
    );
    assert_fails(&out, 1, &["cam.toml", "exposure_ms"]);
    // A made-up field.
    let (out, _d) = design_with_text(&format!("{cam}\n[sensor2]\nx = 1\n"), &[]);
    assert_fails(&out, 1, &["cam.toml", "sensor2"]);
    // A required field left out.
    let (out, _d) = design_with_text(&cam.replace("f2_mm = 60.0\n", ""), &[]);
    assert_fails(&out, 1, &["cam.toml", "f2_mm"]);
    let (out, _d) = design_with_text(&cam.replace("pixel_pitch_mm = 0.02\n", ""), &[]);
    assert_fails(&out, 1, &["cam.toml", "pixel_pitch_mm"]);
    // A value of the wrong type.
    let (out, _d) = design_with_text(&cam.replace("f1_mm = 60.0", "f1_mm = \"sixty\""), &[]);
    assert_fails(&out, 1, &["cam.toml", "f1_mm"]);
    // Not TOML at all.
    let (out, _d) = design_with_text("[lens\nkind = ", &[]);
    assert_fails(&out, 1, &["cam.toml"]);
    // Binary junk (not UTF-8).
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bin.toml");
    std::fs::write(&p, [0xffu8, 0xfe, 0x00, 0x81]).unwrap();
    let out = ipsf().arg("design").arg(&p).output().unwrap();
    assert_fails(&out, 1, &["bin.toml"]);
}

#[test]
fn design_nan_inf_zero_negative_absurd_parameters() {
    let cam = paper_camera_text();
    for (from, to, field) in [
        ("aperture_mm = 10.0", "aperture_mm = nan", "aperture_mm"),
        ("aperture_mm = 10.0", "aperture_mm = inf", "aperture_mm"),
        ("aperture_mm = 10.0", "aperture_mm = -10.0", "aperture_mm"),
        (
            "pixel_pitch_mm = 0.02",
            "pixel_pitch_mm = 0.0",
            "pixel_pitch_mm",
        ),
        ("exposure_s = 1.0", "exposure_s = -1.0", "exposure_s"),
        ("width_px = 512", "width_px = 0", "width_px"),
        ("width_px = 512", "width_px = -512", "width_px"),
        ("width_px = 512", "width_px = 100000000000", "width_px"),
        ("f1_mm = 60.0", "f1_mm = 1e400", "f1_mm"),
    ] {
        let (out, _d) = design_with_text(&cam.replace(from, to), &[]);
        let line = assert_fails(&out, 1, &["cam.toml"]);
        assert!(line.contains(field), "{to}: {line}");
    }
    // Bad command-line values are usage errors.
    for (flag, v) in [
        ("--max-speed-px-per-s", "-1"),
        ("--max-speed-px-per-s", "nan"),
        ("--max-speed-px-per-s", "inf"),
        ("--depth-mm", "0"),
        ("--depth-mm", "-60"),
    ] {
        let out = ipsf()
            .args(["design", s(&paper_camera()), flag, v])
            .output()
            .unwrap();
        assert_fails(&out, 2, &[flag]);
    }
}

#[test]
fn design_mu_above_one_still_runs() {
    // 100 px/s against s_b = 45.8 px/s: mu = 2.18 > 1. Design reports it
    // and succeeds.
    let out = ipsf()
        .args([
            "design",
            s(&paper_camera()),
            "--max-speed-px-per-s",
            "100",
            "--json",
        ])
        .output()
        .unwrap();
    assert_no_panic(&out);
    assert!(out.status.success(), "{out:?}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mu = v["mu_max"].as_f64().unwrap();
    assert!((mu - 100.0 * 144.0 / 6600.0).abs() < 1e-9, "{mu}");
}

#[test]
fn design_mu_map_into_missing_folder_or_over_a_folder() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("no-such-dir").join("mu.npy");
    let out = ipsf()
        .args([
            "design",
            s(&paper_camera()),
            "--max-speed-px-per-s",
            "30",
            "--mu-map",
            s(&target),
        ])
        .output()
        .unwrap();
    assert_fails(&out, 1, &["mu.npy"]);
    assert!(!dir.path().join("no-such-dir").exists());
    let folder = dir.path().join("m.npy");
    std::fs::create_dir(&folder).unwrap();
    let out = ipsf()
        .args([
            "design",
            s(&paper_camera()),
            "--max-speed-px-per-s",
            "30",
            "--mu-map",
            s(&folder),
        ])
        .output()
        .unwrap();
    assert_fails(&out, 1, &["m.npy"]);
    assert_eq!(names_in(dir.path()), vec!["m.npy"]);
}

// ----------------------------------------------------------------- kernel

fn kernel(args: &[&str]) -> std::process::Output {
    ipsf().arg("kernel").args(args).output().unwrap()
}

#[test]
fn kernel_nan_inf_zero_negative_parameters_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("k.npy");
    let k = s(&k);
    for args in [
        vec!["--radius", "0"],
        vec!["--radius", "-3"],
        vec!["--radius", "nan"],
        vec!["--radius", "inf"],
        vec!["--radius", "5", "--mu", "nan"],
        vec!["--radius", "5", "--mu", "-0.5"],
        vec!["--radius", "5", "--mu", "0.5", "--angle", "inf"],
        vec!["--radius", "5", "--focus-offset", "1.5"],
        vec!["--radius", "5", "--focus-offset", "nan"],
        vec!["--levin", "--max-speed", "0"],
        vec!["--levin", "--max-speed", "-4"],
        vec!["--levin", "--max-speed", "nan"],
    ] {
        let flag = args.iter().rev().nth(1).unwrap().to_string();
        let mut a = args.clone();
        a.extend(["--out", k]);
        assert_fails(&kernel(&a), 2, &[&flag]);
        assert!(names_in(dir.path()).is_empty(), "{args:?} left files");
    }
}

#[test]
fn kernel_zero_even_negative_and_absurd_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("k.npy");
    for size in ["0", "-5", "4", "100001", "99999999999"] {
        let out = kernel(&["--radius", "5", "--size", size, "--out", s(&k)]);
        assert_fails(&out, 2, &["--size"]);
    }
    // An absurd radius needs a kernel over the side limit: refused before
    // allocating, naming the limit.
    let out = kernel(&["--radius", "1e9", "--out", s(&k)]);
    assert_fails(&out, 2, &["4097"]);
    // The limit is configurable: R = 20 needs 41 x 41 (or more).
    let out = ipsf()
        .args([
            "--max-kernel-side",
            "21",
            "kernel",
            "--radius",
            "20",
            "--out",
            s(&k),
        ])
        .output()
        .unwrap();
    assert_fails(&out, 2, &["21"]);
    let out = ipsf()
        .env("IPSF_MAX_KERNEL_SIDE", "21")
        .args(["kernel", "--radius", "20", "--out", s(&k)])
        .output()
        .unwrap();
    assert_fails(&out, 2, &["21"]);
    assert!(names_in(dir.path()).is_empty());
}

#[test]
fn kernel_bad_output_paths() {
    let dir = tempfile::tempdir().unwrap();
    // Unknown extension: usage.
    let out = kernel(&["--radius", "3", "--out", s(&dir.path().join("k.jpg"))]);
    assert_fails(&out, 2, &["k.jpg"]);
    // Missing folder: runtime, nothing created.
    let out = kernel(&["--radius", "3", "--out", s(&dir.path().join("nope/k.npy"))]);
    assert_fails(&out, 1, &["k.npy"]);
    // The output is a folder: runtime; the folder is untouched.
    let folder = dir.path().join("k2.npy");
    std::fs::create_dir(&folder).unwrap();
    let out = kernel(&["--radius", "3", "--out", s(&folder)]);
    assert_fails(&out, 1, &["k2.npy"]);
    assert!(folder.is_dir());
    assert_eq!(names_in(dir.path()), vec!["k2.npy"]);
}

#[test]
fn kernel_failed_run_leaves_existing_output_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("k.npy");
    std::fs::write(&k, b"precious").unwrap();
    for args in [
        vec!["--radius", "-1"],
        vec!["--radius", "1e9"],
        vec!["--radius", "5", "--size", "4"],
    ] {
        let mut a = args.clone();
        a.extend(["--out", s(&k)]);
        assert_ne!(kernel(&a).status.code(), Some(0));
        assert_eq!(std::fs::read(&k).unwrap(), b"precious");
        assert_eq!(names_in(dir.path()), vec!["k.npy"]);
    }
}

#[test]
fn kernel_mu_above_one_warns_and_still_runs() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("k.npy");
    let out = kernel(&["--radius", "5", "--mu", "1.5", "--out", s(&k)]);
    assert_no_panic(&out);
    assert!(out.status.success(), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("mu") && err.contains("1.5"),
        "warning expected: {err}"
    );
    let kern = ipsf::core::io::read_kernel(&k, &Limits::default()).unwrap();
    assert!((kern.sum() - 1.0).abs() < 1e-9);
}

// --------------------------------------------------------------- simulate

/// A small, fast scene on the paper camera; `extra` is appended at the top
/// level, `body` after the texture and depth tables.
fn scene_text(top: &str, body: &str) -> String {
    format!(
        "camera = {cam:?}\nwidth_px = 48\nheight_px = 40\nseed = 3\nnoise_sigma = 0.0\n{top}\n\
         [texture]\nbuiltin = \"chart\"\n\n[depth]\ndepth_mm = 60.0\n{body}",
        cam = s(&paper_camera()),
    )
}

fn simulate_text(text: &str, extra: &[&str]) -> (std::process::Output, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("scene.toml");
    std::fs::write(&p, text).unwrap();
    let out_dir = dir.path().join("out");
    let out = ipsf()
        .arg("simulate")
        .arg(&p)
        .arg("--out")
        .arg(&out_dir)
        .args(extra)
        .output()
        .unwrap();
    (out, dir)
}

/// A failed `ipsf simulate` on a bad scene file: as [`assert_fails`], but
/// exit code 1 or 2, because ipsf-sim reports bad file contents (and a
/// missing camera file) as `Error::Invalid`, which the CLI maps to 2; the
/// strict check is [`simulate_bad_scene_files_exit_1`] (pending).
fn sim_fails(out: &std::process::Output, names: &[&str]) -> String {
    let code = out.status.code();
    assert!(matches!(code, Some(1 | 2)), "{out:?}");
    assert_fails(out, code.unwrap(), names)
}

#[test]
fn simulate_bad_scene_files_exit_1() {
    for text in [
        scene_text("", "").replace(s(&paper_camera()), "missing_cam.toml"),
        scene_text("exposure = 1.0", ""),
        scene_text("", "").replace("noise_sigma = 0.0", "noise_sigma = nan"),
        scene_text("", "").replace("depth_mm = 60.0", "depth_mm = -60.0"),
    ] {
        let (out, _d) = simulate_text(&text, &[]);
        assert_fails(&out, 1, &["scene.toml"]);
    }
    // A corrupt texture file is bad data too.
    let (out, d) = simulate_text(
        &scene_text("", "").replace("builtin = \"chart\"", "path = \"junk.png\""),
        &[],
    );
    let _ = d;
    assert_fails(&out, 1, &["junk.png"]);
    // The message names the field as written (`depth_mm` of the top-level
    // `[depth]` table, not `objects[0].depth`) and has no empty part (`::`).
    let (out, _d) = simulate_text(
        &scene_text("", "").replace("depth_mm = 60.0", "depth_mm = inf"),
        &[],
    );
    let line = sim_fails(&out, &["depth_mm"]);
    assert!(!line.contains("::"), "{line}");
}

#[test]
fn simulate_good_scene_runs() {
    // The control case for the bad ones below.
    let (out, dir) = simulate_text(&scene_text("", ""), &[]);
    assert_no_panic(&out);
    assert!(out.status.success(), "{out:?}");
    let names = names_in(&dir.path().join("out"));
    for n in [
        "observed.png",
        "observed.npy",
        "sharp.npy",
        "kernel.npy",
        "meta.json",
    ] {
        assert!(names.iter().any(|x| x == n), "{n} in {names:?}");
    }
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
}

#[test]
fn simulate_missing_scene_and_camera_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = ipsf()
        .arg("simulate")
        .arg(dir.path().join("nope.toml"))
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_fails(&out, 1, &["nope.toml"]);
    assert!(
        !dir.path().join("out").exists(),
        "no output folder on failure"
    );
    let text = scene_text("", "").replace(s(&paper_camera()), "missing_cam.toml");
    let (out, d) = simulate_text(&text, &[]);
    sim_fails(&out, &["missing_cam.toml"]);
    assert!(names_in(&d.path().join("out")).is_empty());
}

#[test]
fn simulate_toml_unknown_wrong_unit_missing_fields() {
    for (text, names) in [
        (
            scene_text("exposure = 1.0", ""),
            vec!["scene.toml", "exposure"],
        ),
        (
            scene_text("", "").replace("depth_mm = 60.0", "depth_m = 0.06"),
            vec!["scene.toml", "depth_m"],
        ),
        (
            scene_text("", "").replace("camera = ", "kamera = "),
            vec!["scene.toml", "kamera"],
        ),
        (
            scene_text(
                "",
                "[[objects]]\nname = \"x\"\nregion = { disc = { center_px = [0.0, 0.0], radius_m = 3.0 } }\n",
            ),
            vec!["scene.toml", "radius_m"],
        ),
        (
            scene_text("", "").replace("builtin = \"chart\"", "builtin = \"zebra\""),
            vec!["scene.toml", "zebra"],
        ),
        (
            "seed = 1\n[texture]\nbuiltin = \"chart\"\n".to_string(),
            vec!["scene.toml", "camera"],
        ),
        ("camera = [\n".to_string(), vec!["scene.toml"]),
    ] {
        let (out, d) = simulate_text(&text, &[]);
        let line = sim_fails(&out, &names);
        assert!(names_in(&d.path().join("out")).is_empty(), "{line}");
    }
    // An inline camera with a field in the wrong unit.
    let inline = paper_camera_text()
        .replace("[lens]", "[camera.lens]")
        .replace("[sensor]", "[camera.sensor]")
        .replace("[capture]", "[camera.capture]")
        .replace("f1_mm = 60.0", "f1_m = 0.06");
    let text = format!(
        "width_px = 48\nheight_px = 40\n[texture]\nbuiltin = \"chart\"\n[depth]\ndepth_mm = 60.0\n{inline}"
    );
    let (out, _d) = simulate_text(&text, &[]);
    sim_fails(&out, &["scene.toml", "f1_m"]);
}

#[test]
fn simulate_nan_negative_zero_absurd_values() {
    for (text, field) in [
        (
            scene_text("", "").replace("noise_sigma = 0.0", "noise_sigma = nan"),
            "noise_sigma",
        ),
        (
            scene_text("", "").replace("noise_sigma = 0.0", "noise_sigma = -0.1"),
            "noise_sigma",
        ),
        // The field is named `depth` (see simulate_bad_scene_files_exit_1).
        (
            scene_text("", "").replace("depth_mm = 60.0", "depth_mm = inf"),
            "depth",
        ),
        (
            scene_text("", "").replace("depth_mm = 60.0", "depth_mm = -60.0"),
            "depth",
        ),
        (
            scene_text("", "").replace("width_px = 48", "width_px = 0"),
            "width_px",
        ),
        (
            scene_text("", "").replace("width_px = 48", "width_px = -48"),
            "width_px",
        ),
        (
            scene_text("", "")
                .replace("width_px = 48", "width_px = 1000000")
                .replace("height_px = 40", "height_px = 1000000"),
            "width_px",
        ),
        (
            scene_text(
                "",
                "[[objects]]\nname = \"x\"\nregion = { disc = { center_px = [0.0, 0.0], radius_px = nan } }\n",
            ),
            "radius_px",
        ),
    ] {
        let t0 = Instant::now();
        let (out, d) = simulate_text(&text, &[]);
        sim_fails(&out, &["scene.toml", field]);
        assert!(names_in(&d.path().join("out")).is_empty());
        // Refused before any rendering (a loose bound, not a timing test
        // of the code: a 10^12-pixel render would never finish).
        assert!(t0.elapsed() < Duration::from_secs(60));
    }
    for (flag, v) in [
        ("--noise-sigma", "nan"),
        ("--noise-sigma", "-1"),
        ("--seed", "-1"),
        ("--size", "0"),
        ("--size", "10x0"),
    ] {
        let (out, _d) = simulate_text(&scene_text("", ""), &[flag, v]);
        assert_fails(&out, 2, &[flag]);
    }
}

#[test]
fn simulate_negative_size_names_the_flag() {
    let (out, _d) = simulate_text(&scene_text("", ""), &["--size", "-4"]);
    assert_fails(&out, 2, &["--size"]);
}

#[test]
fn simulate_corrupt_and_oversized_texture_files() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("junk.png"), b"not a png").unwrap();
    std::fs::write(
        dir.path().join("huge.npy"),
        npy_bytes("<f4", &[100_000, 100_000], &[0; 16]),
    )
    .unwrap();
    std::fs::write(dir.path().join("huge.png"), png_claiming(100_000, 100_000)).unwrap();
    for name in ["junk.png", "huge.npy", "huge.png", "absent.png"] {
        let text = scene_text("", "").replace("builtin = \"chart\"", &format!("path = {name:?}"));
        let p = dir.path().join("scene.toml");
        std::fs::write(&p, text).unwrap();
        let out = ipsf()
            .arg("simulate")
            .arg(&p)
            .arg("--out")
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        sim_fails(&out, &[name]);
        assert!(names_in(&dir.path().join("out")).is_empty());
    }
}

#[test]
fn simulate_out_is_a_file_is_refused_and_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, scene_text("", "")).unwrap();
    let f = dir.path().join("file.txt");
    std::fs::write(&f, b"keep").unwrap();
    let out = ipsf()
        .arg("simulate")
        .arg(&scene)
        .arg("--out")
        .arg(&f)
        .output()
        .unwrap();
    assert_fails(&out, 2, &["file.txt"]);
    assert_eq!(std::fs::read(&f).unwrap(), b"keep");
    // --out equal to the scene file itself.
    let out = ipsf()
        .arg("simulate")
        .arg(&scene)
        .arg("--out")
        .arg(&scene)
        .output()
        .unwrap();
    assert_fails(&out, 2, &["scene.toml"]);
    assert_eq!(std::fs::read_to_string(&scene).unwrap(), scene_text("", ""));
}

#[test]
fn simulate_failed_run_leaves_existing_outputs_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    std::fs::write(out_dir.join("observed.png"), b"old capture").unwrap();
    std::fs::write(out_dir.join("meta.json"), b"{}").unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        scene_text("", "").replace("depth_mm = 60.0", "depth_mm = nan"),
    )
    .unwrap();
    let out = ipsf()
        .arg("simulate")
        .arg(&scene)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    sim_fails(&out, &["depth"]);
    assert_eq!(
        std::fs::read(out_dir.join("observed.png")).unwrap(),
        b"old capture"
    );
    assert_eq!(names_in(&out_dir), vec!["meta.json", "observed.png"]);
}

#[test]
fn simulate_refuses_an_output_that_is_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    let tex = out_dir.join("observed.npy");
    ipsf::core::io::write_image_npy(&tex, &ipsf::core::Image::gray(plane(40, 48))).unwrap();
    let before = std::fs::read(&tex).unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        scene_text("", "").replace("builtin = \"chart\"", "path = \"out/observed.npy\""),
    )
    .unwrap();
    let out = ipsf()
        .arg("simulate")
        .arg(&scene)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert_fails(&out, 2, &["observed.npy"]);
    assert_eq!(std::fs::read(&tex).unwrap(), before);
}

#[test]
fn simulate_mu_above_one_warns_and_still_runs() {
    // 200 px/s against s_b = 45.8 px/s: mu = 4.4.
    let body = "[[objects]]\nname = \"fast\"\nregion = { disc = { center_px = [0.0, 0.0], radius_px = 10.0 } }\n\
                texture = { builtin = \"chart\" }\ndepth = { depth_mm = 60.0 }\n\
                motion.translation = { direction_deg = 0.0, speed_px_per_s = 200.0 }\n";
    let (out, dir) = simulate_text(&scene_text("", body), &[]);
    assert_no_panic(&out);
    assert!(out.status.success(), "{out:?}");
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/meta.json")).unwrap()).unwrap();
    assert!(meta["mu_max"].as_f64().unwrap() > 1.0, "{meta}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("mu"), "a warning naming mu expected: {err}");
}

#[cfg(unix)]
#[test]
fn simulate_scene_from_an_endless_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = ipsf()
        .args(["simulate", "/dev/zero", "--out"])
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_fails(&out, 1, &["/dev/zero"]);
}

#[cfg(unix)]
#[test]
fn design_camera_from_an_endless_file_is_refused() {
    let out = ipsf().args(["design", "/dev/zero"]).output().unwrap();
    assert_fails(&out, 1, &["/dev/zero"]);
}

/// Sends SIGKILL to a running child after `after`, then checks that every
/// file in `dir` with a final name (not a hidden temporary) is complete:
/// images and arrays decode, JSON parses.
#[cfg(unix)]
fn kill_midway_leaves_only_complete_files(
    mut cmd: std::process::Command,
    dir: &Path,
    after: Duration,
) {
    let mut child = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(after);
    let finished_early = child.try_wait().unwrap().is_some();
    let _ = child.kill();
    let _ = child.wait();
    assert!(
        !finished_early,
        "the run finished before it could be killed; make it longer"
    );
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            if name.starts_with('.') && name.ends_with(".tmp") {
                continue; // an unfinished atomic write, never a final name
            }
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            match ext {
                "png" | "npy" | "tif" => {
                    if let Err(e) = read_image(&p, &Limits::default()) {
                        // Kernel .npy files are f64 2-D: also images.
                        panic!("partial file {}: {e}", p.display());
                    }
                }
                "json" => {
                    let _: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap())
                        .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                }
                _ => assert!(
                    std::fs::metadata(&p).unwrap().len() > 0,
                    "empty {}",
                    p.display()
                ),
            }
        }
    }
}

#[cfg(unix)]
#[test]
fn simulate_killed_midway_leaves_no_partial_output() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, scene_text("", "")).unwrap();
    let out_dir = dir.path().join("out");
    // Large enough to be still running after the delay.
    let mut cmd = std::process::Command::new(assert_cmd::cargo::cargo_bin("ipsf"));
    cmd.arg("simulate")
        .arg(&scene)
        .arg("--out")
        .arg(&out_dir)
        .args(["--size", "1536"]);
    kill_midway_leaves_only_complete_files(cmd, &out_dir, Duration::from_millis(1500));
}

#[cfg(unix)]
#[test]
fn reproduce_killed_midway_leaves_no_partial_output() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("rep");
    let mut cmd = std::process::Command::new(assert_cmd::cargo::cargo_bin("ipsf"));
    cmd.args(["reproduce", "--quick", "--out"]).arg(&out_dir);
    kill_midway_leaves_only_complete_files(cmd, &out_dir, Duration::from_millis(700));
}

#[test]
fn reproduce_bad_output_folder() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("afile");
    std::fs::write(&f, b"keep").unwrap();
    let out = ipsf()
        .args(["reproduce", "--quick", "--out"])
        .arg(&f)
        .output()
        .unwrap();
    assert_fails(&out, 1, &["afile"]);
    assert_eq!(std::fs::read(&f).unwrap(), b"keep");
    let out = ipsf()
        .args(["reproduce", "--quick", "--out"])
        .arg(f.join("sub"))
        .output()
        .unwrap();
    assert_fails(&out, 1, &["afile"]);
}

// ----------------------------------------------------------------- deblur

/// A 64 x 64 grey image and a 7 x 7 box kernel (sums to 1) in `dir`.
fn deblur_inputs(dir: &Path) -> (PathBuf, PathBuf) {
    let img = write_grey(&dir.join("in.png"), 64, 64);
    let k = dir.join("k.npy");
    std::fs::write(&k, npy_bytes("<f8", &[7, 7], &f64_bytes(&[1.0 / 49.0; 49]))).unwrap();
    (img, k)
}

fn deblur(img: &Path, k: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    ipsf()
        .arg("deblur")
        .arg(img)
        .arg("--kernel")
        .arg(k)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

const DEBLUR_PENDING: &str = "src/cmd/deblur.rs is a stub";

#[test]
fn deblur_good_input_runs() {
    let dir = tempfile::tempdir().unwrap();
    let (img, k) = deblur_inputs(dir.path());
    let out = deblur(&img, &k, &dir.path().join("out.png"), &["--nsr", "0.01"]);
    assert!(out.status.success(), "{DEBLUR_PENDING}: {out:?}");
}

#[test]
fn deblur_missing_corrupt_wrong_files() {
    let dir = tempfile::tempdir().unwrap();
    let (img, k) = deblur_inputs(dir.path());
    let o = dir.path().join("out.png");
    assert_fails(
        &deblur(&dir.path().join("nope.png"), &k, &o, &[]),
        1,
        &["nope.png"],
    );
    assert_fails(
        &deblur(&img, &dir.path().join("nok.npy"), &o, &[]),
        1,
        &["nok.npy"],
    );
    let junk = dir.path().join("junk.npy");
    std::fs::write(&junk, b"\x93NUMPY garbage").unwrap();
    assert_fails(&deblur(&img, &junk, &o, &[]), 1, &["junk.npy"]);
    assert_fails(&deblur(&junk, &k, &o, &[]), 1, &["junk.npy"]);
    // A kernel of rank 3, of int dtype, big-endian; one with a NaN.
    let k3 = dir.path().join("k3.npy");
    std::fs::write(
        &k3,
        npy_bytes("<f8", &[3, 3, 3], &f64_bytes(&[1.0 / 27.0; 27])),
    )
    .unwrap();
    assert_fails(&deblur(&img, &k3, &o, &[]), 1, &["k3.npy"]);
    assert_fails(
        &deblur(&img, &data("bad_int32.npy"), &o, &[]),
        1,
        &["bad_int32.npy"],
    );
    assert_fails(
        &deblur(&img, &data("bad_big_endian.npy"), &o, &[]),
        1,
        &["bad_big_endian.npy"],
    );
    let kn = dir.path().join("knan.npy");
    let mut v = vec![1.0 / 9.0; 9];
    v[4] = f64::NAN;
    std::fs::write(&kn, npy_bytes("<f8", &[3, 3], &f64_bytes(&v))).unwrap();
    assert_fails(&deblur(&img, &kn, &o, &[]), 1, &["knan.npy"]);
    // Crafted huge kernel header.
    let kh = dir.path().join("khuge.npy");
    std::fs::write(&kh, npy_bytes("<f8", &[100_000, 100_000], &[0; 16])).unwrap();
    assert_fails(&deblur(&img, &kh, &o, &[]), 1, &["khuge.npy", "4097"]);
    assert!(!o.exists());
}

#[test]
fn deblur_kernel_larger_than_image_or_not_summing_to_one() {
    let dir = tempfile::tempdir().unwrap();
    let img = write_grey(&dir.path().join("small.png"), 16, 16);
    let big = dir.path().join("big.npy");
    std::fs::write(
        &big,
        npy_bytes("<f8", &[33, 33], &f64_bytes(&[1.0 / 1089.0; 1089])),
    )
    .unwrap();
    let o = dir.path().join("out.png");
    assert_fails(&deblur(&img, &big, &o, &[]), 2, &["big.npy"]);
    // Sum 0: cannot be normalised, refused.
    let z = dir.path().join("zero.npy");
    std::fs::write(&z, npy_bytes("<f8", &[3, 3], &f64_bytes(&[0.0; 9]))).unwrap();
    assert_fails(&deblur(&img, &z, &o, &[]), 1, &["zero.npy"]);
    // Sum 2: either warned about and normalised (exit 0, the file names
    // the kernel on stderr) or refused with the kernel named.
    let two = dir.path().join("two.npy");
    std::fs::write(&two, npy_bytes("<f8", &[3, 3], &f64_bytes(&[2.0 / 9.0; 9]))).unwrap();
    let out = deblur(&img, &two, &o, &["--nsr", "0.01"]);
    assert_no_panic(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("two.npy") && err.contains("sum"), "{err}");
}

#[test]
fn deblur_bad_parameters_and_output_equal_to_input() {
    let dir = tempfile::tempdir().unwrap();
    let (img, k) = deblur_inputs(dir.path());
    let o = dir.path().join("out.png");
    for (flag, v) in [
        ("--nsr", "nan"),
        ("--nsr", "-1"),
        ("--nsr", "inf"),
        ("--noise-sigma", "-0.1"),
        ("--noise-sigma", "nan"),
    ] {
        assert_fails(&deblur(&img, &k, &o, &[flag, v]), 2, &[flag]);
    }
    let before = std::fs::read(&img).unwrap();
    assert_fails(&deblur(&img, &k, &img, &["--nsr", "0.01"]), 2, &["in.png"]);
    assert_eq!(std::fs::read(&img).unwrap(), before);
    // Through another spelling of the same path.
    let alias = dir.path().join(".").join("in.png");
    assert_fails(
        &deblur(&img, &k, &alias, &["--nsr", "0.01"]),
        2,
        &["in.png"],
    );
    assert_eq!(std::fs::read(&img).unwrap(), before);
    // Existing output untouched by a failed run; no temporary files.
    std::fs::write(&o, b"old").unwrap();
    let _ = deblur(&dir.path().join("nope.png"), &k, &o, &[]);
    assert_eq!(std::fs::read(&o).unwrap(), b"old");
    assert_eq!(names_in(dir.path()), vec!["in.png", "k.npy", "out.png"]);
}

#[test]
fn simulate_frame_size_overflow_is_refused() {
    let text = scene_text("", "").replace("width_px = 48", "width_px = 9223372036854775807");
    let (out, _d) = simulate_text(&text, &[]);
    sim_fails(&out, &["scene.toml", "width_px"]);
}

/// `ipsf deblur IN ARGS --out OUT` (no kernel flag added).
fn deblur_with(img: &Path, out: &Path, args: &[&str]) -> std::process::Output {
    ipsf()
        .arg("deblur")
        .arg(img)
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// The known-motion flags: maps of the wrong shape, with NaN or negative
/// mu, one map without the other, two motion sources, a kernel file with a
/// motion, a mm/s velocity without a camera, malformed velocity lists:
/// one line, exit 2, nothing written, the inputs unchanged.
#[test]
fn deblur_motion_flags_refuse_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let (img, k) = deblur_inputs(dir.path());
    let before = std::fs::read(&img).unwrap();
    let o = dir.path().join("out.png");
    let ks = k.to_str().unwrap();
    let map = |name: &str, shape: &[usize], v: &dyn Fn(usize) -> f64| {
        let p = dir.path().join(name);
        let n: usize = shape.iter().product();
        let vals: Vec<f64> = (0..n).map(v).collect();
        std::fs::write(&p, npy_bytes("<f8", shape, &f64_bytes(&vals))).unwrap();
        p
    };
    let mu = map("mu.npy", &[64, 64], &|_| 0.3);
    let angle = map("angle.npy", &[64, 64], &|_| 10.0);
    let small = map("small.npy", &[32, 64], &|_| 0.3);
    let nan = map("nan.npy", &[64, 64], &|i| {
        if i == 70 { f64::NAN } else { 0.3 }
    });
    let neg = map("neg.npy", &[64, 64], &|i| if i == 5 { -0.1 } else { 0.3 });
    let cube = map("cube.npy", &[4, 4, 4], &|_| 0.3);
    let ramp = map("ramp.npy", &[64, 64], &|i| 0.8 * (i % 64) as f64 / 63.0);
    let ramp = ramp.to_str().unwrap().to_string();
    let before_mu = std::fs::read(&mu).unwrap();
    let (mu, angle, small, nan, neg, cube) = (
        mu.to_str().unwrap(),
        angle.to_str().unwrap(),
        small.to_str().unwrap(),
        nan.to_str().unwrap(),
        neg.to_str().unwrap(),
        cube.to_str().unwrap(),
    );
    let r: &[&str] = &["--radius", "3", "--noise-sigma", "0.01"];
    let cases: &[(&[&str], &[&str])] = &[
        (&["--mu-map", mu], &["--angle-map"]),
        (&["--angle-map", angle], &["--mu-map"]),
        (
            &["--mu-map", small, "--angle-map", angle],
            &["--mu-map", "64 x 32", "64 x 64"],
        ),
        (
            &["--mu-map", nan, "--angle-map", angle],
            &["--mu-map", "finite", "row 1, column 6"],
        ),
        (
            &["--mu-map", neg, "--angle-map", angle],
            &["--mu-map", ">= 0", "row 0, column 5"],
        ),
        (
            &["--mu-map", mu, "--angle-map", nan],
            &["--angle-map", "finite"],
        ),
        (&["--mu-map", cube, "--angle-map", angle], &["2-D"]),
        (
            &[
                "--mu-map",
                mu,
                "--angle-map",
                angle,
                "--velocity-px-per-s",
                "1,0",
            ],
            &["only one of --velocity-px-per-s and --mu-map"],
        ),
        (
            &["--velocity-px-per-s", "1"],
            &["--velocity-px-per-s", "2 finite numbers"],
        ),
        (&["--velocity-px-per-s", "1,x"], &["--velocity-px-per-s"]),
        (&["--velocity-px-per-s", "nan,0"], &["--velocity-px-per-s"]),
        (
            &["--velocity-px-per-s", "1,0", "--exposure-s", "0"],
            &["--exposure-s"],
        ),
        (
            &["--exposure-s", "1"],
            &["--exposure-s", "--velocity-px-per-s"],
        ),
        (
            &["--velocity-mm-per-s", "1,0,0"],
            &["--velocity-mm-per-s", "--camera"],
        ),
        (
            &["--velocity-mm-per-s", "1,0"],
            &["--velocity-mm-per-s", "3 finite numbers"],
        ),
        (&["--mu", "0.3", "--velocity-px-per-s", "1,0"], &["--mu"]),
        // Far too fast: the moving kernel exceeds the frame.
        (&["--velocity-px-per-s", "1e4,0"], &["--radius", "mu"]),
        // A kernel field (mu varying over the frame) with a one-kernel method.
        (
            &["--mu-map", &ramp, "--angle-map", angle, "--method", "bm3d"],
            &["bm3d", "one kernel"],
        ),
    ];
    for (args, names) in cases {
        let mut all: Vec<&str> = r.to_vec();
        all.extend_from_slice(args);
        let out = deblur_with(&img, &o, &all);
        assert_fails(&out, 2, names);
        assert!(!o.exists(), "{args:?} wrote the output");
    }
    // Negative components with a space or with '=' are the same value.
    let (a, b) = (dir.path().join("a.npy"), dir.path().join("b.npy"));
    for (out, flag) in [
        (&a, vec!["--velocity-px-per-s", "-3,2"]),
        (&b, vec!["--velocity-px-per-s=-3,2"]),
    ] {
        let mut all: Vec<&str> = r.to_vec();
        all.extend(flag);
        let res = deblur_with(&img, out, &all);
        assert!(res.status.success(), "{res:?}");
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // A kernel array has no motion family.
    let out = deblur_with(&img, &o, &["--kernel", ks, "--velocity-px-per-s", "1,0"]);
    assert_fails(&out, 2, &["motion family"]);
    assert!(!o.exists());
    assert_eq!(std::fs::read(&img).unwrap(), before);
    assert_eq!(std::fs::read(dir.path().join("mu.npy")).unwrap(), before_mu);
}

/// The kernel-source and photograph flags: one line, exit 2 for usage and
/// 1 for data, nothing written and the input unchanged.
#[test]
fn deblur_kernel_source_and_photo_flags_refuse_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let (img, k) = deblur_inputs(dir.path());
    let before = std::fs::read(&img).unwrap();
    let o = dir.path().join("out.png");
    let ks = k.to_str().unwrap();
    let cam = paper_camera();
    let cam = cam.to_str().unwrap();
    let usage: &[(&[&str], &[&str])] = &[
        (&[], &["--kernel", "--radius", "--camera"]),
        (
            &["--kernel", ks, "--radius", "3"],
            &["--kernel and --radius"],
        ),
        (
            &["--radius", "3", "--camera", cam],
            &["--radius and --camera"],
        ),
        (&["--kernel", ks, "--mu", "0.5"], &["--mu", "--radius"]),
        (
            &["--kernel", ks, "--focus-offset", "0.5"],
            &["--focus-offset"],
        ),
        (
            &["--radius", "3", "--depth-mm", "60"],
            &["--depth-mm", "--camera"],
        ),
        (
            &["--kernel", ks, "--camera-crop", "0,0,8,8"],
            &["--camera-crop"],
        ),
        (&["--radius", "0"], &["--radius"]),
        (&["--radius", "-2"], &["--radius"]),
        (&["--radius", "nan"], &["--radius"]),
        (
            &["--radius", "3", "--focus-offset", "1.5"],
            &["--focus-offset"],
        ),
        (&["--radius", "3", "--mu", "-0.5"], &["--mu"]),
        (&["--radius", "3", "--angle", "30"], &["--angle", "--mu"]),
        (&["--radius", "3", "--transfer", "bogus"], &["--transfer"]),
        (
            &["--radius", "3", "--out-transfer", "gamma:0"],
            &["--out-transfer"],
        ),
        (&["--radius", "3", "--saturation", "2"], &["--saturation"]),
        (&["--radius", "3", "--saturation", "abc"], &["--saturation"]),
        (
            &["--camera", cam, "--camera-crop", "1,2,3"],
            &["--camera-crop"],
        ),
        (
            &["--camera", cam, "--camera-crop", "0,0,0,64"],
            &["--camera-crop"],
        ),
        (&["--camera", cam, "--depth-mm", "-1"], &["--depth-mm"]),
        // The 64 x 64 image is not the 512 x 512 sensor: both sizes named.
        (
            &["--camera", cam],
            &["64 x 64", "512 x 512", "--camera-crop"],
        ),
        (
            &["--camera", cam, "--camera-crop", "480,0,64,64"],
            &["camera-crop", "outside"],
        ),
        // A depth the sweep brings closer than the lens allows.
        (
            &[
                "--camera",
                cam,
                "--camera-crop",
                "0,0,64,64",
                "--depth-mm",
                "1",
            ],
            &["--depth-mm"],
        ),
        // Kernels larger than the frame.
        (
            &["--camera", cam, "--camera-crop", "0,0,40,40"],
            &["40 x 40"],
        ),
    ];
    for (args, names) in usage {
        let out = deblur_with(&img, &o, args);
        assert_fails(&out, 2, names);
        assert!(!o.exists(), "{args:?} wrote the output");
    }
    // Data errors: a camera file that does not exist or is not TOML.
    let missing = dir.path().join("nope.toml");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "lens = [").unwrap();
    for c in [&missing, &bad] {
        let out = deblur_with(&img, &o, &["--camera", c.to_str().unwrap()]);
        let code = out.status.code();
        assert_fails(
            &out,
            code.unwrap_or(0),
            &[c.file_name().unwrap().to_str().unwrap()],
        );
        assert_eq!(code, Some(1), "camera file {c:?}");
    }
    // Outputs the command cannot write, and an output equal to the camera file.
    assert_fails(
        &deblur_with(&img, &dir.path().join("o.jpg"), &["--radius", "3"]),
        2,
        &["o.jpg"],
    );
    let cam_copy = dir.path().join("cam.toml");
    std::fs::write(&cam_copy, paper_camera_text()).unwrap();
    assert_fails(
        &deblur_with(&img, &cam_copy, &["--camera", cam_copy.to_str().unwrap()]),
        2,
        &["cam.toml"],
    );
    assert_eq!(std::fs::read(&img).unwrap(), before);
    assert_eq!(
        names_in(dir.path()),
        vec!["bad.toml", "cam.toml", "in.png", "k.npy"]
    );
}

/// A DNG holds linear raw data: a transfer function other than linear is
/// refused by name; deblurred as linear, its clipped photosites are
/// counted as saturated pixels.
#[test]
fn deblur_dng_is_linear_and_reports_its_clipped_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let dng =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/ipsf-core/tests/data/dng/rggb.dng");
    let o = dir.path().join("out.npy");
    assert_fails(
        &deblur_with(&dng, &o, &["--radius", "2", "--transfer", "srgb"]),
        2,
        &["rggb.dng", "DNG", "transfer"],
    );
    assert!(!o.exists());
    let out = deblur_with(
        &dng,
        &o,
        &["--radius", "2", "--noise-sigma", "0.01", "--json"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let sat = report["saturated_px"].as_u64().unwrap();
    assert!(sat > 0, "{report}");
    assert_eq!(report["saturated_masked"], true);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("saturated") && err.contains("left out"),
        "{err}"
    );
}
