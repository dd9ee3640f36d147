//! Forward kinematics and the geometric Jacobian (modified DH, Craig's convention).

use core::f64::consts::{FRAC_PI_2, FRAC_PI_4};

use glam::{DAffine3, DMat3, DVec3};

use super::{JOINTS, Joints};

/// Modified DH parameters per joint `i`: `(a_{i−1}, d_i, α_{i−1})` (m, m, rad),
/// Franka's published table. Frame `i` = RotX(α)·TransX(a)·RotZ(q_i)·TransZ(d).
pub const DH: [(f64, f64, f64); JOINTS] = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -FRAC_PI_2),
    (0.0, 0.316, FRAC_PI_2),
    (0.0825, 0.0, FRAC_PI_2),
    (-0.0825, 0.384, -FRAC_PI_2),
    (0.0, 0.0, FRAC_PI_2),
    (0.088, 0.0, FRAC_PI_2),
];

/// Flange offset along link 7's z (m).
pub const FLANGE_D: f64 = 0.107;
/// Franka Hand TCP offset beyond the flange along z (m).
pub const TCP_D: f64 = 0.1034;
/// Franka Hand rotation about the flange z (rad).
pub const TCP_YAW: f64 = -FRAC_PI_4;

/// A geometric Jacobian at the TCP in the base frame: one column per joint,
/// `[v_x, v_y, v_z, ω_x, ω_y, ω_z]`.
pub type Jacobian = [[f64; 6]; JOINTS];

/// `(sin α_{i−1}, cos α_{i−1})` of [`DH`], written out exactly (α ∈ {0, ±π/2}).
const ALPHA_SIN_COS: [(f64, f64); JOINTS] = [
    (0.0, 1.0),
    (-1.0, 0.0),
    (1.0, 0.0),
    (1.0, 0.0),
    (-1.0, 0.0),
    (1.0, 0.0),
    (1.0, 0.0),
];

/// `parent_T_child` for modified-DH step `i` at joint angle with sine `s`, cosine `c`.
#[inline]
pub(crate) fn dh_step(i: usize, s: f64, c: f64) -> DAffine3 {
    let (a, d, _) = DH[i];
    let (sa, ca) = ALPHA_SIN_COS[i];
    DAffine3 {
        matrix3: DMat3::from_cols(
            DVec3::new(c, s * ca, s * sa),
            DVec3::new(-s, c * ca, c * sa),
            DVec3::new(0.0, -sa, ca),
        ),
        translation: DVec3::new(a, -sa * d, ca * d),
    }
}

/// Where the eye-in-hand camera's optical frame sits in the TCP frame (m): to
/// the side of the fingers (along TCP x, across the closing direction) and
/// behind them, looking along the approach (optical axes = TCP axes).
///
/// 8.5 cm to the side, so that neither the hand's housing nor its fingers,
/// at any opening, enter the image (the D435-like camera's 55° across): the
/// networks learned from views without the robot, and at 6.5 cm the housing
/// filled the image's edge on that side and the fingers its two corners there,
/// over the tops of tall objects by the bin's wall (`results/grasp_changes.md`,
/// "The hand out of its camera's view").
pub const CAMERA_IN_TCP: [f64; 3] = [0.085, 0.0, -0.13];

/// `flange_T_optical` of the eye-in-hand camera.
pub fn flange_to_camera() -> DAffine3 {
    flange_to_tcp() * DAffine3::from_translation(DVec3::from_array(CAMERA_IN_TCP))
}

/// `base_T_optical` of the eye-in-hand camera at joint positions `q`.
pub fn camera_pose(q: &Joints) -> DAffine3 {
    forward(q).flange * flange_to_camera()
}

/// `flange_T_tcp` of the Franka Hand.
pub fn flange_to_tcp() -> DAffine3 {
    DAffine3::from_rotation_translation(
        glam::DQuat::from_rotation_z(TCP_YAW),
        DVec3::new(0.0, 0.0, TCP_D),
    )
}

/// Every frame of the arm in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkPoses {
    /// `base_T_link_i` for links 1..=7 (index 0 is link 1).
    pub links: [DAffine3; JOINTS],
    /// `base_T_flange` (panda_link8).
    pub flange: DAffine3,
    /// `base_T_tcp` (Franka Hand).
    pub tcp: DAffine3,
}

