//! The eye-in-hand RGB-D camera: ray casting against the colliders.
//!
//! Lambertian shading under one directional light with cast shadows and an
//! ambient term, per-object colours with procedural textures (stripes,
//! checker, value noise) in object coordinates, sRGB output, and sensor noise:
//! RGB Gaussian noise and depth noise growing with z² like a stereo camera.
//! Rows render in parallel on every core; noise is a hash of (seed, pixel), so
//! the same seed gives the same bytes whatever the thread count.

use duqim_shared::msg::{GroundTruth, Intrinsics};
use glam::{Affine3A, DAffine3, DVec3, Vec3, Vec3A};
use rayon::prelude::*;

use crate::scene::Texture;
use crate::world::Snapshot;
use crate::world::environment::Tag;

pub(crate) mod trace;

/// Camera parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraConfig {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Nearest depth the sensor reports (m).
    pub depth_min: f32,
    /// Farthest depth the sensor reports (m).
    pub depth_max: f32,
    /// RGB noise standard deviation (0–255 scale).
    pub rgb_noise: f32,
    /// Depth noise standard deviation at 1 m (m); scales with z².
    pub depth_noise: f32,
    /// Direction towards the light, base frame.
    pub light_direction: Vec3,
}

impl Default for CameraConfig {
    /// D435-like at 320×240.
    fn default() -> Self {
        Self::d435_like(320, 240)
    }
}

impl CameraConfig {
    /// RealSense D435-like parameters at `width`×`height`.
    pub fn d435_like(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            intrinsics: Intrinsics::d435_like(width, height),
            depth_min: 0.1,
            depth_max: 3.0,
            rgb_noise: 2.0,
            depth_noise: 0.001,
            light_direction: Vec3::new(0.35, -0.25, 1.0).normalize(),
        }
    }
}

/// One rendered frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// Row-major sRGB triplets.
    pub rgb: Vec<u8>,
    /// Row-major depth along the optical axis (m), 0 where nothing valid was seen.
    pub depth: Vec<f32>,
    /// Per pixel: object index + 1 of the first hit, 0 for the environment or nothing.
    /// Ground truth: never sent to a process that a real robot would not have.
    pub labels: Vec<u8>,
    /// Per object: visible share of its unoccluded silhouette, [0, 1].
    pub visible_fraction: Vec<f32>,
}

