//! Inverse kinematics: damped least squares within the joint limits, seeded,
//! with deterministic restarts; it reports failure rather than a wrong pose.

use glam::{DAffine3, DQuat, DVec3};

use super::kinematics::{forward, jacobian_from};
use super::limits::{Q_MAX, Q_MIN};
use super::{JOINTS, Joints};
use crate::error::{Error, Result};

/// Tolerances and effort of [`solve_ik`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkConfig {
    /// Accept when the TCP position error is below this (m).
    pub position_tolerance: f64,
    /// Accept when the TCP orientation error is below this (rad).
    pub orientation_tolerance: f64,
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// Attempts: the seed first, then deterministic perturbations of it.
    pub restarts: usize,
    /// Damping λ of the least-squares step.
    pub damping: f64,
    /// Largest joint step per iteration (rad).
    pub max_step: f64,
    /// Keep solutions this far inside the joint limits (rad).
    pub limit_margin: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            position_tolerance: 1e-4,
            orientation_tolerance: 1e-3,
            max_iterations: 100,
            restarts: 8,
            damping: 0.05,
            max_step: 0.3,
            limit_margin: 0.01,
        }
    }
}

/// A converged IK solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Joint positions, inside the limits less the margin.
    pub q: Joints,
    /// Iterations used, summed over attempts.
    pub iterations: usize,
    /// Remaining TCP position error (m).
    pub position_error: f64,
    /// Remaining TCP orientation error (rad).
    pub orientation_error: f64,
}

/// Pose error `[e_p; e_r]` in the base frame: position difference and the
/// rotation vector taking the current orientation to the target.
fn pose_error(target: &DAffine3, current: &DAffine3) -> [f64; 6] {
    let ep = target.translation - current.translation;
    let r = DQuat::from_mat3(&(target.matrix3 * current.matrix3.transpose())).normalize();
    let r = if r.w < 0.0 { -r } else { r };
    let (axis, angle) = r.to_axis_angle();
    let er = if angle.is_finite() {
        axis * angle
    } else {
        DVec3::ZERO
    };
    [ep.x, ep.y, ep.z, er.x, er.y, er.z]
}

/// Solves `A x = b` for a 6×6 symmetric positive definite `A` (Cholesky).
fn solve_spd6(mut a: [[f64; 6]; 6], b: [f64; 6]) -> Option<[f64; 6]> {
    for j in 0..6 {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..6 {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
    }
    let mut y = [0.0; 6];
    for i in 0..6 {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i][k] * y[k];
        }
        y[i] = s / a[i][i];
    }
    let mut x = [0.0; 6];
    for i in (0..6).rev() {
        let mut s = y[i];
        for k in i + 1..6 {
            s -= a[k][i] * x[k];
        }
        x[i] = s / a[i][i];
    }
    Some(x)
}

