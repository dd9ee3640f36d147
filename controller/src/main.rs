//! `duqim-controller`: the 1 kHz joint controller as a process.

use std::path::PathBuf;
use std::process::{Command as Process, ExitCode};
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use duqim_controller::controller::{Controller, SafetyConfig};
use duqim_controller::law::{Gains, Gravity};
use duqim_controller::link::{LinkKind, RobotLink, SimLink};
use duqim_controller::stats::LoopStats;
use duqim_controller::{ControllerError, Result};
use duqim_shared::clock::monotonic_ns;
use duqim_shared::msg::{
    ControllerStatus, GripperCommand, JointState, MotionRequest, MotionStatus,
};
use duqim_shared::panda::PandaModel;
use duqim_shared::services::{self, ipc};

#[derive(Parser)]
#[command(
    name = "duqim-controller",
    version,
    about = "1 kHz Panda joint impedance controller with ruckig motions"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Control the robot: answer every state with a torque, execute motion requests.
    Run {
        /// The robot link: `sim` (duqim-sim over iceoryx2) or `fci` (a Franka,
        /// or franka-sim, over the Franka Control Interface).
        #[arg(long, default_value = "sim")]
        robot: String,
        #[command(flatten)]
        fci: FciArgs,
        /// Service name prefix (must match the simulator's).
        #[arg(long, default_value = "")]
        prefix: String,
        /// Try SCHED_FIFO and mlockall (needs the privilege; says so if refused).
        #[arg(long)]
        rt: bool,
        /// The simulator runs in lockstep: wait for due plans before ticking
        /// (deterministic runs; never with a real robot).
        #[arg(long)]
        lockstep: bool,
    },
    /// Hardware-in-the-loop rehearsal against an FCI robot (franka-sim on
    /// loopback, or the real one): hold, a multi-joint motion, the gripper.
    Rehearse {
        #[command(flatten)]
        fci: FciArgs,
        /// Seconds to hold the start pose.
        #[arg(long, default_value_t = 10.0)]
        hold_seconds: f64,
        /// Write the reports as JSON here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Write the motion's desired trajectory (CSV) here, for replaying it
        /// with another client.
        #[arg(long)]
        trajectory: Option<PathBuf>,
        /// Require a real-time kernel (as on the robot's PC).
        #[arg(long)]
        rt: bool,
    },
    /// Start duqim-sim in realtime, control it for N seconds, print latency percentiles.
    Latency {
        /// Seconds to measure.
        #[arg(long, default_value_t = 10)]
        seconds: u64,
        /// The simulator binary (default: duqim-sim next to this one).
        #[arg(long)]
        sim: Option<PathBuf>,
        /// Try SCHED_FIFO and mlockall.
        #[arg(long)]
        rt: bool,
    },
}

/// Where the FCI robot is (used with `--robot fci` and by `rehearse`).
#[derive(clap::Args, Debug, Clone)]
struct FciArgs {
    /// The robot's (control box's) address; 127.0.0.1 for franka-sim.
    #[arg(long, default_value = "172.16.0.2")]
    robot_ip: String,
    /// Clear a reflex before starting (automatic error recovery). Never done
    /// without this flag: remove the cause of the reflex first.
    #[arg(long)]
    recover: bool,
    /// Leave the Franka Hand alone.
    #[arg(long)]
    no_gripper: bool,
}

#[cfg(feature = "fci")]
impl FciArgs {
    fn config(&self, realtime: bool) -> duqim_controller::fci::FciConfig {
        duqim_controller::fci::FciConfig {
            address: self.robot_ip.clone(),
            realtime,
            recover: self.recover,
            gripper: !self.no_gripper,
        }
    }
}

/// SCHED_FIFO priority 80 and locked memory, when the process may.
fn try_realtime() -> bool {
    // SAFETY: plain syscalls on our own process with valid arguments.
    unsafe {
        let param = libc::sched_param { sched_priority: 80 };
        let fifo = libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0;
        let locked = libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) == 0;
        if !fifo || !locked {
            eprintln!(
                "duqim-controller: real-time scheduling {} and memory locking {} (needs CAP_SYS_NICE / rtprio and memlock limits); running best-effort",
                if fifo { "on" } else { "refused" },
                if locked { "on" } else { "refused" }
            );
        }
        fifo
    }
}

