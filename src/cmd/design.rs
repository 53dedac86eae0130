//! `ipsf design`: the design quantities of a camera file, the paper's design
//! condition `mu <= 1` turned into numbers (see `ipsf::optics::design`).

use std::path::PathBuf;

use anyhow::Context;
use ipsf::optics::{Camera, Capture, Design, DesignQuery, DesignReport, Lens, design, mu_map};

/// Arguments of `ipsf design`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Camera description (TOML: [lens], [sensor], [capture]).
    #[arg(value_name = "CAMERA.toml")]
    pub camera: PathBuf,
    /// Image speed the objects must be allowed, px/s on the sensor: gives
    /// mu for it and the sweep speed it needs. By default, 0.
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub max_speed_px_per_s: Option<f64>,
    /// Depth to evaluate, mm (object distance at mid-exposure). By default,
    /// the depth in focus at mid-exposure.
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub depth_mm: Option<f64>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write the mu map over the frame (f64 .npy, height x width).
    #[arg(long, value_name = "OUT.npy")]
    pub mu_map: Option<PathBuf>,
}

/// Runs `ipsf design`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(v) = args.max_speed_px_per_s
        && !(v.is_finite() && v >= 0.0)
    {
        crate::usage!("--max-speed-px-per-s must be a non-negative speed in px/s, got {v}");
    }
    if let Some(d) = args.depth_mm
        && !(d.is_finite() && d > 0.0)
    {
        crate::usage!("--depth-mm must be a positive distance in mm, got {d}");
    }
    if let Some(out) = &args.mu_map
        && out.extension().and_then(|e| e.to_str()) != Some("npy")
    {
        crate::usage!("--mu-map must name a .npy file, got {}", out.display());
    }
    let camera = Camera::from_file(&args.camera)?;
    let query = DesignQuery {
        object_speed_px_per_s: args.max_speed_px_per_s,
        depth_mm: args.depth_mm,
    };
    let d = design(&camera, &query)?;

    if let Some(out) = &args.mu_map {
        let Some(map) = mu_map(&camera, d.object_speed_px_per_s, d.depth_mm) else {
            crate::usage!(
                "--mu-map: {} has no focus sweep (capture.mode = \"{}\"), so mu is not defined",
                args.camera.display(),
                d.capture
            );
        };
        ipsf::core::io::write_npy_f64(out, map.view())
            .with_context(|| format!("writing the mu map {}", out.display()))?;
    }

    if args.json {
        let mut value = serde_json::to_value(DesignReport::new(&args.camera, &camera, &d))?;
        let obj = value
            .as_object_mut()
            .expect("DesignReport serializes to an object");
        if let Some(out) = &args.mu_map {
            obj.insert(
                "mu_map_file".into(),
                serde_json::Value::String(out.display().to_string()),
            );
        }
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        print!("{}", table(&args.camera.display().to_string(), &camera, &d));
        if let Some(out) = &args.mu_map {
            println!("\nmu map written to {}", out.display());
        }
    }
    Ok(())
}

/// A number with five significant digits, plain or in scientific notation
/// when very large or small.
fn num(x: f64) -> String {
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-3..6).contains(&mag) {
        return format!("{x:.4e}");
    }
    let decimals = (4 - mag).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn opt(x: Option<f64>) -> String {
    x.map_or_else(|| "-".into(), num)
}

