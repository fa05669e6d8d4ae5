//! The world: a fixed table (and a floor below it, where fallen objects land), each object a
//! dynamic rigid body standing on evenly spread support points, fixed obstacles as fixed bodies,
//! and the end-effector as a kinematic ball. Pushes run the ball along a tip path, lift it and
//! let the world settle.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rapier3d::prelude::*;

use crate::error::{Interruption, PhysicsError, Result};
use crate::geometry::Outline;
use crate::geometry::wrap_angle;
use crate::observe::{Camera, Displacement, Observation, ObservedObject};
use crate::primitive::Primitive;
use crate::scene::{ObjectSpec, Pose2, SceneSpec, Shape, Table, WorldSettings};
use crate::tip_path::TipPath;

/// Thickness of the table slab, meters (its top is at height 0).
const TABLE_THICKNESS: f64 = 0.05;
/// Height of the floor below the table top, meters.
const FLOOR_DEPTH: f64 = 0.75;
/// Radius of the support points ("feet") on which each object stands, meters.
const FOOT_RADIUS: f64 = 0.001;
/// Gap between an object's prism and the table, left to the feet, meters.
const PRISM_LIFT: f64 = 0.001;
/// Number of support points aimed for per object: enough that the friction under an object is
/// spread evenly over its footprint (uniform pressure), as for a flat object on a flat table.
const FEET_PER_OBJECT: usize = 20;
/// Lifting speed of the tip after a push, meters per second.
const LIFT_SPEED: f64 = 0.2;
/// Longest settling after a push, seconds.
const MAX_SETTLE: f64 = 3.0;
/// Speeds below which the world counts as settled (m/s, rad/s).
const REST_LINEAR: f64 = 0.002;
const REST_ANGULAR: f64 = 0.02;
/// Where the tip waits between pushes, high above the table, meters.
const PARK_HEIGHT: f64 = 1.0;

const G_TABLE: Group = Group::GROUP_1;
const G_FEET: Group = Group::GROUP_2;
const G_BODY: Group = Group::GROUP_3;
const G_OBSTACLE: Group = Group::GROUP_4;
const G_TIP: Group = Group::GROUP_5;

/// What one push did.
#[derive(Debug, Clone, PartialEq)]
pub struct PushOutcome {
    /// The displacement of the pushed (or named) object in its own frame at the start of the
    /// push (Eq. 8), from the observed poses before and after; `None` if no object was named.
    pub displacement: Option<Displacement>,
    /// The observation after the world settled.
    pub observation: Observation,
    /// Wall-clock time the physics took on its (single) thread, seconds.
    pub cpu_s: f64,
}

/// What bounds one push's work, checked before every physics step: its simulated time, a
/// wall-clock deadline, and flags set from outside (the caller went away, the server shuts
/// down). `Default`: unbounded, as for local replays and benches.
#[derive(Clone, Debug, Default)]
pub struct StepBound {
    /// Longest tip path accepted, simulated seconds (checked before stepping), and the bound
    /// on the whole push's simulated time with the lift and settling (checked while stepping).
    pub max_sim_s: Option<f64>,
    /// Stop when this instant has passed.
    pub deadline: Option<Instant>,
    /// Stop when set: the caller went away.
    pub cancel: Option<Arc<AtomicBool>>,
    /// Stop when set: the server is shutting down.
    pub shutdown: Option<Arc<AtomicBool>>,
}

/// Simulated seconds a push may take beyond its tip path: the lift and the settling.
const AFTER_PATH_S: f64 = MAX_SETTLE + 1.0;

impl StepBound {
    fn check(&self, sim_s: f64) -> Result<()> {
        let why = if self
            .shutdown
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            Interruption::Shutdown
        } else if self
            .cancel
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            Interruption::Cancelled
        } else if self.deadline.is_some_and(|d| Instant::now() >= d) {
            Interruption::Deadline
        } else if self.max_sim_s.is_some_and(|m| sim_s > m + AFTER_PATH_S) {
            Interruption::SimTime
        } else {
            return Ok(());
        };
        Err(PhysicsError::Interrupted { why, sim_s })
    }

    /// Refuses a tip path longer than `max_sim_s` before any step, naming `field`.
    fn admit(&self, path: &TipPath, field: &str, what: impl FnOnce() -> String) -> Result<()> {
        match self.max_sim_s {
            Some(max) if path.duration() > max => Err(PhysicsError::invalid(
                field,
                format!(
                    "{} lasts {:.4e} s simulated, more than this server's limit of {max} s",
                    what(),
                    path.duration()
                ),
            )),
            _ => Ok(()),
        }
    }
}

/// Gives every contact of the tip the tip's own friction coefficient.
struct TipFriction {
    mu: Real,
}

impl PhysicsHooks for TipFriction {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        if let Some(m) = context.rigid_mut() {
            *m.friction = self.mu;
        }
    }
}

#[derive(Debug, Clone)]
struct Body {
    handle: RigidBodyHandle,
    height: f64,
}

/// A tabletop world: build it from a scene, observe it, push objects in it.
pub struct World {
    scene: SceneSpec,
    settings: WorldSettings,
    physics: PhysicsWorld,
    bodies: Vec<Body>,
    tip: RigidBodyHandle,
    tip_collider: ColliderHandle,
    hooks: TipFriction,
    camera: Camera,
    /// Pictures taken since the world was built or reset: each draws its own sensor noise.
    frames: u64,
    sim_time: f64,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("objects", &self.scene.objects.len())
            .field("settings", &self.settings)
            .field("sim_time", &self.sim_time)
            .finish_non_exhaustive()
    }
}

/// Simulation length units per meter. The engine runs in centimeters: parry's GJK uses
/// absolute tolerances that, in meters, misjudge points within a few millimeters of thin convex
/// prisms (a 13 mm thick steel plate) as inside them; in centimeters they are exact to 0.05 mm.
const SCALE: f64 = 100.0;

/// A length in meters as engine units.
fn len(x: f64) -> Real {
    (x * SCALE) as Real
}

