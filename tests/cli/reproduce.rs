//! `ipsf reproduce` at the test size (`--quick`, 96 x 96 px): every output
//! exists, the CSV files have the contract's names and columns, and the
//! paper's qualitative claims hold in the numbers.

use std::collections::HashMap;
use std::path::Path;

use assert_cmd::Command;

/// Reads a CSV file into its header and rows of cells.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("header row")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

/// Column `name` of a CSV file as numbers.
fn column(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<f64> {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    rows.iter().map(|r| r[i].parse().expect("number")).collect()
}

/// Rows keyed by their first cell, as `column -> value` maps.
fn by_first(header: &[String], rows: &[Vec<String>]) -> HashMap<String, HashMap<String, f64>> {
    rows.iter()
        .map(|r| {
            let m = header
                .iter()
                .zip(r)
                .skip(1)
                .filter_map(|(h, v)| v.parse().ok().map(|x| (h.clone(), x)))
                .collect();
            (r[0].clone(), m)
        })
        .collect()
}

#[test]
fn reproduce_quick_writes_the_contracted_files_and_the_claims_hold() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rep");
    Command::cargo_bin("ipsf")
        .unwrap()
        .args(["reproduce", "--quick", "--out"])
        .arg(&out)
        .assert()
        .success();

    for f in [
        "report.html",
        "fig2_ipsf_change.csv",
        "fig2_ipsf_change.png",
        "fig2_ipsf_sheet.png",
        "fig3_xt_slice.csv",
        "fig3_xt_slice.png",
        "fig6_motions.csv",
        "fig6_motions_default.csv",
        "fig6_levin_aligned.csv",
        "fig6_motions.png",
        "fig5_motions_sheet.png",
        "fig8_mu_sweep.csv",
        "fig8_mu_sweep_default.csv",
        "fig8_known_motion.csv",
        "fig8_mu_sweep.png",
        "fig7_mu_sheet.png",
        "fig10_tilted.csv",
        "fig10_tilted_sheet.png",
        "fig11_objects.csv",
        "fig11_mu_map.npy",
        "fig11_perspective_sheet.png",
        "noise_sweep.csv",
        "noise_sweep.png",
    ] {
        let p = out.join(f);
        assert!(
            p.is_file() && std::fs::metadata(&p).unwrap().len() > 0,
            "missing {f}"
        );
    }
    // No temporary files are left behind by the atomic writes.
    for e in std::fs::read_dir(&out).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(!name.starts_with('.'), "leftover temporary file {name}");
    }

    // Fig. 2: exact header, mu from 0 to 2, no change at mu = 0, growth after.
    let (h, r) = read_csv(&out.join("fig2_ipsf_change.csv"));
    assert_eq!(h, ["mu", "change", "anisotropy"]);
    let mu = column(&h, &r, "mu");
    let change = column(&h, &r, "change");
    assert_eq!((mu[0], *mu.last().unwrap()), (0.0, 2.0));
    assert_eq!(change[0], 0.0);
    assert!(
        change.windows(2).all(|w| w[1] > w[0]),
        "change grows with mu: {change:?}"
    );

    // Figs. 5-6: exact header and motions.
    for f in ["fig6_motions.csv", "fig6_motions_default.csv"] {
        let (h, r) = read_csv(&out.join(f));
        assert_eq!(
            h,
            [
                "motion",
                "mu_max",
                "psnr_levin",
                "psnr_sweep",
                "ssim_levin",
                "ssim_sweep"
            ],
            "{f}"
        );
        let motions: Vec<&str> = r.iter().map(|row| row[0].as_str()).collect();
        assert_eq!(
            motions,
            [
                "static",
                "horizontal",
                "vertical",
                "diagonal",
                "rotation",
                "zoom"
            ],
            "{f}"
        );
        let m = by_first(&h, &r);
        // mu_max near the paper's values.
        for (name, paper) in [
            ("static", 0.0),
            ("horizontal", 0.45),
            ("vertical", 0.46),
            ("diagonal", 0.65),
            ("rotation", 0.98),
            ("zoom", 0.86),
        ] {
            let got = m[name]["mu_max"];
            assert!(
                (got - paper).abs() < 0.03,
                "{f}: {name} mu_max {got} vs the paper's {paper}"
            );
        }
        // The sweep beats Levin where Levin's horizontal parabola cannot track.
        for name in ["vertical", "diagonal", "rotation", "zoom"] {
            let row = &m[name];
            assert!(
                row["psnr_sweep"] > row["psnr_levin"] + 3.0,
                "{f}: {name} {row:?}"
            );
            assert!(row["ssim_sweep"] > row["ssim_levin"], "{f}: {name} {row:?}");
        }
    }
    // Levin does well on horizontal motion compared with the motions it
    // cannot track, once its displacement is removed.
    let (h, r) = read_csv(&out.join("fig6_levin_aligned.csv"));
    assert_eq!(
        h,
        [
            "motion",
            "method",
            "psnr_levin",
            "psnr_levin_aligned",
            "ssim_levin_aligned",
            "shift_x_px",
            "shift_y_px"
        ]
    );
    let wiener: Vec<Vec<String>> = r.into_iter().filter(|row| row[1] == "wiener").collect();
    let ssim = column(&h, &wiener, "ssim_levin_aligned");
    let psnr = column(&h, &wiener, "psnr_levin_aligned");
    let (hz, vt, dg) = (1, 2, 3);
    assert!(
        ssim[hz] > ssim[vt] && ssim[hz] > ssim[dg],
        "Levin aligned SSIM {ssim:?}"
    );
    assert!(
        psnr[hz] > psnr[vt] && psnr[hz] > psnr[dg],
        "Levin aligned PSNR {psnr:?}"
    );
    // The displacement of Levin's horizontal result is along x only.
    let sy = column(&h, &wiener, "shift_y_px");
    assert_eq!(sy[hz], 0.0);

    // Fig. 8, known motion: the static-kernel column is the default method's
    // sweep curve (the same captures, the same deblurring); at mu = 0 the
    // true kernel is the static kernel (same PSNR); with motion it gains.
    {
        let (h, r) = read_csv(&out.join("fig8_known_motion.csv"));
        assert_eq!(h, ["mu", "psnr_static_kernel", "psnr_true_kernel"]);
        let (hd, rd) = read_csv(&out.join("fig8_mu_sweep_default.csv"));
        assert_eq!(
            column(&h, &r, "psnr_static_kernel"),
            column(&hd, &rd, "psnr")
        );
        let mu = column(&h, &r, "mu");
        let (ps, pt) = (
            column(&h, &r, "psnr_static_kernel"),
            column(&h, &r, "psnr_true_kernel"),
        );
        let at = |v: &[f64], m: f64| v[mu.iter().position(|&x| (x - m).abs() < 1e-9).unwrap()];
        assert!((at(&pt, 0.0) - at(&ps, 0.0)).abs() < 1e-9, "{ps:?} {pt:?}");
        for m in [0.5, 1.0] {
            assert!(at(&pt, m) > at(&ps, m) + 0.5, "mu {m}: {ps:?} {pt:?}");
        }
    }

    // Fig. 8: exact header, mu from 0 to 2; SSIM falls around mu = 1.
    for f in ["fig8_mu_sweep.csv", "fig8_mu_sweep_default.csv"] {
        let (h, r) = read_csv(&out.join(f));
        assert_eq!(h, ["mu", "psnr", "ssim"], "{f}");
        let mu = column(&h, &r, "mu");
        let ssim = column(&h, &r, "ssim");
        assert_eq!((mu[0], *mu.last().unwrap()), (0.0, 2.0), "{f}");
        let at = |m: f64| ssim[mu.iter().position(|&x| (x - m).abs() < 1e-9).unwrap()];
        // High and flat at small mu, low at large mu, most of the loss after 1.
        assert!(at(0.0) > 0.95 && at(0.5) > 0.95, "{f}: {ssim:?}");
        assert!(at(2.0) < at(1.0) - 0.1, "{f}: {ssim:?}");
        assert!(at(0.0) - at(1.0) < at(1.0) - at(2.0), "{f}: {ssim:?}");
        // The steepest decline lies between mu = 0.5 and 1.5.
        let (k, _) = mu
            .windows(2)
            .zip(ssim.windows(2))
            .map(|(m, s)| (0.5 * (m[0] + m[1]), s[0] - s[1]))
            .fold((f64::NAN, f64::MIN), |b, c| if c.1 > b.1 { c } else { b });
        assert!(
            (0.5..=1.5).contains(&k),
            "{f}: steepest SSIM decline at mu = {k}"
        );
    }

    // The report links every CSV, relatively.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    for f in [
        "fig2_ipsf_change.csv",
        "fig6_motions.csv",
        "fig8_mu_sweep.csv",
        "fig10_tilted.csv",
        "noise_sweep.csv",
    ] {
        assert!(
            html.contains(&format!("href=\"{f}\"")),
            "report does not link {f}"
        );
    }
    assert!(
        !html.contains("src=\"/") && !html.contains("href=\"/"),
        "absolute link in the report"
    );
}

#[test]
fn reproduce_refuses_an_output_path_that_is_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("taken");
    std::fs::write(&file, b"x").unwrap();
    Command::cargo_bin("ipsf")
        .unwrap()
        .args(["reproduce", "--quick", "--out"])
        .arg(&file)
        .assert()
        .code(1)
        .stderr(predicates::str::contains("taken"));
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
}
