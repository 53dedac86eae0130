//! The scene model: objects with a region, a texture, a depth and a motion,
//! the noise of the capture and the renderer's settings, checked by
//! [`Scene::validate`].
//!
//! A [`Scene`] is built in code or read from a scene file
//! ([`crate::load_scene`]; the format is in the crate docs, "Scene files").
//!
//! # Coordinates
//!
//! Positions in a scene are *material coordinates*: pixels of the image of
//! the scene at `t = 0`, relative to the frame centre, x right, y down. A
//! texture, a mask or a depth map is centred on the frame centre with one
//! element per pixel. Depths are object distances at `t = 0`, mm.

use ipsf_core::{Error, Limits, Result};
use ipsf_optics::Camera;

use crate::texture::Texture;

/// What an object shows.
#[derive(Clone, Debug, PartialEq)]
pub enum TextureSource {
    /// A uniform grey level in `[0, 1]`.
    Constant(f32),
    /// Printed characters ([`crate::texture::characters`]).
    Characters {
        /// Height of a character, px.
        char_height_px: f64,
    },
    /// A resolution chart ([`crate::texture::chart`]).
    Chart,
    /// Dead leaves ([`crate::texture::dead_leaves`]).
    DeadLeaves {
        /// Smallest disc radius, px.
        radius_min_px: f64,
        /// Largest disc radius, px.
        radius_max_px: f64,
    },
    /// An image (grey), centred on the frame.
    Image(Texture),
}

/// Where an object is, in material coordinates (it moves with the object).
#[derive(Clone, Debug, PartialEq)]
pub enum Region {
    /// Everywhere.
    Frame,
    /// An axis-aligned rectangle.
    Rectangle {
        /// Centre, px.
        center_px: [f64; 2],
        /// Width and height, px.
        size_px: [f64; 2],
    },
    /// A disc.
    Disc {
        /// Centre, px.
        center_px: [f64; 2],
        /// Radius, px.
        radius_px: f64,
    },
    /// A coverage mask in `[0, 1]` (bilinear between elements, 0 outside),
    /// centred on the frame.
    Mask(Texture),
    /// A point light: all of the object's light comes from one point, with
    /// total flux (intensity x px^2) equal to the texture value there.
    Point {
        /// Position, px.
        center_px: [f64; 2],
    },
}

/// Depth of an object's points at `t = 0`, mm (attached to the material, so a
/// rotating tilted plane carries its tilt with it).
#[derive(Clone, Debug, PartialEq)]
pub enum Depth {
    /// The same everywhere.
    Constant {
        /// Depth, mm.
        depth_mm: f64,
    },
    /// A plane: `center_mm + gx x + gy y` at material `(x, y)`.
    Plane {
        /// Depth at the frame centre, mm.
        center_mm: f64,
        /// Gradient, mm per px along x and y.
        gradient_mm_per_px: [f64; 2],
    },
    /// A depth map in mm (bilinear between elements, mirror-extended),
    /// centred on the frame.
    Map(Texture),
}

impl Depth {
    /// Depth at material `(x, y)`, mm.
    #[inline]
    pub fn at(&self, x: f64, y: f64) -> f64 {
        match self {
            Depth::Constant { depth_mm } => *depth_mm,
            Depth::Plane {
                center_mm,
                gradient_mm_per_px: [gx, gy],
            } => center_mm + gx * x + gy * y,
            Depth::Map(t) => t.bilinear(x, y),
        }
    }

    /// Whether the depth is the same everywhere.
    pub fn is_uniform(&self) -> bool {
        matches!(self, Depth::Constant { .. })
    }
}