/// A point in meters as an engine vector.
fn v3(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(len(x), len(y), len(z))
}

/// A rotation vector (axis times angle, radians) — not scaled.
fn rot(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as Real, y as Real, z as Real)
}

/// Colliders of an object's prism (without feet), relative to its body, whose origin is at the
/// footprint's origin and half the height above the table.
fn prism_colliders(spec: &ObjectSpec, height: f64) -> Result<Vec<ColliderBuilder>> {
    let hh = (height - PRISM_LIFT) / 2.0;
    let dz = PRISM_LIFT / 2.0;
    let mass = spec.mass;
    Ok(match &spec.shape {
        Shape::Box { length, width } => vec![
            ColliderBuilder::cuboid(len(length / 2.0), len(width / 2.0), len(hh))
                .translation(v3(0.0, 0.0, dz))
                .mass(mass as Real),
        ],
        Shape::Disk { radius } => vec![
            ColliderBuilder::cylinder(len(hh), len(*radius))
                .rotation(rot(std::f64::consts::FRAC_PI_2, 0.0, 0.0))
                .translation(v3(0.0, 0.0, dz))
                .mass(mass as Real),
        ],
        Shape::Polygon { points } => {
            let outline = Outline::new(points)
                .map_err(|r| PhysicsError::invalid("shape.polygon.points", r))?;
            let total = outline.area();
            let mut out = Vec::new();
            for piece in outline.convex_pieces() {
                let area = Outline::new(&piece).map(|o| o.area()).unwrap_or(0.0);
                let pts: Vec<Vector> = piece
                    .iter()
                    .flat_map(|p| [v3(p[0], p[1], dz - hh), v3(p[0], p[1], dz + hh)])
                    .collect();
                let c = convex_prism(&pts).ok_or_else(|| {
                    PhysicsError::invalid("shape.polygon.points", "a convex piece is degenerate")
                })?;
                out.push(c.mass((mass * area / total) as Real));
            }
            out
        }
    })
}

/// A convex prism from interleaved bottom/top vertices of a counter-clockwise convex polygon,
/// with its faces given explicitly.
fn convex_prism(pts: &[Vector]) -> Option<ColliderBuilder> {
    let n = (pts.len() / 2) as u32;
    let mut idx: Vec<[u32; 3]> = Vec::new();
    for k in 1..n - 1 {
        idx.push([0, 2 * (k + 1), 2 * k]); // bottom, facing down
        idx.push([1, 2 * k + 1, 2 * (k + 1) + 1]); // top, facing up
    }
    for k in 0..n {
        let j = (k + 1) % n;
        let (b0, t0, b1, t1) = (2 * k, 2 * k + 1, 2 * j, 2 * j + 1);
        idx.push([b0, b1, t1]);
        idx.push([b0, t1, t0]);
    }
    ColliderBuilder::convex_mesh(pts.to_vec(), &idx)
}

impl World {
    /// Builds a world from a scene: validates both, puts every object at rest on the table.
    pub fn new(scene: SceneSpec, settings: WorldSettings) -> Result<Self> {
        Self::new_within(scene, settings, &StepBound::default())
    }

    /// [`World::new`], settling within `bound`'s deadline, cancel and shutdown flags (its
    /// simulated-time limit is for pushes): objects started inside each other or off a sliver
    /// of a table can make each settling step cost seconds of CPU.
    pub fn new_within(
        scene: SceneSpec,
        settings: WorldSettings,
        bound: &StepBound,
    ) -> Result<Self> {
        scene.validate()?;
        settings.validate()?;
        let mut physics = new_physics(&settings);
        add_ground(&mut physics, &scene.table);
        let bodies = scene
            .objects
            .iter()
            .enumerate()
            .map(|(i, spec)| add_object(&mut physics, i, spec, &settings))
            .collect::<Result<Vec<_>>>()?;
        check_apart(&physics, &scene, &bodies)?;
        let t = scene.table;
        let centre = [(t.x_min + t.x_max) / 2.0, (t.y_min + t.y_max) / 2.0];
        let (tip, tip_collider) = add_tip(&mut physics, &settings, centre);

        let mut world = Self {
            camera: Camera::new(settings.position_noise, settings.angle_noise, settings.seed),
            hooks: TipFriction {
                mu: settings.tip_friction as Real,
            },
            scene,
            settings,
            physics,
            bodies,
            tip,
            tip_collider,
            frames: 0,
            sim_time: 0.0,
        };
        // Let the objects find their contacts with the table and come to rest.
        let settling = StepBound {
            max_sim_s: None,
            ..bound.clone()
        };
        world.settle(&settling, 0.0)?;
        world.sim_time = 0.0;
        Ok(world)
    }

    /// Rebuilds the world from its scene as created (or from `scene`), with the camera reseeded
    /// (with `seed` if given, else the world's seed). Simulated time restarts at 0.
    pub fn reset(&mut self, scene: Option<SceneSpec>, seed: Option<u64>) -> Result<()> {
        self.reset_within(scene, seed, &StepBound::default())
    }

    /// [`World::reset`], settling within `bound` (see [`World::new_within`]); the world is
    /// left as it was when it fails.
    pub fn reset_within(
        &mut self,
        scene: Option<SceneSpec>,
        seed: Option<u64>,
        bound: &StepBound,
    ) -> Result<()> {
        let mut settings = self.settings;
        if let Some(s) = seed {
            settings.seed = s;
        }
        let scene = scene.unwrap_or_else(|| self.scene.clone());
        *self = World::new_within(scene, settings, bound)?;
        Ok(())
    }

    /// The scene the world was built from.
    pub fn scene(&self) -> &SceneSpec {
        &self.scene
    }

    /// The world's settings.
    pub fn settings(&self) -> &WorldSettings {
        &self.settings
    }

    /// Simulated seconds since the world was built or reset.
    pub fn sim_time(&self) -> f64 {
        self.sim_time
    }

    fn index_of(&self, id: &str) -> Result<usize> {
        self.scene
            .objects
            .iter()
            .position(|o| o.id == id)
            .ok_or_else(|| PhysicsError::UnknownObject(id.to_owned()))
    }

