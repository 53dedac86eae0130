//! The simulator against independent truths: convolution with the kernel
//! for static scenes, the closed-form IPSF for a moving point, Levin's
//! kernel, the brute-force reference renderer, conservation of light.

use crate::common::*;
use ipsf_psf::{Levin, LinearMotion, Sizing, ipsf_analytic, levin};
use ipsf_sim::*;
use ndarray::Array2;

/// Sweep speed of `telecentric("focus-sweep", r, _)`, mm/s (T = 1 s).
fn sweep_speed(r_px: f64) -> f64 {
    2.0 * r_px / (10.0 * 60.0 / (2.0 * 3600.0 * 0.02))
}

#[test]
fn static_scene_at_one_depth_is_sharp_convolved_with_kernel() {
    // Focus sweep (depth in focus at mid-exposure, kernel = static IPSF from
    // ipsf-psf) and static capture (depth out of focus, kernel = pill box).
    for (mode, depth) in [("focus-sweep", 60.0), ("static", 60.4)] {
        let cam = telecentric(mode, 6.0, 64);
        let scene = Scene::single(
            64,
            64,
            TextureSource::DeadLeaves {
                radius_min_px: 1.5,
                radius_max_px: 20.0,
            },
            Depth::Constant { depth_mm: depth },
        );
        let cap = simulate(&scene, &cam).unwrap();
        let sharp = cap.sharp.mapv(|v| v as f64);
        let conv = convolve(&sharp, &cap.kernel);
        let border = cap.kernel.nrows() / 2 + 1;
        let rms = rms_interior(&cap.clean, &conv, border);
        assert!(rms < 1e-4, "{mode}: rms {rms:.3e}");
        // And the texture is not trivial: the blur changed the image a lot.
        assert!(rms_interior(&cap.clean, &sharp, border) > 1e-2);
    }
}

/// Renders a single point light of flux 1 and returns the frame.
fn point_capture(cam: &ipsf_optics::Camera, size: usize, depth_mm: f64, motion: Motion) -> Capture {
    let scene = Scene {
        width_px: size,
        height_px: size,
        seed: 0,
        noise: Noise::default(),
        objects: vec![Object {
            name: "point".into(),
            region: Region::Point {
                center_px: [0.0, 0.0],
            },
            texture: TextureSource::Constant(1.0),
            depth: Depth::Constant { depth_mm },
            motion,
        }],
        render: RenderOptions::default(),
    };
    simulate(&scene, cam).unwrap()
}

/// L1 distance between a frame and a kernel centred at pixel `(ci, cj)`.
fn l1_against_kernel(frame: &Array2<f64>, k: &Array2<f64>, ci: usize, cj: usize) -> f64 {
    let h = k.nrows() / 2;
    let mut placed = Array2::<f64>::zeros(frame.dim());
    for ((a, b), &v) in k.indexed_iter() {
        placed[[ci + a - h, cj + b - h]] = v;
    }
    (frame - &placed).mapv(f64::abs).sum()
}

#[test]
fn moving_point_gives_the_closed_form_ipsf() {
    let r = 6.0; // R = s_b T / 2, so s_b = 12 px/s
    let cam = telecentric("focus-sweep", r, 51);
    let s_b = 2.0 * r;
    // (mu, angle, focus offset): the point's position at its focus time
    // (t_f = F T / 2) is a whole number of pixels from the start.
    for (mu, angle, f) in [
        (0.5, 0.0, 1.0 / 3.0),
        (0.8, 90.0, 0.0),
        (0.3, 30.0, 0.0),
        (1.5, 180.0, -2.0 / 9.0),
    ] {
        let t_f: f64 = f * 0.5;
        let depth = 60.0 + sweep_speed(r) * t_f;
        let a = f64::to_radians(angle);
        let speed = mu * s_b;
        let motion = Motion {
            translation_px_per_s: [speed * a.cos(), -speed * a.sin()],
            ..Motion::default()
        };
        let cap = point_capture(&cam, 51, depth, motion);
        let shift = [speed * a.cos() * t_f, -speed * a.sin() * t_f];
        assert!(shift.iter().all(|s| (s - s.round()).abs() < 1e-9));
        let k = ipsf_analytic(
            &LinearMotion {
                radius_px: r,
                mu,
                angle_deg: angle,
                focus_offset: f,
            },
            &Sizing::auto(),
        )
        .unwrap()
        .kernel;
        let ci = (25.0 + shift[1]).round() as usize;
        let cj = (25.0 + shift[0]).round() as usize;
        let l1 = l1_against_kernel(&cap.clean, &k, ci, cj);
        assert!(l1 < 1e-2, "mu {mu} angle {angle} F {f}: L1 {l1:.3e}");
        // The sharp image holds the whole flux in the focus-time pixel.
        assert!((cap.sharp[[ci, cj]] - 1.0).abs() < 1e-6);
    }
}

