//! The `taskspace` command line, as clap reads it: the binary parses it, and the container
//! tests check the compose file's and the Dockerfile's command lines against it
//! (`Cli::try_parse_from`) without running the binary.

use crate::learn;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// `taskspace`: its subcommands and global flags.
#[derive(Parser)]
#[command(
    name = "taskspace",
    version,
    about = "Plan pushes toward abstract goals on a tabletop",
    after_help = "Errors print `error: <what>: <cause>` on stderr and exit 1 (2 for a usage \
        error); a stack backtrace only with RUST_LIB_BACKTRACE=1. JSON files may begin with a \
        UTF-8 byte-order mark. Output paths are checked writable before the work."
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// Bearer token for servers started with --token (sent as `authorization: Bearer TOKEN`).
    #[arg(long, global = true, env = "TASKSPACE_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// PEM of the CA (or self-signed certificate) to trust for https:// server URLs.
    #[arg(long, global = true)]
    pub tls_ca: Option<PathBuf>,
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Plans pushes for a scenario on a planner service (embedded by default) and writes PLAN.json.
    #[command(
        after_help = "Exit status: 0 a plan (EXACT_SOLUTION, APPROXIMATE_SOLUTION) or \
        NO_IMPROVEMENT (the start is already a minimum); 1 an error (a file, the connection, a \
        refused request: nothing written); 2 a usage error; 3 INVALID_START (the start violates \
        the constraints); 4 no plan: TIMEOUT (nothing found within the budget) or CANCELLED. \
        PLAN.json is written for 0, 3 and 4."
    )]
    Plan(PlanCommand),
    /// LEARN_MODEL (Fig. 2): pushes every movable object with every primitive on the bridge
    /// until each model's mean is known; saves every sample as it arrives and resumes from them.
    #[command(
        after_help = "The sample log MODELS.samples.jsonl begins with the scene's name and \
        a fingerprint of its movable objects. On resume every line is checked — the log's \
        scene, the object (a movable object of this scene), the key (its id or class), the \
        primitive (one of the six), the displacement (finite, moving at most the table's \
        diagonal, turning at most pi) — and the first line that fails refuses the log by its \
        line number, leaving it as it was: move it away or learn into another --out."
    )]
    Learn(LearnCommand),
    /// The closed loop: learn (or load --models), plan, execute on the bridge, replan on drift;
    /// prints a summary and writes a report.
    Run(RunCommand),
    /// Prints the paper's Fig. 9 columns for the shipped scenarios (a benchmark, not a test).
    Bench(BenchCommand),
    /// Writes a seeded layout of a kind (table settings, slotted walls, traps, mazes, clutter,
    /// dense boxes, clustered starts, small tables; valid starts only) and adds its reference
    /// (start cost, best minimum found) to a reference file for bench.
    Generate(GenerateCommand),
    /// Load on a planner deployment: N streaming plans, C at a time, balanced over its replicas
    /// (a `dns:///` target follows them); prints what completed, was refused or failed, time to
    /// first plan, and each replica's share. Exits 1 if any plan failed.
    Load(LoadCommand),
}

/// The arguments of `taskspace load`.
#[derive(clap::Args)]
pub struct LoadCommand {
    /// The planner: a URL, a comma-separated list, or dns:///HOST:PORT.
    #[arg(long)]
    pub url: String,
    /// Streams open at once.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub concurrency: u32,
    /// Requests in all.
    #[arg(long, default_value_t = 128, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub requests: u32,
    /// Budget of each plan, ms.
    #[arg(long, default_value_t = 500)]
    pub budget_ms: u64,
    /// Give up on the whole run after this many seconds.
    #[arg(long, default_value_t = 120)]
    pub timeout_s: u64,
    /// The scenario.
    #[arg(long, default_value = "scenarios/tset3.json")]
    pub scenario: PathBuf,
    /// Count a refused or broken plan at once instead of retrying it on another replica (to
    /// measure admission: RESOURCE_EXHAUSTED is then "refused").
    #[arg(long)]
    pub no_retry: bool,
    /// The server's process id, to print its peak memory (a local server).
    #[arg(long)]
    pub server_pid: Option<u32>,
}

