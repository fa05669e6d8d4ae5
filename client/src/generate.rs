//! `taskspace generate`: seeded table-setting layouts nobody tuned on — N objects of the shipped
//! scenarios' classes (plates and platters, with their shapes, physics and reference models,
//! as in tset6), two plates to a platter, on a 3 : 2 table sized so that the footprints cover
//! a given share of it, at valid starts only (on the table, 2 cm from its edges and apart). The objective is
//! tset6's: plates spread apart, platters drawn to the centre and squared.
//!
//! Each layout comes with its reference for `taskspace bench`: the start's cost and the best
//! minimum that long basin hopping finds (an estimate of the optimum, not a proof).

use crate::scenario::{ObjectSpec, Pose, Reference, Scenario, Table};
use anyhow::{Context, bail};
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;
use std::path::Path;
use taskspace_core::planner::direct_gd::{DescentSettings, descend};
use taskspace_core::planner::restart::hop;

/// The scenario the classes, models and objective are taken from.
const TEMPLATE: &str = include_str!("../../scenarios/tset6.json");

/// Least gap between two objects, and between an object and the table's edge, at the start (m).
const START_GAP: f64 = 0.02;

/// Poses drawn per object before the layout is given up as too crowded.
const TRIES_PER_OBJECT: usize = 20_000;

/// Basin-hopping restarts per object for the reference optimum.
const HOPS_PER_OBJECT: usize = 60;

/// What to generate.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    /// Movable objects, at least 3 (two plates and a platter).
    pub objects: usize,
    /// Share of the table the footprints cover, in (0, 0.5].
    pub coverage: f64,
    /// Seed of the poses.
    pub seed: u64,
}

/// Generates `layout`, writes the scenario to `out` and adds (or replaces) its entry in the
/// reference file `reference`; prints a line on what it wrote.
pub fn write(layout: &Layout, out: &Path, reference: &Path) -> anyhow::Result<()> {
    let (scenario, r) = generate(layout)?;
    let text = serde_json::to_string_pretty(&scenario)?;
    std::fs::write(out, text + "\n").with_context(|| format!("writing {}", out.display()))?;
    let mut refs: serde_json::Map<String, serde_json::Value> =
        match std::fs::read_to_string(reference) {
            Ok(text) => serde_json::from_str(&text)
                .with_context(|| format!("reading {}", reference.display()))?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Default::default(),
            Err(e) => return Err(e).with_context(|| format!("reading {}", reference.display())),
        };
    refs.insert(
        scenario.name.clone(),
        serde_json::json!({"c_init": r.c_init, "c_opt": r.c_opt, "dof": 3 * layout.objects}),
    );
    let text = serde_json::to_string_pretty(&refs)?;
    std::fs::write(reference, text + "\n")
        .with_context(|| format!("writing {}", reference.display()))?;
    println!(
        "{}: {} objects on a {:.3} x {:.3} m table; cost {:.4}, best minimum found {:.4}; wrote {} and {}",
        scenario.name,
        layout.objects,
        scenario.table.x_max - scenario.table.x_min,
        scenario.table.y_max - scenario.table.y_min,
        r.c_init,
        r.c_opt,
        out.display(),
        reference.display()
    );
    Ok(())
}

/// A seeded layout and its reference.
pub fn generate(layout: &Layout) -> anyhow::Result<(Scenario, Reference)> {
    if layout.objects < 3 {
        bail!(
            "--objects must be at least 3 (two plates and a platter), got {}",
            layout.objects
        );
    }
    if !(layout.coverage > 0.0 && layout.coverage <= 0.5) {
        bail!("--coverage must be in (0, 0.5], got {}", layout.coverage);
    }
    let template = Scenario::from_json(TEMPLATE, "the tset6 template")?;
    let plate = of_class(&template, "plate")?;
    let platter = of_class(&template, "platter")?;
    let platters = (layout.objects / 3).max(1);
    let mut objects: Vec<ObjectSpec> = (0..layout.objects)
        .map(|k| {
            let (o, n) = if k < platters {
                (&platter, k + 1)
            } else {
                (&plate, k + 1 - platters)
            };
            ObjectSpec {
                id: format!("{}-{n}", o.class),
                ..o.clone()
            }
        })
        .collect();
    let area: f64 = objects.iter().map(footprint_area).sum::<f64>() / layout.coverage;
    let (w, h) = ((area * 1.5).sqrt(), (area / 1.5).sqrt());
    let table = Table {
        x_min: 0.0,
        x_max: round_mm(w),
        y_min: 0.0,
        y_max: round_mm(h),
    };
    place(&mut objects, &template, layout, &table)?;
    let name = format!(
        "gen-{}-{:02}-{}",
        layout.objects,
        (layout.coverage * 100.0).round(),
        layout.seed
    );
    let scenario = Scenario {
        name: name.clone(),
        summary: format!(
            "Generated: {} plates and {platters} platters covering {:.0} % of the table (seed {}).",
            layout.objects - platters,
            layout.coverage * 100.0,
            layout.seed
        ),
        table,
        objects,
        paper: None,
        ..template
    };
    let reference = reference_of(&scenario)?;
    Ok((scenario, reference))
}

/// The first object of `class` in the template.
fn of_class(template: &Scenario, class: &str) -> anyhow::Result<ObjectSpec> {
    template
        .objects
        .iter()
        .find(|o| o.class == class)
        .cloned()
        .with_context(|| format!("the template has no {class}"))
}

