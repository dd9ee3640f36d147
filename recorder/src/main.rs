//! `duqim-recorder run`: records one system's published messages into a
//! Rerun recording until SIGINT or SIGTERM, then prints what it holds.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};
use duqim_recorder::{Options, record};
use duqim_shared::exit::ExitStatus;

#[derive(Parser)]
#[command(
    version,
    about = "DUQIM-Net recorder: frames, estimates, decisions, the arm and ground truth into a Rerun .rrd"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Record until stopped (SIGINT, SIGTERM); exits 0 once the file is complete.
    Run {
        /// Service-name prefix of the system to record.
        #[arg(long, default_value = "")]
        prefix: String,
        /// The recording to write (`.rrd`; open it with `rerun FILE`).
        #[arg(long)]
        out: PathBuf,
        /// Robot time between two joint states recorded (ms): the arm drawn
        /// at 50 Hz looks the same as at 1 kHz and costs 20× less.
        #[arg(long, default_value_t = 20)]
        state_period_ms: u64,
        /// Messages waiting for the writer at most; beyond, they are
        /// dropped and counted, never waited for.
        #[arg(long, default_value_t = 4096)]
        queue: usize,
        /// Of those, camera frames and grasp maps (megabytes each) at most.
        #[arg(long, default_value_t = 16)]
        frame_queue: usize,
        /// The recording's name in the viewer (default: the episode's
        /// stamp from DUQIM_EPISODE, else the file's name).
        #[arg(long)]
        name: Option<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    duqim_shared::logging::init();
    let Command::Run {
        prefix,
        out,
        state_period_ms,
        queue,
        frame_queue,
        name,
    } = cli.command;
    let name = name
        .or_else(|| std::env::var(duqim_shared::logging::EPISODE_ENV).ok())
        .unwrap_or_else(|| {
            out.file_stem()
                .map_or("duqim".into(), |s| s.to_string_lossy().into_owned())
        });
    let opts = Options {
        prefix,
        out,
        state_period_ns: state_period_ms.saturating_mul(1_000_000),
        queue,
        heavy_queue: frame_queue,
        poll: Duration::from_millis(1),
        name,
    };
    let path = opts.out.clone();
    match record(&opts, || {
        tracing::info!("ready: recording into {}", path.display())
    }) {
        Ok(summary) => {
            tracing::info!("recording {} complete", opts.out.display());
            print!("{}", summary.table());
            if summary.paint_failures > 0 {
                tracing::warn!("{} messages Rerun refused to log", summary.paint_failures);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(e.exit_code())
        }
    }
}
