//! `taskspace`: plan, bench, learn and run the closed loop.

use anyhow::Context;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::time::Duration;
use taskspace_client::{bench, embedded, plan, scenario};

#[derive(Parser)]
#[command(
    name = "taskspace",
    version,
    about = "Plan pushes toward abstract goals on a tabletop"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plans pushes for a scenario on a planner service (embedded by default) and writes PLAN.json.
    Plan {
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
        /// Model file (default: the scenario's reference models).
        #[arg(long)]
        models: Option<PathBuf>,
        /// Where to write the plan.
        #[arg(long, default_value = "plan.json")]
        out: PathBuf,
    },
    /// Prints the paper's Fig. 9 columns for the shipped scenarios (a benchmark, not a test).
    Bench {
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
    },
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
    match cli.command {
        Command::Plan {
            scenario,
            server,
            budget_ms,
            max_nodes,
            seed,
            no_gd,
            workers,
            models,
            out,
        } => {
            let s = scenario::Scenario::load(&scenario)?;
            let models = plan::models_for(&s, models.as_deref())?;
            let settings = plan::PlanSettings {
                budget_ms,
                max_nodes,
                seed,
                no_gd,
                workers,
                target_cost: None,
            };
            let _embedded;
            let url = match server {
                Some(url) => url,
                None => {
                    _embedded =
                        embedded::start_planner(taskspace_server::Limits::default()).await?;
                    _embedded.url.clone()
                }
            };
            let mut client = plan::connect(&url)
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
        }
        Command::Bench {
            scenarios,
            seeds,
            budget_ms,
            reference,
            gd_only,
            json,
        } => {
            let refs = scenario::load_references(&reference)?;
            let files = if scenarios.is_empty() {
                default_scenarios()?
            } else {
                scenarios
            };
            let mut rows = Vec::new();
            for file in files {
                let s = scenario::Scenario::load(&file)?;
                let r = refs.get(&s.name).with_context(|| {
                    format!("{} has no entry in {}", s.name, reference.display())
                })?;
                for gd in if gd_only {
                    vec![true]
                } else {
                    vec![true, false]
                } {
                    let row =
                        bench::bench_scenario(&s, r, gd, seeds, Duration::from_millis(budget_ms))?;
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
        }
    }
    Ok(())
}

fn default_scenarios() -> anyhow::Result<Vec<PathBuf>> {
    let order = ["tset3", "tset6", "obst", "clean", "tset12", "clean30"];
    Ok(order
        .iter()
        .map(|n| PathBuf::from(format!("scenarios/{n}.json")))
        .filter(|p| p.exists())
        .collect())
}
