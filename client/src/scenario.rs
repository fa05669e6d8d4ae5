//! The scenario format `tabletop-scenario/1` (see scenarios/README.md) and model files, read
//! into wire messages.

use crate::output::strip_bom;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
pub use taskspace_domain::scenario::{PhysicsSpec, ScenarioObject as ObjectSpec};
pub use taskspace_domain::{Pose, Shape, Table};
use taskspace_proto::v1;

/// A scenario file.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct Scenario {
    /// Must be `tabletop-scenario/1`.
    pub format: String,
    /// Short name (`tset6`).
    pub name: String,
    /// One line on what it is.
    #[serde(default)]
    pub summary: String,
    /// The table.
    pub table: Table,
    /// Objects and obstacles.
    pub objects: Vec<ObjectSpec>,
    /// The objective.
    pub objective: ObjectiveSpec,
    /// By class, then primitive name: the reference models.
    #[serde(default)]
    pub reference_models: BTreeMap<String, BTreeMap<String, GaussianSpec>>,
    /// The paper's statistics, where there are some.
    #[serde(default)]
    pub paper: Option<serde_json::Value>,
}

/// `objective`.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct ObjectiveSpec {
    /// The weighted terms (Eq. 6).
    pub terms: Vec<TermSpec>,
}

/// `objective.terms[]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct TermSpec {
    /// `spread`, `distance`, `centroid` or `align` (Eq. 1–3).
    pub kind: String,
    /// Selectors: `*`, `class:NAME`, `id:NAME`.
    pub select: Vec<String>,
    /// The term's weight.
    pub weight: f64,
    #[serde(default)]
    /// The point distance and centroid terms pull toward (default: the table's centre).
    pub target: Option<PointSpec>,
    #[serde(default)]
    /// The symmetry period of an align term, rad.
    pub period: Option<f64>,
}

/// A point `{x, y}`.
#[derive(Clone, Copy, Debug, Deserialize, Serialize)]
pub struct PointSpec {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
}

/// A Gaussian over `[dx, dy, dtheta]`: mean and either std or full covariance.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct GaussianSpec {
    /// Mean displacement (dx, dy, dθ) in the object's frame (Eq. 9).
    pub mean: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    /// Per-component standard deviation, when no covariance is given.
    pub std: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    /// Full covariance (Eq. 10).
    pub covariance: Option<[[f64; 3]; 3]>,
    #[serde(default)]
    /// Pushes behind the estimate.
    pub samples: u64,
}

/// A model file: per object id (or class), per primitive name, a Gaussian.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
pub struct ModelsFile {
    /// Models keyed by object id.
    #[serde(default)]
    pub objects: BTreeMap<String, BTreeMap<String, GaussianSpec>>,
    /// Models keyed by class.
    #[serde(default)]
    pub classes: BTreeMap<String, BTreeMap<String, GaussianSpec>>,
}

/// Errors reading scenario and model files.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("reading {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        source: std::io::Error,
    },
    /// The file is not valid JSON of the format.
    #[error("parsing {path}: {source}")]
    Json {
        /// The file.
        path: String,
        /// What went wrong.
        source: serde_json::Error,
    },
    /// Something in it is not of the format.
    #[error("{path}: {reason}")]
    Format {
        /// The file, or the field within it.
        path: String,
        /// What is wrong.
        reason: String,
    },
}

