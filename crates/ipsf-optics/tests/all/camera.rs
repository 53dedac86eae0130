//! Camera TOML parsing, validation, and the derived pixel-unit quantities,
//! checked against hand-computed values and finite differences of the lens
//! formulas.

use std::path::PathBuf;

use ipsf_optics::{Camera, Capture, Sweep};

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/cameras")
        .join(name)
}

fn paper() -> Camera {
    Camera::from_file(&example("paper_telecentric.toml")).unwrap()
}

const PAPER_TOML: &str = r#"
[lens]
kind = "telecentric"
f1_mm = 60.0
f2_mm = 60.0
aperture_mm = 10.0

[sensor]
pixel_pitch_mm = 0.02
width_px = 512
height_px = 512

[capture]
sweep_distance_mm = 11.0
focus_mm = 60.0
"#;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn paper_camera_by_hand() {
    let cam = paper();
    assert_eq!(cam.sensor_px(), (512, 512));
    assert_eq!(cam.exposure_s(), 1.0);
    assert_eq!(
        *cam.capture(),
        Capture::FocusSweep {
            sweep: Sweep::Camera,
            speed_mm_per_s: 11.0
        }
    );
    // p = 120 - u for f1 = f2 = 60.
    assert!(close(cam.sensor_distance_mm(), 60.0, 1e-12));
    // s_b = 10 * 60 * 11 / (2 * 3600 * 0.02) = 6600 / 144 = 45.8333 px/s.
    assert!(close(cam.blur_speed_px_per_s(60.0), 6600.0 / 144.0, 1e-12));
    assert!(close(cam.kernel_radius_px(60.0), 3300.0 / 144.0, 1e-12));
    // Same at every depth (telecentric camera sweep).
    assert!(close(cam.blur_speed_px_per_s(63.0), 6600.0 / 144.0, 1e-12));
    assert_eq!(cam.focus_range_mm(), (54.5, 65.5));
    // Depth 63 mm comes into focus when the camera has moved 3 mm: t = 3/11 s.
    assert!(close(cam.focus_time_s(63.0).unwrap(), 3.0 / 11.0, 1e-12));
    assert!(cam.focus_time_s(66.0).is_none());
    assert!(close(cam.focus_offset(66.0).unwrap(), 12.0 / 11.0, 1e-12));
    // Magnification 1, upright: 1 mm right of the axis is 50 px right.
    let ip = cam.image_point(1.0, -0.5, 60.0, 0.3);
    assert!(close(ip.x_px, 50.0, 1e-12) && close(ip.y_px, -25.0, 1e-12));
    // Radius at t = 0.3 for depth 60: camera moved 3.3 mm, b = 10 * 3.3 / 60,
    // radius = 0.275 mm = 13.75 px = s_b * 0.3.
    assert!(close(ip.radius_px, 13.75, 1e-12));
    assert_eq!(cam.radial_speed_px_per_s(200.0, 60.0, 0.4), 0.0);
}

#[test]
fn inline_toml_uses_documented_defaults() {
    let cam = Camera::from_toml_str(PAPER_TOML, "inline.toml").unwrap();
    // Defaults: mode focus-sweep, exposure 1 s, camera sweep.
    assert_eq!(cam.lens(), paper().lens());
    assert_eq!(cam.capture(), paper().capture());
    assert_eq!(cam.exposure_s(), 1.0);
}

/// `s_b` from the TOML equals the finite difference of the lens formula
/// (Eq. 3 for the telecentric lens) over the sweep, for all four
/// lens x sweep combinations, at depths in focus at several instants.
#[test]
fn blur_speed_equals_finite_difference_of_lens_formula() {
    let sensor_tele =
        PAPER_TOML.replace("sweep_distance_mm", "sweep = \"sensor\"\nsweep_distance_mm");
    let cams = [
        paper(),
        Camera::from_toml_str(&sensor_tele, "tele-sensor").unwrap(),
        Camera::from_file(&example("thin_camera_sweep.toml")).unwrap(),
        Camera::from_file(&example("thin_sensor_sweep.toml")).unwrap(),
    ];
    for cam in &cams {
        let (near, far) = cam.focus_range_mm();
        for frac in [0.1, 0.35, 0.5, 0.8] {
            let depth = near + frac * (far - near);
            let tf = cam.focus_time_s(depth).expect("inside the focus range");
            // Eq. 3 (or the thin-lens blur) is zero at the focus time.
            assert!(
                cam.blur_diameter_mm(depth, tf) < 1e-9,
                "{:?}",
                cam.capture()
            );
            // Central difference of the radius on one side of focus.
            let h = 1e-4 * cam.exposure_s();
            let fd = (cam.blur_radius_px(depth, tf + 2.0 * h) - cam.blur_radius_px(depth, tf))
                / (2.0 * h);
            let sb = cam.blur_speed_px_per_s(depth);
            assert!(close(fd, sb, 1e-4), "{fd} vs {sb} for {:?}", cam.lens());
        }
        // Over the whole sweep: a depth in focus at t = 0 has radius R at
        // both ends (exactly for the telecentric lens, to first order for
        // the thin lens).
        let f = cam.focus_mm();
        let half = cam.exposure_s() / 2.0;
        let r_end = 0.5 * (cam.blur_radius_px(f, half) + cam.blur_radius_px(f, -half));
        let tol = if cam.lens().is_perspective() {
            1e-2
        } else {
            1e-12
        };
        assert!(close(r_end, cam.kernel_radius_px(f), tol));
    }
}