/// An object's motion during the exposure: the sum of a translation, a
/// rotation and a zoom, all zero by default.
///
/// A material point `p` (its position at `t = 0`) is at
///
/// ```text
/// q(t) = c_z + exp(k t) (c_r + R(w t) (p - c_r) - c_z) + v t
/// ```
///
/// that is: first rotated by `w t` counter-clockwise on screen about `c_r`
/// (`R(a) = [[cos a, sin a], [-sin a, cos a]]` with y down), then scaled by
/// `exp(k t)` about `c_z`, then shifted by `v t`, all in px; in the scene it
/// is then shifted by `velocity_mm_per_s t` and its depth changes by
/// `axial_mm_per_s t`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Motion {
    /// Translation on the sensor, px/s, `(x, y)` (y down).
    pub translation_px_per_s: [f64; 2],
    /// Translation in the scene, mm/s, `(x, y)` (y down as in the image).
    pub velocity_mm_per_s: [f64; 2],
    /// Rotation rate, degrees per second, counter-clockwise on screen.
    pub rotation_deg_per_s: f64,
    /// Centre of rotation, px.
    pub rotation_center_px: [f64; 2],
    /// Zoom rate `k`: the image scale is `exp(k t)`, 1/s.
    pub zoom_rate_per_s: f64,
    /// Centre of the zoom, px.
    pub zoom_center_px: [f64; 2],
    /// Motion along the optical axis, mm/s (positive: away from the camera).
    pub axial_mm_per_s: f64,
}

impl Motion {
    /// Whether nothing moves.
    pub fn is_static(&self) -> bool {
        *self
            == Motion {
                rotation_center_px: self.rotation_center_px,
                zoom_center_px: self.zoom_center_px,
                ..Motion::default()
            }
    }

    /// `q(t)` for material `p`, the in-plane motion in px (before the
    /// scene-space velocity).
    #[inline]
    pub fn forward_px(&self, p: [f64; 2], t_s: f64) -> [f64; 2] {
        let (s, c) = (self.rotation_deg_per_s.to_radians() * t_s).sin_cos();
        let [cx, cy] = self.rotation_center_px;
        let (dx, dy) = (p[0] - cx, p[1] - cy);
        // Counter-clockwise on screen with y down: (dx, dy) -> (c dx + s dy, -s dx + c dy).
        let (rx, ry) = (cx + c * dx + s * dy, cy - s * dx + c * dy);
        let k = (self.zoom_rate_per_s * t_s).exp();
        let [zx, zy] = self.zoom_center_px;
        let [vx, vy] = self.translation_px_per_s;
        [zx + k * (rx - zx) + vx * t_s, zy + k * (ry - zy) + vy * t_s]
    }

    /// The map of [`Motion::inverse_px`] at time `t_s` as an affine
    /// map `p = A q + b` (it is one: a translation, a scale and a rotation),
    /// so that its `exp` and `sin_cos` are evaluated once per instant, not
    /// once per point.
    pub fn inverse_affine(&self, t_s: f64) -> Affine {
        let [vx, vy] = self.translation_px_per_s;
        let k = (self.zoom_rate_per_s * t_s).exp();
        let [zx, zy] = self.zoom_center_px;
        let (s, c) = (self.rotation_deg_per_s.to_radians() * t_s).sin_cos();
        let [cx, cy] = self.rotation_center_px;
        // r = (q - v t - z) / k + z, d = r - c_r, p = c_r + R d with
        // R = [[c, -s], [s, c]].
        let (ox, oy) = (zx - (vx * t_s + zx) / k - cx, zy - (vy * t_s + zy) / k - cy);
        Affine {
            a: [[c / k, -s / k], [s / k, c / k]],
            b: [cx + c * ox - s * oy, cy + s * ox + c * oy],
        }
    }
}

/// An affine map of the plane, `p = a q + b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine {
    /// Linear part, row-major.
    pub a: [[f64; 2]; 2],
    /// Offset, px.
    pub b: [f64; 2],
}

impl Affine {
    /// `a q + b`.
    #[inline]
    pub fn apply(&self, q: [f64; 2]) -> [f64; 2] {
        [
            self.a[0][0] * q[0] + self.a[0][1] * q[1] + self.b[0],
            self.a[1][0] * q[0] + self.a[1][1] * q[1] + self.b[1],
        ]
    }
}