impl Scenario {
    /// Reads a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: p.clone(),
            source,
        })?;
        Self::from_json(&text, &p)
    }

    /// Reads a scenario from its JSON text (a leading byte-order mark is dropped); `origin`
    /// names it in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let s: Scenario =
            serde_json::from_str(strip_bom(text)).map_err(|source| ScenarioError::Json {
                path: origin.to_string(),
                source,
            })?;
        if s.format != "tabletop-scenario/1" {
            return Err(ScenarioError::Format {
                path: origin.to_string(),
                reason: format!("format {:?} is not tabletop-scenario/1", s.format),
            });
        }
        Ok(s)
    }

    /// The scene as the wire carries it, with the objects at `poses` where given (by id).
    pub fn scene(&self, poses: Option<&BTreeMap<String, Pose>>) -> v1::Scene {
        let t = self.table;
        v1::Scene {
            table: Some(v1::Table {
                x_min: t.x_min,
                x_max: t.x_max,
                y_min: t.y_min,
                y_max: t.y_max,
            }),
            objects: self
                .objects
                .iter()
                .map(|o| {
                    let p = poses.and_then(|m| m.get(&o.id)).copied().unwrap_or(o.pose);
                    v1::Object {
                        id: o.id.clone(),
                        class_name: o.class.clone(),
                        shape: Some(shape_to(&o.shape)),
                        pose: Some(v1::Pose2 {
                            x: p.x,
                            y: p.y,
                            theta: p.theta,
                        }),
                        movable: o.movable,
                        physics: o.physics.map(|ph| v1::Physics {
                            mass: ph.mass,
                            friction: ph.friction,
                            brightness: ph.brightness,
                        }),
                    }
                })
                .collect(),
        }
    }

    /// The planner's request for this scenario — the one place a `PlanRequest` is built from a
    /// scenario: its scene (with `poses` replacing the file's where given), its objective,
    /// `models` and `options`, and no kept target.
    pub fn plan_request(
        &self,
        models: Vec<v1::ActionModel>,
        poses: Option<&BTreeMap<String, Pose>>,
        options: Option<v1::PlannerOptions>,
    ) -> v1::PlanRequest {
        v1::PlanRequest {
            scene: Some(self.scene(poses)),
            objective: Some(self.objective()),
            models,
            options,
            target_poses: Vec::new(),
            warm_start: Vec::new(),
        }
    }

    /// The objective as the wire carries it. Unknown kinds become TERM_KIND_UNSPECIFIED, which
    /// the server rejects by field.
    pub fn objective(&self) -> v1::Objective {
        v1::Objective {
            terms: self
                .objective
                .terms
                .iter()
                .map(|t| v1::Term {
                    kind: match t.kind.as_str() {
                        "spread" => v1::TermKind::Spread,
                        "distance" => v1::TermKind::Distance,
                        "centroid" => v1::TermKind::Centroid,
                        "align" => v1::TermKind::Align,
                        _ => v1::TermKind::Unspecified,
                    } as i32,
                    select: t.select.clone(),
                    weight: t.weight,
                    target: t.target.map(|p| v1::Point2 { x: p.x, y: p.y }),
                    period: t.period,
                })
                .collect(),
        }
    }

    /// The scenario's reference models, by class.
    pub fn reference_models(&self) -> Result<Vec<v1::ActionModel>, ScenarioError> {
        let file = ModelsFile {
            objects: BTreeMap::new(),
            classes: self.reference_models.clone(),
        };
        file.to_wire(&self.name)
    }
}

fn shape_to(s: &Shape) -> v1::Shape {
    let kind = match s {
        Shape::Disk { radius } => v1::shape::Kind::Disk(v1::Disk { radius: *radius }),
        Shape::Box { length, width } => v1::shape::Kind::Box(v1::Box {
            length: *length,
            width: *width,
        }),
        Shape::Polygon { points } => v1::shape::Kind::Polygon(v1::Polygon {
            points: points
                .iter()
                .map(|p| v1::Point2 { x: p[0], y: p[1] })
                .collect(),
        }),
    };
    v1::Shape { kind: Some(kind) }
}

impl ModelsFile {
    /// The mean displacement of `primitive` for object `id` of class `class`: its own model
    /// first, else its class's.
    pub fn mean_of(&self, id: &str, class: &str, primitive: &str) -> Option<[f64; 3]> {
        self.objects
            .get(id)
            .and_then(|t| t.get(primitive))
            .or_else(|| self.classes.get(class).and_then(|t| t.get(primitive)))
            .map(|g| g.mean)
    }

