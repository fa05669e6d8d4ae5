//! `taskspace learn`: LEARN_MODEL on a bridge (one started in-process when no `--sim` is
//! given), saving the models and their sample log, then checking the fractional pushes'
//! scaling; and the learning `taskspace run` does when it is given no `--models`.

use super::{connect_bridge, url_or_start};
use crate::cli::LearnCommand;
use crate::scenario::{ModelsFile, Scenario};
use crate::transport::{ClientSecurity, Conn};
use crate::{embedded, learn, output, progress, run};
use anyhow::Context;
use std::path::{Path, PathBuf};
use taskspace_proto::v1::bridge_client::BridgeClient;

/// Learns the scenario's models, writes them to `--out` and prints the fraction check.
pub async fn exec(args: LearnCommand, security: &ClientSecurity) -> anyhow::Result<()> {
    let LearnCommand {
        scenario,
        sim,
        out,
        learning,
    } = args;
    let s = Scenario::load(&scenario)?;
    let mut started = Vec::new();
    let url = url_or_start(sim, embedded::start_sim(), &mut started).await?;
    let mut bridge = connect_bridge(&url, security).await?;
    let settings = learning.settings(1);
    let saved = learn_and_save(&mut bridge, &s, &settings, &out).await?;
    println!("wrote {}", out.display());
    let push_distance = settings
        .sim
        .push_distance
        .unwrap_or(run::DEFAULT_PUSH_DISTANCE);
    let check = learn::fraction_check::check_fractions(
        &mut bridge,
        &s,
        &saved.models,
        &settings,
        push_distance,
    )
    .await?;
    println!("{}", check.summary());
    Ok(())
}

/// Models learned and saved, with what learning them took.
pub(super) struct SavedModels {
    /// The models.
    pub(super) models: ModelsFile,
    /// Pushes made now (not those resumed from the sample log).
    pub(super) pushes: usize,
    /// Wall time, seconds.
    pub(super) seconds: f64,
}

/// The sample log beside a models file.
fn log_path(models: &Path) -> PathBuf {
    models.with_extension("samples.jsonl")
}

/// Learns and saves the models (`out` checked writable first).
pub(super) async fn learn_and_save(
    bridge: &mut BridgeClient<Conn>,
    s: &Scenario,
    settings: &learn::LearnSettings,
    out: &Path,
) -> anyhow::Result<SavedModels> {
    let t = std::time::Instant::now();
    output::check_file(out, true)?;
    let bar = progress::learning_bar();
    let learned = learn::learn(bridge, s, settings, &log_path(out), Some(&bar)).await?;
    bar.finish_and_clear();
    std::fs::write(out, serde_json::to_string_pretty(&learned.models)?)
        .with_context(|| format!("writing {}", out.display()))?;
    eprintln!(
        "learned {} models ({} pushes now, {} resumed from {})",
        learned.models.objects.len() + learned.models.classes.len(),
        learned.pushes,
        learned.resumed,
        log_path(out).display()
    );
    Ok(SavedModels {
        models: learned.models,
        pushes: learned.pushes,
        seconds: t.elapsed().as_secs_f64(),
    })
}
