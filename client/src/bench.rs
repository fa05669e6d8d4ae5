//! `taskspace bench`: the paper's Fig. 9 columns on the shipped scenarios — median time to
//! close 50 / 90 / 95 % of the gap to the best known optimum, nodes and pushes, with and
//! without DIRECTGD — and each plan's push efficiency. Runs the core planner in-process on one
//! thread, as the server would for one request.

use crate::scenario::{Reference, Scenario};
use std::sync::Mutex;
use std::time::Duration;
use taskspace_core::{Observer, Plan, Primitive, Problem, Stats, Termination, pose::wrap_angle};
use taskspace_proto::PlanJob;
use taskspace_proto::v1;

/// One improvement seen during a run.
#[derive(Clone, Debug)]
pub struct Sample {
    /// When it was reported.
    pub elapsed: Duration,
    /// Its cost.
    pub cost: f64,
    /// Nodes then.
    pub nodes: usize,
    /// Pushes in the plan.
    pub pushes: usize,
    /// Its push efficiency.
    pub efficiency: f64,
    /// The efficiency a plan to the same final poses could reach at best ([`axis_ceiling`]).
    pub ceiling: f64,
    /// The pushes the axis ceiling needs over the plan's pushes ([`axis_pushes`]): its push
    /// efficiency against that ceiling, in fractions of a push and in whole pushes.
    pub against_axes: [f64; 2],
}

/// What one run produced.
#[derive(Clone, Debug)]
pub struct Run {
    /// Every reported improvement, in order.
    pub samples: Vec<Sample>,
    /// The objective at the start.
    pub initial_cost: f64,
    /// Tree nodes grown per second of the run.
    pub nodes_per_s: f64,
}

impl Run {
    /// The first improvement that closes `fraction` of the gap to `c_opt`.
    pub fn first_closing(&self, reference: &Reference, fraction: f64) -> Option<&Sample> {
        let want = reference.c_init - fraction * (reference.c_init - reference.c_opt);
        self.samples.iter().find(|s| s.cost <= want + 1e-12)
    }

    /// The gap closed by the last plan.
    pub fn final_gap(&self, reference: &Reference) -> f64 {
        let last = self.samples.last().map_or(self.initial_cost, |s| s.cost);
        (reference.c_init - last) / (reference.c_init - reference.c_opt)
    }
}

/// Push efficiency (see docs/benchmarks.md): the straight-line lower bound on the pushes that
/// reach the plan's own final poses — per object, the larger of distance over its model's
/// largest translation and net turn over its largest turn — summed, over the plan's pushes.
pub fn push_efficiency(problem: &Problem, plan: &Plan) -> f64 {
    if plan.is_empty() {
        return 1.0;
    }
    straight_line_bound(problem, plan) / plan.len() as f64
}

/// Σ over objects of the straight-line pushes from the start to `plan`'s final pose.
fn straight_line_bound(problem: &Problem, plan: &Plan) -> f64 {
    problem
        .start
        .poses
        .iter()
        .zip(&plan.end)
        .zip(&problem.models)
        .map(|((a, b), m)| m.straight_line_pushes(a, b))
        .sum()
}

/// The push efficiency of a plan to `plan`'s final poses that moved every object along its own
/// axes without waste: the straight-line bound of [`push_efficiency`] over the *axis bound* —
/// per object, its way in its start frame as |dx| over its push±x and |dy| over its push±y,
/// plus its net turn over its rot± (none for a disk, whose turn nothing measures). A diagonal
/// way costs up to √2 times the straight line when pushed along axes, so this estimates what the
/// primitives allow for the arrangement the plan reached. An estimate, not a strict bound: rot±
/// also translate, and a turn on the way changes which axes point where.
pub fn axis_ceiling(problem: &Problem, plan: &Plan) -> f64 {
    let (axes, _) = axis_pushes(problem, plan);
    if axes <= 0.0 {
        1.0
    } else {
        (straight_line_bound(problem, plan) / axes).min(1.0)
    }
}