#[test]
fn thin_lens_by_hand() {
    let cam = Camera::from_file(&example("thin_camera_sweep.toml")).unwrap();
    assert!(close(cam.sensor_distance_mm(), 60.0, 1e-12));
    // s_b = 10 * 60 * 50 / (2 * 90000 * 0.005) = 33.333 px/s.
    assert!(close(cam.blur_speed_px_per_s(300.0), 100.0 / 3.0, 1e-12));
    // Magnification p / u: 60 / 300 at t = 0, 60 / 275 at t = 0.5.
    assert!(close(cam.magnification(300.0, 0.0), 0.2, 1e-12));
    assert!(close(cam.magnification(300.0, 0.5), 60.0 / 275.0, 1e-12));
    // Radial speed r s / u(t) = 100 * 50 / 275 at t = 0.5.
    assert!(close(
        cam.radial_speed_px_per_s(100.0, 300.0, 0.5),
        5000.0 / 275.0,
        1e-12
    ));
    // It is the time derivative of the image radius of a fixed scene point.
    let x_mm = 4.0;
    let t = 0.2;
    let h = 1e-5;
    let r = cam.image_point(x_mm, 0.0, 300.0, t).x_px;
    let fd = (cam.image_point(x_mm, 0.0, 300.0, t + h).x_px
        - cam.image_point(x_mm, 0.0, 300.0, t - h).x_px)
        / (2.0 * h);
    assert!(close(fd, cam.radial_speed_px_per_s(r, 300.0, t), 1e-7));

    let cam = Camera::from_file(&example("thin_sensor_sweep.toml")).unwrap();
    // s_b = 10 * 1 / (2 * 60 * 0.005) = 16.667 px/s at 300 mm.
    assert!(close(cam.blur_speed_px_per_s(300.0), 50.0 / 3.0, 1e-9));
    // Focus range: u = 50 p / (p - 50) at p = 60.5 and 59.5.
    let (near, far) = cam.focus_range_mm();
    assert!(close(near, 50.0 * 60.5 / 10.5, 1e-12) && close(far, 50.0 * 59.5 / 9.5, 1e-12));
    let r = cam.image_point(x_mm, 0.0, 300.0, t).x_px;
    let fd = (cam.image_point(x_mm, 0.0, 300.0, t + h).x_px
        - cam.image_point(x_mm, 0.0, 300.0, t - h).x_px)
        / (2.0 * h);
    assert!(fd < 0.0);
    assert!(close(fd, cam.radial_speed_px_per_s(r, 300.0, t), 1e-7));
}

#[test]
fn levin_shift_covers_speed_range() {
    let toml = PAPER_TOML.replace(
        "sweep_distance_mm = 11.0",
        "mode = \"levin\"\nexposure_s = 0.5\nlevin_max_speed_px_per_s = 40.0",
    );
    let cam = Camera::from_toml_str(&toml, "levin").unwrap();
    assert_eq!(cam.blur_speed_px_per_s(60.0), 0.0);
    // x_c = -(S/T) t^2 = -80 t^2: at the ends of the exposure (t = +-0.25)
    // the image speed is -+ 2 * 80 * 0.25 = -+ 40 px/s.
    let h = 1e-6;
    let v_end = (cam.levin_shift_px(0.25) - cam.levin_shift_px(0.25 - h)) / h;
    assert!(close(v_end, -40.0, 1e-4));
    assert!(close(
        cam.image_point(0.0, 0.0, 60.0, -0.25).x_px,
        -5.0,
        1e-12
    ));
    // In focus at 60 mm and static: zero blur.
    assert_eq!(cam.image_point(0.0, 0.0, 60.0, 0.1).radius_px, 0.0);
}

