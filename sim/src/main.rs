//! `taskspace-sim`: the sim / robot bridge server, the MIT push replay and the stepping bench.

use std::collections::BTreeMap;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use taskspace_physics::SceneSpec;
use taskspace_physics::mit::{self, Comparison, ErrorStats, MitDataset, ReplayParams};
use taskspace_serving as serving;
use taskspace_sim::cli::{Cli, Command};
use taskspace_sim::perception_bench;
use tracing_subscriber::EnvFilter;

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("taskspace-sim: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    let mut cli = Cli::parse();
    match cli.command.take() {
        None => serve(&cli.listen, &cli.metrics, &cli),
        Some(Command::Serve { listen, metrics }) => {
            let metrics = taskspace_serving::metrics::MetricsArgs {
                metrics_listen: metrics.metrics_listen.or(cli.metrics.metrics_listen),
            };
            serve(listen.as_deref().unwrap_or(&cli.listen), &metrics, &cli)
        }
        Some(Command::ReplayMit {
            file,
            json,
            surface_friction,
            tip_friction,
            no_align,
        }) => {
            let text = std::fs::read_to_string(&file).with_context(|| format!("reading {file}"))?;
            let data = MitDataset::from_json(&text).with_context(|| format!("parsing {file}"))?;
            let params = ReplayParams {
                surface_friction,
                tip_friction,
                align_outlines: !no_align,
                ..ReplayParams::default()
            };
            let report = mit::replay(&data, &params)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&replay_json(&report))?);
            } else {
                print_replay(&file, &params, &report);
            }
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Bench {
            scene,
            pushes,
            seed,
            json,
        }) => {
            let text =
                std::fs::read_to_string(&scene).with_context(|| format!("reading {scene}"))?;
            let spec = SceneSpec::from_scenario_json(&text)?;
            let r = taskspace_sim::bench::run(spec, pushes, seed)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "{scene}: {} objects, {} pushes of 5 cm: {:.2} ms CPU per push (median {:.2}, p90 {:.2}), {:.2} s simulated per push; world built in {:.1} ms; {} off the table",
                    r.objects,
                    r.pushes,
                    r.mean_cpu_ms,
                    r.median_cpu_ms,
                    r.p90_cpu_ms,
                    r.mean_sim_s,
                    r.build_cpu_ms,
                    r.fell_off
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::BenchPerception {
            scenarios,
            frames,
            pairs,
            pixel_size,
            conditions,
            seed,
            json,
        }) => {
            bench_perception(scenarios, frames, pairs, pixel_size, conditions, seed, json)?;
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Probe { addr }) => {
            Ok(runtime()?.block_on(serving::probe(&addr, taskspace_sim::SERVICE_NAME)))
        }
    }
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?)
}

/// `--world-ttl-s` as a duration: 0 is never; negative or not finite is refused.
fn world_ttl(secs: f64) -> anyhow::Result<Option<std::time::Duration>> {
    if secs == 0.0 {
        return Ok(None);
    }
    std::time::Duration::try_from_secs_f64(secs)
        .map(Some)
        .map_err(|_| anyhow::anyhow!("--world-ttl-s: must be a number of seconds ≥ 0, got {secs}"))
}

fn serve(
    listen: &str,
    metrics: &taskspace_serving::metrics::MetricsArgs,
    cli: &Cli,
) -> anyhow::Result<ExitCode> {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stdout()))
        .init();
    let limits = taskspace_sim::SimLimits {
        max_worlds: cli.max_worlds.max(1),
        max_objects: cli.max_objects,
        max_waypoints: cli.max_waypoints,
        max_message_bytes: cli.max_message_bytes,
        max_sim_seconds: cli.max_sim_seconds,
        max_polygon_points: cli.max_polygon_points,
        max_worlds_per_client: cli.max_worlds_per_client,
        max_world_objects: cli.max_world_objects,
        world_ttl: world_ttl(cli.world_ttl_s)?,
    };
    let security = cli.security.load()?;
    let transport = cli.transport.load();
    tracing::debug!(?transport, "transport limits");
    runtime()?.block_on(async {
        let listener = tokio::net::TcpListener::bind(listen)
            .await
            .with_context(|| format!("binding {listen}"))?;
        let addr = listener.local_addr()?;
        serving::warn_exposure(addr, &security, "push");
        let metrics = metrics.bind().await?;
        tracing::info!(%addr, tls = security.tls.is_some(), token = security.token.is_some(), ?limits, "taskspace-sim listening");
        let stop = serving::shutdown_signal();
        taskspace_sim::serve_with_metrics(listener, metrics, limits, security, transport, stop)
            .await?;
        Ok(ExitCode::SUCCESS)
    })
}