/// The axis bound of [`axis_ceiling`] — the pushes that reach `plan`'s final poses moving
/// every object along its own start axes and turning it in place — in fractions of a push, and
/// in whole pushes (each object's way along x, along y and its turn each rounded up, as a plan
/// pushes a whole primitive or a part of one).
pub fn axis_pushes(problem: &Problem, plan: &Plan) -> (f64, f64) {
    let (mut axes, mut whole) = (0.0, 0.0);
    for (i, (a, b)) in problem.start.poses.iter().zip(&plan.end).enumerate() {
        let m = &problem.models[i];
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let (c, s) = (a.theta.cos(), a.theta.sin());
        let mean = |p: Primitive| m.primitive(p).mean;
        let mut parts = [
            (c * dx + s * dy).abs() / mean(Primitive::PushPosX).dx.abs().max(1e-12),
            (c * dy - s * dx).abs() / mean(Primitive::PushPosY).dy.abs().max(1e-12),
            0.0,
        ];
        if !problem.scene.objects[i].shape.is_rotationally_symmetric() {
            parts[2] = wrap_angle(b.theta - a.theta).abs()
                / mean(Primitive::RotPos).dtheta.abs().max(1e-12);
        }
        axes += parts.iter().sum::<f64>();
        // A way shorter than a hundredth of a push is where the plan left the object, not a
        // push it needs.
        whole += parts
            .iter()
            .map(|p| (p - 0.01).max(0.0).ceil())
            .sum::<f64>();
    }
    (axes, whole)
}

/// [`axis_pushes`] over the plan's pushes, each reading (1 for an empty plan).
fn against_axes(problem: &Problem, plan: &Plan) -> [f64; 2] {
    if plan.is_empty() {
        return [1.0; 2];
    }
    let (axes, whole) = axis_pushes(problem, plan);
    let n = plan.len() as f64;
    [axes / n, whole / n]
}

struct Recorder<'a> {
    problem: &'a Problem,
    samples: Mutex<Vec<Sample>>,
}

impl Observer for Recorder<'_> {
    fn improved(&self, plan: &Plan, stats: &Stats) {
        let s = Sample {
            elapsed: stats.elapsed,
            cost: plan.cost,
            nodes: stats.nodes,
            pushes: plan.len(),
            efficiency: push_efficiency(self.problem, plan),
            ceiling: axis_ceiling(self.problem, plan),
            against_axes: against_axes(self.problem, plan),
        };
        self.samples
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(s);
    }

    fn progress(&self, _: &Stats) {}
}

/// Runs the planner once on `request` for `budget` (or until `target` cost), with or without GD.
pub fn run_once(
    request: &v1::PlanRequest,
    gd: bool,
    seed: u64,
    budget: Duration,
    target: Option<f64>,
) -> anyhow::Result<Run> {
    let job = PlanJob::try_from(request)?;
    let mut options = job.options;
    options.gradient_descent = gd;
    options.workers = 1;
    let mut termination = Termination::Deadline(std::time::Instant::now() + budget);
    if let Some(t) = target {
        termination = termination.or(Termination::TargetCost(t));
    }
    let recorder = Recorder {
        problem: &job.problem,
        samples: Mutex::new(Vec::new()),
    };
    let outcome =
        taskspace_core::plan_parallel(&job.problem, &options, &termination, seed, &recorder);
    Ok(Run {
        samples: recorder.samples.into_inner().unwrap_or_default(),
        initial_cost: outcome.initial_cost,
        nodes_per_s: outcome.nodes as f64 / outcome.elapsed.as_secs_f64().max(1e-9),
    })
}

/// The plan request of a scenario with its reference models.
pub fn request_of(s: &Scenario) -> anyhow::Result<v1::PlanRequest> {
    Ok(s.plan_request(s.reference_models()?, None, None))
}

/// The median of `v`, `None` when it is empty.
pub(crate) fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

