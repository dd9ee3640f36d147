//! Poses and camera intrinsics as plain arrays (glam types are not `ZeroCopySend`).

use glam::{DAffine3, DMat3, DQuat, DVec3};
use iceoryx2::prelude::ZeroCopySend;

use super::assert_layout;
use crate::error::Result;
use crate::validate;

/// A rigid transform `parent_T_child`: position in metres, unit quaternion `[x, y, z, w]`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("duqim::v1::Pose")]
pub struct Pose {
    /// Translation of the child origin, in the parent frame (m).
    pub position: [f64; 3],
    /// Rotation from child to parent as a unit quaternion `[x, y, z, w]`.
    pub orientation: [f64; 4],
}
assert_layout!(Pose, size = 56, align = 8);

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Self = Self {
        position: [0.0; 3],
        orientation: [0.0, 0.0, 0.0, 1.0],
    };

    /// From a glam affine (its linear part must be a rotation).
    pub fn from_affine(t: &DAffine3) -> Self {
        let q = DQuat::from_mat3(&t.matrix3).normalize();
        Self {
            position: t.translation.to_array(),
            orientation: q.to_array(),
        }
    }

    /// As a glam affine. Does not validate; see [`Pose::validate`].
    pub fn to_affine(&self) -> DAffine3 {
        DAffine3::from_rotation_translation(
            DQuat::from_array(self.orientation).normalize(),
            DVec3::from_array(self.position),
        )
    }

    /// Rejects NaN/Inf and quaternions that are not unit length (tolerance 1e-6).
    pub fn validate(&self) -> Result<()> {
        validate::all_finite("pose.position", &self.position)?;
        validate::all_finite("pose.orientation", &self.orientation)?;
        let norm = DQuat::from_array(self.orientation).length();
        validate::in_range("pose.orientation norm", norm, 1.0 - 1e-6, 1.0 + 1e-6)?;
        Ok(())
    }
}

/// Pinhole intrinsics of the rectified image (pixels). The optical frame is
/// x right, y down, z forward; pixel (u, v) = (fx·x/z + cx, fy·y/z + cy).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("duqim::v1::Intrinsics")]
pub struct Intrinsics {
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
}
assert_layout!(Intrinsics, size = 32, align = 8);

impl Intrinsics {
    /// RealSense D435-like colour intrinsics scaled to `width`×`height`
    /// (69°×42° field of view at 16:9 becomes about 60° horizontal at 4:3).
    pub fn d435_like(width: u32, height: u32) -> Self {
        // 615 px focal length at 640×480 is the D435 colour sensor's typical value.
        let f = 615.0 * f64::from(width) / 640.0;
        Self {
            fx: f,
            fy: f,
            cx: f64::from(width) / 2.0,
            cy: f64::from(height) / 2.0,
        }
    }

    /// Back-projects pixel (u, v) at depth `z` (m) into the optical frame.
    pub fn unproject(&self, u: f64, v: f64, z: f64) -> DVec3 {
        DVec3::new((u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z)
    }

    /// Projects an optical-frame point into pixels; `None` behind the camera.
    pub fn project(&self, p: DVec3) -> Option<(f64, f64)> {
        (p.z > 1e-9).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// Rejects non-finite or non-positive focal lengths.
    pub fn validate(&self) -> Result<()> {
        validate::in_range("intrinsics.fx", self.fx, 1e-3, 1e6)?;
        validate::in_range("intrinsics.fy", self.fy, 1e-3, 1e6)?;
        validate::finite("intrinsics.cx", self.cx)?;
        validate::finite("intrinsics.cy", self.cy)?;
        Ok(())
    }
}

/// `base_T_camera` of a camera at `eye` looking at `target` (optical frame:
/// z forward, x right, image rows running downwards, i.e. optical y towards
/// −z of the base where possible).
pub fn look_at(eye: DVec3, target: DVec3) -> DAffine3 {
    let z = (target - eye).normalize();
    let side = z.cross(DVec3::Z);
    let x = if side.length() > 1e-6 {
        side.normalize()
    } else {
        DVec3::NEG_Y
    };
    let y = z.cross(x);
    DAffine3 {
        matrix3: DMat3::from_cols(x, y, z),
        translation: eye,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trips_through_affine() {
        let t = DAffine3::from_rotation_translation(
            DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -1.2, 2.0),
            DVec3::new(0.4, -0.1, 0.7),
        );
        let back = Pose::from_affine(&t).to_affine();
        assert!(back.abs_diff_eq(t, 1e-12));
        assert!(Pose::from_affine(&t).validate().is_ok());
    }

    #[test]
    fn pose_validation_rejects_bad_quaternions_and_nan() {
        let mut p = Pose::IDENTITY;
        p.orientation = [0.0, 0.0, 0.0, 2.0];
        assert!(p.validate().is_err());
        p = Pose::IDENTITY;
        p.position[1] = f64::NAN;
        assert!(p.validate().is_err());
    }

    #[test]
    fn projection_inverts_unprojection() {
        let k = Intrinsics::d435_like(320, 240);
        let p = k.unproject(100.0, 50.0, 0.8);
        let (u, v) = k.project(p).unwrap();
        assert!((u - 100.0).abs() < 1e-9 && (v - 50.0).abs() < 1e-9);
        assert!(k.project(DVec3::new(0.0, 0.0, -1.0)).is_none());
    }
}
