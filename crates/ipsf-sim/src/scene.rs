//! Scene files: the TOML types, the parser and its error messages.
//!
//! The format is documented in the crate docs ("Scene files"). Every error
//! names the file and the field as written (`scene.toml: [depth] depth_mm:
//! ...`, `scene.toml: objects[1].region.disc.radius_px: ...`) and keeps its
//! kind: a file that cannot be read is [`Error::Io`], unacceptable contents
//! of the scene file or of a file it names are [`Error::Format`], a scene
//! beyond a size limit is [`Error::TooLarge`].

use std::path::{Path, PathBuf};

use ipsf_core::{Error, Limits, Result};
use ipsf_optics::Camera;
use serde::Deserialize;

use crate::model::{Depth, Motion, Noise, Object, Region, RenderOptions, Scene, TextureSource};
use crate::texture::Texture;

/// Largest scene file read, bytes (scene files are a few kB; the bound keeps
/// a path to an endless stream such as `/dev/zero` from filling memory).
pub const MAX_SCENE_FILE_BYTES: u64 = 1 << 20;

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    camera: CameraRef,
    #[serde(default)]
    seed: u64,
    width_px: Option<usize>,
    height_px: Option<usize>,
    #[serde(default)]
    noise_sigma: f64,
    full_well_electrons: Option<f64>,
    bit_depth: Option<u8>,
    texture: Option<TextureFile>,
    depth: Option<DepthFile>,
    #[serde(default)]
    objects: Vec<ObjectFile>,
    render: Option<RenderFile>,
}

#[derive(Deserialize, Debug)]
#[serde(untagged)]
enum CameraRef {
    Path(String),
    Inline(toml::Table),
}

#[derive(Deserialize, Debug, Default, Clone)]
#[serde(deny_unknown_fields)]
struct TextureFile {
    builtin: Option<String>,
    path: Option<String>,
    value: Option<f64>,
    char_height_px: Option<f64>,
    radius_min_px: Option<f64>,
    radius_max_px: Option<f64>,
}