/// Forward kinematics of every link, the flange and the TCP.
pub fn forward(q: &Joints) -> LinkPoses {
    let mut links = [DAffine3::IDENTITY; JOINTS];
    let mut t = DAffine3::IDENTITY;
    for i in 0..JOINTS {
        let (s, c) = q[i].sin_cos();
        t *= dh_step(i, s, c);
        links[i] = t;
    }
    let flange = t * DAffine3::from_translation(DVec3::new(0.0, 0.0, FLANGE_D));
    let tcp = flange * flange_to_tcp();
    LinkPoses { links, flange, tcp }
}

/// `base_T_tcp` only.
pub fn tcp_pose(q: &Joints) -> DAffine3 {
    forward(q).tcp
}

/// The geometric Jacobian at the TCP: column `i` is `[z_i × (p − o_i); z_i]`.
pub fn jacobian(q: &Joints) -> Jacobian {
    let f = forward(q);
    jacobian_from(&f)
}

/// The Jacobian from already computed link poses.
pub(crate) fn jacobian_from(f: &LinkPoses) -> Jacobian {
    let p = f.tcp.translation;
    core::array::from_fn(|i| {
        let z = f.links[i].matrix3.z_axis;
        let o = f.links[i].translation;
        let v = z.cross(p - o);
        [v.x, v.y, v.z, z.x, z.y, z.z]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::{READY, limits};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Franka's documented "ready" pose puts the Hand's TCP at
    /// (0.3069, 0, 0.4869) m pointing straight down (FCI docs / franka_ros
    /// `O_T_EE` at `ready`), and the all-zero pose puts the flange at
    /// (0.088, 0, 0.926) m (the DH table summed: 0.333 + 0.316 + 0.384 − 0.107).
    #[test]
    fn fk_matches_published_poses() {
        let f = forward(&READY);
        let p = f.tcp.translation;
        assert!((p - DVec3::new(0.3069, 0.0, 0.4869)).length() < 5e-4, "{p}");
        // Pointing down: TCP z is −base z; fingers close along ±base y.
        assert!((f.tcp.matrix3.z_axis - DVec3::NEG_Z).length() < 1e-9);
        assert!(f.tcp.matrix3.x_axis.abs_diff_eq(DVec3::X, 1e-9));
        let zero = forward(&[0.0; JOINTS]);
        let p = zero.flange.translation;
        assert!((p - DVec3::new(0.088, 0.0, 0.926)).length() < 1e-9, "{p}");
        // Link 1 sits 0.333 m above the base.
        assert!((zero.links[0].translation.z - 0.333).abs() < 1e-12);
    }

    #[test]
    fn exact_alpha_table_matches_dh() {
        for (i, &(_, _, alpha)) in DH.iter().enumerate() {
            let (s, c) = ALPHA_SIN_COS[i];
            assert!((alpha.sin() - s).abs() < 1e-15 && (alpha.cos() - c).abs() < 1e-15);
        }
    }

    #[test]
    fn rotations_stay_orthonormal() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..100 {
            let q: Joints =
                core::array::from_fn(|i| rng.random_range(limits::Q_MIN[i]..limits::Q_MAX[i]));
            let r = forward(&q).tcp.matrix3;
            assert!((r * r.transpose()).abs_diff_eq(DMat3::IDENTITY, 1e-12));
            assert!((r.determinant() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn jacobian_matches_finite_differences_of_fk() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let h = 1e-6;
        for _ in 0..50 {
            let q: Joints =
                core::array::from_fn(|i| rng.random_range(limits::Q_MIN[i]..limits::Q_MAX[i]));
            let j = jacobian(&q);
            let t0 = tcp_pose(&q);
            for i in 0..JOINTS {
                let mut qp = q;
                qp[i] += h;
                let mut qm = q;
                qm[i] -= h;
                let (tp, tm) = (tcp_pose(&qp), tcp_pose(&qm));
                let v = (tp.translation - tm.translation) / (2.0 * h);
                // Angular velocity from dR·Rᵀ (skew-symmetric).
                let dr = (tp.matrix3 - tm.matrix3) * (1.0 / (2.0 * h));
                let w = dr * t0.matrix3.transpose();
                let omega = DVec3::new(w.y_axis.z, w.z_axis.x, w.x_axis.y);
                let col = j[i];
                assert!((v - DVec3::new(col[0], col[1], col[2])).length() < 1e-7);
                assert!((omega - DVec3::new(col[3], col[4], col[5])).length() < 1e-7);
            }
        }
    }
}
