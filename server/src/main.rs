//! `taskspace-planner`: the planner gRPC server.

use clap::Parser;
use std::time::Duration;
use taskspace_server::{Limits, serve};
use tracing_subscriber::EnvFilter;

#[derive(Parser)]
#[command(
    name = "taskspace-planner",
    version,
    about = "The taskspace planner gRPC service (taskspace.v1.Planner)"
)]
struct Cli {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:50051")]
    listen: String,
    /// Budget of a request that gives none, ms.
    #[arg(long, default_value_t = 2000)]
    default_budget_ms: u64,
    /// Largest budget a request may have, ms.
    #[arg(long, default_value_t = 120_000)]
    max_budget_ms: u64,
    /// Largest node cap a request may have.
    #[arg(long, default_value_t = 1_000_000)]
    max_nodes: usize,
    /// Most objects in a scene.
    #[arg(long, default_value_t = 500)]
    max_objects: usize,
    /// Planning jobs at once (default: twice the cores); more are refused with RESOURCE_EXHAUSTED.
    #[arg(long)]
    max_jobs: Option<usize>,
    /// Largest request, bytes.
    #[arg(long, default_value_t = 16 * 1024 * 1024)]
    max_message_bytes: usize,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .init();
    let cli = Cli::parse();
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
    let listener = tokio::net::TcpListener::bind(&cli.listen).await?;
    tracing::info!(addr = %listener.local_addr()?, "taskspace-planner listening");
    serve(listener, limits, async {
        let _ = tokio::signal::ctrl_c().await;
        tracing::info!("shutting down");
    })
    .await?;
    Ok(())
}
