//! Figs. 5-6 analogue: six motions (static, horizontal, vertical, diagonal,
//! rotation, zoom) of the printed-characters target, captured with Levin's
//! parabolic camera and with the focus sweep, each deblurred with the one
//! kernel of its method.
//!
//! Files: `fig6_motions.csv` (Wiener) and `fig6_motions_default.csv` (the
//! default method), both `motion,mu_max,psnr_levin,psnr_sweep,ssim_levin,ssim_sweep`;
//! `fig6_levin_aligned.csv`
//! (`motion,method,psnr_levin,psnr_levin_aligned,ssim_levin_aligned,shift_x_px,shift_y_px`);
//! `fig6_motions.png` (from the CSVs), `fig5_motions_sheet.png`.

use rayon::prelude::*;

use ipsf_core::Result;
use ipsf_optics::config::CaptureMode;

use crate::ctx::Ctx;
use crate::pipeline::{METHODS, Trial, best_shift, trial};
use crate::plot::{Chart, Kind, Series, write_png};
use crate::report::{Claim, Section, Verdict, fmt_num};
use crate::scenes::{SIX_MOTIONS, characters, motion};
use crate::sheet::{Sheet, Tile, write_sheet};
use crate::table::Table;

/// Columns of `fig6_motions.csv` (fixed in docs/CONVENTIONS.md).
pub const COLUMNS: [&str; 6] = [
    "motion",
    "mu_max",
    "psnr_levin",
    "psnr_sweep",
    "ssim_levin",
    "ssim_sweep",
];

/// CSV file of each method.
pub const FILES: [&str; 2] = ["fig6_motions.csv", "fig6_motions_default.csv"];

