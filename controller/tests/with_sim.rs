//! The controller against `duqim-sim` over iceoryx2: two processes.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use duqim_controller::controller::{Controller, SafetyConfig};
use duqim_controller::law::Gains;
use duqim_controller::link::{RobotLink, SimLink};
use duqim_shared::msg::{JointState, MotionKind, MotionRequest, MotionState};
use duqim_shared::panda::{JOINTS, PandaModel, READY, limits};
use duqim_shared::services;
use duqim_sim::server::Clock;
use duqim_testkit::Running;

static SERIAL: Mutex<()> = Mutex::new(());

fn start_sim(prefix: &str, clock: Clock, ticks: u64) -> Running {
    let mut cmd = std::process::Command::new(duqim_testkit::binary("duqim-sim"));
    cmd.args(duqim_testkit::SIM_TEST_SCENE)
        .args(["--prefix", prefix]);
    cmd.args(["--max-ticks", &ticks.to_string()]);
    if clock == Clock::Realtime {
        cmd.arg("--realtime");
    }
    Running::spawn(&mut cmd, "duqim-sim")
}

/// Runs `ticks` control cycles; `each` sees every state and the controller.
fn control(
    prefix: &str,
    ticks: u64,
    mut each: impl FnMut(u64, &JointState, &mut Controller, &[f64; JOINTS]),
) {
    let node = services::node("test-ctl").unwrap();
    let mut link = SimLink::open(&node, prefix, false, true).unwrap();
    let mut ctl = Controller::new(
        PandaModel::default(),
        Gains::default(),
        SafetyConfig::default(),
    );
    for k in 0..ticks {
        let s = link
            .receive_state(Duration::from_secs(20))
            .unwrap()
            .unwrap_or_else(|| panic!("no state at tick {k}"));
        assert!(
            ctl.wait_for_due_plan(Duration::from_secs(5)),
            "planner stuck"
        );
        let cmd = ctl.tick(&s);
        link.send_torque(&cmd).unwrap();
        each(k, &s, &mut ctl, &cmd.tau);
    }
}

#[test]
fn lockstep_holding_ready_for_10_s_drifts_under_1_mrad() {
    let _s = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("ctl-{}-hold/", std::process::id());
    let mut sim = start_sim(&prefix, Clock::Lockstep, 10_000);
    let mut worst = 0.0f64;
    control(&prefix, 10_000, |_, s, _, _| {
        for i in 0..JOINTS {
            worst = worst.max((s.q[i] - READY[i]).abs());
        }
    });
    // It leaves by itself after --max-ticks.
    sim.wait_within(Duration::from_secs(20));
    assert!(worst < 1e-3, "drift {worst} rad");
}

