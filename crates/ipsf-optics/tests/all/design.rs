//! The design arithmetic against hand-computed cases. Every expected number
//! is worked out in the comment beside it from the formulas in the docs of
//! `ipsf_optics::design` and `Camera::blur_speed_px_per_s`.

use std::path::PathBuf;

use ipsf_optics::design::{mu_at_radius, mu_map};
use ipsf_optics::{Camera, DesignQuery, design};

fn example(name: &str) -> Camera {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/cameras")
        .join(name);
    Camera::from_file(&path).unwrap()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[track_caller]
fn assert_close(a: f64, b: f64, tol: f64) {
    assert!(close(a, b, tol), "{a} vs {b}");
}

#[test]
fn paper_telecentric_by_hand() {
    let cam = example("paper_telecentric.toml");
    let d = design(&cam, &DesignQuery::default()).unwrap();
    // s_b = a f2 s / (2 f1^2 pitch) = 10 * 60 * 11 / (2 * 3600 * 0.02) = 45.8333 px/s.
    assert_close(d.s_b_px_per_s, 45.833_333_333, 1e-9);
    // On the sensor: 45.8333 * 0.02 = 0.916667 mm/s.
    assert_close(d.s_b_mm_per_s, 0.916_666_667, 1e-9);
    // R = s_b T / 2 = 22.9167 px.
    assert_close(d.radius_px, 22.916_666_667, 1e-9);
    // The camera travels 11 mm: depths 60 -+ 5.5 mm come into focus.
    assert_close(d.focus_near_mm, 54.5, 1e-12);
    assert_close(d.focus_far_mm.unwrap(), 65.5, 1e-12);
    // Static depth of field for a 0.5 px radius: |e| <= 2 * 0.5 * 0.02 / 10
    // = 0.002, e changes by f2 / f1^2 = 1/60 per mm: +-0.12 mm.
    assert_close(d.dof_near_mm, 59.88, 1e-12);
    assert_close(d.dof_far_mm.unwrap(), 60.12, 1e-12);
    // mu <= 1 up to s_m = s_b; in the scene, M = 1: 0.916667 mm/s.
    assert_close(d.max_object_speed_px_per_s, 45.833_333_333, 1e-9);
    assert_close(d.max_object_speed_mm_per_s, 0.916_666_667, 1e-9);
    assert_close(
        d.max_object_speed_full_frame_px_per_s,
        d.s_b_px_per_s,
        1e-12,
    );
    assert_eq!(d.focus_time_s, Some(0.0));
    assert!(d.perspective.is_none());
    assert_eq!(d.mu_max, Some(0.0));

    // A required image speed of 30 px/s: mu = 30 / 45.8333 = 0.654545; the
    // sweep speed for mu = 1 is 30 / (45.8333 / 11) = 7.2 mm/s (7.2 mm).
    let q = DesignQuery {
        object_speed_px_per_s: Some(30.0),
        depth_mm: Some(63.0),
    };
    let d = design(&cam, &q).unwrap();
    assert_close(d.mu_centre.unwrap(), 0.654_545_454_5, 1e-9);
    assert_close(d.mu_max.unwrap(), 0.654_545_454_5, 1e-9);
    assert_close(d.required_sweep_speed_mm_per_s.unwrap(), 7.2, 1e-12);
    assert_close(d.required_sweep_distance_mm.unwrap(), 7.2, 1e-12);
    // Depth 63 is in focus after 3 mm of the 11 mm/s travel.
    assert_close(d.focus_time_s.unwrap(), 3.0 / 11.0, 1e-12);
    // And the camera with that sweep speed has mu = 1 exactly.
    let slower = cam.with_sweep_speed(7.2).unwrap();
    assert_close(30.0 / slower.blur_speed_px_per_s(63.0), 1.0, 1e-12);
}

#[test]
fn thin_camera_sweep_by_hand() {
    let cam = example("thin_camera_sweep.toml");
    let d = design(&cam, &DesignQuery::default()).unwrap();
    // s_b = a p s / (2 u_f^2 pitch) = 10 * 60 * 50 / (2 * 300^2 * 0.005) = 33.333 px/s.
    assert_close(d.s_b_px_per_s, 100.0 / 3.0, 1e-12);
    let p = d.perspective.as_ref().unwrap();
    // The fastest zoom is at t = T/2, u = 300 - 25 = 275: k = 50 / 275 1/s.
    assert_close(p.radial_speed_per_px_per_s, 50.0 / 275.0, 1e-12);
    // r_max = s_b / k = 33.333 * 275 / 50 = 183.333 px.
    assert_close(p.max_image_radius_px, 183.333_333_333, 1e-9);
    // Corner radius hypot(319.5, 239.5) = 399.3; mu = k r / s_b = 399.3 / 183.33.
    let corner = 319.5f64.hypot(239.5);
    assert_close(p.corner_radius_px, corner, 1e-12);
    assert_close(p.mu_sweep_corner, corner / 183.333_333_333, 1e-9);
    assert_close(d.mu_max.unwrap(), corner / 183.333_333_333, 1e-9);
    assert_eq!(d.max_object_speed_full_frame_px_per_s, 0.0);
    // The largest magnification, at t = T/2: 60 / 275; object speed limit
    // 33.333 * 0.005 / (60 / 275) = 0.763889 mm/s.
    assert_close(
        d.max_object_speed_mm_per_s,
        100.0 / 3.0 * 0.005 * 275.0 / 60.0,
        1e-12,
    );
    // mu = 1 exactly at r_max.
    assert_close(
        mu_at_radius(&cam, p.max_image_radius_px, 0.0, 300.0).unwrap(),
        1.0,
        1e-12,
    );

    // With 10 px/s: r_max = (33.333 - 10) / k = 23.333 * 5.5 = 128.333 px.
    let q = DesignQuery {
        object_speed_px_per_s: Some(10.0),
        depth_mm: None,
    };
    let d = design(&cam, &q).unwrap();
    let p = d.perspective.as_ref().unwrap();
    assert_close(p.max_image_radius_px, 128.333_333_333, 1e-9);
    assert_close(d.mu_centre.unwrap(), 0.3, 1e-12);
    // Required speed for the centre: 10 / (33.333 / 50) = 15 mm/s.
    assert_close(d.required_sweep_speed_mm_per_s.unwrap(), 15.0, 1e-12);
    // The full frame is out of reach: the sweep alone gives, at the corner
    // and t = T/2, k r / s_b = 2 r pitch u_f^2 / (a p u(T/2)) >= 399.3 * 0.005
    // * 2 * 90000 / (600 * 300) = 1.9965 > 1 for every sweep speed.
    assert_eq!(p.required_sweep_speed_full_frame_mm_per_s, None);
}

#[test]
fn thin_sensor_sweep_full_frame_speed_matches_closed_form() {
    let cam = example("thin_sensor_sweep.toml");
    let q = DesignQuery {
        object_speed_px_per_s: Some(10.0),
        depth_mm: Some(300.0),
    };
    let d = design(&cam, &q).unwrap();
    // s_b = a s / (2 v pitch) = 10 * 1 / (2 * 60 * 0.005) = 16.667 px/s per (mm/s).
    assert_close(d.s_b_px_per_s, 50.0 / 3.0, 1e-9);
    let p = d.perspective.as_ref().unwrap();
    // k = s / p(T/2) = 1 / 59.5.
    assert_close(p.radial_speed_per_px_per_s, 1.0 / 59.5, 1e-12);
    // Centre: 10 / 16.667 = 0.6 mm/s.
    assert_close(d.required_sweep_speed_mm_per_s.unwrap(), 0.6, 1e-9);
    // Whole frame: mu(s) = V / (c s) + 2 v pitch r / (a (p0 - s T / 2)) with
    // c = 50 / 3, v = p0 = 60, r = corner. Solve mu(s) = 1 by Newton here,
    // independently of the library's bisection on rebuilt cameras.
    let r = 319.5f64.hypot(239.5);
    let mu = |s: f64| 10.0 / (50.0 / 3.0 * s) + 2.0 * 60.0 * 0.005 * r / (10.0 * (60.0 - s / 2.0));
    let dmu = |s: f64| {
        -10.0 / (50.0 / 3.0 * s * s)
            + 2.0 * 60.0 * 0.005 * r / (10.0 * 2.0 * (60.0 - s / 2.0).powi(2))
    };
    let mut s = 0.9;
    for _ in 0..50 {
        s -= (mu(s) - 1.0) / dmu(s);
    }
    assert!((mu(s) - 1.0).abs() < 1e-12);
    // By hand: mu(1) = 0.6 + 0.40266 > 1, mu(1.01) = 0.594 + 0.40269 < 1.
    assert!(s > 1.0 && s < 1.01, "{s}");
    let got = p.required_sweep_speed_full_frame_mm_per_s.unwrap();
    assert_close(got, s, 1e-9);
    // The rebuilt camera at that speed has mu_max = 1 at the corner.
    let c = cam.with_sweep_speed(got).unwrap();
    assert_close(mu_at_radius(&c, r, 10.0, 300.0).unwrap(), 1.0, 1e-8);
}

#[test]
fn mu_map_matches_pointwise_mu_and_counts() {
    let cam = example("thin_camera_sweep.toml");
    let map = mu_map(&cam, 0.0, 300.0).unwrap();
    assert_eq!(map.dim(), (480, 640));
    // Pixel (0, 0) is a corner: radius hypot(319.5, 239.5).
    let corner = 319.5f64.hypot(239.5);
    assert_close(
        map[[0, 0]],
        mu_at_radius(&cam, corner, 0.0, 300.0).unwrap(),
        1e-12,
    );
    assert_close(map[[479, 639]], map[[0, 0]], 1e-12);
    // Central pixel (240, 320) is half a pixel from the centre diagonally.
    assert_close(
        map[[240, 320]],
        mu_at_radius(&cam, 0.5f64.hypot(0.5), 0.0, 300.0).unwrap(),
        1e-12,
    );
    // Admissible pixels: those within r_max = 183.33 px of the centre; the
    // area pi r^2 / (640 * 480) = 0.3437 to within the pixel grid.
    let d = design(&cam, &DesignQuery::default()).unwrap();
    let summary = &d.perspective.as_ref().unwrap().mu_map;
    let area = std::f64::consts::PI * 183.333_333f64.powi(2) / (640.0 * 480.0);
    assert!(
        (summary.fraction_admissible - area).abs() < 2e-3,
        "{}",
        summary.fraction_admissible
    );
    assert_close(summary.max, d.mu_max.unwrap(), 1e-12);
    // mu is k r / s_b, so its mean is k / s_b times the mean radius.
    let mean_r = map.len() as f64;
    let mut sum = 0.0;
    for i in 0..480 {
        for j in 0..640 {
            sum += (j as f64 - 319.5).hypot(i as f64 - 239.5);
        }
    }
    assert_close(summary.mean, sum / mean_r / 183.333_333_333, 1e-9);
    // The telecentric lens has no sweep-induced motion: mu is V / s_b everywhere.
    let tele = example("paper_telecentric.toml");
    let map = mu_map(&tele, 20.0, 60.0).unwrap();
    assert!(map.iter().all(|&m| close(m, 20.0 / 45.833_333_333, 1e-9)));
}

#[test]
fn static_and_levin_have_no_mu() {
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../examples/cameras/paper_telecentric.toml"),
    )
    .unwrap();
    let text = text
        .replace("mode = \"focus-sweep\"", "mode = \"static\"")
        .replace("sweep = \"camera\"\n", "")
        .replace("sweep_distance_mm = 11.0\n", "");
    let cam = Camera::from_toml_str(&text, "static.toml").unwrap();
    let q = DesignQuery {
        object_speed_px_per_s: Some(5.0),
        depth_mm: Some(61.0),
    };
    let d = design(&cam, &q).unwrap();
    assert_eq!(d.s_b_px_per_s, 0.0);
    assert_eq!(d.mu_max, None);
    assert_eq!(d.required_sweep_speed_mm_per_s, None);
    // Eq. 3 at u = 61, p = 60: b = 10 * 1 / 60 mm, radius 1/12 mm = 4.1667 px.
    assert_close(d.blur_radius_t0_px, 4.166_666_667, 1e-9);
    assert!(mu_map(&cam, 0.0, 61.0).is_none());
}

