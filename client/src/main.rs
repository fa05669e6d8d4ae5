//! `taskspace`: plan, bench, learn and run the closed loop.

use anyhow::Context;
use clap::Parser;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use taskspace_client::cli::{
    BenchCommand, Cli, Command, GenerateCommand, LearnCommand, PlanCommand, RunCommand,
};
use taskspace_client::{bench, embedded, learn, output, plan, report, run, scenario};

/// Exit status of an error (a file, a connection, a refused request); clap exits 2 on usage.
const EXIT_ERROR: u8 = 1;

#[tokio::main]
async fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let cli = Cli::parse();
    match dispatch(cli).await {
        Ok(code) => code,
        Err(e) => {
            eprintln!("{}", describe(&e));
            ExitCode::from(EXIT_ERROR)
        }
    }
}

/// `error: <context>: <cause>: …`, and the backtrace only when `RUST_LIB_BACKTRACE` asks for
/// one (`RUST_BACKTRACE` alone is for panics: an ordinary error is no crash).
fn describe(e: &anyhow::Error) -> String {
    let mut text = format!("error: {e:#}");
    let asked = std::env::var_os("RUST_LIB_BACKTRACE").is_some_and(|v| v != "0");
    let trace = e.backtrace();
    if asked && trace.status() == std::backtrace::BacktraceStatus::Captured {
        text.push_str(&format!("\n\nStack backtrace:\n{trace}"));
    }
    text
}

/// Runs the command; its exit status on success (non-zero for `plan`'s failed statuses).
async fn dispatch(cli: Cli) -> anyhow::Result<ExitCode> {
    let security = plan::ClientSecurity {
        token: cli.token.clone(),
        tls_ca: match &cli.tls_ca {
            Some(p) => Some(std::fs::read(p).with_context(|| format!("reading {}", p.display()))?),
            None => None,
        },
    };
    let done = ExitCode::SUCCESS;
    match cli.command {
        Command::Plan(args) => exec_plan(args, &security).await,
        Command::Learn(args) => exec_learn(args, &security).await.map(|()| done),
        Command::Run(args) => exec_run(args, &security).await.map(|()| done),
        Command::Bench(args) => exec_bench(args).await.map(|()| done),
        Command::Generate(args) => exec_generate(args).await.map(|()| done),
        Command::Load(args) => taskspace_client::load::exec(args, &security).await,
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

/// `taskspace plan`: exits with [`plan::PlanFile::exit_code`] once the plan is written.
async fn exec_plan(args: PlanCommand, security: &plan::ClientSecurity) -> anyhow::Result<ExitCode> {
    let PlanCommand {
        scenario,
        server,
        budget_ms,
        max_nodes,
        seed,
        no_gd,
        workers,
        portfolio,
        clearance,
        models,
        out,
    } = args;
    let s = scenario::Scenario::load(&scenario)?;
    let models = plan::models_for(&s, models.as_deref())?;
    output::check_file(&out, false)?;
    let settings = plan::PlanSettings {
        budget_ms,
        max_nodes,
        seed,
        no_gd,
        workers,
        clearance,
        portfolio,
        ..Default::default()
    };
    let mut started = Vec::new();
    let url = url_or_start(server, start_planner(), &mut started).await?;
    let mut client = plan::connect_with(&url, security)
        .await
        .with_context(|| format!("connecting to the planner at {url}"))?;
    let bar = plan::spinner(&format!("planning {}", s.name));
    let request = plan::request(&s, models, None, &settings);
    let file = if portfolio > 1 {
        let p = taskspace_client::portfolio::stream_portfolio(
            &client,
            request,
            portfolio as usize,
            Some(&bar),
        )
        .await?;
        for m in &p.members {
            bar.println(m.to_string());
        }
        plan::plan_file(&s.name, p.streamed.finished, p.streamed.improvements)
            .with_portfolio(p.members)
    } else {
        plan::stream_plan(&mut client, &s.name, request, Some(&bar)).await?
    };
    bar.finish_and_clear();
    std::fs::write(&out, serde_json::to_string_pretty(&file)?)
        .with_context(|| format!("writing {}", out.display()))?;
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
    let code = file.exit_code();
    if code != 0 {
        eprintln!("error: the planner answered {}", file.status);
    }
    Ok(ExitCode::from(code))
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
        clearance,
        feedback_clearance,
        observation_tolerance,
        models,
        models_out,
        report,
        seed,
        portfolio,
        learning,
        stopping,
    } = args;
    let s = scenario::Scenario::load(&scenario)?;
    let models_out = run_outputs(models.is_none(), models_out, report.as_deref())?;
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
            learn_and_save(
                &mut services.bridge,
                &s,
                &learning.settings(seed.wrapping_add(1)),
                &models_out,
            )
            .await?
        }
    };
    let settings = stopping.apply(run::RunSettings {
        plan: plan::PlanSettings {
            budget_ms,
            seed,
            clearance: Some(clearance),
            portfolio,
            ..run::RunSettings::default().plan
        },
        push_budget,
        drift_position: drift,
        feedback_clearance,
        observation_tolerance,
        sim: learning.sim_settings(seed.wrapping_add(2)),
        sight: learning.observe,
        pixel_size: learning.pixel_size,
        ..Default::default()
    });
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

