//! `taskspace-planner`: the planner gRPC server.

use clap::Parser;
use std::process::ExitCode;
use std::time::Duration;
use taskspace_server::cli::{Cli, Command};
use taskspace_server::{Limits, PlannerService, serve_with_metrics};
use taskspace_serving as serving;
use tracing_subscriber::EnvFilter;

#[tokio::main]
async fn main() -> anyhow::Result<ExitCode> {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let cli = Cli::parse();
    if let Some(Command::Probe { addr }) = cli.command {
        return Ok(serving::probe(&addr, "taskspace.v1.Planner").await);
    }
    let mut limits = Limits {
        default_budget: Duration::from_millis(cli.default_budget_ms),
        max_budget: Duration::from_millis(cli.max_budget_ms),
        max_nodes: cli.max_nodes,
        max_objects: cli.max_objects,
        max_message_bytes: cli.max_message_bytes,
        ..Limits::default()
    };
    if let Some(j) = cli.max_jobs {
        limits.max_jobs = j.max(1);
    }
    if let Some(w) = cli.max_workers {
        limits.max_workers = w.max(1);
    }
    let security = cli.security.load()?;
    let transport = cli.transport.load();
    tracing::debug!(?transport, "transport limits");
    let listener = tokio::net::TcpListener::bind(&cli.listen).await?;
    let addr = listener.local_addr()?;
    serving::warn_exposure(addr, &security, "plan");
    let metrics = cli.metrics.bind().await?;
    tracing::info!(%addr, tls = security.tls.is_some(), token = security.token.is_some(), ?limits, "taskspace-planner listening");
    serve_with_metrics(
        listener,
        metrics,
        PlannerService::new(limits),
        security,
        transport,
        serving::shutdown_signal(),
    )
    .await?;
    Ok(ExitCode::SUCCESS)
}
