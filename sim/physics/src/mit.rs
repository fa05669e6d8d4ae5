//! Replaying real pushes from the MIT push data set (Yu et al., IROS 2016; format described in
//! `data/mit-push/README.md`): each recorded tip path is run against the object in the sim and
//! the simulated final pose is compared with the recorded one, beside two baselines — "the
//! object stays put" and "the object moves rigidly with the tip, without turning".

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{PhysicsError, Result};
use crate::geometry::Outline;
use crate::geometry::wrap_angle;
use crate::scene::{ObjectSpec, Pose2, SceneSpec, Shape, Table, WorldSettings};
use crate::tip_path::{TipPath, TipWaypoint};
use crate::world::{StepBound, World};

pub use crate::calibration::{CALIBRATED_SURFACE_FRICTION, CALIBRATED_TIP_FRICTION};
/// Density used to derive an object's thickness from its mass and outline (steel), kg/m³.
pub const STEEL_DENSITY: f64 = 7850.0;

/// One object of the data set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MitShape {
    /// Closed outline in the object's own frame, meters (not necessarily convex).
    pub outline: Vec<[f64; 2]>,
    /// Mass, kg.
    pub mass: f64,
    /// Moment of inertia about the vertical axis, kg m² (informative; the sim derives it from
    /// a uniform density, which matches the data set's objects).
    #[serde(default)]
    pub inertia_z: Option<f64>,
}

/// One recorded push.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MitPush {
    /// Name of the pushed shape in [`MitDataset::shapes`].
    pub shape: String,
    /// Surface material (informative).
    #[serde(default)]
    pub surface: Option<String>,
    /// Nominal tip speed, mm/s (informative).
    #[serde(default)]
    pub speed_mm_s: Option<f64>,
    /// Object trajectory: rows `[t, x, y, yaw]`.
    pub object: Vec<[f64; 4]>,
    /// Tip trajectory: rows `[t, x, y, yaw]` (yaw meaningless).
    pub tip: Vec<[f64; 4]>,
}

/// A file of recorded pushes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MitDataset {
    /// Tip radius, meters.
    pub tip_radius: f64,
    /// The objects by name.
    pub shapes: BTreeMap<String, MitShape>,
    /// The pushes.
    pub pushes: Vec<MitPush>,
}

fn format_err(reason: impl Into<String>) -> PhysicsError {
    PhysicsError::Format {
        what: "MIT push data".into(),
        reason: reason.into(),
    }
}

impl MitDataset {
    /// Parses and checks a data-set file's JSON text (unknown fields are ignored).
    pub fn from_json(text: &str) -> Result<Self> {
        let d: MitDataset = serde_json::from_str(text).map_err(|e| format_err(e.to_string()))?;
        d.validate()?;
        Ok(d)
    }

    /// Checks: a positive tip radius, valid outlines and masses, every push naming a known
    /// shape with at least two finite object rows and one finite tip row.
    pub fn validate(&self) -> Result<()> {
        if !(self.tip_radius.is_finite() && self.tip_radius > 0.0) {
            return Err(format_err(format!(
                "tip_radius must be positive, got {}",
                self.tip_radius
            )));
        }
        for (name, s) in &self.shapes {
            Outline::new(&s.outline)
                .map_err(|r| format_err(format!("shapes.{name}.outline: {r}")))?;
            if !(s.mass.is_finite() && s.mass > 0.0) {
                return Err(format_err(format!(
                    "shapes.{name}.mass must be positive, got {}",
                    s.mass
                )));
            }
        }
        for (i, p) in self.pushes.iter().enumerate() {
            if !self.shapes.contains_key(&p.shape) {
                return Err(format_err(format!(
                    "pushes[{i}].shape: unknown shape {:?}",
                    p.shape
                )));
            }
            if p.object.len() < 2 || p.tip.is_empty() {
                return Err(format_err(format!(
                    "pushes[{i}]: needs object and tip rows"
                )));
            }
            if p.object
                .iter()
                .chain(&p.tip)
                .flatten()
                .any(|v| !v.is_finite())
            {
                return Err(format_err(format!("pushes[{i}]: non-finite value")));
            }
        }
        Ok(())
    }
}

