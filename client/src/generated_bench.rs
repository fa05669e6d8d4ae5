//! `taskspace bench --loop --generated N`: the closed loop on N freshly generated layouts,
//! drawn round-robin across kinds with seeds S, S+1, …, each run from the generated start
//! itself; beside each, the planner alone, open-loop for a fixed budget on the same start with
//! the reference models. Prints per kind and in total: success, runs worse than their start,
//! median pushes, replans and wall time, the median open-loop gap, and how often the loop
//! closed at least 0.9 of what the planner alone closed.

use crate::generate::{self, Kind, Layout};
use crate::loop_bench::{LoopRun, SUCCESS_GAP, loop_once};
use crate::run::{RunSettings, Services};
use crate::{bench, embedded, plan};
use serde::Serialize;
use std::time::Duration;

/// A loop run counts as keeping up with the planner alone when its gap is at least this share
/// of the open-loop gap.
pub const LOOP_OVER_OPEN: f64 = 0.9;

/// What to bench.
#[derive(Clone, Debug)]
pub struct GeneratedBench {
    /// Layouts to generate and run.
    pub count: usize,
    /// The kinds, drawn round-robin (empty: every kind).
    pub kinds: Vec<Kind>,
    /// The first layout's seed.
    pub first_seed: u64,
    /// The open-loop planner's budget per layout.
    pub open_loop: Duration,
    /// Print the rows as JSON lines too.
    pub json: bool,
}

/// One generated layout's runs.
#[derive(Clone, Debug, Serialize)]
pub struct GeneratedRun {
    /// The layout's kind.
    pub kind: Kind,
    /// The layout's name (`gen-KIND-SEED`).
    pub scenario: String,
    /// The closed-loop run (its seed is the layout's).
    pub run: LoopRun,
    /// Share of the gap to the reference optimum the planner alone closed open-loop.
    pub open_loop_gap: f64,
}

/// The figures of one kind, or of all (`kind` "total").
#[derive(Clone, Debug, Serialize)]
pub struct KindRow {
    /// The kind, or "total".
    pub kind: String,
    /// The runs behind the row.
    pub runs: Vec<GeneratedRun>,
}

impl KindRow {
    fn median(&self, f: impl Fn(&GeneratedRun) -> f64) -> f64 {
        crate::bench::median(self.runs.iter().map(f).collect()).unwrap_or(f64::NAN)
    }

    fn share(&self, f: impl Fn(&GeneratedRun) -> bool) -> f64 {
        self.runs.iter().filter(|r| f(r)).count() as f64 / self.runs.len().max(1) as f64
    }

    /// Share of runs whose final observed state is valid and closed [`SUCCESS_GAP`] of the gap.
    pub fn success_rate(&self) -> f64 {
        self.share(|r| r.run.valid && r.run.gap >= SUCCESS_GAP)
    }

    /// Share of runs whose loop gap is at least [`LOOP_OVER_OPEN`] of their open-loop gap.
    pub fn keeps_up(&self) -> f64 {
        self.share(|r| r.run.gap >= LOOP_OVER_OPEN * r.open_loop_gap)
    }

    /// The row as printed under [`HEADER`].
    pub fn format(&self) -> String {
        format!(
            "{:<8} {:>5} {:>7.0} % {:>6} {:>7.0} {:>7.0} {:>8.1} {:>8.2} {:>9.0} %",
            self.kind,
            self.runs.len(),
            100.0 * self.success_rate(),
            self.runs.iter().filter(|r| r.run.gap < 0.0).count(),
            self.median(|r| r.run.pushes as f64),
            self.median(|r| r.run.replans as f64),
            self.median(|r| r.run.total_seconds),
            self.median(|r| r.open_loop_gap),
            100.0 * self.keeps_up(),
        )
    }
}

/// The table's header.
pub const HEADER: &str =
    "kind      runs success  worse  pushes replans  wall(s) open.gap loop/open≥0.9";

/// The kind and seed of the `k`-th layout: kinds round-robin, seeds consecutive.
pub fn layout(settings: &GeneratedBench, k: usize) -> Layout {
    let kinds: &[Kind] = if settings.kinds.is_empty() {
        &Kind::ALL
    } else {
        &settings.kinds
    };
    Layout {
        kind: kinds[k % kinds.len()],
        objects: None,
        coverage: None,
        seed: settings.first_seed + k as u64,
    }
}

