//! `duqim-controller`: the 1 kHz joint controller as a process.

use std::path::PathBuf;
use std::process::{Command as Process, ExitCode};
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use duqim_controller::controller::{Controller, SafetyConfig};
use duqim_controller::law::Gains;
use duqim_controller::link::{LinkKind, RobotLink, SimLink};
use duqim_controller::stats::LoopStats;
use duqim_controller::{ControllerError, Result};
use duqim_shared::clock::monotonic_ns;
use duqim_shared::msg::{ControllerStatus, MotionRequest, MotionStatus};
use duqim_shared::panda::PandaModel;
use duqim_shared::services;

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
        /// The robot link: `sim` (duqim-sim over iceoryx2).
        #[arg(long, default_value = "sim")]
        robot: String,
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

fn ipc(what: &'static str) -> impl Fn(&dyn std::fmt::Debug) -> ControllerError {
    move |e| ControllerError::Ipc {
        what,
        detail: format!("{e:?}"),
    }
}

/// The control loop until a signal or `until`.
fn control(
    prefix: &str,
    link_kind: LinkKind,
    realtime: bool,
    lockstep: bool,
    until: Option<Instant>,
    stats: &mut LoopStats,
) -> Result<u64> {
    // `realtime` only marks the health message: whether SCHED_FIFO is on.
    let node = services::node("duqim-controller")?;
    let mut link: Box<dyn RobotLink> = match link_kind {
        LinkKind::Sim => Box::new(SimLink::open(&node, prefix)?),
    };
    let requests = services::open::<MotionRequest>(&node, prefix, &services::MOTION_REQUEST)?
        .subscriber_builder()
        .create()
        .map_err(|e| ipc("motion request subscriber")(&e))?;
    let status_pub = services::open::<MotionStatus>(&node, prefix, &services::MOTION_STATUS)?
        .publisher_builder()
        .create()
        .map_err(|e| ipc("motion status publisher")(&e))?;
    let health_pub =
        services::open::<ControllerStatus>(&node, prefix, &services::CONTROLLER_STATUS)?
            .publisher_builder()
            .create()
            .map_err(|e| ipc("controller status publisher")(&e))?;
    let mut ctl = Controller::new(
        PandaModel::default(),
        Gains::default(),
        SafetyConfig::default(),
    );
    eprintln!("duqim-controller: ready (robot link: {})", link.name());
    let mut ticks = 0u64;
    let mut last_state_ns = 0u64;
    let mut waited = Instant::now();
    loop {
        if until.is_some_and(|t| Instant::now() >= t) {
            break;
        }
        let Some(state) = link.receive_state(Duration::from_millis(2))? else {
            ctl.stale_tick();
            if node.wait(Duration::ZERO).is_err() {
                break;
            }
            if ticks == 0 && waited.elapsed() > Duration::from_secs(30) {
                return Err(ControllerError::NoState { ms: 30_000 });
            }
            continue;
        };
        let t0 = monotonic_ns();
        if lockstep && !ctl.wait_for_due_plan(Duration::from_secs(5)) {
            eprintln!("duqim-controller: the trajectory planner did not answer within 5 s");
        }
        let cmd = ctl.tick(&state);
        let t1 = monotonic_ns();
        link.send_torque(&cmd)?;
        let sent = monotonic_ns();
        ticks += 1;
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
        while let Some(r) = requests
            .receive()
            .map_err(|e| ipc("motion request receive")(&e))?
        {
            if let Err(e) = ctl.request(r.payload()) {
                eprintln!("duqim-controller: {e}");
            }
        }
        let (status, changed) = ctl.take_status();
        if changed || ticks.is_multiple_of(100) {
            status_pub
                .send_copy(status)
                .map_err(|e| ipc("motion status send")(&e))?;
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
                .map_err(|e| ipc("controller status send")(&e))?;
            if node.wait(Duration::ZERO).is_err() {
                break;
            }
        }
        waited = Instant::now();
    }
    Ok(ticks)
}

fn latency(seconds: u64, sim: Option<PathBuf>, rt: bool) -> Result<()> {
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            robot,
            prefix,
            rt,
            lockstep,
        } => (|| {
            let kind: LinkKind = robot.parse()?;
            let realtime = rt && try_realtime();
            let mut stats = LoopStats::default();
            let ticks = control(&prefix, kind, realtime, lockstep, None, &mut stats)?;
            eprintln!(
                "duqim-controller: stopped after {ticks} ticks (real-time scheduling {})",
                if realtime { "on" } else { "off" }
            );
            eprint!("{}", stats.table());
            Ok(())
        })(),
        Command::Latency { seconds, sim, rt } => latency(seconds, sim, rt),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("duqim-controller: {e}");
            ExitCode::FAILURE
        }
    }
}
