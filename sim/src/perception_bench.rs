//! `taskspace-sim bench-perception`: how well the overhead camera's reading
//! (`taskspace-perception`) recovers the sim's true poses, per scenario and lighting — position
//! and heading error (median, p90), classification accuracy, and touching pairs split right,
//! reported ambiguous, or (never acceptable) read as a wrong pose. A benchmark that prints
//! figures, not a timed test.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use taskspace_perception::{Known, Seen, perceive};
use taskspace_physics::geometry::Outline;
use taskspace_physics::mit::quantile;
use taskspace_physics::render::{Lighting, Painted, render};
use taskspace_physics::{
    ObjectSpec, PhysicsError, Pose2, Primitive, SceneSpec, Shape, StepBound, World, WorldSettings,
};

/// A reading farther than this from the truth is a wrong pose (m)…
pub const WRONG_POSITION: f64 = 0.005;
/// …or turned farther than this (rad, boxes only).
pub const WRONG_HEADING: f64 = 3.0 * std::f64::consts::PI / 180.0;
/// Grey of every object's top face under the dim lighting: 25 levels above the table.
pub const DIM_BRIGHTNESS: f64 = 105.0;

/// The camera conditions the bench reads under.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
pub enum Condition {
    /// Even light, the default sensor.
    Even,
    /// The default camera: 25 % uneven light, noise, blur.
    Uneven,
    /// Uneven light with every object's top face near the table's grey.
    Dim,
}

impl Condition {
    /// Every condition.
    pub const ALL: [Condition; 3] = [Condition::Even, Condition::Uneven, Condition::Dim];

    fn lighting(self) -> Lighting {
        match self {
            Condition::Even => Lighting::even(),
            Condition::Uneven | Condition::Dim => Lighting::default(),
        }
    }

    fn brightness(self, o: &ObjectSpec) -> f64 {
        match self {
            Condition::Dim => DIM_BRIGHTNESS,
            _ => o.brightness_or_default(),
        }
    }
}

/// The figures of one scenario under one condition.
#[derive(Clone, Debug, Default, Serialize)]
pub struct PerceptionRow {
    /// Scenario name.
    pub scenario: String,
    /// Condition.
    pub condition: String,
    /// Pictures read.
    pub frames: usize,
    /// Object readings (movable and fixed) with a pose.
    pub seen: usize,
    /// Position error of the readings, mm: median and p90.
    pub position_mm: [f64; 2],
    /// Heading error of the box readings, degrees: median and p90.
    pub heading_deg: [f64; 2],
    /// Share of the readings from blobs of one object whose blob was classified as the
    /// object's class (a blob of touching objects fits no one class; its split is scored by
    /// position and heading).
    pub classified: f64,
    /// Readings held as ambiguous or missing.
    pub held: usize,
    /// Readings with a pose off the truth by more than [`WRONG_POSITION`] or
    /// [`WRONG_HEADING`]: silent wrong poses.
    pub wrong: usize,
    /// Touching pairs posed.
    pub pairs: usize,
    /// Touching pairs both read right.
    pub pairs_split: usize,
    /// Touching pairs with an object reported ambiguous (and none wrong).
    pub pairs_ambiguous: usize,
    /// Touching pairs with an object read at a wrong pose.
    pub pairs_wrong: usize,
}

/// Tallies of one row before its quantiles.
#[derive(Default)]
struct Tally {
    position: Vec<f64>,
    heading: Vec<f64>,
    classified: usize,
    single: usize,
    seen: usize,
    held: usize,
    wrong: usize,
}