/// The arguments of `taskspace plan`.
#[derive(clap::Args)]
pub struct PlanCommand {
    /// The scenario (tabletop-scenario/1).
    pub scenario: PathBuf,
    /// Planner URL; without it a planner is started in-process on a loopback port.
    #[arg(long)]
    pub server: Option<String>,
    /// Time budget, ms.
    #[arg(long, default_value_t = 2000)]
    pub budget_ms: u64,
    /// Node cap (0: the server's default).
    #[arg(long, default_value_t = 0)]
    pub max_nodes: u64,
    /// Seed of the planner's RNG.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Turn the gradient-descent heuristic off.
    #[arg(long)]
    pub no_gd: bool,
    /// Parallel trees.
    #[arg(long, default_value_t = 1)]
    pub workers: u32,
    /// Send the query to K replicas at once with seeds SEED..SEED+K-1 and merge their streams
    /// into one anytime stream of the best plan (the rest are cancelled when one reaches the
    /// target); a replica that fails is dropped, and the query fails only if all do.
    #[arg(long, default_value_t = 1, value_name = "K", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub portfolio: u32,
    /// Clearance pushes keep from edges and other objects, m (default: the server's, 0.005; the
    /// closed loop asks for 0.0075).
    #[arg(long)]
    pub clearance: Option<f64>,
    /// Model file (default: the scenario's reference models).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Where to write the plan.
    #[arg(long, default_value = "plan.json")]
    pub out: PathBuf,
}

/// The arguments of `taskspace learn`.
#[derive(clap::Args)]
pub struct LearnCommand {
    /// The scenario.
    pub scenario: PathBuf,
    /// Bridge URL; without it a sim is started in-process on a loopback port.
    #[arg(long)]
    pub sim: Option<String>,
    /// Where to write the models (the sample log goes beside it, MODELS.samples.jsonl).
    #[arg(long, default_value = "models.json")]
    pub out: PathBuf,
    /// How to learn the models.
    #[command(flatten)]
    pub learning: LearnArgs,
}

/// The arguments of `taskspace run`.
#[derive(clap::Args)]
pub struct RunCommand {
    /// The scenario.
    pub scenario: PathBuf,
    /// Planner URL; without it a planner is started in-process.
    #[arg(long)]
    pub planner: Option<String>,
    /// Bridge URL; without it a sim is started in-process.
    #[arg(long)]
    pub sim: Option<String>,
    /// Budget of each (re)plan, ms.
    #[arg(long, default_value_t = 2000)]
    pub budget_ms: u64,
    /// Most pushes executed.
    #[arg(long, default_value_t = 400)]
    pub push_budget: usize,
    /// Replan when an object is this far from its prediction (m).
    #[arg(long, default_value_t = 0.02)]
    pub drift: f64,
    /// Room the plans keep from edges and other objects, for execution error (m).
    #[arg(long, default_value_t = crate::run::EXECUTION_CLEARANCE, value_parser = metres)]
    pub clearance: f64,
    /// Room every executed push keeps (m): less than `--clearance`, so an object a little off
    /// its route can still follow it.
    #[arg(long, default_value_t = crate::run::FEEDBACK_CLEARANCE, value_parser = metres)]
    pub feedback_clearance: f64,
    /// Overlaps and overhangs no deeper than this in an observation (m) are taken for camera
    /// noise and undone before planning (about 3 sigma of the camera's position noise).
    #[arg(long, default_value_t = crate::run::OBSERVATION_TOLERANCE, value_parser = metres)]
    pub observation_tolerance: f64,
    /// Models to use instead of learning.
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Where to keep learned models and their samples (default: DIR/models.json with --report, else models.json).
    #[arg(long)]
    pub models_out: Option<PathBuf>,
    /// Write index.html and run.json here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Seed of the planner (and, offset, of the bridge's noise).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Send every (re)plan to K replicas at once with seeds SEED..SEED+K-1 and take the best of
    /// their merged streams (see `taskspace plan --portfolio`).
    #[arg(long, default_value_t = 1, value_name = "K", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub portfolio: u32,
    /// How to learn the models.
    #[command(flatten)]
    pub learning: LearnArgs,
    /// When the loop may stop, and what plans it may begin.
    #[command(flatten)]
    pub stopping: StopArgs,
}

