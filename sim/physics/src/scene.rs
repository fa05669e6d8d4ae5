//! What a world is built from: the table, the objects on it (shape, pose, mass, friction) and
//! the settings of the simulated robot and camera. Also reads scenario files
//! (`tabletop-scenario/1`, see `scenarios/README.md`).

use serde::{Deserialize, Serialize};

use crate::error::{PhysicsError, Result};
pub use crate::geometry::Shape;

/// A planar pose of an object's origin in the table frame (meters, radians counter-clockwise):
/// the one pose of `taskspace-domain`.
pub type Pose2 = taskspace_domain::Pose;

/// The table's rectangle; its top surface is at height 0 (`taskspace-domain`'s).
pub use taskspace_domain::Table;

/// Mass and friction used for objects whose scene gives none.
pub const DEFAULT_MASS: f64 = 0.3;
/// Coulomb friction against the table used for objects whose scene gives none.
pub const DEFAULT_FRICTION: f64 = 0.4;

/// One object of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectSpec {
    /// Unique, non-empty id.
    pub id: String,
    /// Kind of object (not used by the physics).
    #[serde(default)]
    pub class: String,
    /// Footprint.
    pub shape: Shape,
    /// Pose on the table.
    pub pose: Pose2,
    /// `false` marks a fixed obstacle (a fixed body).
    pub movable: bool,
    /// Mass, kg (ignored for fixed obstacles).
    pub mass: f64,
    /// Coulomb friction coefficient against the table.
    pub friction: f64,
    /// Height of the prism, meters; `None` picks a sensible one from the footprint
    /// ([`ObjectSpec::height_or_default`]).
    pub height: Option<f64>,
    /// Grey of the top face as the overhead camera renders it (0–255); `None` picks
    /// [`crate::render::DEFAULT_BRIGHTNESS`] (movable) or
    /// [`crate::render::DEFAULT_OBSTACLE_BRIGHTNESS`] (fixed).
    #[serde(default)]
    pub brightness: Option<f64>,
}

impl ObjectSpec {
    /// The prism height: the given one, or 40 % of the footprint's smaller extent, clamped to
    /// 1–4 cm (low enough that a push at mid-height slides rather than tips the object).
    pub fn height_or_default(&self) -> f64 {
        self.height.unwrap_or_else(|| {
            let [hx, hy] = self.shape.half_extents();
            (0.8 * hx.min(hy)).clamp(0.01, 0.04)
        })
    }

    /// The top face's grey: the given one or the default for movable objects or obstacles.
    pub fn brightness_or_default(&self) -> f64 {
        self.brightness.unwrap_or(if self.movable {
            crate::render::DEFAULT_BRIGHTNESS
        } else {
            crate::render::DEFAULT_OBSTACLE_BRIGHTNESS
        })
    }
}

/// A table with objects on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneSpec {
    /// The table.
    pub table: Table,
    /// The objects, movable ones and fixed obstacles.
    pub objects: Vec<ObjectSpec>,
}

fn check_finite(field: &str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(PhysicsError::invalid(
            field,
            format!("must be finite, got {v}"),
        ))
    }
}

fn check_positive(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(PhysicsError::invalid(
            field,
            format!("must be positive, got {v}"),
        ))
    }
}

/// A grey level: finite, within 0–255.
fn check_grey(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && (0.0..=255.0).contains(&v) {
        Ok(())
    } else {
        Err(PhysicsError::invalid(
            field,
            format!("must be a grey level within 0-255, got {v}"),
        ))
    }
}

/// Least size of a footprint (a disk's radius, a box's side, a polygon's extent), meters:
/// slivers thinner than this — the fuzzer sent 6e-322 m, a subnormal — make every physics step
/// crawl through degenerate contacts and bounding volumes.
pub const MIN_SIZE: f64 = 0.001;

fn check_size(field: &str, v: f64) -> Result<()> {
    check_positive(field, v)?;
    if v < MIN_SIZE {
        return Err(PhysicsError::invalid(
            field,
            format!("must be at least {MIN_SIZE} m, got {v}"),
        ));
    }
    Ok(())
}

/// The extent of a polygon's points along x and along y.
fn extents(points: &[[f64; 2]]) -> [f64; 2] {
    let span = |k: usize| {
        let (lo, hi) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                (lo.min(q[k]), hi.max(q[k]))
            });
        hi - lo
    };
    [span(0), span(1)]
}

