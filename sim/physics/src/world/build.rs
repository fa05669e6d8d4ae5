//! Building a world's bodies: the table and the floor below it, and each object — its prisms
//! (convex pieces of its footprint) and, for a movable one, the feet that spread its weight.

use rapier3d::prelude::*;

use super::units::{len, rot, v3};
use crate::error::{PhysicsError, Result};
use crate::geometry::Outline;
use crate::scene::{ObjectSpec, Shape, Table, WorldSettings};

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

/// Collision groups: what touches what.
const G_TABLE: Group = Group::GROUP_1;
pub(super) const G_FEET: Group = Group::GROUP_2;
pub(super) const G_BODY: Group = Group::GROUP_3;
const G_OBSTACLE: Group = Group::GROUP_4;
pub(super) const G_TIP: Group = Group::GROUP_5;

/// One object's rigid body and its prism's height.
#[derive(Debug, Clone)]
pub(super) struct Body {
    pub(super) handle: RigidBodyHandle,
    pub(super) height: f64,
}

/// A physics world with the integration settings of `settings` (gravity, step, Coulomb
/// friction; tolerances scaled to objects about 10 cm across).
pub(super) fn new_physics(settings: &WorldSettings) -> PhysicsWorld {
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
pub(super) fn add_ground(physics: &mut PhysicsWorld, t: &Table) {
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
pub(super) fn add_object(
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

/// Puts `path` in front of an invalid field's path (`shape.…` as `objects[2].shape.…`).
fn prefix(e: PhysicsError, path: &str) -> PhysicsError {
    match e {
        PhysicsError::InvalidInput { field, reason } => PhysicsError::InvalidInput {
            field: format!("{path}.{field}"),
            reason,
        },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{boxed, object, table};
    use crate::primitive::Primitive;
    use crate::scene::{SceneSpec, Shape, WorldSettings};
    use crate::world::{StepBound, World};

    #[test]
    fn objects_start_at_rest_where_the_scene_puts_them() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.3, 0.4, 0.7)],
        };
        let mut w = World::new(scene, WorldSettings::default(), &StepBound::UNBOUNDED).unwrap();
        for _ in 0..60 {
            w.step(&StepBound::UNBOUNDED, 0.0).unwrap();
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
            w.apply_primitive("a", p, None, &StepBound::UNBOUNDED)
                .unwrap();
        }
        let z = w.pose_of(0).1;
        assert!((z - 0.016).abs() < 0.0005, "{z}");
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
        let mut w = World::new(scene, WorldSettings::default(), &StepBound::UNBOUNDED).unwrap();
        let d = w
            .apply_primitive("disk", Primitive::PushPosY, None, &StepBound::UNBOUNDED)
            .unwrap()
            .displacement
            .unwrap();
        assert!((d.dy - 0.05).abs() < 0.01 && d.dx.abs() < 0.005, "{d:?}");
        let d = w
            .apply_primitive("l", Primitive::PushNegX, None, &StepBound::UNBOUNDED)
            .unwrap()
            .displacement
            .unwrap();
        assert!(d.dx < -0.02, "{d:?}");
    }
}
