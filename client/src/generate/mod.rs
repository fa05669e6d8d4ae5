//! `taskspace generate`: seeded layouts nobody tuned on, of several [`Kind`]s — table settings
//! (plates and platters as in tset6), a box behind a slotted wall, a box in a U of walls (or in
//! a U inside a U), mixed clutter among fixed obstacles, dense same-class boxes, a start
//! clustered in one part of the table, and a small tight table. Objects take the shipped
//! scenarios' classes, with their shapes, physics and reference models; every start is valid
//! (on the table, 2 cm from its edges, from fixed obstacles and from each other, or 1 cm for
//! the dense kind).
//!
//! Each layout comes with its reference for `taskspace bench`: the start's cost and the best
//! minimum that long basin hopping finds (an estimate of the optimum, not a proof).

mod kinds;
mod place;
mod walls;

use crate::scenario::{
    GaussianSpec, ObjectSpec, ObjectiveSpec, PhysicsSpec, PointSpec, Pose, Reference, Scenario,
    Shape, Table, TermSpec,
};
use anyhow::{Context, bail};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;
use taskspace_core::planner::restart::cheapest_minimum;

/// The scenarios whose classes, shapes, physics and reference models the layouts use.
const TEMPLATES: [(&str, &str); 4] = [
    ("tset6", include_str!("../../../scenarios/tset6.json")),
    ("clean", include_str!("../../../scenarios/clean.json")),
    ("clean30", include_str!("../../../scenarios/clean30.json")),
    ("obst", include_str!("../../../scenarios/obst.json")),
];

/// Least gap between two objects, between an object and a fixed obstacle, and between an
/// object and the table's edge, at the start (m).
const START_GAP: f64 = 0.02;

/// Basin-hopping restarts per object for the reference optimum.
const HOPS_PER_OBJECT: usize = 60;

/// The primitives every movable class needs a model of.
const PRIMITIVES: [&str; 6] = ["push+x", "push-x", "push+y", "push-y", "rot+", "rot-"];

/// The kind of layout to generate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// Plates and platters on a 3 : 2 table, tset6's objective.
    Setting,
    /// One box behind a wall of fixed obstacles with a slot a little wider than the box, to be
    /// pushed to a point beyond the wall and squared.
    Slot,
    /// One box inside a U of fixed walls whose mouth faces away from the target.
    Trap,
    /// One box inside a U inside a second U facing the other way.
    Maze,
    /// Boxes and disks of several classes among fixed clutter, gathered and squared.
    Clutter,
    /// Boxes of one class at high coverage, gathered and squared.
    Dense,
    /// A start clustered in one half or corner; plates spread, boxes drawn to a point and
    /// squared.
    Cluster,
    /// Plates and platters on a small, tight table.
    Small,
}

impl Kind {
    /// Every kind, in the order `bench --generated` draws them.
    pub const ALL: [Kind; 8] = [
        Kind::Setting,
        Kind::Slot,
        Kind::Trap,
        Kind::Maze,
        Kind::Clutter,
        Kind::Dense,
        Kind::Cluster,
        Kind::Small,
    ];

    /// The kind's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Setting => "setting",
            Kind::Slot => "slot",
            Kind::Trap => "trap",
            Kind::Maze => "maze",
            Kind::Clutter => "clutter",
            Kind::Dense => "dense",
            Kind::Cluster => "cluster",
            Kind::Small => "small",
        }
    }
}

/// What to generate.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    /// The kind of layout.
    pub kind: Kind,
    /// Movable objects; `None`: the kind draws its own count from the seed.
    pub objects: Option<usize>,
    /// Share of the table the movable footprints cover; `None`: the kind draws it.
    pub coverage: Option<f64>,
    /// Seed of the layout.
    pub seed: u64,
}

