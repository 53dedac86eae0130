//! End-to-end calibration on synthetic shots against independent truth
//! (issue 12, "What must hold"): a simulated camera (tests/common) with an
//! aberrated kernel the calibration does not know photographs the target
//! under uneven light and stray light, with Poisson-Gaussian noise, stored
//! as sRGB 8 or 16 bit. The recovered kernel, after removing the
//! translation ambiguity, must be at most half as far (L1) from the truth
//! as the ideal model kernel is, and under 0.10; deblurring a photograph
//! with it must lose at most 0.7 dB against the true kernel and gain at
//! least 0.5 dB over the ideal one.

mod common;

use common::{Aberration, Capture, View};
use ipsf_calib::{CalibError, CalibrateOptions, Target, calibrate};
use ipsf_core::{Image, Plane, Transfer};
use ipsf_psf::{FnTrajectory, NumericOptions, Sizing, ipsf_numeric};
use ndarray::{Array2, s};

/// One synthetic calibration: the scene, the camera, the result.
struct Case {
    cells: (usize, usize),
    view: View,
    frame: (usize, usize),
    aberration: Aberration,
    capture: Capture,
    /// Odd kernel side, px, of the calibration and of the truth.
    kernel_px: usize,
}

/// Kernel side for blurs up to `R = 5` px.
const N: usize = 31;

struct Outcome {
    truth: Array2<f64>,
    estimate: Array2<f64>,
    l1_estimate: f64,
    ideal: Array2<f64>,
    l1_ideal: f64,
}

fn run(case: &Case) -> Outcome {
    let n = case.kernel_px;
    let target = Target::generate(case.cells.0, case.cells.1, 11).unwrap();
    let (w, h) = case.frame;
    let margin = n / 2;
    let scene = common::render_scene(&target, &case.view, w, h, margin, 0.35);
    let k_true = case.aberration.kernel(n, (0.0, 0.0));
    let z = common::convolve_valid(&scene, &k_true);
    let stored = common::expose(&z, &case.capture);
    // What the calibration sees: the stored file decoded to linear light.
    let transfer = if case.capture.srgb {
        Transfer::Srgb
    } else {
        Transfer::Linear
    };
    let mut img = Image::gray(stored);
    transfer.decode_image(&mut img);
    let shot: Plane = img.into_planes().remove(0);
    let opts = CalibrateOptions {
        size: n,
        ..CalibrateOptions::default()
    };
    let cal = calibrate(&shot, &target, &opts, &|_| {}).unwrap();
    let est = cal.kernel;
    // Translation ambiguity: the truth moved to best match the estimate.
    let c_est = common::centroid(&est);
    let c_true = common::centroid(&k_true);
    let start = (c_est.0 - c_true.0, c_est.1 - c_true.1);
    let (shift, l1_estimate) = common::align(&est, start, |e| case.aberration.kernel(n, e));
    let truth = case.aberration.kernel(n, shift);
    // The ideal model kernel (uniform pupil, no softening), given its own
    // best translation against the same truth.
    let ab = case.aberration;
    let ideal_at = |e: (f64, f64)| {
        let s_b = 2.0 * ab.radius_px;
        let t_f = 0.5 * ab.focus_offset;
        let traj = FnTrajectory {
            centre: move |_t: f64| e,
            radius: move |t: f64| s_b * (t - t_f).abs(),
        };
        ipsf_numeric(
            &traj,
            -0.5,
            0.5,
            &Sizing::fixed(n),
            &NumericOptions::default(),
        )
        .unwrap()
        .kernel
    };
    let (ishift, l1_ideal) = common::align(&truth, common::centroid(&truth), ideal_at);
    Outcome {
        truth,
        estimate: est,
        l1_estimate,
        ideal: ideal_at(ishift),
        l1_ideal,
    }
}

