//! `duqim-perception run` serves scene estimates; `eval` scores Adj-Net, `eval-grasp` the grasp network.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use duqim_perception::adjnet::{self, AdjNet};
use duqim_perception::eval::grasp::{self as grasp_eval, GraspEvalConfig, LabelScope};
use duqim_perception::eval::{self, EvalConfig};
use duqim_perception::grasp::GraspConfig;
use duqim_perception::grasp_net::{GraspNet, MapGraspConfig};
use duqim_perception::oracle::{Oracle, OracleConfig};
use duqim_perception::serve::{Backend, GraspSource, ServeConfig, serve};
use duqim_perception::{PerceptionError, Result};
use duqim_shared::exit::ExitStatus;

#[derive(Parser)]
#[command(
    version,
    about = "DUQIM-Net perception: Adj-Net (ONNX Runtime) or the ground-truth oracle"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BackendKind {
    /// Adj-Net on the RGB image.
    Adjnet,
    /// ORACLE: the simulator's ground truth plus noise (simulation only).
    Oracle,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum GraspKind {
    /// The grasp network's maps (GR-ConvNet-style), vetted by the hand-fit check.
    Network,
    /// The analytic depth-based detector.
    Analytic,
}

/// Adj-Net's model and decoding, the same for serving and for scoring.
#[derive(clap::Args)]
struct AdjNetArgs {
    /// The ONNX model (the Adj-Net backend's).
    #[arg(long, default_value = "models/adjnet.onnx")]
    model: PathBuf,
    /// Keep detections with P(object) at least this (chosen on the
    /// validation split for models/adjnet.onnx; see its card).
    #[arg(long, default_value_t = adjnet::OBJECT_THRESHOLD)]
    threshold: f32,
    /// Drop detections overlapping a better one by more than this IoU (1: off).
    #[arg(long, default_value_t = adjnet::NMS_IOU)]
    nms: f32,
    /// ONNX Runtime intra-op threads (the grasp network's too, with `run`).
    #[arg(long, default_value_t = 1)]
    threads: usize,
}

impl AdjNetArgs {
    /// Refuses thresholds and counts that make no sense (NaN among them).
    fn check(&self) -> Result<()> {
        check_options(self.threads, Some(self.nms))?;
        duqim_shared::validate::in_range(
            "--threshold (a probability)",
            f64::from(self.threshold),
            0.0,
            1.0,
        )
        .map_err(|e| PerceptionError::Config(e.to_string()))?;
        Ok(())
    }
}

#[derive(Subcommand)]
enum Command {
    /// Serve scene estimates for camera frames over iceoryx2.
    Run {
        /// Backend.
        #[arg(long, value_enum, default_value = "adjnet")]
        backend: BackendKind,
        #[command(flatten)]
        adjnet: AdjNetArgs,
        /// Where grasps come from.
        #[arg(long, value_enum, default_value = "network")]
        grasps: GraspKind,
        /// The grasp network's ONNX model (`--grasps network`).
        #[arg(long, default_value = "models/grasp.onnx")]
        grasp_model: PathBuf,
        /// Service-name prefix.
        #[arg(long, default_value = "")]
        prefix: String,
        /// Stop after this many estimates.
        #[arg(long)]
        max_frames: Option<u64>,
        /// Stop after this many seconds without a frame.
        #[arg(long)]
        idle_timeout: Option<f64>,
        /// Oracle: probability that a visible object is missed.
        #[arg(long, default_value_t = 0.0)]
        oracle_miss: f64,
        /// Oracle: box jitter standard deviation (px).
        #[arg(long, default_value_t = 0.0)]
        oracle_jitter: f64,
        /// Oracle: probability that a relation probability is flipped.
        #[arg(long, default_value_t = 0.0)]
        oracle_flip: f64,
        /// Oracle: relation probabilities lie within this of 0/1 (≤ 0.5).
        #[arg(long, default_value_t = 0.0)]
        oracle_blur: f64,
        /// Oracle: noise seed.
        #[arg(long, default_value_t = 0)]
        oracle_seed: u64,
        /// The cell's description (config/workcell.toml): grasps stay inside
        /// its bin. Without it, the standard cell.
        #[arg(long)]
        workcell: Option<PathBuf>,
    },
    /// VMRN metrics (OR, OP, IA), calibration and latency of a model on a data set.
    Eval {
        /// Data-set folder in the VMRD layout (repeatable).
        #[arg(long, required = true)]
        data: Vec<PathBuf>,
        /// Split (ImageSets/Main/<split>.txt).
        #[arg(long, default_value = "test")]
        split: String,
        #[command(flatten)]
        adjnet: AdjNetArgs,
        /// Also write the figures as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Algorithm 1's entropy threshold H_th (nats), for the share of views it finds certain.
        #[arg(long, default_value_t = 0.45)]
        h_th: f32,
    },
    /// The rectangle metric of the grasp network (and the analytic detector) on a data set.
    EvalGrasp {
        /// Data-set folder written by `duqim-sim dataset` (repeatable).
        #[arg(long, required = true)]
        data: Vec<PathBuf>,
        /// Split (ImageSets/Main/<split>.txt).
        #[arg(long, default_value = "test")]
        split: String,
        /// The grasp network's ONNX model.
        #[arg(long, default_value = "models/grasp.onnx")]
        model: PathBuf,
        /// ONNX Runtime intra-op threads.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Also write the figures as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// The labels the network learned: `scene` (the sidecar's `grasps`) or
        /// `object` (each object's own geometry, `grasps_object`).
        #[arg(long, value_enum, default_value_t = LabelScope::Scene)]
        labels: LabelScope,
    },
}

/// Most ONNX Runtime threads an option may ask for: more than a robot PC has
/// cores only slows start-up (1000 took about 100 s, past the launcher's wait).
const MAX_THREADS: u64 = 64;

/// Checks the options every network command shares.
fn check_options(threads: usize, nms: Option<f32>) -> Result<()> {
    let usage = |e: duqim_shared::Error| PerceptionError::Config(e.to_string());
    duqim_shared::validate::count("--threads", threads as u64, 1, MAX_THREADS).map_err(usage)?;
    if let Some(nms) = nms {
        duqim_shared::validate::in_range(
            "--nms (an IoU; 1 turns it off)",
            f64::from(nms),
            0.0,
            1.0,
        )
        .map_err(usage)?;
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run {
            backend,
            adjnet,
            grasps,
            grasp_model,
            prefix,
            workcell,
            max_frames,
            idle_timeout,
            oracle_miss,
            oracle_jitter,
            oracle_flip,
            oracle_blur,
            oracle_seed,
        } => {
            adjnet.check()?;
            let cell = duqim_shared::workcell::Workcell::from_arg(workcell.as_deref())?;
            let idle_timeout = idle_timeout
                .map(|s| duqim_shared::validate::seconds("--idle-timeout", s))
                .transpose()
                .map_err(|e| PerceptionError::Config(e.to_string()))?;
            let backend = match backend {
                BackendKind::Adjnet => Backend::AdjNet {
                    model: Box::new(AdjNet::load(&adjnet.model, adjnet.threads)?),
                    threshold: adjnet.threshold,
                    nms_iou: adjnet.nms,
                },
                BackendKind::Oracle => {
                    tracing::warn!("ORACLE backend (ground truth + noise), simulation only");
                    Backend::Oracle(Box::new(Oracle::new(OracleConfig {
                        miss: oracle_miss,
                        jitter_px: oracle_jitter,
                        flip: oracle_flip,
                        blur: oracle_blur,
                        seed: oracle_seed,
                        ..OracleConfig::default()
                    })?))
                }
            };
            let grasps = match grasps {
                GraspKind::Network => GraspSource::Network {
                    model: Box::new(GraspNet::load(&grasp_model, adjnet.threads)?),
                    maps: MapGraspConfig::default(),
                },
                GraspKind::Analytic => GraspSource::Analytic,
            };
            let report = serve(ServeConfig {
                prefix,
                backend,
                grasps,
                grasp: GraspConfig {
                    bin: cell.bin,
                    ..GraspConfig::default()
                },
                max_frames,
                idle_timeout,
            })?;
            let p = &report.processing_us;
            tracing::info!(
                "{} estimates, {} frames skipped, {} refused; processing median {:.2} ms, p99 {:.2} ms",
                report.estimates,
                report.skipped,
                report.refused,
                p.value_at_quantile(0.5) as f64 / 1e3,
                p.value_at_quantile(0.99) as f64 / 1e3
            );
            if let Some(r) = report.last_refusal {
                tracing::warn!("last refused frame: {r}");
            }
            Ok(())
        }
        Command::Eval {
            data,
            split,
            adjnet,
            json,
            h_th,
        } => {
            adjnet.check()?;
            if !(h_th.is_finite() && h_th >= 0.0) {
                return Err(PerceptionError::Config(format!(
                    "--h-th {h_th} must be a finite entropy ≥ 0 (nats)"
                )));
            }
            let cfg = EvalConfig {
                data,
                split,
                model: adjnet.model,
                threshold: adjnet.threshold,
                nms_iou: adjnet.nms,
                threads: adjnet.threads,
                h_th,
            };
            let r = eval::evaluate(&cfg)?;
            print!("{}", eval::table(&r));
            if let Some(path) = json {
                eval::write_json(&path, &eval::to_json(&cfg, &r))?;
            }
            Ok(())
        }
        Command::EvalGrasp {
            data,
            split,
            model,
            threads,
            json,
            labels,
        } => {
            check_options(threads, None)?;
            let cfg = GraspEvalConfig {
                data,
                split,
                model,
                threads,
                labels,
            };
            let r = grasp_eval::evaluate(&cfg)?;
            print!("{}", grasp_eval::table(&r));
            if let Some(path) = json {
                eval::write_json(&path, &grasp_eval::to_json(&cfg, &r))?;
            }
            Ok(())
        }
    }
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
