//! `taskspace`: plan, bench, learn and run the closed loop.

use anyhow::Context;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::time::Duration;
use taskspace_client::{bench, embedded, learn, plan, report, run, scenario};

#[derive(Parser)]
#[command(
    name = "taskspace",
    version,
    about = "Plan pushes toward abstract goals on a tabletop"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Bearer token for servers started with --token (sent as `authorization: Bearer TOKEN`).
    #[arg(long, global = true, env = "TASKSPACE_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// PEM of the CA (or self-signed certificate) to trust for https:// server URLs.
    #[arg(long, global = true)]
    tls_ca: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Plans pushes for a scenario on a planner service (embedded by default) and writes PLAN.json.
    Plan(PlanCommand),
    /// LEARN_MODEL (Fig. 2): pushes every movable object with every primitive on the bridge
    /// until each model's mean is known; saves every sample as it arrives and resumes from them.
    Learn(LearnCommand),
    /// The closed loop: learn (or load --models), plan, execute on the bridge, replan on drift;
    /// prints a summary and writes a report.
    Run(RunCommand),
    /// Prints the paper's Fig. 9 columns for the shipped scenarios (a benchmark, not a test).
    Bench(BenchCommand),
    /// Writes a seeded table-setting layout (plates and platters as in tset6, valid starts only)
    /// and adds its reference (start cost, best minimum found) to a reference file for bench.
    Generate(GenerateCommand),
}

/// The arguments of `taskspace plan`.
#[derive(clap::Args)]
struct PlanCommand {
    /// The scenario (tabletop-scenario/1).
    scenario: PathBuf,
    /// Planner URL; without it a planner is started in-process on a loopback port.
    #[arg(long)]
    server: Option<String>,
    /// Time budget, ms.
    #[arg(long, default_value_t = 2000)]
    budget_ms: u64,
    /// Node cap (0: the server's default).
    #[arg(long, default_value_t = 0)]
    max_nodes: u64,
    /// Seed of the planner's RNG.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Turn the gradient-descent heuristic off.
    #[arg(long)]
    no_gd: bool,
    /// Parallel trees.
    #[arg(long, default_value_t = 1)]
    workers: u32,
    /// Clearance pushes keep from edges and other objects, m (default: the server's; the
    /// closed loop asks for 0.015).
    #[arg(long)]
    clearance: Option<f64>,
    /// Model file (default: the scenario's reference models).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Where to write the plan.
    #[arg(long, default_value = "plan.json")]
    out: PathBuf,
}

/// The arguments of `taskspace learn`.
#[derive(clap::Args)]
struct LearnCommand {
    /// The scenario.
    scenario: PathBuf,
    /// Bridge URL; without it a sim is started in-process on a loopback port.
    #[arg(long)]
    sim: Option<String>,
    /// Where to write the models (the sample log goes beside it, MODELS.samples.jsonl).
    #[arg(long, default_value = "models.json")]
    out: PathBuf,
    #[command(flatten)]
    learning: LearnArgs,
}

/// The arguments of `taskspace run`.
#[derive(clap::Args)]
struct RunCommand {
    /// The scenario.
    scenario: PathBuf,
    /// Planner URL; without it a planner is started in-process.
    #[arg(long)]
    planner: Option<String>,
    /// Bridge URL; without it a sim is started in-process.
    #[arg(long)]
    sim: Option<String>,
    /// Budget of each (re)plan, ms.
    #[arg(long, default_value_t = 2000)]
    budget_ms: u64,
    /// Most pushes executed.
    #[arg(long, default_value_t = 400)]
    push_budget: usize,
    /// Replan when an object is this far from its prediction (m).
    #[arg(long, default_value_t = 0.02)]
    drift: f64,
    /// Models to use instead of learning.
    #[arg(long)]
    models: Option<PathBuf>,
    /// Where to keep learned models and their samples (default: DIR/models.json with --report, else models.json).
    #[arg(long)]
    models_out: Option<PathBuf>,
    /// Write index.html and run.json here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Seed of the planner (and, offset, of the bridge's noise).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    learning: LearnArgs,
}

