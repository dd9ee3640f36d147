//! The robot link: joint state out of the robot, torque and gripper commands in.
//! Mirrors what the Franka Control Interface exchanges at 1 kHz.

use iceoryx2::prelude::ZeroCopySend;

use super::{assert_layout, wire_enum};
use crate::error::{Error, Result};
use crate::panda::{JOINTS, Joints, limits};
use crate::validate;

wire_enum! {
    /// The robot's mode, as the FCI reports it.
    RobotMode {
        /// Powered, brakes open, accepting commands.
        Idle = 0,
        /// Executing torque commands from a controller.
        Move = 1,
        /// A reflex or fault stopped the robot; it needs an explicit recovery.
        Reflex = 2,
        /// The user stop is pressed.
        UserStopped = 3,
        /// The robot is starting up or recovering.
        Other = 4,
    }
}

/// One sample of the robot's state (1 kHz), `duqim/v1/panda/state`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("duqim::v1::JointState")]
pub struct JointState {
    /// Increments by one every tick; commands answer it.
    pub seq: u64,
    /// Monotonic time of the measurement (ns).
    pub stamp_ns: u64,
    /// Joint positions (rad).
    pub q: Joints,
    /// Joint velocities (rad/s).
    pub dq: Joints,
    /// Measured link-side joint torques (N·m).
    pub tau_measured: Joints,
    /// The torque that was applied in this tick (N·m), as FCI's `tau_J_d`.
    pub tau_commanded: Joints,
    /// Finger opening, the distance between the fingers (m).
    pub gripper_width: f64,
    /// [`RobotMode`] code.
    pub robot_mode: u32,
    /// 1 when the gripper holds an object within its grasp tolerance.
    pub gripper_grasped: u8,
    /// 1 while a gripper command is executing.
    pub gripper_busy: u8,
    /// Reserved, zero.
    pub _pad: [u8; 2],
}
assert_layout!(JointState, size = 256, align = 8);

impl JointState {
    /// A state at rest at `q`.
    pub fn at_rest(q: Joints) -> Self {
        Self {
            seq: 0,
            stamp_ns: 0,
            q,
            dq: [0.0; JOINTS],
            tau_measured: [0.0; JOINTS],
            tau_commanded: [0.0; JOINTS],
            gripper_width: 0.0,
            robot_mode: RobotMode::Idle.code(),
            gripper_grasped: 0,
            gripper_busy: 0,
            _pad: [0; 2],
        }
    }

    /// The decoded robot mode.
    pub fn mode(&self) -> Result<RobotMode> {
        RobotMode::try_from(self.robot_mode)
    }

    /// Rejects NaN/Inf anywhere and unknown mode codes.
    pub fn validate(&self) -> Result<()> {
        validate::all_finite("joint_state.q", &self.q)?;
        validate::all_finite("joint_state.dq", &self.dq)?;
        validate::all_finite("joint_state.tau_measured", &self.tau_measured)?;
        validate::all_finite("joint_state.tau_commanded", &self.tau_commanded)?;
        validate::finite("joint_state.gripper_width", self.gripper_width)?;
        self.mode().map(|_| ())
    }
}

/// Joint torques for one tick, `duqim/v1/panda/torque_command`. Gravity is
/// included (unlike FCI, which adds it itself): the simulator applies exactly this.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("duqim::v1::TorqueCommand")]
pub struct TorqueCommand {
    /// The controller's own counter.
    pub seq: u64,
    /// The [`JointState::seq`] this command answers.
    pub state_seq: u64,
    /// Monotonic time the command was sent (ns).
    pub stamp_ns: u64,
    /// Desired joint torques (N·m).
    pub tau: Joints,
}
assert_layout!(TorqueCommand, size = 80, align = 8);

impl TorqueCommand {
    /// Rejects NaN/Inf and torques beyond the Panda's limits.
    pub fn validate(&self) -> Result<()> {
        for (i, (&t, &max)) in self.tau.iter().zip(limits::TAU_MAX.iter()).enumerate() {
            validate::finite("torque_command.tau", t)?;
            if t.abs() > max {
                return Err(Error::OutOfRange {
                    what: JOINT_TAU_NAMES[i],
                    value: t,
                    min: -max,
                    max,
                });
            }
        }
        Ok(())
    }
}

const JOINT_TAU_NAMES: [&str; JOINTS] = [
    "tau[0]", "tau[1]", "tau[2]", "tau[3]", "tau[4]", "tau[5]", "tau[6]",
];