#[test]
fn bad_queries_are_refused() {
    let cam = example("thin_camera_sweep.toml");
    let q = DesignQuery {
        object_speed_px_per_s: None,
        depth_mm: Some(60.0),
    };
    let e = design(&cam, &q).unwrap_err().to_string();
    assert!(e.contains("depth"), "{e}");
    let q = DesignQuery {
        object_speed_px_per_s: Some(-1.0),
        depth_mm: None,
    };
    assert!(design(&cam, &q).is_err());
}

/// The module docs claim that at the focus time of a thin-lens camera sweep
/// the sweep alone gives `mu = s_r / s_b = 2 X / a` (X the lateral object
/// offset, a the aperture). Check it from the imaging geometry alone: finite
/// differences of `image_point` (centre motion and radius growth) at t = 0
/// for a point in focus at t = 0, at several offsets.
#[test]
fn thin_camera_sweep_mu_is_twice_offset_over_aperture() {
    let cam = example("thin_camera_sweep.toml");
    let h = 1e-6;
    for x_mm in [1.0, 2.5, 5.0, 8.0] {
        let p0 = cam.image_point(x_mm, 0.0, 300.0, 0.0);
        let p1 = cam.image_point(x_mm, 0.0, 300.0, h);
        let centre_speed = (p1.x_px - p0.x_px) / h;
        let radius_speed = (p1.radius_px - p0.radius_px) / h;
        assert!(p0.radius_px.abs() < 1e-9);
        assert_close(radius_speed, cam.blur_speed_px_per_s(300.0), 1e-5);
        assert_close(centre_speed / radius_speed, 2.0 * x_mm / 10.0, 1e-5);
        // The design's mu at that image radius, evaluated at t = 0, agrees.
        let r = p0.x_px;
        assert_close(
            cam.radial_speed_px_per_s(r, 300.0, 0.0) / cam.blur_speed_px_per_s(300.0),
            2.0 * x_mm / 10.0,
            1e-12,
        );
    }
    // The telecentric lens: the centre does not move at all.
    let tele = example("paper_telecentric.toml");
    let a = tele.image_point(3.0, -2.0, 62.0, -0.5);
    let b = tele.image_point(3.0, -2.0, 62.0, 0.5);
    assert_eq!((a.x_px, a.y_px), (b.x_px, b.y_px));
}
