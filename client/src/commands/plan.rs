//! `taskspace plan`: streams a plan for a scenario from a planner service (one started
//! in-process when no `--server` is given) and writes PLAN.json.

use super::{connect_planner, start_planner, url_or_start};
use crate::cli::PlanCommand;
use crate::plan::{self, QuerySettings};
use crate::transport::ClientSecurity;
use crate::{output, portfolio, progress, scenario};
use anyhow::Context;
use std::process::ExitCode;

/// Plans and writes PLAN.json; exits with the plan file's exit code once it is written (0 for
/// a plan, 3 for an invalid start, 4 for none; see `taskspace plan --help`).
pub async fn exec(args: PlanCommand, security: &ClientSecurity) -> anyhow::Result<ExitCode> {
    let PlanCommand {
        scenario,
        server,
        budget_ms,
        max_nodes,
        seed,
        no_gd,
        workers,
        portfolio,
        clearance,
        models,
        out,
    } = args;
    let s = scenario::Scenario::load(&scenario)?;
    let models = plan::models_for(&s, models.as_deref())?;
    output::check_file(&out, false)?;
    let settings = QuerySettings {
        budget_ms,
        max_nodes,
        seed,
        no_gd,
        workers,
        clearance,
        portfolio,
        ..Default::default()
    };
    let mut started = Vec::new();
    let url = url_or_start(server, start_planner(), &mut started).await?;
    let mut client = connect_planner(&url, security).await?;
    let bar = progress::spinner(&format!("planning {}", s.name));
    let request = plan::request(&s, models, None, &settings);
    let file = if portfolio > 1 {
        let p =
            portfolio::stream_portfolio(&client, request, portfolio as usize, Some(&bar)).await?;
        for m in &p.members {
            bar.println(m.to_string());
        }
        plan::plan_file(&s.name, p.streamed.finished, p.streamed.improvements)
            .with_portfolio(p.members)
    } else {
        plan::stream_plan(&mut client, &s.name, request, Some(&bar)).await?
    };
    bar.finish_and_clear();
    std::fs::write(&out, serde_json::to_string_pretty(&file)?)
        .with_context(|| format!("writing {}", out.display()))?;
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
    let code = file.exit_code();
    if code != 0 {
        eprintln!("error: the planner answered {}", file.status);
    }
    Ok(ExitCode::from(code))
}