/// PSNR (data range 1) of Wiener deblurring of a photograph blurred by
/// `truth` (with Poisson-Gaussian noise), using each kernel with its best
/// noise-to-signal ratio of a grid, on the central crop.
fn deblur_psnr(o: &Outcome, seed: u64) -> (f64, f64, f64) {
    use ipsf_restore::{DeblurOptions, Kernel, Method, WienerNsr, deblur};
    let (h, w) = (160, 160);
    let m = o.truth.nrows() / 2;
    let sharp = common::leaves(h + 2 * m, w + 2 * m, 400, seed);
    let blurred = common::convolve_valid(&sharp, &o.truth);
    let cap = Capture {
        full_well_e: 20000.0,
        read_sigma: 0.002,
        bits: 16,
        srgb: false,
        overexpose: 1.0,
        seed: seed + 1,
    };
    let noisy = common::expose_flat(&blurred, &cap);
    let reference = sharp.slice(s![m..m + h, m..m + w]).mapv(|v| v as f32);
    let crop = 20;
    let psnr = |k: &Array2<f64>, nsr: f64| {
        let opts = DeblurOptions {
            method: Method::Wiener {
                nsr: WienerNsr::Constant(nsr),
            },
            ..DeblurOptions::default()
        };
        let kernel = Kernel::new(k.clone()).unwrap();
        let (out, _) = deblur(&Image::gray(noisy.clone()), &kernel, &opts).unwrap();
        let a = Image::gray(
            reference
                .slice(s![crop..h - crop, crop..w - crop])
                .to_owned(),
        );
        let b = Image::gray(
            out.planes()[0]
                .slice(s![crop..h - crop, crop..w - crop])
                .to_owned(),
        );
        ipsf_metrics::psnr(&a, &b).unwrap()
    };
    // Each kernel with its own best regularisation: the largest PSNR over a
    // grid of Wiener noise-to-signal ratios.
    let psnr = |k: &Array2<f64>| {
        [1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2]
            .iter()
            .map(|&x| psnr(k, x))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    (psnr(&o.estimate), psnr(&o.truth), psnr(&o.ideal))
}

fn check(name: &str, case: &Case) {
    let o = run(case);
    let (p_est, p_true, p_ideal) = deblur_psnr(&o, 5);
    eprintln!(
        "{name}: L1 estimate {:.4}, ideal {:.4}; PSNR estimate {p_est:.2} dB, true {p_true:.2} dB, ideal {p_ideal:.2} dB",
        o.l1_estimate, o.l1_ideal
    );
    // The setup is meaningful: the ideal model is as far off as a real lens
    // makes it (the 0.14-0.19).
    assert!(
        o.l1_ideal > 0.12,
        "{name}: ideal kernel already close, {}",
        o.l1_ideal
    );
    assert!(o.l1_estimate < 0.10, "{name}: L1 {}", o.l1_estimate);
    assert!(
        o.l1_estimate <= 0.5 * o.l1_ideal,
        "{name}: L1 {} vs ideal {}",
        o.l1_estimate,
        o.l1_ideal
    );
    assert!(p_est >= p_true - 0.7, "{name}: {p_est} vs true {p_true}");
    assert!(p_est >= p_ideal + 0.5, "{name}: {p_est} vs ideal {p_ideal}");
}

#[test]
fn srgb_8bit_two_px_per_cell_rotated_with_perspective() {
    let cells = (150, 112);
    check(
        "8-bit",
        &Case {
            cells,
            view: View {
                px_per_cell: 2.0,
                rot_deg: 3.0,
                centre: (181.3, 148.6),
                persp: (2.5e-4, -1.5e-4),
                target_centre: (0.5 * (cells.0 as f64 - 1.0), 0.5 * (cells.1 as f64 - 1.0)),
            },
            frame: (360, 290),
            aberration: Aberration {
                radius_px: 5.0,
                focus_offset: 0.3,
                spherical: 0.8,
                tilt: (0.35, -0.2),
                soft_sigma_px: 0.5,
                decentre_px: (0.6, -0.35),
            },
            capture: Capture {
                full_well_e: 6000.0,
                read_sigma: 0.002,
                bits: 8,
                srgb: true,
                overexpose: 1.0,
                seed: 21,
            },
            kernel_px: N,
        },
    );
}

#[test]
fn srgb_16bit_one_and_a_half_px_per_cell_overexposed() {
    let cells = (200, 150);
    check(
        "16-bit",
        &Case {
            cells,
            view: View {
                px_per_cell: 1.5,
                rot_deg: -4.0,
                centre: (172.4, 141.2),
                persp: (-2.0e-4, 2.0e-4),
                target_centre: (0.5 * (cells.0 as f64 - 1.0), 0.5 * (cells.1 as f64 - 1.0)),
            },
            frame: (350, 285),
            aberration: Aberration {
                radius_px: 4.0,
                focus_offset: -0.5,
                spherical: -0.4,
                tilt: (-0.2, -0.25),
                soft_sigma_px: 0.6,
                decentre_px: (-0.45, 0.5),
            },
            capture: Capture {
                full_well_e: 10000.0,
                read_sigma: 0.001,
                bits: 16,
                srgb: true,
                overexpose: 1.25,
                seed: 22,
            },
            kernel_px: N,
        },
    );
}

/// A large blur: the lens of the 8-bit case with a sweep of `R = 13.5` px,
/// at 2.7 px per cell, 8-bit sRGB, with a 41 px kernel.
#[test]
fn srgb_8bit_large_blur_r13_5_at_2_7_px_per_cell() {
    let cells = (240, 180);
    check(
        "large blur",
        &Case {
            cells,
            view: View {
                px_per_cell: 2.7,
                rot_deg: 2.5,
                centre: (381.7, 290.4),
                persp: (1.5e-4, -1.0e-4),
                target_centre: (0.5 * (cells.0 as f64 - 1.0), 0.5 * (cells.1 as f64 - 1.0)),
            },
            frame: (770, 590),
            aberration: Aberration {
                radius_px: 13.5,
                focus_offset: 0.3,
                spherical: 0.8,
                tilt: (0.35, -0.2),
                soft_sigma_px: 0.5,
                decentre_px: (0.6, -0.35),
            },
            capture: Capture {
                full_well_e: 6000.0,
                read_sigma: 0.002,
                bits: 8,
                srgb: true,
                overexpose: 1.0,
                seed: 23,
            },
            kernel_px: 41,
        },
    );
}

/// A target covering a quarter of the frame (the shot of the command-line
/// test: 150 x 112 cells at 2 px per cell in a 600 x 450 frame, grey
/// surround) gets the coverage error, not "target not found".
#[test]
fn a_target_covering_a_quarter_of_the_frame_gets_the_coverage_error() {
    let target = Target::generate(150, 112, 9).unwrap();
    let (w, h) = (600, 450);
    let view = View {
        px_per_cell: 2.0,
        rot_deg: 2.0,
        centre: (0.5 * w as f64 + 0.3, 0.5 * h as f64 - 0.2),
        persp: (1e-4, -1e-4),
        target_centre: (74.5, 55.5),
    };
    let n = 25;
    let aberration = Aberration {
        radius_px: 4.5,
        focus_offset: 0.25,
        spherical: 0.7,
        tilt: (0.3, -0.2),
        soft_sigma_px: 0.5,
        decentre_px: (0.4, -0.3),
    };
    let scene = common::render_scene(&target, &view, w, h, n / 2, 0.6);
    let z = common::convolve_valid(&scene, &aberration.kernel(n, (0.0, 0.0)));
    let cap = Capture {
        full_well_e: 8000.0,
        read_sigma: 0.002,
        bits: 8,
        srgb: true,
        overexpose: 1.0,
        seed: 3,
    };
    let mut img = Image::gray(common::expose(&z, &cap));
    Transfer::Srgb.decode_image(&mut img);
    let shot: Plane = img.into_planes().remove(0);
    let opts = CalibrateOptions {
        size: n,
        ..CalibrateOptions::default()
    };
    let err = calibrate(&shot, &target, &opts, &|_| {}).unwrap_err();
    // The target's outline, 300 x 224 px, over the frame.
    let expected = 300.0 * 224.0 / (600.0 * 450.0);
    match &err {
        CalibError::Coverage { fraction } => {
            assert!(
                (fraction - expected).abs() < 0.01,
                "{fraction} vs {expected}"
            )
        }
        e => panic!("not the coverage error: {e}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("of the frame") && !msg.contains('\n'), "{msg}");
}
