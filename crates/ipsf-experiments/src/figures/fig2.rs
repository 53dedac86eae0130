//! Fig. 2 analogue: how much the IPSF of a moving point differs from the
//! static one, and how anisotropic it is, against the speed ratio mu.
//!
//! Files: `fig2_ipsf_change.csv` (`mu,change,anisotropy`, motion at 0
//! degrees), `fig2_ipsf_angles.csv` (`mu,angle_deg,change,anisotropy,elongation`
//! for the kernels of the sheet), `fig2_ipsf_change.png`, `fig2_ipsf_sheet.png`.

use ndarray::Array2;

use ipsf_core::Result;
use ipsf_psf::Sizing;
use ipsf_psf::ipsf::{LinearMotion, ipsf_analytic};

use crate::ctx::Ctx;
use crate::measures::{anisotropy, elongation, pad_to, relative_l1};
use crate::plot::{Chart, Kind, Series, write_png};
use crate::report::{Claim, Section, Verdict, fmt_num};
use crate::sheet::{Sheet, Tile, write_sheet};
use crate::table::Table;

/// Largest relative L1 change we call "nearly the same": 1/8 of the
/// kernel's mass moved.
pub const NEARLY: f64 = 0.25;

/// The closed-form pixel-integrated IPSF, whole support, in focus at
/// mid-exposure.
pub fn ipsf(radius_px: f64, mu: f64, angle_deg: f64) -> Result<Array2<f64>> {
    let m = LinearMotion {
        radius_px,
        mu,
        angle_deg,
        focus_offset: 0.0,
    };
    Ok(ipsf_analytic(&m, &Sizing::auto())?.kernel)
}

/// The speed ratios `0, step, ..., 2`.
pub fn mu_grid(step: f64) -> Vec<f64> {
    let n = (2.0 / step).round() as usize;
    (0..=n).map(|i| i as f64 * 2.0 / n as f64).collect()
}

