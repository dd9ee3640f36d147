//! `duqim-sim`: the simulated Panda, its bins and its camera, as a process.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use duqim_shared::exit::ExitStatus;
use duqim_shared::panda::{PandaModel, READY};
use duqim_shared::workcell::Workcell;
use duqim_sim::camera::CameraConfig;
use duqim_sim::scene::{Family, Generator, SceneFile, default_catalogue, generate_in};
use duqim_sim::server::{Clock, ServerConfig, serve};
use duqim_sim::world::World;
use duqim_sim::{Result, SimError};

#[derive(Parser)]
#[command(
    name = "duqim-sim",
    version,
    about = "rapier3d stand-in for the Franka Panda, bins and eye-in-hand RGB-D camera"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Serve the robot, camera and ground truth over iceoryx2.
    Run(RunArgs),
    /// Render a data set in the VMRD layout (images, depth, VOC XML, JSON sidecars).
    Dataset(DatasetArgs),
}

#[derive(Args)]
struct DatasetArgs {
    /// Scene family.
    #[arg(
        long,
        value_enum,
        required_unless_present = "scene",
        conflicts_with = "scene"
    )]
    family: Option<Family>,
    /// A generated scene file (TOML: `family`, optional `[[catalogue]]`,
    /// `min_objects`, `max_objects`, `seed`) to draw the scenes from instead.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Number of scenes.
    #[arg(long)]
    scenes: usize,
    /// Views per scene.
    #[arg(long, default_value_t = 4)]
    views: usize,
    /// Seed of the first scene (scene k uses seed + k); default: the scene
    /// file's `seed`, else 0.
    #[arg(long)]
    seed: Option<u64>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Share of scenes written to the test split.
    #[arg(long, default_value_t = 0.0)]
    test_fraction: f64,
    /// Image width (px).
    #[arg(long, default_value_t = 320)]
    width: u32,
    /// Image height (px).
    #[arg(long, default_value_t = 240)]
    height: u32,
    /// The cell's description (config/workcell.toml); without it, the
    /// standard cell.
    #[arg(long)]
    workcell: Option<PathBuf>,
}

#[derive(Args)]
struct SceneArgs {
    /// A scene file (TOML); overrides --family/--seed.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Scene family to generate.
    #[arg(long, value_enum, default_value_t = Family::Orderly)]
    family: Family,
    /// Generator seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Trial number: run N > 0 rebuilds the same scene with millimetre
    /// differences, as a person setting it up again would.
    #[arg(long, default_value_t = 0)]
    run: u64,
    /// The cell's description (config/workcell.toml): the bin and the
    /// drop-off box built. Without it, the standard cell.
    #[arg(long)]
    workcell: Option<PathBuf>,
}

#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Wall-clock 1 kHz instead of lockstep.
    #[arg(long)]
    realtime: bool,
    /// Lockstep: run only the ticks the planner grants (`duqim-planner run
    /// --planner-clock`), so that an episode repeats exactly at any load.
    #[arg(long, conflicts_with = "realtime")]
    planner_clock: bool,
    /// Lockstep: sleep while the controller computes (it runs with
    /// `--lockstep-sleep` too) instead of spinning, so that a pair takes about
    /// one core: for episodes side by side.
    #[arg(long, conflicts_with = "realtime")]
    lockstep_sleep: bool,
    /// Ticks between camera frames (0: only on request).
    #[arg(long, default_value_t = 100)]
    camera_period: u64,
    /// Image width (px).
    #[arg(long, default_value_t = 320)]
    width: u32,
    /// Image height (px).
    #[arg(long, default_value_t = 240)]
    height: u32,
    /// Service name prefix (to run several systems side by side).
    #[arg(long, default_value = "")]
    prefix: String,
    /// Stop after this many ticks.
    #[arg(long)]
    max_ticks: Option<u64>,
    /// Realtime: run the 1 kHz loop at SCHED_FIFO priority 70 (below the
    /// controller's 80), where the system allows it; says so if refused.
    #[arg(long, requires = "realtime")]
    rt: bool,
}

fn build_world(args: &SceneArgs) -> Result<World> {
    let cell = Workcell::from_arg(args.workcell.as_deref())?;
    let scene = match &args.scene {
        Some(path) => SceneFile::load(path)?.build_in(&cell)?,
        None => {
            let family = args.family;
            generate_in(
                &cell,
                family,
                args.seed,
                &default_catalogue(),
                family.default_counts(),
            )?
        }
    };
    let mut world = World::new(&scene.rebuilt(args.run))?;
    world.add_arm(&PandaModel::default(), &READY)?;
    Ok(world)
}

fn run(args: &RunArgs) -> Result<()> {
    if !(16..=640).contains(&args.width) || !(16..=480).contains(&args.height) {
        return Err(SimError::Config(format!(
            "image {}×{} must be within 16×16 ..= 640×480",
            args.width, args.height
        )));
    }
    let world = build_world(&args.scene)?;
    let cfg = ServerConfig {
        prefix: args.prefix.clone(),
        clock: if args.realtime {
            Clock::Realtime
        } else {
            Clock::Lockstep
        },
        camera: CameraConfig::d435_like(args.width, args.height),
        camera_period: args.camera_period,
        max_ticks: args.max_ticks,
        planner_clock: args.planner_clock,
        lockstep_sleep: args.lockstep_sleep,
        rt: args.rt,
        ..ServerConfig::default()
    };
    tracing::info!("ready ({:?}, {} objects)", cfg.clock, world.objects().len());
    let report = serve(world, &PandaModel::default(), &cfg)?;
    tracing::info!(
        "stopped after {} ticks; frames {}, missed commands {}, communication errors {}, rejected commands {}",
        report.ticks,
        report.frames,
        report.missed_commands,
        report.communication_errors,
        report.rejected_commands
    );
    Ok(())
}

fn dataset(args: &DatasetArgs) -> Result<()> {
    let (generator, file_seed) = match (&args.scene, &args.family) {
        (Some(path), _) => {
            let file = SceneFile::load(path)?;
            (file.generator()?, file.seed)
        }
        (None, Some(family)) => {
            let family = *family;
            let generator = Generator {
                family,
                catalogue: default_catalogue(),
                counts: family.default_counts(),
            };
            (generator, 0)
        }
        (None, None) => {
            return Err(SimError::Config(
                "give --family NAME or --scene FILE.toml".into(),
            ));
        }
    };
    let cfg = duqim_sim::dataset::DatasetConfig {
        family: generator.family,
        catalogue: generator.catalogue,
        counts: generator.counts,
        scenes: args.scenes,
        views: args.views,
        seed: args.seed.unwrap_or(file_seed),
        out: args.out.clone(),
        test_fraction: args.test_fraction,
        camera: CameraConfig::d435_like(args.width, args.height),
        min_pixels: 30,
        progress: true,
        cell: Workcell::from_arg(args.workcell.as_deref())?,
    };
    let views = duqim_sim::dataset::generate_dataset(&cfg)?;
    let objects: usize = views.iter().map(|v| v.objects.len()).sum();
    tracing::info!(
        "wrote {} views ({objects} annotated objects) to {}",
        views.len(),
        args.out.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    duqim_shared::logging::init();
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Run(args) => run(args),
        Command::Dataset(args) => dataset(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(e.exit_code())
        }
    }
}
