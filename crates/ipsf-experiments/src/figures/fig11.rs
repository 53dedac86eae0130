//! Fig. 11 analogue: a perspective (thin) lens, several objects moving
//! differently in one frame, deblurred with one kernel, and the mu map.
//!
//! With a perspective lens the camera sweep also changes the magnification,
//! so a static point at image radius `r` moves radially at `r s / u(t)`
//! (a zoom); mu then uses the combined image speed.
//!
//! Files: `fig11_objects.csv` (`object,mu_max,mu_mean`, from the
//! simulator's mu map over each object's pixels at t = 0),
//! `fig11_scores.csv` (`image,psnr,ssim`), `fig11_radial_mu.csv`
//! (`radius_px,mu_static`: the speed ratio of a static point from the
//! sweep's radial motion alone), `fig11_mu_map.npy`, `fig11_radial_mu.png`,
//! `fig11_perspective_sheet.png`.

use ipsf_core::Result;
use ipsf_optics::Camera;
use ipsf_optics::config::{CaptureMode, LensKind};
use ipsf_sim::{Depth, Motion, Noise, Object, Region, RenderOptions, Scene, TextureSource};

use crate::ctx::Ctx;
use crate::pipeline::trial;
use crate::plot::{Chart, Kind, Series, write_png};
use crate::report::{Claim, Section, Verdict, fmt_num};
use crate::scenes::{CHAR_HEIGHT_FRACTION, NOISE_SEED, corner_radius_px};
use crate::setup::thin_focus_mm;
use crate::sheet::{Sheet, Tile, Tone, write_sheet};
use crate::table::Table;