/// The arguments of `taskspace bench`.
#[derive(clap::Args)]
pub struct BenchCommand {
    /// Scenario files (default: every scenario in scenarios/).
    pub scenarios: Vec<PathBuf>,
    /// Seeds per scenario and setting.
    #[arg(long, default_value_t = 7)]
    pub seeds: u64,
    /// Budget per run, ms.
    #[arg(long, default_value_t = 2000)]
    pub budget_ms: u64,
    /// The reference optima.
    #[arg(long, default_value = "scenarios/reference.json")]
    pub reference: PathBuf,
    /// Skip the runs without gradient descent.
    #[arg(long)]
    pub gd_only: bool,
    /// Print rows as JSON lines too.
    #[arg(long)]
    pub json: bool,
    /// Bench the whole closed loop (learn, plan, execute, repair on the embedded planner
    /// and sim) on seeded jittered starts instead of the planner alone; default scenarios
    /// tset3, clean, obst, tset6.
    #[arg(long = "loop")]
    pub closed_loop: bool,
    /// With --loop: write each run's report (index.html, run.json) to DIR/SCENARIO-SEED/.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// With --loop: the plans' clearance (m), as `run --clearance`.
    #[arg(long, default_value_t = crate::run::EXECUTION_CLEARANCE, value_parser = metres)]
    pub clearance: f64,
    /// With --loop: the executed pushes' clearance (m), as `run --feedback-clearance`.
    #[arg(long, default_value_t = crate::run::FEEDBACK_CLEARANCE, value_parser = metres)]
    pub feedback_clearance: f64,
    /// With --loop: when the loop stops, as `taskspace run`.
    #[command(flatten)]
    pub stopping: StopArgs,
    /// With --loop: what the loop and its learning observe by, as `taskspace run --observe`.
    #[arg(long, value_enum, default_value_t = crate::sight::Sight::Poses)]
    pub observe: crate::sight::Sight,
    /// With --loop: bench N freshly generated layouts (drawn round-robin across --kinds)
    /// instead of scenario files, each also planned open-loop for --open-loop-ms.
    #[arg(long, value_name = "N", requires = "closed_loop")]
    pub generated: Option<usize>,
    /// With --generated: the kinds of layout, comma-separated (default: every kind).
    #[arg(long, value_enum, value_delimiter = ',', requires = "generated")]
    pub kinds: Vec<crate::generate::Kind>,
    /// With --generated: the first layout's seed; the others follow it.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// With --generated: the open-loop planner's budget per layout, ms.
    #[arg(long, default_value_t = 5000)]
    pub open_loop_ms: u64,
    /// Bench a portfolio of K members against one replica at the same budget, over gRPC
    /// (median gap per scenario; default scenarios tset6 and tset12).
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(2..=64))]
    pub portfolio: Option<u32>,
    /// With --portfolio: the planner to bench (a URL, a list or dns:///HOST:PORT); without it,
    /// K planners are started in-process.
    #[arg(long, requires = "portfolio")]
    pub planner: Option<String>,
}

/// The arguments of `taskspace generate`.
#[derive(clap::Args)]
pub struct GenerateCommand {
    /// The kind of layout.
    #[arg(long, value_enum, default_value_t = crate::generate::Kind::Setting)]
    pub kind: crate::generate::Kind,
    /// Movable objects (for setting: two plates to a platter, at least 3); default: the kind
    /// draws its own count from the seed.
    #[arg(long)]
    pub objects: Option<usize>,
    /// Share of the table the movable footprints cover (for setting: in (0, 0.5]); default:
    /// the kind draws it from the seed.
    #[arg(long)]
    pub coverage: Option<f64>,
    /// Seed of the layout.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Where to write the scenario.
    #[arg(long)]
    pub out: PathBuf,
    /// The reference file the layout's entry is added to (created if missing).
    #[arg(long, default_value = "generated-reference.json")]
    pub reference: PathBuf,
}