/// The control loop until a signal or `until`.
fn control(
    prefix: &str,
    link_kind: LinkKind,
    fci: Option<&FciArgs>,
    realtime: bool,
    lockstep: bool,
    until: Option<Instant>,
    stats: &mut LoopStats,
) -> Result<u64> {
    // `realtime` only marks the health message: whether SCHED_FIFO is on.
    let node = services::node("duqim-controller")?;
    let mut link: Box<dyn RobotLink> = match link_kind {
        LinkKind::Sim => Box::new(SimLink::open(&node, prefix)?),
        #[cfg(feature = "fci")]
        LinkKind::Fci => {
            let args =
                fci.ok_or_else(|| ControllerError::Process("--robot fci needs --robot-ip".into()))?;
            Box::new(duqim_controller::fci::FciLink::connect(
                &args.config(realtime),
            )?)
        }
        #[cfg(not(feature = "fci"))]
        LinkKind::Fci => {
            let _ = fci;
            return Err(ControllerError::Process(
                "built without the fci feature; rebuild with --features fci".into(),
            ));
        }
    };
    // A real robot publishes nothing on our buses: the controller passes its
    // states on to the planner, and the planner's gripper commands to it.
    let bridge = if link.publishes_state() {
        None
    } else {
        let state_pub = services::publisher(&node, prefix, &services::PANDA_STATE)?;
        let gripper_sub = services::subscriber(&node, prefix, &services::GRIPPER_COMMAND)?;
        Some((state_pub, gripper_sub))
    };
    let requests = services::subscriber(&node, prefix, &services::MOTION_REQUEST)?;
    let status_pub = services::publisher(&node, prefix, &services::MOTION_STATUS)?;
    let health_pub = services::publisher(&node, prefix, &services::CONTROLLER_STATUS)?;
    let gravity = if link.robot_compensates_gravity() {
        Gravity::Robot
    } else {
        Gravity::Controller
    };
    let mut ctl = Controller::new(
        PandaModel::default(),
        Gains::default(),
        SafetyConfig::default(),
    )
    .with_gravity(gravity);
    eprintln!("duqim-controller: ready (robot link: {})", link.name());
    let result = control_loop(
        &node,
        &mut *link,
        &mut ctl,
        bridge.as_ref(),
        lockstep,
        until,
        realtime,
        stats,
        (&requests, &status_pub, &health_pub),
    );
    let closed = link.close();
    let ticks = result?;
    closed?;
    Ok(ticks)
}

type Bridge = (
    iceoryx2::port::publisher::Publisher<services::Ipc, JointState, ()>,
    iceoryx2::port::subscriber::Subscriber<services::Ipc, GripperCommand, ()>,
);
type Ports<'a> = (
    &'a iceoryx2::port::subscriber::Subscriber<services::Ipc, MotionRequest, ()>,
    &'a iceoryx2::port::publisher::Publisher<services::Ipc, MotionStatus, ()>,
    &'a iceoryx2::port::publisher::Publisher<services::Ipc, ControllerStatus, ()>,
);

/// Guard trips on their way to the logging thread.
const GUARD_QUEUE: usize = 64;