/// Runs the figure.
///
/// # Errors
/// From the kernel computation or file output.
pub fn run(ctx: &Ctx) -> Result<Section> {
    let s = &ctx.settings;
    let radius = s.sweep_radius_px()?;
    let mus = mu_grid(s.mu_step());
    let sheet_mus = [0.0, 0.5, 1.0, 1.5, 2.0];
    let angles = [0.0, 45.0, 90.0];
    ctx.announce((mus.len() + sheet_mus.len() * angles.len()) as u64);
    let k0 = ipsf(radius, 0.0, 0.0)?;

    // Raw data first.
    let mut t = Table::new(&["mu", "change", "anisotropy"]);
    for &mu in &mus {
        let k = ipsf(radius, mu, 0.0)?;
        t.push(vec![
            mu.into(),
            relative_l1(&k, &k0).into(),
            anisotropy(&k).into(),
        ]);
        ctx.tick();
    }
    t.write(&ctx.path("fig2_ipsf_change.csv"))?;

    let mut ta = Table::new(&["mu", "angle_deg", "change", "anisotropy", "elongation"]);
    let mut kernels = Vec::new();
    for &mu in &sheet_mus {
        let mut row = Vec::new();
        for &a in &angles {
            let k = ipsf(radius, mu, a)?;
            ta.push(vec![
                mu.into(),
                a.into(),
                relative_l1(&k, &k0).into(),
                anisotropy(&k).into(),
                elongation(&k).into(),
            ]);
            row.push(k);
            ctx.tick();
        }
        kernels.push(row);
    }
    ta.write(&ctx.path("fig2_ipsf_angles.csv"))?;

    // The plot reads only the CSV.
    let back = Table::read(&ctx.path("fig2_ipsf_change.csv"))?;
    let (x, change, aniso) = (
        back.numbers("mu")?,
        back.numbers("change")?,
        back.numbers("anisotropy")?,
    );
    let mut c1 = Chart::new(
        "IPSF change vs static (relative L1)",
        "speed ratio mu",
        "sum |k_mu - k_0|",
    );
    c1.series
        .push(Series::xy("change", Kind::LinePoints, 0, &x, &change));
    c1.series.push(Series::new(
        "mu = 1",
        Kind::Line,
        1,
        vec![(1.0, 0.0), (1.0, 2.0)],
    ));
    c1.y_range = Some((0.0, change.iter().fold(0.1f64, |m, &v| m.max(v)) * 1.1));
    let mut c2 = Chart::new(
        "IPSF anisotropy (second moments)",
        "speed ratio mu",
        "1 - lambda_min / lambda_max",
    );
    c2.series
        .push(Series::xy("anisotropy", Kind::LinePoints, 2, &x, &aniso));
    c2.series.push(Series::new(
        "mu = 1",
        Kind::Line,
        1,
        vec![(1.0, 0.0), (1.0, 1.0)],
    ));
    c2.y_range = Some((0.0, 1.0));
    write_png(&ctx.path("fig2_ipsf_change.png"), &[c1, c2], 2, 560, 400)?;

    // Sheet of kernels, all padded to the largest size so scales agree.
    let n = kernels
        .iter()
        .flatten()
        .map(|k| k.nrows())
        .max()
        .unwrap_or(1);
    let rows: Vec<Vec<Tile>> = kernels
        .iter()
        .zip(&sheet_mus)
        .map(|(row, mu)| {
            row.iter()
                .zip(&angles)
                .map(|(k, a)| Tile::kernel(format!("mu {mu}, angle {a}"), &pad_to(k, n)))
                .collect()
        })
        .collect();
    write_sheet(
        &ctx.path("fig2_ipsf_sheet.png"),
        &Sheet {
            title: format!("IPSF, R = {radius:.2} px, display sqrt(k / max k)"),
            row_labels: sheet_mus.iter().map(|m| format!("mu = {m}")).collect(),
            rows,
            tile_px: 160,
        },
    )?;

    let at = |mu: f64| {
        x.iter()
            .position(|&m| (m - mu).abs() < 1e-9)
            .map(|i| (change[i], aniso[i]))
            .unwrap_or((f64::NAN, f64::NAN))
    };
    let (c05, a05) = at(0.5);
    let (c1v, a1) = at(1.0);
    let (c2v, a2) = at(2.0);
    let elong1 = ta
        .filter("mu", "1")?
        .numbers("elongation")?
        .first()
        .copied()
        .unwrap_or(f64::NAN);
    // The largest mu whose change stays within NEARLY (linear interpolation).
    let nearly_mu = x
        .windows(2)
        .zip(change.windows(2))
        .find(|(_, c)| c[0] <= NEARLY && c[1] > NEARLY)
        .map(|(m, c)| m[0] + (NEARLY - c[0]) / (c[1] - c[0]) * (m[1] - m[0]))
        .unwrap_or(f64::NAN);
    let same_verdict = if c1v <= NEARLY {
        Verdict::Confirmed
    } else if c05 <= NEARLY {
        Verdict::Partly
    } else {
        Verdict::NotConfirmed
    };
    let claims = vec![
        Claim {
            paper: "For mu <= 1 the IPSF of a moving point stays nearly the same as that of a static point.".into(),
            ours: format!(
                "relative L1 change {} at mu = 0.5, {} at mu = 1, {} at mu = 2 (a change c moves a fraction c/2 of the kernel's mass). Taking c <= {NEARLY} as 'nearly the same', that holds up to mu = {}, not up to mu = 1; the change grows smoothly, with no threshold at mu = 1 in the kernel itself (the threshold appears in the deblurred images, Fig. 8).",
                fmt_num(c05),
                fmt_num(c1v),
                fmt_num(c2v),
                fmt_num(nearly_mu)
            ),
            verdict: same_verdict,
        },
        Claim::check(
            "Below mu = 1 the IPSF is nearly isotropic: it gets only slightly elongated along the motion.",
            format!(
                "second-moment anisotropy 1 - lambda_min/lambda_max = {} at mu = 0.5, {} at mu = 1, {} at mu = 2; elongation sqrt(lambda_max/lambda_min) = {} at mu = 1. The continuum moments give lambda_max/lambda_min = 1 + 4 mu^2 (the discs' centres move by mu s_b t), i.e. 0.8 at mu = 1. The core of the kernel stays round (see the sheet), but its spread is not: rule, confirmed if the anisotropy at mu = 1 is below 0.2.",
                fmt_num(a05),
                fmt_num(a1),
                fmt_num(a2),
                fmt_num(elong1)
            ),
            a1 < 0.2,
        ),
    ];
    Ok(Section {
        id: "fig2".into(),
        title: "Fig. 2: IPSF change and anisotropy against mu".into(),
        text: vec![
            format!(
                "Closed-form pixel-integrated IPSF (the paper's Eq. 12-15) with R = {radius:.3} px, in focus at mid-exposure, motion at 0 degrees, mu from 0 to 2 in steps of {}. Change: the relative L1 difference sum |k_mu - k_0| / sum |k_0| between the moving and the static kernel, both centred on the point's position at its focus time. Anisotropy: 1 - lambda_min / lambda_max of the kernel's second central moment matrix (0 isotropic, 1 a line). fig2_ipsf_angles.csv adds the angles of the sheet and the elongation sqrt(lambda_max / lambda_min).",
                s.mu_step()
            ),
            "Where the anisotropy disagrees with the paper's wording, note what it measures: the peak of the IPSF (the 1/r core near the focus time) stays round, but the weak tail made of the large early and late discs is shifted along the motion, and second moments weigh that tail heavily. The sheet shows both: a round core and an elongated skirt.".into(),
        ],
        images: vec![
            ("fig2_ipsf_change.png".into(), "Change and anisotropy of the IPSF against mu (from fig2_ipsf_change.csv)".into()),
            ("fig2_ipsf_sheet.png".into(), "IPSFs at several mu (rows) and motion angles (columns), shown as sqrt(k / max k)".into()),
        ],
        csv: vec![("fig2_ipsf_change.csv".into(), back), ("fig2_ipsf_angles.csv".into(), ta)],
        claims,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Second moments of the IPSF in closed form: the disc at time `t` (weight
    /// `dt`, `t` uniform on `[-1/2, 1/2]`) has its centre at `mu s_b t` along x
    /// and variance `(s_b t)^2 / 4` per axis, so with `s_b = 2R` and
    /// `E[t^2] = 1/12`: `var_x = (mu^2 + 1/4) R^2 / 3`, `var_y = R^2 / 12`.
    /// Pixel integration convolves with the unit box, adding `1/12` to each;
    /// sampling that at integer points is exact only for band-limited
    /// densities, and the IPSF's `1/r` core and disc edges leave about 0.3 %
    /// (measured 0.24 % at mu = 0, R = 6.5), hence the 0.5 % tolerance.
    #[test]
    fn ipsf_second_moments_match_the_closed_form() {
        let r = 6.5;
        for mu in [0.0, 0.5, 1.0, 1.7] {
            let k = ipsf(r, mu, 0.0).unwrap();
            let c = crate::measures::second_moments(&k);
            let vx = (mu * mu + 0.25) * r * r / 3.0 + 1.0 / 12.0;
            let vy = r * r / 12.0 + 1.0 / 12.0;
            assert!(
                (c[0][0] - vx).abs() < 5e-3 * vx,
                "mu {mu}: var_x {} vs {vx}",
                c[0][0]
            );
            assert!(
                (c[1][1] - vy).abs() < 5e-3 * vy,
                "mu {mu}: var_y {} vs {vy}",
                c[1][1]
            );
            assert!(c[0][1].abs() < 1e-9);
        }
    }

    #[test]
    fn mu_grid_spans_zero_to_two() {
        let g = mu_grid(0.25);
        assert_eq!(g.len(), 9);
        assert_eq!((g[0], g[8]), (0.0, 2.0));
    }
}
