//! What the pictures are made of, as plain numbers: the arm's chain from
//! forward kinematics, the support graph's arrows, a gripper's outline. Kept
//! apart from Rerun so that it can be tested without a recording.

use duqim_shared::MAX_OBJECTS;
use duqim_shared::msg::{BoundingBox, GraspCandidate};
use duqim_shared::panda::Joints;
use duqim_shared::panda::forward;
use glam::{DVec3, Vec3};

/// Relations weaker than this are not drawn: a matrix of 32 objects has
/// 992 entries, nearly all near 0.
pub const MIN_DRAWN: f32 = 0.05;

/// The Panda as a chain of points in the base frame: base, links 1–7, the
/// flange and the TCP (the last point).
pub fn arm_chain(q: &Joints) -> Vec<[f32; 3]> {
    let f = forward(q);
    let mut out = Vec::with_capacity(f.links.len() + 3);
    out.push([0.0; 3]);
    out.extend(f.links.iter().map(|l| l.translation.as_vec3().to_array()));
    out.push(f.flange.translation.as_vec3().to_array());
    out.push(f.tcp.translation.as_vec3().to_array());
    out
}

/// One drawn relation: `from` rests on `to` with probability `p`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// The object on top (row of the matrix).
    pub from: usize,
    /// Its support (column).
    pub to: usize,
    /// `A[from][to]`.
    pub p: f32,
}

/// The relations of the top-left `n × n` of `a` worth drawing, strongest first.
pub fn edges(a: &[[f32; MAX_OBJECTS]; MAX_OBJECTS], n: usize) -> Vec<Edge> {
    let n = n.min(MAX_OBJECTS);
    let mut out: Vec<Edge> = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .filter(|&(i, j)| i != j && a[i][j] >= MIN_DRAWN)
        .map(|(from, to)| Edge {
            from,
            to,
            p: a[from][to],
        })
        .collect();
    out.sort_by(|x, y| y.p.total_cmp(&x.p));
    out
}

/// The centre of an image box (px).
pub fn centre(b: &BoundingBox) -> [f32; 2] {
    [0.5 * (b.x_min + b.x_max), 0.5 * (b.y_min + b.y_max)]
}

/// An arrow's colour by its probability: grey (unlikely) to red (certain).
pub fn edge_colour(p: f32) -> [u8; 3] {
    let t = p.clamp(0.0, 1.0);
    let mix = |lo: f32, hi: f32| (lo + (hi - lo) * t).round() as u8;
    [mix(150.0, 230.0), mix(150.0, 30.0), mix(150.0, 30.0)]
}

/// An object's colour by P(¬ε): red (something surely rests on it) to green (free).
pub fn safe_colour(p: f32) -> [u8; 3] {
    let t = p.clamp(0.0, 1.0);
    [
        (220.0 * (1.0 - t)).round() as u8,
        (60.0 + 140.0 * t).round() as u8,
        60,
    ]
}

/// The Franka Hand at a grasp as three line strips in the base frame: the
/// two fingers (4 cm long, pointing along the approach, TCP z) at the grasp's
/// opening across TCP y, and the palm joining them.
pub fn gripper_outline(g: &GraspCandidate) -> Vec<Vec<[f32; 3]>> {
    let t = g.pose.to_affine();
    let half = f64::from(g.width.max(0.0)) * 0.5;
    let p = |y: f64, z: f64| -> [f32; 3] {
        let v: DVec3 = t.transform_point3(DVec3::new(0.0, y, z));
        v.as_vec3().to_array()
    };
    let finger = 0.04;
    vec![
        vec![p(-half, -finger), p(-half, 0.0)],
        vec![p(half, -finger), p(half, 0.0)],
        vec![
            p(-half, -finger),
            p(half, -finger),
            p(0.0, -finger),
            p(0.0, -finger - 0.05),
        ],
    ]
}

/// A 3-D arrow from `from` to `to` shortened by 10 % at each end so that its
/// head stays visible beside the objects' markers.
pub fn arrow_between(from: [f32; 3], to: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let (a, b) = (Vec3::from_array(from), Vec3::from_array(to));
    let d = b - a;
    ((a + 0.1 * d).to_array(), (0.8 * d).to_array())
}

#[cfg(test)]
mod tests {
    use super::*;
    use duqim_shared::msg::Pose;
    use duqim_shared::panda::READY;

    #[test]
    fn the_chain_ends_at_the_tcp_of_forward_kinematics() {
        let chain = arm_chain(&READY);
        assert_eq!(chain.len(), 10);
        assert_eq!(chain[0], [0.0; 3]);
        let want = forward(&READY).tcp.translation.as_vec3().to_array();
        assert_eq!(chain[9], want);
        // The TCP hangs below the flange at the ready pose (hand pointing down).
        assert!(chain[9][2] < chain[8][2], "{chain:?}");
    }

    #[test]
    fn only_relations_worth_drawing_strongest_first() {
        let mut a = [[0.0; MAX_OBJECTS]; MAX_OBJECTS];
        a[0][1] = 0.9;
        a[2][1] = 0.3;
        a[1][2] = 0.01;
        a[3][3] = 1.0; // a diagonal is never an edge
        a[5][6] = 0.99; // outside n
        let e = edges(&a, 4);
        assert_eq!(
            e,
            vec![
                Edge {
                    from: 0,
                    to: 1,
                    p: 0.9
                },
                Edge {
                    from: 2,
                    to: 1,
                    p: 0.3
                }
            ]
        );
    }

    #[test]
    fn colours_run_from_one_end_to_the_other() {
        assert_eq!(edge_colour(0.0), [150, 150, 150]);
        assert_eq!(edge_colour(1.0), [230, 30, 30]);
        assert_eq!(safe_colour(1.0), [0, 200, 60]);
        assert_eq!(safe_colour(0.0), [220, 60, 60]);
        // NaN cannot reach here (messages are validated), but clamps anyway.
        assert_eq!(edge_colour(7.0), edge_colour(1.0));
    }

    #[test]
    fn the_gripper_opens_to_the_grasp_width_across_tcp_y() {
        let g = GraspCandidate {
            pose: Pose {
                position: [0.5, 0.0, 0.1],
                orientation: [0.0, 0.0, 0.0, 1.0],
            },
            width: 0.06,
            ..Default::default()
        };
        let o = gripper_outline(&g);
        let (a, b) = (o[0][1], o[1][1]);
        assert!(((b[1] - a[1]) - 0.06).abs() < 1e-6, "{a:?} {b:?}");
        assert!((a[0] - 0.5).abs() < 1e-6 && (a[2] - 0.1).abs() < 1e-6);
        // The fingers reach back against the approach (TCP z).
        assert!(o[0][0][2] < a[2]);
    }

    #[test]
    fn arrows_stop_short_of_both_ends() {
        let (o, v) = arrow_between([0.0; 3], [1.0, 0.0, 0.0]);
        assert_eq!(o, [0.1, 0.0, 0.0]);
        assert!((v[0] - 0.8).abs() < 1e-6);
    }
}
