//! Figs. 3-4 analogue: the x-t slice through a moving point's focus sweep
//! for mu = 0.8 and mu = 1.4.
//!
//! With time `t` in `[-1/2, 1/2]` (T = 1) and `s_b = 2 R`, the point is at
//! `m(t) = mu s_b t` along its motion and is imaged as a disc of radius
//! `s_b |t|` about `m(t)`: in the x-t plane the discs fill a sheared double
//! cone. The kernel centre (the point's position at its focus time, x = 0)
//! lies inside the disc at time `t` iff `|mu s_b t| <= s_b |t|`, i.e. iff
//! `mu <= 1`; then every disc covers the centre and the time integral keeps
//! its `1/r` peak there.
//!
//! Files: `fig3_xt_slice.csv`
//! (`mu,t,trajectory_px,disc_left_px,disc_right_px,centre_inside`),
//! `fig3_profiles.csv` (`mu,x_px,ipsf,static`: the kernel row through the
//! centre along the motion), `fig3_xt_slice.png`.

use ipsf_core::Result;

use crate::ctx::Ctx;
use crate::figures::fig2::ipsf;
use crate::measures::pad_to;
use crate::plot::{Chart, Kind, Series, write_png};
use crate::report::{Claim, Section, fmt_num};
use crate::table::Table;

/// The speed ratios of the paper's Figs. 3 and 4.
pub const MUS: [f64; 2] = [0.8, 1.4];