    fn pose_of(&self, i: usize) -> (Pose2, f64) {
        let b = &self.physics.bodies[self.bodies[i].handle];
        let p = b.position();
        let x_axis = p.rotation * Vector::X;
        let theta = (x_axis.y as f64).atan2(x_axis.x as f64);
        (
            Pose2::new(
                p.translation.x as f64 / SCALE,
                p.translation.y as f64 / SCALE,
                theta,
            ),
            p.translation.z as f64 / SCALE,
        )
    }

    fn on_table(&self, i: usize) -> bool {
        let (pose, z) = self.pose_of(i);
        self.scene.table.contains(pose.x, pose.y) && z > -0.01
    }

    /// The true (noise-free) pose of an object, heading wrapped into `(-pi, pi]`.
    pub fn true_pose(&self, id: &str) -> Result<Pose2> {
        Ok(self.pose_of(self.index_of(id)?).0)
    }

    /// Whether an object is still on the table.
    pub fn is_on_table(&self, id: &str) -> Result<bool> {
        Ok(self.on_table(self.index_of(id)?))
    }

    /// What the overhead camera sees now: every object's pose with noise, and whether it is
    /// still on the table. Each call draws fresh noise.
    pub fn observe(&mut self) -> Observation {
        let objects = (0..self.bodies.len())
            .map(|i| {
                let (truth, _) = self.pose_of(i);
                ObservedObject {
                    id: self.scene.objects[i].id.clone(),
                    pose: self.camera.observe(truth),
                    on_table: self.on_table(i),
                }
            })
            .collect();
        Observation {
            objects,
            sim_time_s: self.sim_time,
        }
    }

    /// What the world really is now: every object's true pose, no noise — the sim's ground
    /// truth, which a real robot's bridge does not have.
    pub fn truth(&self) -> Observation {
        let objects = (0..self.bodies.len())
            .map(|i| ObservedObject {
                id: self.scene.objects[i].id.clone(),
                pose: self.pose_of(i).0,
                on_table: self.on_table(i),
            })
            .collect();
        Observation {
            objects,
            sim_time_s: self.sim_time,
        }
    }

    /// A picture from the overhead camera at `pixel_size` (m): the table and every object's
    /// top face at its true pose, under the world's lighting ([`WorldSettings::camera`]), with
    /// fresh sensor noise each call. Objects off the table are not in the picture.
    pub fn capture(&mut self, pixel_size: f64) -> Result<taskspace_domain::Frame> {
        use crate::render::{MAX_PIXEL_SIZE, MAX_PIXELS, MIN_PIXEL_SIZE, Painted};
        if !(pixel_size.is_finite() && (MIN_PIXEL_SIZE..=MAX_PIXEL_SIZE).contains(&pixel_size)) {
            return Err(PhysicsError::invalid(
                "pixel_size",
                format!("must be within {MIN_PIXEL_SIZE}-{MAX_PIXEL_SIZE} m, got {pixel_size}"),
            ));
        }
        let (w, h) = crate::render::frame_size(&self.scene.table, pixel_size);
        if w as u64 * h as u64 > MAX_PIXELS {
            return Err(PhysicsError::invalid(
                "pixel_size",
                format!(
                    "{pixel_size} m makes a {w} x {h} picture of this table, over the {MAX_PIXELS} pixels a frame may have"
                ),
            ));
        }
        self.frames += 1;
        let seed = self.settings.seed ^ self.frames.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let painted: Vec<Painted<'_>> = (0..self.bodies.len())
            .filter(|&i| self.on_table(i))
            .map(|i| Painted {
                shape: &self.scene.objects[i].shape,
                pose: self.pose_of(i).0,
                brightness: self.scene.objects[i].brightness_or_default(),
            })
            .collect();
        Ok(crate::render::render(
            &self.scene.table,
            &painted,
            pixel_size,
            &self.settings.camera,
            seed,
        ))
    }

    fn pushable(&self, id: &str) -> Result<usize> {
        let i = self.index_of(id)?;
        if !self.scene.objects[i].movable {
            return Err(PhysicsError::FixedObstacle(id.to_owned()));
        }
        if !self.on_table(i) {
            return Err(PhysicsError::OffTable(id.to_owned()));
        }
        Ok(i)
    }

    /// Applies a primitive to an object as the robot would: observes the object, lowers the
    /// ball before the face of the observed bounding box, pushes `distance` (default: the
    /// world's push distance) along the primitive's direction, lifts, lets the world settle
    /// and observes again.
    pub fn apply_primitive(
        &mut self,
        id: &str,
        primitive: Primitive,
        distance: Option<f64>,
    ) -> Result<PushOutcome> {
        self.apply_primitive_within(id, primitive, distance, &StepBound::default())
    }

    /// [`World::apply_primitive`] within `bound`: a push whose path lasts longer than the
    /// bound's simulated time is refused before it starts (naming `distance`, or
    /// `settings.push_speed` for the world's own push distance), and the push stops at the
    /// first step after its deadline passes or a flag is set.
    pub fn apply_primitive_within(
        &mut self,
        id: &str,
        primitive: Primitive,
        distance: Option<f64>,
        bound: &StepBound,
    ) -> Result<PushOutcome> {
        let i = self.pushable(id)?;
        let field = if distance.is_some() {
            "distance"
        } else {
            "settings.push_speed"
        };
        let distance = distance.unwrap_or(self.settings.push_distance);
        if !(distance.is_finite() && distance > 0.0 && distance <= 1.0) {
            return Err(PhysicsError::invalid(
                "distance",
                format!("must be in (0, 1] m, got {distance}"),
            ));
        }
        let before = self.observe();
        let seen = before.objects[i].pose;
        let spec = &self.scene.objects[i];
        let mut path = crate::primitive::tip_path(
            primitive,
            &spec.shape,
            seen,
            self.settings.pusher_radius,
            distance,
            self.settings.push_speed,
        );
        path.height = Some(self.bodies[i].height / 2.0);
        bound.admit(&path, field, || {
            format!("a {distance} m push at {} m/s", self.settings.push_speed)
        })?;
        self.push_and_report(&path, Some((i, seen)), bound)
    }