#[test]
fn levin_static_point_gives_levins_kernel() {
    // In focus (static radius 0) and defocused (pill box of radius B).
    for depth in [60.0, 60.3] {
        let cam = telecentric("levin:16", 0.0, 31);
        let cap = point_capture(&cam, 31, depth, Motion::default());
        let b = cam.blur_radius_px(depth, 0.0);
        let k = levin(
            &Levin {
                max_speed_px: 16.0,
                object_speed_px: 0.0,
                static_radius_px: b,
            },
            &Sizing::auto(),
        )
        .unwrap()
        .kernel;
        let l1 = l1_against_kernel(&cap.clean, &k, 15, 15);
        assert!(l1 < 1e-2, "depth {depth}: L1 {l1:.3e}");
        // kernel.npy is that kernel.
        assert_eq!(cap.kernel.dim(), k.dim());
        let d = (&cap.kernel - &k).mapv(f64::abs).sum();
        assert!(d < 1e-12, "kernel.npy differs by {d}");
    }
}

fn fast_and_reference(scene: &Scene, cam: &ipsf_optics::Camera) -> (Array2<f64>, Array2<f64>) {
    let cap = simulate(scene, cam).unwrap();
    let reference = render_reference(scene, cam, 2).unwrap();
    (cap.clean, reference)
}

#[test]
fn fast_renderer_matches_reference_two_objects_rotation_tilt() {
    // A rotating dead-leaves disc in front of a tilted characters plane that
    // zooms and translates; focus sweep, R = 8.
    let cam = telecentric("focus-sweep", 8.0, 48);
    let scene = Scene {
        width_px: 48,
        height_px: 48,
        seed: 5,
        noise: Noise::default(),
        objects: vec![
            Object {
                name: "disc".into(),
                region: Region::Disc {
                    center_px: [4.0, -3.0],
                    radius_px: 13.0,
                },
                texture: TextureSource::DeadLeaves {
                    radius_min_px: 2.0,
                    radius_max_px: 12.0,
                },
                depth: Depth::Constant { depth_mm: 59.7 },
                motion: Motion {
                    rotation_deg_per_s: 30.0,
                    rotation_center_px: [4.0, -3.0],
                    ..Motion::default()
                },
            },
            Object {
                name: "plane".into(),
                region: Region::Frame,
                texture: TextureSource::Characters {
                    char_height_px: 8.0,
                },
                depth: Depth::Plane {
                    center_mm: 60.2,
                    gradient_mm_per_px: [0.01, 0.004],
                },
                motion: Motion {
                    zoom_rate_per_s: 0.1,
                    translation_px_per_s: [3.0, 0.0],
                    ..Motion::default()
                },
            },
        ],
        render: RenderOptions::default(),
    };
    let (fast, reference) = fast_and_reference(&scene, &cam);
    let rms = rms_interior(&fast, &reference, 0);
    eprintln!("fast vs reference: rms {rms:.3e}");
    // Measured 2.15e-3 (2.46e-3 while lattice points carried the region's
    // indicator instead of their cell's area fraction, 2.16e-3 without the
    // fast renderer's edge sub-samples): the error sits at the occluding
    // disc's edge, where the fast renderer composites pixel coverages and
    // the reference occludes individual scene points, and inside the
    // rotating dead-leaves disc (see case 0 of the next test).
    assert!(rms < 2.2e-3, "rms {rms:.3e}");
    // The scene is not trivially uniform.
    let mean = reference.mean().unwrap();
    let sd = reference
        .mapv(|v| (v - mean).powi(2))
        .mean()
        .unwrap()
        .sqrt();
    assert!(sd > 0.03, "sd {sd}");
}

