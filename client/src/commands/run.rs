//! `taskspace run`: the closed loop — learn (or load `--models`), plan, execute on the
//! bridge, replan on drift — on services given by URL or started in-process; prints the
//! summary and writes the report.

use super::learn::{SavedModels, learn_and_save};
use super::{connect_bridge, connect_planner, start_planner, url_or_start};
use crate::cli::RunCommand;
use crate::plan::QuerySettings;
use crate::run::{self, RunSettings, Services};
use crate::scenario::{ModelsFile, Scenario};
use crate::transport::ClientSecurity;
use crate::{embedded, output, progress, report};
use std::path::{Path, PathBuf};

/// Runs the loop on the scenario and prints its summary (and the report's path).
pub async fn exec(args: RunCommand, security: &ClientSecurity) -> anyhow::Result<()> {
    let RunCommand {
        scenario,
        planner,
        sim,
        budget_ms,
        push_budget,
        drift,
        clearance,
        feedback_clearance,
        observation_tolerance,
        models,
        models_out,
        report,
        seed,
        portfolio,
        learning,
        stopping,
    } = args;
    let s = Scenario::load(&scenario)?;
    let models_out = run_outputs(models.is_none(), models_out, report.as_deref())?;
    let mut started = Vec::new();
    let planner_url = url_or_start(planner, start_planner(), &mut started).await?;
    let sim_url = url_or_start(sim, embedded::start_sim(), &mut started).await?;
    let mut services = Services {
        planner: connect_planner(&planner_url, security).await?,
        bridge: connect_bridge(&sim_url, security).await?,
    };
    let saved = match models {
        Some(p) => SavedModels {
            models: ModelsFile::load(&p)?,
            pushes: 0,
            seconds: 0.0,
        },
        None => {
            let settings = learning.settings(seed.wrapping_add(1));
            learn_and_save(&mut services.bridge, &s, &settings, &models_out).await?
        }
    };
    let settings = stopping.apply(RunSettings {
        query: QuerySettings {
            budget_ms,
            seed,
            clearance: Some(clearance),
            portfolio,
            ..RunSettings::default().query
        },
        push_budget,
        drift_position: drift,
        feedback_clearance,
        observation_tolerance,
        sim: learning.sim_settings(seed.wrapping_add(2)),
        sight: learning.observe,
        pixel_size: learning.pixel_size,
        ..Default::default()
    });
    let bar = progress::spinner("running");
    let learned = (saved.pushes, saved.seconds);
    let record = run::run_loop(
        &mut services,
        &s,
        &saved.models,
        &settings,
        learned,
        Some(&bar),
    )
    .await?;
    bar.finish_and_clear();
    print!("{}", run::format_summary(&record.summary));
    if let Some(dir) = report {
        report::write(&dir, &s, &record)?;
        println!("report: {}", dir.join("index.html").display());
    }
    Ok(())
}

/// Where `taskspace run` keeps learned models (`models_out`, else beside the report, else
/// `models.json`), checked writable when it will learn (`learns`), with the report's folder.
fn run_outputs(
    learns: bool,
    models_out: Option<PathBuf>,
    report: Option<&Path>,
) -> anyhow::Result<PathBuf> {
    let models_out = models_out
        .unwrap_or_else(|| report.map_or(PathBuf::from("models.json"), |d| d.join("models.json")));
    if learns {
        output::check_file(&models_out, true)?;
    }
    if let Some(dir) = report {
        output::check_dir(dir, report::FILES)?;
    }
    Ok(models_out)
}