/// Runs the figure.
///
/// # Errors
/// From the simulator, the deblurring, or file output.
pub fn run(ctx: &Ctx) -> Result<Section> {
    let s = &ctx.settings;
    let n = s.image_px();
    let sweep_cam = s.camera(CaptureMode::FocusSweep, None)?;
    let s_b = 2.0 * s.sweep_radius_px()?; // px per exposure (T = 1)
    // Levin's camera tracks the same speed range as the sweep's mu <= 1.
    let levin_cam = s.camera(CaptureMode::Levin, Some(s_b))?;
    ctx.announce(SIX_MOTIONS.len() as u64);
    let results: Vec<(Trial, Trial)> = SIX_MOTIONS
        .par_iter()
        .map(|&(name, mu)| {
            let scene = characters(s, motion(name, mu, s_b, n));
            let r = (trial(&scene, &levin_cam)?, trial(&scene, &sweep_cam)?);
            ctx.tick();
            Ok(r)
        })
        .collect::<Result<_>>()?;

    let max_shift = (s_b / 2.0).ceil() as usize;
    let mut aligned = Table::new(&[
        "motion",
        "method",
        "psnr_levin",
        "psnr_levin_aligned",
        "ssim_levin_aligned",
        "shift_x_px",
        "shift_y_px",
    ]);
    for (mi, (_, method)) in METHODS.iter().enumerate() {
        let mut t = Table::new(&COLUMNS);
        for ((name, _), (lev, sw)) in SIX_MOTIONS.iter().zip(&results) {
            t.push(vec![
                (*name).into(),
                sw.mu_max().into(),
                lev.scores[mi].psnr_db.into(),
                sw.scores[mi].psnr_db.into(),
                lev.scores[mi].ssim.into(),
                sw.scores[mi].ssim.into(),
            ]);
            let ((dx, dy), c) = best_shift(
                &lev.capture.sharp,
                &lev.deblurred[mi],
                max_shift,
                lev.crop_px,
            )?;
            aligned.push(vec![
                (*name).into(),
                (*method).into(),
                lev.scores[mi].psnr_db.into(),
                c.psnr_db.into(),
                c.ssim.into(),
                (dx as f64).into(),
                (dy as f64).into(),
            ]);
        }
        t.write(&ctx.path(FILES[mi]))?;
    }
    aligned.write(&ctx.path("fig6_levin_aligned.csv"))?;

    // Plots from the CSV files.
    let tables: Vec<Table> = FILES
        .iter()
        .map(|f| Table::read(&ctx.path(f)))
        .collect::<Result<_>>()?;
    let mut charts = Vec::new();
    for (t, label) in tables.iter().zip(["Wiener", "default method"]) {
        let names = t.words("motion")?;
        let xs: Vec<f64> = (0..names.len()).map(|i| i as f64).collect();
        for (metric, unit) in [("psnr", "PSNR (dB)"), ("ssim", "SSIM")] {
            let lev = t.numbers(&format!("{metric}_levin"))?;
            let sw = t.numbers(&format!("{metric}_sweep"))?;
            let mut c = Chart::new(&format!("{unit}, {label}"), "motion", unit);
            let xl: Vec<f64> = xs.iter().map(|x| x - 0.2).collect();
            let xr: Vec<f64> = xs.iter().map(|x| x + 0.2).collect();
            c.series
                .push(Series::xy("Levin", Kind::Bars(0.38), 1, &xl, &lev));
            c.series
                .push(Series::xy("focus sweep", Kind::Bars(0.38), 0, &xr, &sw));
            c.x_names = Some(names.clone());
            c.x_range = Some((-0.6, names.len() as f64 - 0.4));
            if metric == "ssim" {
                c.y_range = Some((0.0, 1.25));
            } else {
                let hi = lev.iter().chain(&sw).fold(0.0f64, |m, &v| m.max(v));
                c.y_range = Some((0.0, hi * 1.15));
            }
            charts.push(c);
        }
    }
    write_png(&ctx.path("fig6_motions.png"), &charts, 2, 620, 380)?;

    // Image sheet: kernels and sharp image, then one row per motion.
    let (lev0, sw0) = &results[0];
    let mut rows = vec![vec![
        Tile::image("sharp (ground truth)", &sw0.capture.sharp),
        Tile::kernel("sweep kernel (static IPSF)", &sw0.capture.kernel),
        Tile::kernel("Levin kernel (zero speed)", &lev0.capture.kernel),
    ]];
    for (lev, sw) in &results {
        let cap = |t: &Trial, i: usize| {
            format!("{:.1} dB / {:.3}", t.scores[i].psnr_db, t.scores[i].ssim)
        };
        rows.push(vec![
            Tile::image(
                format!("sweep observed, mu_max {:.2}", sw.mu_max()),
                &sw.capture.observed,
            ),
            Tile::image(format!("sweep Wiener {}", cap(sw, 0)), &sw.deblurred[0]),
            Tile::image(format!("sweep default {}", cap(sw, 1)), &sw.deblurred[1]),
            Tile::image("Levin observed", &lev.capture.observed),
            Tile::image(format!("Levin Wiener {}", cap(lev, 0)), &lev.deblurred[0]),
            Tile::image(format!("Levin default {}", cap(lev, 1)), &lev.deblurred[1]),
        ]);
    }
    let mut labels = vec!["".to_string()];
    labels.extend(SIX_MOTIONS.iter().map(|(n, _)| n.to_string()));
    write_sheet(
        &ctx.path("fig5_motions_sheet.png"),
        &Sheet {
            title: "Six motions: focus sweep and Levin's camera, each deblurred with its one kernel (PSNR / SSIM)".into(),
            row_labels: labels,
            rows,
            tile_px: s.tile_px(),
        },
    )?;

    let claims = claims(&tables[0], &tables[1], &aligned)?;
    let paper_mu: Vec<String> = SIX_MOTIONS
        .iter()
        .map(|(n, m)| format!("{n} {m}"))
        .collect();
    let ours_mu: Vec<String> = results
        .iter()
        .zip(&SIX_MOTIONS)
        .map(|((_, sw), (n, _))| format!("{n} {}", fmt_num(sw.mu_max())))
        .collect();
    Ok(Section {
        id: "fig56".into(),
        title: "Figs. 5-6: six motions, Levin's camera against the focus sweep".into(),
        text: vec![
            format!(
                "The printed-characters target ({n} x {n} px, at the focus distance) moves in six ways during a 1 s exposure. The focus sweep moves the camera 11 mm (R = {:.2} px, s_b = {:.2} px/s); Levin's camera moves sideways on a parabola tracking horizontal speeds up to s_b = {:.2} px/s, the same speed range as the sweep's mu <= 1, and is focused on the target. Each capture is deblurred with its method's single kernel, whatever the motion.",
                s_b / 2.0,
                s_b,
                s_b
            ),
            format!(
                "Motion magnitudes are chosen so that the sweep's mu_max (computed by the simulator over every pixel and instant) matches the paper's: paper {}; ours {}. Translations at mu s_b; rotation about the frame centre with the corner speed mu s_b; zoom about the centre with exp(k t) scaling, k r_c exp(k/2) = mu s_b.",
                paper_mu.join(", "),
                ours_mu.join(", ")
            ),
            "Levin's deblurred image of a moving object is displaced: the parabolic kernel is centred for a static point, and an object moving at speed v is blurred by the same kernel shifted by about v^2 / (4 a). fig6_levin_aligned.csv gives Levin's scores both as they are and after the best integer shift, so the blur and the displacement can be told apart.".into(),
        ],
        images: vec![
            ("fig6_motions.png".into(), "PSNR and SSIM per motion, Levin against the focus sweep, for both deblurring methods (from fig6_motions.csv and fig6_motions_default.csv)".into()),
            ("fig5_motions_sheet.png".into(), "Kernels, captures and deblurred images for each motion".into()),
        ],
        csv: vec![
            (FILES[0].into(), tables[0].clone()),
            (FILES[1].into(), tables[1].clone()),
            ("fig6_levin_aligned.csv".into(), aligned),
        ],
        claims,
    })
}

