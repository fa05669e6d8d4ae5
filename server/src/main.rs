//! `taskspace-planner`: the planner gRPC server.

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use taskspace_proto::serving;
use taskspace_server::{Limits, PlannerService, Security, serve_with};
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
    /// Most parallel workers one request may ask for (default: the cores).
    #[arg(long)]
    max_workers: Option<usize>,
    #[command(flatten)]
    security: SecurityArgs,
}

/// TLS and bearer-token flags (both off by default).
#[derive(clap::Args)]
struct SecurityArgs {
    /// Serve TLS with this certificate chain (PEM); needs --tls-key.
    #[arg(long)]
    tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM).
    #[arg(long)]
    tls_key: Option<PathBuf>,
    /// Require `authorization: Bearer TOKEN` on the Planner (health stays open).
    #[arg(long, env = "TASKSPACE_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Read the token from the first line of this file (wins over --token).
    #[arg(long)]
    token_file: Option<PathBuf>,
}

#[derive(clap::Subcommand)]
enum Command {
    /// Check a server's grpc.health.v1 status for the Planner: print `ADDR:
    /// taskspace.v1.Planner SERVING` and exit 0, or say why not and exit 1 (health checks).
    Probe {
        /// The planner's URL.
        #[arg(long, default_value = "http://127.0.0.1:50051")]
        addr: String,
    },
}

#[tokio::main]
async fn main() -> anyhow::Result<ExitCode> {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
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
    let a = &cli.security;
    let security = Security::from_flags(
        a.tls_cert.as_deref(),
        a.tls_key.as_deref(),
        a.token.as_deref(),
        a.token_file.as_deref(),
    )?;
    let listener = tokio::net::TcpListener::bind(&cli.listen).await?;
    let addr = listener.local_addr()?;
    serving::warn_exposure(addr, &security, "plan");
    tracing::info!(%addr, tls = security.tls.is_some(), token = security.token.is_some(), ?limits, "taskspace-planner listening");
    serve_with(
        listener,
        PlannerService::new(limits),
        security,
        serving::shutdown_signal(),
    )
    .await?;
    Ok(ExitCode::SUCCESS)
}
