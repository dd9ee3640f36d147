//! A camera frame read in place from its shared-memory slice.

use duqim_shared::msg::{CameraFrameHeader, FrameLayout};
use glam::{DAffine3, DVec3};

use crate::error::{PerceptionError, Result};

/// Depth (m) within which the eye-in-hand camera sees only its own hand: the
/// fingertips are 13–17 cm in front of it (`panda::CAMERA_IN_TCP`).
pub const SELF_RANGE: f64 = 0.2;

/// A validated view of one RGB-D frame; nothing is copied.
#[derive(Debug, Clone)]
pub struct FrameView<'a> {
    /// The frame's header; private so that it cannot change under the
    /// camera matrix computed from it in [`FrameView::new`].
    header: CameraFrameHeader,
    layout: FrameLayout,
    data: &'a [u8],
    /// `header.camera_pose` as a matrix, once: every base-frame point needs
    /// it, and converting the quaternion per pixel was most of the cost of
    /// a depth profile.
    camera: DAffine3,
}

impl<'a> FrameView<'a> {
    /// Checks `header` against `data` (size, encoding, finite pose and intrinsics).
    pub fn new(header: CameraFrameHeader, data: &'a [u8]) -> Result<Self> {
        let layout = header
            .validate(data.len())
            .map_err(|e| PerceptionError::Frame(e.to_string()))?;
        Ok(Self {
            camera: header.camera_pose.to_affine(),
            header,
            layout,
            data,
        })
    }

    /// The frame's header (intrinsics, camera pose, stamps) as checked.
    pub fn header(&self) -> &CameraFrameHeader {
        &self.header
    }

    /// Width (px).
    pub fn width(&self) -> usize {
        self.layout.width
    }

    /// Height (px).
    pub fn height(&self) -> usize {
        self.layout.height
    }

    /// The RGB8 block, row-major.
    pub fn rgb(&self) -> &'a [u8] {
        &self.data[self.layout.rgb.clone()]
    }

    /// The camera's pose in the base frame (`header.camera_pose`).
    pub fn camera(&self) -> &DAffine3 {
        &self.camera
    }

    /// Depth (m) at (u, v); `None` outside the image, without a reading, or non-finite.
    pub fn depth(&self, u: usize, v: usize) -> Option<f32> {
        self.layout
            .depth_at(self.data, u, v)
            .filter(|d| d.is_finite() && *d > 0.0)
    }

    /// The base-frame point seen at pixel (u, v), if it has depth and lies
    /// beyond [`SELF_RANGE`] (nearer readings are the robot's own fingers).
    pub fn point(&self, u: usize, v: usize) -> Option<DVec3> {
        let z = f64::from(self.depth(u, v)?);
        if z < SELF_RANGE {
            return None;
        }
        let p = self
            .header
            .intrinsics
            .unproject(u as f64 + 0.5, v as f64 + 0.5, z);
        Some(self.camera.transform_point3(p))
    }
}

/// A frame → a network's RGB-D input, planar: R, G, B (0–255) and depth (m),
/// 0 where there is no reading or only the robot's own fingers
/// ([`SELF_RANGE`]), as both the grasp network and an RGB-D Adj-Net take it
/// (`training/grasp/data.py::read_depth` does the same to the training views).
/// `model` names the network in the errors.
pub fn fill_rgbd(
    input: &mut [f32],
    frame: &FrameView<'_>,
    model: &str,
    width: usize,
    height: usize,
) -> Result<()> {
    if frame.width() != width || frame.height() != height {
        return Err(PerceptionError::Frame(format!(
            "frame is {}×{} but {model} takes {width}×{height}; run the camera at that size \
             (duqim-sim --width {width} --height {height})",
            frame.width(),
            frame.height()
        )));
    }
    let n = width * height;
    if input.len() != 4 * n {
        return Err(PerceptionError::Frame(format!(
            "{model} input buffer has {} values, expected {}",
            input.len(),
            4 * n
        )));
    }
    let (rgb, depth) = input.split_at_mut(3 * n);
    for (k, px) in frame.rgb().chunks_exact(3).enumerate() {
        for c in 0..3 {
            rgb[c * n + k] = f32::from(px[c]);
        }
    }
    for v in 0..height {
        for u in 0..width {
            depth[v * width + u] = frame
                .depth(u, v)
                .filter(|&d| f64::from(d) >= SELF_RANGE)
                .unwrap_or(0.0);
        }
    }
    Ok(())
}
