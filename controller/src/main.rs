//! `duqim-controller`: the 1 kHz joint controller as a process.

use std::path::PathBuf;
use std::process::{Command as Process, ExitCode};
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use duqim_controller::link::{LinkKind, RobotLink, SimLink};
use duqim_controller::node::{self, NodeConfig};
use duqim_controller::stats::LoopStats;
use duqim_controller::{ControllerError, Result};
use duqim_shared::exit::ExitStatus;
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
        /// The robot link: `sim` (duqim-sim over iceoryx2) or `fci` (a Franka,
        /// or franka-sim, over the Franka Control Interface).
        #[arg(long, value_enum, default_value_t = LinkKind::Sim)]
        robot: LinkKind,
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
        /// Lockstep: sleep between the simulator's steps (woken by its event)
        /// instead of spinning, so that a simulator and controller pair takes
        /// about one core: for episodes side by side. Costs about 30 % of a
        /// lone episode's speed.
        #[arg(long, requires = "lockstep")]
        lockstep_sleep: bool,
        /// Realtime: busy-poll for each state instead of sleeping until the
        /// simulator's event wakes the loop. Only on a core of its own
        /// (isolcpus): spinning beside other work takes that work's core.
        #[arg(long, conflicts_with = "lockstep")]
        spin: bool,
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
        /// SCHED_FIFO 80 and mlockall for the control loop, where allowed (says
        /// so if refused); on a PREEMPT_RT kernel franka-rs's real-time check
        /// is enforced too, as on the robot's PC.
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
        /// Busy-poll for each state instead of sleeping on the simulator's
        /// event (as `run --spin`).
        #[arg(long)]
        spin: bool,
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
    /// The link's settings. `realtime`: the loop asked for real-time
    /// scheduling. franka-rs's own check (a PREEMPT_RT kernel, else it
    /// refuses to connect) is enforced only on such a kernel; elsewhere the
    /// loop keeps the SCHED_FIFO it took itself ([`try_realtime`]) and says so.
    fn config(&self, realtime: bool) -> duqim_controller::fci::FciConfig {
        let rt_kernel = duqim_shared::sched::preempt_rt();
        if realtime && !rt_kernel {
            tracing::warn!(
                "no PREEMPT_RT kernel: franka-rs's real-time check is not enforced; \
                 the control loop runs at SCHED_FIFO 80 on this kernel"
            );
        }
        duqim_controller::fci::FciConfig {
            address: self.robot_ip.clone(),
            realtime: realtime && rt_kernel,
            recover: self.recover,
            gripper: !self.no_gripper,
        }
    }
}

/// SCHED_FIFO priority 80 and locked memory, when the process may; says
/// what was refused and why.
fn try_realtime() -> bool {
    let fifo = duqim_shared::sched::fifo(80);
    let locked = duqim_shared::sched::lock_memory();
    for refused in [&fifo, &locked]
        .into_iter()
        .filter_map(|r| r.as_ref().err())
    {
        tracing::warn!("{refused}; running best-effort");
    }
    fifo.is_ok()
}

/// How the controller waits for the simulator's next state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StateWait {
    /// Spinning: the fastest, with a core to itself.
    Spin,
    /// Sleeping on the simulator's event, for cores that are shared.
    Sleep,
}

/// The control loop on the chosen link until a signal or `until`; in
/// lockstep with the simulator, or on the wall clock.
#[allow(clippy::too_many_arguments)]
fn control(
    prefix: &str,
    link_kind: LinkKind,
    fci: Option<&FciArgs>,
    realtime: bool,
    lockstep: bool,
    wait: StateWait,
    until: Option<Instant>,
    stats: &mut LoopStats,
) -> Result<u64> {
    let node = services::process_node("duqim-controller", prefix)?;
    let mut link: Box<dyn RobotLink> = match link_kind {
        LinkKind::Sim => Box::new(SimLink::open(
            &node,
            prefix,
            wait == StateWait::Sleep,
            lockstep,
        )?),
        #[cfg(feature = "fci")]
        LinkKind::Fci => {
            let args =
                fci.ok_or_else(|| ControllerError::Config("--robot fci needs --robot-ip".into()))?;
            Box::new(duqim_controller::fci::FciLink::connect(
                &args.config(realtime),
            )?)
        }
        #[cfg(not(feature = "fci"))]
        LinkKind::Fci => {
            let _ = fci;
            return Err(ControllerError::Config(
                "built without the fci feature; rebuild with --features fci".into(),
            ));
        }
    };
    let cfg = NodeConfig {
        prefix: prefix.to_owned(),
        realtime,
        lockstep,
        until,
    };
    let result = node::run(&node, &mut *link, &cfg, stats);
    let closed = link.close();
    let ticks = result?;
    closed?;
    Ok(ticks)
}

fn latency(seconds: u64, sim: Option<PathBuf>, rt: bool, wait: StateWait) -> Result<()> {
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
            ControllerError::Config(format!(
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
        wait,
        Some(Instant::now() + Duration::from_secs(seconds + 3)),
        &mut stats,
    );
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let _ = child.wait();
    let ticks = result?;
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "duqim-controller latency: sim realtime + controller ({}), {ticks} ticks, load average {}",
        match wait {
            StateWait::Spin => "spinning for states",
            StateWait::Sleep => "sleeping until each state",
        },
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
        return Err(ControllerError::Config(format!(
            "--hold-seconds {hold_s} must be between 0 and 600"
        )));
    }
    let realtime = rt && try_realtime();
    let mut link = FciLink::connect(&args.config(realtime))?;
    tracing::info!(
        "rehearsal on {} (FCI v{}){}",
        args.robot_ip,
        link.protocol_version(),
        if realtime {
            ", real-time scheduling on"
        } else {
            ""
        }
    );
    use duqim_controller::controller::{Controller, SafetyConfig};
    use duqim_controller::law::{Gains, Gravity};
    let mut ctl = Controller::new(
        duqim_shared::panda::PandaModel::default(),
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
        std::fs::write(path, text).map_err(|source| ControllerError::Io {
            path: path.to_owned(),
            source,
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
    Err(ControllerError::Config(
        "built without the fci feature; rebuild with --features fci".into(),
    ))
}

fn main() -> ExitCode {
    duqim_shared::logging::init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            robot,
            fci,
            prefix,
            rt,
            lockstep,
            lockstep_sleep,
            spin,
        } => (|| {
            let kind = robot;
            if kind == LinkKind::Fci && lockstep {
                return Err(ControllerError::Config(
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
                // Lockstep spins unless asked to sleep (a lone episode runs
                // fastest so); realtime sleeps unless asked to spin.
                if spin || (lockstep && !lockstep_sleep) {
                    StateWait::Spin
                } else {
                    StateWait::Sleep
                },
                None,
                &mut stats,
            )?;
            tracing::info!(
                "stopped after {ticks} ticks (real-time scheduling {})",
                if realtime { "on" } else { "off" }
            );
            // A report, not a log event: on stdout, as `latency`'s.
            print!("{}", stats.table());
            Ok(())
        })(),
        Command::Latency {
            seconds,
            sim,
            rt,
            spin,
        } => latency(
            seconds,
            sim,
            rt,
            if spin {
                StateWait::Spin
            } else {
                StateWait::Sleep
            },
        ),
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
            tracing::error!("{e}");
            ExitCode::from(e.exit_code())
        }
    }
}
