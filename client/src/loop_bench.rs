//! `taskspace bench --loop`: the whole closed loop — learn, plan, execute, repair — on seeded
//! jittered starts of each scenario, judged on the final *observed* state (success, `med.gap`)
//! and, where the bridge has ground truth, on the sim's true final poses too (`true.gap`; a
//! run is `worse` when either is worse than its start). A benchmark that prints figures, not a
//! timed test.

use crate::learn::{self, LearnSettings};
use crate::run::{RunSettings, Services, run_loop};
use crate::scenario::{Reference, Scenario};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::time::Instant;
use taskspace_proto::{PlanJob, v1};

/// How far each movable object's start is jittered: up to this in x and y (m)…
pub const JITTER_POSITION: f64 = 0.03;
/// …and up to this in orientation (rad).
pub const JITTER_ANGLE: f64 = 0.3;

/// A run succeeds when its final observed state is valid and it closed this share of the gap
/// from its own start's cost to the best known optimum.
pub const SUCCESS_GAP: f64 = 0.9;

/// One closed-loop run of the benchmark.
#[derive(Clone, Debug, Serialize)]
pub struct LoopRun {
    /// The seed of the jittered start, the bridge noise and the planner.
    pub seed: u64,
    /// The observed start's cost.
    pub start_cost: f64,
    /// The final observed state's cost (`Planner.Evaluate`).
    pub final_cost: f64,
    /// Share of the gap from this start to the best known optimum closed.
    pub gap: f64,
    /// The same share for the sim's true final poses (`final_true_poses`): what really
    /// happened, where `gap` is what the loop observed.
    pub true_gap: Option<f64>,
    /// Whether the final observed state is valid.
    pub valid: bool,
    /// Pushes executed.
    pub pushes: usize,
    /// Plans after the first.
    pub replans: usize,
    /// Wall time spent waiting for plans, seconds.
    pub plan_seconds: f64,
    /// Wall time of the run, learning included, seconds.
    pub total_seconds: f64,
    /// Why the loop stopped.
    pub stop: String,
}

/// The figures of one scenario.
#[derive(Clone, Debug, Serialize)]
pub struct LoopRow {
    /// The scenario.
    pub scenario: String,
    /// One entry per seed.
    pub runs: Vec<LoopRun>,
}

impl LoopRow {
    fn median(&self, f: impl Fn(&LoopRun) -> f64) -> f64 {
        crate::bench::median(self.runs.iter().map(f).collect()).unwrap_or(f64::NAN)
    }

    /// Share of runs that succeeded.
    pub fn success_rate(&self) -> f64 {
        let ok = self
            .runs
            .iter()
            .filter(|r| r.valid && r.gap >= SUCCESS_GAP)
            .count();
        ok as f64 / self.runs.len().max(1) as f64
    }

    /// The row as printed.
    pub fn format(&self) -> String {
        let worse = self
            .runs
            .iter()
            .filter(|r| r.gap < 0.0 || r.true_gap.is_some_and(|g| g < 0.0))
            .count();
        let true_gap = crate::bench::median(self.runs.iter().filter_map(|r| r.true_gap).collect())
            .map_or("-".to_string(), |g| format!("{g:.2}"));
        let invalid = self.runs.iter().filter(|r| !r.valid).count();
        let plan = self.median(|r| r.plan_seconds);
        let total = self.median(|r| r.total_seconds);
        format!(
            "{:<8} {:>5} {:>7.0} % {:>8.2} {:>8} {:>7.0} {:>7.0} {:>9.2} {:>8.2} {:>6.0} % {:>6} {:>7}",
            self.scenario,
            self.runs.len(),
            100.0 * self.success_rate(),
            self.median(|r| r.gap),
            true_gap,
            self.median(|r| r.pushes as f64),
            self.median(|r| r.replans as f64),
            plan,
            total,
            100.0 * plan / total,
            worse,
            invalid
        )
    }
}

/// The table's header.
pub const HEADER: &str = "scenario  runs success  med.gap true.gap  pushes replans   plan(s) total(s)  plan%  worse invalid";

