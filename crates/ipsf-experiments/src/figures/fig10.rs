//! Fig. 10 analogue: a tilted target, deeper than the depth of field,
//! moving horizontally, vertically or rotating, captured by a fixed camera,
//! Levin's camera and the focus sweep.
//!
//! Files: `fig10_tilted.csv` (`motion,camera,method,psnr,ssim`; camera
//! `fixed`, `levin` or `sweep`; method `none` for the capture as it is,
//! `wiener` or `default`), `fig10_tilted.png` (from the CSV),
//! `fig10_tilted_sheet.png`.

use rayon::prelude::*;

use ipsf_core::Result;
use ipsf_optics::config::CaptureMode;
use ipsf_sim::{Depth, TextureSource};

use crate::ctx::Ctx;
use crate::pipeline::{METHODS, Trial, trial};
use crate::plot::{Chart, Kind, Series, write_png};
use crate::report::{Claim, Section, Verdict, fmt_num};
use crate::scenes::{motion, single_object};
use crate::setup::{FOCUS_MM, TRAVEL_MM};
use crate::sheet::{Sheet, Tile, write_sheet};
use crate::table::Table;

/// Depth span of the tilted target across the frame width, mm (the sweep
/// covers `TRAVEL_MM` = 11 mm).
pub const DEPTH_SPAN_MM: f64 = 8.0;

/// The motions and their speed ratios (corner speed for the rotation).
pub const MOTIONS: [(&str, f64); 3] = [("horizontal", 0.5), ("vertical", 0.5), ("rotation", 0.8)];

