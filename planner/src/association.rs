//! Object association between views from geometry.
//!
//! Each object's base-frame position (perception back-projects its box with
//! depth, intrinsics and camera pose) is matched to the previous view's by an
//! optimal assignment (Kuhn–Munkres) on distance, gated: pairs farther apart
//! than `gate` stay unmatched, and unmatched objects start fresh.

use glam::DVec3;
use pathfinding::kuhn_munkres::kuhn_munkres_min;
use pathfinding::matrix::Matrix;

/// Distance between two position estimates: height counts half, since a box
/// seen from the side reaches further down the object than one seen from above.
pub fn distance(a: DVec3, b: DVec3) -> f64 {
    let d = a - b;
    (d.x * d.x + d.y * d.y + 0.25 * d.z * d.z).sqrt()
}

/// For each current object, the previous object it is (or `None`).
pub fn associate(prev: &[Option<DVec3>], cur: &[Option<DVec3>], gate: f64) -> Vec<Option<usize>> {
    let n = prev.len().max(cur.len());
    if n == 0 || prev.is_empty() {
        return vec![None; cur.len()];
    }
    // Micrometres as integers; anything beyond the gate costs the same.
    let far = (gate * 1e6) as i64 + 1;
    let cost = |i: usize, j: usize| -> i64 {
        match (
            cur.get(i).copied().flatten(),
            prev.get(j).copied().flatten(),
        ) {
            (Some(a), Some(b)) => ((distance(a, b) * 1e6) as i64).min(far),
            _ => far,
        }
    };
    let weights = Matrix::from_fn(n, n, |(i, j)| cost(i, j));
    let (_, assignment) = kuhn_munkres_min(&weights);
    (0..cur.len())
        .map(|i| {
            let j = assignment[i];
            (j < prev.len() && cost(i, j) < far).then_some(j)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Option<DVec3> {
        Some(DVec3::new(x, y, 0.05))
    }

    #[test]
    fn permuted_and_jittered_objects_are_matched_back() {
        let prev = [p(0.40, 0.00), p(0.50, 0.05), p(0.60, -0.05)];
        let cur = [p(0.602, -0.048), p(0.398, 0.003), p(0.501, 0.049)];
        assert_eq!(
            associate(&prev, &cur, 0.03),
            vec![Some(2), Some(0), Some(1)]
        );
    }

    #[test]
    fn new_and_vanished_objects_stay_unmatched() {
        let prev = [p(0.40, 0.00), p(0.50, 0.05)];
        // Object 0 left, a new one appeared far away; one has no position.
        let cur = [p(0.50, 0.052), p(0.30, 0.20), None];
        assert_eq!(associate(&prev, &cur, 0.03), vec![Some(1), None, None]);
        assert_eq!(associate(&[], &cur, 0.03), vec![None, None, None]);
    }

    #[test]
    fn the_assignment_is_optimal_not_greedy() {
        // Greedy in order would give cur 0 the (tied) prev 0 and leave cur 1 2.5 cm from prev 1.
        let prev = [p(0.50, 0.00), p(0.52, 0.00)];
        let cur = [p(0.51, 0.00), p(0.495, 0.00)];
        assert_eq!(associate(&prev, &cur, 0.03), vec![Some(1), Some(0)]);
    }
}
