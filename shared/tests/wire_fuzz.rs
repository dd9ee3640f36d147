//! Every wire decoder meets arbitrary bytes without panicking, and refuses
//! what a valid message with one number made NaN or infinite carries.
//!
//! A foreign or corrupt sender can put any bit pattern into shared memory;
//! the receiving process decodes before it validates, so both must hold for
//! every pattern. The payloads are plain `#[repr(C)]` numbers (enumerations
//! travel as `u32` codes), so any bytes of the right size are a value of the
//! type: reading them is defined, and only our code can misbehave.

use duqim_shared::msg::*;
use duqim_shared::panda::READY;
use proptest::prelude::*;

/// A `T` made of exactly these bytes.
fn from_bytes<T: Copy>(bytes: &[u8]) -> T {
    assert_eq!(bytes.len(), core::mem::size_of::<T>());
    // SAFETY: every type read here holds only integers and floats (checked by
    // the layout asserts in `duqim_shared::msg`, which allow no other field),
    // for which every bit pattern is valid; read_unaligned needs no alignment.
    unsafe { core::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) }
}

/// `size_of::<T>()` bytes, each arbitrary, or mostly zero with a few set (a
/// message near a valid one reaches deeper into the checks).
fn bytes_of<T>() -> impl Strategy<Value = Vec<u8>> {
    let n = core::mem::size_of::<T>();
    prop_oneof![
        proptest::collection::vec(any::<u8>(), n),
        proptest::collection::vec((0..n, any::<u8>()), 0..8).prop_map(move |set| {
            let mut b = vec![0u8; n];
            for (i, v) in set {
                b[i] = v;
            }
            b
        }),
    ]
}

/// Every decoder of every wire type on the same bytes: none may panic.
fn decode_all(bytes: &[u8]) {
    macro_rules! each {
        ($t:ty, $v:ident => $($call:expr),+) => {
            if bytes.len() == core::mem::size_of::<$t>() {
                let $v: $t = from_bytes(bytes);
                $(let _ = $call;)+
            }
        };
    }
    each!(JointState, s => s.validate(), s.mode());
    each!(TorqueCommand, c => c.validate());
    each!(GripperCommand, c => c.validate());
    each!(MotionRequest, r => r.validate());
    each!(MotionStatus, s => s.decode());
    each!(SceneEstimate, s => s.validate(), s.adjacency(), s.boxes().len(),
          s.grasps().len(), (0..40).filter_map(|i| s.position(i)).count());
    each!(GroundTruth, t => t.validate(), t.objects().len(),
          (0..40).filter(|&j| t.supports_any(j)).count());
    each!(GraspMapHeader, h => h.validate(0), h.validate(h.values()), h.values(),
          h.plane(&[0.0; 16], GraspPlane::Quality).len());
    each!(CameraFrameHeader, h => h.validate(0), h.validate(320 * 240 * 7));
    each!(FrameRefusal, r => r.reason().len());
}

proptest! {
    // No regression files: a failure prints its minimal input, which becomes
    // a unit test beside the decoder it broke.
    #![proptest_config(ProptestConfig {
        cases: 2000,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn joint_states_never_panic(b in bytes_of::<JointState>()) { decode_all(&b) }
    #[test]
    fn torque_commands_never_panic(b in bytes_of::<TorqueCommand>()) { decode_all(&b) }
    #[test]
    fn gripper_commands_never_panic(b in bytes_of::<GripperCommand>()) { decode_all(&b) }
    #[test]
    fn motion_requests_never_panic(b in bytes_of::<MotionRequest>()) { decode_all(&b) }
    #[test]
    fn motion_statuses_never_panic(b in bytes_of::<MotionStatus>()) { decode_all(&b) }
    #[test]
    fn scene_estimates_never_panic(b in bytes_of::<SceneEstimate>()) { decode_all(&b) }
    #[test]
    fn ground_truths_never_panic(b in bytes_of::<GroundTruth>()) { decode_all(&b) }
    #[test]
    fn grasp_map_headers_never_panic(b in bytes_of::<GraspMapHeader>()) { decode_all(&b) }
    #[test]
    fn camera_frame_headers_never_panic(b in bytes_of::<CameraFrameHeader>()) { decode_all(&b) }
    #[test]
    fn frame_refusals_never_panic(b in bytes_of::<FrameRefusal>()) { decode_all(&b) }

    /// A valid motion request with any one number made NaN or ±∞ is refused.
    #[test]
    fn a_non_finite_number_in_a_motion_request_is_refused(
        field in 0usize..9,
        bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
    ) {
        let mut r = MotionRequest {
            id: 1,
            kind: MotionKind::JointTarget.code(),
            _pad: 0,
            q_target: READY,
            velocity_scale: 0.5,
            acceleration_scale: 0.5,
        };
        prop_assert!(r.validate().is_ok());
        match field {
            0..=6 => r.q_target[field] = bad,
            7 => r.velocity_scale = bad,
            _ => r.acceleration_scale = bad,
        }
        prop_assert!(r.validate().is_err());
    }

    /// A valid joint state with any one joint number made NaN or ±∞ is refused.
    #[test]
    fn a_non_finite_number_in_a_joint_state_is_refused(
        which in 0usize..3,
        joint in 0usize..7,
        bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
    ) {
        let mut s = JointState::at_rest(READY);
        prop_assert!(s.validate().is_ok());
        match which {
            0 => s.q[joint] = bad,
            1 => s.dq[joint] = bad,
            _ => s.tau_measured[joint] = bad,
        }
        prop_assert!(s.validate().is_err());
    }
}