/// `scenario` with every movable object's start jittered, drawn from `rng` until the start is
/// valid (at most 200 draws; then the scenario's own start).
pub fn jittered(s: &Scenario, rng: &mut impl Rng) -> anyhow::Result<Scenario> {
    for _ in 0..200 {
        let mut t = s.clone();
        for o in t.objects.iter_mut().filter(|o| o.movable) {
            o.pose.x += rng.random_range(-JITTER_POSITION..=JITTER_POSITION);
            o.pose.y += rng.random_range(-JITTER_POSITION..=JITTER_POSITION);
            o.pose.theta += rng.random_range(-JITTER_ANGLE..=JITTER_ANGLE);
        }
        let job = PlanJob::try_from(&crate::bench::request_of(&t)?)?;
        if job.problem.constraints.is_valid(&job.problem.start.poses) {
            return Ok(t);
        }
    }
    Ok(s.clone())
}

/// Runs the loop on `seeds` jittered starts of `s`: learning fresh models each time (with the
/// default stopping rule), then `run` with the seed; with `report`, each run's report goes to
/// `report/NAME-SEED/`.
pub async fn bench_loop(
    services: &mut Services,
    s: &Scenario,
    reference: &Reference,
    seeds: u64,
    run: &RunSettings,
    bar: Option<&indicatif::ProgressBar>,
    report: Option<&std::path::Path>,
) -> anyhow::Result<LoopRow> {
    let mut runs = Vec::new();
    for seed in 1..=seeds {
        if let Some(b) = bar {
            b.set_message(format!("{} seed {seed}/{seeds}", s.name));
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let start = jittered(s, &mut rng)?;
        runs.push(loop_once(services, &start, reference, seed, run, report).await?);
    }
    Ok(LoopRow {
        scenario: s.name.clone(),
        runs,
    })
}

/// One closed-loop run from `start` as it is: models learned fresh (the default stopping rule,
/// the bridge's noise seeded from `seed`), then `run` with the seed; with `report`, the run's
/// report goes to `report/NAME-SEED/`.
pub async fn loop_once(
    services: &mut Services,
    start: &Scenario,
    reference: &Reference,
    seed: u64,
    run: &RunSettings,
    report: Option<&std::path::Path>,
) -> anyhow::Result<LoopRun> {
    let dir = std::env::temp_dir().join(format!("taskspace-bench-loop-{}", std::process::id()));
    std::fs::create_dir_all(&dir)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
    let t = Instant::now();
    let noise = v1::SimSettings {
        position_noise: 0.001,
        angle_noise: 0.005,
        ..Default::default()
    };
    let log = dir.join(format!("{}-{seed}.samples.jsonl", start.name));
    let _ = std::fs::remove_file(&log);
    let learned = learn::learn(
        &mut services.bridge,
        start,
        &LearnSettings {
            sim: v1::SimSettings {
                seed: seed.wrapping_mul(7919).wrapping_add(1),
                ..noise
            },
            sight: run.sight,
            pixel_size: run.pixel_size,
            ..Default::default()
        },
        &log,
        None,
    )
    .await?;
    let _ = std::fs::remove_file(&log);
    let _ = std::fs::remove_dir(&dir);
    let mut settings = run.clone();
    settings.query.seed = seed;
    settings.sim = v1::SimSettings {
        seed: seed.wrapping_mul(7919).wrapping_add(2),
        ..noise
    };
    let record = run_loop(services, start, &learned.models, &settings, (0, 0.0), None).await?;
    if let Some(dir) = report {
        crate::report::write(&dir.join(format!("{}-{seed}", start.name)), start, &record)?;
    }
    let m = &record.summary;
    Ok(LoopRun {
        seed,
        start_cost: m.initial_cost,
        final_cost: m.final_cost,
        gap: (m.initial_cost - m.final_cost) / (m.initial_cost - reference.c_opt),
        true_gap: m
            .true_final_cost
            .map(|c| (m.initial_cost - c) / (m.initial_cost - reference.c_opt)),
        valid: m.final_valid,
        pushes: m.pushes,
        replans: m.replans,
        plan_seconds: m.plan_seconds,
        total_seconds: t.elapsed().as_secs_f64(),
        stop: m.stop.clone(),
    })
}
