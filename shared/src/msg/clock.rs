//! The planner-held clock: in lockstep, simulated time runs only as far as the
//! planner has granted, so that time spent thinking (perception, planning) is
//! not time the robot spends waiting, and an episode repeats exactly at any
//! load. The planner grants ticks and waits until the simulator holds again;
//! it acts only while the simulator is held, so every command it sends takes
//! effect at a tick that does not depend on how long it took to decide.

use iceoryx2::prelude::ZeroCopySend;

use super::assert_layout;

/// `duqim/v1/sim/clock_grant`: the simulator may publish states with
/// `seq < until_seq`, then holds.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("duqim::v1::ClockGrant")]
pub struct ClockGrant {
    /// First state the simulator may not publish yet.
    pub until_seq: u64,
}
assert_layout!(ClockGrant, size = 8, align = 8);

/// `duqim/v1/sim/clock_held`: the simulator holds before publishing state
/// `next_seq`. Every state before it was answered by the controller, and the
/// controller's messages for those ticks (motion status) were sent before
/// its answers, so a planner that reads this has seen all of them.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("duqim::v1::ClockHeld")]
pub struct ClockHeld {
    /// The next state's sequence number.
    pub next_seq: u64,
}
assert_layout!(ClockHeld, size = 8, align = 8);
