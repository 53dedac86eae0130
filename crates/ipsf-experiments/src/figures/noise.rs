//! Beyond the paper: deblurred quality against the noise level, for both
//! methods.
//!
//! One noise-free focus-sweep capture of the printed-characters target
//! moving diagonally at mu = 0.5 is re-noised at each sigma (the
//! simulator's noise model, the run's seed) and deblurred with the static
//! IPSF, the noise sigma known.
//!
//! Files: `noise_sweep.csv`
//! (`sigma,psnr_wiener,psnr_default,ssim_wiener,ssim_default,psnr_observed`),
//! `noise_sweep.png` (from the CSV).

use rayon::prelude::*;

use ipsf_core::Result;
use ipsf_optics::config::CaptureMode;
use ipsf_sim::{Noise, apply_noise, simulate};

use crate::ctx::Ctx;
use crate::pipeline::{Trial, trial_of};
use crate::plot::{Chart, Kind, Series, write_png};
use crate::report::{Claim, Section, fmt_num};
use crate::scenes::{NOISE_SEED, characters, motion};
use crate::table::Table;

/// Noise levels on the `[0, 1]` scale.
pub const SIGMAS: [f64; 8] = [0.0002, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05];

/// Speed ratio of the target's motion.
pub const MU: f64 = 0.5;

/// Runs the figure.
///
/// # Errors
/// From the simulator, the deblurring, or file output.
pub fn run(ctx: &Ctx) -> Result<Section> {
    let s = &ctx.settings;
    let n = s.image_px();
    let cam = s.camera(CaptureMode::FocusSweep, None)?;
    let s_b = 2.0 * s.sweep_radius_px()?;
    let mut scene = characters(s, motion("diagonal", MU, s_b, n));
    scene.noise = Noise::default();
    let clean = simulate(&scene, &cam)?;
    ctx.announce(SIGMAS.len() as u64);
    let trials: Vec<Trial> = SIGMAS
        .par_iter()
        .map(|&sigma| {
            let mut c = clean.clone();
            c.observed = apply_noise(
                &c.clean,
                &Noise {
                    sigma,
                    ..Noise::default()
                },
                NOISE_SEED,
            );
            let t = trial_of(c, sigma)?;
            ctx.tick();
            Ok(t)
        })
        .collect::<Result<_>>()?;
    let mut t = Table::new(&[
        "sigma",
        "psnr_wiener",
        "psnr_default",
        "ssim_wiener",
        "ssim_default",
        "psnr_observed",
    ]);
    for (&sigma, tr) in SIGMAS.iter().zip(&trials) {
        t.push(vec![
            sigma.into(),
            tr.scores[0].psnr_db.into(),
            tr.scores[1].psnr_db.into(),
            tr.scores[0].ssim.into(),
            tr.scores[1].ssim.into(),
            tr.observed_score.psnr_db.into(),
        ]);
    }
    t.write(&ctx.path("noise_sweep.csv"))?;

    let back = Table::read(&ctx.path("noise_sweep.csv"))?;
    let lx: Vec<f64> = back.numbers("sigma")?.iter().map(|v| v.log10()).collect();
    let mut cp = Chart::new(
        "PSNR against noise (mu = 0.5, diagonal)",
        "log10 sigma",
        "PSNR (dB)",
    );
    cp.series.push(Series::xy(
        "Wiener",
        Kind::LinePoints,
        0,
        &lx,
        &back.numbers("psnr_wiener")?,
    ));
    cp.series.push(Series::xy(
        "default method",
        Kind::LinePoints,
        1,
        &lx,
        &back.numbers("psnr_default")?,
    ));
    cp.series.push(Series::xy(
        "observed (not deblurred)",
        Kind::Line,
        2,
        &lx,
        &back.numbers("psnr_observed")?,
    ));
    let mut cs = Chart::new("SSIM against noise", "log10 sigma", "SSIM");
    cs.series.push(Series::xy(
        "Wiener",
        Kind::LinePoints,
        0,
        &lx,
        &back.numbers("ssim_wiener")?,
    ));
    cs.series.push(Series::xy(
        "default method",
        Kind::LinePoints,
        1,
        &lx,
        &back.numbers("ssim_default")?,
    ));
    cs.y_range = Some((0.0, 1.0));
    cs.legend = plotters::chart::SeriesLabelPosition::LowerLeft;
    write_png(&ctx.path("noise_sweep.png"), &[cp, cs], 2, 560, 400)?;

    let (pw, pd) = (back.numbers("psnr_wiener")?, back.numbers("psnr_default")?);
    let wins = pw.iter().zip(&pd).filter(|(w, d)| d > w).count();
    let gains: Vec<String> = SIGMAS
        .iter()
        .zip(pw.iter().zip(&pd))
        .map(|(s, (w, d))| format!("{s}: {}", fmt_num(d - w)))
        .collect();
    let claims = vec![Claim::check(
        "(Ours, beyond the paper.) The regularised default method beats Wiener deconvolution on focus-sweep captures, the more so the noisier the capture.",
        format!(
            "default minus Wiener PSNR, dB, per sigma: {}; the default method wins at {wins} of {} noise levels. Rule: confirmed if it wins at every level.",
            gains.join(", "),
            SIGMAS.len()
        ),
        wins == SIGMAS.len(),
    )];
    Ok(Section {
        id: "noise".into(),
        title: "Beyond the paper: quality against noise".into(),
        text: vec![format!(
            "One noise-free sweep capture of the characters target moving diagonally at mu = {MU} ({n} x {n} px), re-noised with Gaussian noise of each sigma (on the [0, 1] scale, seed {NOISE_SEED}) and deblurred with the static IPSF, the sigma known to both methods. The run's default sigma is {}.",
            s.noise_sigma()
        )],
        images: vec![(
            "noise_sweep.png".into(),
            "PSNR and SSIM against the noise sigma (from noise_sweep.csv)".into(),
        )],
        csv: vec![("noise_sweep.csv".into(), back)],
        claims,
    })
}