impl Motion {
    /// The inverse of [`Motion::forward_px`] at time `t_s`.
    #[inline]
    pub fn inverse_px(&self, q: [f64; 2], t_s: f64) -> [f64; 2] {
        let [vx, vy] = self.translation_px_per_s;
        let k = (self.zoom_rate_per_s * t_s).exp();
        let [zx, zy] = self.zoom_center_px;
        let rx = zx + (q[0] - vx * t_s - zx) / k;
        let ry = zy + (q[1] - vy * t_s - zy) / k;
        let (s, c) = (self.rotation_deg_per_s.to_radians() * t_s).sin_cos();
        let [cx, cy] = self.rotation_center_px;
        let (dx, dy) = (rx - cx, ry - cy);
        [cx + c * dx - s * dy, cy + s * dx + c * dy]
    }
}

/// One object of a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// Name, for messages and `meta.json`.
    pub name: String,
    /// Where it is.
    pub region: Region,
    /// What it shows.
    pub texture: TextureSource,
    /// How far it is.
    pub depth: Depth,
    /// How it moves.
    pub motion: Motion,
}

impl Object {
    /// A static object filling the frame.
    pub fn backdrop(texture: TextureSource, depth: Depth) -> Self {
        Object {
            name: "backdrop".into(),
            region: Region::Frame,
            texture,
            depth,
            motion: Motion::default(),
        }
    }
}

/// Noise added to the capture.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Noise {
    /// Standard deviation of Gaussian read noise on the `[0, 1]` scale.
    pub sigma: f64,
    /// Full-well capacity, electrons, for Poisson shot noise (`None`: none).
    pub full_well_electrons: Option<f64>,
    /// Quantisation to 8 or 16 bits (`None`: none in `observed.npy`).
    pub bit_depth: Option<u8>,
}

/// Numerical settings of the renderer.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Largest motion or radius change of any point between time samples,
    /// px. By default, 0.5.
    pub max_step_px: f64,
    /// Spacing of the blur radii between which the fast renderer
    /// interpolates, px. By default, 0.5.
    pub radius_spacing_px: f64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            max_step_px: 0.5,
            radius_spacing_px: 0.5,
        }
    }
}

/// A scene: what the camera looks at, and how the capture is made noisy.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Frame width, px.
    pub width_px: usize,
    /// Frame height, px.
    pub height_px: usize,
    /// Seed of every random choice (textures, noise).
    pub seed: u64,
    /// Noise.
    pub noise: Noise,
    /// Objects, front to back: an object hides those after it.
    pub objects: Vec<Object>,
    /// Renderer settings.
    pub render: RenderOptions,
}

impl Scene {
    /// A noise-free scene of one static object filling the frame.
    pub fn single(width_px: usize, height_px: usize, texture: TextureSource, depth: Depth) -> Self {
        Scene {
            width_px,
            height_px,
            seed: 0,
            noise: Noise::default(),
            objects: vec![Object::backdrop(texture, depth)],
            render: RenderOptions::default(),
        }
    }