fn stats_json(s: &ErrorStats) -> serde_json::Value {
    serde_json::json!({
        "median_mm": s.median_mm, "p90_mm": s.p90_mm,
        "median_deg": s.median_deg, "p90_deg": s.p90_deg,
    })
}

fn comparison_json(c: &Comparison) -> serde_json::Value {
    serde_json::json!({
        "pushes": c.pushes,
        "sim": stats_json(&c.sim),
        "stay_put": stats_json(&c.stay_put),
        "rigid_tip": stats_json(&c.rigid_tip),
    })
}

fn replay_json(r: &mit::ReplayReport) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for (shape, c) in &r.per_shape {
        m.insert(shape.clone(), comparison_json(c));
    }
    m.insert("overall".into(), comparison_json(&r.overall));
    m.insert(
        "outline_yaw_offsets_deg".into(),
        serde_json::to_value(&r.outline_yaw_offsets_deg).unwrap_or_default(),
    );
    serde_json::Value::Object(m)
}

fn print_replay(file: &str, p: &ReplayParams, r: &mit::ReplayReport) {
    println!(
        "{file}: {} pushes; surface friction {}, tip friction {}, outlines {}",
        r.overall.pushes,
        p.surface_friction,
        p.tip_friction,
        if p.align_outlines {
            "registered from the tips' starting contacts"
        } else {
            "as given"
        }
    );
    let offsets: BTreeMap<_, _> = r
        .outline_yaw_offsets_deg
        .iter()
        .filter(|(_, a)| **a != 0.0)
        .map(|(k, a)| (k, format!("{a:.1}")))
        .collect();
    if !offsets.is_empty() {
        println!("outline heading offsets (deg): {offsets:?}");
    }
    println!(
        "final-pose error: median / p90 of position (mm) and yaw (deg)\n{:<10} {:>6} | {:>23} | {:>23} | {:>23}",
        "shape", "pushes", "sim", "stays put", "rigid with tip"
    );
    let cell = |s: &ErrorStats| {
        format!(
            "{:5.1} {:5.1} mm {:4.1} {:4.1}°",
            s.median_mm, s.p90_mm, s.median_deg, s.p90_deg
        )
    };
    let row = |name: &str, c: &Comparison| {
        println!(
            "{:<10} {:>6} | {} | {} | {}",
            name,
            c.pushes,
            cell(&c.sim),
            cell(&c.stay_put),
            cell(&c.rigid_tip)
        );
    };
    for (shape, c) in &r.per_shape {
        row(shape, c);
    }
    row("overall", &r.overall);
}

/// `bench-perception`: one row per scenario and lighting.
fn bench_perception(
    scenarios: Vec<String>,
    frames: usize,
    pairs: usize,
    pixel_size: f64,
    conditions: Vec<perception_bench::Condition>,
    seed: u64,
    json: bool,
) -> anyhow::Result<()> {
    let scenarios = if scenarios.is_empty() {
        shipped_scenarios()?
    } else {
        scenarios
    };
    let conditions = if conditions.is_empty() {
        perception_bench::Condition::ALL.to_vec()
    } else {
        conditions
    };
    if !json {
        println!("{}", perception_bench::HEADER);
    }
    for file in &scenarios {
        let text = std::fs::read_to_string(file).with_context(|| format!("reading {file}"))?;
        let scene = SceneSpec::from_scenario_json(&text)?;
        let name = std::path::Path::new(file)
            .file_stem()
            .map_or(file.clone(), |s| s.to_string_lossy().into_owned());
        for &c in &conditions {
            let row = perception_bench::run(&name, &scene, c, frames, pairs, pixel_size, seed)?;
            if json {
                println!("{}", serde_json::to_string(&row)?);
            } else {
                println!("{}", perception_bench::format(&row));
            }
        }
    }
    Ok(())
}

/// Every `scenarios/*.json` but the reference file, sorted.
fn shipped_scenarios() -> anyhow::Result<Vec<String>> {
    let mut out: Vec<String> = std::fs::read_dir("scenarios")
        .context("reading scenarios/ (run from the repository, or name the files)")?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|x| x == "json")
                && p.file_name().is_some_and(|n| n != "reference.json")
        })
        .map(|p| p.display().to_string())
        .collect();
    out.sort();
    Ok(out)
}