wire_enum! {
    /// What a [`GripperCommand`] asks, as the Franka Hand's commands.
    GripperAction {
        /// Open or close to `width` at `speed`, without force control.
        Move = 1,
        /// Close at `speed` until an object is held with `force`; succeeds when the
        /// final width lies within `width - epsilon_inner ..= width + epsilon_outer`.
        Grasp = 2,
        /// Stop the current motion; releases a grasp.
        Stop = 3,
        /// Open fully to calibrate the width.
        Homing = 4,
    }
}

/// A Franka Hand command, `duqim/v1/panda/gripper_command`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("duqim::v1::GripperCommand")]
pub struct GripperCommand {
    /// Sender's counter; a new value is a new command.
    pub seq: u64,
    /// [`GripperAction`] code.
    pub action: u32,
    /// Reserved, zero.
    pub _pad: u32,
    /// Target opening (m), 0 ..= [`limits::GRIPPER_MAX_WIDTH`].
    pub width: f64,
    /// Finger speed (m/s), 0 < speed ≤ [`limits::GRIPPER_MAX_SPEED`].
    pub speed: f64,
    /// Grasp force (N), 0 ..= [`limits::GRIPPER_MAX_FORCE`]; used by `Grasp` only.
    pub force: f64,
    /// Tolerance below `width` for a grasp to count (m).
    pub epsilon_inner: f64,
    /// Tolerance above `width` for a grasp to count (m).
    pub epsilon_outer: f64,
}
assert_layout!(GripperCommand, size = 56, align = 8);

impl GripperCommand {
    /// A command of `action` with the Franka Hand's usual tolerances (5 mm).
    pub fn new(seq: u64, action: GripperAction, width: f64, speed: f64, force: f64) -> Self {
        Self {
            seq,
            action: action.code(),
            _pad: 0,
            width,
            speed,
            force,
            epsilon_inner: 0.005,
            epsilon_outer: 0.005,
        }
    }

    /// Decodes and range-checks the command.
    pub fn validate(&self) -> Result<GripperAction> {
        let action = GripperAction::try_from(self.action)?;
        let numbers = [
            self.width,
            self.speed,
            self.force,
            self.epsilon_inner,
            self.epsilon_outer,
        ];
        validate::all_finite("gripper command", &numbers)?;
        if matches!(action, GripperAction::Move | GripperAction::Grasp) {
            validate::in_range("gripper.width", self.width, 0.0, limits::GRIPPER_MAX_WIDTH)?;
            validate::in_range("gripper.speed", self.speed, 1e-4, limits::GRIPPER_MAX_SPEED)?;
        }
        if action == GripperAction::Grasp {
            validate::in_range("gripper.force", self.force, 0.0, limits::GRIPPER_MAX_FORCE)?;
            validate::in_range("gripper.epsilon_inner", self.epsilon_inner, 0.0, 0.08)?;
            validate::in_range("gripper.epsilon_outer", self.epsilon_outer, 0.0, 0.08)?;
        }
        Ok(action)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::READY;

    #[test]
    fn joint_state_validation() {
        let mut s = JointState::at_rest(READY);
        assert!(s.validate().is_ok());
        s.dq[3] = f64::NAN;
        assert!(s.validate().is_err());
        let mut s = JointState::at_rest(READY);
        s.robot_mode = 99;
        assert!(matches!(
            s.validate(),
            Err(Error::UnknownCode { code: 99, .. })
        ));
    }

    #[test]
    fn torque_command_rejects_over_limit_and_nan() {
        let mut c = TorqueCommand {
            seq: 1,
            state_seq: 1,
            stamp_ns: 0,
            tau: [0.0; JOINTS],
        };
        assert!(c.validate().is_ok());
        c.tau[5] = 12.5;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("tau[5]"), "{e}");
        c.tau[5] = f64::INFINITY;
        assert!(c.validate().is_err());
    }

    #[test]
    fn gripper_command_checks_ranges() {
        let ok = GripperCommand::new(1, GripperAction::Grasp, 0.04, 0.05, 20.0);
        assert_eq!(ok.validate(), Ok(GripperAction::Grasp));
        let wide = GripperCommand::new(1, GripperAction::Move, 0.09, 0.05, 0.0);
        assert!(wide.validate().is_err());
        let strong = GripperCommand::new(1, GripperAction::Grasp, 0.04, 0.05, 200.0);
        assert!(strong.validate().is_err());
        let mut bad = ok;
        bad.action = 7;
        assert!(bad.validate().is_err());
        // Stop ignores the ranges, but never NaN.
        let stop = GripperCommand::new(2, GripperAction::Stop, 0.0, 0.0, 0.0);
        assert_eq!(stop.validate(), Ok(GripperAction::Stop));
        let stop_nan = GripperCommand::new(2, GripperAction::Stop, f64::NAN, 0.0, 0.0);
        assert!(stop_nan.validate().is_err());
    }
}