    /// Checks the scene against `camera`: sizes, values in range, depths the
    /// camera can image.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the field.
    pub fn validate(&self, camera: &Camera) -> Result<()> {
        if self.width_px == 0 || self.height_px == 0 {
            return Err(Error::invalid(
                "width_px/height_px",
                "frame must be at least 1 x 1 px",
            ));
        }
        let max_pixels = Limits::default().max_pixels;
        let pixels = (self.width_px as u64).checked_mul(self.height_px as u64);
        if pixels.is_none_or(|p| p > max_pixels) {
            return Err(Error::too_large(
                "width_px/height_px",
                format!(
                    "frame {} x {} px exceeds the limit of {max_pixels} pixels",
                    self.width_px, self.height_px
                ),
            ));
        }
        if self.objects.is_empty() {
            return Err(Error::invalid(
                "objects",
                "a scene needs at least one object",
            ));
        }
        finite_nonneg("noise_sigma", self.noise.sigma)?;
        if let Some(fw) = self.noise.full_well_electrons {
            if !(fw.is_finite() && fw > 0.0) {
                return Err(Error::invalid(
                    "full_well_electrons",
                    format!("must be positive, got {fw}"),
                ));
            }
        }
        if let Some(b) = self.noise.bit_depth {
            if b != 8 && b != 16 {
                return Err(Error::invalid(
                    "bit_depth",
                    format!("must be 8 or 16, got {b}"),
                ));
            }
        }
        let r = &self.render;
        if !(r.max_step_px.is_finite() && r.max_step_px > 0.0 && r.max_step_px <= 4.0) {
            return Err(Error::invalid("render.max_step_px", "must be in (0, 4]"));
        }
        if !(r.radius_spacing_px.is_finite()
            && r.radius_spacing_px >= 0.05
            && r.radius_spacing_px <= 4.0)
        {
            return Err(Error::invalid(
                "render.radius_spacing_px",
                "must be in [0.05, 4]",
            ));
        }
        for (k, o) in self.objects.iter().enumerate() {
            let at = |f: &str| format!("objects[{k}].{f}");
            match &o.texture {
                TextureSource::Constant(v) if !(0.0..=1.0).contains(v) => {
                    return Err(Error::invalid(
                        at("texture.value"),
                        format!("must be in [0, 1], got {v}"),
                    ));
                }
                TextureSource::Characters { char_height_px }
                    if !(*char_height_px >= 2.0 && char_height_px.is_finite()) =>
                {
                    return Err(Error::invalid(
                        at("texture.char_height_px"),
                        "must be >= 2 px",
                    ));
                }
                TextureSource::DeadLeaves {
                    radius_min_px,
                    radius_max_px,
                } if !(*radius_min_px >= 0.5
                    && radius_min_px <= radius_max_px
                    && radius_max_px.is_finite()) =>
                {
                    return Err(Error::invalid(
                        at("texture"),
                        "needs 0.5 <= radius_min_px <= radius_max_px",
                    ));
                }
                _ => {}
            }
            match &o.region {
                Region::Rectangle { center_px, size_px } => {
                    finite2(&at("region.rectangle.center_px"), *center_px)?;
                    if !(size_px[0] > 0.0
                        && size_px[1] > 0.0
                        && size_px.iter().all(|v| v.is_finite()))
                    {
                        return Err(Error::invalid(
                            at("region.rectangle.size_px"),
                            "must be positive",
                        ));
                    }
                }
                Region::Disc {
                    center_px,
                    radius_px,
                } => {
                    finite2(&at("region.disc.center_px"), *center_px)?;
                    if !(*radius_px > 0.0 && radius_px.is_finite()) {
                        return Err(Error::invalid(
                            at("region.disc.radius_px"),
                            "must be positive",
                        ));
                    }
                }
                Region::Point { center_px } => finite2(&at("region.point.center_px"), *center_px)?,
                Region::Frame | Region::Mask(_) => {}
            }
            let m = &o.motion;
            for (f, v) in [
                ("motion.translation", m.translation_px_per_s[0]),
                ("motion.translation", m.translation_px_per_s[1]),
                (
                    "motion.translation.velocity_mm_per_s",
                    m.velocity_mm_per_s[0],
                ),
                (
                    "motion.translation.velocity_mm_per_s",
                    m.velocity_mm_per_s[1],
                ),
                ("motion.rotation.rate_deg_per_s", m.rotation_deg_per_s),
                ("motion.zoom.scale_rate_per_s", m.zoom_rate_per_s),
                ("motion.zoom.axial_velocity_mm_per_s", m.axial_mm_per_s),
            ] {
                if !v.is_finite() {
                    return Err(Error::invalid(at(f), "must be finite"));
                }
            }
            // Depths: check the depth range the object takes during the
            // exposure over (a generous box around) the frame.
            let half_t = camera.exposure_s() / 2.0;
            let (hw, hh) = (self.width_px as f64, self.height_px as f64);
            let mut zs = vec![];
            match &o.depth {
                Depth::Constant { depth_mm } => zs.push(*depth_mm),
                Depth::Plane { .. } => {
                    for &(x, y) in &[(-hw, -hh), (hw, -hh), (-hw, hh), (hw, hh), (0.0, 0.0)] {
                        zs.push(o.depth.at(x, y));
                    }
                }
                Depth::Map(t) => {
                    let lo = t.data().iter().cloned().fold(f32::INFINITY, f32::min) as f64;
                    let hi = t.data().iter().cloned().fold(f32::NEG_INFINITY, f32::max) as f64;
                    zs.extend([lo, hi]);
                }
            }
            for z in zs {
                for dz in [-half_t * m.axial_mm_per_s, 0.0, half_t * m.axial_mm_per_s] {
                    if !(z + dz).is_finite() {
                        return Err(Error::invalid(at("depth"), "must be finite"));
                    }
                    camera
                        .check_depth(z + dz)
                        .map_err(|e| Error::invalid(at("depth"), e.to_string()))?;
                }
            }
        }
        Ok(())
    }
}