    /// The longest push of this world's settings, simulated seconds: its push distance (plus
    /// the approach) at its push speed.
    pub fn push_duration(settings: &WorldSettings) -> f64 {
        (settings.push_distance + crate::primitive::APPROACH_GAP) / settings.push_speed
    }

    /// Moves the tip along a path (lowered at the first waypoint, lifted after the last), lets
    /// the world settle, and reports the displacement of `object_id` if given.
    pub fn apply_tip_path(
        &mut self,
        path: &TipPath,
        object_id: Option<&str>,
    ) -> Result<PushOutcome> {
        self.apply_tip_path_within(path, object_id, &StepBound::default())
    }

    /// [`World::apply_tip_path`] within `bound` (see [`World::apply_primitive_within`]; a
    /// path too long is refused naming its last waypoint's time).
    pub fn apply_tip_path_within(
        &mut self,
        path: &TipPath,
        object_id: Option<&str>,
        bound: &StepBound,
    ) -> Result<PushOutcome> {
        path.validate()?;
        let last = path.waypoints.len() - 1;
        bound.admit(path, &format!("waypoints[{last}].t"), || {
            "the tip path".to_string()
        })?;
        let report = match object_id {
            Some(id) => {
                let i = self.pushable(id)?;
                let seen = self.observe().objects[i].pose;
                Some((i, seen))
            }
            None => None,
        };
        self.push_and_report(path, report, bound)
    }

    fn push_and_report(
        &mut self,
        path: &TipPath,
        report: Option<(usize, Pose2)>,
        bound: &StepBound,
    ) -> Result<PushOutcome> {
        let started = Instant::now();
        let t0 = self.sim_time;
        if let Err(e) = self
            .run_tip_path(path, bound, t0)
            .and_then(|()| self.settle(bound, t0))
        {
            self.park_tip();
            return Err(e);
        }
        let cpu_s = started.elapsed().as_secs_f64();
        let observation = self.observe();
        let displacement =
            report.map(|(i, before)| before.displacement_to(&observation.objects[i].pose));
        Ok(PushOutcome {
            displacement,
            observation,
            cpu_s,
        })
    }

    fn default_tip_height(&self) -> f64 {
        let lowest = self
            .scene
            .objects
            .iter()
            .zip(&self.bodies)
            .filter(|(o, _)| o.movable)
            .map(|(_, b)| b.height)
            .fold(f64::INFINITY, f64::min);
        self.settings.pusher_radius.min(lowest / 2.0)
    }

    /// One physics step, unless `bound` says stop (`t0`: the simulated time the push began).
    fn step(&mut self, bound: &StepBound, t0: f64) -> Result<()> {
        bound.check(self.sim_time - t0)?;
        self.physics.step_with_events(&self.hooks, &());
        self.sim_time += self.settings.dt;
        Ok(())
    }

    /// Turns the tip's collider off and parks it high above where it is.
    fn park_tip(&mut self) {
        if let Some(c) = self.physics.colliders.get_mut(self.tip_collider) {
            c.set_enabled(false);
        }
        let at = self.physics.bodies[self.tip].translation();
        let (x, y) = (at.x, at.y);
        self.set_tip(Vector::new(x, y, len(PARK_HEIGHT)), true);
    }

    fn set_tip(&mut self, p: Vector, teleport: bool) {
        if let Some(b) = self.physics.bodies.get_mut(self.tip) {
            if teleport {
                b.set_translation(p, true);
            }
            b.set_next_kinematic_translation(p);
        }
    }

    fn run_tip_path(&mut self, path: &TipPath, bound: &StepBound, t0: f64) -> Result<()> {
        let z = path.height.unwrap_or_else(|| self.default_tip_height());
        let start = path.position_at(0.0);
        self.set_tip(v3(start[0], start[1], z), true);
        if let Some(c) = self.physics.colliders.get_mut(self.tip_collider) {
            c.set_enabled(true);
        }
        let dt = self.settings.dt;
        let steps = (path.duration() / dt).ceil() as usize;
        for k in 1..=steps {
            let p = path.position_at(k as f64 * dt);
            self.set_tip(v3(p[0], p[1], z), false);
            self.step(bound, t0)?;
        }
        // Lift straight up until clear of the tallest object, then park.
        let top = self.bodies.iter().map(|b| b.height).fold(0.0, f64::max)
            + self.settings.pusher_radius
            + 0.005;
        let end = path.position_at(path.duration());
        let mut h = z;
        while h < top {
            h = (h + LIFT_SPEED * dt).min(top);
            self.set_tip(v3(end[0], end[1], h), false);
            self.step(bound, t0)?;
        }
        if let Some(c) = self.physics.colliders.get_mut(self.tip_collider) {
            c.set_enabled(false);
        }
        self.set_tip(v3(end[0], end[1], PARK_HEIGHT), true);
        Ok(())
    }

    /// Steps until every awake object is (nearly) at rest for a few steps, then stops them.
    /// They fall asleep by rapier's own rule (0.2 s at rest, [`add_object`]): put to sleep by
    /// hand, a body could lose its contacts with the table and fall through it when the next
    /// push woke it.
    fn settle(&mut self, bound: &StepBound, t0: f64) -> Result<()> {
        let dt = self.settings.dt;
        let quiet_needed = (0.05 / dt).ceil() as usize;
        let mut quiet = 0;
        let mut t = 0.0;
        while t < MAX_SETTLE {
            let moving = self.bodies.iter().any(|b| {
                let rb = &self.physics.bodies[b.handle];
                rb.is_dynamic()
                    && !rb.is_sleeping()
                    && (rb.linvel().length() as f64 > REST_LINEAR * SCALE
                        || rb.angvel().length() as f64 > REST_ANGULAR)
            });
            if !moving {
                quiet += 1;
                if quiet >= quiet_needed {
                    break;
                }
            } else {
                quiet = 0;
            }
            self.step(bound, t0)?;
            t += dt;
        }
        for b in &self.bodies {
            if let Some(rb) = self.physics.bodies.get_mut(b.handle)
                && rb.is_dynamic()
            {
                rb.set_linvel(Vector::ZERO, false);
                rb.set_angvel(Vector::ZERO, false);
            }
        }
        Ok(())
    }
}

