//! Jerk-limited joint motions from ruckig, handed to the 1 kHz tick without
//! allocating.
//!
//! The `ruckig` crate allocates on every call, so it never runs in the tick.
//! A worker thread computes each trajectory offline and samples it at 1 ms
//! into a preallocated [`Segment`]; the tick receives the filled segment
//! through a bounded channel (`try_recv`, no allocation) and hands retired
//! segments back the same way. Three segments circulate: one running, one
//! being filled, one spare.

use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use duqim_shared::msg::MotionError;
use duqim_shared::panda::{JOINTS, Joints, limits};

/// Longest trajectory a segment holds (ticks of 1 ms).
pub const MAX_TICKS: usize = 30_000;

/// Share of the Panda's velocity, acceleration and jerk limits a trajectory
/// may use at most, so that tracking overshoot stays inside the real limits.
pub const LIMIT_MARGIN: f64 = 0.9;

/// Desired position, velocity and acceleration.
pub type Desired = (Joints, Joints, Joints);

/// What a segment does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmentKind {
    /// To a target at rest.
    Move,
    /// Braking to a standstill.
    Stop,
}

/// A sampled trajectory, starting at tick `start_tick`.
pub struct Segment {
    /// The motion request it serves.
    pub id: u64,
    /// Move or stop.
    pub kind: SegmentKind,
    /// Controller tick of sample 0.
    pub start_tick: u64,
    /// Valid samples.
    pub len: usize,
    q: Box<[Joints]>,
    dq: Box<[Joints]>,
    ddq: Box<[Joints]>,
}

impl Segment {
    fn empty() -> Box<Self> {
        Box::new(Self {
            id: 0,
            kind: SegmentKind::Move,
            start_tick: 0,
            len: 0,
            q: vec![[0.0; JOINTS]; MAX_TICKS].into_boxed_slice(),
            dq: vec![[0.0; JOINTS]; MAX_TICKS].into_boxed_slice(),
            ddq: vec![[0.0; JOINTS]; MAX_TICKS].into_boxed_slice(),
        })
    }

    /// The desired state at controller tick `tick` (held at the last sample
    /// after the end) and whether the segment is over.
    pub fn at(&self, tick: u64) -> (Desired, bool) {
        let i = tick.saturating_sub(self.start_tick) as usize;
        let last = self.len.saturating_sub(1);
        let k = i.min(last);
        let done = i >= last;
        if done {
            ((self.q[k], [0.0; JOINTS], [0.0; JOINTS]), true)
        } else {
            ((self.q[k], self.dq[k], self.ddq[k]), false)
        }
    }

    /// Seconds left after `tick`.
    pub fn remaining_s(&self, tick: u64) -> f64 {
        let i = tick.saturating_sub(self.start_tick) as usize;
        self.len.saturating_sub(i + 1) as f64 * 1e-3
    }
}

/// A trajectory to compute.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanRequest {
    /// The motion request id.
    pub id: u64,
    /// Move or stop.
    pub kind: SegmentKind,
    /// First tick of the new segment.
    pub start_tick: u64,
    /// Desired state at that tick (continuity with what runs now).
    pub start: Desired,
    /// Target positions (Move).
    pub target: Joints,
    /// Fraction of the velocity limits.
    pub velocity_scale: f64,
    /// Fraction of the acceleration and jerk limits.
    pub acceleration_scale: f64,
}

/// The worker's answer.
pub enum PlanOutcome {
    /// A filled segment.
    Ready(Box<Segment>),
    /// No trajectory: the request id and why.
    Failed(u64, MotionError),
}

/// The tick's side of the planner.
pub struct Planner {
    requests: SyncSender<PlanRequest>,
    outcomes: Receiver<PlanOutcome>,
    recycle: SyncSender<Box<Segment>>,
    worker: Option<JoinHandle<()>>,
}