#[derive(Deserialize, Debug, Default, Clone)]
#[serde(deny_unknown_fields)]
struct DepthFile {
    depth_mm: Option<f64>,
    center_mm: Option<f64>,
    gradient_mm_per_px: Option<[f64; 2]>,
    gradient_mm_per_mm: Option<[f64; 2]>,
    path: Option<String>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum RegionFile {
    Frame,
    Rectangle(RectFile),
    Disc(DiscFile),
    Mask(String),
    Point(PointFile),
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RectFile {
    center_px: [f64; 2],
    size_px: [f64; 2],
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct DiscFile {
    center_px: [f64; 2],
    radius_px: f64,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct PointFile {
    center_px: [f64; 2],
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct MotionFile {
    translation: Option<TranslationFile>,
    rotation: Option<RotationFile>,
    zoom: Option<ZoomFile>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct TranslationFile {
    direction_deg: Option<f64>,
    speed_px_per_s: Option<f64>,
    velocity_mm_per_s: Option<[f64; 2]>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RotationFile {
    #[serde(default)]
    center_px: [f64; 2],
    rate_deg_per_s: f64,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct ZoomFile {
    #[serde(default)]
    center_px: [f64; 2],
    scale_rate_per_s: Option<f64>,
    axial_velocity_mm_per_s: Option<f64>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    name: Option<String>,
    z_order: Option<i64>,
    region: Option<RegionFile>,
    texture: Option<TextureFile>,
    depth: Option<DepthFile>,
    #[serde(default)]
    motion: MotionFile,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RenderFile {
    max_step_px: Option<f64>,
    radius_spacing_px: Option<f64>,
}

/// Overrides applied on top of a scene file (for scripts).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// Replaces `seed`.
    pub seed: Option<u64>,
    /// Replaces `noise_sigma`.
    pub noise_sigma: Option<f64>,
    /// Replaces `width_px` and `height_px`.
    pub size_px: Option<(usize, usize)>,
}

/// A scene read from a file, with its camera and the files it read.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The scene, validated against `camera`.
    pub scene: Scene,
    /// The camera the file names or embeds.
    pub camera: Camera,
    /// Every file the scene names (camera, textures, masks, depth maps), as
    /// resolved against the scene's folder: a caller writing outputs can
    /// refuse to overwrite one of them.
    pub inputs: Vec<PathBuf>,
}

/// Reads a scene file (at most [`MAX_SCENE_FILE_BYTES`]) and the camera it
/// names or embeds; relative paths in it are resolved against its folder.
///
/// # Errors
/// [`Error::Io`] if a file cannot be read; [`Error::Format`] naming the file
/// and field for unacceptable contents; [`Error::TooLarge`] for a frame or
/// a file over the limits.
pub fn load_scene(path: &Path, overrides: &Overrides) -> Result<LoadedScene> {
    let text = read_bounded(path)?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_scene(&text, &path.display().to_string(), &base, overrides)
}

/// Parses a scene TOML text. `origin` (usually the file name) starts every
/// error message; relative paths in the scene are resolved against `base`.
///
/// # Errors
/// As [`load_scene`].
pub fn parse_scene(
    text: &str,
    origin: &str,
    base: &Path,
    overrides: &Overrides,
) -> Result<LoadedScene> {
    // Unacceptable contents of the scene file itself.
    let bad = |what: &str, msg: &str| Error::format(origin, format!("{what}: {msg}"));
    let file: SceneFile = toml::from_str(text)
        .map_err(|e| Error::format(origin, e.to_string().trim().replace('\n', " ")))?;
    let mut inputs = Vec::new();
    let camera = match &file.camera {
        CameraRef::Path(p) => {
            let p = base.join(p);
            inputs.push(p.clone());
            Camera::from_file(&p).map_err(|e| prefix(e, origin, "camera"))?
        }
        CameraRef::Inline(t) => {
            let s = toml::to_string(t).map_err(|e| bad("[camera]", &e.to_string()))?;
            Camera::from_toml_str(&s, &format!("{origin} [camera]"))
                .map_err(|e| prefix(e, origin, "[camera]"))?
        }
    };
    let (sw, sh) = camera.sensor_px();
    let (mut w, mut h) = (file.width_px.unwrap_or(sw), file.height_px.unwrap_or(sh));
    if let Some((ow, oh)) = overrides.size_px {
        (w, h) = (ow, oh);
    }
    let seed = overrides.seed.unwrap_or(file.seed);
    let noise = Noise {
        sigma: overrides.noise_sigma.unwrap_or(file.noise_sigma),
        full_well_electrons: file.full_well_electrons,
        bit_depth: file.bit_depth,
    };
    let mut render = RenderOptions::default();
    if let Some(r) = &file.render {
        if let Some(v) = r.max_step_px {
            render.max_step_px = v;
        }
        if let Some(v) = r.radius_spacing_px {
            render.radius_spacing_px = v;
        }
    }
    let mut objects_in = file.objects;
    if objects_in.is_empty() {
        objects_in.push(ObjectFile {
            name: Some("backdrop".into()),
            z_order: None,
            region: None,
            texture: None,
            depth: None,
            motion: MotionFile::default(),
        });
    }
    // Stable sort by z_order (list order among equals).
    let mut order: Vec<usize> = (0..objects_in.len()).collect();
    order.sort_by_key(|&k| objects_in[k].z_order.unwrap_or(0));
    let mut objects = Vec::with_capacity(objects_in.len());
    for &k in &order {
        let o = &objects_in[k];
        let at = |f: &str| format!("objects[{k}].{f}");
        // Each table is named where it is written: in the object, or the
        // scene-level one it falls back to.
        let (tex, tex_at) = match (&o.texture, &file.texture) {
            (Some(t), _) => (t, at("texture")),
            (None, Some(t)) => (t, "[texture]".to_string()),
            (None, None) => {
                return Err(bad(
                    &at("texture"),
                    "missing (and no scene-level [texture])",
                ));
            }
        };
        let texture = texture_from(tex, base, limits(), &mut inputs)
            .map_err(|e| prefix(e, origin, &tex_at))?;
        let (dep, dep_at) = match (&o.depth, &file.depth) {
            (Some(d), _) => (d, at("depth")),
            (None, Some(d)) => (d, "[depth]".to_string()),
            (None, None) => return Err(bad(&at("depth"), "missing (and no scene-level [depth])")),
        };
        let depth =
            depth_from(dep, base, &camera, &mut inputs).map_err(|e| prefix(e, origin, &dep_at))?;
        let region = match &o.region {
            None | Some(RegionFile::Frame) => Region::Frame,
            Some(RegionFile::Rectangle(r)) => Region::Rectangle {
                center_px: r.center_px,
                size_px: r.size_px,
            },
            Some(RegionFile::Disc(d)) => Region::Disc {
                center_px: d.center_px,
                radius_px: d.radius_px,
            },
            Some(RegionFile::Point(p)) => Region::Point {
                center_px: p.center_px,
            },
            Some(RegionFile::Mask(p)) => {
                let path = base.join(p);
                inputs.push(path.clone());
                let t = read_grey(&path, limits())
                    .map_err(|e| prefix(e, origin, &at("region.mask")))?;
                Region::Mask(t)
            }
        };
        let mut motion = Motion::default();
        if let Some(tr) = &o.motion.translation {
            match (tr.direction_deg, tr.speed_px_per_s, tr.velocity_mm_per_s) {
                (Some(a), Some(s), None) => {
                    let a = a.to_radians();
                    // The angle convention of docs/CONVENTIONS.md: direction (cos a, -sin a).
                    motion.translation_px_per_s = [s * a.cos(), -s * a.sin()];
                }
                (None, None, Some(v)) => motion.velocity_mm_per_s = v,
                _ => {
                    return Err(bad(
                        &at("motion.translation"),
                        "give either direction_deg and speed_px_per_s, or velocity_mm_per_s",
                    ));
                }
            }
        }
        if let Some(r) = &o.motion.rotation {
            motion.rotation_deg_per_s = r.rate_deg_per_s;
            motion.rotation_center_px = r.center_px;
        }
        if let Some(z) = &o.motion.zoom {
            motion.zoom_center_px = z.center_px;
            match (z.scale_rate_per_s, z.axial_velocity_mm_per_s) {
                (Some(k), None) => motion.zoom_rate_per_s = k,
                (None, Some(v)) => motion.axial_mm_per_s = v,
                _ => {
                    return Err(bad(
                        &at("motion.zoom"),
                        "give either scale_rate_per_s or axial_velocity_mm_per_s",
                    ));
                }
            }
        }
        objects.push(Object {
            name: o.name.clone().unwrap_or_else(|| format!("object{k}")),
            region,
            texture,
            depth,
            motion,
        });
    }
    let scene = Scene {
        width_px: w,
        height_px: h,
        seed,
        noise,
        objects,
        render,
    };
    // The model's field names are those of the file, except that objects
    // are numbered in front-to-back order; name them as written.
    scene.validate(&camera).map_err(|e| {
        let e = match e {
            Error::Invalid { what, message } => Error::Invalid {
                what: renumber(&what, &order),
                message,
            },
            other => other,
        };
        prefix(e, origin, "")
    })?;
    Ok(LoadedScene {
        scene,
        camera,
        inputs,
    })
}

/// `objects[i]...` (front-to-back index `i`) as `objects[order[i]]...`, the
/// index in the file.
fn renumber(what: &str, order: &[usize]) -> String {
    let Some(rest) = what.strip_prefix("objects[") else {
        return what.to_string();
    };
    let Some((num, tail)) = rest.split_once(']') else {
        return what.to_string();
    };
    match num.parse::<usize>().ok().and_then(|i| order.get(i)) {
        Some(k) => format!("objects[{k}]{tail}"),
        None => what.to_string(),
    }
}

/// The text of `path`, reading at most [`MAX_SCENE_FILE_BYTES`] + 1 bytes
/// (as [`Camera::from_file`] does for camera files).
fn read_bounded(path: &Path) -> Result<String> {
    use std::io::Read as _;
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::new();
    file.take(MAX_SCENE_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > MAX_SCENE_FILE_BYTES {
        return Err(Error::format(
            path,
            format!("larger than {MAX_SCENE_FILE_BYTES} bytes; not a scene file"),
        ));
    }
    String::from_utf8(bytes).map_err(|e| Error::format(path, format!("not UTF-8 text: {e}")))
}

fn limits() -> &'static Limits {
    static L: std::sync::OnceLock<Limits> = std::sync::OnceLock::new();
    L.get_or_init(Limits::default)
}

/// Puts `origin: field` in front of an error from reading the scene file
/// (or a file it names), keeping its kind: unacceptable values
/// ([`Error::Invalid`]) become [`Error::Format`] of the scene file (bad
/// contents, exit 1 at the command line, like a camera file), I/O and
/// format errors of a named file stay I/O and format errors, naming both
/// files.
fn prefix(e: Error, origin: &str, field: &str) -> Error {
    let at = |s: &str| {
        if field.is_empty() {
            format!("{origin}: {s}")
        } else {
            format!("{origin}: {field}: {s}")
        }
    };
    match e {
        Error::Invalid { what, message } => {
            let what = what
                .strip_prefix(origin)
                .map(|w| w.trim_start_matches([':', ' ']).to_string())
                .unwrap_or(what);
            Error::format(origin, format!("{}: {message}", at_field(field, &what)))
        }
        Error::TooLarge { what, message } if !what.starts_with(origin) => {
            Error::too_large(at(&what), message)
        }
        Error::Format { path, message } if !path.to_string_lossy().starts_with(origin) => {
            Error::format(at(&path.display().to_string()), message)
        }
        Error::Io { path, source } => Error::Io {
            path: PathBuf::from(at(&path.display().to_string())),
            source,
        },
        other => other,
    }
}

/// The field `what` of the table `field`, as written: `[depth] depth_mm`
/// for a scene-level table, `objects[0].depth.depth_mm` in an object.
fn at_field(field: &str, what: &str) -> String {
    match (field.is_empty(), what.is_empty()) {
        (true, _) => what.to_string(),
        (false, true) => field.to_string(),
        (false, false) if field.ends_with(']') => format!("{field} {what}"),
        (false, false) => format!("{field}.{what}"),
    }
}

fn read_grey(path: &PathBuf, limits: &Limits) -> Result<Texture> {
    let img = ipsf_core::io::read_image(path, limits)?;
    let planes = img.planes();
    let plane = if planes.len() == 1 {
        planes[0].clone()
    } else {
        // Colour to grey with the Rec. 709 luma weights (linear light).
        let mut g = planes[0].mapv(|v| 0.2126 * v);
        g.scaled_add(0.7152, &planes[1]);
        g.scaled_add(0.0722, &planes[2]);
        g
    };
    Ok(Texture::centred(plane))
}

/// The texture a `[texture]` table describes; field names in errors are
/// relative to the table. A texture file read is added to `inputs`.
fn texture_from(
    t: &TextureFile,
    base: &Path,
    limits: &Limits,
    inputs: &mut Vec<PathBuf>,
) -> Result<TextureSource> {
    let n = t.builtin.is_some() as u8 + t.path.is_some() as u8 + t.value.is_some() as u8;
    if n != 1 {
        return Err(Error::invalid(
            "",
            "give exactly one of builtin, path, value",
        ));
    }
    let no = |field: &str, v: Option<f64>| -> Result<()> {
        if v.is_some() {
            Err(Error::invalid(
                field,
                "does not apply to this texture; remove it",
            ))
        } else {
            Ok(())
        }
    };
    if let Some(v) = t.value {
        no("char_height_px", t.char_height_px)?;
        no("radius_min_px", t.radius_min_px)?;
        no("radius_max_px", t.radius_max_px)?;
        return Ok(TextureSource::Constant(v as f32));
    }
    if let Some(p) = &t.path {
        no("char_height_px", t.char_height_px)?;
        no("radius_min_px", t.radius_min_px)?;
        no("radius_max_px", t.radius_max_px)?;
        let path = base.join(p);
        inputs.push(path.clone());
        return Ok(TextureSource::Image(read_grey(&path, limits)?));
    }
    match t.builtin.as_deref() {
        Some("characters") => {
            no("radius_min_px", t.radius_min_px)?;
            no("radius_max_px", t.radius_max_px)?;
            Ok(TextureSource::Characters {
                char_height_px: t.char_height_px.unwrap_or(16.0),
            })
        }
        Some("chart") => {
            no("char_height_px", t.char_height_px)?;
            no("radius_min_px", t.radius_min_px)?;
            no("radius_max_px", t.radius_max_px)?;
            Ok(TextureSource::Chart)
        }
        Some("dead-leaves") => {
            no("char_height_px", t.char_height_px)?;
            Ok(TextureSource::DeadLeaves {
                radius_min_px: t.radius_min_px.unwrap_or(2.0),
                radius_max_px: t.radius_max_px.unwrap_or(100.0),
            })
        }
        Some(other) => Err(Error::invalid(
            "builtin",
            format!("unknown builtin '{other}' (use characters, chart or dead-leaves)"),
        )),
        None => unreachable!("counted above"),
    }
}

/// A depth value written in the file: finite and one the camera images.
fn check_depth_value(camera: &Camera, field: &str, z_mm: f64) -> Result<()> {
    if !z_mm.is_finite() {
        return Err(Error::invalid(field, format!("must be finite, got {z_mm}")));
    }
    camera
        .check_depth(z_mm)
        .map_err(|e| Error::invalid(field, e.to_string()))
}

/// The depth a `[depth]` table describes; field names in errors are relative
/// to the table. A depth-map file read is added to `inputs`.
fn depth_from(
    d: &DepthFile,
    base: &Path,
    camera: &Camera,
    inputs: &mut Vec<PathBuf>,
) -> Result<Depth> {
    let plane =
        d.center_mm.is_some() || d.gradient_mm_per_px.is_some() || d.gradient_mm_per_mm.is_some();
    let n = d.depth_mm.is_some() as u8 + plane as u8 + d.path.is_some() as u8;
    if n != 1 {
        return Err(Error::invalid(
            "",
            "give exactly one of depth_mm, a plane (center_mm with gradient_mm_per_px or gradient_mm_per_mm), or path",
        ));
    }
    if let Some(z) = d.depth_mm {
        check_depth_value(camera, "depth_mm", z)?;
        return Ok(Depth::Constant { depth_mm: z });
    }
    if let Some(p) = &d.path {
        let path = base.join(p);
        inputs.push(path.clone());
        let img = ipsf_core::io::read_image(&path, limits())?;
        if img.channels() != 1 {
            return Err(Error::format(
                &path,
                "a depth map must have one channel (mm)",
            ));
        }
        return Ok(Depth::Map(Texture::centred(img.planes()[0].clone())));
    }
    let center_mm = d
        .center_mm
        .ok_or_else(|| Error::invalid("center_mm", "missing (a tilted plane needs it)"))?;
    check_depth_value(camera, "center_mm", center_mm)?;
    let gradient_mm_per_px = match (d.gradient_mm_per_px, d.gradient_mm_per_mm) {
        (Some(g), None) => g,
        (None, Some([gx, gy])) => {
            // mm of depth per mm of lateral scene distance -> per px: one px
            // at the centre depth is pitch / M(center, 0) mm in the scene.
            let mm_per_px = camera.pixel_pitch_mm() / camera.magnification(center_mm, 0.0);
            [gx * mm_per_px, gy * mm_per_px]
        }
        _ => {
            return Err(Error::invalid(
                "",
                "a plane needs exactly one of gradient_mm_per_px, gradient_mm_per_mm",
            ));
        }
    };
    if !gradient_mm_per_px.iter().all(|g| g.is_finite()) {
        return Err(Error::invalid("gradient", "must be finite"));
    }
    Ok(Depth::Plane {
        center_mm,
        gradient_mm_per_px,
    })
}