fn claims(wiener: &Table, default: &Table, aligned: &Table) -> Result<Vec<Claim>> {
    let mut out = Vec::new();
    let names = wiener.words("motion")?;
    let idx = |n: &str| names.iter().position(|m| m == n).expect("six motions");
    for (t, label) in [(wiener, "Wiener"), (default, "default method")] {
        let (pl, ps, sl, ss) = (
            t.numbers("psnr_levin")?,
            t.numbers("psnr_sweep")?,
            t.numbers("ssim_levin")?,
            t.numbers("ssim_sweep")?,
        );
        let hard = ["vertical", "diagonal", "rotation", "zoom"];
        let wins = hard
            .iter()
            .filter(|m| ps[idx(m)] > pl[idx(m)] && ss[idx(m)] > sl[idx(m)])
            .count();
        let detail: Vec<String> = hard
            .iter()
            .map(|m| {
                format!(
                    "{m}: sweep {} dB / {} vs Levin {} dB / {}",
                    fmt_num(ps[idx(m)]),
                    fmt_num(ss[idx(m)]),
                    fmt_num(pl[idx(m)]),
                    fmt_num(sl[idx(m)])
                )
            })
            .collect();
        out.push(Claim {
            paper: "The focus sweep outperforms Levin's camera for vertical, diagonal, rotating and zooming motion, which Levin's horizontal parabola cannot track.".into(),
            ours: format!("{label}: the sweep wins on PSNR and SSIM in {wins} of 4 cases; {}.", detail.join("; ")),
            verdict: match wins {
                4 => Verdict::Confirmed,
                0 => Verdict::NotConfirmed,
                _ => Verdict::Partly,
            },
        });
        let range = |v: &[f64]| {
            let lo = v.iter().fold(f64::MAX, |m, &x| m.min(x));
            let hi = v.iter().fold(f64::MIN, |m, &x| m.max(x));
            (lo, hi)
        };
        let ((plo, phi), (slo, shi)) = (range(&ps), range(&ss));
        out.push(Claim {
            paper: "The focus sweep gives nearly the same quality for every motion with mu <= 1, static included (near 2D motion invariance).".into(),
            ours: format!(
                "{label}: the sweep's PSNR ranges over {} dB across the six motions ({} to {} dB), its SSIM over {} ({} to {}); the loss follows mu_max (see Fig. 8). Rule: confirmed if the PSNR range is within 3 dB, partly if only the SSIM range is within 0.05.",
                fmt_num(phi - plo),
                fmt_num(plo),
                fmt_num(phi),
                fmt_num(shi - slo),
                fmt_num(slo),
                fmt_num(shi)
            ),
            verdict: if phi - plo <= 3.0 {
                Verdict::Confirmed
            } else if shi - slo <= 0.05 {
                Verdict::Partly
            } else {
                Verdict::NotConfirmed
            },
        });
    }
    // Levin on horizontal motion, as measured and after alignment.
    let (pl, ps) = (wiener.numbers("psnr_levin")?, wiener.numbers("psnr_sweep")?);
    let (h, st) = (idx("horizontal"), idx("static"));
    let al = aligned.filter("method", "wiener")?;
    let al_names = al.words("motion")?;
    let ai = al_names
        .iter()
        .position(|m| m == "horizontal")
        .expect("horizontal row");
    let (pa, dx) = (
        al.numbers("psnr_levin_aligned")?[ai],
        al.numbers("shift_x_px")?[ai],
    );
    let sa = al.numbers("ssim_levin_aligned")?;
    let pos = |m: &str| al_names.iter().position(|n| n == m).expect("six motions");
    let (sh, sv, sd) = (sa[ai], sa[pos("vertical")], sa[pos("diagonal")]);
    let raw_ok = pl[h] >= ps[h] - 1.0;
    let aligned_ok = pa >= ps[h] - 1.0;
    out.push(Claim {
        paper: "Levin's camera does well on horizontal motion, the motion it is designed for.".into(),
        ours: format!(
            "Wiener: Levin {} dB on horizontal motion as captured (static: {} dB), {} dB after the best shift of {} px; the sweep {} dB. Once aligned, Levin's SSIM on horizontal motion, {}, is {} its SSIM on vertical ({}) and diagonal ({}) motion, but far from its static result: the parabolic kernel of a moving point is the static one shifted only over part of the exposure, and its extra tail is not removed. Rule: Levin does well if within 1 dB of the sweep or better.",
            fmt_num(pl[h]),
            fmt_num(pl[st]),
            fmt_num(pa),
            fmt_num(dx),
            fmt_num(ps[h]),
            fmt_num(sh),
            if sh > sv && sh > sd { "above" } else { "not above" },
            fmt_num(sv),
            fmt_num(sd)
        ),
        verdict: match (raw_ok, aligned_ok) {
            (true, _) => Verdict::Confirmed,
            (false, true) => Verdict::Partly,
            _ => Verdict::NotConfirmed,
        },
    });
    Ok(out)
}