fn hash(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn unit(h: u64) -> f32 {
    ((h >> 40) as f32 + 0.5) / (1u64 << 24) as f32
}

/// A standard normal sample from a hash (Box–Muller).
fn gaussian(h: u64) -> f32 {
    let (a, b) = (unit(h), unit(hash(h)));
    (-2.0 * a.ln()).sqrt() * (core::f32::consts::TAU * b).cos()
}

/// Pattern brightness in [0.45, 1] at a point in object coordinates.
fn texture(t: Texture, p: Vec3, object: usize) -> f32 {
    match t {
        Texture::Plain => 1.0,
        Texture::Stripes => {
            if ((p.x / 0.008).floor() as i64).rem_euclid(2) == 0 {
                1.0
            } else {
                0.6
            }
        }
        Texture::Checker => {
            let k = (p / 0.012).floor();
            if ((k.x + k.y + k.z) as i64).rem_euclid(2) == 0 {
                1.0
            } else {
                0.55
            }
        }
        Texture::Noise => {
            let k = (p / 0.004).floor();
            let h = hash(
                (k.x as i64 as u64).wrapping_mul(73_856_093)
                    ^ (k.y as i64 as u64).wrapping_mul(19_349_663)
                    ^ (k.z as i64 as u64).wrapping_mul(83_492_791)
                    ^ object as u64,
            );
            0.75 + 0.25 * unit(h)
        }
    }
}

fn linear_to_srgb(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

pub use duqim_shared::msg::look_at;

/// The view the benches, probes and tests render from: above the bin,
/// looking down at its middle, as the hand camera does from the planner's
/// observation pose.
#[must_use]
pub fn observation_pose() -> DAffine3 {
    look_at(DVec3::new(0.45, 0.0, 0.53), DVec3::new(0.5, 0.0, 0.01))
}

impl Frame {
    /// `truth` as of this frame: stamped with `frame_seq` and each object's
    /// visible fraction in it (what the scorer and the oracle label with).
    pub fn seen(&self, truth: GroundTruth, frame_seq: u64) -> GroundTruth {
        seen(&self.visible_fraction, truth, frame_seq)
    }

    /// The frame as the camera service's slice (`FrameLayout::rgbd`): RGB,
    /// padding, little-endian f32 depth. For tools and tests; the server
    /// writes the same layout straight into shared memory.
    pub fn rgbd_bytes(&self) -> Vec<u8> {
        let layout =
            duqim_shared::msg::FrameLayout::rgbd(self.width as usize, self.height as usize);
        let mut bytes = vec![0u8; layout.len()];
        bytes[layout.rgb.clone()].copy_from_slice(&self.rgb);
        for (d, z) in bytes[layout.depth.clone()]
            .chunks_exact_mut(4)
            .zip(&self.depth)
        {
            d.copy_from_slice(&z.to_le_bytes());
        }
        bytes
    }
}

fn seen(visible_fraction: &[f32], mut truth: GroundTruth, frame_seq: u64) -> GroundTruth {
    truth.frame_seq = frame_seq;
    for (o, &v) in truth.objects.iter_mut().zip(visible_fraction) {
        o.visible_fraction = v;
    }
    truth
}

/// Unit direction, in the optical frame, of the ray through pixel (u, v)'s centre.
fn pixel_direction(k: &Intrinsics, u: usize, v: usize) -> Vec3 {
    Vec3::new(
        ((u as f64 + 0.5 - k.cx) / k.fx) as f32,
        ((v as f64 + 0.5 - k.cy) / k.fy) as f32,
        1.0,
    )
    .normalize()
}

/// Renders what a camera at `camera_pose` (`base_T_optical`) sees of a
/// [`Snapshot`] of the world (which may be taken on another thread);
/// deterministic for `seed`.
pub fn render(snap: &Snapshot, camera_pose: &DAffine3, cfg: &CameraConfig, seed: u64) -> Frame {
    let (w, h) = (cfg.width as usize, cfg.height as usize);
    let shader = Shader::new(snap, camera_pose, cfg, seed);
    let mut rgb = vec![0u8; w * h * 3];
    let mut depth = vec![0f32; w * h];
    let mut labels = vec![0u8; w * h];
    rgb.par_chunks_mut(w * 3)
        .zip(depth.par_chunks_mut(w))
        .zip(labels.par_chunks_mut(w))
        .enumerate()
        .for_each(|(v, ((rgb_row, depth_row), label_row))| {
            for u in 0..w {
                let px = shader.pixel(u, v);
                rgb_row[3 * u..3 * u + 3].copy_from_slice(&px.rgb);
                depth_row[u] = px.depth;
                label_row[u] = px.label;
            }
        });
    let visible_fraction = visibility(snap, &shader.pose, cfg, &labels);
    Frame {
        width: cfg.width,
        height: cfg.height,
        rgb,
        depth,
        labels,
        visible_fraction,
    }
}

/// What a render knows beside the image: ground truth no real camera gives
/// (per pixel, object index + 1 or 0; per object, its visible fraction).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTruth {
    /// As [`Frame::labels`].
    pub labels: Vec<u8>,
    /// As [`Frame::visible_fraction`].
    pub visible_fraction: Vec<f32>,
}

impl FrameTruth {
    /// As [`Frame::seen`].
    pub fn seen(&self, truth: GroundTruth, frame_seq: u64) -> GroundTruth {
        seen(&self.visible_fraction, truth, frame_seq)
    }
}

/// Renders the same image as [`render`] straight into `out`, the camera
/// service's slice in the layout `FrameLayout::rgbd` (RGB, padding,
/// little-endian f32 depth), an uninitialised loan: every byte is written
/// once, and nothing is copied after. `None` when `out` is not that layout's
/// length for `cfg`.
pub fn render_into(
    snap: &Snapshot,
    camera_pose: &DAffine3,
    cfg: &CameraConfig,
    seed: u64,
    out: &mut [core::mem::MaybeUninit<u8>],
) -> Option<FrameTruth> {
    let (w, h) = (cfg.width as usize, cfg.height as usize);
    let layout = duqim_shared::msg::FrameLayout::rgbd(w, h);
    if out.len() != layout.len() {
        return None;
    }
    let shader = Shader::new(snap, camera_pose, cfg, seed);
    let (head, depth) = out.split_at_mut(layout.depth.start);
    let (rgb, padding) = head.split_at_mut(layout.rgb.end);
    for b in padding {
        b.write(0);
    }
    let mut labels = vec![0u8; w * h];
    rgb.par_chunks_mut(w * 3)
        .zip(depth.par_chunks_mut(w * 4))
        .zip(labels.par_chunks_mut(w))
        .enumerate()
        .for_each(|(v, ((rgb_row, depth_row), label_row))| {
            for u in 0..w {
                let px = shader.pixel(u, v);
                for (d, s) in rgb_row[3 * u..3 * u + 3].iter_mut().zip(px.rgb) {
                    d.write(s);
                }
                for (d, s) in depth_row[4 * u..4 * u + 4]
                    .iter_mut()
                    .zip(px.depth.to_le_bytes())
                {
                    d.write(s);
                }
                label_row[u] = px.label;
            }
        });
    let visible_fraction = visibility(snap, &shader.pose, cfg, &labels);
    Some(FrameTruth {
        labels,
        visible_fraction,
    })
}

/// One pixel's outputs.
struct Pixel {
    rgb: [u8; 3],
    depth: f32,
    label: u8,
}

/// Shades pixels of one frame: the camera, the light and the scene.
struct Shader<'a> {
    snap: &'a Snapshot,
    pose: Affine3A,
    cfg: &'a CameraConfig,
    light: Vec3A,
    seed: u64,
}

