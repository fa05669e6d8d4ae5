//! `taskspace`: plan, bench, learn and run the closed loop. This file parses the command
//! line, sets up tracing and hands each subcommand to its `exec` in the library's
//! `commands` module; an error is printed as one line on stderr and exits 1.

use clap::Parser;
use std::io::IsTerminal;
use std::process::ExitCode;
use taskspace_client::cli::{Cli, Command};
use taskspace_client::commands;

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

/// Runs the command; its exit status on success (non-zero for `plan`'s failed statuses and
/// `load`'s failed plans).
async fn dispatch(cli: Cli) -> anyhow::Result<ExitCode> {
    let security = commands::security(&cli)?;
    let done = ExitCode::SUCCESS;
    match cli.command {
        Command::Plan(args) => commands::plan::exec(args, &security).await,
        Command::Learn(args) => commands::learn::exec(args, &security).await.map(|()| done),
        Command::Run(args) => commands::run::exec(args, &security).await.map(|()| done),
        Command::Bench(args) => commands::bench::exec(args).await.map(|()| done),
        Command::Generate(args) => commands::generate::exec(args).map(|()| done),
        Command::Load(args) => commands::load::exec(args, &security).await,
    }
}
