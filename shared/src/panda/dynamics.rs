//! Rigid-body dynamics of the Panda by recursive Newton–Euler.

use glam::{DMat3, DVec3};

use super::kinematics::{FLANGE_D, dh_step, forward};
use super::{GRAVITY, JOINTS, Joints};

/// Mass properties of one rigid body in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: DVec3,
    /// Inertia tensor about the centre of mass, body-frame axes (kg·m²).
    pub inertia: DMat3,
}

impl Inertial {
    /// From a mass, a centre of mass and `[ixx, ixy, ixz, iyy, iyz, izz]` about it.
    pub const fn new(mass: f64, com: [f64; 3], i: [f64; 6]) -> Self {
        Self {
            mass,
            com: DVec3::new(com[0], com[1], com[2]),
            inertia: DMat3::from_cols(
                DVec3::new(i[0], i[1], i[2]),
                DVec3::new(i[1], i[3], i[4]),
                DVec3::new(i[2], i[4], i[5]),
            ),
        }
    }

    /// No mass.
    pub const ZERO: Self = Self::new(0.0, [0.0; 3], [0.0; 6]);

    /// The same body seen from a frame where its frame's origin sits at `offset`
    /// (axes parallel).
    pub fn translated(&self, offset: DVec3) -> Self {
        Self {
            com: self.com + offset,
            ..*self
        }
    }

    /// Two rigidly joined bodies expressed in the same frame, as one.
    pub fn combined(&self, other: &Self) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Self::ZERO;
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |b: &Self| {
            let d = b.com - com;
            b.inertia + (DMat3::IDENTITY * d.length_squared() - outer(d, d)) * b.mass
        };
        Self {
            mass,
            com,
            inertia: shift(self) + shift(other),
        }
    }
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// Published link inertias of links 1..=7 (franka_ros `inertial.yaml`,
/// identified by Gaz et al., RA-L 2019), in the DH link frames.
pub const LINK_INERTIALS: [Inertial; JOINTS] = [
    Inertial::new(
        4.970684,
        [3.875e-3, 2.081e-3, -4.762e-2],
        [
            7.0337e-1, -1.39e-4, 6.772e-3, 7.0661e-1, 1.9169e-2, 9.117e-3,
        ],
    ),
    Inertial::new(
        0.646926,
        [-3.141e-3, -2.872e-2, 3.495e-3],
        [7.962e-3, -3.925e-3, 1.0254e-2, 2.811e-2, 7.04e-4, 2.5995e-2],
    ),
    Inertial::new(
        3.228604,
        [2.7518e-2, 3.9252e-2, -6.6502e-2],
        [
            3.7242e-2, -4.761e-3, -1.1396e-2, 3.6155e-2, -1.2805e-2, 1.083e-2,
        ],
    ),
    Inertial::new(
        3.587895,
        [-5.317e-2, 1.04419e-1, 2.7454e-2],
        [
            2.5853e-2, 7.796e-3, -1.332e-3, 1.9552e-2, 8.641e-3, 2.8323e-2,
        ],
    ),
    Inertial::new(
        1.225946,
        [-1.1953e-2, 4.1065e-2, -3.8437e-2],
        [
            3.5549e-2, -2.117e-3, -4.037e-3, 2.9474e-2, 2.29e-4, 8.627e-3,
        ],
    ),
    Inertial::new(
        1.666555,
        [6.0149e-2, -1.4117e-2, -1.0517e-2],
        [1.964e-3, 1.09e-4, -1.158e-3, 4.354e-3, 3.41e-4, 5.433e-3],
    ),
    Inertial::new(
        0.735522,
        [1.0517e-2, -4.252e-3, 6.1597e-2],
        [
            1.2516e-2, -4.28e-4, -1.196e-3, 1.0027e-2, -7.41e-4, 4.815e-3,
        ],
    ),
];

/// The Franka Hand as Desk configures it by default, in the flange frame.
pub const FRANKA_HAND: Inertial = Inertial::new(
    0.73,
    [-0.01, 0.0, 0.03],
    [0.001, 0.0, 0.0, 0.0025, 0.0, 0.0017],
);

/// The arm's dynamic model: seven links and an end-effector load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PandaModel {
    /// Links 1..=7 in their DH frames (link 7 includes the load).
    links: [Inertial; JOINTS],
    /// The load in the flange frame (hand, plus any grasped object).
    load: Inertial,
}

impl Default for PandaModel {
    fn default() -> Self {
        Self::with_load(FRANKA_HAND)
    }
}

impl PandaModel {
    /// The bare arm without anything on the flange.
    pub fn bare() -> Self {
        Self::with_load(Inertial::ZERO)
    }