impl<'a> Shader<'a> {
    fn new(snap: &'a Snapshot, camera_pose: &DAffine3, cfg: &'a CameraConfig, seed: u64) -> Self {
        Self {
            snap,
            pose: Affine3A::from_mat3_translation(
                camera_pose.matrix3.as_mat3(),
                camera_pose.translation.as_vec3(),
            ),
            cfg,
            light: Vec3A::from(cfg.light_direction),
            seed,
        }
    }

    fn pixel(&self, u: usize, v: usize) -> Pixel {
        let (snap, cfg, light) = (self.snap, self.cfg, self.light);
        let origin = self.pose.translation;
        let w = cfg.width as usize;
        let d_opt = pixel_direction(&cfg.intrinsics, u, v);
        let dir = self.pose.matrix3 * Vec3A::from(d_opt);
        let px = v * w + u;
        let noise = hash(self.seed ^ (px as u64).wrapping_mul(0x2545_F491_4F6C_DD1D));
        let mut colour = Vec3::new(0.02, 0.02, 0.025);
        let (mut depth, mut label) = (0.0, 0);
        if let Some(hit) = snap.nearest(origin, dir, 10.0) {
            let point = origin + dir * hit.t;
            let (base, pattern, object) = match snap.primitives[hit.index].tag {
                Tag::Object(i) if i < snap.appearance.len() => {
                    let (c, t) = snap.appearance[i];
                    (c, texture(t, hit.local.into(), i), i as u8 + 1)
                }
                Tag::Object(_) | Tag::Other => (Vec3::splat(0.5), 1.0, 0),
                Tag::Table => (
                    Vec3::new(0.30, 0.24, 0.18),
                    texture(Texture::Noise, point.into(), 99),
                    0,
                ),
                Tag::Container => (Vec3::new(0.16, 0.20, 0.26), 1.0, 0),
            };
            let lambert = hit.normal.dot(light).max(0.0);
            let lit = if lambert > 0.0 && !snap.any(point + hit.normal * 1e-4, light, 10.0) {
                lambert
            } else {
                0.0
            };
            colour = base * pattern * (0.22 + 0.78 * lit);
            let z = hit.t * d_opt.z;
            let z_noisy = z + cfg.depth_noise * z * z * gaussian(noise);
            if (cfg.depth_min..=cfg.depth_max).contains(&z) {
                depth = z_noisy;
            }
            label = object;
        }
        let rgb = core::array::from_fn(|c| {
            let n = cfg.rgb_noise * gaussian(hash(noise.wrapping_add(c as u64 + 1)));
            let v8 = f32::from(linear_to_srgb(colour[c])) + n;
            v8.round().clamp(0.0, 255.0) as u8
        });
        Pixel { rgb, depth, label }
    }
}

