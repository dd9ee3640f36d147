//! Camera frames: a fixed header (the iceoryx2 user header) plus one `[u8]` slice.
//!
//! The slice holds, for [`PixelEncoding::Rgb8Depth32`], `width·height` RGB triplets
//! (row-major, 8 bits each) followed by `width·height` little-endian `f32` depths
//! in metres (0 where nothing was hit). The RGB block is padded to 4 bytes so the
//! depth block is aligned for `f32`.

use iceoryx2::prelude::ZeroCopySend;

use super::{Intrinsics, Pose, assert_layout, wire_enum};
use crate::error::{Error, Result};
use crate::validate;

/// The largest image the camera services carry.
pub const MAX_IMAGE_WIDTH: u32 = 640;
/// The largest image the camera services carry.
pub const MAX_IMAGE_HEIGHT: u32 = 480;

wire_enum! {
    /// How a frame's slice is laid out.
    PixelEncoding {
        /// RGB8 block, then an f32 depth block (m); see the module docs.
        Rgb8Depth32 = 1,
    }
}

/// Where RGB and depth lie inside a frame's slice.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameLayout {
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Byte range of the RGB block.
    pub rgb: core::ops::Range<usize>,
    /// Byte range of the depth block.
    pub depth: core::ops::Range<usize>,
}

impl FrameLayout {
    /// The layout of a `width`×`height` RGB-D frame.
    pub const fn rgbd(width: usize, height: usize) -> Self {
        let pixels = width * height;
        let rgb_end = pixels * 3;
        let depth_start = rgb_end.div_ceil(4) * 4;
        Self {
            width,
            height,
            rgb: 0..rgb_end,
            depth: depth_start..depth_start + pixels * 4,
        }
    }

    /// Bytes the slice needs.
    pub const fn len(&self) -> usize {
        self.depth.end
    }

    /// True for a zero-pixel layout.
    pub const fn is_empty(&self) -> bool {
        self.depth.end == 0
    }

    /// Depth (m) at pixel (u, v) read from `slice`; `None` outside the image.
    pub fn depth_at(&self, slice: &[u8], u: usize, v: usize) -> Option<f32> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let at = self.depth.start + 4 * (v * self.width + u);
        let bytes: [u8; 4] = slice.get(at..at + 4)?.try_into().ok()?;
        Some(f32::from_le_bytes(bytes))
    }
}

/// The largest slice a camera service carries.
pub const MAX_FRAME_BYTES: usize =
    FrameLayout::rgbd(MAX_IMAGE_WIDTH as usize, MAX_IMAGE_HEIGHT as usize).len();

/// The user header of `duqim/v1/camera/frame`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("duqim::v1::CameraFrameHeader")]
pub struct CameraFrameHeader {
    /// Frame counter.
    pub seq: u64,
    /// Monotonic time of exposure (ns).
    pub stamp_ns: u64,
    /// The [`JointState::seq`](super::JointState::seq) at exposure.
    pub joint_state_seq: u64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// [`PixelEncoding`] code.
    pub encoding: u32,
    /// Reserved, zero.
    pub _pad: u32,
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// `base_T_camera`: the optical frame (x right, y down, z forward) in the base frame.
    pub camera_pose: Pose,
    /// Depth range the sensor reports (m); outside it depth reads 0.
    pub depth_min: f32,
    /// See `depth_min`.
    pub depth_max: f32,
}
assert_layout!(CameraFrameHeader, size = 136, align = 8);

impl CameraFrameHeader {
    /// Depth range of [`CameraFrameHeader::rgbd`] (m): a D435's, which the
    /// simulated camera imitates.
    pub const DEPTH_RANGE: (f32, f32) = (0.1, 3.0);

    /// The header of a `width` × `height` RGB-D frame
    /// ([`PixelEncoding::Rgb8Depth32`]) taken at `camera_pose` with
    /// `intrinsics`, depth over [`Self::DEPTH_RANGE`], counters and stamp 0
    /// (the caller sets them).
    pub fn rgbd(width: u32, height: u32, intrinsics: Intrinsics, camera_pose: Pose) -> Self {
        Self {
            seq: 0,
            stamp_ns: 0,
            joint_state_seq: 0,
            width,
            height,
            encoding: PixelEncoding::Rgb8Depth32.code(),
            _pad: 0,
            intrinsics,
            camera_pose,
            depth_min: Self::DEPTH_RANGE.0,
            depth_max: Self::DEPTH_RANGE.1,
        }
    }

    /// Checks the header and that a slice of `slice_len` bytes matches it.
    pub fn validate(&self, slice_len: usize) -> Result<FrameLayout> {
        PixelEncoding::try_from(self.encoding)?;
        validate::image_size(
            ["camera frame width", "camera frame height"],
            self.width,
            self.height,
        )?;
        self.intrinsics.validate()?;
        self.camera_pose.validate()?;
        validate::finite("camera.depth_min", f64::from(self.depth_min))?;
        validate::finite("camera.depth_max", f64::from(self.depth_max))?;
        let layout = FrameLayout::rgbd(self.width as usize, self.height as usize);
        if layout.len() != slice_len {
            return Err(Error::Dimension {
                what: "camera frame slice bytes for its width×height",
                expected: layout.len(),
                got: slice_len,
            });
        }
        Ok(layout)
    }
}

/// `duqim/v1/camera/request`: asks the simulator for one frame now.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("duqim::v1::CameraRequest")]
pub struct CameraRequest {
    /// Requester's counter.
    pub seq: u64,
}
assert_layout!(CameraRequest, size = 8, align = 8);

#[cfg(test)]
mod tests {
    use super::*;

    fn header(w: u32, h: u32) -> CameraFrameHeader {
        CameraFrameHeader::rgbd(w, h, Intrinsics::d435_like(w, h), Pose::IDENTITY)
    }

    #[test]
    fn layout_aligns_depth_and_sizes_the_slice() {
        let l = FrameLayout::rgbd(3, 1);
        assert_eq!(l.rgb, 0..9);
        assert_eq!(l.depth, 12..24);
        assert_eq!(FrameLayout::rgbd(320, 240).len(), 320 * 240 * 7);
        assert_eq!(MAX_FRAME_BYTES, 640 * 480 * 7);
    }

    #[test]
    fn header_validation_catches_mismatched_slices() {
        let h = header(320, 240);
        assert!(h.validate(320 * 240 * 7).is_ok());
        let e = h.validate(100).unwrap_err().to_string();
        assert!(e.contains("expected 537600"), "{e}");
        assert!(header(0, 240).validate(0).is_err());
        assert!(header(1280, 720).validate(1280 * 720 * 7).is_err());
        let e = header(320, 600)
            .validate(320 * 600 * 7)
            .unwrap_err()
            .to_string();
        assert!(e.contains("height") && e.contains("600"), "{e}");
        let mut bad = header(320, 240);
        bad.intrinsics.fx = f64::NAN;
        assert!(bad.validate(320 * 240 * 7).is_err());
    }

    #[test]
    fn depth_reads_back() {
        let l = FrameLayout::rgbd(2, 2);
        let mut buf = vec![0u8; l.len()];
        let at = l.depth.start + 4 * 3;
        buf[at..at + 4].copy_from_slice(&1.25f32.to_le_bytes());
        assert_eq!(l.depth_at(&buf, 1, 1), Some(1.25));
        assert_eq!(l.depth_at(&buf, 2, 0), None);
    }
}