/// Reads `frames` pictures of `scene` under `condition`, a random push between each (seeded),
/// then `pairs` pictures of two objects posed touching; the prior of each reading is the last.
pub fn run(
    name: &str,
    scene: &SceneSpec,
    condition: Condition,
    frames: usize,
    pairs: usize,
    pixel_size: f64,
    seed: u64,
) -> Result<PerceptionRow, PhysicsError> {
    let settings = WorldSettings {
        seed,
        camera: condition.lighting(),
        ..WorldSettings::default()
    };
    let mut scene = scene.clone();
    for o in &mut scene.objects {
        o.brightness = Some(condition.brightness(o));
    }
    let mut world = World::new(scene.clone(), settings, &StepBound::UNBOUNDED)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut known = known_of(&scene);
    let mut tally = Tally::default();
    for _ in 0..frames {
        push_some(&mut world, &scene, &mut rng)?;
        let truth: Vec<Pose2> = truth_of(&world, &scene)?;
        let frame = world.capture(pixel_size)?;
        read(&frame, &mut known, &truth, &mut tally);
    }
    let mut row = PerceptionRow {
        scenario: name.to_string(),
        condition: format!("{condition:?}").to_lowercase(),
        frames,
        ..PerceptionRow::default()
    };
    for _ in 0..pairs {
        touching_pair(&scene, condition, pixel_size, &mut rng, &mut row);
    }
    row.seen = tally.seen;
    row.position_mm = [
        quantile(&tally.position, 0.5),
        quantile(&tally.position, 0.9),
    ];
    row.heading_deg = [quantile(&tally.heading, 0.5), quantile(&tally.heading, 0.9)];
    row.classified = tally.classified as f64 / tally.single.max(1) as f64;
    row.held = tally.held;
    row.wrong = tally.wrong;
    Ok(row)
}

/// What the camera's reader knows of the scene: ids, classes, footprints, start poses.
fn known_of(scene: &SceneSpec) -> Vec<Known> {
    scene
        .objects
        .iter()
        .map(|o| Known {
            id: o.id.clone(),
            class: o.class.clone(),
            shape: o.shape.clone(),
            prior: o.pose,
            movable: o.movable,
        })
        .collect()
}

fn truth_of(world: &World, scene: &SceneSpec) -> Result<Vec<Pose2>, PhysicsError> {
    scene
        .objects
        .iter()
        .map(|o| world.true_pose(&o.id))
        .collect()
}

/// One random primitive on a random movable object still on the table.
fn push_some(
    world: &mut World,
    scene: &SceneSpec,
    rng: &mut ChaCha8Rng,
) -> Result<(), PhysicsError> {
    let movable: Vec<&ObjectSpec> = scene.objects.iter().filter(|o| o.movable).collect();
    for _ in 0..10 {
        let Some(o) = movable.get(rng.random_range(0..movable.len().max(1))) else {
            return Ok(());
        };
        if world.is_on_table(&o.id)? {
            let p = Primitive::ALL[rng.random_range(0..Primitive::ALL.len())];
            world.apply_primitive(&o.id, p, None, &StepBound::UNBOUNDED)?;
            return Ok(());
        }
    }
    Ok(())
}

/// The heading error that matters for a footprint: none for a disk, the quarter turn's for a
/// square, else the half turn's.
fn heading_error(shape: &Shape, read: f64, truth: f64) -> Option<f64> {
    let period = match shape {
        Shape::Disk { .. } => return None,
        Shape::Box { length, width } if (length - width).abs() < 1e-9 => {
            std::f64::consts::FRAC_PI_2
        }
        _ => std::f64::consts::TAU,
    };
    let d = (read - truth).rem_euclid(period);
    Some(d.min(period - d))
}

/// Reads one picture, scores each reading against the truth and moves the priors on.
fn read(frame: &taskspace_domain::Frame, known: &mut [Known], truth: &[Pose2], tally: &mut Tally) {
    let Ok(p) = perceive(frame, known) else {
        tally.held += known.len();
        return;
    };
    for ((k, percept), t) in known.iter_mut().zip(&p.objects).zip(truth) {
        let Seen::At(pose) = percept.seen else {
            tally.held += 1;
            continue;
        };
        tally.seen += 1;
        let e = (pose.x - t.x).hypot(pose.y - t.y);
        tally.position.push(e * 1e3);
        let h = heading_error(&k.shape, pose.theta, t.theta);
        if let Some(h) = h {
            tally.heading.push(h.to_degrees());
        }
        if e > WRONG_POSITION || h.is_some_and(|h| h > WRONG_HEADING) {
            tally.wrong += 1;
        }
        match percept.blob.map(|b| &p.blobs[b]) {
            Some(b) if b.members.len() == 1 => {
                tally.single += 1;
                tally.classified += usize::from(b.class.as_deref() == Some(k.class.as_str()));
            }
            _ => {}
        }
        k.prior = pose;
    }
}

