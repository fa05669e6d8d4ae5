//! `taskspace bench`: the planner bench (the paper's Fig. 9 columns, then the first plan's
//! latency over loopback gRPC), `--loop` (the whole closed loop on jittered starts, or on
//! `--generated` layouts) and `--portfolio K` (one replica against a portfolio of K).

use super::connect_bridge;
use crate::cli::BenchCommand;
use crate::plan::QuerySettings;
use crate::run::{RunSettings, Services};
use crate::scenario::{self, Reference};
use crate::transport::{self, ClientSecurity};
use crate::{bench, embedded, generated_bench, latency, loop_bench, output, portfolio_bench};
use anyhow::Context;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Runs the bench the flags choose and prints its table.
pub async fn exec(args: BenchCommand) -> anyhow::Result<()> {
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
        let defaults = RunSettings::default();
        let settings = stopping.apply(RunSettings {
            query: QuerySettings {
                clearance: Some(clearance),
                ..defaults.query.clone()
            },
            feedback_clearance,
            sight: observe,
            ..defaults
        });
        if let Some(count) = generated {
            let bench = generated_bench::GeneratedBench {
                count,
                kinds,
                first_seed,
                open_loop: Duration::from_millis(open_loop_ms),
                json,
            };
            generated_bench::bench_generated(&bench, &settings, report.as_deref()).await?;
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

/// `taskspace bench --portfolio K`: one replica against a portfolio of K (default scenarios
/// tset6 and tset12), on `planner` or K planners started in-process.
async fn bench_portfolio(
    scenarios: Vec<PathBuf>,
    reference: &Path,
    members: u32,
    seeds: u64,
    budget_ms: u64,
    planner: Option<String>,
) -> anyhow::Result<()> {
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
    let bench = portfolio_bench::PortfolioBench {
        members,
        seeds,
        budget_ms,
    };
    portfolio_bench::bench_portfolio(&client, &scenarios, &refs, &bench).await?;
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
    refs: &BTreeMap<String, Reference>,
    reference: &Path,
    settings: &PlannerBench,
) -> anyhow::Result<()> {
    let PlannerBench {
        seeds,
        budget,
        gd_only,
        json,
    } = *settings;
    let files = if scenarios.is_empty() {
        default_scenarios()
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
    let latency = latency::first_plan_latency(&planner.url, &probe).await?;
    println!("{}", latency.format());
    Ok(())
}

/// `taskspace bench --loop`: the closed loop on `seeds` jittered starts per scenario.
async fn bench_closed_loop(
    scenarios: Vec<PathBuf>,
    seeds: u64,
    refs: &BTreeMap<String, Reference>,
    json: bool,
    report: Option<&Path>,
    settings: &RunSettings,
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
    let security = ClientSecurity::default();
    let mut services = Services {
        planner: transport::connect_with(&planner.url, &security).await?,
        bridge: connect_bridge(&sim.url, &security).await?,
    };
    let bar = crate::progress::spinner("bench --loop");
    let mut lines = vec![loop_bench::HEADER.to_string()];
    for file in files {
        let s = scenario::Scenario::load(&file)?;
        let r = refs
            .get(&s.name)
            .with_context(|| format!("{} has no reference optimum", s.name))?;
        let row = loop_bench::bench_loop(&mut services, &s, r, seeds, settings, Some(&bar), report)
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

/// The planner bench's scenarios when none are named: those of the shipped set that exist.
fn default_scenarios() -> Vec<PathBuf> {
    let order = ["tset3", "tset6", "obst", "clean", "tset12", "clean30"];
    order
        .iter()
        .map(|n| PathBuf::from(format!("scenarios/{n}.json")))
        .filter(|p| p.exists())
        .collect()
}
