//! What a calibration reports to the user (`ipsf calibrate --json`, the
//! Python package's `ipsf.calibrate`), and the shot in linear light as both
//! front ends prepare it: one home for each.

use ipsf_core::{Image, Plane, Transfer};
use serde::Serialize;

use crate::Calibration;

/// The best-fitting model IPSF of a calibration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelReport {
    /// Blur radius `R`, px.
    pub radius_px: f64,
    /// `|focus offset|` (a static point's kernel fixes only its size).
    pub focus_offset: f64,
    /// Centre `(x, y)` of the model relative to the kernel's centre, px.
    pub centre_px: [f64; 2],
}

/// The calibration report, field for field as `ipsf calibrate --json`
/// prints it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CalibrationReport {
    /// Kernel side, px.
    pub kernel_size: usize,
    /// How the shot was decoded.
    pub transfer: String,
    /// The best-fitting model IPSF.
    pub model: ModelReport,
    /// L1 distance of the kernel from the model.
    pub l1_from_model: f64,
    /// The kernel's mass outside the model's support.
    pub mass_outside_model: f64,
    /// RMS of the fit's residual (white minus black = 1).
    pub residual_rms: f64,
    /// Fraction of the frame the target covers.
    pub coverage: f64,
    /// Sensor pixels per target cell.
    pub px_per_cell: f64,
    /// Normalised correlation of the registered target with the shot.
    pub match_score: f64,
    /// Blocks of the block-wise alignment.
    pub alignment_blocks: usize,
    /// Fiducial centres in the shot, px.
    pub fiducials_px: Vec<[f64; 2]>,
    /// The final homography (target cells to shot pixels), row-major.
    pub homography: [f64; 9],
    /// Equations of the kernel fit.
    pub equations: usize,
    /// Saturated shot pixels left out.
    pub saturated_px: usize,
    /// Iterations of the kernel fit.
    pub iterations: usize,
    /// The kernel's mass on the array's edge.
    pub edge_mass: f64,
}

impl CalibrationReport {
    /// The report of `c`, a kernel of side `size` from a shot decoded with
    /// `transfer`.
    pub fn new(c: &Calibration, size: usize, transfer: Transfer) -> Self {
        let r = &c.registration;
        let m = &c.model;
        CalibrationReport {
            kernel_size: size,
            transfer: transfer.to_string(),
            model: ModelReport {
                radius_px: m.radius_px,
                focus_offset: m.focus_offset,
                centre_px: [m.centre_px.0, m.centre_px.1],
            },
            l1_from_model: m.l1,
            mass_outside_model: m.mass_outside,
            residual_rms: c.residual_rms,
            coverage: r.coverage,
            px_per_cell: r.px_per_cell,
            match_score: r.match_score,
            alignment_blocks: r.blocks,
            fiducials_px: c.fiducials.centres_px.iter().map(|p| [p.0, p.1]).collect(),
            homography: r.homography.0,
            equations: c.equations,
            saturated_px: c.saturated,
            iterations: c.iterations,
            edge_mass: c.edge_mass,
        }
    }
}

/// A shot in linear light as one plane: decoded with `transfer`; a colour
/// shot becomes the mean of its channels (one kernel for the camera), and a
/// pixel saturated (at 1) in any channel stays saturated.
pub fn linear_shot(mut image: Image, transfer: Transfer) -> Plane {
    transfer.decode_image(&mut image);
    let planes = image.into_planes();
    if planes.len() == 1 {
        return planes.into_iter().next().expect("one plane");
    }
    let n = planes.len() as f32;
    let mut sum = planes[0].clone();
    for p in &planes[1..] {
        sum += p;
    }
    let mut out = sum.mapv(|v| v / n);
    for p in &planes {
        for (o, &v) in out.iter_mut().zip(p.iter()) {
            if v >= 1.0 {
                *o = 1.0;
            }
        }
    }
    out
}