/// Poses two movable objects of the scene touching on an empty table (the second slid along a
/// random direction until it meets the first), reads the picture with priors a few mm and
/// degrees off, and scores the pair.
fn touching_pair(
    scene: &SceneSpec,
    condition: Condition,
    pixel_size: f64,
    rng: &mut ChaCha8Rng,
    row: &mut PerceptionRow,
) {
    let movable: Vec<&ObjectSpec> = scene.objects.iter().filter(|o| o.movable).collect();
    if movable.len() < 2 {
        return;
    }
    let i = rng.random_range(0..movable.len());
    let j = (i + rng.random_range(1..movable.len())) % movable.len();
    let (a, b) = (movable[i], movable[j]);
    let [cx, cy] = scene.table.centre();
    let pa = Pose2::new(cx, cy, rng.random_range(-3.2..3.2));
    let dir = rng.random_range(0.0..std::f64::consts::TAU);
    let tb = rng.random_range(-3.2..3.2);
    let pb = touching(&a.shape, pa, &b.shape, dir, tb);
    let table = scene.table;
    let painted = [(a, pa), (b, pb)].map(|(o, p)| Painted {
        shape: &o.shape,
        pose: p,
        brightness: condition.brightness(o),
    });
    let frame = render(
        &table,
        &painted,
        pixel_size,
        &condition.lighting(),
        rng.random(),
    );
    let jitter = |p: Pose2, rng: &mut ChaCha8Rng| {
        Pose2::new(
            p.x + rng.random_range(-0.005..0.005),
            p.y + rng.random_range(-0.005..0.005),
            p.theta + rng.random_range(-0.05..0.05),
        )
    };
    let known: Vec<Known> = [(a, pa), (b, pb)]
        .iter()
        .map(|(o, p)| Known {
            id: o.id.clone(),
            class: o.class.clone(),
            shape: o.shape.clone(),
            prior: jitter(*p, rng),
            movable: true,
        })
        .collect();
    row.pairs += 1;
    let Ok(p) = perceive(&frame, &known) else {
        row.pairs_ambiguous += 1;
        return;
    };
    let (mut right, mut wrong) = (0, 0);
    for ((k, percept), t) in known.iter().zip(&p.objects).zip([pa, pb]) {
        if let Seen::At(pose) = percept.seen {
            let e = (pose.x - t.x).hypot(pose.y - t.y);
            let h = heading_error(&k.shape, pose.theta, t.theta);
            if e > WRONG_POSITION || h.is_some_and(|h| h > WRONG_HEADING) {
                wrong += 1;
            } else {
                right += 1;
            }
        }
    }
    match (right, wrong) {
        (2, 0) => row.pairs_split += 1,
        (_, 0) => row.pairs_ambiguous += 1,
        _ => row.pairs_wrong += 1,
    }
}

/// Points on a footprint's outline at `pose`, about 0.5 mm apart.
fn boundary(shape: &Shape, pose: Pose2) -> Vec<[f64; 2]> {
    let Ok(outline) = (match shape {
        Shape::Disk { radius } => {
            let n = ((std::f64::consts::TAU * radius / 0.0005).ceil() as usize).max(16);
            Outline::new(
                &(0..n)
                    .map(|k| {
                        let a = k as f64 * std::f64::consts::TAU / n as f64;
                        [radius * a.cos(), radius * a.sin()]
                    })
                    .collect::<Vec<_>>(),
            )
        }
        _ => Outline::of_shape(shape),
    }) else {
        return Vec::new();
    };
    let pts = outline.points();
    let (s, c) = pose.theta.sin_cos();
    let mut out = Vec::new();
    for (k, p) in pts.iter().enumerate() {
        let q = pts[(k + 1) % pts.len()];
        let steps = (((q[0] - p[0]).hypot(q[1] - p[1])) / 0.0005)
            .ceil()
            .max(1.0) as usize;
        for t in 0..steps {
            let f = t as f64 / steps as f64;
            let l = [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])];
            out.push([pose.x + c * l[0] - s * l[1], pose.y + s * l[0] + c * l[1]]);
        }
    }
    out
}