/// Runs the figure.
///
/// # Errors
/// From the kernel computation or file output.
pub fn run(ctx: &Ctx) -> Result<Section> {
    let s = &ctx.settings;
    let radius = s.sweep_radius_px()?;
    let s_b = 2.0 * radius; // px per exposure, T = 1
    let nt = s.xt_samples();
    ctx.announce(MUS.len() as u64);

    let mut xt = Table::new(&[
        "mu",
        "t",
        "trajectory_px",
        "disc_left_px",
        "disc_right_px",
        "centre_inside",
    ]);
    for &mu in &MUS {
        for i in 0..nt {
            let t = -0.5 + i as f64 / (nt - 1) as f64;
            let m = mu * s_b * t;
            let r = s_b * t.abs();
            let inside = if m.abs() <= r { 1.0 } else { 0.0 };
            xt.push(vec![
                mu.into(),
                t.into(),
                m.into(),
                (m - r).into(),
                (m + r).into(),
                inside.into(),
            ]);
        }
    }
    xt.write(&ctx.path("fig3_xt_slice.csv"))?;

    let k0 = ipsf(radius, 0.0, 0.0)?;
    let kernels: Vec<_> = MUS
        .iter()
        .map(|&mu| ipsf(radius, mu, 0.0))
        .collect::<Result<_>>()?;
    let n = kernels
        .iter()
        .map(|k| k.nrows())
        .max()
        .unwrap_or(1)
        .max(k0.nrows());
    let k0p = pad_to(&k0, n);
    let c = n / 2;
    let mut prof = Table::new(&["mu", "x_px", "ipsf", "static"]);
    for (k, &mu) in kernels.iter().zip(&MUS) {
        let kp = pad_to(k, n);
        for j in 0..n {
            prof.push(vec![
                mu.into(),
                (j as f64 - c as f64).into(),
                kp[[c, j]].into(),
                k0p[[c, j]].into(),
            ]);
        }
        ctx.tick();
    }
    prof.write(&ctx.path("fig3_profiles.csv"))?;

    // Plots from the CSV files only.
    let xt_back = Table::read(&ctx.path("fig3_xt_slice.csv"))?;
    let prof_back = Table::read(&ctx.path("fig3_profiles.csv"))?;
    let mut charts = Vec::new();
    let mut inside_frac = Vec::new();
    let mut peak_ratio = Vec::new();
    for &mu in &MUS {
        let key = format!("{mu}");
        let rows = xt_back.filter("mu", &key)?;
        let (t, m, l, r, ins) = (
            rows.numbers("t")?,
            rows.numbers("trajectory_px")?,
            rows.numbers("disc_left_px")?,
            rows.numbers("disc_right_px")?,
            rows.numbers("centre_inside")?,
        );
        // Fraction of the exposure (t != 0) during which the centre is covered.
        let (cov, tot) = t
            .iter()
            .zip(&ins)
            .filter(|(t, _)| t.abs() > 1e-12)
            .fold((0.0, 0.0), |(c, n), (_, &v)| (c + v, n + 1.0));
        inside_frac.push(cov / tot);
        let mut cone: Vec<(f64, f64)> = l.iter().copied().zip(t.iter().copied()).collect();
        cone.extend(r.iter().copied().zip(t.iter().copied()).rev());
        let mut ch = Chart::new(
            &format!("x-t slice, mu = {mu}"),
            "x along the motion (px)",
            "time t (exposure = 1)",
        );
        ch.series
            .push(Series::new("pill-box discs", Kind::Polygon, 0, cone));
        ch.series
            .push(Series::xy("point trajectory m(t)", Kind::Line, 1, &m, &t));
        ch.series.push(Series::new(
            "kernel centre x = 0",
            Kind::Line,
            2,
            vec![(0.0, -0.5), (0.0, 0.5)],
        ));
        ch.x_range = Some((
            -(1.0 + MUS[1]) * radius * 1.05,
            (1.0 + MUS[1]) * radius * 1.05,
        ));
        ch.y_range = Some((-0.55, 0.62));
        ch.legend = plotters::chart::SeriesLabelPosition::LowerRight;
        charts.push(ch);

        let pr = prof_back.filter("mu", &key)?;
        let (x, k, k0v) = (
            pr.numbers("x_px")?,
            pr.numbers("ipsf")?,
            pr.numbers("static")?,
        );
        let ci = x.iter().position(|&v| v == 0.0).unwrap_or(0);
        peak_ratio.push(k[ci] / k0v[ci]);
        let mut pc = Chart::new(
            &format!("kernel row through the centre, mu = {mu}"),
            "x along the motion (px)",
            "kernel value",
        );
        pc.series.push(Series::xy(
            &format!("IPSF, mu = {mu}"),
            Kind::LinePoints,
            1,
            &x,
            &k,
        ));
        pc.series
            .push(Series::xy("static IPSF", Kind::Line, 0, &x, &k0v));
        charts.push(pc);
    }
    // Arrange as x-t slices on top, profiles below.
    let charts = vec![
        charts[0].clone(),
        charts[2].clone(),
        charts[1].clone(),
        charts[3].clone(),
    ];
    write_png(&ctx.path("fig3_xt_slice.png"), &charts, 2, 560, 420)?;

    let claims = vec![
        Claim::check(
            "For mu = 0.8 (below 1) the point's focus-time position stays inside the pill box at every instant; for mu = 1.4 it leaves it.",
            format!(
                "fraction of the exposure during which the disc covers the kernel centre: {} for mu = 0.8, {} for mu = 1.4",
                fmt_num(inside_frac[0]),
                fmt_num(inside_frac[1])
            ),
            inside_frac[0] > 0.999 && inside_frac[1] < 0.001,
        ),
        Claim::check(
            "As long as the centre stays inside the cone, the IPSF keeps the sharp peak of the static IPSF; once it leaves, the peak is lost.",
            format!(
                "centre pixel of the IPSF relative to the static one: {} for mu = 0.8, {} for mu = 1.4 (rule: confirmed if above 0.5 and below 0.5 respectively)",
                fmt_num(peak_ratio[0]),
                fmt_num(peak_ratio[1])
            ),
            peak_ratio[0] > 0.5 && peak_ratio[1] < 0.5,
        ),
    ];
    Ok(Section {
        id: "fig34".into(),
        title: "Figs. 3-4: x-t slices for mu = 0.8 and 1.4".into(),
        text: vec![format!(
            "A point moving along x at mu s_b, imaged by a sweep with R = {radius:.3} px (s_b = 2R per exposure), in focus at mid-exposure. The shaded region is the x-t slice of the pill boxes (disc of radius s_b |t| about the point's position m(t)); the red line is m(t), the green line the kernel centre. Below: the kernel row through the centre along the motion, against the static IPSF."
        )],
        images: vec![(
            "fig3_xt_slice.png".into(),
            "x-t slices (top) and kernel profiles (bottom) for mu = 0.8 and 1.4 (from fig3_xt_slice.csv and fig3_profiles.csv)".into(),
        )],
        csv: vec![("fig3_xt_slice.csv".into(), xt_back), ("fig3_profiles.csv".into(), prof_back)],
        claims,
    })
}