fn finite_nonneg(what: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            what,
            format!("must be finite and >= 0, got {v}"),
        ))
    }
}

fn finite2(what: &str, v: [f64; 2]) -> Result<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Error::invalid(what, "must be finite"))
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn inverse_affine_equals_inverse_px() {
        // Second method: the per-point formula of inverse_px.
        let m = Motion {
            translation_px_per_s: [3.0, -2.0],
            rotation_deg_per_s: 25.0,
            rotation_center_px: [4.0, -7.0],
            zoom_rate_per_s: 0.3,
            zoom_center_px: [-5.0, 2.0],
            ..Motion::default()
        };
        for &t in &[-0.5, -0.1, 0.0, 0.37] {
            let a = m.inverse_affine(t);
            for &q in &[[0.0, 0.0], [100.0, -40.0], [-13.5, 77.25]] {
                let (x, y) = (a.apply(q), m.inverse_px(q, t));
                assert!((x[0] - y[0]).abs() < 1e-12 && (x[1] - y[1]).abs() < 1e-12);
                // And it inverts forward_px.
                let f = m.forward_px(x, t);
                assert!((f[0] - q[0]).abs() < 1e-9 && (f[1] - q[1]).abs() < 1e-9);
            }
        }
    }
    use super::*;

    #[test]
    fn rotation_is_counter_clockwise_on_screen() {
        // 90 deg/s for 1 s takes the point right of the centre to above it
        // (y down, so "above" is negative y).
        let m = Motion {
            rotation_deg_per_s: 90.0,
            ..Motion::default()
        };
        let q = m.forward_px([10.0, 0.0], 1.0);
        assert!((q[0]).abs() < 1e-12 && (q[1] + 10.0).abs() < 1e-12, "{q:?}");
    }

    #[test]
    fn inverse_undoes_forward() {
        let m = Motion {
            translation_px_per_s: [3.0, -2.0],
            rotation_deg_per_s: 37.0,
            rotation_center_px: [5.0, -4.0],
            zoom_rate_per_s: 0.3,
            zoom_center_px: [-2.0, 1.0],
            ..Motion::default()
        };
        for &t in &[-0.5, -0.1, 0.0, 0.25, 0.5] {
            let p = [7.5, -3.25];
            let back = m.inverse_px(m.forward_px(p, t), t);
            assert!((back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12);
        }
        assert!(!m.is_static());
        assert!(Motion::default().is_static());
    }
}