/// Where `taskspace run` keeps learned models (`models_out`, else beside the report, else
/// `models.json`), checked writable when it will learn (`learns`), with the report's folder.
fn run_outputs(
    learns: bool,
    models_out: Option<PathBuf>,
    report: Option<&std::path::Path>,
) -> anyhow::Result<PathBuf> {
    let models_out = models_out
        .unwrap_or_else(|| report.map_or(PathBuf::from("models.json"), |d| d.join("models.json")));
    if learns {
        output::check_file(&models_out, true)?;
    }
    if let Some(dir) = report {
        output::check_dir(dir, report::FILES)?;
    }
    Ok(models_out)
}

/// `taskspace bench --portfolio K`: one replica against a portfolio of K (default scenarios
/// tset6 and tset12), on `planner` or K planners started in-process.
async fn bench_portfolio(
    scenarios: Vec<PathBuf>,
    reference: &std::path::Path,
    members: u32,
    seeds: u64,
    budget_ms: u64,
    planner: Option<String>,
) -> anyhow::Result<()> {
    use taskspace_client::portfolio_bench::{self, PortfolioBench};
    let refs = scenario::load_references(reference)?;
    let scenarios = if scenarios.is_empty() {
        vec![
            "scenarios/tset6.json".into(),
            "scenarios/tset12.json".into(),
        ]
    } else {
        scenarios
    };
    let mut started = Vec::new();
    let client = portfolio_bench::planners(planner, members, &mut started).await?;
    let bench = PortfolioBench {
        members,
        seeds,
        budget_ms,
    };
    portfolio_bench::bench_portfolio(&client, &scenarios, &refs, &bench).await?;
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
        clearance,
        feedback_clearance,
        stopping,
        observe,
        generated,
        kinds,
        first_seed,
        open_loop_ms,
        portfolio,
        planner,
    } = args;
    if let Some(members) = portfolio {
        return bench_portfolio(scenarios, &reference, members, seeds, budget_ms, planner).await;
    }
    if let Some(dir) = &report {
        output::check_dir(dir, &[])?;
    }
    if closed_loop {
        let defaults = run::RunSettings::default();
        let settings = stopping.apply(run::RunSettings {
            plan: plan::PlanSettings {
                clearance: Some(clearance),
                ..defaults.plan.clone()
            },
            feedback_clearance,
            sight: observe,
            ..defaults
        });
        if let Some(count) = generated {
            let bench = taskspace_client::generated_bench::GeneratedBench {
                count,
                kinds,
                first_seed,
                open_loop: Duration::from_millis(open_loop_ms),
                json,
            };
            taskspace_client::generated_bench::bench_generated(
                &bench,
                &settings,
                report.as_deref(),
            )
            .await?;
            return Ok(());
        }
        let refs = scenario::load_references(&reference)?;
        return bench_closed_loop(scenarios, seeds, &refs, json, report.as_deref(), &settings)
            .await;
    }
    let refs = scenario::load_references(&reference)?;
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
        kind,
        objects,
        coverage,
        seed,
        out,
        reference,
    } = args;
    output::check_file(&out, false)?;
    output::check_file(&reference, false)?;
    let layout = taskspace_client::generate::Layout {
        kind,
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
    settings: &run::RunSettings,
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
            settings,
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

/// Learns and saves the models (`out` checked writable first); returns them with the pushes it
/// made and the seconds it took.
async fn learn_and_save(
    bridge: &mut taskspace_proto::v1::bridge_client::BridgeClient<plan::Conn>,
    s: &scenario::Scenario,
    settings: &learn::LearnSettings,
    out: &std::path::Path,
) -> anyhow::Result<(scenario::ModelsFile, usize, f64)> {
    let t = std::time::Instant::now();
    output::check_file(out, true)?;
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("learning {bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let learned = learn::learn(bridge, s, settings, &log_path(out), Some(&bar)).await?;
    bar.finish_and_clear();
    std::fs::write(out, serde_json::to_string_pretty(&learned.models)?)
        .with_context(|| format!("writing {}", out.display()))?;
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
