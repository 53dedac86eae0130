//! Benchmark of the capture simulator: a focus-sweep capture of a rotating
//! dead-leaves disc in front of a tilted, translating characters plane,
//! telecentric camera, kernel radius `R`.
//!
//! `cargo run --release -p ipsf-sim --example bench_render -- [SIZE] [R] [--reference]`
//! (defaults 1024 and 20). Prints the plan and the wall time of each phase
//! of one `simulate` call; `--reference` also runs the brute-force
//! reference renderer (one time sample per plan sample) and prints its time,
//! its ratio to the fast renderer (gather + FFT) and the RMS difference.

use std::time::Instant;

use ipsf_optics::Camera;
use ipsf_sim::*;

fn camera(r_px: f64, size: usize) -> Camera {
    // Paper's telecentric camera: s_b = 10 * 60 * s / (2 * 3600 * 0.02) px/s
    // per mm of sweep, R = s_b T / 2 with T = 1 s.
    let sweep_mm = 2.0 * r_px / (10.0 * 60.0 / (2.0 * 3600.0 * 0.02));
    let text = format!(
        "[lens]\nkind = \"telecentric\"\nf1_mm = 60.0\nf2_mm = 60.0\naperture_mm = 10.0\n\
         [sensor]\npixel_pitch_mm = 0.02\nwidth_px = {size}\nheight_px = {size}\n\
         [capture]\nexposure_s = 1.0\nmode = \"focus-sweep\"\nsweep = \"camera\"\n\
         sweep_distance_mm = {sweep_mm}\nfocus_mm = 60.0\n"
    );
    Camera::from_toml_str(&text, "bench camera").expect("valid camera")
}

fn scene(size: usize) -> Scene {
    let s = size as f64 / 1024.0;
    Scene {
        width_px: size,
        height_px: size,
        seed: 3,
        noise: Noise {
            sigma: 0.005,
            ..Noise::default()
        },
        objects: vec![
            Object {
                name: "disc".into(),
                region: Region::Disc {
                    center_px: [100.0 * s, -50.0 * s],
                    radius_px: 300.0 * s,
                },
                texture: TextureSource::DeadLeaves {
                    radius_min_px: 2.0,
                    radius_max_px: 40.0 * s,
                },
                depth: Depth::Constant { depth_mm: 59.8 },
                motion: Motion {
                    rotation_deg_per_s: 8.0,
                    rotation_center_px: [100.0 * s, -50.0 * s],
                    ..Motion::default()
                },
            },
            Object {
                name: "plane".into(),
                region: Region::Frame,
                texture: TextureSource::Characters {
                    char_height_px: 16.0,
                },
                depth: Depth::Plane {
                    center_mm: 60.1,
                    gradient_mm_per_px: [0.2 / size as f64, 0.1 / size as f64],
                },
                motion: Motion {
                    translation_px_per_s: [20.0, 5.0],
                    ..Motion::default()
                },
            },
        ],
        render: RenderOptions::default(),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let reference = args.iter().any(|a| a == "--reference");
    let nums: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let size: usize = nums.first().map_or(1024, |a| a.parse().expect("SIZE"));
    let r_px: f64 = nums.get(1).map_or(20.0, |a| a.parse().expect("R"));
    let cam = camera(r_px, size);
    let sc = scene(size);
    sc.validate(&cam).expect("valid scene");
    println!(
        "scene: {size} x {size} px, R = {r_px} px, two objects (rotating disc, tilted translating plane)"
    );

    let plan = plan(&sc, &cam).expect("plan");
    println!(
        "plan: {} time samples, margin {} px, radius spacing {:.3} px ({} nodes)",
        plan.time_samples,
        plan.margin_px,
        plan.radius_spacing_px,
        (plan.max_radius_px / plan.radius_spacing_px).floor() as usize + 2
    );
    let t0 = Instant::now();
    let full = simulate(&sc, &cam).expect("simulate");
    let total = t0.elapsed().as_secs_f64();
    let t = full.times;
    println!(
        "wall s: plan {:.3}, prepare (textures) {:.3}, gather+deposit {:.3}, slab FFTs {:.3}, noise {:.3}, sharp {:.3}, mu_map {:.3}; simulate() total {total:.3}",
        t.plan_s, t.prepare_s, t.gather_s, t.fft_s, t.noise_s, t.sharp_s, t.mu_map_s
    );
    let t_fast = t.gather_s + t.fft_s;
    if reference {
        let t0 = Instant::now();
        let r = render_reference(&sc, &cam, 1).expect("reference");
        let t_ref = t0.elapsed().as_secs_f64();
        let n = r.len() as f64;
        let rms = (full
            .clean
            .iter()
            .zip(r.iter())
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        println!(
            "reference: {t_ref:.3} s wall; fast renderer {t_fast:.3} s; ratio {:.1}; RMS fast - reference {rms:.2e}",
            t_ref / t_fast
        );
    }
}
