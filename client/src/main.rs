//! `taskspace`: plan, bench, learn and run the closed loop.

use anyhow::Context;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::time::Duration;
use taskspace_client::{bench, scenario};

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

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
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
