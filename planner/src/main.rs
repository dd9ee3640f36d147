//! `duqim-planner run`: one bin-clearing episode; prints and writes its figures.
//! `table`: Table III from episode JSON; `latency`: the frame → decision probe.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use duqim_planner::decision::{DecisionConfig, Policy};
use duqim_planner::episode::{EpisodeConfig, run_episode};
use duqim_planner::workcell::Workcell;
use duqim_planner::{PlannerError, Result};
use duqim_shared::exit::ExitStatus;

#[derive(Parser)]
#[command(
    version,
    about = "DUQIM-Net planner: Alg. 1 action selection and grasp execution"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one bin-clearing episode against running sim, controller and perception.
    Run {
        /// `duqim` (Alg. 1: H_max over all objects), `duqim-target` (the
        /// chosen object's entropy only) or `baseline` (grasp quality only).
        #[arg(long, value_enum, default_value_t = Policy::Duqim)]
        policy: Policy,
        /// Service-name prefix.
        #[arg(long, default_value = "")]
        prefix: String,
        /// Entropy threshold H_th (nats).
        #[arg(long, default_value_t = DecisionConfig::default().h_th)]
        h_th: f32,
        /// P(¬ε) at which an object counts as safe to grasp.
        #[arg(long, default_value_t = DecisionConfig::default().safe_threshold)]
        safe_threshold: f32,
        /// Extra views per decision before grasping regardless.
        #[arg(long, default_value_t = DecisionConfig::default().max_views)]
        max_views: usize,
        /// A chosen grasp below this quality on an object within reach of a
        /// wall is preceded by a push away from it; 0 never pushes first.
        #[arg(long, default_value_t = DecisionConfig::default().push_below)]
        push_below: f32,
        /// Actions after which the episode ends.
        #[arg(long, default_value_t = EpisodeConfig::default().max_actions)]
        max_actions: usize,
        /// Seconds to wait for another process before giving up.
        #[arg(long, default_value_t = 60.0)]
        timeout: f64,
        /// Write the episode's figures here as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Labels copied into the JSON (scene family, seed, perception backend).
        #[arg(long, default_value = "")]
        label: Vec<String>,
        /// A real cell: no ground truth to score against. Grasp success is
        /// the gripper's judgement; order error and clearing stay unknown.
        #[arg(long)]
        unscored: bool,
        /// Hold the simulator's clock (it runs with `--planner-clock`):
        /// simulated time stops while perception and the planner think, so
        /// the episode repeats exactly at any load.
        #[arg(long)]
        planner_clock: bool,
        /// The cell's description (config/workcell.toml); without it, the
        /// standard cell the simulator builds by default.
        #[arg(long)]
        workcell: Option<PathBuf>,
    },
    /// Time frames from capture to decision (simulator in --realtime mode);
    /// prints a percentile table. The arm stays where it is.
    Latency {
        /// Service-name prefix.
        #[arg(long, default_value = "")]
        prefix: String,
        /// Frames to time.
        #[arg(long, default_value_t = 300)]
        frames: usize,
        /// Policy whose decision is timed.
        #[arg(long, value_enum, default_value_t = Policy::Duqim)]
        policy: Policy,
        /// Seconds to wait for another process before giving up.
        #[arg(long, default_value_t = 60.0)]
        timeout: f64,
        /// The cell's description (config/workcell.toml); without it, the
        /// standard cell.
        #[arg(long)]
        workcell: Option<PathBuf>,
    },
    /// Aggregate episode JSON files into the Table III layout.
    Table {
        /// Folder searched (recursively) for episode-*.json; give it again
        /// for more folders (one table over all of them).
        #[arg(long, required = true)]
        runs: Vec<PathBuf>,
        /// Write the Markdown table here (printed too).
        #[arg(long)]
        markdown: Option<PathBuf>,
        /// Write the table as JSON here (for `scripts/plots.py`).
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Table {
            runs,
            markdown,
            json,
        } => table(&runs, markdown.as_deref(), json.as_deref()),
        Command::Latency {
            prefix,
            frames,
            policy,
            timeout,
            workcell,
        } => latency(&prefix, frames, policy, timeout, workcell.as_deref()),
        run @ Command::Run { .. } => episode(run),
    }
}