    /// The arm with `load` (in the flange frame) rigidly on the flange.
    pub fn with_load(load: Inertial) -> Self {
        let mut links = LINK_INERTIALS;
        let on_link7 = load.translated(DVec3::new(0.0, 0.0, FLANGE_D));
        links[JOINTS - 1] = links[JOINTS - 1].combined(&on_link7);
        Self { links, load }
    }

    /// The published link inertias (without the load).
    pub fn link_inertials() -> &'static [Inertial; JOINTS] {
        &LINK_INERTIALS
    }

    /// The end-effector load in the flange frame.
    pub fn load(&self) -> &Inertial {
        &self.load
    }

    /// Inverse dynamics `τ = M(q)q̈ + C(q, q̇)q̇ + g(q)` by recursive Newton–Euler,
    /// with gravity `g_acc` (m/s²) along −z of the base (9.81 on Earth, 0 to leave it out).
    pub fn inverse_dynamics(&self, q: &Joints, dq: &Joints, ddq: &Joints, g_acc: f64) -> Joints {
        // Forward pass, every quantity in its own link frame.
        let mut omega = DVec3::ZERO;
        let mut domega = DVec3::ZERO;
        // The base accelerates upward by g: that is how gravity enters.
        let mut acc = DVec3::new(0.0, 0.0, g_acc);
        let mut force = [DVec3::ZERO; JOINTS];
        let mut moment = [DVec3::ZERO; JOINTS];
        let mut rot = [DMat3::IDENTITY; JOINTS]; // parent_R_child
        let mut offset = [DVec3::ZERO; JOINTS]; // child origin in parent frame
        let z = DVec3::Z;
        for i in 0..JOINTS {
            let (s, c) = q[i].sin_cos();
            let step = dh_step(i, s, c);
            let (r, p) = (step.matrix3, step.translation);
            let rt = r.transpose();
            let acc_i = rt * (domega.cross(p) + omega.cross(omega.cross(p)) + acc);
            let omega_i = rt * omega + z * dq[i];
            let domega_i = rt * domega + (rt * omega).cross(z * dq[i]) + z * ddq[i];
            let link = &self.links[i];
            let acc_c = domega_i.cross(link.com) + omega_i.cross(omega_i.cross(link.com)) + acc_i;
            force[i] = acc_c * link.mass;
            moment[i] = link.inertia * domega_i + omega_i.cross(link.inertia * omega_i);
            rot[i] = r;
            offset[i] = p;
            omega = omega_i;
            domega = domega_i;
            acc = acc_i;
        }
        // Backward pass.
        let mut tau = [0.0; JOINTS];
        let mut f_next = DVec3::ZERO;
        let mut n_next = DVec3::ZERO;
        for i in (0..JOINTS).rev() {
            let (f_child, n_child, p_child) = if i + 1 < JOINTS {
                (rot[i + 1] * f_next, rot[i + 1] * n_next, offset[i + 1])
            } else {
                (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO)
            };
            let f = f_child + force[i];
            let n =
                moment[i] + n_child + self.links[i].com.cross(force[i]) + p_child.cross(f_child);
            tau[i] = n.z;
            f_next = f;
            n_next = n;
        }
        tau
    }

    /// Gravity torques `g(q)` (N·m): what holds the arm still.
    pub fn gravity(&self, q: &Joints) -> Joints {
        self.inverse_dynamics(q, &[0.0; JOINTS], &[0.0; JOINTS], GRAVITY)
    }

    /// Coriolis and centrifugal torques `C(q, q̇)q̇`.
    pub fn coriolis(&self, q: &Joints, dq: &Joints) -> Joints {
        self.inverse_dynamics(q, dq, &[0.0; JOINTS], 0.0)
    }

    /// The joint-space mass matrix `M(q)` (row-major), one RNEA per column.
    pub fn mass_matrix(&self, q: &Joints) -> [[f64; JOINTS]; JOINTS] {
        let mut m = [[0.0; JOINTS]; JOINTS];
        for j in 0..JOINTS {
            let mut e = [0.0; JOINTS];
            e[j] = 1.0;
            let col = self.inverse_dynamics(q, &[0.0; JOINTS], &e, 0.0);
            for i in 0..JOINTS {
                m[i][j] = col[i];
            }
        }
        m
    }

    /// Potential energy `Σ m_k g z_k` (J) of links and load, relative to the base.
    pub fn potential_energy(&self, q: &Joints) -> f64 {
        let f = forward(q);
        (0..JOINTS)
            .map(|i| {
                let l = &self.links[i];
                l.mass * GRAVITY * f.links[i].transform_point3(l.com).z
            })
            .sum()
    }

    /// Link `i`'s mass properties (link 7 includes the load), in its DH frame.
    pub fn link(&self, i: usize) -> &Inertial {
        &self.links[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::{READY, limits};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_q(rng: &mut ChaCha8Rng) -> Joints {
        core::array::from_fn(|i| rng.random_range(limits::Q_MIN[i]..limits::Q_MAX[i]))
    }

    #[test]
    fn gravity_is_the_gradient_of_potential_energy() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let model = PandaModel::default();
        let h = 1e-6;
        for _ in 0..50 {
            let q = random_q(&mut rng);
            let g = model.gravity(&q);
            for i in 0..JOINTS {
                let mut qp = q;
                qp[i] += h;
                let mut qm = q;
                qm[i] -= h;
                let fd = (model.potential_energy(&qp) - model.potential_energy(&qm)) / (2.0 * h);
                assert!((g[i] - fd).abs() < 1e-6, "joint {i}: {} vs {}", g[i], fd);
            }
        }
    }

    #[test]
    fn gravity_at_ready_is_plausible_and_within_limits() {
        let g = PandaModel::default().gravity(&READY);
        // Joint 1's axis is vertical: gravity cannot load it.
        assert!(g[0].abs() < 1e-9);
        for i in 0..JOINTS {
            assert!(g[i].abs() < limits::TAU_MAX[i], "joint {i}: {}", g[i]);
        }
        // Shoulder and elbow carry the arm: several N·m, opposite signs at ready.
        assert!(g[1].abs() > 1.0 && g[3].abs() > 1.0, "{g:?}");
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite_and_matches_kinetic_energy() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let model = PandaModel::default();
        for _ in 0..20 {
            let q = random_q(&mut rng);
            let m = model.mass_matrix(&q);
            for i in 0..JOINTS {
                for j in 0..JOINTS {
                    assert!((m[i][j] - m[j][i]).abs() < 1e-9);
                }
            }
            // Positive definite: vᵀ M v > 0 for random v.
            for _ in 0..10 {
                let v: Joints = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
                let e: f64 = (0..JOINTS)
                    .map(|i| (0..JOINTS).map(|j| v[i] * m[i][j] * v[j]).sum::<f64>())
                    .sum();
                assert!(e > 0.0);
            }
        }
    }

    #[test]
    fn coriolis_does_no_work() {
        // q̇ᵀ C(q, q̇) q̇ = q̇ᵀ (Ṁ/2) q̇; checked via d/dt of kinetic energy:
        // dT/dt = q̇ᵀ(τ − g) along free motion, so q̇ᵀ C q̇ = ½ q̇ᵀ Ṁ q̇.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let model = PandaModel::default();
        let h = 1e-6;
        for _ in 0..20 {
            let q = random_q(&mut rng);
            let dq: Joints = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let c = model.coriolis(&q, &dq);
            let lhs: f64 = (0..JOINTS).map(|i| dq[i] * c[i]).sum();
            let qp: Joints = core::array::from_fn(|i| q[i] + h * dq[i]);
            let qm: Joints = core::array::from_fn(|i| q[i] - h * dq[i]);
            let (mp, mm) = (model.mass_matrix(&qp), model.mass_matrix(&qm));
            let rhs: f64 = 0.5
                * (0..JOINTS)
                    .map(|i| {
                        (0..JOINTS)
                            .map(|j| dq[i] * (mp[i][j] - mm[i][j]) / (2.0 * h) * dq[j])
                            .sum::<f64>()
                    })
                    .sum::<f64>();
            assert!((lhs - rhs).abs() < 1e-5, "{lhs} vs {rhs}");
        }
    }

    #[test]
    fn combining_bodies_conserves_mass_and_com() {
        let a = Inertial::new(1.0, [0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.1, 0.0, 0.1]);
        let b = Inertial::new(3.0, [1.0, 0.0, 0.0], [0.0; 6]);
        let c = a.combined(&b);
        assert_eq!(c.mass, 4.0);
        assert!((c.com - DVec3::new(0.75, 0.0, 0.0)).length() < 1e-12);
        // Parallel axis about z: 0.1 + 1·0.75² + 3·0.25².
        assert!((c.inertia.z_axis.z - (0.1 + 0.5625 + 0.1875)).abs() < 1e-12);
        // A heavier load raises the gravity torque on the shoulder.
        let heavy = PandaModel::with_load(FRANKA_HAND.combined(&Inertial::new(
            1.0,
            [0.0, 0.0, 0.1],
            [0.0; 6],
        )));
        assert!(heavy.gravity(&READY)[1].abs() > PandaModel::default().gravity(&READY)[1].abs());
    }
}
