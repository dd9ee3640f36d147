//! Planner ⇄ controller: motion requests and their outcome, and controller health.

use iceoryx2::prelude::ZeroCopySend;

use super::{assert_layout, wire_enum};
use crate::error::Result;
use crate::panda::{Joints, limits};
use crate::validate;

wire_enum! {
    /// What a [`MotionRequest`] asks of the controller.
    MotionKind {
        /// A jerk-limited, time-optimal joint motion to `q_target`, at rest there.
        /// Replaces any motion in flight (retargeting).
        JointTarget = 1,
        /// Brake to a standstill within the limits and hold.
        Stop = 2,
    }
}

/// `duqim/v1/controller/motion_request`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("duqim::v1::MotionRequest")]
pub struct MotionRequest {
    /// The planner's id for this motion; [`MotionStatus::request_id`] echoes it.
    pub id: u64,
    /// [`MotionKind`] code.
    pub kind: u32,
    /// Reserved, zero.
    pub _pad: u32,
    /// Target joint positions (rad); must lie inside the joint limits.
    pub q_target: Joints,
    /// Fraction of the Panda's velocity limits to use, (0, 1].
    pub velocity_scale: f64,
    /// Fraction of the acceleration and jerk limits to use, (0, 1].
    pub acceleration_scale: f64,
}
assert_layout!(MotionRequest, size = 88, align = 8);

impl MotionRequest {
    /// Decodes and checks the request, including the target against the joint limits.
    pub fn validate(&self) -> Result<MotionKind> {
        let kind = MotionKind::try_from(self.kind)?;
        validate::all_finite("motion_request.q_target", &self.q_target)?;
        validate::in_range(
            "motion_request.velocity_scale",
            self.velocity_scale,
            1e-3,
            1.0,
        )?;
        validate::in_range(
            "motion_request.acceleration_scale",
            self.acceleration_scale,
            1e-3,
            1.0,
        )?;
        if kind == MotionKind::JointTarget {
            limits::check_position(&self.q_target)?;
        }
        Ok(kind)
    }
}

wire_enum! {
    /// Where the controller's current motion stands.
    MotionState {
        /// No motion requested yet; holding.
        Idle = 0,
        /// Executing the request.
        Running = 1,
        /// Reached the target and at rest.
        Finished = 2,
        /// Refused or failed (see [`MotionStatus::error`]).
        Failed = 3,
        /// Stopped before the end: stop request, watchdog, or tracking error.
        Aborted = 4,
    }
}

wire_enum! {
    /// Why a motion failed or was aborted.
    MotionError {
        /// No error.
        None = 0,
        /// The request was malformed (NaN, unknown kind, bad scale).
        InvalidRequest = 1,
        /// The target lies outside the joint limits.
        TargetOutOfLimits = 2,
        /// The trajectory generator found no trajectory.
        TrajectoryFailed = 3,
        /// Tracking error beyond the threshold: a collision is assumed.
        TrackingError = 4,
        /// No fresh robot state, or no planner heartbeat, in time.
        Watchdog = 5,
        /// A stop request braked the motion.
        Stopped = 6,
        /// The robot is in reflex/error mode and needs a recovery first.
        RobotNotReady = 7,
        /// A joint position or velocity limit guard tripped.
        LimitGuard = 8,
    }
}

/// `duqim/v1/controller/motion_status`, published on every change and at 10 Hz.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("duqim::v1::MotionStatus")]
pub struct MotionStatus {
    /// The request this status is about (0 before the first).
    pub request_id: u64,
    /// [`MotionState`] code.
    pub state: u32,
    /// [`MotionError`] code.
    pub error: u32,
    /// Monotonic time (ns).
    pub stamp_ns: u64,
    /// Seconds left on the trajectory (0 when not running).
    pub remaining_s: f64,
    /// Joint positions when the status was made (rad).
    pub q: Joints,
}
assert_layout!(MotionStatus, size = 88, align = 8);

impl MotionStatus {
    /// Decodes the state and error codes.
    pub fn decode(&self) -> Result<(MotionState, MotionError)> {
        Ok((
            MotionState::try_from(self.state)?,
            MotionError::try_from(self.error)?,
        ))
    }
}

/// `duqim/v1/controller/status`, published at a low rate (1 Hz) and at exit.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("duqim::v1::ControllerStatus")]
pub struct ControllerStatus {
    /// Monotonic time (ns).
    pub stamp_ns: u64,
    /// Ticks run so far.
    pub ticks: u64,
    /// Ticks whose command went out after the cycle's deadline.
    pub missed_deadlines: u64,
    /// Ticks in which the watchdog held the robot.
    pub watchdog_ticks: u64,
    /// Tick compute time percentiles since start (ns): p50, p90, p99, p99.9, max.
    pub tick_ns: [u64; 5],
    /// State-received → command-sent latency percentiles (ns), same order.
    pub latency_ns: [u64; 5],
    /// 1 when real-time scheduling (SCHED_FIFO) is active.
    pub realtime: u8,
    /// Reserved, zero.
    pub _pad: [u8; 7],
}
assert_layout!(ControllerStatus, size = 120, align = 8);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::READY;

    fn request(q: Joints) -> MotionRequest {
        MotionRequest {
            id: 1,
            kind: MotionKind::JointTarget.code(),
            _pad: 0,
            q_target: q,
            velocity_scale: 0.5,
            acceleration_scale: 0.5,
        }
    }

    #[test]
    fn motion_request_validation() {
        assert_eq!(request(READY).validate(), Ok(MotionKind::JointTarget));
        let mut q = READY;
        q[3] = 0.5; // joint 4 must stay below -0.0698 rad
        assert!(request(q).validate().is_err());
        q = READY;
        q[0] = f64::NAN;
        assert!(request(q).validate().is_err());
        let mut r = request(READY);
        r.velocity_scale = 0.0;
        assert!(r.validate().is_err());
        r = request(READY);
        r.kind = 0;
        assert!(r.validate().is_err());
    }

    #[test]
    fn status_codes_round_trip() {
        for code in 0..=4 {
            assert_eq!(MotionState::try_from(code).unwrap().code(), code);
        }
        assert!(MotionError::try_from(42).is_err());
    }
}