/// SplitMix64: a tiny deterministic generator for restart seeds.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Finds joint positions that put the TCP at `target` (`base_T_tcp`), starting
/// from `seed`. Deterministic for the same inputs. Rejects non-finite input.
pub fn solve_ik(target: &DAffine3, seed: &Joints, cfg: &IkConfig) -> Result<IkSolution> {
    crate::validate::all_finite("ik target translation", &target.translation.to_array())?;
    crate::validate::all_finite("ik target rotation", &target.matrix3.to_cols_array())?;
    crate::validate::all_finite("ik seed", seed)?;
    let lo: Joints = core::array::from_fn(|i| Q_MIN[i] + cfg.limit_margin);
    let hi: Joints = core::array::from_fn(|i| Q_MAX[i] - cfg.limit_margin);
    let clamp = |q: &mut Joints| (0..JOINTS).for_each(|i| q[i] = q[i].clamp(lo[i], hi[i]));
    let lambda2 = cfg.damping * cfg.damping;

    let mut rng = 0x5EED_u64;
    let mut iterations = 0;
    let mut best = (f64::INFINITY, f64::INFINITY);
    for attempt in 0..cfg.restarts.max(1) {
        let mut q = *seed;
        if attempt > 0 {
            // Perturb more on each attempt, up to the whole joint range.
            let spread = (attempt as f64 / cfg.restarts as f64).min(1.0);
            for i in 0..JOINTS {
                let r = splitmix(&mut rng) * 2.0 - 1.0;
                q[i] += r * spread * (hi[i] - lo[i]) * 0.5;
            }
        }
        clamp(&mut q);
        for _ in 0..cfg.max_iterations {
            iterations += 1;
            let f = forward(&q);
            let e = pose_error(target, &f.tcp);
            let pos = DVec3::new(e[0], e[1], e[2]).length();
            let rot = DVec3::new(e[3], e[4], e[5]).length();
            if pos + rot < best.0 + best.1 {
                best = (pos, rot);
            }
            if pos < cfg.position_tolerance && rot < cfg.orientation_tolerance {
                return Ok(IkSolution {
                    q,
                    iterations,
                    position_error: pos,
                    orientation_error: rot,
                });
            }
            let j = jacobian_from(&f);
            // (J Jᵀ + λ² I) x = e, then dq = Jᵀ x.
            let mut jjt = [[0.0; 6]; 6];
            for (r, row) in jjt.iter_mut().enumerate() {
                for (c, v) in row.iter_mut().enumerate() {
                    *v = (0..JOINTS).map(|k| j[k][r] * j[k][c]).sum::<f64>();
                }
                row[r] += lambda2;
            }
            let Some(x) = solve_spd6(jjt, e) else { break };
            let mut dq: Joints = core::array::from_fn(|k| (0..6).map(|r| j[k][r] * x[r]).sum());
            let largest = dq.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if largest > cfg.max_step {
                dq.iter_mut().for_each(|v| *v *= cfg.max_step / largest);
            }
            (0..JOINTS).for_each(|k| q[k] += dq[k]);
            clamp(&mut q);
        }
    }
    Err(Error::IkNotConverged {
        iterations,
        position_error: best.0,
        orientation_error: best.1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::{READY, tcp_pose};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn cholesky_solves_a_known_system() {
        let mut a = [[0.0; 6]; 6];
        for (i, row) in a.iter_mut().enumerate() {
            row[i] = (i + 2) as f64;
        }
        a[0][1] = 0.5;
        a[1][0] = 0.5;
        let x = solve_spd6(a, [1.0; 6]).unwrap();
        for (i, row) in a.iter().enumerate() {
            let lhs: f64 = (0..6).map(|k| row[k] * x[k]).sum();
            assert!((lhs - 1.0).abs() < 1e-12, "row {i}");
        }
    }

    #[test]
    fn round_trips_on_random_reachable_poses_and_never_returns_a_wrong_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let cfg = IkConfig::default();
        let (mut solved, trials) = (0, 200);
        for _ in 0..trials {
            let q: Joints =
                core::array::from_fn(|i| rng.random_range(Q_MIN[i] + 0.1..Q_MAX[i] - 0.1));
            let target = tcp_pose(&q);
            match solve_ik(&target, &READY, &cfg) {
                Ok(sol) => {
                    solved += 1;
                    let reached = tcp_pose(&sol.q);
                    let e = pose_error(&target, &reached);
                    assert!(DVec3::new(e[0], e[1], e[2]).length() < cfg.position_tolerance);
                    assert!(DVec3::new(e[3], e[4], e[5]).length() < cfg.orientation_tolerance);
                    for i in 0..JOINTS {
                        assert!(sol.q[i] >= Q_MIN[i] && sol.q[i] <= Q_MAX[i]);
                    }
                }
                Err(e) => assert!(matches!(e, Error::IkNotConverged { .. })),
            }
        }
        assert!(solved * 100 >= trials * 95, "solved {solved}/{trials}");
    }

    #[test]
    fn unreachable_poses_fail_clearly_and_nan_is_rejected() {
        let far = DAffine3::from_translation(DVec3::new(2.0, 0.0, 0.5));
        let err = solve_ik(&far, &READY, &IkConfig::default()).unwrap_err();
        assert!(matches!(err, Error::IkNotConverged { .. }));
        assert!(err.to_string().contains("unreachable"));
        let nan = DAffine3::from_translation(DVec3::new(f64::NAN, 0.0, 0.5));
        assert!(matches!(
            solve_ik(&nan, &READY, &IkConfig::default()),
            Err(Error::NonFinite { .. })
        ));
    }

    #[test]
    fn a_nearby_top_down_grasp_converges_fast() {
        let mut target = tcp_pose(&READY);
        target.translation += DVec3::new(0.15, -0.1, -0.2);
        let sol = solve_ik(&target, &READY, &IkConfig::default()).unwrap();
        assert!(sol.iterations < 50, "{}", sol.iterations);
    }
}