impl SceneSpec {
    /// Checks every field: finite numbers, sizes of at least [`MIN_SIZE`], positive masses,
    /// non-negative friction, unique non-empty ids, a non-empty table, polygons with at least 3
    /// distinct vertices.
    pub fn validate(&self) -> Result<()> {
        let t = &self.table;
        for (name, v) in [
            ("table.x_min", t.x_min),
            ("table.x_max", t.x_max),
            ("table.y_min", t.y_min),
            ("table.y_max", t.y_max),
        ] {
            check_finite(name, v)?;
        }
        if t.x_max <= t.x_min {
            return Err(PhysicsError::invalid(
                "table.x_max",
                format!("must exceed x_min {}, got {}", t.x_min, t.x_max),
            ));
        }
        if t.y_max <= t.y_min {
            return Err(PhysicsError::invalid(
                "table.y_max",
                format!("must exceed y_min {}, got {}", t.y_min, t.y_max),
            ));
        }
        let mut seen = std::collections::HashSet::new();
        for (i, o) in self.objects.iter().enumerate() {
            let p = format!("objects[{i}]");
            if o.id.is_empty() {
                return Err(PhysicsError::invalid(
                    format!("{p}.id"),
                    "must not be empty",
                ));
            }
            if !seen.insert(o.id.as_str()) {
                return Err(PhysicsError::invalid(
                    format!("{p}.id"),
                    format!("duplicate id {:?}", o.id),
                ));
            }
            check_finite(&format!("{p}.pose.x"), o.pose.x)?;
            check_finite(&format!("{p}.pose.y"), o.pose.y)?;
            check_finite(&format!("{p}.pose.theta"), o.pose.theta)?;
            match &o.shape {
                Shape::Disk { radius } => check_size(&format!("{p}.shape.disk.radius"), *radius)?,
                Shape::Box { length, width } => {
                    check_size(&format!("{p}.shape.box.length"), *length)?;
                    check_size(&format!("{p}.shape.box.width"), *width)?;
                }
                Shape::Polygon { points } => {
                    for (k, q) in points.iter().enumerate() {
                        check_finite(&format!("{p}.shape.polygon.points[{k}].x"), q[0])?;
                        check_finite(&format!("{p}.shape.polygon.points[{k}].y"), q[1])?;
                    }
                    crate::geometry::Outline::new(points).map_err(|reason| {
                        PhysicsError::invalid(format!("{p}.shape.polygon.points"), reason)
                    })?;
                    let [wx, wy] = extents(points);
                    check_size(&format!("{p}.shape.polygon.points"), wx.min(wy))?;
                }
            }
            if o.movable {
                check_positive(&format!("{p}.physics.mass"), o.mass)?;
            }
            if !(o.friction.is_finite() && o.friction >= 0.0) {
                return Err(PhysicsError::invalid(
                    format!("{p}.physics.friction"),
                    format!("must be finite and non-negative, got {}", o.friction),
                ));
            }
            if let Some(h) = o.height {
                check_positive(&format!("{p}.height"), h)?;
            }
            if let Some(g) = o.brightness {
                check_grey(&format!("{p}.physics.brightness"), g)?;
            }
        }
        Ok(())
    }

    /// Reads a scenario file's JSON text (format `tabletop-scenario/1`): its table and objects;
    /// objects without `physics` get [`DEFAULT_MASS`] and [`DEFAULT_FRICTION`].
    pub fn from_scenario_json(text: &str) -> Result<Self> {
        let f: taskspace_domain::scenario::SceneFile =
            serde_json::from_str(text).map_err(|e| PhysicsError::Format {
                what: "scenario".into(),
                reason: e.to_string(),
            })?;
        let scene = SceneSpec {
            table: f.table,
            objects: f
                .objects
                .into_iter()
                .map(|o| {
                    let (mass, friction, brightness) = o
                        .physics
                        .map_or((DEFAULT_MASS, DEFAULT_FRICTION, None), |p| {
                            (p.mass, p.friction, p.brightness)
                        });
                    ObjectSpec {
                        id: o.id,
                        class: o.class,
                        shape: o.shape,
                        pose: o.pose,
                        movable: o.movable,
                        mass,
                        friction,
                        height: None,
                        brightness,
                    }
                })
                .collect(),
        };
        scene.validate()?;
        Ok(scene)
    }
}

/// Settings of the simulated robot, camera and integrator of one world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorldSettings {
    /// End-effector ball radius, meters.
    pub pusher_radius: f64,
    /// Push distance of a primitive, meters.
    pub push_distance: f64,
    /// Tip speed during a primitive, meters per second.
    pub push_speed: f64,
    /// Camera noise: standard deviation of observed positions, meters.
    pub position_noise: f64,
    /// Camera noise: standard deviation of observed angles, radians.
    pub angle_noise: f64,
    /// Seed of everything random in the world (the camera noise).
    pub seed: u64,
    /// Coulomb friction between the tip and any object.
    pub tip_friction: f64,
    /// Coulomb friction between two objects (and an object and an obstacle).
    pub object_friction: f64,
    /// Integration time step, seconds.
    pub dt: f64,
    /// The overhead camera's light and sensor, for its pictures ([`crate::World::capture`]).
    pub camera: crate::render::Lighting,
}

