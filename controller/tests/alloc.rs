//! The 1 kHz tick performs zero heap allocations, including the ticks that
//! take over a new ruckig segment, finish one, and retire it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use duqim_controller::controller::{Controller, SafetyConfig};
use duqim_controller::law::Gains;
use duqim_shared::msg::{JointState, MotionKind, MotionRequest, MotionState};
use duqim_shared::panda::{PandaModel, READY};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if COUNTING.with(|c| c.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: ptr came from alloc with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: as for realloc.
        unsafe { System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn ticks_never_allocate() {
    let mut ctl = Controller::new(
        PandaModel::default(),
        Gains::default(),
        SafetyConfig::default(),
    );
    let mut state = JointState::at_rest(READY);
    ctl.tick(&state); // the first state sets the hold pose
    let mut counted = 0;
    let mut saw = [false; 3]; // running, finished, a second motion running
    for k in 0..4000u64 {
        if k == 10 || k == 2000 {
            let mut target = READY;
            target[0] += if k == 10 { 0.5 } else { -0.3 };
            // Outside the tick: planning may allocate.
            ctl.request(&MotionRequest {
                id: k,
                kind: MotionKind::JointTarget.code(),
                _pad: 0,
                q_target: target,
                velocity_scale: 1.0,
                acceleration_scale: 1.0,
            })
            .unwrap();
            // Let the worker finish before the lead time runs out.
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        state.seq = k;
        state.q = ctl.desired().0; // a perfectly tracking plant
        COUNTING.with(|c| c.set(true));
        let cmd = ctl.tick(&state);
        COUNTING.with(|c| c.set(false));
        counted += 1;
        assert!(cmd.tau.iter().all(|t| t.is_finite()));
        let (status, _) = ctl.take_status();
        match (status.request_id, status.decode().unwrap().0) {
            (10, MotionState::Running) => saw[0] = true,
            (10, MotionState::Finished) => saw[1] = true,
            (2000, MotionState::Running) => saw[2] = true,
            _ => {}
        }
    }
    assert_eq!(counted, 4000);
    assert_eq!(
        saw, [true; 3],
        "the counted ticks took over, finished and replaced segments"
    );
    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed),
        0,
        "heap allocations inside ticks"
    );
}
