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
    #[command(subcommand)]
    command: Option<Command>,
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

#[derive(clap::Subcommand)]
enum Command {
    /// Checks a planner's grpc.health.v1 status; exits 0 when it is serving (for container
    /// health checks).
    Probe {
        /// The planner's URL.
        #[arg(long, default_value = "http://127.0.0.1:50051")]
        addr: String,
    },
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    if let Some(Command::Probe { addr }) = cli.command {
        return probe(&addr).await;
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
    let listener = tokio::net::TcpListener::bind(&cli.listen).await?;
    tracing::info!(addr = %listener.local_addr()?, "taskspace-planner listening");
    serve(listener, limits, shutdown_signal()).await?;
    Ok(())
}

async fn probe(addr: &str) -> anyhow::Result<()> {
    use tonic_health::pb::{
        HealthCheckRequest, health_check_response::ServingStatus, health_client::HealthClient,
    };
    let channel = tonic::transport::Endpoint::from_shared(addr.to_string())?
        .connect_timeout(Duration::from_secs(2))
        .timeout(Duration::from_secs(2))
        .connect()
        .await?;
    let reply = HealthClient::new(channel)
        .check(HealthCheckRequest {
            service: "taskspace.v1.Planner".into(),
        })
        .await?
        .into_inner();
    anyhow::ensure!(
        reply.status == ServingStatus::Serving as i32,
        "planner at {addr} is not serving (status {})",
        reply.status
    );
    println!("serving");
    Ok(())
}

/// Completes on SIGINT or SIGTERM: the server then stops accepting and drains in-flight streams.
async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {}
        _ = term => {}
    }
    tracing::info!("shutting down");
}