/// Parameters of a replay.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReplayParams {
    /// Object–surface Coulomb friction.
    pub surface_friction: f64,
    /// Tip–object Coulomb friction.
    pub tip_friction: f64,
    /// Density giving each object's thickness from its mass and outline area, kg/m³.
    pub density: f64,
    /// Integration time step, seconds.
    pub dt: f64,
    /// Register each outline's heading to the motion-capture frame from the tips' starting
    /// contacts ([`outline_yaw_offset`]); off, outlines are used exactly as given.
    pub align_outlines: bool,
}

impl Default for ReplayParams {
    fn default() -> Self {
        Self {
            surface_friction: CALIBRATED_SURFACE_FRICTION,
            tip_friction: CALIBRATED_TIP_FRICTION,
            density: STEEL_DENSITY,
            dt: WorldSettings::default().dt,
            align_outlines: true,
        }
    }
}

/// Median and 90th percentile of the final-pose errors of a set of pushes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Median position error, mm.
    pub median_mm: f64,
    /// 90th-percentile position error, mm.
    pub p90_mm: f64,
    /// Median yaw error, degrees.
    pub median_deg: f64,
    /// 90th-percentile yaw error, degrees.
    pub p90_deg: f64,
}

/// The sim beside the two baselines, for one set of pushes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Number of pushes.
    pub pushes: usize,
    /// The simulator's errors.
    pub sim: ErrorStats,
    /// Errors of predicting that the object does not move.
    pub stay_put: ErrorStats,
    /// Errors of predicting that the object translates with the tip, without turning.
    pub rigid_tip: ErrorStats,
}

/// Final-pose errors of one push: position (mm) and yaw (degrees).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PushErrors {
    /// Simulated vs recorded.
    pub sim: [f64; 2],
    /// Start pose vs recorded.
    pub stay_put: [f64; 2],
    /// Start pose moved by the tip's displacement vs recorded.
    pub rigid_tip: [f64; 2],
}

/// The result of replaying a file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayReport {
    /// By shape name.
    pub per_shape: BTreeMap<String, Comparison>,
    /// All pushes pooled.
    pub overall: Comparison,
    /// Heading offset applied to each outline, degrees (0 without alignment).
    pub outline_yaw_offsets_deg: BTreeMap<String, f64>,
    /// Per push, in file order.
    pub pushes: Vec<PushErrors>,
}

/// The `q`-quantile (0..=1) with linear interpolation between order statistics.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (pos - lo as f64) * (v[hi] - v[lo])
}

fn stats(errors: &[[f64; 2]]) -> ErrorStats {
    let mm: Vec<f64> = errors.iter().map(|e| e[0]).collect();
    let deg: Vec<f64> = errors.iter().map(|e| e[1]).collect();
    ErrorStats {
        median_mm: quantile(&mm, 0.5),
        p90_mm: quantile(&mm, 0.9),
        median_deg: quantile(&deg, 0.5),
        p90_deg: quantile(&deg, 0.9),
    }
}

fn compare(errors: &[PushErrors]) -> Comparison {
    let pick = |f: fn(&PushErrors) -> [f64; 2]| stats(&errors.iter().map(f).collect::<Vec<_>>());
    Comparison {
        pushes: errors.len(),
        sim: pick(|e| e.sim),
        stay_put: pick(|e| e.stay_put),
        rigid_tip: pick(|e| e.rigid_tip),
    }
}

fn pose_error(predicted: Pose2, actual: Pose2) -> [f64; 2] {
    [
        1000.0 * (predicted.x - actual.x).hypot(predicted.y - actual.y),
        wrap_angle(predicted.theta - actual.theta)
            .abs()
            .to_degrees(),
    ]
}

