//! Prints what DIRECTGD and RRT-CONNECT reach from a scenario's start (a diagnostic).
use std::path::Path;
use taskspace_client::{bench, scenario::Scenario};
use taskspace_core::planner::direct_gd::{DescentSettings, descend};
use taskspace_proto::PlanJob;

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("scenarios/tset6.json".into());
    let s = Scenario::load(Path::new(&path))?;
    let job = PlanJob::try_from(&bench::request_of(&s)?)?;
    let p = &job.problem;
    let t = std::time::Instant::now();
    let target = descend(p, &p.start.poses, &DescentSettings::default());
    println!(
        "start cost {:.4} gd cost {:.4} in {:?}",
        p.objective.cost(&p.start.poses),
        p.objective.cost(&target),
        t.elapsed()
    );
    for (o, (a, b)) in p
        .scene
        .objects
        .iter()
        .zip(p.start.poses.iter().zip(&target))
    {
        println!(
            "  {:<10} ({:.3},{:.3},{:.2}) -> ({:.3},{:.3},{:.2})",
            o.id, a.x, a.y, a.theta, b.x, b.y, b.theta
        );
    }
    let opts = taskspace_core::Options::default();
    let term = taskspace_core::Termination::Deadline(
        std::time::Instant::now() + std::time::Duration::from_millis(300),
    );
    let out = taskspace_core::plan_parallel(p, &opts, &term, 0, &taskspace_core::Silent);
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
        let e = out.plan.end[i];
        println!(
            "  {:<10} pushes {:>3} end ({:.3},{:.3},{:.2}) gd-target dist {:.3}",
            o.id,
            n,
            e.x,
            e.y,
            e.theta,
            e.distance(&target[i])
        );
    }
    Ok(())
}

#[allow(dead_code)]
fn unused() {}