impl Default for WorldSettings {
    fn default() -> Self {
        Self {
            pusher_radius: 0.01,
            push_distance: 0.05,
            push_speed: 0.05,
            position_noise: 0.0,
            angle_noise: 0.0,
            seed: 0,
            tip_friction: crate::calibration::CALIBRATED_TIP_FRICTION,
            object_friction: 0.3,
            dt: 1.0 / 60.0,
            camera: crate::render::Lighting::default(),
        }
    }
}

impl WorldSettings {
    /// Checks that every setting is finite and in range.
    pub fn validate(&self) -> Result<()> {
        check_positive("settings.pusher_radius", self.pusher_radius)?;
        check_positive("settings.push_distance", self.push_distance)?;
        check_positive("settings.push_speed", self.push_speed)?;
        check_positive("settings.dt", self.dt)?;
        for (name, v) in [
            ("settings.position_noise", self.position_noise),
            ("settings.angle_noise", self.angle_noise),
            ("settings.tip_friction", self.tip_friction),
            ("settings.object_friction", self.object_friction),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PhysicsError::invalid(
                    name,
                    format!("must be finite and non-negative, got {v}"),
                ));
            }
        }
        self.camera.validate()?;
        if self.dt > 0.05 {
            return Err(PhysicsError::invalid(
                "settings.dt",
                format!("must be at most 0.05 s, got {}", self.dt),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_every_scenario_of_the_project() {
        for name in ["clean", "clean30", "obst", "tset3", "tset6", "tset12"] {
            let path = format!("{}/../../scenarios/{name}.json", env!("CARGO_MANIFEST_DIR"));
            let text = std::fs::read_to_string(&path).unwrap();
            let scene = SceneSpec::from_scenario_json(&text).unwrap();
            assert!(!scene.objects.is_empty(), "{name}");
        }
        let obst = std::fs::read_to_string(format!(
            "{}/../../scenarios/obst.json",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        let scene = SceneSpec::from_scenario_json(&obst).unwrap();
        assert!(scene.objects.iter().any(|o| !o.movable));
    }

    #[test]
    fn validation_names_the_field() {
        let mut scene = SceneSpec {
            table: Table {
                x_min: 0.0,
                x_max: 1.0,
                y_min: 0.0,
                y_max: 1.0,
            },
            objects: vec![ObjectSpec {
                id: "a".into(),
                class: String::new(),
                shape: Shape::Box {
                    length: -1.0,
                    width: 0.1,
                },
                pose: Pose2::new(0.5, 0.5, 0.0),
                movable: true,
                mass: 1.0,
                friction: 0.5,
                height: None,
                brightness: None,
            }],
        };
        let e = scene.validate().unwrap_err();
        assert_eq!(
            e.to_string(),
            "objects[0].shape.box.length: must be positive, got -1"
        );
        // A sliver (the fuzzer's 6.37e-322 m, a subnormal) is refused, not simulated.
        scene.objects[0].shape = Shape::Box {
            length: 6.37e-322,
            width: 0.12,
        };
        assert!(
            scene
                .validate()
                .unwrap_err()
                .to_string()
                .starts_with("objects[0].shape.box.length: must be at least 0.001 m"),
        );
        scene.objects[0].shape = Shape::Polygon {
            points: vec![[0.0, 0.0], [0.1, 0.0], [0.1, 1e-9], [0.0, 1e-9]],
        };
        assert!(
            scene
                .validate()
                .unwrap_err()
                .to_string()
                .starts_with("objects[0].shape.polygon.points: must be at least"),
        );
        scene.objects[0].shape = Shape::Box {
            length: 0.1,
            width: 0.1,
        };
        scene.objects[0].pose.x = f64::NAN;
        assert!(
            scene
                .validate()
                .unwrap_err()
                .to_string()
                .starts_with("objects[0].pose.x")
        );
        scene.objects[0].pose.x = 0.5;
        scene.objects.push(scene.objects[0].clone());
        assert!(
            scene
                .validate()
                .unwrap_err()
                .to_string()
                .contains("duplicate")
        );
    }

    #[test]
    fn pose_transforms_points() {
        let p = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let q = p.to_world([1.0, 0.0]);
        assert!((q[0] - 1.0).abs() < 1e-12 && (q[1] - 3.0).abs() < 1e-12);
    }
}