#[test]
fn fast_renderer_matches_reference_perspective_axial_motion() {
    // Perspective lens, camera sweep (R = 8): the sweep zooms the image; a
    // card moves toward the camera and sideways in front of a backdrop.
    let cam = perspective(24.0, 48);
    let scene = Scene {
        width_px: 48,
        height_px: 48,
        seed: 2,
        noise: Noise::default(),
        objects: vec![
            Object {
                name: "disc".into(),
                region: Region::Rectangle {
                    center_px: [-5.0, 4.0],
                    size_px: [20.0, 14.0],
                },
                texture: TextureSource::Chart,
                depth: Depth::Constant { depth_mm: 297.0 },
                motion: Motion {
                    axial_mm_per_s: -15.0,
                    velocity_mm_per_s: [0.3, 0.0],
                    ..Motion::default()
                },
            },
            Object {
                name: "backdrop".into(),
                region: Region::Frame,
                texture: TextureSource::DeadLeaves {
                    radius_min_px: 2.0,
                    radius_max_px: 15.0,
                },
                depth: Depth::Constant { depth_mm: 303.0 },
                motion: Motion::default(),
            },
        ],
        render: RenderOptions::default(),
    };
    let (fast, reference) = fast_and_reference(&scene, &cam);
    let rms = rms_interior(&fast, &reference, 0);
    eprintln!("fast vs reference: rms {rms:.3e}");
    // Measured 1.095e-3 (1.098e-3 without the edge sub-samples), mostly at
    // the card's occluding edge (the card's edges lie on lattice cell
    // boundaries, so the cell-area coverage equals the indicator here).
    assert!(rms < 1.2e-3, "rms {rms:.3e}");
}

#[test]
fn fast_renderer_matches_reference_single_moving_objects() {
    // One object each: rotation of a tilted plane, zoom plus translation,
    // rotation of a disc region; sharp textures, focus sweep, R = 8.
    let cam = telecentric("focus-sweep", 8.0, 48);
    let cases = [
        (
            TextureSource::DeadLeaves {
                radius_min_px: 2.0,
                radius_max_px: 12.0,
            },
            Region::Frame,
            Depth::Plane {
                center_mm: 60.1,
                gradient_mm_per_px: [0.008, -0.004],
            },
            Motion {
                rotation_deg_per_s: 30.0,
                rotation_center_px: [3.0, -2.0],
                ..Motion::default()
            },
        ),
        (
            TextureSource::Characters {
                char_height_px: 16.0,
            },
            Region::Frame,
            Depth::Constant { depth_mm: 59.8 },
            Motion {
                zoom_rate_per_s: 0.2,
                translation_px_per_s: [4.0, 2.5],
                ..Motion::default()
            },
        ),
        (
            TextureSource::Chart,
            Region::Disc {
                center_px: [2.0, 1.0],
                radius_px: 15.0,
            },
            Depth::Constant { depth_mm: 60.0 },
            Motion {
                rotation_deg_per_s: 40.0,
                rotation_center_px: [2.0, 1.0],
                ..Motion::default()
            },
        ),
    ];
    for (k, (texture, region, depth, motion)) in cases.into_iter().enumerate() {
        let scene = Scene {
            width_px: 48,
            height_px: 48,
            seed: 3,
            noise: Noise::default(),
            objects: vec![Object {
                name: "o".into(),
                region,
                texture,
                depth,
                motion,
            }],
            render: RenderOptions::default(),
        };
        let (fast, reference) = fast_and_reference(&scene, &cam);
        // 4 px from the frame edge (measured: 1.04e-3 over the whole frame
        // for case 0, whose rotating corners bring in lattice points from
        // the edge of the reference's lattice).
        let rms = rms_interior(&fast, &reference, 4);
        eprintln!("case {k}: fast vs reference rms {rms:.3e}");
        // Measured: 9.25e-4; 9.81e-4 (zoom: sub-pixel phases vary over the
        // frame); 2.73e-3 (rotating disc region with the Siemens-star chart;
        // 3.11e-3 with indicator coverage, 2.86e-3 without the fast
        // renderer's edge sub-samples). Before the edge sub-samples 81 % of
        // its squared error was inside the disc, 6 to 14 px from the
        // rotation centre, where the star's spoke period is 3 to 5 px:
        // Catmull-Rom interpolation of a rotating near-Nyquist texture
        // against the reference's splatted lattice points. With a constant
        // texture the same disc gives 5.9e-4 (6.4e-4 before), at its edge.
        let tol = [1e-3, 1.1e-3, 2.8e-3][k];
        assert!(rms < tol, "case {k}: rms {rms:.3e}");
    }
}