/// The arguments of `taskspace bench`.
#[derive(clap::Args)]
struct BenchCommand {
    /// Scenario files (default: every scenario in scenarios/).
    scenarios: Vec<PathBuf>,
    /// Seeds per scenario and setting.
    #[arg(long, default_value_t = 7)]
    seeds: u64,
    /// Budget per run, ms.
    #[arg(long, default_value_t = 2000)]
    budget_ms: u64,
    /// The reference optima.
    #[arg(long, default_value = "scenarios/reference.json")]
    reference: PathBuf,
    /// Skip the runs without gradient descent.
    #[arg(long)]
    gd_only: bool,
    /// Print rows as JSON lines too.
    #[arg(long)]
    json: bool,
    /// Bench the whole closed loop (learn, plan, execute, repair on the embedded planner
    /// and sim) on seeded jittered starts instead of the planner alone; default scenarios
    /// tset3, clean, obst, tset6.
    #[arg(long = "loop")]
    closed_loop: bool,
    /// With --loop: write each run's report (index.html, run.json) to DIR/SCENARIO-SEED/.
    #[arg(long)]
    report: Option<PathBuf>,
}

/// The arguments of `taskspace generate`.
#[derive(clap::Args)]
struct GenerateCommand {
    /// Movable objects (two plates to a platter), at least 3.
    #[arg(long)]
    objects: usize,
    /// Share of the table the footprints cover, in (0, 0.5].
    #[arg(long)]
    coverage: f64,
    /// Seed of the layout.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Where to write the scenario.
    #[arg(long)]
    out: PathBuf,
    /// The reference file the layout's entry is added to (created if missing).
    #[arg(long, default_value = "generated-reference.json")]
    reference: PathBuf,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let security = plan::ClientSecurity {
        token: cli.token.clone(),
        tls_ca: match &cli.tls_ca {
            Some(p) => Some(std::fs::read(p).with_context(|| format!("reading {}", p.display()))?),
            None => None,
        },
    };
    match cli.command {
        Command::Plan(args) => exec_plan(args, &security).await,
        Command::Learn(args) => exec_learn(args, &security).await,
        Command::Run(args) => exec_run(args, &security).await,
        Command::Bench(args) => exec_bench(args).await,
        Command::Generate(args) => exec_generate(args).await,
    }
}

/// A service's URL: `url` when given, else that of one `start` runs in-process on a loopback
/// port, kept alive in `started` for as long as the caller holds it.
async fn url_or_start(
    url: Option<String>,
    start: impl std::future::Future<Output = anyhow::Result<embedded::Embedded>>,
    started: &mut Vec<embedded::Embedded>,
) -> anyhow::Result<String> {
    if let Some(url) = url {
        return Ok(url);
    }
    let service = start.await?;
    let url = service.url.clone();
    started.push(service);
    Ok(url)
}

/// The embedded planner with the server's default limits.
async fn start_planner() -> anyhow::Result<embedded::Embedded> {
    embedded::start_planner(taskspace_server::Limits::default()).await
}

/// `taskspace plan`.
async fn exec_plan(args: PlanCommand, security: &plan::ClientSecurity) -> anyhow::Result<()> {
    let PlanCommand {
        scenario,
        server,
        budget_ms,
        max_nodes,
        seed,
        no_gd,
        workers,
        clearance,
        models,
        out,
    } = args;
    let s = scenario::Scenario::load(&scenario)?;
    let models = plan::models_for(&s, models.as_deref())?;
    let settings = plan::PlanSettings {
        budget_ms,
        max_nodes,
        seed,
        no_gd,
        workers,
        clearance,
        ..Default::default()
    };
    let mut started = Vec::new();
    let url = url_or_start(server, start_planner(), &mut started).await?;
    let mut client = plan::connect_with(&url, security)
        .await
        .with_context(|| format!("connecting to the planner at {url}"))?;
    let bar = plan::spinner(&format!("planning {}", s.name));
    let file = plan::stream_plan(
        &mut client,
        &s.name,
        plan::request(&s, models, None, &settings),
        Some(&bar),
    )
    .await?;
    bar.finish_and_clear();
    std::fs::write(&out, serde_json::to_string_pretty(&file)?)?;
    println!(
        "{}: {} ({}), {} pushes, cost {:.4} -> {:.4}, {} nodes in {:.3} s; wrote {}",
        file.scenario,
        file.status,
        file.reason,
        file.steps.len(),
        file.initial_cost,
        file.cost,
        file.nodes,
        file.seconds,
        out.display()
    );
    Ok(())
}

