//! Perception → planner: what one camera frame shows.

use iceoryx2::prelude::ZeroCopySend;

use super::{Intrinsics, Pose, assert_layout, wire_enum};
use crate::MAX_OBJECTS;
use crate::adjacency::Adjacency;
use crate::error::{Error, Result};
use crate::validate;

/// Class probabilities per object: up to 31 object classes plus "no object" (VMRD's 31 + 1).
pub const MAX_CLASSES: usize = 32;
/// The most grasp candidates one estimate carries.
pub const MAX_GRASPS: usize = 64;

wire_enum! {
    /// Which perception produced an estimate.
    PerceptionBackend {
        /// Adj-Net through ONNX Runtime: what a real robot has.
        AdjNet = 1,
        /// Built from the simulator's ground truth with configurable noise.
        /// An upper bound for experiments, never a real robot's input.
        Oracle = 2,
    }
}

/// An axis-aligned image box (px): `[x_min, y_min, x_max, y_max]` and a score.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("duqim::v1::BoundingBox")]
pub struct BoundingBox {
    /// Left edge (px).
    pub x_min: f32,
    /// Top edge (px).
    pub y_min: f32,
    /// Right edge (px).
    pub x_max: f32,
    /// Bottom edge (px).
    pub y_max: f32,
    /// Probability that this box is an object.
    pub score: f32,
}
assert_layout!(BoundingBox, size = 20, align = 4);

impl BoundingBox {
    /// Box area (px²), 0 for degenerate boxes.
    pub fn area(&self) -> f32 {
        (self.x_max - self.x_min).max(0.0) * (self.y_max - self.y_min).max(0.0)
    }

    /// Intersection over union with `other`.
    pub fn iou(&self, other: &Self) -> f32 {
        let w = (self.x_max.min(other.x_max) - self.x_min.max(other.x_min)).max(0.0);
        let h = (self.y_max.min(other.y_max) - self.y_min.max(other.y_min)).max(0.0);
        let inter = w * h;
        let union = self.area() + other.area() - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }

    /// True if pixel (u, v) lies inside.
    pub fn contains(&self, u: f32, v: f32) -> bool {
        (self.x_min..=self.x_max).contains(&u) && (self.y_min..=self.y_max).contains(&v)
    }
}

/// A parallel-jaw grasp in the image and as a 6-D pose in the base frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("duqim::v1::GraspCandidate")]
pub struct GraspCandidate {
    /// `base_T_tcp` at the grasp: TCP z along the approach (into the object),
    /// fingers closing along TCP y.
    pub pose: Pose,
    /// Grasp centre pixel column.
    pub u: f32,
    /// Grasp centre pixel row.
    pub v: f32,
    /// Gripper angle in the image plane (rad, (-π/2, π/2]).
    pub angle: f32,
    /// Finger opening needed (m).
    pub width: f32,
    /// Grasp quality in [0, 1].
    pub quality: f32,
    /// Index of the object whose box holds the grasp, -1 for none.
    pub object: i32,
    /// Height of the TCP above the surface beside the object (m): how far
    /// the held object may reach below the TCP, so how low it can be set down.
    pub standoff: f32,
    /// Zero.
    pub _pad: u32,
}
assert_layout!(GraspCandidate, size = 88, align = 8);

/// `duqim/v1/perception/scene`: boxes, classes, the adjacency matrix and grasps of one frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("duqim::v1::SceneEstimate")]
pub struct SceneEstimate {
    /// Estimate counter.
    pub seq: u64,
    /// Monotonic time the estimate was published (ns).
    pub stamp_ns: u64,
    /// The [`CameraFrameHeader::seq`](super::CameraFrameHeader::seq) it was made from.
    pub source_frame_seq: u64,
    /// Stamp of that frame (ns).
    pub source_stamp_ns: u64,
    /// `base_T_camera` of that frame.
    pub camera_pose: Pose,
    /// Intrinsics of that frame.
    pub intrinsics: Intrinsics,
    /// [`PerceptionBackend`] code.
    pub backend: u32,
    /// Objects detected, `N_V ≤ MAX_OBJECTS`.
    pub n_objects: u32,
    /// Classes per object including "no object" (last), `≤ MAX_CLASSES`.
    pub n_classes: u32,
    /// Grasp candidates, `≤ MAX_GRASPS`, best first.
    pub n_grasps: u32,
    /// Object boxes; the first `n_objects` are valid.
    pub boxes: [BoundingBox; MAX_OBJECTS],
    /// Class probabilities per object; the first `n_classes` of each row are valid.
    pub class_probs: [[f32; MAX_CLASSES]; MAX_OBJECTS],
    /// `adjacency[i][j]` = P(object i rests directly on object j); top-left `N_V × N_V` valid.
    pub adjacency: [[f32; MAX_OBJECTS]; MAX_OBJECTS],
    /// Grasp candidates; the first `n_grasps` are valid.
    pub grasps: [GraspCandidate; MAX_GRASPS],
    /// Per object: a base-frame point on its visible top surface (m), from depth.
    pub positions: [[f32; 3]; MAX_OBJECTS],
    /// Bit `i` set: `positions[i]` is valid (the box had depth readings).
    pub position_valid: u32,
    /// Reserved, zero.
    pub _pad: u32,
}
assert_layout!(SceneEstimate, size = 14_992, align = 8);