impl Planner {
    /// Starts the worker thread with its segment pool (the only allocation).
    pub fn start() -> Self {
        let (req_tx, req_rx) = sync_channel::<PlanRequest>(8);
        let (out_tx, out_rx) = sync_channel::<PlanOutcome>(4);
        let (rec_tx, rec_rx) = sync_channel::<Box<Segment>>(4);
        let pool: Vec<Box<Segment>> = (0..3).map(|_| Segment::empty()).collect();
        let worker = std::thread::Builder::new()
            .name("duqim-ruckig".into())
            .spawn(move || {
                // Planning is off the tick's path: the tick must preempt it.
                duqim_shared::sched::normal();
                worker(req_rx, out_tx, rec_rx, pool)
            })
            .ok();
        Self {
            requests: req_tx,
            outcomes: out_rx,
            recycle: rec_tx,
            worker,
        }
    }

    /// Queues a plan (not called from the tick).
    pub fn request(&self, r: PlanRequest) -> bool {
        self.requests.try_send(r).is_ok()
    }

    /// A finished plan, if any. Allocation-free.
    pub fn poll(&self) -> Option<PlanOutcome> {
        self.outcomes.try_recv().ok()
    }

    /// Returns a segment to the pool. Allocation-free.
    pub fn retire(&self, s: Box<Segment>) {
        // The pool holds at most the three segments, so this never blocks.
        let _ = self.recycle.try_send(s);
    }
}