/// `taskspace learn`.
async fn exec_learn(args: LearnCommand, security: &plan::ClientSecurity) -> anyhow::Result<()> {
    let LearnCommand {
        scenario,
        sim,
        out,
        learning,
    } = args;
    let s = scenario::Scenario::load(&scenario)?;
    let mut started = Vec::new();
    let url = url_or_start(sim, embedded::start_sim(), &mut started).await?;
    let mut bridge = connect_bridge(&url, security).await?;
    let settings = learning.settings(1);
    let (models, _, _) = learn_and_save(&mut bridge, &s, &settings, &out).await?;
    println!("wrote {}", out.display());
    let push_distance = settings
        .sim
        .push_distance
        .unwrap_or(run::DEFAULT_PUSH_DISTANCE);
    let check =
        learn::fraction_check::check_fractions(&mut bridge, &s, &models, &settings, push_distance)
            .await?;
    println!("{}", check.summary());
    Ok(())
}

/// `taskspace run`.
async fn exec_run(args: RunCommand, security: &plan::ClientSecurity) -> anyhow::Result<()> {
    let RunCommand {
        scenario,
        planner,
        sim,
        budget_ms,
        push_budget,
        drift,
        models,
        models_out,
        report,
        seed,
        learning,
    } = args;
    let s = scenario::Scenario::load(&scenario)?;
    let mut started = Vec::new();
    let planner_url = url_or_start(planner, start_planner(), &mut started).await?;
    let sim_url = url_or_start(sim, embedded::start_sim(), &mut started).await?;
    let mut services = run::Services {
        planner: plan::connect_with(&planner_url, security)
            .await
            .with_context(|| format!("connecting to the planner at {planner_url}"))?,
        bridge: connect_bridge(&sim_url, security).await?,
    };
    let (models, learn_pushes, learn_seconds) = match models {
        Some(p) => (scenario::ModelsFile::load(&p)?, 0, 0.0),
        None => {
            let out = models_out.unwrap_or_else(|| {
                report
                    .as_ref()
                    .map_or(PathBuf::from("models.json"), |d| d.join("models.json"))
            });
            learn_and_save(
                &mut services.bridge,
                &s,
                &learning.settings(seed.wrapping_add(1)),
                &out,
            )
            .await?
        }
    };
    let settings = run::RunSettings {
        plan: plan::PlanSettings {
            budget_ms,
            seed,
            ..run::RunSettings::default().plan
        },
        push_budget,
        drift_position: drift,
        sim: learning.sim_settings(seed.wrapping_add(2)),
        ..Default::default()
    };
    let bar = plan::spinner("running");
    let record = run::run_loop(
        &mut services,
        &s,
        &models,
        &settings,
        (learn_pushes, learn_seconds),
        Some(&bar),
    )
    .await?;
    bar.finish_and_clear();
    print!("{}", run::format_summary(&record.summary));
    if let Some(dir) = report {
        report::write(&dir, &s, &record)?;
        println!("report: {}", dir.join("index.html").display());
    }
    Ok(())
}