/// A physics world with the integration settings of `settings` (gravity, step, Coulomb
/// friction; tolerances scaled to objects about 10 cm across).
fn new_physics(settings: &WorldSettings) -> PhysicsWorld {
    let mut physics = PhysicsWorld::new();
    physics.gravity = Vector::new(0.0, 0.0, len(-9.81));
    let p = &mut physics.integration_parameters;
    p.dt = settings.dt as Real;
    // Typical objects are 10 cm across: tolerances (contact slop, prediction) scale with it.
    p.length_unit = len(0.1);
    p.friction_model = FrictionModel::Coulomb;
    p.contact_clustering = false;
    p.num_solver_iterations = 4;
    physics
}

/// The table (its top at height 0) and a floor below it for what falls off.
fn add_ground(physics: &mut PhysicsWorld, t: &Table) {
    let (cx, cy) = ((t.x_min + t.x_max) / 2.0, (t.y_min + t.y_max) / 2.0);
    let (hx, hy) = ((t.x_max - t.x_min) / 2.0, (t.y_max - t.y_min) / 2.0);
    let table = physics.insert_body(RigidBodyBuilder::fixed().translation(v3(
        cx,
        cy,
        -TABLE_THICKNESS / 2.0,
    )));
    let ground = |b: ColliderBuilder| {
        b.friction(0.0)
            .friction_combine_rule(CoefficientCombineRule::Max)
            .collision_groups(InteractionGroups::new(
                G_TABLE,
                G_FEET | G_BODY,
                InteractionTestMode::And,
            ))
    };
    physics.insert_collider(
        ground(ColliderBuilder::cuboid(
            len(hx),
            len(hy),
            len(TABLE_THICKNESS / 2.0),
        )),
        Some(table),
    );
    let floor =
        physics.insert_body(RigidBodyBuilder::fixed().translation(v3(cx, cy, -FLOOR_DEPTH - 0.05)));
    physics.insert_collider(
        ground(ColliderBuilder::cuboid(
            len(hx + 3.0),
            len(hy + 3.0),
            len(0.05),
        )),
        Some(floor),
    );
}

/// Object `i` of the scene: its prisms, and for a movable one the feet that spread its weight
/// over its footprint, with the sleep thresholds of a resting object.
fn add_object(
    physics: &mut PhysicsWorld,
    i: usize,
    spec: &ObjectSpec,
    settings: &WorldSettings,
) -> Result<Body> {
    let height = spec.height_or_default();
    let prisms = prism_colliders(spec, height).map_err(|e| prefix(e, &format!("objects[{i}]")))?;
    let pose = spec.pose;
    let builder = if spec.movable {
        RigidBodyBuilder::dynamic().ccd_enabled(false)
    } else {
        RigidBodyBuilder::fixed()
    };
    let handle = physics.insert_body(
        builder
            .translation(v3(pose.x, pose.y, height / 2.0))
            .rotation(rot(0.0, 0.0, pose.theta))
            .user_data(i as u128),
    );
    let groups = if spec.movable {
        InteractionGroups::new(
            G_BODY,
            G_TABLE | G_BODY | G_OBSTACLE | G_TIP,
            InteractionTestMode::And,
        )
    } else {
        InteractionGroups::new(G_OBSTACLE, G_BODY, InteractionTestMode::And)
    };
    for c in prisms {
        physics.insert_collider(
            c.friction(settings.object_friction as Real)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(groups),
            Some(handle),
        );
    }
    if spec.movable {
        let outline = Outline::of_shape(&spec.shape)
            .map_err(|r| PhysicsError::invalid(format!("objects[{i}].shape"), r))?;
        for foot in outline.support_points(FEET_PER_OBJECT) {
            physics.insert_collider(
                ColliderBuilder::ball(len(FOOT_RADIUS))
                    .translation(v3(foot[0], foot[1], -height / 2.0 + FOOT_RADIUS))
                    .density(0.0)
                    .friction(spec.friction as Real)
                    .friction_combine_rule(CoefficientCombineRule::Max)
                    .collision_groups(InteractionGroups::new(
                        G_FEET,
                        G_TABLE,
                        InteractionTestMode::And,
                    )),
                Some(handle),
            );
        }
        if let Some(b) = physics.bodies.get_mut(handle) {
            let a = b.activation_mut();
            a.normalized_linear_threshold = 0.002;
            a.angular_threshold = 0.01;
            a.time_until_sleep = 0.2;
        }
    }
    Ok(Body { handle, height })
}

/// Deepest overlap two objects may start with (m): touching is fine, one inside another is not.
const MAX_START_OVERLAP: f64 = 0.001;