impl Drop for Planner {
    fn drop(&mut self) {
        // Closing the request channel ends the worker.
        let (dead, _) = sync_channel(1);
        self.requests = dead;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

// Boxes, not values: segments move between threads by pointer, never copied.
#[allow(clippy::vec_box)]
fn worker(
    requests: Receiver<PlanRequest>,
    outcomes: SyncSender<PlanOutcome>,
    recycle: Receiver<Box<Segment>>,
    mut pool: Vec<Box<Segment>>,
) {
    while let Ok(r) = requests.recv() {
        while let Ok(s) = recycle.try_recv() {
            pool.push(s);
        }
        let outcome = match pool.pop() {
            None => PlanOutcome::Failed(r.id, MotionError::TrajectoryFailed),
            Some(mut seg) => match plan(&r, &mut seg) {
                Ok(()) => PlanOutcome::Ready(seg),
                Err(e) => {
                    pool.push(seg);
                    PlanOutcome::Failed(r.id, e)
                }
            },
        };
        if outcomes.send(outcome).is_err() {
            return;
        }
    }
}

/// A fresh segment filled with the plan for `r` (allocates: for tools and benches).
pub fn plan_into_new(r: &PlanRequest) -> Result<Box<Segment>, MotionError> {
    let mut seg = Segment::empty();
    plan(r, &mut seg)?;
    Ok(seg)
}

/// Computes the ruckig trajectory for `r` and samples it into `seg`.
pub fn plan(r: &PlanRequest, seg: &mut Segment) -> Result<(), MotionError> {
    // ruckig keeps the path inside the limits it is given but does not refuse
    // a target outside them: check here.
    if r.kind == SegmentKind::Move && limits::check_position(&r.target).is_err() {
        return Err(MotionError::TargetOutOfLimits);
    }
    let mut input = ruckig::InputParameter::new(JOINTS);
    let (q0, dq0, ddq0) = r.start;
    input.current_position = q0.to_vec();
    input.current_velocity = dq0.to_vec();
    input.current_acceleration = ddq0.to_vec();
    let vs = r.velocity_scale.clamp(1e-3, 1.0) * LIMIT_MARGIN;
    let a_s = r.acceleration_scale.clamp(1e-3, 1.0) * LIMIT_MARGIN;
    input.max_velocity = limits::DQ_MAX.iter().map(|v| v * vs).collect();
    input.max_acceleration = limits::DDQ_MAX.iter().map(|v| v * a_s).collect();
    input.max_jerk = limits::DDDQ_MAX.iter().map(|v| v * a_s).collect();
    match r.kind {
        SegmentKind::Move => {
            input.target_position = r.target.to_vec();
            input.max_position = limits::Q_MAX.to_vec();
            input.min_position = limits::Q_MIN.to_vec();
        }
        SegmentKind::Stop => {
            input.control_interface = ruckig::ControlInterface::Velocity;
            input.target_velocity = vec![0.0; JOINTS];
            // Brake as hard as the limits allow, whatever the motion's scale.
            input.max_acceleration = limits::DDQ_MAX.iter().map(|v| v * LIMIT_MARGIN).collect();
            input.max_jerk = limits::DDDQ_MAX.iter().map(|v| v * LIMIT_MARGIN).collect();
        }
    }
    let mut ruckig = ruckig::Ruckig::new_direct_and_offline(JOINTS);
    let mut traj = ruckig::Trajectory::new_direct(JOINTS);
    let result = ruckig.calculate(&mut input, &mut traj);
    if !matches!(result, ruckig::Result::Working | ruckig::Result::Finished) {
        return Err(match result {
            ruckig::Result::ErrorPositionalLimits => MotionError::TargetOutOfLimits,
            _ => MotionError::TrajectoryFailed,
        });
    }
    let duration = traj.get_duration();
    let n = (duration * 1000.0).ceil() as usize + 1;
    if !duration.is_finite() || n > MAX_TICKS {
        return Err(MotionError::TrajectoryFailed);
    }
    for k in 0..n {
        let (p, v, a) = traj.at_time((k as f64 * 1e-3).min(duration));
        seg.q[k].copy_from_slice(&p[..JOINTS]);
        seg.dq[k].copy_from_slice(&v[..JOINTS]);
        seg.ddq[k].copy_from_slice(&a[..JOINTS]);
    }
    seg.id = r.id;
    seg.kind = r.kind;
    seg.start_tick = r.start_tick;
    seg.len = n;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use duqim_shared::panda::READY;

    fn request(target: Joints) -> PlanRequest {
        PlanRequest {
            id: 1,
            kind: SegmentKind::Move,
            start_tick: 10,
            start: (READY, [0.0; JOINTS], [0.0; JOINTS]),
            target,
            velocity_scale: 1.0,
            acceleration_scale: 1.0,
        }
    }

    #[test]
    fn a_sampled_motion_respects_every_limit_and_ends_at_the_target() {
        let mut target = READY;
        target[0] += 1.0;
        target[3] += 0.5;
        let mut seg = Segment::empty();
        plan(&request(target), &mut seg).unwrap();
        assert!(seg.len > 100);
        let (end, done) = seg.at(10 + seg.len as u64 + 5);
        assert!(done);
        for j in 0..JOINTS {
            assert!((end.0[j] - target[j]).abs() < 1e-9);
        }
        for k in 1..seg.len {
            for j in 0..JOINTS {
                assert!(seg.dq[k][j].abs() <= limits::DQ_MAX[j] + 1e-9);
                assert!(seg.ddq[k][j].abs() <= limits::DDQ_MAX[j] + 1e-6);
                let jerk = (seg.ddq[k][j] - seg.ddq[k - 1][j]) / 1e-3;
                assert!(
                    jerk.abs() <= limits::DDDQ_MAX[j] * 1.01,
                    "jerk {jerk} at {k}"
                );
            }
        }
    }

    #[test]
    fn targets_outside_the_limits_fail_clearly() {
        let mut target = READY;
        target[3] = 0.5;
        let mut seg = Segment::empty();
        assert!(plan(&request(target), &mut seg).is_err());
    }

    #[test]
    fn the_worker_answers_through_the_channels() {
        let p = Planner::start();
        let mut target = READY;
        target[1] += 0.2;
        assert!(p.request(request(target)));
        let t = std::time::Instant::now();
        let seg = loop {
            if let Some(o) = p.poll() {
                match o {
                    PlanOutcome::Ready(s) => break s,
                    PlanOutcome::Failed(_, e) => panic!("{e:?}"),
                }
            }
            assert!(t.elapsed().as_secs() < 5);
            std::thread::sleep(std::time::Duration::from_millis(1));
        };
        assert_eq!(seg.id, 1);
        p.retire(seg);
    }
}