/// One row of the benchmark table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    /// The scenario benched.
    pub scenario: String,
    /// Whether DIRECTGD was on.
    pub gd: bool,
    /// Runs (seeds) behind the row.
    pub seeds: usize,
    /// Median ms to close 50 / 90 / 95 % (None when fewer than half the seeds got there).
    pub ms_to: [Option<f64>; 3],
    /// How many seeds reached each level.
    pub reached: [usize; 3],
    /// Median nodes and pushes at 90 %.
    pub nodes_90: Option<f64>,
    /// Median pushes of the first plan past 90 % of the gap.
    pub pushes_90: Option<f64>,
    /// Median push efficiency of the plan at 95 % (else the final plan).
    pub efficiency: Option<f64>,
    /// Median [`axis_ceiling`] of the same plans.
    pub ceiling: Option<f64>,
    /// Median push efficiency of the final plans (the plans `taskspace plan` returns).
    pub final_efficiency: Option<f64>,
    /// The lowest push efficiency of the final plans.
    pub min_efficiency: Option<f64>,
    /// Median pushes and gap closed of the final plan.
    pub final_pushes: Option<f64>,
    /// Median share of the gap the final plans closed.
    pub final_gap: Option<f64>,
    /// Median and lowest push efficiency of the final plans against the axis ceiling (the
    /// pushes it needs over the plan's), and the median in whole pushes ([`axis_pushes`]).
    pub against_axes: [Option<f64>; 3],
    /// Median tree nodes grown per second (without DIRECTGD: the rate of the RRT's own step).
    pub nodes_per_s: Option<f64>,
}

/// Runs `seeds` seeds of one scenario and summarises.
pub fn bench_scenario(
    s: &Scenario,
    reference: &Reference,
    gd: bool,
    seeds: u64,
    budget: Duration,
) -> anyhow::Result<Row> {
    let request = request_of(s)?;
    let mut runs = Vec::new();
    for seed in 0..seeds {
        runs.push(run_once(&request, gd, seed, budget, None)?);
    }
    let levels = [0.5, 0.9, 0.95];
    let mut ms_to = [None; 3];
    let mut reached = [0; 3];
    for (k, &f) in levels.iter().enumerate() {
        let hits: Vec<f64> = runs
            .iter()
            .filter_map(|r| r.first_closing(reference, f))
            .map(|x| x.elapsed.as_secs_f64() * 1e3)
            .collect();
        reached[k] = hits.len();
        if hits.len() * 2 > runs.len() {
            // Unreached seeds count as slower than any reached one.
            let mut all = hits;
            all.resize(runs.len(), f64::INFINITY);
            ms_to[k] = median(all);
        }
    }
    let at90: Vec<&Sample> = runs
        .iter()
        .filter_map(|r| r.first_closing(reference, 0.9))
        .collect();
    let judged: Vec<&Sample> = runs
        .iter()
        .filter_map(|r| r.first_closing(reference, 0.95).or(r.samples.last()))
        .collect();
    let finals: Vec<&Sample> = runs.iter().filter_map(|r| r.samples.last()).collect();
    Ok(Row {
        scenario: s.name.clone(),
        gd,
        seeds: runs.len(),
        ms_to,
        reached,
        nodes_90: median(at90.iter().map(|x| x.nodes as f64).collect()),
        pushes_90: median(at90.iter().map(|x| x.pushes as f64).collect()),
        efficiency: median(judged.iter().map(|x| x.efficiency).collect()),
        ceiling: median(judged.iter().map(|x| x.ceiling).collect()),
        final_efficiency: median(finals.iter().map(|x| x.efficiency).collect()),
        min_efficiency: finals.iter().map(|x| x.efficiency).reduce(f64::min),
        final_pushes: median(finals.iter().map(|x| x.pushes as f64).collect()),
        final_gap: median(runs.iter().map(|r| r.final_gap(reference)).collect()),
        against_axes: [
            median(finals.iter().map(|x| x.against_axes[0]).collect()),
            finals.iter().map(|x| x.against_axes[0]).reduce(f64::min),
            median(finals.iter().map(|x| x.against_axes[1]).collect()),
        ],
        nodes_per_s: median(runs.iter().map(|r| r.nodes_per_s).collect()),
    })
}