/// The footprint's area (m²).
fn footprint_area(o: &ObjectSpec) -> f64 {
    match &o.shape {
        crate::scenario::Shape::Disk { radius } => PI * radius * radius,
        crate::scenario::Shape::Box { length, width } => length * width,
        crate::scenario::Shape::Polygon { .. } => 0.0,
    }
}

fn round_mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// Draws each object's pose uniformly on the table, largest first, until its footprint lies on
/// the table and at least [`START_GAP`] from the edges and from every object already placed
/// (exact footprints, checked by the planner's own constraints; objects not yet placed wait
/// far off the table).
fn place(
    objects: &mut [ObjectSpec],
    template: &Scenario,
    layout: &Layout,
    table: &Table,
) -> anyhow::Result<()> {
    for (k, o) in objects.iter_mut().enumerate() {
        o.pose = Pose {
            x: 1e3 + 10.0 * k as f64,
            y: 1e3,
            theta: 0.0,
        };
    }
    let parked = Scenario {
        table: *table,
        objects: objects.to_vec(),
        ..template.clone()
    };
    let job = taskspace_proto::PlanJob::try_from(&crate::bench::request_of(&parked)?)?;
    let constraints = &job.problem.constraints;
    let mut poses = job.problem.start.poses.clone();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(layout.seed);
    for (i, o) in objects.iter_mut().enumerate() {
        let fits = |p: &taskspace_core::Pose, poses: &[taskspace_core::Pose]| {
            let [x0, x1, y0, y1] = constraints.shape(i).aabb(p);
            x0 >= table.x_min + START_GAP
                && x1 <= table.x_max - START_GAP
                && y0 >= table.y_min + START_GAP
                && y1 <= table.y_max - START_GAP
                && constraints.penetrations(i, p, poses, START_GAP).is_empty()
        };
        let pose = (0..TRIES_PER_OBJECT).find_map(|_| {
            let p = taskspace_core::Pose::new(
                rng.random_range(table.x_min..table.x_max),
                rng.random_range(table.y_min..table.y_max),
                rng.random_range(-PI..PI),
            );
            fits(&p, &poses).then_some(p)
        });
        let Some(p) = pose else {
            bail!(
                "no valid start for {} after {TRIES_PER_OBJECT} tries: lower --coverage",
                o.id
            );
        };
        // Rounded to what the file keeps, and checked again as rounded.
        let r =
            taskspace_core::Pose::new(round_mm(p.x), round_mm(p.y), (p.theta * 1e4).round() / 1e4);
        let r = if fits(&r, &poses) { r } else { p };
        poses[i] = r;
        o.pose = Pose {
            x: r.x,
            y: r.y,
            theta: r.theta,
        };
    }
    Ok(())
}

/// The start's cost and the cheapest minimum of DIRECTGD from the start followed by basin
/// hopping (seeded, [`HOPS_PER_OBJECT`] restarts per object), with no clearance beyond
/// DIRECTGD's own margin.
fn reference_of(s: &Scenario) -> anyhow::Result<Reference> {
    let request = crate::bench::request_of(s)?;
    let job = taskspace_proto::PlanJob::try_from(&request)?;
    let problem = &job.problem;
    let c_init = problem.objective.cost(&problem.start.poses);
    let settings = DescentSettings::default();
    let start = descend(problem, &problem.start.poses, &settings, &|| false);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let hops = HOPS_PER_OBJECT * problem.objects();
    let c_opt = hop(problem, start, hops, &settings, &mut rng, &|| false)
        .iter()
        .map(|m| m.0)
        .fold(f64::INFINITY, f64::min);
    Ok(Reference { c_init, c_opt })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start_of(s: &Scenario) -> (taskspace_core::Problem, f64) {
        let request = crate::bench::request_of(s).unwrap();
        let job = taskspace_proto::PlanJob::try_from(&request).unwrap();
        let area = s.objects.iter().map(footprint_area).sum::<f64>();
        let t = &s.table;
        (
            job.problem,
            area / ((t.x_max - t.x_min) * (t.y_max - t.y_min)),
        )
    }

    #[test]
    fn layouts_are_valid_seeded_and_as_crowded_as_asked() {
        let layout = Layout {
            objects: 6,
            coverage: 0.35,
            seed: 4,
        };
        let (s, r) = generate(&layout).unwrap();
        assert_eq!(s.objects.len(), 6);
        assert_eq!(s.objects.iter().filter(|o| o.class == "platter").count(), 2);
        let (problem, covered) = start_of(&s);
        assert!(
            problem.constraints.is_valid(&problem.start.poses),
            "a valid start"
        );
        assert!((covered - 0.35).abs() < 0.01, "covers {covered:.3}");
        assert!(r.c_opt < r.c_init, "the reference improves on the start");
        let (again, _) = generate(&layout).unwrap();
        assert_eq!(
            serde_json::to_string(&again).unwrap(),
            serde_json::to_string(&s).unwrap(),
            "the same seed, the same layout"
        );
        let (other, _) = generate(&Layout { seed: 5, ..layout }).unwrap();
        assert_ne!(other.objects[0].pose, s.objects[0].pose);
    }

    #[test]
    fn impossible_layouts_are_refused() {
        let few = Layout {
            objects: 2,
            coverage: 0.2,
            seed: 0,
        };
        assert!(
            generate(&few)
                .unwrap_err()
                .to_string()
                .contains("--objects")
        );
        let full = Layout {
            objects: 6,
            coverage: 0.9,
            seed: 0,
        };
        assert!(
            generate(&full)
                .unwrap_err()
                .to_string()
                .contains("--coverage")
        );
    }
}
