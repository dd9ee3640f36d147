//! The Panda's joint, Cartesian-free and gripper limits, from Franka's datasheet
//! ("Robot and interface specifications", FCI documentation).

use super::{JOINTS, Joints};
use crate::error::{Error, Result};

/// Lower joint position limits (rad).
pub const Q_MIN: Joints = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];
/// Upper joint position limits (rad).
pub const Q_MAX: Joints = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
/// Lower joint position limits of the FR3 (rad): the Panda's successor,
/// which the hardware-in-the-loop rehearsal's franka-sim models.
pub const FR3_Q_MIN: Joints = [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159];
/// Upper joint position limits of the FR3 (rad).
pub const FR3_Q_MAX: Joints = [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159];
/// Joint velocity limits (rad/s).
pub const DQ_MAX: Joints = [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100];
/// Joint acceleration limits (rad/s²).
pub const DDQ_MAX: Joints = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0];
/// Joint jerk limits (rad/s³).
pub const DDDQ_MAX: Joints = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0];
/// Joint torque limits (N·m).
pub const TAU_MAX: Joints = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
/// Joint torque rate limits (N·m/s).
pub const DTAU_MAX: Joints = [1000.0; JOINTS];

/// Franka Hand: largest opening (m).
pub const GRIPPER_MAX_WIDTH: f64 = 0.08;
/// Franka Hand: fastest finger speed (m/s).
pub const GRIPPER_MAX_SPEED: f64 = 0.1;
/// Franka Hand: largest continuous grasp force (N).
pub const GRIPPER_MAX_FORCE: f64 = 70.0;
/// Franka Hand finger pad: size across the pad (m).
pub const FINGER_PAD_WIDTH: f64 = 0.022;
/// Finger pad: thickness along the closing direction (m).
pub const FINGER_PAD_THICKNESS: f64 = 0.010;
/// Finger pad: length along the approach (m).
pub const FINGER_PAD_LENGTH: f64 = 0.044;
/// How far the fingertips reach below the TCP (m); the pads span
/// `[-FINGERTIP_BELOW_TCP, FINGER_PAD_LENGTH - FINGERTIP_BELOW_TCP]` about it.
pub const FINGERTIP_BELOW_TCP: f64 = 0.012;
/// Franka Hand body (the housing above the fingers): half length along the
/// closing direction (m).
pub const HAND_BODY_HALF_LENGTH: f64 = 0.1;
/// Hand body: half size across the closing direction (m).
pub const HAND_BODY_HALF_WIDTH: f64 = 0.025;
/// Hand body: half height (m).
pub const HAND_BODY_HALF_HEIGHT: f64 = 0.03;
/// Hand body: its lower face above the TCP (m); anything higher than this
/// under the housing stops a grasp before the fingers arrive.
pub const HAND_BODY_ABOVE_TCP: f64 = 0.0384;
/// Pre-grasp opening beyond a grasp's width (m): the fingers go down this
/// much wider than the width they close to.
pub const GRASP_OPENING_MARGIN: f64 = 0.010;

/// The opening the fingers go down with for a grasp of `width` (m): the
/// width and [`GRASP_OPENING_MARGIN`], no wider than the hand opens. Every
/// check of where the pads go (perception's hand fit, the planner's check
/// before it moves, the labels) uses this one, so they agree on the pads.
#[must_use]
pub fn opening(width: f64) -> f64 {
    (width + GRASP_OPENING_MARGIN).min(GRIPPER_MAX_WIDTH)
}

const JOINT_NAMES: [&str; JOINTS] = [
    "joint 1 position",
    "joint 2 position",
    "joint 3 position",
    "joint 4 position",
    "joint 5 position",
    "joint 6 position",
    "joint 7 position",
];

/// Rejects NaN/Inf and positions outside the joint limits, naming the joint.
pub fn check_position(q: &Joints) -> Result<()> {
    for i in 0..JOINTS {
        crate::validate::finite(JOINT_NAMES[i], q[i])?;
        if q[i] < Q_MIN[i] || q[i] > Q_MAX[i] {
            return Err(Error::OutOfRange {
                what: JOINT_NAMES[i],
                value: q[i],
                min: Q_MIN[i],
                max: Q_MAX[i],
            });
        }
    }
    Ok(())
}

/// `q` clamped into the joint limits.
pub fn clamp_position(q: &Joints) -> Joints {
    core::array::from_fn(|i| q[i].clamp(Q_MIN[i], Q_MAX[i]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::READY;

    #[test]
    fn ready_is_inside_and_limits_are_ordered() {
        assert!(check_position(&READY).is_ok());
        for i in 0..JOINTS {
            assert!(Q_MIN[i] < Q_MAX[i]);
            assert!(FR3_Q_MIN[i] < FR3_Q_MAX[i]);
            // Both robots share a range around ready.
            assert!(READY[i] > Q_MIN[i].max(FR3_Q_MIN[i]) && READY[i] < Q_MAX[i].min(FR3_Q_MAX[i]));
        }
        let mut q = READY;
        q[3] = 0.0;
        let e = check_position(&q).unwrap_err().to_string();
        assert!(e.contains("joint 4"), "{e}");
        assert_eq!(clamp_position(&q)[3], Q_MAX[3]);
    }
}