/// Whether a table point lies inside a footprint at `pose`.
fn inside(shape: &Shape, pose: Pose2, p: [f64; 2]) -> bool {
    let (s, c) = pose.theta.sin_cos();
    let d = [p[0] - pose.x, p[1] - pose.y];
    shape.signed_distance([c * d[0] + s * d[1], -s * d[0] + c * d[1]]) < 0.0
}

/// Whether two footprints overlap, by their outlines' points.
fn overlap(a: &Shape, pa: Pose2, b: &Shape, pb: Pose2) -> bool {
    boundary(b, pb).iter().any(|&p| inside(a, pa, p))
        || boundary(a, pa).iter().any(|&p| inside(b, pb, p))
}

/// `b` at heading `theta`, slid toward `a` along `dir` until the two just touch (bisection to
/// 0.1 mm).
fn touching(a: &Shape, pa: Pose2, b: &Shape, dir: f64, theta: f64) -> Pose2 {
    let at = |t: f64| Pose2::new(pa.x + t * dir.cos(), pa.y + t * dir.sin(), theta);
    let (mut lo, mut hi) = (0.0, a.bounding_radius() + b.bounding_radius());
    while hi - lo > 1e-4 {
        let mid = (lo + hi) / 2.0;
        if overlap(a, pa, b, at(mid)) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    at(hi)
}

/// The table's header.
pub const HEADER: &str = "scenario  light   frames  seen  pos mm (med/p90)  head deg (med/p90)  class  held wrong  touching: pairs split ambig. wrong";

/// One row as printed.
pub fn format(r: &PerceptionRow) -> String {
    format!(
        "{:<9} {:<7} {:>6} {:>5}  {:>7.2} / {:<6.2}  {:>8.2} / {:<7.2}  {:>4.0} % {:>5} {:>5}  {:>15} {:>5} {:>6} {:>5}",
        r.scenario,
        r.condition,
        r.frames,
        r.seen,
        r.position_mm[0],
        r.position_mm[1],
        r.heading_deg[0],
        r.heading_deg[1],
        100.0 * r.classified,
        r.held,
        r.wrong,
        r.pairs,
        r.pairs_split,
        r.pairs_ambiguous,
        r.pairs_wrong
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn touching_places_two_footprints_in_contact_not_overlapping() {
        let a = Shape::Box {
            length: 0.2,
            width: 0.1,
        };
        let b = Shape::Disk { radius: 0.05 };
        let pa = Pose2::new(0.5, 0.5, 0.3);
        let pb = touching(&a, pa, &b, 0.0, 0.0);
        assert!(!overlap(&a, pa, &b, pb));
        let nearer = Pose2::new(pb.x - 0.001, pb.y, 0.0);
        assert!(overlap(&a, pa, &b, nearer), "1 mm nearer overlaps: {pb:?}");
    }

    #[test]
    fn heading_errors_respect_the_footprint_s_symmetry() {
        let square = Shape::Box {
            length: 0.1,
            width: 0.1,
        };
        let slab = Shape::Box {
            length: 0.2,
            width: 0.1,
        };
        let q = std::f64::consts::FRAC_PI_2;
        assert!(heading_error(&square, q + 0.01, 0.0).unwrap() < 0.011);
        assert!((heading_error(&slab, q, 0.0).unwrap() - q).abs() < 1e-12);
        assert_eq!(heading_error(&Shape::Disk { radius: 0.1 }, 1.0, 0.0), None);
    }

    #[test]
    fn the_bench_reads_a_small_scene_and_scores_it() {
        let text = std::fs::read_to_string(format!(
            "{}/../scenarios/tset3.json",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        let scene = SceneSpec::from_scenario_json(&text).unwrap();
        let r = run("tset3", &scene, Condition::Uneven, 2, 2, 0.004, 1).unwrap();
        assert_eq!((r.frames, r.pairs), (2, 2));
        assert_eq!(r.seen + r.held, 2 * scene.objects.len());
        assert!(r.position_mm[0].is_finite(), "{r:?}");
    }
}