fn row_pose(r: &[f64; 4]) -> Pose2 {
    Pose2::new(r[1], r[2], r[3])
}

/// The heading offset (radians) that best registers a shape's outline to the recorded object
/// frame, judged only by the pushes' starting configurations: at the start of each push the tip
/// touches the object, so the tip's centre should lie one tip radius outside the outline, and
/// never inside it. Searches offsets in 0.5° steps for the smallest mean contact gap (a start
/// inside the object counting three times); keeps 0 unless that halves the mean gap and
/// improves it by more than 1.5 mm, so that outlines that fit as given stay as given.
pub fn outline_yaw_offset(dataset: &MitDataset, shape: &str) -> f64 {
    let Some(s) = dataset.shapes.get(shape) else {
        return 0.0;
    };
    let Ok(outline) = Outline::new(&s.outline) else {
        return 0.0;
    };
    let starts: Vec<[f64; 2]> = dataset
        .pushes
        .iter()
        .filter(|p| p.shape == shape)
        .map(|p| {
            let o = row_pose(&p.object[0]);
            let (sn, c) = o.theta.sin_cos();
            let (dx, dy) = (p.tip[0][1] - o.x, p.tip[0][2] - o.y);
            [c * dx + sn * dy, -sn * dx + c * dy]
        })
        .collect();
    if starts.is_empty() {
        return 0.0;
    }
    let cost = |a: f64| {
        let o = outline.rotated(a);
        starts
            .iter()
            .map(|&p| {
                let d = o.boundary_distance(p);
                if o.contains(p) {
                    3.0 * (d + dataset.tip_radius)
                } else {
                    (d - dataset.tip_radius).abs()
                }
            })
            .sum::<f64>()
            / starts.len() as f64
    };
    let (best, best_cost) = (0..720)
        .map(|k| (k as f64 * 0.5).to_radians())
        .map(|a| (a, cost(a)))
        .fold(
            (0.0, f64::INFINITY),
            |acc, x| if x.1 < acc.1 { x } else { acc },
        );
    let as_given = cost(0.0);
    if as_given - best_cost > 0.0015 && best_cost < 0.5 * as_given {
        wrap_angle(best)
    } else {
        0.0
    }
}

/// Replays one push and returns the simulated final pose of the object.
pub fn replay_push(
    dataset: &MitDataset,
    push: &MitPush,
    params: &ReplayParams,
    yaw_offset: f64,
) -> Result<Pose2> {
    let s = dataset
        .shapes
        .get(&push.shape)
        .ok_or_else(|| format_err(format!("unknown shape {:?}", push.shape)))?;
    let outline = Outline::new(&s.outline)
        .map_err(format_err)?
        .rotated(yaw_offset);
    let height = s.mass / (params.density * outline.area());
    let start = row_pose(&push.object[0]);
    let scene = SceneSpec {
        table: Table {
            x_min: start.x - 1.0,
            x_max: start.x + 1.0,
            y_min: start.y - 1.0,
            y_max: start.y + 1.0,
        },
        objects: vec![ObjectSpec {
            id: push.shape.clone(),
            class: push.shape.clone(),
            shape: Shape::Polygon {
                points: outline.points().to_vec(),
            },
            pose: start,
            movable: true,
            mass: s.mass,
            friction: params.surface_friction,
            height: Some(height),
            brightness: None,
        }],
    };
    let settings = WorldSettings {
        pusher_radius: dataset.tip_radius,
        tip_friction: params.tip_friction,
        dt: params.dt,
        ..WorldSettings::default()
    };
    let mut world = World::new(scene, settings, &StepBound::UNBOUNDED)?;
    // The tip's rows, with times made strictly increasing (duplicated samples dropped).
    let mut waypoints: Vec<TipWaypoint> = Vec::with_capacity(push.tip.len());
    for r in &push.tip {
        if waypoints.last().is_none_or(|w| r[0] > w.t) {
            waypoints.push(TipWaypoint {
                t: r[0].max(0.0),
                x: r[1],
                y: r[2],
            });
        }
    }
    let path = TipPath {
        waypoints,
        height: Some(height / 2.0),
    };
    world.apply_tip_path(&path, None, &StepBound::UNBOUNDED)?;
    world.true_pose(&push.shape)
}