/// `taskspace bench`.
async fn exec_bench(args: BenchCommand) -> anyhow::Result<()> {
    let BenchCommand {
        scenarios,
        seeds,
        budget_ms,
        reference,
        gd_only,
        json,
        closed_loop,
        report,
    } = args;
    let refs = scenario::load_references(&reference)?;
    if closed_loop {
        return bench_closed_loop(scenarios, seeds, &refs, json, report.as_deref()).await;
    }
    let settings = PlannerBench {
        seeds,
        budget: Duration::from_millis(budget_ms),
        gd_only,
        json,
    };
    bench_planner(scenarios, &refs, &reference, &settings).await?;
    Ok(())
}

/// `taskspace generate`.
async fn exec_generate(args: GenerateCommand) -> anyhow::Result<()> {
    let GenerateCommand {
        objects,
        coverage,
        seed,
        out,
        reference,
    } = args;
    let layout = taskspace_client::generate::Layout {
        objects,
        coverage,
        seed,
    };
    taskspace_client::generate::write(&layout, &out, &reference)?;
    Ok(())
}

/// What `taskspace bench` runs without `--loop`.
struct PlannerBench {
    seeds: u64,
    budget: Duration,
    gd_only: bool,
    json: bool,
}

/// `taskspace bench`: the paper's Fig. 9 columns per scenario, with and without DIRECTGD, then
/// the first plan's client-side latency over loopback gRPC on the first scenario.
async fn bench_planner(
    scenarios: Vec<PathBuf>,
    refs: &std::collections::BTreeMap<String, scenario::Reference>,
    reference: &std::path::Path,
    settings: &PlannerBench,
) -> anyhow::Result<()> {
    let PlannerBench {
        seeds,
        budget,
        gd_only,
        json,
    } = *settings;
    let files = if scenarios.is_empty() {
        default_scenarios()?
    } else {
        scenarios
    };
    let mut rows = Vec::new();
    for file in &files {
        let s = scenario::Scenario::load(file)?;
        let r = refs
            .get(&s.name)
            .with_context(|| format!("{} has no entry in {}", s.name, reference.display()))?;
        for gd in if gd_only {
            vec![true]
        } else {
            vec![true, false]
        } {
            let row = bench::bench_scenario(&s, r, gd, seeds, budget)?;
            if json {
                println!("{}", serde_json::to_string(&row)?);
            }
            eprint!(
                "{}",
                bench::format_rows(std::slice::from_ref(&row))
                    .lines()
                    .nth(1)
                    .map(|l| format!("{l}\n"))
                    .unwrap_or_default()
            );
            rows.push(row);
        }
    }
    print!("{}", bench::format_rows(&rows));
    // The latency probe runs on the first scenario benched (tset3 by default).
    let Some(first) = files.first() else {
        return Ok(());
    };
    let planner = embedded::start_planner(taskspace_server::Limits::default()).await?;
    let probe = scenario::Scenario::load(first)?;
    let latency = taskspace_client::latency::first_plan_latency(&planner.url, &probe).await?;
    println!("{}", latency.format());
    Ok(())
}

/// Settings of learning and of the bridge's camera.
#[derive(clap::Args, Clone)]
struct LearnArgs {
    /// Stop a model once the standard error of dx and dy is under this (m)…
    #[arg(long, default_value_t = 0.001)]
    sem_position: f64,
    /// …and of dθ under this (rad).
    #[arg(long, default_value_t = 0.005)]
    sem_angle: f64,
    /// Fewest pushes per (object, primitive).
    #[arg(long, default_value_t = 5)]
    min_samples: u64,
    /// Most pushes per (object, primitive).
    #[arg(long, default_value_t = 40)]
    max_samples: u64,
    /// Objects of one class share their samples (one model per class).
    #[arg(long)]
    share_class: bool,
    /// Camera noise: position std (m).
    #[arg(long, default_value_t = 0.001)]
    position_noise: f64,
    /// Camera noise: angle std (rad).
    #[arg(long, default_value_t = 0.005)]
    angle_noise: f64,
}

impl LearnArgs {
    fn sim_settings(&self, seed: u64) -> taskspace_proto::v1::SimSettings {
        taskspace_proto::v1::SimSettings {
            position_noise: self.position_noise,
            angle_noise: self.angle_noise,
            seed,
            ..Default::default()
        }
    }