/// Per object: labelled pixels over the pixels its shape covers when alone.
fn visibility(snap: &Snapshot, pose: &Affine3A, cfg: &CameraConfig, labels: &[u8]) -> Vec<f32> {
    let (w, h) = (cfg.width as usize, cfg.height as usize);
    let k = cfg.intrinsics;
    let inverse = pose.inverse();
    let mut fractions = vec![0.0; snap.appearance.len()];
    let objects: Vec<(usize, &crate::world::snapshot::Primitive)> = snap
        .primitives
        .iter()
        .filter_map(|p| match p.tag {
            Tag::Object(i) if i < fractions.len() => Some((i, p)),
            _ => None,
        })
        .collect();
    let results: Vec<(usize, f32)> = objects
        .par_iter()
        .map(|&(i, p)| {
            // Pixel box of the bounding sphere (whole image if it reaches behind the camera).
            let c = inverse.transform_point3a(p.centre);
            let r = p.radius2.sqrt();
            let (u0, v0, u1, v1) = if c.z - r <= 1e-3 {
                (0, 0, w, h)
            } else {
                let z = c.z - r;
                let (fx, fy) = (k.fx as f32, k.fy as f32);
                let (cu, cv) = (fx * c.x / c.z + k.cx as f32, fy * c.y / c.z + k.cy as f32);
                let (ru, rv) = (fx * r / z * 1.5, fy * r / z * 1.5);
                (
                    (cu - ru).floor().clamp(0.0, w as f32) as usize,
                    (cv - rv).floor().clamp(0.0, h as f32) as usize,
                    (cu + ru).ceil().clamp(0.0, w as f32) as usize,
                    (cv + rv).ceil().clamp(0.0, h as f32) as usize,
                )
            };
            let alone = Snapshot {
                primitives: vec![*p],
                appearance: Vec::new(),
            };
            let (mut silhouette, mut seen) = (0u32, 0u32);
            for v in v0..v1 {
                for u in u0..u1 {
                    let dir = pose.matrix3 * Vec3A::from(pixel_direction(&k, u, v));
                    if alone.any(pose.translation, dir, 10.0) {
                        silhouette += 1;
                        if labels[v * w + u] == i as u8 + 1 {
                            seen += 1;
                        }
                    }
                }
            }
            (
                i,
                if silhouette == 0 {
                    0.0
                } else {
                    seen as f32 / silhouette as f32
                },
            )
        })
        .collect();
    for (i, f) in results {
        fractions[i] = f;
    }
    fractions
}

/// The header that describes a frame of `cam` taken at `pose`: the one
/// format the simulator publishes and the tests and benches feed perception.
pub fn frame_header(
    cam: &CameraConfig,
    seq: u64,
    stamp: u64,
    state_seq: u64,
    pose: &DAffine3,
) -> duqim_shared::msg::CameraFrameHeader {
    use duqim_shared::msg::{CameraFrameHeader, Pose};
    CameraFrameHeader {
        seq,
        stamp_ns: stamp,
        joint_state_seq: state_seq,
        depth_min: cam.depth_min,
        depth_max: cam.depth_max,
        ..CameraFrameHeader::rgbd(
            cam.width,
            cam.height,
            cam.intrinsics,
            Pose::from_affine(pose),
        )
    }
}

/// Writes the RGB image as a PNG.
pub fn write_png(frame: &Frame, path: &std::path::Path) -> std::io::Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(file, frame.width, frame.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(std::io::Error::other)?;
    writer
        .write_image_data(&frame.rgb)
        .map_err(std::io::Error::other)?;
    Ok(())
}

#[cfg(test)]
mod tests;