/// Refuses a scene where a movable object starts inside another object or an obstacle: the
/// contact solver would fling them apart, and with many convex pieces stacked in one place
/// every physics step costs seconds (the bridge fuzzer found 4–5 s per step), so a deadline
/// checked between steps could not bound the call. A real robot's table has no such state.
fn check_apart(physics: &PhysicsWorld, scene: &SceneSpec, bodies: &[Body]) -> Result<()> {
    // Bounding boxes once per piece and per object: pairs of objects apart cost one box test.
    let all: Vec<Pieces> = bodies.iter().map(|b| Pieces::of(physics, b)).collect();
    for j in 0..bodies.len() {
        for i in 0..j {
            if !(scene.objects[i].movable || scene.objects[j].movable) {
                continue;
            }
            if all[i].overlap(&all[j]) {
                return Err(PhysicsError::invalid(
                    format!("objects[{j}].pose"),
                    format!(
                        "starts inside objects[{i}] ({:?}); objects must start apart",
                        scene.objects[i].id
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// An object's pieces (its feet aside), each with its bounding box, and the box of them all.
struct Pieces<'a> {
    bounds: Option<Aabb>,
    pieces: Vec<(&'a Collider, Aabb)>,
}

impl<'a> Pieces<'a> {
    fn of(physics: &'a PhysicsWorld, b: &Body) -> Pieces<'a> {
        let pieces: Vec<(&Collider, Aabb)> = physics.bodies[b.handle]
            .colliders()
            .iter()
            .filter_map(|&c| physics.colliders.get(c))
            .filter(|c| !c.collision_groups().memberships.contains(G_FEET))
            .map(|c| (c, c.compute_aabb()))
            .collect();
        let bounds = pieces.iter().map(|p| p.1).reduce(|a, b| a.merged(&b));
        Pieces { bounds, pieces }
    }

    /// True when some piece of `self` penetrates some piece of `other` deeper than
    /// [`MAX_START_OVERLAP`].
    fn overlap(&self, other: &Pieces) -> bool {
        let (Some(a), Some(b)) = (self.bounds, other.bounds) else {
            return false;
        };
        a.intersects(&b)
            && self.pieces.iter().any(|(ca, aa)| {
                other.pieces.iter().any(|(cb, ab)| {
                    aa.intersects(ab)
                        && rapier3d::parry::query::contact(
                            ca.position(),
                            ca.shape(),
                            cb.position(),
                            cb.shape(),
                            0.0,
                        )
                        .ok()
                        .flatten()
                        .is_some_and(|c| (c.dist as f64) < -len(MAX_START_OVERLAP) as f64)
                })
            })
    }
}

/// The tip: a kinematic ball, parked high above the table's centre with its collider off.
fn add_tip(
    physics: &mut PhysicsWorld,
    settings: &WorldSettings,
    [cx, cy]: [f64; 2],
) -> (RigidBodyHandle, ColliderHandle) {
    let tip = physics.insert_body(
        RigidBodyBuilder::kinematic_position_based()
            .translation(v3(cx, cy, PARK_HEIGHT))
            .ccd_enabled(false),
    );
    let tip_collider = physics.insert_collider(
        ColliderBuilder::ball(len(settings.pusher_radius))
            .density(0.0)
            .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
            .collision_groups(InteractionGroups::new(
                G_TIP,
                G_BODY,
                InteractionTestMode::And,
            )),
        Some(tip),
    );
    if let Some(c) = physics.colliders.get_mut(tip_collider) {
        c.set_enabled(false);
    }
    (tip, tip_collider)
}

fn prefix(e: PhysicsError, path: &str) -> PhysicsError {
    match e {
        PhysicsError::InvalidInput { field, reason } => PhysicsError::InvalidInput {
            field: format!("{path}.{field}"),
            reason,
        },
        other => other,
    }
}

/// Heading difference `a - b` wrapped into `(-pi, pi]`.
pub fn angle_diff(a: f64, b: f64) -> f64 {
    wrap_angle(a - b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Table;

    fn object(id: &str, shape: Shape, x: f64, y: f64, theta: f64) -> ObjectSpec {
        ObjectSpec {
            id: id.into(),
            class: "thing".into(),
            shape,
            pose: Pose2::new(x, y, theta),
            movable: true,
            mass: 0.4,
            friction: 0.4,
            height: None,
            brightness: None,
        }
    }

    fn table() -> Table {
        Table {
            x_min: 0.0,
            x_max: 1.0,
            y_min: 0.0,
            y_max: 1.0,
        }
    }

    fn boxed(id: &str, x: f64, y: f64, theta: f64) -> ObjectSpec {
        object(
            id,
            Shape::Box {
                length: 0.12,
                width: 0.08,
            },
            x,
            y,
            theta,
        )
    }

    #[test]
    fn objects_start_at_rest_where_the_scene_puts_them() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.3, 0.4, 0.7)],
        };
        let mut w = World::new(scene, WorldSettings::default()).unwrap();
        for _ in 0..60 {
            w.step(&StepBound::default(), 0.0).unwrap();
        }
        let p = w.true_pose("a").unwrap();
        assert!(
            (p.x - 0.3).abs() < 1e-4 && (p.y - 0.4).abs() < 1e-4,
            "{p:?}"
        );
        assert!((p.theta - 0.7).abs() < 1e-3, "{p:?}");
        assert!(w.is_on_table("a").unwrap());
        // Still standing on the table after a few pushes.
        for p in [Primitive::PushPosX, Primitive::RotNeg, Primitive::PushNegY] {
            w.apply_primitive("a", p, None).unwrap();
        }
        let z = w.pose_of(0).1;
        assert!((z - 0.016).abs() < 0.0005, "{z}");
    }

    #[test]
    fn push_moves_an_isolated_box_along_the_push_about_the_distance() {
        for theta in [0.0, 1.0, -2.5] {
            let scene = SceneSpec {
                table: table(),
                objects: vec![boxed("a", 0.5, 0.5, theta)],
            };
            let mut w = World::new(scene, WorldSettings::default()).unwrap();
            let out = w.apply_primitive("a", Primitive::PushPosX, None).unwrap();
            let d = out.displacement.unwrap();
            assert!((d.dx - 0.05).abs() < 0.01, "theta {theta}: {d:?}");
            assert!(d.dy.abs() < 0.003, "theta {theta}: {d:?}");
            assert!(d.dtheta.abs() < 0.03, "theta {theta}: {d:?}");
            let p = w.true_pose("a").unwrap();
            let moved = ((p.x - 0.5).powi(2) + (p.y - 0.5).powi(2)).sqrt();
            assert!((moved - 0.05).abs() < 0.01);
            // In the table frame, along the object's x axis.
            assert!(((p.x - 0.5) * theta.cos() + (p.y - 0.5) * theta.sin() - moved).abs() < 0.003);
        }
    }

    #[test]
    fn push_minus_y_moves_toward_minus_y_and_rot_plus_turns_counter_clockwise() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.5, 0.5, 0.0)],
        };
        let mut w = World::new(scene.clone(), WorldSettings::default()).unwrap();
        let d = w
            .apply_primitive("a", Primitive::PushNegY, None)
            .unwrap()
            .displacement
            .unwrap();
        assert!(d.dy < -0.03 && d.dx.abs() < 0.005, "{d:?}");
        let mut w = World::new(scene.clone(), WorldSettings::default()).unwrap();
        let d = w
            .apply_primitive("a", Primitive::RotPos, None)
            .unwrap()
            .displacement
            .unwrap();
        assert!(d.dtheta > 0.1, "rot+ {d:?}");
        let mut w = World::new(scene, WorldSettings::default()).unwrap();
        let d = w
            .apply_primitive("a", Primitive::RotNeg, None)
            .unwrap()
            .displacement
            .unwrap();
        assert!(d.dtheta < -0.1, "rot- {d:?}");
    }

    #[test]
    fn pushing_one_object_into_another_moves_both() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.4, 0.5, 0.0), boxed("b", 0.4 + 0.125, 0.5, 0.0)],
        };
        let mut w = World::new(scene, WorldSettings::default()).unwrap();
        let out = w
            .apply_primitive("a", Primitive::PushPosX, Some(0.06))
            .unwrap();
        let a = w.true_pose("a").unwrap();
        let b = w.true_pose("b").unwrap();
        assert!(a.x - 0.4 > 0.04, "a {a:?}");
        assert!(b.x - 0.525 > 0.03, "b {b:?}");
        assert!(b.x - a.x >= 0.119, "overlap {a:?} {b:?}");
        assert!(out.observation.objects.iter().all(|o| o.on_table));
    }

    #[test]
    fn objects_woken_by_a_push_stay_on_the_table() {
        // Six pushes on tset6's start, found by a random-push stress run: while `settle` put
        // bodies to sleep by hand, rapier lost the sleeping plate's contacts with the table
        // and the next push that woke it let it fall through the middle of the table (74 of
        // 6000 random pushes; 2 of 40 closed-loop runs of tset6 ended "object lost").
        let path = format!("{}/../../scenarios/tset6.json", env!("CARGO_MANIFEST_DIR"));
        let scene = SceneSpec::from_scenario_json(&std::fs::read_to_string(path).unwrap()).unwrap();
        let settings = WorldSettings {
            position_noise: 0.002,
            angle_noise: 0.01,
            seed: 7,
            ..WorldSettings::default()
        };
        let mut w = World::new(scene, settings).unwrap();
        let pushes = [
            ("plate-3", Primitive::PushNegX, 0.047),
            ("plate-1", Primitive::PushNegX, 0.050),
            ("plate-1", Primitive::PushNegY, 0.035),
            ("plate-4", Primitive::RotNeg, 0.050),
            ("plate-4", Primitive::PushNegX, 0.050),
            ("plate-3", Primitive::RotPos, 0.050),
        ];
        for (k, (id, primitive, distance)) in pushes.into_iter().enumerate() {
            let out = w.apply_primitive(id, primitive, Some(distance)).unwrap();
            for o in &out.observation.objects {
                assert!(
                    o.on_table,
                    "push {k} ({id} {primitive}): {} fell at {:?}",
                    o.id, o.pose
                );
            }
        }
    }

    #[test]
    fn an_object_pushed_over_the_edge_is_reported_off_the_table() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.95, 0.5, 0.0)],
        };
        let mut w = World::new(scene, WorldSettings::default()).unwrap();
        let out = w
            .apply_primitive("a", Primitive::PushPosX, Some(0.15))
            .unwrap();
        let seen = out.observation.get("a").unwrap();
        assert!(!seen.on_table, "{seen:?}");
        assert_eq!(out.observation.objects.len(), 1);
        assert!(!w.is_on_table("a").unwrap());
        assert_eq!(
            w.apply_primitive("a", Primitive::PushPosX, None)
                .unwrap_err(),
            PhysicsError::OffTable("a".into())
        );
    }

    #[test]
    fn same_seed_same_outcome_and_noise_depends_on_the_seed() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.4, 0.5, 0.3), boxed("b", 0.55, 0.5, 0.0)],
        };
        let settings = WorldSettings {
            position_noise: 0.002,
            angle_noise: 0.02,
            seed: 42,
            ..WorldSettings::default()
        };
        let run = |settings: WorldSettings| {
            let mut w = World::new(scene.clone(), settings).unwrap();
            let mut outs = Vec::new();
            for p in [Primitive::PushPosX, Primitive::RotPos, Primitive::PushNegY] {
                let o = w.apply_primitive("a", p, None).unwrap();
                outs.push((o.displacement, o.observation));
            }
            (outs, w.true_pose("a").unwrap(), w.true_pose("b").unwrap())
        };
        let first = run(settings);
        assert_eq!(first, run(settings));
        assert_ne!(
            first.0,
            run(WorldSettings {
                seed: 43,
                ..settings
            })
            .0
        );
    }

    #[test]
    fn fixed_obstacles_stay_and_cannot_be_pushed() {
        let mut wall = boxed("wall", 0.6, 0.5, 0.0);
        wall.movable = false;
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.45, 0.5, 0.0), wall],
        };
        let mut w = World::new(scene, WorldSettings::default()).unwrap();
        assert_eq!(
            w.apply_primitive("wall", Primitive::PushNegX, None)
                .unwrap_err(),
            PhysicsError::FixedObstacle("wall".into())
        );
        w.apply_primitive("a", Primitive::PushPosX, Some(0.08))
            .unwrap();
        let wall = w.true_pose("wall").unwrap();
        assert!(
            (wall.x - 0.6).abs() < 1e-6 && (wall.y - 0.5).abs() < 1e-6,
            "{wall:?}"
        );
        let a = w.true_pose("a").unwrap();
        assert!(a.x < 0.6 - 0.119, "pushed through the wall: {a:?}");
        assert_eq!(
            w.apply_primitive("nope", Primitive::PushPosX, None)
                .unwrap_err(),
            PhysicsError::UnknownObject("nope".into())
        );
    }

    #[test]
    fn disks_and_concave_polygons_can_be_pushed() {
        let l = Shape::Polygon {
            points: vec![
                [-0.05, -0.05],
                [0.05, -0.05],
                [0.05, 0.0],
                [0.0, 0.0],
                [0.0, 0.05],
                [-0.05, 0.05],
            ],
        };
        let scene = SceneSpec {
            table: table(),
            objects: vec![
                object("disk", Shape::Disk { radius: 0.04 }, 0.3, 0.3, 0.0),
                object("l", l, 0.7, 0.7, 0.0),
            ],
        };
        let mut w = World::new(scene, WorldSettings::default()).unwrap();
        let d = w
            .apply_primitive("disk", Primitive::PushPosY, None)
            .unwrap()
            .displacement
            .unwrap();
        assert!((d.dy - 0.05).abs() < 0.01 && d.dx.abs() < 0.005, "{d:?}");
        let d = w
            .apply_primitive("l", Primitive::PushNegX, None)
            .unwrap()
            .displacement
            .unwrap();
        assert!(d.dx < -0.02, "{d:?}");
    }

    #[test]
    fn reset_puts_the_world_back() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.5, 0.5, 0.0)],
        };
        let mut w = World::new(scene, WorldSettings::default()).unwrap();
        w.apply_primitive("a", Primitive::PushPosX, None).unwrap();
        assert!(w.true_pose("a").unwrap().x > 0.53);
        w.reset(None, Some(5)).unwrap();
        assert!((w.true_pose("a").unwrap().x - 0.5).abs() < 1e-4);
        assert_eq!(w.sim_time(), 0.0);
        assert_eq!(w.settings().seed, 5);
    }

    #[test]
    fn tip_path_pushes_what_it_meets() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.5, 0.5, 0.0)],
        };
        let mut w = World::new(scene, WorldSettings::default()).unwrap();
        let path = TipPath::straight([0.5, 0.3], [0.5, 0.48], 0.1);
        let out = w.apply_tip_path(&path, Some("a")).unwrap();
        let d = out.displacement.unwrap();
        assert!((d.dy - 0.03).abs() < 0.006 && d.dx.abs() < 0.003, "{d:?}");
    }

    #[test]
    fn a_bounded_push_is_refused_when_too_long_and_stops_when_told() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.5, 0.5, 0.0)],
        };
        let mut w = World::new(scene, WorldSettings::default()).unwrap();
        let bound = StepBound {
            max_sim_s: Some(60.0),
            ..StepBound::default()
        };
        let slow = TipPath::straight([0.5, 0.3], [0.5, 0.48], 1e-6);
        let e = w.apply_tip_path_within(&slow, None, &bound).unwrap_err();
        assert!(e.to_string().starts_with("waypoints[1].t"), "{e}");
        assert_eq!(w.sim_time(), 0.0, "refused before any step");

        let flag = Arc::new(AtomicBool::new(true));
        let cancelled = StepBound {
            cancel: Some(flag),
            ..StepBound::default()
        };
        let path = TipPath::straight([0.5, 0.3], [0.5, 0.48], 0.1);
        let e = w
            .apply_tip_path_within(&path, Some("a"), &cancelled)
            .unwrap_err();
        assert!(matches!(
            e,
            PhysicsError::Interrupted {
                why: Interruption::Cancelled,
                ..
            }
        ));
        let late = StepBound {
            deadline: Some(Instant::now()),
            ..StepBound::default()
        };
        let e = w
            .apply_primitive_within("a", Primitive::PushPosX, None, &late)
            .unwrap_err();
        assert!(matches!(
            e,
            PhysicsError::Interrupted {
                why: Interruption::Deadline,
                ..
            }
        ));
        // The world still pushes afterwards.
        w.apply_primitive("a", Primitive::PushPosX, None).unwrap();
    }

    #[test]
    fn settling_a_new_or_reset_world_stops_when_told() {
        // A fuzzed CreateWorld -- plates on a 2.5 cm wide table and a 7.7e-9 m platter -- settled
        // for 38 s of CPU before World::new returned; its settling now honours the bound.
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.5, 0.5, 0.0)],
        };
        let cancelled = StepBound {
            cancel: Some(Arc::new(AtomicBool::new(true))),
            ..StepBound::default()
        };
        let Err(e) = World::new_within(scene.clone(), WorldSettings::default(), &cancelled) else {
            panic!("a cancelled settling still built the world");
        };
        assert!(matches!(
            e,
            PhysicsError::Interrupted {
                why: Interruption::Cancelled,
                ..
            }
        ));
        // A world's push-time limit does not apply to its settling.
        let pushes_only = StepBound {
            max_sim_s: Some(0.0),
            ..StepBound::default()
        };
        let mut w = World::new_within(scene, WorldSettings::default(), &pushes_only).unwrap();
        let before = w.observe();
        let late = StepBound {
            deadline: Some(Instant::now()),
            ..StepBound::default()
        };
        let e = w.reset_within(None, Some(9), &late).unwrap_err();
        assert!(matches!(
            e,
            PhysicsError::Interrupted {
                why: Interruption::Deadline,
                ..
            }
        ));
        assert_eq!(
            w.observe(),
            before,
            "a failed reset leaves the world as it was"
        );
    }

    #[test]
    fn objects_must_start_apart() {
        // 12 cm boxes 10 cm apart overlap by 2 cm; 12.05 cm apart they do not.
        let inside = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.4, 0.5, 0.0), boxed("b", 0.5, 0.5, 0.0)],
        };
        let Err(e) = World::new(inside, WorldSettings::default()) else {
            panic!("overlapping objects were accepted");
        };
        assert!(e.to_string().starts_with("objects[1].pose"), "{e}");
        assert!(e.to_string().contains("\"a\""), "{e}");
        let apart = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.4, 0.5, 0.0), boxed("b", 0.5205, 0.5, 0.0)],
        };
        World::new(apart, WorldSettings::default()).expect("objects just apart are fine");
    }
}
