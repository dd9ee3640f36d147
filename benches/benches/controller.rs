//! The 1 kHz tick, and the motion generator (ruckig plan + 1 ms sampling).

use criterion::{Criterion, criterion_group, criterion_main};
use duqim_controller::controller::{Controller, SafetyConfig};
use duqim_controller::law::Gains;
use duqim_controller::trajectory::{PlanRequest, SegmentKind, plan_into_new};
use duqim_shared::msg::{JointState, MotionKind, MotionRequest};
use duqim_shared::panda::{JOINTS, PandaModel, READY};
use std::hint::black_box;

fn tick(c: &mut Criterion) {
    let mut ctl = Controller::new(
        PandaModel::default(),
        Gains::default(),
        SafetyConfig::default(),
    );
    let mut state = JointState::at_rest(READY);
    ctl.tick(&state);
    // Ticking while a long motion runs: the path that samples a segment.
    let mut target = READY;
    target[0] += 2.0;
    ctl.request(&MotionRequest {
        id: 1,
        kind: MotionKind::JointTarget.code(),
        _pad: 0,
        q_target: target,
        velocity_scale: 0.05,
        acceleration_scale: 0.05,
    })
    .unwrap();
    ctl.wait_for_due_plan(std::time::Duration::from_secs(5));
    let mut seq = 1;
    c.bench_function("controller/tick_while_moving", |b| {
        b.iter(|| {
            seq += 1;
            state.seq = seq;
            state.q = ctl.desired().0;
            black_box(ctl.tick(&state))
        })
    });
}

fn motion_generator(c: &mut Criterion) {
    let mut target = READY;
    target[0] += 1.0;
    target[3] += 0.5;
    let request = PlanRequest {
        id: 1,
        kind: SegmentKind::Move,
        start_tick: 0,
        start: (READY, [0.0; JOINTS], [0.0; JOINTS]),
        target,
        velocity_scale: 1.0,
        acceleration_scale: 1.0,
    };
    let mut seg = plan_into_new(&request).unwrap();
    let ticks = seg.len;
    c.bench_function(
        &format!("controller/ruckig_plan_and_sample_{ticks}_ticks"),
        |b| b.iter(|| duqim_controller::trajectory::plan(black_box(&request), &mut seg).unwrap()),
    );
}

criterion_group!(benches, tick, motion_generator);
criterion_main!(benches);
