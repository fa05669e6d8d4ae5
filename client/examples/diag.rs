//! Prints what DIRECTGD reaches from a scenario's start, then every improvement of one planning
//! run (time, cost, gap closed, pushes, efficiency) and the final plan per object (a
//! diagnostic).
use std::path::Path;
use std::sync::Mutex;
use std::time::Duration;
use taskspace_client::{bench, scenario::Scenario};
use taskspace_core::planner::direct_gd::{DescentSettings, descend};
use taskspace_core::{Observer, Plan, Problem, Stats};
use taskspace_proto::PlanJob;

struct Print<'a> {
    problem: &'a Problem,
    c_init: f64,
    c_opt: f64,
    lines: Mutex<Vec<String>>,
}

impl Observer for Print<'_> {
    fn improved(&self, plan: &Plan, stats: &Stats) {
        let gap = (self.c_init - plan.cost) / (self.c_init - self.c_opt);
        self.lines.lock().unwrap().push(format!(
            "  {:>8.1} ms cost {:.4} gap {:.3} pushes {:>3} eff {:.2} nodes {}",
            stats.elapsed.as_secs_f64() * 1e3,
            plan.cost,
            gap,
            plan.len(),
            bench::push_efficiency(self.problem, plan),
            stats.nodes
        ));
    }
    fn progress(&self, _: &Stats) {}
}

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("scenarios/tset6.json".into());
    let budget: u64 = std::env::args()
        .nth(2)
        .map_or(300, |s| s.parse().unwrap_or(300));
    let seed: u64 = std::env::args()
        .nth(3)
        .map_or(0, |s| s.parse().unwrap_or(0));
    let s = Scenario::load(Path::new(&path))?;
    let refs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("scenarios/reference.json")?)?;
    let c_opt = refs[&s.name]["c_opt"].as_f64().unwrap_or(0.0);
    let job = PlanJob::try_from(&bench::request_of(&s)?)?;
    let p = &job.problem;
    let c_init = p.objective.cost(&p.start.poses);
    let t = std::time::Instant::now();
    let target = descend(p, &p.start.poses, &DescentSettings::default(), &|| false);
    println!(
        "start cost {:.4} c_opt {:.4} gd cost {:.4} (gap {:.3}) in {:?}",
        c_init,
        c_opt,
        p.objective.cost(&target),
        (c_init - p.objective.cost(&target)) / (c_init - c_opt),
        t.elapsed()
    );
    let opts = taskspace_core::Options {
        improve_interval: Duration::ZERO,
        ..job.options.clone()
    };
    let term = taskspace_core::Termination::Deadline(
        std::time::Instant::now() + Duration::from_millis(budget),
    );
    let obs = Print {
        problem: p,
        c_init,
        c_opt,
        lines: Mutex::new(Vec::new()),
    };
    let out = taskspace_core::plan_parallel(p, &opts, &term, seed, &obs);
    for l in obs.lines.lock().unwrap().iter() {
        println!("{l}");
    }
    println!(
        "plan: {} pushes cost {:.4} nodes {} eff {:.2}",
        out.plan.len(),
        out.plan.cost,
        out.nodes,
        bench::push_efficiency(p, &out.plan)
    );
    for (i, o) in p.scene.objects.iter().enumerate() {
        let n = out
            .plan
            .steps
            .iter()
            .filter(|s| s.action.object == i)
            .count();
        let (a, e) = (p.start.poses[i], out.plan.end[i]);
        println!(
            "  {:<10} pushes {:>3} ({:.3},{:.3},{:.2}) -> ({:.3},{:.3},{:.2}) moved {:.3}",
            o.id,
            n,
            a.x,
            a.y,
            a.theta,
            e.x,
            e.y,
            e.theta,
            a.distance(&e)
        );
    }
    Ok(())
}