#[test]
fn a_1_rad_motion_arrives_in_time_within_every_limit() {
    let _s = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("ctl-{}-move/", std::process::id());
    let mut sim = start_sim(&prefix, Clock::Lockstep, 6_000);
    let mut target = READY;
    target[0] += 1.0;
    let mut desired = Vec::new();
    let mut taus: Vec<[f64; JOINTS]> = Vec::new();
    let mut states = Vec::new();
    let (mut started, mut finished) = (None, None);
    control(&prefix, 6_000, |k, s, ctl, tau| {
        if k == 100 {
            ctl.request(&MotionRequest {
                id: 7,
                kind: MotionKind::JointTarget.code(),
                _pad: 0,
                q_target: target,
                velocity_scale: 1.0,
                acceleration_scale: 1.0,
            })
            .unwrap();
        }
        if k > 100 && k % 100 == 0 {
            // Planner heartbeat: the same request again.
            let _ = ctl.request(&MotionRequest {
                id: 7,
                kind: MotionKind::JointTarget.code(),
                _pad: 0,
                q_target: target,
                velocity_scale: 1.0,
                acceleration_scale: 1.0,
            });
        }
        let (status, _) = ctl.take_status();
        let state = status.decode().unwrap().0;
        if state == MotionState::Running && started.is_none() {
            started = Some((k, status.remaining_s));
        }
        if state == MotionState::Finished && finished.is_none() {
            finished = Some(k);
        }
        assert_ne!(state, MotionState::Aborted, "aborted: {status:?}");
        desired.push(ctl.desired());
        taus.push(*tau);
        states.push(*s);
    });
    sim.wait_within(Duration::from_secs(20));
    let (start, duration) = started.expect("the motion started");
    let end = finished.expect("the motion finished");
    let expected_ticks = (duration * 1000.0) as u64;
    assert!(
        end - start <= expected_ticks + 10,
        "finished after {} ticks, ruckig said {}",
        end - start,
        expected_ticks
    );
    // Reached the target within 10 mrad, settling 0.5 s after.
    let last = states.last().unwrap();
    assert!(
        (last.q[0] - target[0]).abs() < 0.01,
        "q1 = {} vs {}",
        last.q[0],
        target[0]
    );
    // Limits from the recorded run.
    for k in 1..taus.len() {
        for i in 0..JOINTS {
            assert!(taus[k][i].abs() <= limits::TAU_MAX[i] + 1e-9);
            assert!(
                (taus[k][i] - taus[k - 1][i]).abs() / 1e-3 <= limits::DTAU_MAX[i] + 1e-6,
                "torque rate at {k}"
            );
            assert!(
                states[k].dq[i].abs() <= limits::DQ_MAX[i],
                "velocity at {k}"
            );
            assert!(desired[k].1[i].abs() <= limits::DQ_MAX[i] + 1e-9);
            assert!(desired[k].2[i].abs() <= limits::DDQ_MAX[i] + 1e-6);
            let jerk = (desired[k].2[i] - desired[k - 1].2[i]) / 1e-3;
            assert!(
                jerk.abs() <= limits::DDDQ_MAX[i] * 1.01,
                "jerk {jerk} at {k}"
            );
        }
    }
}

#[test]
fn realtime_control_holds_the_arm_on_the_wall_clock() {
    // Realtime on a shared 2-core machine without real-time scheduling cannot
    // promise every deadline (`duqim-controller latency` measures that, and
    // how many ticks went to reflexes): this checks only what does not depend
    // on the machine's speed. The simulator's 2,100 ticks take at least 2.1 s
    // of wall clock; the controller answers whatever states it sees (it may
    // see fewer when descheduled) until the simulator stops, and the arm
    // holds: answered late, the robot brakes against gravity, it never falls.
    let _s = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("ctl-{}-rt/", std::process::id());
    let mut sim = start_sim(&prefix, Clock::Realtime, 2_100);
    let node = services::node("test-ctl").unwrap();
    let mut link = SimLink::open(&node, &prefix, true, false).unwrap();
    let mut ctl = Controller::new(
        PandaModel::default(),
        Gains::default(),
        SafetyConfig::default(),
    );
    let first = link
        .receive_state(Duration::from_secs(20))
        .unwrap()
        .expect("a first state");
    let t = Instant::now();
    let (mut states, mut worst, mut last_seq) = (0u64, 0.0f64, first.seq);
    let mut s = first;
    loop {
        assert!(
            ctl.wait_for_due_plan(Duration::from_secs(5)),
            "planner stuck"
        );
        let cmd = ctl.tick(&s);
        link.send_torque(&cmd).unwrap();
        states += 1;
        last_seq = last_seq.max(s.seq);
        for i in 0..JOINTS {
            worst = worst.max((s.q[i] - READY[i]).abs());
        }
        // The simulator stops after its ticks: then no state for 3 s.
        match link.receive_state(Duration::from_secs(3)).unwrap() {
            Some(next) => s = next,
            None => break,
        }
    }
    let elapsed = t.elapsed();
    sim.wait_within(Duration::from_secs(20));
    assert!(
        elapsed >= Duration::from_millis(1900),
        "realtime runs on the wall clock: {elapsed:?}"
    );
    assert!(
        last_seq >= 2_000,
        "the simulator ran its ticks: last state {last_seq}"
    );
    assert!(states > 0);
    assert!(
        worst < 5e-3,
        "held within {worst} rad over {states} answered states"
    );
}
