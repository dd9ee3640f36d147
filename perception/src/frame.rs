//! A camera frame read in place from its shared-memory slice.

use duqim_shared::msg::{CameraFrameHeader, FrameLayout};
use glam::{DAffine3, DVec3};

use crate::error::{PerceptionError, Result};

/// Depth (m) within which the eye-in-hand camera could see only its own hand:
/// the fingertips are 13–17 cm in front of it. The standard mount
/// (`panda::CAMERA_IN_TCP`) keeps the hand out of view; a mount that sees it
/// gets no reading from it.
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
        self.layout.depth_at(self.data, u, v).and_then(reading)
    }

    /// Every pixel's depth (m), row-major, each as [`FrameView::depth`]
    /// reads it: one pass over the depth block, for the readers that take the
    /// whole image (a network's input).
    pub fn depths(&self) -> impl ExactSizeIterator<Item = Option<f32>> + 'a {
        // `new` checked the slice against the layout, so the block is whole.
        self.data[self.layout.depth.clone()]
            .chunks_exact(4)
            .map(|b| reading(f32::from_le_bytes([b[0], b[1], b[2], b[3]])))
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

/// A depth value as a reading: `None` for no return (0), negative or non-finite.
fn reading(d: f32) -> Option<f32> {
    (d.is_finite() && d > 0.0).then_some(d)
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
    for (out, d) in depth.iter_mut().zip(frame.depths()) {
        *out = d.filter(|&d| f64::from(d) >= SELF_RANGE).unwrap_or(0.0);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use duqim_shared::msg::{Intrinsics, Pose};

    /// A 5×3 frame whose depth block holds readings, none, NaN, Inf and
    /// the hand's own fingers, pixel by pixel.
    fn frame_bytes() -> (CameraFrameHeader, Vec<u8>) {
        let (w, h) = (5usize, 3usize);
        let layout = FrameLayout::rgbd(w, h);
        let mut bytes = vec![0u8; layout.len()];
        let values = [0.5, 0.0, f32::NAN, f32::INFINITY, 0.15, -1.0, 0.9];
        for k in 0..w * h {
            let d = values[k % values.len()] + if k >= values.len() { 0.01 } else { 0.0 };
            let at = layout.depth.start + 4 * k;
            bytes[at..at + 4].copy_from_slice(&d.to_le_bytes());
            bytes[3 * k] = k as u8;
        }
        let (w, h) = (w as u32, h as u32);
        let header = CameraFrameHeader::rgbd(w, h, Intrinsics::d435_like(w, h), Pose::IDENTITY);
        (header, bytes)
    }

    #[test]
    fn the_whole_depth_block_reads_as_each_pixel_does() {
        let (header, bytes) = frame_bytes();
        let frame = FrameView::new(header, &bytes).unwrap();
        let all: Vec<_> = frame.depths().collect();
        assert_eq!(all.len(), 15);
        for v in 0..3 {
            for u in 0..5 {
                assert_eq!(all[v * 5 + u], frame.depth(u, v), "pixel ({u}, {v})");
            }
        }
        assert!(all.iter().flatten().all(|d| d.is_finite() && *d > 0.0));
        assert_eq!(all.iter().flatten().count(), 8, "{all:?}");
    }

    #[test]
    fn a_network_input_has_no_depth_where_there_is_no_reading_or_only_the_hand() {
        let (header, bytes) = frame_bytes();
        let frame = FrameView::new(header, &bytes).unwrap();
        let mut input = vec![-1.0f32; 4 * 15];
        fill_rgbd(&mut input, &frame, "test", 5, 3).unwrap();
        let (rgb, depth) = input.split_at(45);
        assert_eq!(rgb[..15], (0..15).map(|k| k as f32).collect::<Vec<_>>()[..]);
        for (k, &d) in depth.iter().enumerate() {
            let want = frame
                .depth(k % 5, k / 5)
                .filter(|&d| f64::from(d) >= SELF_RANGE)
                .unwrap_or(0.0);
            assert_eq!(d, want, "pixel {k}");
        }
        assert!(depth.contains(&0.5) && depth.contains(&0.0));
        assert!(!depth.iter().any(|&d| d > 0.0 && f64::from(d) < SELF_RANGE));
        let short = fill_rgbd(&mut input[..10], &frame, "test", 5, 3).unwrap_err();
        assert!(short.to_string().contains("expected 60"), "{short}");
    }
}
