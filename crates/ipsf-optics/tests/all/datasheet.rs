//! Camera files written as datasheets give them: the conversions against
//! their formulas, and the camera they give against the same camera written
//! with the model's own fields.

use ipsf_optics::{Camera, Lens};

const SECTION7: &str = r#"
[lens]
kind = "telecentric"
magnification = 0.17
working_distance_mm = 113.0
f_number = 4.0
[sensor]
pixel_pitch_mm = 0.00465
format = "1/2\""
[capture]
exposure_s = 0.5
sweep_speed_mm_per_s = 300.0
"#;

#[test]
fn telecentric_datasheet_converts_by_the_stated_formulas() {
    let c = Camera::from_toml_str(SECTION7, "s7.toml").unwrap();
    let Lens::Telecentric(l) = c.lens() else {
        panic!("telecentric")
    };
    // f1 = W.D.; f2 = m f1; a = f2 / N_w (image-side working F-number).
    assert_eq!(l.f1_mm, 113.0);
    assert!((l.f2_mm - 0.17 * 113.0).abs() < 1e-12);
    assert!((l.aperture_mm - 0.17 * 113.0 / 4.0).abs() < 1e-12);
    assert!((l.magnification() - 0.17).abs() < 1e-12);
    // 1/2" = 6.4 x 4.8 mm at 4.65 um: round(1376.3) x round(1032.3).
    assert_eq!(c.sensor_px(), (1376, 1032));
    // Focused at the working distance: the sensor at the rear focal plane.
    assert_eq!(c.focus_mm(), 113.0);
    assert!((c.sensor_distance_mm() - l.f2_mm).abs() < 1e-9);
    let fields: Vec<&str> = c.conversions().iter().map(|v| v.field).collect();
    assert_eq!(
        fields,
        [
            "lens.f1_mm",
            "capture.focus_mm",
            "lens.f2_mm",
            "lens.aperture_mm",
            "sensor.width_px",
            "sensor.height_px"
        ]
    );
}

#[test]
fn datasheet_and_model_fields_give_the_same_camera() {
    let model = format!(
        r#"
[lens]
kind = "telecentric"
f1_mm = 113.0
f2_mm = {f2}
aperture_mm = {a}
[sensor]
pixel_pitch_mm = 0.00465
width_px = 1376
height_px = 1032
[capture]
exposure_s = 0.5
sweep_speed_mm_per_s = 300.0
focus_mm = 113.0
"#,
        f2 = 0.17 * 113.0,
        a = 0.17 * 113.0 / 4.0
    );
    let a = Camera::from_toml_str(SECTION7, "a.toml").unwrap();
    let b = Camera::from_toml_str(&model, "b.toml").unwrap();
    assert_eq!(a.config(), b.config());
    assert!(b.conversions().is_empty());
    for depth in [100.0, 113.0, 130.0] {
        assert_eq!(a.blur_speed_px_per_s(depth), b.blur_speed_px_per_s(depth));
        assert_eq!(a.kernel_radius_px(depth), b.kernel_radius_px(depth));
    }
    // s_b = a f2 s / (2 f1^2 pitch), the lens model of docs/CONVENTIONS.md.
    let (f1, f2) = (113.0, 0.17 * 113.0);
    let ap = f2 / 4.0;
    let s_b = ap * f2 * 300.0 / (2.0 * f1 * f1 * 0.00465);
    assert!((a.blur_speed_px_per_s(113.0) - s_b).abs() < 1e-9 * s_b);
}

#[test]
fn thin_lens_f_number_and_sensor_size_in_mm() {
    let c = Camera::from_toml_str(
        r#"
[lens]
kind = "thin"
focal_length_mm = 16.0
f_number = 2.8
[sensor]
pixel_pitch_mm = 0.005
width_mm = 6.0
height_mm = 4.0
[capture]
exposure_s = 0.5
sweep_speed_mm_per_s = 20.0
focus_mm = 300.0
"#,
        "t.toml",
    )
    .unwrap();
    let Lens::Thin(l) = c.lens() else {
        panic!("thin")
    };
    assert!((l.aperture_mm - 16.0 / 2.8).abs() < 1e-12);
    assert_eq!(c.sensor_px(), (1200, 800));
}

#[test]
fn conflicting_or_misplaced_datasheet_fields_are_refused_by_name() {
    let cases = [
        (
            SECTION7.replace("f_number = 4.0", "f_number = 4.0\naperture_mm = 5.0"),
            "lens.f_number",
        ),
        (
            SECTION7.replace("magnification = 0.17", "magnification = 0.17\nf2_mm = 20.0"),
            "lens.magnification",
        ),
        (
            SECTION7.replace(
                "working_distance_mm = 113.0",
                "f1_mm = 113.0\nworking_distance_mm = 113.0",
            ),
            "lens.working_distance_mm",
        ),
        (SECTION7.replace("1/2\\\"", "1/9\\\""), "sensor.format"),
        (
            SECTION7.replace("format = \"1/2\\\"\"", "width_mm = 6.4"),
            "sensor.height_mm",
        ),
        (
            SECTION7.replace("f_number = 4.0", "f_number = -4.0"),
            "lens.f_number",
        ),
        (
            SECTION7.replace("kind = \"telecentric\"", "kind = \"thin\""),
            "lens.magnification",
        ),
        (
            SECTION7.replace("f_number = 4.0", "f_numbr = 4.0"),
            "f_numbr",
        ),
    ];
    for (text, field) in cases {
        let e = Camera::from_toml_str(&text, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("bad.toml: "), "{e}");
        assert!(e.contains(field), "{field}: {e}");
        assert!(!e.contains('\n'), "{e}");
    }
}

#[test]
fn the_shipped_section7_files_load() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/cameras");
    for f in ["section7_telecentric.toml", "section7_thin_stage.toml"] {
        let c = Camera::from_file(&dir.join(f)).unwrap();
        assert!(!c.conversions().is_empty(), "{f}");
    }
}