/// Replays every push of a data set (in parallel over the available cores; the result does not
/// depend on the number of threads) and gathers the error statistics.
pub fn replay(dataset: &MitDataset, params: &ReplayParams) -> Result<ReplayReport> {
    let offsets: BTreeMap<String, f64> = dataset
        .shapes
        .keys()
        .map(|name| {
            let a = if params.align_outlines {
                outline_yaw_offset(dataset, name)
            } else {
                0.0
            };
            (name.clone(), a)
        })
        .collect();
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .max(1);
    let n = dataset.pushes.len();
    let mut results: Vec<Option<Result<Pose2>>> = vec![None; n];
    std::thread::scope(|scope| {
        let chunk = n.div_ceil(threads).max(1);
        for (k, slot) in results.chunks_mut(chunk).enumerate() {
            let offsets = &offsets;
            scope.spawn(move || {
                for (j, out) in slot.iter_mut().enumerate() {
                    let push = &dataset.pushes[k * chunk + j];
                    *out = Some(replay_push(dataset, push, params, offsets[&push.shape]));
                }
            });
        }
    });
    let mut pushes = Vec::with_capacity(n);
    for (push, result) in dataset.pushes.iter().zip(results) {
        let sim = result.unwrap_or_else(|| Err(format_err("replay thread did not run")))?;
        let start = row_pose(&push.object[0]);
        let end = row_pose(&push.object[push.object.len() - 1]);
        let (t0, t1) = (push.tip[0], push.tip[push.tip.len() - 1]);
        let rigid = Pose2::new(
            start.x + t1[1] - t0[1],
            start.y + t1[2] - t0[2],
            start.theta,
        );
        pushes.push(PushErrors {
            sim: pose_error(sim, end),
            stay_put: pose_error(start, end),
            rigid_tip: pose_error(rigid, end),
        });
    }
    let mut by_shape: BTreeMap<String, Vec<PushErrors>> = BTreeMap::new();
    for (push, e) in dataset.pushes.iter().zip(&pushes) {
        by_shape.entry(push.shape.clone()).or_default().push(*e);
    }
    Ok(ReplayReport {
        per_shape: by_shape
            .iter()
            .map(|(k, v)| (k.clone(), compare(v)))
            .collect(),
        overall: compare(&pushes),
        outline_yaw_offsets_deg: offsets
            .into_iter()
            .map(|(k, a)| (k, a.to_degrees()))
            .collect(),
        pushes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data_path() -> String {
        format!(
            "{}/../../data/mit-push/abs-train.json",
            env!("CARGO_MANIFEST_DIR")
        )
    }

    #[test]
    fn quantiles_interpolate() {
        let v = [4.0, 1.0, 3.0, 2.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert!((quantile(&v, 0.9) - 4.6).abs() < 1e-12);
        assert!(quantile(&[], 0.5).is_nan());
    }

    /// A synthetic file: a square pushed straight through its centre by 3 cm, recorded as if
    /// the object followed the tip rigidly.
    fn synthetic(outline: Vec<[f64; 2]>) -> MitDataset {
        let mut tip = Vec::new();
        let mut object = Vec::new();
        for k in 0..=50 {
            let t = k as f64 * 0.02;
            let s = (t * 0.03).min(0.03);
            tip.push([t, -0.05 - 0.005 + s, 0.0, 0.0]);
            object.push([t, 0.0 + (s - 0.0).max(0.0), 0.0, 0.0]);
        }
        MitDataset {
            tip_radius: 0.005,
            shapes: BTreeMap::from([(
                "sq".to_string(),
                MitShape {
                    outline,
                    mass: 0.5,
                    inertia_z: None,
                },
            )]),
            pushes: vec![MitPush {
                shape: "sq".into(),
                surface: None,
                speed_mm_s: Some(30.0),
                object,
                tip,
            }],
        }
    }

    #[test]
    fn straight_central_push_is_reproduced_and_beats_staying_put() {
        let d = synthetic(vec![
            [-0.05, -0.05],
            [0.05, -0.05],
            [0.05, 0.05],
            [-0.05, 0.05],
        ]);
        let r = replay(&d, &ReplayParams::default()).unwrap();
        let c = r.overall;
        assert!(c.sim.median_mm < 3.0, "{c:?}");
        assert!(c.sim.median_deg < 1.0, "{c:?}");
        assert!((c.stay_put.median_mm - 30.0).abs() < 0.5, "{c:?}");
        assert_eq!(r.outline_yaw_offsets_deg["sq"], 0.0);
    }

    #[test]
    fn non_convex_outlines_replay_too() {
        // A U shape opening toward +x; the tip pushes its closed -x side.
        let d = synthetic(vec![
            [-0.05, -0.05],
            [0.05, -0.05],
            [0.05, -0.02],
            [0.0, -0.02],
            [0.0, 0.02],
            [0.05, 0.02],
            [0.05, 0.05],
            [-0.05, 0.05],
        ]);
        let r = replay(&d, &ReplayParams::default()).unwrap();
        assert!(r.overall.sim.median_mm < 5.0, "{:?}", r.overall);
    }

    #[test]
    fn alignment_recovers_a_rotated_outline() {
        // A 2:1 rectangle whose outline is given turned by 90°: the tip starts 5 mm outside the
        // real -x face (at x = -0.1), which lies inside the turned outline's extent.
        let mut d = synthetic(vec![[-0.05, -0.1], [0.05, -0.1], [0.05, 0.1], [-0.05, 0.1]]);
        for r in &mut d.pushes[0].tip {
            r[1] -= 0.05;
        }
        let a = outline_yaw_offset(&d, "sq").to_degrees();
        assert!((a.abs() - 90.0).abs() < 1.0, "{a}");
    }

    #[test]
    fn reads_the_project_file() {
        let text = std::fs::read_to_string(data_path()).unwrap();
        let d = MitDataset::from_json(&text).unwrap();
        assert_eq!(d.pushes.len(), 50);
        assert_eq!(d.shapes.len(), 4);
        assert!(MitDataset::from_json("{\"tip_radius\": 1}").is_err());
    }

    #[test]
    fn the_sim_reproduces_the_recorded_pushes() {
        // The 50 real pushes: measured here at 2.0 mm / 2.3 degrees median final-pose error, against
        // 28-35 mm and 16 degrees for the baselines. The bounds leave room for integrator and
        // platform differences, not for a sim that stopped matching reality.
        let text = std::fs::read_to_string(data_path()).unwrap();
        let d = MitDataset::from_json(&text).unwrap();
        let r = replay(&d, &ReplayParams::default()).unwrap();
        let o = r.overall;
        assert_eq!(o.pushes, 50);
        assert!(
            o.sim.median_mm < 4.0 && o.sim.median_deg < 4.0,
            "{:?}",
            o.sim
        );
        assert!(o.sim.p90_mm < 15.0, "{:?}", o.sim);
        // Far better than not modelling the push at all, or than a rigid grip on the tip.
        assert!(o.sim.median_mm < 0.25 * o.stay_put.median_mm, "{o:?}");
        assert!(o.sim.median_mm < 0.25 * o.rigid_tip.median_mm, "{o:?}");
        for (shape, c) in &r.per_shape {
            assert!(c.sim.median_mm < 8.0, "{shape}: {:?}", c.sim);
        }
    }
}