/// A layout being built: the table, the movable objects (placed by [`place::place`]), the
/// fixed obstacles, the objective and the models of the classes used.
struct Draft {
    name: String,
    summary: String,
    table: Table,
    movable: Vec<ObjectSpec>,
    fixed: Vec<ObjectSpec>,
    objective: Vec<TermSpec>,
    models: BTreeMap<String, BTreeMap<String, GaussianSpec>>,
}

impl Draft {
    /// An empty draft; the kind sizes its table.
    fn new() -> Draft {
        Draft {
            name: String::new(),
            summary: String::new(),
            table: Table {
                x_min: 0.0,
                x_max: 0.0,
                y_min: 0.0,
                y_max: 0.0,
            },
            movable: Vec::new(),
            fixed: Vec::new(),
            objective: Vec::new(),
            models: BTreeMap::new(),
        }
    }

    /// Adds `n` movable objects of `class` (ids `CLASS-1`, … after those already there) and
    /// the class's reference models.
    fn add(&mut self, class: &str, n: usize) -> anyhow::Result<()> {
        let (o, models) = template_class(class)?;
        let had = self.movable.iter().filter(|m| m.class == class).count();
        for k in 0..n {
            self.movable.push(ObjectSpec {
                id: format!("{class}-{}", had + k + 1),
                ..o.clone()
            });
        }
        self.models.insert(class.to_string(), models);
        Ok(())
    }

    /// The scenario: the fixed obstacles first, then the movable objects in their order (so
    /// that movable object `i` is the planner's object `i`).
    fn scenario(&self) -> Scenario {
        Scenario {
            format: "tabletop-scenario/1".into(),
            name: self.name.clone(),
            summary: self.summary.clone(),
            table: self.table,
            objects: self.fixed.iter().chain(&self.movable).cloned().collect(),
            objective: ObjectiveSpec {
                terms: self.objective.clone(),
            },
            reference_models: self.models.clone(),
            paper: None,
        }
    }
}

