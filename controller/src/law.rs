//! The control law: joint impedance with gravity, and Franka's torque limits.

use duqim_shared::panda::{JOINTS, Joints, PandaModel, limits};

/// Joint stiffness and damping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Stiffness K (N·m/rad).
    pub stiffness: Joints,
    /// Damping D (N·m·s/rad).
    pub damping: Joints,
    /// Add the inertia feed-forward M(q)·q̈_d.
    pub feedforward: bool,
}

impl Default for Gains {
    /// The gains of Franka's own `joint_impedance_control` example.
    fn default() -> Self {
        Self {
            stiffness: [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0],
            damping: [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0],
            feedforward: true,
        }
    }
}

/// Who cancels gravity: the controller (the simulator applies what it is
/// sent) or the robot itself (FCI takes gravity-free torques).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gravity {
    /// The law adds g(q).
    Controller,
    /// The robot adds it; the law must not.
    Robot,
}

impl Gravity {
    /// g(q), or zeros where the robot compensates.
    pub fn torque(self, model: &PandaModel, q: &Joints) -> Joints {
        match self {
            Self::Controller => model.gravity(q),
            Self::Robot => [0.0; JOINTS],
        }
    }
}

/// `τ = K(q_d − q) + D(q̇_d − q̇) + g(q) [+ M(q) q̈_d]` (g(q) only where
/// `gravity` is the controller's job).
pub fn impedance(
    model: &PandaModel,
    gains: &Gains,
    gravity: Gravity,
    q: &Joints,
    dq: &Joints,
    desired: &(Joints, Joints, Joints),
) -> Joints {
    let (qd, dqd, ddqd) = desired;
    let g = gravity.torque(model, q);
    let ff = if gains.feedforward {
        model.inverse_dynamics(q, &[0.0; JOINTS], ddqd, 0.0)
    } else {
        [0.0; JOINTS]
    };
    core::array::from_fn(|i| {
        g[i] + ff[i] + gains.stiffness[i] * (qd[i] - q[i]) + gains.damping[i] * (dqd[i] - dq[i])
    })
}

/// Saturation to the joint torque limits and rate limiting to Franka's
/// 1000 N·m/s, so the robot never sees a discontinuity (its reflex would stop it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueShaper {
    last: Joints,
    /// Fraction of the rate limit used (margin against the robot's own check).
    pub rate_margin: f64,
}

impl TorqueShaper {
    /// Starts from `tau` — the torque the robot applies now, so that even the
    /// first command is continuous with it.
    pub fn starting_at(tau: &Joints) -> Self {
        Self {
            last: *tau,
            rate_margin: 0.9,
        }
    }

    /// The shaped command for a cycle of `dt` seconds.
    pub fn shape(&mut self, tau: &Joints, dt: f64) -> Joints {
        for i in 0..JOINTS {
            let step = limits::DTAU_MAX[i] * self.rate_margin * dt;
            let t = tau[i].clamp(-limits::TAU_MAX[i], limits::TAU_MAX[i]);
            self.last[i] = t.clamp(self.last[i] - step, self.last[i] + step);
        }
        self.last
    }

    /// The last command.
    pub fn last(&self) -> &Joints {
        &self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use duqim_shared::panda::READY;

    #[test]
    fn at_the_set_point_only_gravity_remains() {
        let model = PandaModel::default();
        let tau = impedance(
            &model,
            &Gains::default(),
            Gravity::Controller,
            &READY,
            &[0.0; JOINTS],
            &(READY, [0.0; JOINTS], [0.0; JOINTS]),
        );
        let g = model.gravity(&READY);
        for i in 0..JOINTS {
            assert!((tau[i] - g[i]).abs() < 1e-12);
        }
        let mut qd = READY;
        qd[3] += 0.01;
        let tau = impedance(
            &model,
            &Gains::default(),
            Gravity::Controller,
            &READY,
            &[0.0; JOINTS],
            &(qd, [0.0; JOINTS], [0.0; JOINTS]),
        );
        assert!((tau[3] - g[3] - 6.0).abs() < 1e-9, "K·Δq = 600·0.01");
    }

    #[test]
    fn a_robot_that_compensates_gravity_gets_none_from_the_law() {
        let model = PandaModel::default();
        let gains = Gains {
            feedforward: false,
            ..Gains::default()
        };
        let at_rest = (READY, [0.0; JOINTS], [0.0; JOINTS]);
        let tau = impedance(
            &model,
            &gains,
            Gravity::Robot,
            &READY,
            &[0.0; JOINTS],
            &at_rest,
        );
        assert_eq!(tau, [0.0; JOINTS], "nothing to correct, nothing sent");
        let with = impedance(
            &model,
            &gains,
            Gravity::Controller,
            &READY,
            &[0.0; JOINTS],
            &at_rest,
        );
        assert!(with[1].abs() > 1.0, "the simulator needs g(q): {with:?}");
    }

    #[test]
    fn shaping_saturates_and_limits_the_rate() {
        let mut s = TorqueShaper::starting_at(&[0.0; JOINTS]);
        let out = s.shape(&[100.0, -100.0, 0.5, 0.0, 20.0, 0.0, 0.0], 0.001);
        // 0.9 × 1000 N·m/s × 1 ms = 0.9 N·m per cycle at most.
        assert!((out[0] - 0.9).abs() < 1e-12 && (out[1] + 0.9).abs() < 1e-12);
        assert!((out[2] - 0.5).abs() < 1e-12);
        for _ in 0..200 {
            s.shape(&[100.0, -100.0, 0.5, 0.0, 20.0, 0.0, 0.0], 0.001);
        }
        assert_eq!(s.last()[0], 87.0, "saturated at the joint limit");
        assert_eq!(s.last()[4], 12.0);
    }
}
