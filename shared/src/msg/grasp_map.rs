//! Perception → planner: the grasp network's maps of one frame.
//!
//! A header (the iceoryx2 user header) plus one `[f32]` slice holding
//! [`MAP_PLANES`] row-major planes of `width·height` values: grasp quality in
//! [0, 1], cos 2θ, sin 2θ (θ the image angle of the closing direction) and
//! the opening in units of [`WIDTH_SCALE`](crate::grasp::WIDTH_SCALE) metres.

use iceoryx2::prelude::ZeroCopySend;

use super::{Intrinsics, MAX_IMAGE_HEIGHT, MAX_IMAGE_WIDTH, Pose, assert_layout};
use crate::error::{Error, Result};
use crate::grasp::MAP_PLANES;
use crate::validate;

/// The largest slice (f32 values) the grasp map service carries.
pub const MAX_GRASP_MAP_VALUES: usize =
    MAP_PLANES * MAX_IMAGE_WIDTH as usize * MAX_IMAGE_HEIGHT as usize;

/// The planes of a grasp map, in slice order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspPlane {
    /// Grasp quality in [0, 1].
    Quality = 0,
    /// cos 2θ.
    Cos2 = 1,
    /// sin 2θ.
    Sin2 = 2,
    /// Opening / `WIDTH_SCALE`.
    Width = 3,
}

/// The user header of `duqim/v1/perception/grasp_maps`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("duqim::v1::GraspMapHeader")]
pub struct GraspMapHeader {
    /// Map counter.
    pub seq: u64,
    /// Monotonic time the maps were published (ns).
    pub stamp_ns: u64,
    /// The camera frame they were computed from.
    pub source_frame_seq: u64,
    /// Stamp of that frame (ns).
    pub source_stamp_ns: u64,
    /// Map width (px), the frame's.
    pub width: u32,
    /// Map height (px), the frame's.
    pub height: u32,
    /// Planes in the slice, [`MAP_PLANES`].
    pub planes: u32,
    /// Reserved, zero.
    pub _pad: u32,
    /// `base_T_camera` of that frame.
    pub camera_pose: Pose,
    /// Intrinsics of that frame.
    pub intrinsics: Intrinsics,
}
assert_layout!(GraspMapHeader, size = 136, align = 8);

impl GraspMapHeader {
    /// Values the slice holds for this header (saturating: a corrupt header
    /// cannot overflow, and no slice is that long).
    pub fn values(&self) -> usize {
        (self.planes as usize)
            .saturating_mul(self.width as usize)
            .saturating_mul(self.height as usize)
    }

    /// Checks the header and that a slice of `len` values matches it.
    pub fn validate(&self, len: usize) -> Result<()> {
        validate::image_size(
            ["grasp map width", "grasp map height"],
            self.width,
            self.height,
        )?;
        if self.planes as usize != MAP_PLANES {
            return Err(Error::Dimension {
                what: "grasp map planes",
                expected: MAP_PLANES,
                got: self.planes as usize,
            });
        }
        self.intrinsics.validate()?;
        self.camera_pose.validate()?;
        if self.values() != len {
            return Err(Error::Dimension {
                what: "grasp map slice values for its width×height×planes",
                expected: self.values(),
                got: len,
            });
        }
        Ok(())
    }

    /// The `plane` of a validated slice.
    pub fn plane<'a>(&self, slice: &'a [f32], plane: GraspPlane) -> &'a [f32] {
        let n = (self.width as usize).saturating_mul(self.height as usize);
        let k = plane as usize;
        slice
            .get(k.saturating_mul(n)..(k + 1).saturating_mul(n))
            .unwrap_or(&[])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_checks_its_slice_and_finds_its_planes() {
        let h = GraspMapHeader {
            width: 4,
            height: 2,
            planes: MAP_PLANES as u32,
            camera_pose: Pose::IDENTITY,
            intrinsics: Intrinsics::d435_like(4, 2),
            ..Default::default()
        };
        assert!(h.validate(32).is_ok());
        let e = h.validate(31).unwrap_err().to_string();
        assert!(e.contains("expected 32"), "{e}");
        assert!(GraspMapHeader { planes: 3, ..h }.validate(24).is_err());
        assert!(GraspMapHeader { width: 0, ..h }.validate(0).is_err());
        let e = GraspMapHeader { height: 481, ..h }
            .validate(4 * 4 * 481)
            .unwrap_err()
            .to_string();
        assert!(e.contains("height") && e.contains("481"), "{e}");
        let mut bad = h;
        bad.intrinsics.fy = f64::INFINITY;
        assert!(bad.validate(32).is_err());
        let slice: Vec<f32> = (0..32).map(|i| i as f32).collect();
        assert_eq!(h.plane(&slice, GraspPlane::Sin2), &slice[16..24]);
        assert_eq!(h.plane(&slice, GraspPlane::Width)[7], 31.0);
    }
}