/// Generates `layout`, writes the scenario to `out` and adds (or replaces) its entry in the
/// reference file `reference`; prints a line on what it wrote.
pub fn write(layout: &Layout, out: &Path, reference: &Path) -> anyhow::Result<()> {
    let (scenario, r) = generate(layout)?;
    let text = serde_json::to_string_pretty(&scenario)?;
    std::fs::write(out, text + "\n").with_context(|| format!("writing {}", out.display()))?;
    let mut refs: serde_json::Map<String, serde_json::Value> =
        match std::fs::read_to_string(reference) {
            Ok(text) => serde_json::from_str(crate::output::strip_bom(&text))
                .with_context(|| format!("reading {}", reference.display()))?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Default::default(),
            Err(e) => return Err(e).with_context(|| format!("reading {}", reference.display())),
        };
    let movable = scenario.objects.iter().filter(|o| o.movable).count();
    refs.insert(
        scenario.name.clone(),
        serde_json::json!({"c_init": r.c_init, "c_opt": r.c_opt, "dof": 3 * movable}),
    );
    let text = serde_json::to_string_pretty(&refs)?;
    std::fs::write(reference, text + "\n")
        .with_context(|| format!("writing {}", reference.display()))?;
    println!(
        "{}: {movable} objects and {} fixed on a {:.3} x {:.3} m table; cost {:.4}, best minimum found {:.4}; wrote {} and {}",
        scenario.name,
        scenario.objects.len() - movable,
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
    let scenario = layout_of(layout)?;
    let reference = reference_of(&scenario)?;
    Ok((scenario, reference))
}

/// A seeded layout, without its reference. Poses are drawn from ChaCha8 seeded with the seed;
/// the kind's own choices (counts, sizes, where the walls go) from another stream of it.
pub fn layout_of(layout: &Layout) -> anyhow::Result<Scenario> {
    let mut poses = ChaCha8Rng::seed_from_u64(layout.seed);
    let mut choices = ChaCha8Rng::seed_from_u64(layout.seed);
    choices.set_stream(1);
    let draft = match layout.kind {
        Kind::Setting => kinds::setting(layout, &mut choices, &mut poses)?,
        Kind::Small => kinds::small(layout, &mut choices, &mut poses)?,
        Kind::Clutter => kinds::clutter(layout, &mut choices, &mut poses)?,
        Kind::Dense => kinds::dense(layout, &mut choices, &mut poses)?,
        Kind::Cluster => kinds::cluster(layout, &mut choices, &mut poses)?,
        Kind::Slot => walls::slot(layout, &mut choices, &mut poses)?,
        Kind::Trap => walls::trap(layout, false, &mut choices, &mut poses)?,
        Kind::Maze => walls::trap(layout, true, &mut choices, &mut poses)?,
    };
    for o in &draft.movable {
        let models = draft.models.get(&o.class);
        if let Some(p) = PRIMITIVES
            .iter()
            .find(|p| !models.is_some_and(|m| m.contains_key(**p)))
        {
            bail!("class {} has no reference model of {p}", o.class);
        }
    }
    Ok(draft.scenario())
}

/// The first object of `class` in the templates, and the class's reference models.
fn template_class(class: &str) -> anyhow::Result<(ObjectSpec, BTreeMap<String, GaussianSpec>)> {
    for (name, text) in TEMPLATES {
        let t = Scenario::from_json(text, name)?;
        let found = t.objects.iter().find(|o| o.class == class && o.movable);
        if let (Some(o), Some(m)) = (found, t.reference_models.get(class)) {
            return Ok((o.clone(), m.clone()));
        }
    }
    bail!("no template scenario has a movable {class} with reference models")
}

/// A fixed box obstacle (`movable: false`) of class `class`, as given (the caller rounds).
fn fixed(id: String, class: &str, length: f64, width: f64, pose: Pose) -> ObjectSpec {
    ObjectSpec {
        id,
        class: class.to_string(),
        shape: Shape::Box { length, width },
        pose,
        movable: false,
        physics: Some(PhysicsSpec {
            mass: 5.0,
            friction: 0.8,
            brightness: None,
        }),
    }
}

/// An objective term; `target` only for distance and centroid, the quarter-turn period only
/// for align.
fn term(kind: &str, select: &[&str], weight: f64, target: Option<[f64; 2]>) -> TermSpec {
    TermSpec {
        kind: kind.to_string(),
        select: select.iter().map(|s| s.to_string()).collect(),
        weight,
        target: target.map(|[x, y]| PointSpec {
            x: round_mm(x),
            y: round_mm(y),
        }),
        period: (kind == "align").then_some(PI / 2.0),
    }
}

/// The footprint's area (m²).
fn footprint_area(o: &ObjectSpec) -> f64 {
    match &o.shape {
        Shape::Disk { radius } => PI * radius * radius,
        Shape::Box { length, width } => length * width,
        Shape::Polygon { .. } => 0.0,
    }
}

/// A 3 : 2 table from the origin whose area is `area` (m²), to the millimetre.
fn table_of_area(area: f64) -> Table {
    let (w, h) = ((area * 1.5).sqrt(), (area / 1.5).sqrt());
    Table {
        x_min: 0.0,
        x_max: round_mm(w),
        y_min: 0.0,
        y_max: round_mm(h),
    }
}

fn round_mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// The start's cost and the cheapest minimum of DIRECTGD from the start followed by basin
/// hopping (seeded, [`HOPS_PER_OBJECT`] restarts per object), with no clearance beyond
/// DIRECTGD's own margin.
fn reference_of(s: &Scenario) -> anyhow::Result<Reference> {
    let request = crate::bench::request_of(s)?;
    let job = taskspace_proto::PlanJob::try_from(&request)?;
    let problem = &job.problem;
    let c_init = problem.objective.cost(&problem.start.poses);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let hops = HOPS_PER_OBJECT * problem.objects();
    let c_opt = cheapest_minimum(problem, &problem.start.poses, hops, &mut rng, &|| false);
    Ok(Reference { c_init, c_opt })
}

#[cfg(test)]
mod tests;