fn err(toml: &str) -> String {
    Camera::from_toml_str(toml, "cam.toml")
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_files_name_the_field() {
    let e = err(&PAPER_TOML.replace("f2_mm = 60.0", "f2_mm = 60.0\nfocal_mm = 3.0"));
    assert!(e.starts_with("cam.toml: ") && e.contains("focal_mm"), "{e}");
    let e = err(&PAPER_TOML.replace("aperture_mm = 10.0", ""));
    assert!(e.contains("aperture_mm"), "{e}");
    let e = err(&PAPER_TOML.replace("f1_mm = 60.0", "f1_mm = -60.0"));
    assert!(e.contains("lens.f1_mm") && e.contains("positive"), "{e}");
    let e = err(&PAPER_TOML.replace("pixel_pitch_mm = 0.02", "pixel_pitch_mm = 0.0"));
    assert!(e.contains("sensor.pixel_pitch_mm"), "{e}");
    let e = err(&PAPER_TOML.replace("f1_mm = 60.0", ""));
    assert!(e.contains("lens.f1_mm") && e.contains("missing"), "{e}");
    let e = err(&PAPER_TOML.replace("focus_mm = 60.0", ""));
    assert!(e.contains("capture.focus_mm"), "{e}");
    let e = err(&PAPER_TOML.replace("width_px = 512", "width_px = -3"));
    assert!(e.contains("width_px"), "{e}");
    let thin = std::fs::read_to_string(example("thin_camera_sweep.toml")).unwrap();
    let e = err(&thin.replace("focus_mm = 300.0", "focus_mm = 40.0"));
    assert!(
        e.contains("capture.focus_mm") && e.contains("focal length"),
        "{e}"
    );
    let e = err(&thin.replace("focal_length_mm", "f1_mm"));
    assert!(e.contains("lens.f1_mm"), "{e}");
    let e = err(&PAPER_TOML.replace("[capture]", "[capture]\nmode = \"static\""));
    assert!(
        e.contains("capture.sweep_distance_mm") && e.contains("static"),
        "{e}"
    );
    let e = err(&PAPER_TOML.replace("[capture]", "[capture]\nmode = \"zoom\""));
    assert!(e.contains("zoom"), "{e}");
}

#[test]
fn camera_sweep_must_not_reach_the_lens() {
    let cam = Camera::from_file(&example("thin_camera_sweep.toml")).unwrap();
    // The camera moves 25 mm forward by t = T/2; f = 50 mm.
    assert!(cam.check_depth(80.0).is_ok());
    assert!(cam.check_depth(75.0).is_err());
    assert!(cam.check_depth(f64::NAN).is_err());
}
#[test]
fn missing_table_is_named_without_a_wrong_table_prefix() {
    let no_sensor = PAPER_TOML.replace(
        "[sensor]\npixel_pitch_mm = 0.02\nwidth_px = 512\nheight_px = 512\n",
        "",
    );
    assert_eq!(err(&no_sensor), "cam.toml: missing field `sensor`");
    // Starting with the [lens] header must not blame [lens].
    assert_eq!(
        err(no_sensor.trim_start()),
        "cam.toml: missing field `sensor`"
    );
    let e = err("[lens\n");
    assert!(e.contains("line 1"), "{e}");
}

#[test]
fn blur_radius_at_the_ends_of_the_exposure() {
    // Telecentric: exactly R at both ends for the depth in focus at t = 0.
    let cam = paper();
    let (a, b) = cam.blur_radius_ends_px(60.0);
    assert!(close(a, cam.kernel_radius_px(60.0), 1e-12) && close(b, a, 1e-12));
    // Thin lens, camera sweep, by hand: b = a p |1/u_f - 1/u| with u = 300 -+ 25:
    // t = -T/2: u = 325, b = 10 * 60 * (1/300 - 1/325) = 0.153846 mm -> 15.385 px;
    // t = +T/2: u = 275, b = 10 * 60 * (1/275 - 1/300) = 0.181818 mm -> 18.182 px;
    // R = 16.667 px lies between them, within s T / (2 u_f) = 8.3 %.
    let cam = Camera::from_file(&example("thin_camera_sweep.toml")).unwrap();
    let (a, b) = cam.blur_radius_ends_px(300.0);
    assert!(
        close(a, 600.0 * (1.0 / 300.0 - 1.0 / 325.0) / 0.01, 1e-12),
        "{a}"
    );
    assert!(
        close(b, 600.0 * (1.0 / 275.0 - 1.0 / 300.0) / 0.01, 1e-12),
        "{b}"
    );
    let r = cam.kernel_radius_px(300.0);
    assert!(a < r && r < b);
    assert!((b - r) / r < 50.0 / 600.0 * 1.2 && (r - a) / r < 50.0 / 600.0 * 1.2);
}

#[test]
fn error_position_with_indented_headers_and_comments() {
    let text = PAPER_TOML
        .replace("[sensor]", "  [sensor]   # the detector")
        .replace("width_px = 512", "  width_px = \"wide\"");
    let e = err(&text);
    assert!(e.starts_with("cam.toml: sensor.width_px: "), "{e}");
    assert!(e.contains("(line 10, column 14)"), "{e}");
}