/// The human-readable report: sections of `quantity  value  unit` rows with
/// the columns aligned.
fn table(path: &str, camera: &Camera, d: &Design) -> String {
    let mut rows: Vec<(String, String, &str)> = Vec::new();
    let section = |rows: &mut Vec<(String, String, &str)>, title: &str| {
        rows.push((String::new(), String::new(), ""));
        rows.push((format!("[{title}]"), String::new(), ""));
    };
    if !camera.conversions().is_empty() {
        section(&mut rows, "from the datasheet fields");
        for c in camera.conversions() {
            rows.push((
                c.field.to_string(),
                format!("{}  ({})", num(c.value), c.from),
                "",
            ));
        }
    }
    section(&mut rows, "camera");
    match camera.lens() {
        Lens::Telecentric(l) => {
            rows.push(("lens".into(), "telecentric".into(), ""));
            rows.push(("f1".into(), num(l.f1_mm), "mm"));
            rows.push(("f2".into(), num(l.f2_mm), "mm"));
        }
        Lens::Thin(l) => {
            rows.push(("lens".into(), "thin (perspective)".into(), ""));
            rows.push(("focal length".into(), num(l.focal_length_mm), "mm"));
        }
    }
    rows.push(("aperture a".into(), num(camera.lens().aperture_mm()), "mm"));
    rows.push(("pixel pitch".into(), num(d.pixel_pitch_mm), "mm"));
    rows.push((
        "sensor".into(),
        format!("{} x {}", d.width_px, d.height_px),
        "px",
    ));
    rows.push((
        "sensor distance p (t = 0)".into(),
        num(d.sensor_distance_mm),
        "mm",
    ));
    rows.push(("focus (t = 0)".into(), num(d.focus_mm), "mm"));
    rows.push(("exposure T".into(), num(d.exposure_s), "s"));
    rows.push(("capture".into(), d.capture.to_string(), ""));
    match camera.capture() {
        Capture::FocusSweep { .. } => {
            rows.push(("sweep".into(), d.sweep.unwrap_or("-").to_string(), ""));
            rows.push(("sweep speed".into(), opt(d.sweep_speed_mm_per_s), "mm/s"));
            rows.push(("sweep distance".into(), opt(d.sweep_distance_mm), "mm"));
        }
        Capture::Levin { max_speed_px_per_s } => {
            rows.push(("Levin max speed".into(), num(*max_speed_px_per_s), "px/s"));
        }
        Capture::Static => {}
    }

    section(&mut rows, &format!("blur at depth {} mm", num(d.depth_mm)));
    rows.push((
        "magnification (t = 0)".into(),
        num(d.magnification),
        "mm/mm",
    ));
    rows.push(("blur speed s_b".into(), num(d.s_b_px_per_s), "px/s"));
    rows.push((
        "blur speed s_b (sensor)".into(),
        num(d.s_b_mm_per_s),
        "mm/s",
    ));
    rows.push(("kernel radius R = s_b T / 2".into(), num(d.radius_px), "px"));
    rows.push((
        "blur radius at t = 0".into(),
        num(d.blur_radius_t0_px),
        "px",
    ));
    rows.push((
        "focus time t_f".into(),
        d.focus_time_s
            .map_or_else(|| "not in focus during the exposure".into(), num),
        if d.focus_time_s.is_some() { "s" } else { "" },
    ));
    rows.push(("focus offset t_f / (T/2)".into(), opt(d.focus_offset), ""));
    rows.push((
        "depths in focus during exposure".into(),
        format!(
            "{} .. {}",
            num(d.focus_near_mm),
            opt(d.focus_far_mm.or(Some(f64::INFINITY)))
        ),
        "mm",
    ));
    rows.push((
        "static depth of field (0.5 px)".into(),
        format!(
            "{} .. {}",
            num(d.dof_near_mm),
            opt(d.dof_far_mm.or(Some(f64::INFINITY)))
        ),
        "mm",
    ));

    if d.s_b_px_per_s == 0.0 {
        // No focus sweep: the speed condition does not apply.
        section(&mut rows, "motion");
        let note = match d.levin_max_speed_px_per_s {
            Some(v) => format!(
                "Levin's parabola tracks horizontal image speeds up to {} px/s; mu does not apply",
                num(v)
            ),
            None => "no sweep: any image motion blurs by its own path; mu does not apply".into(),
        };
        rows.push(("note".into(), note, ""));
        return render(path, rows);
    }
    section(&mut rows, "speed limits (mu = s_m / s_b <= 1)");
    rows.push((
        "max image speed, centre".into(),
        num(d.max_object_speed_px_per_s),
        "px/s",
    ));
    rows.push((
        format!("max object speed at {} mm", num(d.depth_mm)),
        num(d.max_object_speed_mm_per_s),
        "mm/s",
    ));
    rows.push((
        "max image speed, whole frame".into(),
        num(d.max_object_speed_full_frame_px_per_s),
        "px/s",
    ));
    rows.push((
        "object speed V".into(),
        num(d.object_speed_px_per_s),
        "px/s",
    ));
    rows.push(("mu at the centre".into(), opt(d.mu_centre), ""));
    rows.push(("mu_max over frame and exposure".into(), opt(d.mu_max), ""));
    if d.required_sweep_speed_mm_per_s.is_some() {
        rows.push((
            "sweep speed for mu = 1 (centre)".into(),
            opt(d.required_sweep_speed_mm_per_s),
            "mm/s",
        ));
        rows.push((
            "sweep distance for mu = 1".into(),
            opt(d.required_sweep_distance_mm),
            "mm",
        ));
    }
    if let Some(p) = &d.perspective {
        section(&mut rows, "perspective lens: radial motion of the sweep");
        rows.push((
            "radial speed per px of radius".into(),
            num(p.radial_speed_per_px_per_s),
            "1/s",
        ));
        rows.push(("frame corner radius".into(), num(p.corner_radius_px), "px"));
        rows.push((
            "mu at the corner, sweep alone".into(),
            num(p.mu_sweep_corner),
            "",
        ));
        rows.push((
            "largest radius with mu <= 1".into(),
            num(p.max_image_radius_px),
            "px",
        ));
        if d.required_sweep_speed_mm_per_s.is_some() {
            rows.push((
                "sweep speed for mu <= 1, frame".into(),
                p.required_sweep_speed_full_frame_mm_per_s
                    .map_or_else(|| "none suffices".into(), num),
                if p.required_sweep_speed_full_frame_mm_per_s.is_some() {
                    "mm/s"
                } else {
                    ""
                },
            ));
        }
        rows.push((
            "mu map min / mean / max".into(),
            format!(
                "{} / {} / {}",
                num(p.mu_map.min),
                num(p.mu_map.mean),
                num(p.mu_map.max)
            ),
            "",
        ));
        rows.push((
            "pixels with mu <= 1".into(),
            num(100.0 * p.mu_map.fraction_admissible),
            "%",
        ));
    }

    render(path, rows)
}

