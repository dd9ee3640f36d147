//! Byte-level checks of the FCI layouts the link relies on. FCI v5 (the
//! Panda's protocol, libfranka 0.9's `research_interface/robot/rbk_types.h`)
//! cannot be served on this machine, so its state and command are written
//! and read here byte by byte at the offsets of the published layout.

use super::*;
use zerocopy::{FromBytes, IntoBytes};

/// Published sizes: the v5 `RobotState` is 2373 bytes, its `RobotCommand`
/// 370 (8-byte message id, 306-byte motion generator command, 56-byte
/// controller command); v10 (FR3) states are 1377 bytes, and its controller
/// command is one byte longer (`torque_command_finished`).
const V5_STATE: usize = 2373;
const V5_COMMAND: usize = 370;
const V10_STATE: usize = 1377;

/// Offsets in the v5 state: after the message id come six 4×4 poses, the
/// end-effector and load inertials, the elbows, then the joint arrays.
const V5_TAU_J: usize = 8 + 6 * 128 + 8 + 72 + 24 + 8 + 72 + 24 + 16 + 16;
const V5_TAU_J_D: usize = V5_TAU_J + 56;
const V5_Q: usize = V5_TAU_J + 3 * 56;
const V5_DQ: usize = V5_Q + 2 * 56;
/// The mode byte and the success rate close the state.
const V5_ROBOT_MODE: usize = V5_STATE - 9;
const V5_SUCCESS_RATE: usize = V5_STATE - 8;

fn put(buf: &mut [u8], at: usize, values: &[f64]) {
    for (k, v) in values.iter().enumerate() {
        buf[at + 8 * k..at + 8 * k + 8].copy_from_slice(&v.to_le_bytes());
    }
}

fn idle() -> GripperReading {
    GripperReading {
        width: 0.05,
        grasped: true,
        busy: false,
    }
}

#[test]
fn a_v5_state_written_at_the_published_offsets_reaches_the_shared_state() {
    assert_eq!(
        core::mem::size_of::<franka::wire::robot::v5::RobotState>(),
        V5_STATE
    );
    let mut buf = vec![0u8; V5_STATE];
    buf[..8].copy_from_slice(&77u64.to_le_bytes());
    let q = [0.1, -0.2, 0.3, -1.9, 0.5, 1.6, 0.7];
    let dq = [0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07];
    let tau = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
    let tau_d = [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0, -7.0];
    put(&mut buf, V5_Q, &q);
    put(&mut buf, V5_DQ, &dq);
    put(&mut buf, V5_TAU_J, &tau);
    put(&mut buf, V5_TAU_J_D, &tau_d);
    buf[V5_ROBOT_MODE] = 4; // kReflex
    put(&mut buf, V5_SUCCESS_RATE, &[0.97]);

    let wire = franka::wire::robot::v5::RobotState::read_from_bytes(&buf).unwrap();
    let s = franka::RobotState::from_wire_v5(&wire);
    assert_eq!(s.control_command_success_rate, 0.97);
    let j = joint_state(&s, 5, 123, &idle());
    assert_eq!((j.seq, j.stamp_ns), (5, 123));
    assert_eq!(j.q, q);
    assert_eq!(j.dq, dq);
    assert_eq!(j.tau_measured, tau);
    assert_eq!(
        j.tau_commanded, tau_d,
        "tau_J_d is what rate limiting starts from"
    );
    assert_eq!(j.mode().unwrap(), RobotMode::Reflex);
    assert_eq!(
        (j.gripper_width, j.gripper_grasped, j.gripper_busy),
        (0.05, 1, 0)
    );
    assert!(j.validate().is_ok());
}

#[test]
fn a_v5_torque_command_puts_the_torques_last_in_370_bytes() {
    use franka::wire::robot::v5;
    let tau = [0.5, -1.5, 2.5, -3.5, 4.5, -5.5, 6.5];
    let cmd = v5::RobotCommand {
        message_id: 77u64.into(),
        motion: v5::MotionGeneratorCommand::default(),
        control: v5::ControllerCommand {
            tau_J_d: franka::wire::f64s_to_wire(&tau),
        },
    };
    let bytes = cmd.as_bytes();
    assert_eq!(bytes.len(), V5_COMMAND);
    assert_eq!(&bytes[..8], &77u64.to_le_bytes());
    for (i, t) in tau.iter().enumerate() {
        let at = V5_COMMAND - 56 + 8 * i;
        assert_eq!(&bytes[at..at + 8], &t.to_le_bytes(), "joint {i}");
    }
    assert_eq!(
        core::mem::size_of::<franka::wire::robot::ControllerCommand>(),
        57,
        "v10 adds torque_command_finished"
    );
}

#[test]
fn a_v10_state_is_1377_bytes_and_maps_the_same_way() {
    use franka::wire::robot::RobotState as Wire;
    assert_eq!(core::mem::size_of::<Wire>(), V10_STATE);
    let mut wire = Wire::read_from_bytes(&[0u8; V10_STATE]).unwrap();
    wire.robot_mode = 1; // kIdle
    let s = franka::RobotState::from_wire(&wire);
    let j = joint_state(&s, 1, 1, &idle());
    assert_eq!(j.mode().unwrap(), RobotMode::Idle);
    assert_eq!(refuse_mode(s.robot_mode, &s.current_errors), None);
}

#[test]
fn only_an_idle_robot_may_be_driven_and_a_reflex_says_how_to_clear_it() {
    let none = franka::Errors::default();
    let reflex = refuse_mode(franka::RobotMode::Reflex, &none).unwrap();
    assert!(reflex.contains("--recover"), "{reflex}");
    for m in [
        franka::RobotMode::UserStopped,
        franka::RobotMode::Move,
        franka::RobotMode::Guiding,
        franka::RobotMode::AutomaticErrorRecovery,
        franka::RobotMode::Other,
    ] {
        assert!(refuse_mode(m, &none).is_some(), "{m:?}");
    }
    assert_eq!(robot_mode(franka::RobotMode::Guiding), RobotMode::Other);
}