fn table(runs: &[PathBuf], markdown: Option<&Path>, json: Option<&Path>) -> Result<()> {
    use duqim_planner::table;
    let cells = table::collect(runs)?;
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&table::json(&cells))
            .map_err(|e| PlannerError::Config(e.to_string()))?;
        std::fs::write(path, text + "\n").map_err(|source| PlannerError::Io {
            path: path.to_owned(),
            source,
        })?;
    }
    let h_th = f64::from(duqim_planner::decision::DecisionConfig::default().h_th);
    let results = table::markdown(&cells);
    let decisions = table::decisions_markdown(&cells, h_th);
    let failures = table::failures_markdown(&cells);
    let scenes = table::scenes_markdown(&cells);
    let scene_note = table::SCENE_DEFINITIONS;
    // A closed pipe (`| head`) ends the listing, not the process with a panic.
    let _ = std::io::Write::write_all(
        &mut std::io::stdout(),
        format!("{results}\n{scenes}\n{scene_note}\n\n{decisions}\n{failures}").as_bytes(),
    );
    if let Some(path) = markdown {
        let doc = format!(
            "# Bin clearing in the simulator (Table III layout)\n\nRegenerate: `bash scripts/experiment.sh` \\\n(episodes under `{}`).\n\n{results}\n## How sure, over scenes\n\n{scenes}\n{scene_note}\n\n## DUQIM-Net's decisions (H_th {h_th:.2})\n\n{decisions}\n## Why grasps failed\n\nOne reason per failed attempt, the first that applies in this order: aborted (a guard stopped the motion), blocked (the fingers met something above the grasp height), missed (closed on nothing), neighbour lifted (two or more objects rose in the lift), slipped in lift, dropped in carry, outside box (held to the drop-off pose, nothing entered the box). The scorer labels them from the gripper and ground truth; no decision reads them.\n\n{failures}",
            runs.iter()
                .map(|r| r.display().to_string())
                .collect::<Vec<_>>()
                .join("`, `")
        );
        std::fs::write(path, doc).map_err(|source| PlannerError::Io {
            path: path.to_owned(),
            source,
        })?;
    }
    Ok(())
}

/// A rejected option: bad usage (exit code 2).
fn usage(e: duqim_shared::Error) -> PlannerError {
    PlannerError::Config(e.to_string())
}

fn latency(
    prefix: &str,
    frames: usize,
    policy: Policy,
    timeout: f64,
    workcell: Option<&Path>,
) -> Result<()> {
    duqim_shared::validate::count("--frames", frames as u64, 1, 1_000_000).map_err(usage)?;
    let timeout = duqim_shared::validate::seconds("--timeout", timeout).map_err(usage)?;
    let cell = Workcell::from_arg(workcell)?;
    let mut robot = duqim_planner::robot::Robot::open(prefix)?;
    robot.timeout = timeout;
    let views = duqim_planner::views::candidate_views(&cell);
    let cfg = DecisionConfig::default();
    let report = duqim_planner::latency::probe(&mut robot, frames, policy, &cfg, &views)?;
    print!("{}", report.table());
    Ok(())
}

fn episode(command: Command) -> Result<()> {
    let Command::Run {
        policy,
        prefix,
        h_th,
        safe_threshold,
        max_views,
        push_below,
        max_actions,
        timeout,
        json,
        label,
        unscored,
        planner_clock,
        workcell,
    } = command
    else {
        return Err(PlannerError::Config("not a run command".into()));
    };
    let timeout = duqim_shared::validate::seconds("--timeout", timeout).map_err(usage)?;
    let cfg = EpisodeConfig {
        prefix,
        policy,
        decision: DecisionConfig {
            h_th,
            safe_threshold,
            max_views,
            push_below,
            ..DecisionConfig::default()
        },
        max_actions,
        timeout,
        scored: !unscored,
        planner_clock,
        cell: Workcell::from_arg(workcell.as_deref())?,
        ..EpisodeConfig::default()
    };
    let score = run_episode(&cfg)?;
    println!(
        "episode ({policy:?}): {} attempts, {} successes, {} views; grasp success {:.1} %, action efficiency {:.1} %, order error {:.1} %; cleared {}/{} ({}), spilled {} ({} delivered before), broken {}; {:.1} s robot time, {:.1} s wall",
        score.grasp_attempts,
        score.grasp_successes,
        score.views_added,
        score.grasp_success_pct,
        score.action_efficiency_pct,
        score.order_error_pct,
        score.cleared,
        score.objects,
        score.end,
        score.spilled,
        score.spilled_delivered,
        score.broken,
        score.robot_seconds,
        score.wall_seconds
    );
    if let Some(path) = json {
        let mut v =
            serde_json::to_value(&score).map_err(|e| PlannerError::Config(e.to_string()))?;
        v["policy"] = serde_json::to_value(policy).unwrap_or_default();
        v["labels"] = serde_json::json!(label);
        let text =
            serde_json::to_string_pretty(&v).map_err(|e| PlannerError::Config(e.to_string()))?;
        std::fs::write(&path, text + "\n").map_err(|source| PlannerError::Io {
            path: path.clone(),
            source,
        })?;
    }
    Ok(())
}

fn main() -> ExitCode {
    duqim_shared::logging::init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(e.exit_code())
        }
    }
}