/// Rows per kind (in the order kinds first appear) and a total row.
pub fn rows(runs: &[GeneratedRun]) -> Vec<KindRow> {
    let mut out: Vec<KindRow> = Vec::new();
    for r in runs {
        let name = r.kind.name().to_string();
        match out.iter_mut().find(|row| row.kind == name) {
            Some(row) => row.runs.push(r.clone()),
            None => out.push(KindRow {
                kind: name,
                runs: vec![r.clone()],
            }),
        }
    }
    out.push(KindRow {
        kind: "total".into(),
        runs: runs.to_vec(),
    });
    out
}

/// Runs the bench on the embedded planner and sim and prints the table (and, with `json`, the
/// rows as JSON lines). A layout that cannot be generated is reported and skipped.
pub async fn bench_generated(
    settings: &GeneratedBench,
    run: &RunSettings,
    report: Option<&std::path::Path>,
) -> anyhow::Result<Vec<KindRow>> {
    let planner = embedded::start_planner(taskspace_server::Limits::default()).await?;
    let sim = embedded::start_sim().await?;
    let security = plan::ClientSecurity::default();
    let mut services = Services {
        planner: plan::connect_with(&planner.url, &security).await?,
        bridge: plan::connect_bridge(&sim.url, &security).await?,
    };
    let bar = indicatif::ProgressBar::new(settings.count as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("bench --generated {bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut runs = Vec::new();
    for k in 0..settings.count {
        let layout = layout(settings, k);
        match one(&mut services, &layout, settings, run, &bar, report).await {
            Ok(r) => {
                bar.suspend(|| eprintln!("{}", line(&r)));
                runs.push(r);
            }
            Err(e) => bar.suspend(|| {
                eprintln!(
                    "{} seed {}: skipped: {e:#}",
                    layout.kind.name(),
                    layout.seed
                )
            }),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let rows = rows(&runs);
    if settings.json {
        for row in &rows {
            println!("{}", serde_json::to_string(row)?);
        }
    }
    println!("{HEADER}");
    for row in &rows {
        println!("{}", row.format());
    }
    Ok(rows)
}

/// One layout: generated with its reference, planned open-loop, then run closed-loop.
async fn one(
    services: &mut Services,
    layout: &Layout,
    settings: &GeneratedBench,
    run: &RunSettings,
    bar: &indicatif::ProgressBar,
    report: Option<&std::path::Path>,
) -> anyhow::Result<GeneratedRun> {
    let what = format!("{} seed {}", layout.kind.name(), layout.seed);
    bar.set_message(format!("{what}: generating"));
    let l = *layout;
    let (s, reference) = tokio::task::spawn_blocking(move || generate::generate(&l)).await??;
    bar.set_message(format!("{what}: open loop"));
    let request = bench::request_of(&s)?;
    let (budget, seed) = (settings.open_loop, layout.seed);
    let open =
        tokio::task::spawn_blocking(move || bench::run_once(&request, true, seed, budget, None))
            .await??;
    bar.set_message(format!("{what}: closed loop"));
    let r = loop_once(services, &s, &reference, layout.seed, run, report).await?;
    Ok(GeneratedRun {
        kind: layout.kind,
        scenario: s.name,
        run: r,
        open_loop_gap: open.final_gap(&reference),
    })
}

/// A line on one finished run.
fn line(r: &GeneratedRun) -> String {
    format!(
        "{}: gap {:.2} ({}, {}), {} pushes, {} replans, {:.1} s; open loop {:.2}",
        r.scenario,
        r.run.gap,
        if r.run.valid { "valid" } else { "invalid" },
        r.run.stop,
        r.run.pushes,
        r.run.replans,
        r.run.total_seconds,
        r.open_loop_gap,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_go_round_robin_over_the_kinds_with_consecutive_seeds() {
        let settings = GeneratedBench {
            count: 10,
            kinds: vec![],
            first_seed: 7,
            open_loop: Duration::from_millis(1),
            json: false,
        };
        let drawn: Vec<Layout> = (0..Kind::ALL.len()).map(|k| layout(&settings, k)).collect();
        for kind in Kind::ALL {
            assert!(drawn.iter().any(|l| l.kind == kind), "{kind:?} drawn");
        }
        assert_eq!(drawn[0].seed, 7);
        assert_eq!(drawn[3].seed, 10);
        let two = GeneratedBench {
            kinds: vec![Kind::Slot, Kind::Dense],
            ..settings
        };
        let kinds: Vec<Kind> = (0..4).map(|k| layout(&two, k).kind).collect();
        assert_eq!(kinds, [Kind::Slot, Kind::Dense, Kind::Slot, Kind::Dense]);
    }
}