    fn settings(&self, seed: u64) -> learn::LearnSettings {
        learn::LearnSettings {
            rule: learn::stopping::StoppingRule {
                position_sem: self.sem_position,
                angle_sem: self.sem_angle,
                min_samples: self.min_samples,
                max_samples: self.max_samples.max(self.min_samples),
            },
            share_class: self.share_class,
            sim: self.sim_settings(seed),
            ..Default::default()
        }
    }
}

/// Connects to a bridge at `url`.
async fn connect_bridge(
    url: &str,
    security: &plan::ClientSecurity,
) -> anyhow::Result<taskspace_proto::v1::bridge_client::BridgeClient<plan::Conn>> {
    plan::connect_bridge(url, security)
        .await
        .with_context(|| format!("connecting to the bridge at {url}"))
}

/// `taskspace bench --loop`: the closed loop on `seeds` jittered starts per scenario.
async fn bench_closed_loop(
    scenarios: Vec<PathBuf>,
    seeds: u64,
    refs: &std::collections::BTreeMap<String, scenario::Reference>,
    json: bool,
    report: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    let files = if scenarios.is_empty() {
        ["tset3", "clean", "obst", "tset6"]
            .iter()
            .map(|n| PathBuf::from(format!("scenarios/{n}.json")))
            .collect()
    } else {
        scenarios
    };
    let planner = embedded::start_planner(taskspace_server::Limits::default()).await?;
    let sim = embedded::start_sim().await?;
    let security = plan::ClientSecurity::default();
    let mut services = run::Services {
        planner: plan::connect_with(&planner.url, &security).await?,
        bridge: connect_bridge(&sim.url, &security).await?,
    };
    let bar = plan::spinner("bench --loop");
    let mut lines = vec![taskspace_client::loop_bench::HEADER.to_string()];
    for file in files {
        let s = scenario::Scenario::load(&file)?;
        let r = refs
            .get(&s.name)
            .with_context(|| format!("{} has no reference optimum", s.name))?;
        let row = taskspace_client::loop_bench::bench_loop(
            &mut services,
            &s,
            r,
            seeds,
            &run::RunSettings::default(),
            Some(&bar),
            report,
        )
        .await?;
        if json {
            bar.suspend(|| println!("{}", serde_json::to_string(&row).unwrap_or_default()));
        }
        lines.push(row.format());
        bar.suspend(|| eprintln!("{}", row.format()));
    }
    bar.finish_and_clear();
    println!("{}", lines.join("\n"));
    Ok(())
}

/// The sample log beside a models file.
fn log_path(models: &std::path::Path) -> PathBuf {
    models.with_extension("samples.jsonl")
}

/// Learns and saves the models; returns them with the pushes it made and the seconds it took.
async fn learn_and_save(
    bridge: &mut taskspace_proto::v1::bridge_client::BridgeClient<plan::Conn>,
    s: &scenario::Scenario,
    settings: &learn::LearnSettings,
    out: &std::path::Path,
) -> anyhow::Result<(scenario::ModelsFile, usize, f64)> {
    let t = std::time::Instant::now();
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("learning {bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let learned = learn::learn(bridge, s, settings, &log_path(out), Some(&bar)).await?;
    bar.finish_and_clear();
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(out, serde_json::to_string_pretty(&learned.models)?)?;
    eprintln!(
        "learned {} models ({} pushes now, {} resumed from {})",
        learned.models.objects.len() + learned.models.classes.len(),
        learned.pushes,
        learned.resumed,
        log_path(out).display()
    );
    Ok((learned.models, learned.pushes, t.elapsed().as_secs_f64()))
}

fn default_scenarios() -> anyhow::Result<Vec<PathBuf>> {
    let order = ["tset3", "tset6", "obst", "clean", "tset12", "clean30"];
    Ok(order
        .iter()
        .map(|n| PathBuf::from(format!("scenarios/{n}.json")))
        .filter(|p| p.exists())
        .collect())
}
