//! `taskspace-sim`: the sim / robot bridge server, the MIT push replay and the stepping bench.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use taskspace_physics::SceneSpec;
use taskspace_physics::mit::{self, Comparison, ErrorStats, MitDataset, ReplayParams};
use taskspace_proto::serving;
use tracing_subscriber::EnvFilter;

#[derive(Parser)]
#[command(
    name = "taskspace-sim",
    version,
    about = "The taskspace sim / robot bridge (taskspace.v1.Bridge) on rapier3d physics"
)]
struct Cli {
    /// Address to listen on when serving (the default command).
    #[arg(long, default_value = "127.0.0.1:50052")]
    listen: String,
    /// Most worlds held at once (one more gets RESOURCE_EXHAUSTED until one is closed).
    #[arg(long, default_value_t = taskspace_sim::DEFAULT_MAX_WORLDS)]
    max_worlds: usize,
    /// Most objects in one scene.
    #[arg(long, default_value_t = taskspace_sim::service::MAX_OBJECTS)]
    max_objects: usize,
    /// Most waypoints in one tip path.
    #[arg(long, default_value_t = taskspace_sim::service::MAX_WAYPOINTS)]
    max_waypoints: usize,
    /// Largest request, bytes.
    #[arg(long, default_value_t = taskspace_sim::service::MAX_MESSAGE_BYTES)]
    max_message_bytes: usize,
    /// Longest push one call may simulate, seconds (a 5 cm push at 5 cm/s is 1.1 s).
    #[arg(long, default_value_t = taskspace_sim::service::MAX_SIM_SECONDS)]
    max_sim_seconds: f64,
    /// Most points of one polygon outline.
    #[arg(long, default_value_t = taskspace_sim::service::MAX_POLYGON_POINTS)]
    max_polygon_points: usize,
    /// Serve TLS with this certificate chain (PEM); needs --tls-key.
    #[arg(long)]
    tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM).
    #[arg(long)]
    tls_key: Option<PathBuf>,
    /// Require `authorization: Bearer TOKEN` on the Bridge (health stays open).
    #[arg(long, env = "TASKSPACE_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Read the token from the first line of this file (wins over --token).
    #[arg(long)]
    token_file: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Serve the Bridge, grpc.health.v1 and reflection (also the default without a command).
    Serve {
        /// Address to listen on.
        #[arg(long)]
        listen: Option<String>,
    },
    /// Replay recorded real pushes (MIT push data set format) and print the final-pose errors
    /// per shape and overall, beside the "stays put" and "rigid with the tip" baselines.
    ReplayMit {
        /// The data file, e.g. data/mit-push/abs-train.json.
        file: String,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Object–surface friction (default: calibrated on abs-train.json).
        #[arg(long, default_value_t = mit::CALIBRATED_SURFACE_FRICTION)]
        surface_friction: f64,
        /// Tip–object friction (default: calibrated on abs-train.json).
        #[arg(long, default_value_t = mit::CALIBRATED_TIP_FRICTION)]
        tip_friction: f64,
        /// Use the outlines exactly as given, without registering their heading to the
        /// recorded frame from the tips' starting contacts.
        #[arg(long)]
        no_align: bool,
    },
    /// Time simulated 5 cm primitive pushes in a scene (CPU ms per push).
    Bench {
        /// Scenario file.
        #[arg(long, default_value = "scenarios/clean30.json")]
        scene: String,
        /// Pushes to time.
        #[arg(long, default_value_t = 200)]
        pushes: usize,
        /// Seed choosing objects and primitives.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Check a server's grpc.health.v1 status for the Bridge: print `ADDR:
    /// taskspace.v1.Bridge SERVING` and exit 0, or say why not and exit 1 (health checks).
    Probe {
        /// Server URL.
        #[arg(long, default_value = "http://127.0.0.1:50052")]
        addr: String,
    },
}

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
        None => serve(&cli.listen, &cli),
        Some(Command::Serve { listen }) => serve(listen.as_deref().unwrap_or(&cli.listen), &cli),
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

fn serve(listen: &str, cli: &Cli) -> anyhow::Result<ExitCode> {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .init();
    let limits = taskspace_sim::SimLimits {
        max_worlds: cli.max_worlds.max(1),
        max_objects: cli.max_objects,
        max_waypoints: cli.max_waypoints,
        max_message_bytes: cli.max_message_bytes,
        max_sim_seconds: cli.max_sim_seconds,
        max_polygon_points: cli.max_polygon_points,
    };
    let security = taskspace_sim::Security::from_flags(
        cli.tls_cert.as_deref(),
        cli.tls_key.as_deref(),
        cli.token.as_deref(),
        cli.token_file.as_deref(),
    )?;
    runtime()?.block_on(async {
        let listener = tokio::net::TcpListener::bind(listen)
            .await
            .with_context(|| format!("binding {listen}"))?;
        let addr = listener.local_addr()?;
        serving::warn_exposure(addr, &security, "push");
        tracing::info!(%addr, tls = security.tls.is_some(), token = security.token.is_some(), ?limits, "taskspace-sim listening");
        taskspace_sim::serve_with(listener, limits, security, serving::shutdown_signal()).await?;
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