/// When the closed loop stops, and how far a plan it begins may climb.
#[derive(clap::Args, Clone, Copy)]
pub struct StopArgs {
    /// Stop, when a plan ends or goes off, once the observed state has closed this share of
    /// the gap from the start's cost to the best known minimum (1: only on convergence).
    #[arg(long, default_value_t = 0.95, value_parser = share)]
    pub good_enough: f64,
    /// How far above the observed cost a plan's path may climb, as a share of the gain it
    /// promises (0: plans never climb; 1: a plan gaining 0.2 may pass 0.2 above now).
    #[arg(long, default_value_t = 1.0, value_parser = metres)]
    pub envelope: f64,
}

impl StopArgs {
    /// `settings` with these rules.
    pub fn apply(&self, settings: crate::run::RunSettings) -> crate::run::RunSettings {
        crate::run::RunSettings {
            good_enough: self.good_enough,
            envelope: self.envelope,
            ..settings
        }
    }
}

/// Settings of learning and of the bridge's camera.
#[derive(clap::Args, Clone)]
pub struct LearnArgs {
    /// Stop a model once the standard error of dx and dy is under this (m)…
    #[arg(long, default_value_t = 0.001)]
    pub sem_position: f64,
    /// …and of dθ under this (rad).
    #[arg(long, default_value_t = 0.005)]
    pub sem_angle: f64,
    /// Fewest pushes per (object, primitive).
    #[arg(long, default_value_t = 5)]
    pub min_samples: u64,
    /// Most pushes per (object, primitive).
    #[arg(long, default_value_t = 40)]
    pub max_samples: u64,
    /// Objects of one class share their samples (one model per class).
    #[arg(long)]
    pub share_class: bool,
    /// Camera noise: position std (m).
    #[arg(long, default_value_t = 0.001)]
    pub position_noise: f64,
    /// Camera noise: angle std (rad).
    #[arg(long, default_value_t = 0.005)]
    pub angle_noise: f64,
    /// What pushes are observed by: the bridge's poses, or its overhead camera's pictures
    /// read by threshold segmentation and long-axis boxes, as the paper's robot did.
    #[arg(long, value_enum, default_value_t = crate::sight::Sight::Poses)]
    pub observe: crate::sight::Sight,
    /// With --observe camera: the camera's pixel (m; default the bridge's, 2 mm).
    #[arg(long, value_parser = pixel)]
    pub pixel_size: Option<f64>,
}

impl LearnArgs {
    /// The bridge settings of a learning world: the camera noise, seeded.
    pub fn sim_settings(&self, seed: u64) -> taskspace_proto::v1::SimSettings {
        taskspace_proto::v1::SimSettings {
            position_noise: self.position_noise,
            angle_noise: self.angle_noise,
            seed,
            ..Default::default()
        }
    }

    /// The learner's settings: the stopping rule, class sharing and the bridge settings.
    pub fn settings(&self, seed: u64) -> learn::LearnSettings {
        learn::LearnSettings {
            rule: learn::stopping::StoppingRule {
                position_sem: self.sem_position,
                angle_sem: self.sem_angle,
                min_samples: self.min_samples,
                max_samples: self.max_samples.max(self.min_samples),
            },
            share_class: self.share_class,
            sim: self.sim_settings(seed),
            sight: self.observe,
            pixel_size: self.pixel_size,
            ..Default::default()
        }
    }
}

/// A share in (0, 1].
fn share(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(v),
        Ok(v) => Err(format!("must be a share in (0, 1], got {v}")),
        Err(e) => Err(e.to_string()),
    }
}

/// A camera pixel in metres: 0.5 mm to 2 cm, what the bridge renders.
fn pixel(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(m) if (0.0005..=0.02).contains(&m) => Ok(m),
        Ok(m) => Err(format!("must be a pixel of 0.0005-0.02 m, got {m}")),
        Err(e) => Err(e.to_string()),
    }
}

/// A length in metres: finite and not negative.
fn metres(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(m) if m.is_finite() && m >= 0.0 => Ok(m),
        Ok(m) => Err(format!("must be a finite length of at least 0 m, got {m}")),
        Err(e) => Err(e.to_string()),
    }
}