/// Runs the figure.
///
/// # Errors
/// From the simulator, the deblurring, or file output.
pub fn run(ctx: &Ctx) -> Result<Section> {
    let s = &ctx.settings;
    let n = s.image_px();
    let nf = n as f64;
    let cam = Camera::from_config(s.camera_config(LensKind::Thin, CaptureMode::FocusSweep, None))?;
    let u_f = thin_focus_mm();
    let s_b = cam.blur_speed_px_per_s(u_f);
    ctx.announce(1);

    // Objects, front to back.
    let disc_c = [-nf / 4.0, -nf / 5.0];
    let disc_r = nf / 6.0;
    let card_c = [nf / 4.0, nf / 8.0];
    let card_half = nf / 6.0;
    let leaf_c = [-nf / 5.0, nf / 4.0];
    let leaf_r = nf / 7.0;
    let card_corner = card_half * std::f64::consts::SQRT_2;
    let objects = vec![
        Object {
            name: "disc_right".into(),
            region: Region::Disc {
                center_px: disc_c,
                radius_px: disc_r,
            },
            texture: TextureSource::Characters {
                char_height_px: (nf * CHAR_HEIGHT_FRACTION).max(8.0),
            },
            depth: Depth::Constant {
                depth_mm: u_f - 2.0,
            },
            motion: Motion {
                translation_px_per_s: [0.4 * s_b, 0.0],
                ..Motion::default()
            },
        },
        Object {
            name: "card_rotating".into(),
            region: Region::Rectangle {
                center_px: card_c,
                size_px: [2.0 * card_half, 2.0 * card_half],
            },
            texture: TextureSource::Chart,
            depth: Depth::Constant { depth_mm: u_f },
            motion: Motion {
                rotation_deg_per_s: (0.5 * s_b / card_corner).to_degrees(),
                rotation_center_px: card_c,
                ..Motion::default()
            },
        },
        Object {
            name: "disc_up".into(),
            region: Region::Disc {
                center_px: leaf_c,
                radius_px: leaf_r,
            },
            texture: TextureSource::DeadLeaves {
                radius_min_px: 1.0,
                radius_max_px: nf / 16.0,
            },
            depth: Depth::Constant {
                depth_mm: u_f + 2.0,
            },
            motion: Motion {
                translation_px_per_s: [0.0, -0.3 * s_b],
                ..Motion::default()
            },
        },
        Object {
            name: "backdrop_static".into(),
            region: Region::Frame,
            texture: TextureSource::DeadLeaves {
                radius_min_px: 2.0,
                radius_max_px: nf / 8.0,
            },
            depth: Depth::Constant {
                depth_mm: u_f + 4.0,
            },
            motion: Motion::default(),
        },
    ];
    let scene = Scene {
        width_px: n,
        height_px: n,
        seed: NOISE_SEED,
        noise: Noise {
            sigma: s.noise_sigma(),
            ..Noise::default()
        },
        objects,
        render: RenderOptions::default(),
    };
    let tr = trial(&scene, &cam)?;
    ctx.tick();
    let mu = &tr.capture.mu_map;
    ipsf_core::io::write_npy_f64(ctx.path("fig11_mu_map.npy"), mu.view())?;

    // Which object each pixel shows at t = 0 (front-most region holding it).
    let c0 = (nf - 1.0) / 2.0;
    let owner = |i: usize, j: usize| -> usize {
        let (x, y) = (j as f64 - c0, i as f64 - c0);
        if (x - disc_c[0]).hypot(y - disc_c[1]) <= disc_r {
            0
        } else if (x - card_c[0]).abs() <= card_half && (y - card_c[1]).abs() <= card_half {
            1
        } else if (x - leaf_c[0]).hypot(y - leaf_c[1]) <= leaf_r {
            2
        } else {
            3
        }
    };
    let mut stats = vec![(0.0f64, 0.0f64, 0usize); scene.objects.len()];
    for ((i, j), &m) in mu.indexed_iter() {
        let st = &mut stats[owner(i, j)];
        st.0 = st.0.max(m);
        st.1 += m;
        st.2 += 1;
    }
    let mut to = Table::new(&["object", "mu_max", "mu_mean"]);
    for (o, (mx, sum, cnt)) in scene.objects.iter().zip(&stats) {
        to.push(vec![
            o.name.clone().into(),
            (*mx).into(),
            (sum / (*cnt).max(1) as f64).into(),
        ]);
    }
    to.write(&ctx.path("fig11_objects.csv"))?;

    let mut ts = Table::new(&["image", "psnr", "ssim"]);
    ts.push(vec![
        "observed".into(),
        tr.observed_score.psnr_db.into(),
        tr.observed_score.ssim.into(),
    ]);
    ts.push(vec![
        "wiener".into(),
        tr.scores[0].psnr_db.into(),
        tr.scores[0].ssim.into(),
    ]);
    ts.push(vec![
        "default".into(),
        tr.scores[1].psnr_db.into(),
        tr.scores[1].ssim.into(),
    ]);
    ts.write(&ctx.path("fig11_scores.csv"))?;

    // The sweep's own radial motion: a static point at radius r, largest
    // ratio over the exposure of its radial speed to the blur speed.
    let half_t = cam.exposure_s() / 2.0;
    let rc = corner_radius_px(n);
    let mut tr_mu = Table::new(&["radius_px", "mu_static"]);
    let steps = 32;
    for k in 0..=steps {
        let r = rc * k as f64 / steps as f64;
        let m = [-half_t, 0.0, half_t]
            .iter()
            .map(|&t| cam.radial_speed_px_per_s(r, u_f, t).abs() / s_b)
            .fold(0.0, f64::max);
        tr_mu.push(vec![r.into(), m.into()]);
    }
    tr_mu.write(&ctx.path("fig11_radial_mu.csv"))?;
    let back = Table::read(&ctx.path("fig11_radial_mu.csv"))?;
    let (rr, mm) = (back.numbers("radius_px")?, back.numbers("mu_static")?);
    let mut ch = Chart::new(
        "Perspective lens: mu of a static point from the sweep's zoom",
        "image radius (px)",
        "mu",
    );
    ch.series.push(Series::xy(
        "static point, depth u_f",
        Kind::LinePoints,
        0,
        &rr,
        &mm,
    ));
    ch.series.push(Series::new(
        "mu = 1",
        Kind::Line,
        1,
        vec![(0.0, 1.0), (rc, 1.0)],
    ));
    ch.series.push(Series::new(
        "frame edge (half side)",
        Kind::Line,
        2,
        vec![(nf / 2.0, 0.0), (nf / 2.0, 1.2)],
    ));
    ch.y_range = Some((0.0, 1.25));
    ch.legend = plotters::chart::SeriesLabelPosition::UpperLeft;
    write_png(&ctx.path("fig11_radial_mu.png"), &[ch], 1, 640, 420)?;

    let mu_max = mu.iter().copied().fold(0.0, f64::max);
    write_sheet(
        &ctx.path("fig11_perspective_sheet.png"),
        &Sheet {
            title: "Perspective lens: four moving objects, one kernel".into(),
            row_labels: vec![String::new(), String::new()],
            rows: vec![
                vec![
                    Tile::image("sharp (ground truth)", &tr.capture.sharp),
                    Tile::image(
                        format!(
                            "observed {:.1} dB / {:.3}",
                            tr.observed_score.psnr_db, tr.observed_score.ssim
                        ),
                        &tr.capture.observed,
                    ),
                    Tile {
                        caption: format!("mu map 0..1.5, max {mu_max:.2}"),
                        data: mu.clone(),
                        tone: Tone::Heat { max: 1.5 },
                    },
                ],
                vec![
                    Tile::image(
                        format!(
                            "Wiener {:.1} dB / {:.3}",
                            tr.scores[0].psnr_db, tr.scores[0].ssim
                        ),
                        &tr.deblurred[0],
                    ),
                    Tile::image(
                        format!(
                            "default {:.1} dB / {:.3}",
                            tr.scores[1].psnr_db, tr.scores[1].ssim
                        ),
                        &tr.deblurred[1],
                    ),
                    Tile::kernel("kernel (static IPSF)", &tr.capture.kernel),
                ],
            ],
            tile_px: s.tile_px(),
        },
    )?;

    let edge_mu = mm.last().copied().unwrap_or(f64::NAN);
    // The radial speed is proportional to r, so mu = 1 at r = r_c / mu(r_c).
    let r_one = rc / edge_mu;
    let back_mu = stats[3].0;
    let claims = vec![
        Claim::check(
            "With a perspective lens, the sweep itself moves image points radially, so mu grows toward the edge of the frame and bounds the usable image radius.",
            format!(
                "from the sweep alone, a static point has mu = 0 at the centre, growing linearly with the image radius to {} at the frame corner (r = {} px); mu = 1 would be reached at r = {} px, so moving objects near the corner have only {} of the speed budget left. The simulator's mu map gives the static backdrop mu_max = {}.",
                fmt_num(edge_mu),
                fmt_num(rc),
                fmt_num(r_one),
                fmt_num(1.0 - edge_mu),
                fmt_num(back_mu)
            ),
            edge_mu > 0.0 && mm.windows(2).all(|w| w[1] >= w[0]),
        ),
        Claim {
            paper: "Several objects moving differently in one frame are deblurred at once with a single kernel.".into(),
            ours: format!(
                "object mu_max: {}. One static IPSF: SSIM {} (observed) to {} (Wiener) and {} (default); PSNR {} to {} and {} dB. Rule: confirmed if the default result reaches SSIM 0.9.",
                scene
                    .objects
                    .iter()
                    .zip(&stats)
                    .map(|(o, s)| format!("{} {}", o.name, fmt_num(s.0)))
                    .collect::<Vec<_>>()
                    .join(", "),
                fmt_num(tr.observed_score.ssim),
                fmt_num(tr.scores[0].ssim),
                fmt_num(tr.scores[1].ssim),
                fmt_num(tr.observed_score.psnr_db),
                fmt_num(tr.scores[0].psnr_db),
                fmt_num(tr.scores[1].psnr_db)
            ),
            verdict: if tr.scores[1].ssim >= 0.9 {
                Verdict::Confirmed
            } else if tr.scores[1].ssim > tr.observed_score.ssim {
                Verdict::Partly
            } else {
                Verdict::NotConfirmed
            },
        },
    ];
    Ok(Section {
        id: "fig11".into(),
        title: "Fig. 11 analogue: perspective lens, several objects, mu map".into(),
        text: vec![format!(
            "A thin lens of f = 60 mm with the paper's 10 mm aperture and 11 mm camera sweep, focused at u_f = {} mm, the distance where its blur speed equals the telecentric lens's (u (u - f) = f1^2), so R = {:.2} px as in the other figures. Four objects: a disc of characters moving right at 0.4 s_b (2 mm in front), a chart card rotating about its centre with corner speed 0.5 s_b, a dead-leaves disc moving up at 0.3 s_b (2 mm behind) and a static dead-leaves backdrop (4 mm behind). The mu map includes the sweep's radial image motion. fig11_mu_map.npy holds the map.",
            fmt_num(u_f),
            s_b / 2.0
        )],
        images: vec![
            ("fig11_perspective_sheet.png".into(), "Sharp, observed, mu map, deblurred images and the kernel".into()),
            ("fig11_radial_mu.png".into(), "mu of a static point from the sweep's radial motion against the image radius (from fig11_radial_mu.csv)".into()),
        ],
        csv: vec![("fig11_objects.csv".into(), to), ("fig11_scores.csv".into(), ts), ("fig11_radial_mu.csv".into(), back)],
        claims,
    })
}