#[test]
fn light_is_conserved_when_nothing_leaves_the_frame() {
    // A uniform backdrop (whose light leaving the frame is replaced by light
    // entering it) and a bright disc that moves and rotates well inside.
    let cam = telecentric("focus-sweep", 5.0, 64);
    let scene = Scene {
        width_px: 64,
        height_px: 64,
        seed: 0,
        noise: Noise::default(),
        objects: vec![
            Object {
                name: "disc".into(),
                region: Region::Disc {
                    center_px: [0.0, 0.0],
                    radius_px: 10.0,
                },
                texture: TextureSource::Chart,
                depth: Depth::Constant { depth_mm: 59.8 },
                motion: Motion {
                    translation_px_per_s: [4.0, -3.0],
                    rotation_deg_per_s: 40.0,
                    ..Motion::default()
                },
            },
            Object::backdrop(
                TextureSource::Constant(0.3),
                Depth::Constant { depth_mm: 60.5 },
            ),
        ],
        render: RenderOptions::default(),
    };
    let cap = simulate(&scene, &cam).unwrap();
    let observed = cap.clean.sum();
    let sharp: f64 = cap.sharp.iter().map(|&v| v as f64).sum();
    eprintln!("relative light change {:.3e}", (observed - sharp) / sharp);
    assert!(
        ((observed - sharp) / sharp).abs() < 1e-4,
        "{observed} vs {sharp}"
    );
}