/// Lays out `(quantity, value, unit)` rows; rows without a value are
/// section headers or blank lines.
fn render(path: &str, rows: Vec<(String, String, &str)>) -> String {
    // Numbers are right-aligned in one column; text values start where the
    // numbers' column starts.
    let is_number = |v: &str| v.parse::<f64>().is_ok() || v == "inf";
    let w0 = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
    let w1 = rows
        .iter()
        .filter(|r| is_number(&r.1))
        .map(|r| r.1.chars().count())
        .max()
        .unwrap_or(0);
    let mut out = format!("ipsf design: {path}\n");
    for (name, value, unit) in rows {
        let line = if value.is_empty() {
            name
        } else if is_number(&value) {
            format!("  {name:<w0$}  {value:>w1$}  {unit}")
        } else {
            format!("  {name:<w0$}  {value}  {unit}")
        };
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn numbers_have_five_significant_digits() {
        assert_eq!(num(45.833_333), "45.833");
        assert_eq!(num(0.916_666_7), "0.91667");
        assert_eq!(num(60.0), "60");
        assert_eq!(num(11.0), "11");
        assert_eq!(num(123_456.0), "123456");
        assert_eq!(num(1.5e6), "1.5000e6");
        assert_eq!(num(0.000_12), "1.2000e-4");
        assert_eq!(num(-2.5), "-2.5");
        assert_eq!(num(f64::INFINITY), "inf");
    }
}
