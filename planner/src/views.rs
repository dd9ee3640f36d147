//! Candidate viewpoints around the bin and their information-gain estimate.
//!
//! The candidates are a ring of camera poses looking into the bin from
//! several azimuths and elevations, kept only when the arm reaches them. A
//! view's value is the uncertainty it would look at, from a direction unlike
//! the ones already used: Σ over object pairs seen from it of
//! (H(A_ij) + H(A_ji)) · novelty, with novelty = (1 − cos angle)/2 to the
//! nearest direction already observed.

use duqim_shared::adjacency::{Adjacency, binary_entropy_from_log};
use duqim_shared::msg::{Intrinsics, look_at};
use duqim_shared::panda::{Joints, READY};
use glam::{DAffine3, DVec3};

use crate::workcell::{Workcell, camera_joints};

/// One reachable viewpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewpoint {
    /// Joints that put the camera there.
    pub q: Joints,
    /// `base_T_camera`.
    pub camera: DAffine3,
}

/// The reachable ring of views into `cell`'s bin.
pub fn candidate_views(cell: &Workcell) -> Vec<Viewpoint> {
    let target = cell.bin.centre + DVec3::new(0.0, 0.0, 0.03);
    let mut out = Vec::new();
    for elevation in [55.0f64, 70.0] {
        for k in 0..8 {
            let azimuth = (k as f64 * 45.0).to_radians();
            let el = elevation.to_radians();
            let eye = target
                + 0.45 * DVec3::new(el.cos() * azimuth.cos(), el.cos() * azimuth.sin(), el.sin());
            if let Ok(q) = camera_joints(eye, target, &READY) {
                out.push(Viewpoint {
                    q,
                    camera: look_at(eye, target),
                });
            }
        }
    }
    out
}

fn entropy(p: f32) -> f32 {
    binary_entropy_from_log(p.clamp(1e-6, 1.0 - 1e-6).ln())
}

/// Whether a base-frame point projects inside a `width`×`height` image from `camera`.
pub fn sees(camera: &DAffine3, k: &Intrinsics, width: u32, height: u32, p: DVec3) -> bool {
    let c = camera.inverse().transform_point3(p);
    k.project(c)
        .is_some_and(|(u, v)| u >= 0.0 && v >= 0.0 && u < f64::from(width) && v < f64::from(height))
}

/// The information-gain estimate of viewing from `view`.
///
/// `positions[i]` is object i's base-frame position (`None`: unknown, never
/// counted), `observed` the camera positions already used for this matrix.
pub fn information_gain(
    view: &Viewpoint,
    a: &Adjacency,
    positions: &[Option<DVec3>],
    observed: &[DVec3],
    k: &Intrinsics,
    size: (u32, u32),
) -> f32 {
    let eye = view.camera.translation;
    let mut gain = 0.0f32;
    for i in 0..a.len() {
        for j in i + 1..a.len() {
            let (Some(pi), Some(pj)) = (positions[i], positions[j]) else {
                continue;
            };
            let h = entropy(a.get(i, j)) + entropy(a.get(j, i));
            if h < 1e-3 {
                continue;
            }
            if !sees(&view.camera, k, size.0, size.1, pi)
                || !sees(&view.camera, k, size.0, size.1, pj)
            {
                continue;
            }
            let mid = 0.5 * (pi + pj);
            let d = (mid - eye).normalize();
            let novelty = observed
                .iter()
                .map(|o| 0.5 * (1.0 - (mid - *o).normalize().dot(d)))
                .fold(1.0f64, f64::min);
            gain += h * novelty as f32;
        }
    }
    gain
}

/// The best view not in `used` (indices into `views`); `None` if all are used.
pub fn best_view(
    views: &[Viewpoint],
    used: &[usize],
    a: &Adjacency,
    positions: &[Option<DVec3>],
    observed: &[DVec3],
    k: &Intrinsics,
    size: (u32, u32),
) -> Option<usize> {
    (0..views.len())
        .filter(|i| !used.contains(i))
        .map(|i| {
            (
                i,
                information_gain(&views[i], a, positions, observed, k, size),
            )
        })
        .max_by(|x, y| x.1.total_cmp(&y.1).then(y.0.cmp(&x.0)))
        .map(|(i, _)| i)
}