/// The thread that logs guard trips, fed through a lock-free queue so that
/// the 1 kHz loop never waits on stderr. Dropping it drains and joins it.
struct GuardLog {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl GuardLog {
    fn start() -> (
        heapless::spsc::Producer<'static, duqim_controller::controller::GuardEvent>,
        Self,
    ) {
        use std::sync::atomic::Ordering;
        // One queue per control loop, for the life of the process: leaked
        // once at start so that both threads may hold an end of it.
        let queue: &'static mut heapless::spsc::Queue<_, GUARD_QUEUE> =
            Box::leak(Box::new(heapless::spsc::Queue::new()));
        let (producer, mut consumer) = queue.split();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("guard-log".into())
            .spawn(move || {
                loop {
                    let done = flag.load(Ordering::Acquire);
                    while let Some(e) = consumer.dequeue() {
                        eprintln!("duqim-controller: guard: {e}");
                    }
                    if done {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
            })
            .ok();
        (producer, Self { stop, thread })
    }
}

impl Drop for GuardLog {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Wall time without a joint state, once they flowed, after which the
/// controller gives up on its robot link (the simulator or robot is gone).
const STATE_LOST: Duration = Duration::from_secs(2);

#[allow(clippy::too_many_arguments)]
fn control_loop(
    node: &iceoryx2::node::Node<services::Ipc>,
    link: &mut dyn RobotLink,
    ctl: &mut Controller,
    bridge: Option<&Bridge>,
    lockstep: bool,
    until: Option<Instant>,
    realtime: bool,
    stats: &mut LoopStats,
    (requests, status_pub, health_pub): Ports<'_>,
) -> Result<u64> {
    let mut last_gripper_seq = 0u64;
    let mut ticks = 0u64;
    let mut last_state_ns = 0u64;
    let mut waited = Instant::now();
    let (mut guard_events, _guard_log) = GuardLog::start();
    // Hands the controller's guard trips to the logging thread (lock-free,
    // bounded: a full queue drops the event rather than wait).
    let mut forward = |ctl: &mut Controller| {
        while let Some(e) = ctl.take_event() {
            let _ = guard_events.enqueue(e);
        }
    };
    loop {
        if until.is_some_and(|t| Instant::now() >= t) {
            break;
        }
        let Some(state) = link.receive_state(Duration::from_millis(2))? else {
            ctl.stale_tick();
            forward(ctl);
            if !services::keep_running(node, Duration::ZERO) {
                break;
            }
            if ticks == 0 && waited.elapsed() > Duration::from_secs(30) {
                return Err(ControllerError::NoState { ms: 30_000 });
            }
            // States stopped after they had flowed: the robot (or the
            // simulator) is gone. The stale ticks above already hold the arm.
            if ticks > 0 && waited.elapsed() > STATE_LOST {
                eprintln!(
                    "duqim-controller: no joint state for {} ms after tick {ticks}; the robot link is gone, stopping",
                    STATE_LOST.as_millis()
                );
                return Err(ControllerError::NoState {
                    ms: STATE_LOST.as_millis() as u64,
                });
            }
            continue;
        };
        let t0 = monotonic_ns();
        if lockstep && !ctl.wait_for_due_plan(Duration::from_secs(5)) {
            eprintln!("duqim-controller: the trajectory planner did not answer within 5 s");
        }
        let cmd = ctl.tick(&state);
        let t1 = monotonic_ns();
        forward(ctl);
        link.send_torque(&cmd)?;
        let sent = monotonic_ns();
        ticks += 1;
        if let Some((state_pub, gripper_sub)) = bridge {
            let sample = state_pub.loan_uninit().map_err(ipc("loan state"))?;
            sample
                .write_payload(state)
                .send()
                .map_err(ipc("send state"))?;
            while let Some(c) = gripper_sub
                .receive()
                .map_err(ipc("gripper command receive"))?
            {
                if c.seq != last_gripper_seq {
                    last_gripper_seq = c.seq;
                    if let Err(e) = link.gripper(c.payload()) {
                        eprintln!("duqim-controller: gripper command {}: {e}", c.seq);
                    }
                }
            }
        }
        LoopStats::record(&mut stats.compute, t1 - t0);
        // Stamps share CLOCK_MONOTONIC only in realtime mode (lockstep stamps
        // are simulated time, far from the monotonic clock).
        if let Some(latency) = sent
            .checked_sub(state.stamp_ns)
            .filter(|&l| l < 1_000_000_000)
        {
            LoopStats::record(&mut stats.latency, latency);
            if latency > 1_000_000 {
                stats.missed_deadlines += 1;
            }
            if last_state_ns != 0 {
                LoopStats::record(
                    &mut stats.jitter,
                    (state.stamp_ns.abs_diff(last_state_ns)).abs_diff(1_000_000),
                );
            }
            last_state_ns = state.stamp_ns;
        }
        // Outside the tick: requests, status, health, signals.
        while let Some(r) = requests.receive().map_err(ipc("motion request receive"))? {
            if let Err(e) = ctl.request(r.payload()) {
                eprintln!("duqim-controller: {e}");
            }
        }
        let (status, changed) = ctl.take_status();
        if changed || ticks.is_multiple_of(100) {
            status_pub
                .send_copy(status)
                .map_err(ipc("motion status send"))?;
        }
        if ticks.is_multiple_of(1000) {
            let health = ControllerStatus {
                stamp_ns: sent,
                ticks,
                missed_deadlines: stats.missed_deadlines,
                watchdog_ticks: ctl.watchdog_ticks(),
                tick_ns: LoopStats::summary(&stats.compute),
                latency_ns: LoopStats::summary(&stats.latency),
                realtime: u8::from(realtime),
                _pad: [0; 7],
            };
            health_pub
                .send_copy(health)
                .map_err(ipc("controller status send"))?;
            if !services::keep_running(node, Duration::ZERO) {
                break;
            }
        }
        waited = Instant::now();
    }
    Ok(ticks)
}

fn latency(seconds: u64, sim: Option<PathBuf>, rt: bool) -> Result<()> {
    // Checked before the sum below can wrap.
    duqim_shared::validate::count("--seconds", seconds, 1, 86_400)
        .map_err(|e| ControllerError::Config(e.to_string()))?;
    let sim = match sim {
        Some(p) => p,
        None => std::env::current_exe()
            .map_err(|e| ControllerError::Process(format!("cannot find this executable: {e}")))?
            .with_file_name("duqim-sim"),
    };
    let prefix = format!("latency-{}/", std::process::id());
    let mut child = Process::new(&sim)
        .args([
            "run",
            "--realtime",
            "--family",
            "random",
            "--seed",
            "1",
            "--camera-period",
            "0",
            "--prefix",
            &prefix,
        ])
        .spawn()
        .map_err(|e| {
            ControllerError::Process(format!(
                "cannot start {}: {e}; build it with cargo build --release -p duqim-sim",
                sim.display()
            ))
        })?;
    let rt = rt && try_realtime();
    let mut stats = LoopStats::default();
    // Let the simulator settle its pile and start before measuring.
    let result = control(
        &prefix,
        LinkKind::Sim,
        None,
        rt,
        false,
        Some(Instant::now() + Duration::from_secs(seconds + 3)),
        &mut stats,
    );
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let _ = child.wait();
    let ticks = result?;
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "duqim-controller latency: sim realtime + controller, {ticks} ticks, load average {}",
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    print!("{}", stats.table());
    Ok(())
}

#[cfg(feature = "fci")]
fn rehearse(
    args: &FciArgs,
    hold_s: f64,
    report: Option<&std::path::Path>,
    trajectory: Option<&std::path::Path>,
    rt: bool,
) -> Result<()> {
    use duqim_controller::fci::FciLink;
    if !(hold_s.is_finite() && (0.0..=600.0).contains(&hold_s)) {
        return Err(ControllerError::Process(format!(
            "--hold-seconds {hold_s} must be between 0 and 600"
        )));
    }
    let realtime = rt && try_realtime();
    let mut link = FciLink::connect(&args.config(rt))?;
    eprintln!(
        "duqim-controller: rehearsal on {} (FCI v{}){}",
        args.robot_ip,
        link.protocol_version(),
        if realtime {
            ", real-time scheduling on"
        } else {
            ""
        }
    );
    let mut ctl = Controller::new(
        PandaModel::default(),
        Gains::default(),
        SafetyConfig::default(),
    )
    .with_gravity(Gravity::Robot);
    let result = duqim_controller::rehearsal::rehearse(
        &mut link,
        &mut ctl,
        hold_s,
        !args.no_gripper,
        trajectory,
    );
    let closed = link.close();
    let reports = result?;
    closed?;
    print!("{}", duqim_controller::rehearsal::table(&reports));
    if let Some(path) = report {
        let text = serde_json::to_string_pretty(&reports)
            .map_err(|e| ControllerError::Process(format!("cannot encode the report: {e}")))?;
        std::fs::write(path, text).map_err(|e| {
            ControllerError::Process(format!("cannot write {}: {e}", path.display()))
        })?;
    }
    if reports.iter().all(|r| r.passed) {
        Ok(())
    } else {
        Err(ControllerError::Process(
            "a rehearsal scenario failed (see the table)".into(),
        ))
    }
}

#[cfg(not(feature = "fci"))]
fn rehearse(
    _: &FciArgs,
    _: f64,
    _: Option<&std::path::Path>,
    _: Option<&std::path::Path>,
    _: bool,
) -> Result<()> {
    Err(ControllerError::Process(
        "built without the fci feature; rebuild with --features fci".into(),
    ))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            robot,
            fci,
            prefix,
            rt,
            lockstep,
        } => (|| {
            let kind: LinkKind = robot.parse()?;
            if kind == LinkKind::Fci && lockstep {
                return Err(ControllerError::Process(
                    "--lockstep is for the simulator only; a real robot runs in real time".into(),
                ));
            }
            let realtime = rt && try_realtime();
            let mut stats = LoopStats::default();
            let ticks = control(
                &prefix,
                kind,
                Some(&fci),
                realtime,
                lockstep,
                None,
                &mut stats,
            )?;
            eprintln!(
                "duqim-controller: stopped after {ticks} ticks (real-time scheduling {})",
                if realtime { "on" } else { "off" }
            );
            eprint!("{}", stats.table());
            Ok(())
        })(),
        Command::Latency { seconds, sim, rt } => latency(seconds, sim, rt),
        Command::Rehearse {
            fci,
            hold_seconds,
            report,
            trajectory,
            rt,
        } => rehearse(
            &fci,
            hold_seconds,
            report.as_deref(),
            trajectory.as_deref(),
            rt,
        ),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("duqim-controller: {e}");
            // The same codes as every binary: 2 bad usage, 1 the job failed.
            match e {
                ControllerError::Config(_) => ExitCode::from(2),
                // A peer died or never answered.
                ControllerError::NoState { .. } => ExitCode::from(3),
                _ => ExitCode::FAILURE,
            }
        }
    }
}