    /// Checks every mean, std and covariance entry is finite, so the file never carries a
    /// JSON `null` (serde_json writes NaN and infinities as `null`, which no reader takes
    /// back); `origin` names where the models came from in the error.
    pub fn check_finite(&self, origin: &str) -> Result<(), ScenarioError> {
        let tables = [("objects", &self.objects), ("classes", &self.classes)];
        for (part, table) in tables {
            for (key, prims) in table {
                for (name, g) in prims {
                    let values = g.mean.iter().chain(g.std.iter().flatten());
                    let mut values = values.chain(g.covariance.iter().flatten().flatten());
                    if let Some(v) = values.find(|v| !v.is_finite()) {
                        return Err(ScenarioError::Format {
                            path: format!("{origin}: {part}.{key}.{name}"),
                            reason: format!("the model holds {v}, which JSON cannot carry"),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<ModelsFile, ScenarioError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: p.clone(),
            source,
        })?;
        Self::from_json(&text, &p)
    }

    /// Reads models from their JSON text; `origin` names them in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<ModelsFile, ScenarioError> {
        serde_json::from_str(strip_bom(text)).map_err(|source| ScenarioError::Json {
            path: origin.to_string(),
            source,
        })
    }

    /// The models as the wire carries them; `origin` names the file in errors.
    pub fn to_wire(&self, origin: &str) -> Result<Vec<v1::ActionModel>, ScenarioError> {
        let keyed = self
            .objects
            .iter()
            .map(|(k, v)| (v1::action_model::Key::ObjectId(k.clone()), v))
            .chain(
                self.classes
                    .iter()
                    .map(|(k, v)| (v1::action_model::Key::ClassName(k.clone()), v)),
            );
        keyed
            .map(|(key, prims)| {
                let primitives = prims
                    .iter()
                    .map(|(name, g)| primitive_model_to(origin, name, g))
                    .collect::<Result<_, _>>()?;
                Ok(v1::ActionModel {
                    key: Some(key),
                    primitives,
                })
            })
            .collect()
    }
}

fn primitive_model_to(
    origin: &str,
    name: &str,
    g: &GaussianSpec,
) -> Result<v1::PrimitiveModel, ScenarioError> {
    let p = taskspace_core::Primitive::from_name(name).ok_or_else(|| ScenarioError::Format {
        path: origin.to_string(),
        reason: format!("unknown primitive {name:?}"),
    })?;
    let d = |v: [f64; 3]| v1::Displacement {
        dx: v[0],
        dy: v[1],
        dtheta: v[2],
    };
    Ok(v1::PrimitiveModel {
        primitive: taskspace_proto::models::primitive_to(p) as i32,
        mean: Some(d(g.mean)),
        covariance: g
            .covariance
            .map(|c| c.iter().flatten().copied().collect())
            .unwrap_or_default(),
        std: g.std.map(d),
        samples: g.samples,
    })
}

/// The reference optimum of each scenario (`scenarios/reference.json`).
#[derive(Clone, Copy, Debug, Deserialize)]
pub struct Reference {
    /// The objective at the start.
    pub c_init: f64,
    /// The best known constrained optimum, ignoring reachability.
    pub c_opt: f64,
}

/// Reads `reference.json`.
pub fn load_references(path: &Path) -> Result<BTreeMap<String, Reference>, ScenarioError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: p.clone(),
        source,
    })?;
    serde_json::from_str(strip_bom(&text)).map_err(|source| ScenarioError::Json { path: p, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> Vec<std::path::PathBuf> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "json"))
            .filter(|p| p.file_name().is_some_and(|n| n != "reference.json"))
            .collect();
        files.sort();
        files
    }

    #[test]
    fn every_shipped_scenario_reads_with_its_reference_and_models() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let refs = load_references(&dir.join("reference.json")).unwrap();
        let files = shipped();
        assert_eq!(files.len(), 6, "{files:?}");
        for f in files {
            let s = Scenario::load(&f).unwrap();
            let r = &refs[&s.name];
            assert!(
                r.c_opt <= r.c_init,
                "{}: the optimum is no costlier",
                s.name
            );
            let models = s.reference_models().unwrap();
            assert!(!models.is_empty(), "{}: reference models", s.name);
            // The wire scene keeps every object, with its pose.
            let scene = s.scene(None);
            assert_eq!(scene.objects.len(), s.objects.len());
            assert_eq!(scene.objects[0].pose.unwrap().x, s.objects[0].pose.x);
        }
    }

    #[test]
    fn a_file_of_another_format_or_broken_json_is_refused_by_name() {
        let text = std::fs::read_to_string(&shipped()[0]).unwrap();
        let other = text.replace("tabletop-scenario/1", "tabletop-scenario/2");
        let e = Scenario::from_json(&other, "x.json")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x.json") && e.contains("tabletop-scenario/2"),
            "{e}"
        );
        let e = Scenario::from_json("{", "y.json").unwrap_err().to_string();
        assert!(e.contains("y.json"), "{e}");
    }

    #[test]
    fn poses_given_by_id_replace_the_file_s() {
        let s = Scenario::load(&shipped()[0]).unwrap();
        let id = s.objects[0].id.clone();
        let moved = BTreeMap::from([(
            id,
            Pose {
                x: 0.123,
                y: 0.456,
                theta: 0.5,
            },
        )]);
        let scene = s.scene(Some(&moved));
        let p = scene.objects[0].pose.unwrap();
        assert_eq!((p.x, p.y, p.theta), (0.123, 0.456, 0.5));
        assert_eq!(scene.objects[1].pose.unwrap().x, s.objects[1].pose.x);
    }

    #[test]
    fn a_model_with_a_non_finite_entry_is_refused_rather_than_written_as_null() {
        let mut g = crate::learn::welford::RunningGaussian::new();
        g.push([1e300, 0.0, 0.0]);
        g.push([-1e300, 0.0, 0.0]);
        let key = ("eraser".to_string(), "push+x".to_string());
        let file = crate::learn::models_file(&BTreeMap::from([(key, g)]));
        assert!(serde_json::to_string(&file).unwrap().contains("null"));
        let e = file.check_finite("m.json").unwrap_err().to_string();
        assert!(e.contains("m.json: objects.eraser.push+x"), "{e}");
    }
}
