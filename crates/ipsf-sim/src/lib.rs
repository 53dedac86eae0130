//! Capture simulation for focus-sweep imaging: scenes, built-in textures,
//! motion, a physically based renderer and sensor noise.
//!
//! [`simulate`] turns a [`Scene`] and an [`ipsf_optics::Camera`] into a
//! [`Capture`]: the observed image (noise included), the noise-free image,
//! the all-in-focus ground truth, the kernel to deblur it with, the
//! speed-ratio map and a typed, serialisable [`CaptureMeta`]. Scenes are built
//! in code ([`model`]) or read from TOML files ([`load_scene`], format
//! below). [`render_reference`] is a slow brute-force renderer of the same
//! physics, against which the fast one is tested.
//!
//! The jobs, one module each: [`model`] (the scene model), [`scene`] (scene
//! files), [`texture`] (textures and built-in targets), `geometry` (where
//! material points are imaged, coverage), [`plan`] (time samples, margin,
//! radius nodes, texture preparation), `fast` (the fast renderer),
//! `reference` (the reference renderer), [`capture`] (the capture, ground
//! truth, kernel, mu map and metadata), [`noise`].
//!
//! # The physics
//!
//! Over the exposure `[-T/2, T/2]`, at time `t` every visible scene point is
//! imaged at its position ([`ipsf_optics::Camera::image_point`]) and spread
//! into the exact pixel-integrated pill box of its own radius
//! ([`ipsf_psf::add_disc`]); the capture is the time average. Objects are
//! composited front to back at each instant: a point of an object shows with
//! the transmittance `prod (1 - alpha)` of the objects in front of it at its
//! image position (the chief ray), alpha being their coverage there.
//!
//! # Conventions
//!
//! - Arrays are `[y][x]`, x right, y down; pixel `(i, j)` covers
//!   `[j - 1/2, j + 1/2] x [i - 1/2, i + 1/2]`. Scene positions are
//!   *material coordinates*: px of the scene's image at `t = 0` relative to
//!   the frame centre (pixel `(i, j)` of a `W x H` frame is at
//!   `(j - (W - 1)/2, i - (H - 1)/2)`).
//! - Each object carries a *lattice* of scene points, one per material px,
//!   on which its texture is defined (the elements of an image texture, the
//!   frame's pixel centres for built-in and constant textures); between
//!   lattice points textures are interpolated, beyond an image they are
//!   mirror-extended (half-sample symmetric).
//! - Angles are degrees, counter-clockwise on screen (direction
//!   `(cos a, -sin a)`); rotations are counter-clockwise on screen too.
//! - Depths are object distances, mm; speeds are px/s on the sensor or mm/s
//!   in the scene, as the field name says; time is s, `t = 0` mid-exposure.
//! - Intensities are linear in `[0, 1]`; a point light's texture value is
//!   its total flux (intensity x px^2).
//! - The kernel ([`deblur_kernel`]) follows the `ipsf-psf` conventions: odd
//!   side, centre = the point's position at its focus time, pixel-integrated,
//!   sum 1. The sharp image puts every point at its focus-time position, so
//!   it is aligned with the deblurred capture.
//! - The working grid is the frame plus a margin of the largest blur radius
//!   plus 2 px on each side, so the frame's borders receive the light of
//!   points outside it; the capture is cropped to the frame.
//! - Randomness (textures, noise) comes only from the scene's `seed`, so a
//!   capture repeats bit for bit.
//!
//! # Scene files
//!
//! A scene file is TOML; every field has its unit in its name. Relative
//! paths are resolved against the scene file's folder. Unknown fields are
//! refused by name.
//!
//! ```toml
//! camera = "cameras/paper_telecentric.toml"   # a camera file, or an inline [camera] table
//! seed = 1                     # default 0
//! noise_sigma = 0.005          # Gaussian read noise on [0, 1], default 0
//! full_well_electrons = 20000  # optional Poisson shot noise
//! bit_depth = 16               # optional quantisation, 8 or 16
//! width_px = 512               # optional, default: the sensor
//! height_px = 512
//!
//! [texture]                    # the default texture of objects without one
//! builtin = "characters"       # "characters" (char_height_px = 16), "chart",
//!                              # "dead-leaves" (radius_min_px = 2, radius_max_px = 100);
//!                              # or path = "img.png" (grey or colour, to grey by Rec. 709 luma);
//!                              # or value = 0.5
//! [depth]                      # the default depth of objects without one
//! depth_mm = 60.0              # or center_mm + gradient_mm_per_px = [gx, gy]
//!                              # (or gradient_mm_per_mm), or path = "depth.npy" (mm)
//!
//! [[objects]]                  # front to back (or z_order = n, smaller in front)
//! name = "disc"
//! region = { disc = { center_px = [90, 60], radius_px = 90 } }
//!                              # "frame" (default) | { rectangle = { center_px, size_px } }
//!                              # | { mask = "m.png" } | { point = { center_px } }
//! texture = { builtin = "chart" }
//! depth = { depth_mm = 59.0 }
//! motion.rotation = { center_px = [90, 60], rate_deg_per_s = 20 }
//! motion.translation = { direction_deg = 30, speed_px_per_s = 30 }  # or velocity_mm_per_s = [vx, vy]
//! motion.zoom = { scale_rate_per_s = 0.1 }                          # or axial_velocity_mm_per_s = -20
//!
//! [render]                     # optional
//! max_step_px = 0.5            # largest motion or radius change per time sample, (0, 4]
//! radius_spacing_px = 0.5      # spacing of the fast renderer's radius nodes, [0.05, 4]
//! ```
//!
//! A scene without `[[objects]]` is one static object filling the frame with
//! the scene-level texture and depth. The motion of an object is described
//! at [`Motion`]; a mask is a coverage image in `[0, 1]` centred on the
//! frame, a point light has all of its flux at one point. Errors name the
//! file and the field as written (`scene.toml: [depth] depth_mm: ...`); see
//! [`scene`] for their kinds.

pub mod capture;
mod fast;
mod geometry;
pub mod model;
pub mod noise;
pub mod plan;
mod reference;
pub mod scene;
pub mod texture;

pub use capture::{
    Capture, CaptureMeta, KernelInfo, MotionMeta, ObjectMeta, PhaseTimes, RendererMeta,
    deblur_kernel, simulate, simulate_with_progress,
};
pub use model::{
    Affine, Depth, Motion, Noise, Object, Region, RenderOptions, Scene, TextureSource,
};
pub use noise::apply_noise;
pub use plan::{MAX_TIME_SAMPLES, Plan, plan};
pub use reference::render_reference;
pub use scene::{LoadedScene, MAX_SCENE_FILE_BYTES, Overrides, load_scene, parse_scene};
pub use texture::{Domain, Texture};