/// Runs the figure.
///
/// # Errors
/// From the simulator, the deblurring, or file output.
pub fn run(ctx: &Ctx) -> Result<Section> {
    let s = &ctx.settings;
    let n = s.image_px();
    let s_b = 2.0 * s.sweep_radius_px()?;
    let cams = [
        ("fixed", s.camera(CaptureMode::Static, None)?),
        ("levin", s.camera(CaptureMode::Levin, Some(s_b))?),
        ("sweep", s.camera(CaptureMode::FocusSweep, None)?),
    ];
    let depth = Depth::Plane {
        center_mm: FOCUS_MM,
        gradient_mm_per_px: [DEPTH_SPAN_MM / (n as f64 - 1.0), 0.0],
    };
    let dof = cams[0].1.depth_of_field_mm(1.0);
    ctx.announce((MOTIONS.len() * cams.len()) as u64);
    let jobs: Vec<(usize, usize)> = (0..MOTIONS.len())
        .flat_map(|m| (0..cams.len()).map(move |c| (m, c)))
        .collect();
    let trials: Vec<Trial> = jobs
        .par_iter()
        .map(|&(m, c)| {
            let (name, mu) = MOTIONS[m];
            let scene = single_object(
                s,
                TextureSource::Chart,
                depth.clone(),
                motion(name, mu, s_b, n),
            );
            let t = trial(&scene, &cams[c].1)?;
            ctx.tick();
            Ok(t)
        })
        .collect::<Result<_>>()?;
    let get = |m: usize, c: usize| &trials[m * cams.len() + c];

    let mut t = Table::new(&["motion", "camera", "method", "psnr", "ssim"]);
    for (m, (name, _)) in MOTIONS.iter().enumerate() {
        for (c, (cam, _)) in cams.iter().enumerate() {
            let tr = get(m, c);
            t.push(vec![
                (*name).into(),
                (*cam).into(),
                "none".into(),
                tr.observed_score.psnr_db.into(),
                tr.observed_score.ssim.into(),
            ]);
            if *cam != "fixed" {
                for (k, (_, method)) in METHODS.iter().enumerate() {
                    t.push(vec![
                        (*name).into(),
                        (*cam).into(),
                        (*method).into(),
                        tr.scores[k].psnr_db.into(),
                        tr.scores[k].ssim.into(),
                    ]);
                }
            }
        }
    }
    t.write(&ctx.path("fig10_tilted.csv"))?;

    let back = Table::read(&ctx.path("fig10_tilted.csv"))?;
    let lookup = |motion: &str, cam: &str, method: &str| -> Result<(f64, f64)> {
        let r = back
            .filter("motion", motion)?
            .filter("camera", cam)?
            .filter("method", method)?;
        Ok((r.numbers("psnr")?[0], r.numbers("ssim")?[0]))
    };
    let variants = [
        ("fixed", "none", "fixed camera"),
        ("levin", "default", "Levin, default"),
        ("sweep", "wiener", "sweep, Wiener"),
        ("sweep", "default", "sweep, default"),
    ];
    let mut charts = Vec::new();
    for (metric, unit) in [(0usize, "PSNR (dB)"), (1, "SSIM")] {
        let mut c = Chart::new(&format!("{unit}, tilted target"), "motion", unit);
        for (vi, (cam, method, label)) in variants.iter().enumerate() {
            let pts: Vec<(f64, f64)> = MOTIONS
                .iter()
                .enumerate()
                .map(|(m, (name, _))| {
                    let v = lookup(name, cam, method)?;
                    Ok((
                        m as f64 - 0.3 + 0.2 * vi as f64,
                        if metric == 0 { v.0 } else { v.1 },
                    ))
                })
                .collect::<Result<_>>()?;
            c.series.push(Series::new(label, Kind::Bars(0.18), vi, pts));
        }
        c.x_names = Some(MOTIONS.iter().map(|(n, _)| n.to_string()).collect());
        c.x_range = Some((-0.6, MOTIONS.len() as f64 - 0.4));
        if metric == 1 {
            c.y_range = Some((0.0, 1.15));
        }
        charts.push(c);
    }
    write_png(&ctx.path("fig10_tilted.png"), &charts, 2, 600, 400)?;

    let mut rows = Vec::new();
    for m in 0..MOTIONS.len() {
        let (f, l, w) = (get(m, 0), get(m, 1), get(m, 2));
        let sc = |t: &Trial, k: usize| {
            format!("{:.1} dB / {:.3}", t.scores[k].psnr_db, t.scores[k].ssim)
        };
        rows.push(vec![
            Tile::image(
                format!(
                    "fixed {:.1} dB / {:.3}",
                    f.observed_score.psnr_db, f.observed_score.ssim
                ),
                &f.capture.observed,
            ),
            Tile::image("Levin observed", &l.capture.observed),
            Tile::image(format!("Levin default {}", sc(l, 1)), &l.deblurred[1]),
            Tile::image("sweep observed", &w.capture.observed),
            Tile::image(format!("sweep Wiener {}", sc(w, 0)), &w.deblurred[0]),
            Tile::image(format!("sweep default {}", sc(w, 1)), &w.deblurred[1]),
        ]);
    }
    rows.push(vec![Tile::image(
        "sharp (ground truth)",
        &get(0, 2).capture.sharp,
    )]);
    let mut labels: Vec<String> = MOTIONS.iter().map(|(n, _)| n.to_string()).collect();
    labels.push(String::new());
    write_sheet(
        &ctx.path("fig10_tilted_sheet.png"),
        &Sheet {
            title: format!(
                "Tilted chart, {DEPTH_SPAN_MM} mm deep: fixed camera, Levin's camera, focus sweep"
            ),
            row_labels: labels,
            rows,
            tile_px: s.tile_px(),
        },
    )?;

    let mut beats = 0;
    let mut detail = Vec::new();
    for (name, _) in MOTIONS {
        let sw = lookup(name, "sweep", "default")?;
        let fx = lookup(name, "fixed", "none")?;
        let lv = lookup(name, "levin", "default")?;
        if sw.0 > fx.0 && sw.0 > lv.0 && sw.1 > fx.1 && sw.1 > lv.1 {
            beats += 1;
        }
        detail.push(format!(
            "{name}: sweep {} dB / {}, Levin {} dB / {}, fixed {} dB / {}",
            fmt_num(sw.0),
            fmt_num(sw.1),
            fmt_num(lv.0),
            fmt_num(lv.1),
            fmt_num(fx.0),
            fmt_num(fx.1)
        ));
    }
    let claims = vec![Claim {
        paper: "For a target deeper than the depth of field that moves horizontally, vertically or rotates, the focus sweep recovers a sharp image with one kernel, where a fixed camera leaves defocus and motion blur and Levin's camera leaves defocus and non-horizontal motion blur.".into(),
        ours: format!("default method: {}. The sweep wins on PSNR and SSIM in {beats} of 3 motions.", detail.join("; ")),
        verdict: match beats {
            3 => Verdict::Confirmed,
            0 => Verdict::NotConfirmed,
            _ => Verdict::Partly,
        },
    }];
    Ok(Section {
        id: "fig10".into(),
        title: "Fig. 10 analogue: tilted target, three motions, three cameras".into(),
        text: vec![format!(
            "The resolution chart (with a Siemens star) is tilted so that its depth runs over {DEPTH_SPAN_MM} mm across the frame, from {} to {} mm; the fixed camera's depth of field (blur radius <= 1 px) is only {:.2} to {:.2} mm, and the sweep covers {TRAVEL_MM} mm. Horizontal and vertical motion at mu = 0.5, rotation about the frame centre with corner speed mu = 0.8 (in units of the sweep's s_b = {s_b:.2} px/s). Levin's camera tracks horizontal speeds up to s_b and is focused at the centre depth; the fixed camera is shown as captured.",
            fmt_num(FOCUS_MM - DEPTH_SPAN_MM / 2.0),
            fmt_num(FOCUS_MM + DEPTH_SPAN_MM / 2.0),
            dof.0,
            dof.1
        )],
        images: vec![
            (
                "fig10_tilted.png".into(),
                "PSNR and SSIM per motion and camera (from fig10_tilted.csv)".into(),
            ),
            (
                "fig10_tilted_sheet.png".into(),
                "Captures and deblurred images of the tilted chart".into(),
            ),
        ],
        csv: vec![("fig10_tilted.csv".into(), back)],
        claims,
    })
}