#[test]
fn mu_map_holds_the_speed_ratios_and_meta_its_maximum() {
    // s_b = 2 R = 10 px/s. A card translating at 6 px/s: mu = 0.6; a disc
    // rotating at 20 deg/s about its centre: mu = w rho / s_b.
    let cam = telecentric("focus-sweep", 5.0, 64);
    let w = 20f64.to_radians();
    let scene = Scene {
        width_px: 64,
        height_px: 64,
        seed: 0,
        noise: Noise::default(),
        objects: vec![
            Object {
                name: "disc".into(),
                region: Region::Disc {
                    center_px: [12.0, 0.0],
                    radius_px: 14.0,
                },
                texture: TextureSource::Constant(0.8),
                depth: Depth::Constant { depth_mm: 60.0 },
                motion: Motion {
                    rotation_deg_per_s: 20.0,
                    rotation_center_px: [12.0, 0.0],
                    ..Motion::default()
                },
            },
            Object {
                name: "card".into(),
                region: Region::Frame,
                texture: TextureSource::Constant(0.4),
                depth: Depth::Constant { depth_mm: 60.0 },
                motion: Motion {
                    translation_px_per_s: [0.0, 6.0],
                    ..Motion::default()
                },
            },
        ],
        render: RenderOptions::default(),
    };
    let cap = simulate(&scene, &cam).unwrap();
    let m = &cap.mu_map;
    // Frame pixel (i, j) is at (j - 31.5, i - 31.5).
    let at = |x: f64, y: f64| m[[(y + 31.5) as usize, (x + 31.5) as usize]];
    assert!(
        (at(-25.5, -20.5) - 0.6).abs() < 1e-6,
        "{}",
        at(-25.5, -20.5)
    );
    // A disc pixel at distance rho from the centre (finite-difference chord
    // speed over 1/32 of the exposure: factor sinc, negligible here).
    let (x, y) = (20.5, 0.5);
    let rho = ((x - 12.0f64).powi(2) + y * y).sqrt();
    let want = w * rho / 10.0;
    assert!(
        (at(x, y) - want).abs() < 1e-3 * want,
        "{} vs {want}",
        at(x, y)
    );
    // Directions (degrees counter-clockwise, y down): the card moves down
    // (-90); the disc pixel at (dx, dy) = (8.5, 0.5) from the centre moves
    // along w (dy, -dx) at mid-exposure, atan2(8.5, 0.5) = 86.63 degrees (the
    // chord of a symmetric arc is parallel to the mid-exposure velocity).
    let a = &cap.angle_map;
    let angle_at = |x: f64, y: f64| a[[(y + 31.5) as usize, (x + 31.5) as usize]];
    assert!(
        (angle_at(-25.5, -20.5) + 90.0).abs() < 1e-9,
        "{}",
        angle_at(-25.5, -20.5)
    );
    let want_deg = 8.5f64.atan2(0.5).to_degrees();
    assert!(
        (angle_at(x, y) - want_deg).abs() < 1e-6,
        "{} vs {want_deg}",
        angle_at(x, y)
    );
    let max = m.iter().cloned().fold(0.0f64, f64::max);
    assert_eq!(cap.meta.mu_max.unwrap(), max);
    assert_eq!(cap.meta.radius_px, cam.kernel_radius_px(60.0));
    assert_eq!(cap.meta.seed, 0);
}

#[test]
fn noise_is_reproducible_from_the_seed() {
    let cam = telecentric("focus-sweep", 3.0, 32);
    let mut scene = Scene::single(
        32,
        32,
        TextureSource::Chart,
        Depth::Constant { depth_mm: 60.0 },
    );
    scene.noise = Noise {
        sigma: 0.02,
        full_well_electrons: Some(2000.0),
        bit_depth: Some(16),
    };
    scene.seed = 9;
    let a = simulate(&scene, &cam).unwrap();
    let b = simulate(&scene, &cam).unwrap();
    assert_eq!(a.observed, b.observed);
    assert_eq!(a.clean, b.clean);
    scene.seed = 10;
    let c = simulate(&scene, &cam).unwrap();
    assert_ne!(a.observed, c.observed);
    let d = (&a.observed.mapv(|v| v as f64) - &a.clean)
        .mapv(|v| v * v)
        .mean()
        .unwrap()
        .sqrt();
    assert!(d > 0.015 && d < 0.04, "noise rms {d}");
}

#[test]
fn sharp_shows_moving_points_at_their_focus_time() {
    // A point moving right at 6 px/s, in focus at t_f = +1/3 s (F = 2/3):
    // sharp has it 2 px right of its t = 0 position.
    let r = 6.0;
    let cam = telecentric("focus-sweep", r, 21);
    let depth = 60.0 + sweep_speed(r) / 3.0;
    let cap = point_capture(
        &cam,
        21,
        depth,
        Motion {
            translation_px_per_s: [6.0, 0.0],
            ..Motion::default()
        },
    );
    assert!((cap.sharp[[10, 12]] - 1.0).abs() < 1e-6);
    assert!((cap.meta.focus_offset - 2.0 / 3.0).abs() < 1e-9);
}