impl SceneEstimate {
    /// An estimate with no objects and no grasps.
    pub fn empty() -> Self {
        Self {
            seq: 0,
            stamp_ns: 0,
            source_frame_seq: 0,
            source_stamp_ns: 0,
            camera_pose: Pose::IDENTITY,
            intrinsics: Intrinsics::default(),
            backend: PerceptionBackend::AdjNet.code(),
            n_objects: 0,
            n_classes: 2,
            n_grasps: 0,
            boxes: [BoundingBox::default(); MAX_OBJECTS],
            class_probs: [[0.0; MAX_CLASSES]; MAX_OBJECTS],
            adjacency: [[0.0; MAX_OBJECTS]; MAX_OBJECTS],
            grasps: [GraspCandidate::default(); MAX_GRASPS],
            positions: [[0.0; 3]; MAX_OBJECTS],
            position_valid: 0,
            _pad: 0,
        }
    }

    /// The base-frame position of object `i`, if perception measured one.
    pub fn position(&self, i: usize) -> Option<[f32; 3]> {
        (i < self.n_objects as usize && i < 32 && self.position_valid & (1 << i) != 0)
            .then(|| self.positions[i])
    }

    /// The valid boxes.
    pub fn boxes(&self) -> &[BoundingBox] {
        &self.boxes[..(self.n_objects as usize).min(MAX_OBJECTS)]
    }

    /// The valid grasp candidates.
    pub fn grasps(&self) -> &[GraspCandidate] {
        &self.grasps[..(self.n_grasps as usize).min(MAX_GRASPS)]
    }

    /// The adjacency matrix as the algebra's type (validated).
    pub fn adjacency(&self) -> Result<Adjacency> {
        Adjacency::from_rows(self.n_objects as usize, &self.adjacency)
    }

    /// Stores `a` as this estimate's matrix and sets `n_objects`.
    pub fn set_adjacency(&mut self, a: &Adjacency) {
        self.n_objects = a.len() as u32;
        self.adjacency = [[0.0; MAX_OBJECTS]; MAX_OBJECTS];
        for i in 0..a.len() {
            self.adjacency[i][..a.len()].copy_from_slice(a.row(i));
        }
    }

    /// Full check: counts within capacity, numbers finite, probabilities in [0, 1].
    pub fn validate(&self) -> Result<()> {
        PerceptionBackend::try_from(self.backend)?;
        let n = self.n_objects as usize;
        capacity("scene.n_objects", n, MAX_OBJECTS)?;
        capacity("scene.n_classes", self.n_classes as usize, MAX_CLASSES)?;
        capacity("scene.n_grasps", self.n_grasps as usize, MAX_GRASPS)?;
        self.camera_pose.validate()?;
        self.intrinsics.validate()?;
        for b in self.boxes() {
            let coords = [b.x_min, b.y_min, b.x_max, b.y_max];
            validate::all_finite_f32("scene.boxes", &coords)?;
            validate::probability("scene.boxes.score", b.score)?;
        }
        for row in &self.class_probs[..n] {
            for &p in &row[..self.n_classes as usize] {
                validate::probability("scene.class_probs", p)?;
            }
        }
        self.adjacency()?;
        for i in 0..n {
            if self.position(i).is_some() {
                validate::all_finite_f32("scene.positions", &self.positions[i])?;
            }
        }
        for g in self.grasps() {
            g.pose.validate()?;
            validate::all_finite_f32("scene.grasps", &[g.u, g.v, g.angle, g.width, g.standoff])?;
            validate::probability("scene.grasps.quality", g.quality)?;
            if g.object < -1 || g.object >= self.n_objects as i32 {
                return Err(Error::OutOfRange {
                    what: "scene.grasps.object",
                    value: f64::from(g.object),
                    min: -1.0,
                    max: f64::from(self.n_objects) - 1.0,
                });
            }
        }
        Ok(())
    }
}

fn capacity(what: &'static str, got: usize, capacity: usize) -> Result<()> {
    if got > capacity {
        Err(Error::Capacity {
            what,
            capacity,
            got,
        })
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_of_known_boxes() {
        let a = BoundingBox {
            x_min: 0.0,
            y_min: 0.0,
            x_max: 2.0,
            y_max: 2.0,
            score: 1.0,
        };
        let b = BoundingBox {
            x_min: 1.0,
            y_min: 0.0,
            x_max: 3.0,
            y_max: 2.0,
            score: 1.0,
        };
        assert!((a.iou(&b) - 2.0 / 6.0).abs() < 1e-6);
        assert_eq!(a.iou(&a), 1.0);
        assert!(a.contains(1.0, 1.0) && !a.contains(2.5, 1.0));
    }

    #[test]
    fn scene_round_trips_its_matrix_and_validates() {
        let mut s = SceneEstimate::empty();
        s.intrinsics = Intrinsics::d435_like(320, 240);
        let a = Adjacency::from_fn(3, |i, j| if i == 0 && j == 1 { 0.9 } else { 0.05 }).unwrap();
        s.set_adjacency(&a);
        assert_eq!(s.adjacency().unwrap(), a);
        assert!(s.validate().is_ok());

        s.adjacency[0][2] = 1.5;
        assert!(matches!(s.validate(), Err(Error::NotAProbability { .. })));
        s.adjacency[0][2] = 0.1;
        s.n_objects = 40;
        assert!(matches!(s.validate(), Err(Error::Capacity { .. })));
        s.n_objects = 3;
        s.n_grasps = 1;
        s.grasps[0].object = 3;
        assert!(s.validate().is_err());
        s.grasps[0].object = 2;
        s.grasps[0].quality = 0.7;
        assert!(s.validate().is_ok());
    }
}