/// The table as text.
pub fn format_rows(rows: &[Row]) -> String {
    let f = |v: Option<f64>, d: usize| {
        v.filter(|x| x.is_finite())
            .map_or("-".to_string(), |x| format!("{x:.d$}"))
    };
    let mut out = format!(
        "{:<9} {:>3} {:>5} {:>9} {:>9} {:>9} {:>8} {:>7} {:>6} {:>6} {:>7} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>8}\n",
        "scenario",
        "gd",
        "seeds",
        "ms→50%",
        "ms→90%",
        "ms→95%",
        "nodes90",
        "push90",
        "eff",
        "ceil",
        "pushes",
        "eff.f",
        "min.f",
        "gap",
        "ax",
        "min.ax",
        "ax.w",
        "knodes/s"
    );
    for r in rows {
        out += &format!(
            "{:<9} {:>3} {:>5} {:>9} {:>9} {:>9} {:>8} {:>7} {:>6} {:>6} {:>7} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>8}\n",
            r.scenario,
            if r.gd { "on" } else { "off" },
            r.seeds,
            f(r.ms_to[0], 1),
            f(r.ms_to[1], 1),
            f(r.ms_to[2], 1),
            f(r.nodes_90, 0),
            f(r.pushes_90, 0),
            f(r.efficiency, 2),
            f(r.ceiling, 2),
            f(r.final_pushes, 0),
            f(r.final_efficiency, 2),
            f(r.min_efficiency, 2),
            f(r.final_gap, 3),
            f(r.against_axes[0], 2),
            f(r.against_axes[1], 2),
            f(r.against_axes[2], 2),
            f(r.nodes_per_s.map(|n| n / 1e3), 1),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tset6() -> Problem {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/tset6.json");
        let s = Scenario::load(&path).unwrap();
        PlanJob::try_from(&request_of(&s).unwrap()).unwrap().problem
    }

    /// The index of tset6's first plate.
    fn first_plate(p: &Problem) -> usize {
        p.scene
            .objects
            .iter()
            .position(|o| o.class == "plate")
            .expect("tset6 has plates")
    }

    /// A plan that moves object `i` by `way` in its own start frame, and nothing else.
    fn moved(p: &Problem, i: usize, way: [f64; 2]) -> Plan {
        let mut end = p.start.poses.clone();
        let a = end[i];
        let (c, s) = (a.theta.cos(), a.theta.sin());
        end[i].x += c * way[0] - s * way[1];
        end[i].y += s * way[0] + c * way[1];
        let cost = p.objective.cost(&end);
        Plan {
            steps: Vec::new(),
            end,
            cost,
        }
    }

    #[test]
    fn a_way_along_an_axis_can_be_pushed_straight_and_a_diagonal_cannot() {
        let p = tset6();
        let plate = first_plate(&p);
        let along = axis_ceiling(&p, &moved(&p, plate, [0.09, 0.0]));
        assert!((along - 1.0).abs() < 1e-9, "{along}");
        // 45° in the plate's frame: its push±x (4.5 cm) and push±y (4.05 cm) each cover 1/√2
        // of the way.
        let d = 0.09;
        let diagonal = axis_ceiling(&p, &moved(&p, plate, [d / 2f64.sqrt(), d / 2f64.sqrt()]));
        let push = p.models[plate].max_translation();
        let want = (d / push) / (d / 2f64.sqrt() / 0.045 + d / 2f64.sqrt() / 0.0405);
        assert!((diagonal - want).abs() < 1e-3, "{diagonal} vs {want}");
        assert!(diagonal < 0.7);
    }

    #[test]
    fn the_axis_bound_in_whole_pushes_rounds_each_axis_up() {
        let p = tset6();
        let plate = first_plate(&p);
        // Two whole pushes of 4.5 cm along x: two either way.
        let (axes, whole) = axis_pushes(&p, &moved(&p, plate, [0.09, 0.0]));
        assert!((axes - 2.0).abs() < 1e-9 && whole == 2.0, "{axes} {whole}");
        // 10 cm along x and 2 cm along y: 2.22 + 0.49 pushes, but 3 + 1 pushes of a plan.
        let (axes, whole) = axis_pushes(&p, &moved(&p, plate, [0.10, 0.02]));
        let want = 0.10 / 0.045 + 0.02 / 0.0405;
        assert!((axes - want).abs() < 1e-9, "{axes} vs {want}");
        assert_eq!(whole, 4.0);
    }
}
