//! Simulator ground truth. Only the scorer and the clearly labelled oracle
//! perception may subscribe: a real robot has none of this.

use iceoryx2::prelude::ZeroCopySend;

use super::{Pose, assert_layout, wire_enum};
use crate::MAX_OBJECTS;
use crate::error::{Error, Result};

wire_enum! {
    /// Primitive shape of a simulated object.
    ShapeKind {
        /// A cuboid; `half_extents` are its half sizes.
        Box = 1,
        /// A solid cylinder along local z; `half_extents = [r, r, half height]`.
        Cylinder = 2,
        /// A thin cuboid (plate, tray); same parameters as `Box`.
        Plate = 3,
        /// A capsule-like tube or bottle along local z; `[r, r, half height]`.
        Tube = 4,
    }
}

impl ShapeKind {
    /// Every shape, in code order.
    pub const ALL: [Self; 4] = [Self::Box, Self::Cylinder, Self::Plate, Self::Tube];

    /// The shape's name as scene files and episode records spell it.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Box => "box",
            Self::Cylinder => "cylinder",
            Self::Plate => "plate",
            Self::Tube => "tube",
        }
    }
}

/// Flags of [`ObjectTruth::flags`].
pub mod object_flags {
    /// The object breaks or spills when hit too hard.
    pub const FRAGILE: u8 = 1;
    /// The object lies inside the bin.
    pub const IN_BIN: u8 = 2;
    /// The object lies in the drop-off box (cleared).
    pub const CLEARED: u8 = 4;
    /// The object fell outside both containers.
    pub const FELL: u8 = 8;
    /// An impact beyond its fragility broke or spilled it.
    pub const BROKEN: u8 = 16;
    /// The object is held by the gripper.
    pub const HELD: u8 = 32;
}

/// One object's truth.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("duqim::v1::ObjectTruth")]
pub struct ObjectTruth {
    /// `base_T_object`.
    pub pose: Pose,
    /// Shape parameters (m), see [`ShapeKind`].
    pub half_extents: [f64; 3],
    /// Stable id within the episode.
    pub id: u32,
    /// [`ShapeKind`] code.
    pub shape: u32,
    /// Share of the object's silhouette visible in the latest camera frame, [0, 1].
    pub visible_fraction: f32,
    /// [`object_flags`] bits.
    pub flags: u8,
    /// Reserved, zero.
    pub _pad: [u8; 3],
}
assert_layout!(ObjectTruth, size = 96, align = 8);

/// `duqim/v1/sim/ground_truth`: poses, support graph, visibility and events.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("duqim::v1::GroundTruth")]
pub struct GroundTruth {
    /// Simulation tick of this snapshot.
    pub tick: u64,
    /// Simulator time (ns).
    pub stamp_ns: u64,
    /// The camera frame the visibility refers to (0: none yet).
    pub frame_seq: u64,
    /// Objects in the episode (removed ones stay, flagged).
    pub n_objects: u32,
    /// Objects broken or spilled so far.
    pub broken_events: u32,
    /// Objects that fell outside bin and drop-off box so far.
    pub fell_events: u32,
    /// Reserved, zero.
    pub _pad: u32,
    /// Per-object truth; the first `n_objects` are valid.
    pub objects: [ObjectTruth; MAX_OBJECTS],
    /// `support[i][j] = 1` iff object i rests directly on object j.
    pub support: [[u8; MAX_OBJECTS]; MAX_OBJECTS],
}
assert_layout!(GroundTruth, size = 4_136, align = 8);

impl GroundTruth {
    /// No objects.
    pub fn empty() -> Self {
        Self {
            tick: 0,
            stamp_ns: 0,
            frame_seq: 0,
            n_objects: 0,
            broken_events: 0,
            fell_events: 0,
            _pad: 0,
            objects: [ObjectTruth::default(); MAX_OBJECTS],
            support: [[0; MAX_OBJECTS]; MAX_OBJECTS],
        }
    }

    /// The valid objects.
    pub fn objects(&self) -> &[ObjectTruth] {
        &self.objects[..(self.n_objects as usize).min(MAX_OBJECTS)]
    }

    /// True iff object `i` rests directly on object `j`.
    pub fn rests_on(&self, i: usize, j: usize) -> bool {
        i < MAX_OBJECTS && j < MAX_OBJECTS && self.support[i][j] != 0
    }

    /// True iff some object rests directly on `j`: grasping `j` now is an order error.
    pub fn supports_any(&self, j: usize) -> bool {
        // Clamped: a corrupt count must not turn this into billions of looks.
        (0..(self.n_objects as usize).min(MAX_OBJECTS)).any(|i| i != j && self.rests_on(i, j))
    }

    /// Checks counts, codes and poses.
    pub fn validate(&self) -> Result<()> {
        if self.n_objects as usize > MAX_OBJECTS {
            return Err(Error::Capacity {
                what: "ground_truth.n_objects",
                capacity: MAX_OBJECTS,
                got: self.n_objects as usize,
            });
        }
        for o in self.objects() {
            ShapeKind::try_from(o.shape)?;
            o.pose.validate()?;
            crate::validate::all_finite("ground_truth.half_extents", &o.half_extents)?;
            crate::validate::probability("ground_truth.visible_fraction", o.visible_fraction)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `ALL` holds every wire code once, in code order, each with its own name.
    #[test]
    fn every_shape_code_is_listed_once_with_its_own_name() {
        for (i, k) in ShapeKind::ALL.into_iter().enumerate() {
            assert_eq!(ShapeKind::try_from(i as u32 + 1).ok(), Some(k));
        }
        assert!(ShapeKind::try_from(ShapeKind::ALL.len() as u32 + 1).is_err());
        let mut names: Vec<_> = ShapeKind::ALL.iter().map(|k| k.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), ShapeKind::ALL.len());
    }

    #[test]
    fn support_queries() {
        let mut gt = GroundTruth::empty();
        gt.n_objects = 3;
        for o in gt.objects.iter_mut().take(3) {
            o.shape = ShapeKind::Box.code();
        }
        gt.support[0][1] = 1; // 0 on 1
        gt.support[1][2] = 1; // 1 on 2
        assert!(gt.rests_on(0, 1) && !gt.rests_on(1, 0));
        assert!(gt.supports_any(1) && gt.supports_any(2) && !gt.supports_any(0));
        assert!(gt.validate().is_ok());
        gt.objects[2].shape = 9;
        assert!(gt.validate().is_err());
    }
}
