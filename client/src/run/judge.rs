//! The loop's own judgement of a state, with the planner core and the learned models: the
//! objective, the constraints (with the feedback clearance), and one-push predictions (Eq. 7).
//! The loop uses it to re-predict the remaining plan from each observed state, which needs no
//! round trip to the planner.

use crate::scenario::Scenario;
use std::collections::BTreeMap;
use taskspace_core::fraction::best_partial;
use taskspace_core::track::{off_path, toward};
use taskspace_core::{Action, Pose, Primitive, Problem};
use taskspace_proto::{PlanJob, v1};

/// The scenario's problem with the learned models.
pub struct Judge {
    problem: Problem,
    /// The least fraction of a push the loop may execute.
    min_fraction: f64,
}

/// A push the loop may execute: what, how far, and where it is predicted to end.
#[derive(Clone, Debug, PartialEq)]
pub struct Push {
    pub object: String,
    pub primitive: Primitive,
    /// The share of the primitive's full push, in (0, 1].
    pub fraction: f64,
    /// The pushed object's predicted pose after the push.
    pub predicted: Pose,
}

impl Judge {
    /// The judge of `request` (the loop's first plan request: scene, objective, models and
    /// clearance).
    pub fn new(request: &v1::PlanRequest) -> anyhow::Result<Judge> {
        let job = PlanJob::try_from(request)?;
        Ok(Judge {
            problem: job.problem,
            min_fraction: job.options.min_fraction,
        })
    }

    /// The cheapest minimum of the objective that DIRECTGD from `observed` and basin hopping
    /// (8 relocations per object, seeded by `seed`) find within `budget` — the planner's own
    /// "known minimum", reachable or not: a first plan that ends well short of it was cut off
    /// before it found the way there.
    pub fn known_minimum(
        &self,
        observed: &BTreeMap<String, Pose>,
        budget: std::time::Duration,
        seed: u64,
    ) -> f64 {
        use rand::SeedableRng;
        let deadline = std::time::Instant::now() + budget;
        let stop = || std::time::Instant::now() >= deadline;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let hops = 8 * self.problem.objects();
        let from = self.poses(observed);
        taskspace_core::planner::restart::cheapest_minimum(
            &self.problem,
            &from,
            hops,
            &mut rng,
            &stop,
        )
    }

    /// Makes every push the judge proposes keep `clearance` (m) from edges and other objects,
    /// instead of the plans' clearance it was built with.
    pub fn set_clearance(&mut self, clearance: f64) {
        self.problem.set_clearance(clearance);
    }

    /// What an observation stands for: the observed poses with every violation of Eq. 4 no
    /// deeper than `tolerance` (m, the camera's noise) undone by the smallest moves (the core's
    /// [`taskspace_core::estimate`]); the observation itself when it is valid or a violation is
    /// deeper.
    pub fn estimate(
        &self,
        observed: &BTreeMap<String, Pose>,
        tolerance: f64,
    ) -> BTreeMap<String, Pose> {
        let poses = self.poses(observed);
        let Some(estimate) = taskspace_core::estimate(&self.problem.constraints, &poses, tolerance)
        else {
            return observed.clone();
        };
        let mut out = observed.clone();
        for (object, pose) in self.problem.scene.objects.iter().zip(estimate) {
            if let Some(p) = out.get_mut(&object.id) {
                *p = pose;
            }
        }
        out
    }

    /// The poses in the problem's object order; objects not observed keep their start pose.
    fn poses(&self, observed: &BTreeMap<String, Pose>) -> Vec<Pose> {
        self.problem
            .scene
            .objects
            .iter()
            .zip(&self.problem.start.poses)
            .map(|(o, start)| observed.get(&o.id).map_or(*start, |p| *p))
            .collect()
    }

    fn index(&self, id: &str) -> Option<usize> {
        self.problem.scene.objects.iter().position(|o| o.id == id)
    }

    /// The objective at `observed`.
    pub fn cost(&self, observed: &BTreeMap<String, Pose>) -> f64 {
        self.problem.objective.cost(&self.poses(observed))
    }

    /// True when `observed` satisfies the constraints (Eq. 4).
    pub fn valid(&self, observed: &BTreeMap<String, Pose>) -> bool {
        self.problem.constraints.is_valid(&self.poses(observed))
    }

    /// The ids of the objects in a broken constraint.
    pub fn culprits(&self, observed: &BTreeMap<String, Pose>) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for v in self.problem.constraints.violations(&self.poses(observed)) {
            let objects = match v {
                taskspace_core::Violation::OffTable { object } => vec![object],
                taskspace_core::Violation::Overlap { object, other } => match other {
                    taskspace_core::Other::Object(j) => vec![object, j],
                    taskspace_core::Other::Obstacle(_) => vec![object],
                },
            };
            for i in objects {
                let id = &self.problem.scene.objects[i].id;
                if !out.contains(id) {
                    out.push(id.clone());
                }
            }
        }
        out
    }

    /// Where a push of `fraction` of `primitive` moves `object` from its observed pose.
    pub fn predict(
        &self,
        observed: &BTreeMap<String, Pose>,
        object: &str,
        primitive: Primitive,
        fraction: f64,
    ) -> Option<Pose> {
        let i = self.index(object)?;
        let p =
            self.problem.models[i].predict_fraction(&self.poses(observed)[i], primitive, fraction);
        Some(spec(&p))
    }

    /// A push of an object in a broken constraint whose predicted end is a valid state, the
    /// cheapest such: `(object, primitive)`.
    pub fn recovery_push(
        &self,
        scenario: &Scenario,
        observed: &BTreeMap<String, Pose>,
    ) -> Option<(String, Primitive)> {
        let mut best: Option<(f64, String, Primitive)> = None;
        for id in self.culprits(observed) {
            if !scenario.objects.iter().any(|o| o.id == id && o.movable) {
                continue;
            }
            for p in Primitive::ALL {
                let Some(to) = self.predict(observed, &id, p, 1.0) else {
                    continue;
                };
                let mut trial = observed.clone();
                trial.insert(id.clone(), to);
                let cost = self.cost(&trial);
                if self.valid(&trial) && best.as_ref().is_none_or(|b| cost < b.0) {
                    best = Some((cost, id.clone(), p));
                }
            }
        }
        best.map(|(_, id, p)| (id, p))
    }

    /// The shortest push that parts the objects `observed` shows in a broken constraint: for
    /// each movable culprit and primitive, the least fraction (in tenths, from the least the
    /// loop may execute) whose predicted end is a valid state; of those, the one that raises
    /// the cost least, with the cost it predicts. Objects the sim has pushed into contact read
    /// as a hair's overlap under the camera's noise; this moves one of them clear by a few
    /// millimetres rather than a whole push. `None` when no push of at most a whole one mends
    /// the state.
    pub fn separation(
        &self,
        scenario: &Scenario,
        observed: &BTreeMap<String, Pose>,
    ) -> Option<(Push, f64)> {
        let mut best: Option<(f64, Push)> = None;
        let fractions = (1..=10)
            .map(|k| k as f64 / 10.0)
            .filter(|f| *f >= self.min_fraction - 1e-12);
        for id in self.culprits(observed) {
            if !scenario.objects.iter().any(|o| o.id == id && o.movable) {
                continue;
            }
            for p in Primitive::ALL {
                let parted = fractions.clone().find_map(|f| {
                    let to = self.predict(observed, &id, p, f)?;
                    let mut trial = observed.clone();
                    trial.insert(id.clone(), to);
                    self.valid(&trial).then(|| (f, to, self.cost(&trial)))
                });
                let Some((fraction, predicted, cost)) = parted else {
                    continue;
                };
                if best.as_ref().is_none_or(|b| cost < b.0) {
                    let push = Push {
                        object: id.clone(),
                        primitive: p,
                        fraction,
                        predicted,
                    };
                    best = Some((cost, push));
                }
            }
        }
        best.map(|(cost, push)| (push, cost))
    }

    /// How far `object`'s observed pose is from `waypoint`, in pushes (the core's
    /// [`off_path`]); infinite for an unknown object.
    pub fn off_path(
        &self,
        observed: &BTreeMap<String, Pose>,
        object: &str,
        waypoint: &Pose,
    ) -> f64 {
        self.index(object).map_or(f64::INFINITY, |i| {
            off_path(&self.problem, i, &self.poses(observed)[i], waypoint)
        })
    }

    /// Feedback toward a waypoint (the core's [`toward`]): of the valid pushes of `object` from
    /// its observed pose — each primitive at the fraction of its length that lands nearest —
    /// the one whose prediction lands nearest `waypoint` (a world pose the plan predicted),
    /// with its distance from the waypoint in pushes (position over the object's longest push,
    /// plus turn over its largest turn). `None` when no push is valid.
    pub fn track(
        &self,
        observed: &BTreeMap<String, Pose>,
        object: &str,
        waypoint: &Pose,
    ) -> Option<(Push, f64)> {
        let i = self.index(object)?;
        let t = toward(
            &self.problem,
            &self.poses(observed),
            i,
            waypoint,
            self.min_fraction,
        )?;
        Some((self.push(t.action, &t.to), t.off))
    }

    fn push(&self, action: Action, to: &Pose) -> Push {
        Push {
            object: self.problem.scene.objects[action.object].id.clone(),
            primitive: action.primitive,
            fraction: action.fraction,
            predicted: spec(to),
        }
    }

    /// Closed-loop descent on the objective: the first push of the best sequence of one or two
    /// valid pushes (any objects) from `observed`, by predicted cost, with its predicted
    /// gain. The first push may be shortened to the fraction that lowers the cost most; two
    /// whole pushes find pairs one push cannot (a turn and a counter-turn). The first push
    /// must not raise the predicted cost, so a run stopped between the two is no worse. `None`
    /// when nothing lowers the predicted cost.
    pub fn descent(&self, observed: &BTreeMap<String, Pose>) -> Option<(Push, f64)> {
        let poses = self.poses(observed);
        let now = self.problem.objective.cost(&poses);
        let mut best: Option<(Action, Pose, f64)> = None;
        let mut consider = |first: Action, to: Pose, cost: f64| {
            if cost < now - 1e-12 && best.is_none_or(|b| cost < b.2) {
                best = Some((first, to, cost));
            }
        };
        for (first, to) in self.valid_pushes(&poses) {
            let mut one = poses.clone();
            one[first.object] = to;
            let after_one = self.problem.objective.cost(&one);
            if after_one > now {
                continue;
            }
            consider(first, to, after_one);
            for (second, to2) in self.valid_pushes(&one) {
                let mut two = one.clone();
                two[second.object] = to2;
                consider(first, to, self.problem.objective.cost(&two));
            }
        }
        for (first, to) in self.shortened_pushes(&poses) {
            let mut one = poses.clone();
            one[first.object] = to;
            consider(first, to, self.problem.objective.cost(&one));
        }
        best.map(|(a, to, cost)| (self.push(a, &to), now - cost))
    }

    /// The push, shortened to stop short of whatever blocks it, that lowers the predicted cost
    /// most, with its gain: for each object and primitive whose whole push is not valid, the
    /// longest valid fraction (halving the step down to the least fraction). Descent skips
    /// these — an object nearly against a wall has no whole push toward it — and the retreat,
    /// which must get back under the start's cost, needs them. `None` when none lowers it.
    pub fn shortened_descent(&self, observed: &BTreeMap<String, Pose>) -> Option<(Push, f64)> {
        let poses = self.poses(observed);
        let now = self.problem.objective.cost(&poses);
        let mut best: Option<(Action, Pose, f64)> = None;
        for object in 0..poses.len() {
            for primitive in Primitive::ALL {
                let Some((action, to)) = self.longest_valid(&poses, object, primitive) else {
                    continue;
                };
                let mut after = poses.clone();
                after[object] = to;
                let cost = self.problem.objective.cost(&after);
                if cost < now - 1e-12 && best.is_none_or(|b| cost < b.2) {
                    best = Some((action, to, cost));
                }
            }
        }
        best.map(|(a, to, cost)| (self.push(a, &to), now - cost))
    }

    /// The longest valid fraction of a push whose whole length is blocked, found by bisection
    /// between the least fraction and the whole push.
    fn longest_valid(
        &self,
        poses: &[Pose],
        object: usize,
        primitive: Primitive,
    ) -> Option<(Action, Pose)> {
        let valid = |f: f64| {
            let action = Action::partial(object, primitive, f);
            let to = self.problem.predict(poses, action);
            self.problem
                .push_valid(poses, action, &to)
                .then_some((action, to))
        };
        if valid(1.0).is_some() {
            return None;
        }
        let (mut lo, mut hi) = (self.min_fraction.max(0.05), 1.0);
        let mut found = valid(lo)?;
        for _ in 0..8 {
            let mid = 0.5 * (lo + hi);
            match valid(mid) {
                Some(v) => (lo, found) = (mid, v),
                None => hi = mid,
            }
        }
        Some(found)
    }

    /// For each object and primitive, the push shortened to the fraction that lowers the cost
    /// most, where that is valid and shorter than a whole push.
    fn shortened_pushes(&self, poses: &[Pose]) -> Vec<(Action, Pose)> {
        let mut out = Vec::new();
        let mut scratch = poses.to_vec();
        for object in 0..poses.len() {
            for primitive in Primitive::ALL {
                let whole = Action::whole(object, primitive);
                let (fraction, _) =
                    best_partial(&self.problem, &mut scratch, whole, self.min_fraction);
                let action = Action::partial(object, primitive, fraction);
                let to = self.problem.predict(poses, action);
                if fraction < 1.0 && self.problem.push_valid(poses, action, &to) {
                    out.push((action, to));
                }
            }
        }
        out
    }

    /// Every push valid from `poses`, with where it ends.
    fn valid_pushes(&self, poses: &[Pose]) -> Vec<(Action, Pose)> {
        let mut out = Vec::new();
        for object in 0..poses.len() {
            for primitive in Primitive::ALL {
                let action = Action::whole(object, primitive);
                let to = self.problem.predict(poses, action);
                if self.problem.push_valid(poses, action, &to) {
                    out.push((action, to));
                }
            }
        }
        out
    }

    /// The largest distance (m) of any object from its pose in `target`.
    pub fn distance(&self, a: &BTreeMap<String, Pose>, b: &BTreeMap<String, Pose>) -> f64 {
        a.iter()
            .filter_map(|(id, p)| b.get(id).map(|q| (p.x - q.x).hypot(p.y - q.y)))
            .fold(0.0, f64::max)
    }
}

fn spec(p: &Pose) -> Pose {
    Pose {
        x: p.x,
        y: p.y,
        theta: p.theta,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{QuerySettings, request};

    fn judge_of(name: &str, min_fraction: Option<f64>) -> (Judge, BTreeMap<String, Pose>) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../scenarios/{name}.json"));
        let s = Scenario::load(&path).unwrap();
        let settings = QuerySettings {
            min_fraction,
            ..Default::default()
        };
        let r = request(&s, s.reference_models().unwrap(), None, &settings);
        let observed = s
            .objects
            .iter()
            .filter(|o| o.movable)
            .map(|o| (o.id.clone(), o.pose))
            .collect();
        (Judge::new(&r).unwrap(), observed)
    }

    /// A waypoint `share` of a push+x of `object` ahead of where it is observed.
    fn ahead(j: &Judge, observed: &BTreeMap<String, Pose>, object: &str, share: f64) -> Pose {
        j.predict(observed, object, Primitive::PushPosX, share)
            .unwrap()
    }

    #[test]
    fn objects_read_a_hair_into_each_other_are_parted_by_a_short_push() {
        let (j, mut observed) = judge_of("clean", None);
        let s = Scenario::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/clean.json"),
        )
        .unwrap();
        // The eraser laid 1 mm into the remote's side (both square, the remote along x).
        let remote = Pose {
            x: 0.5,
            y: 0.5,
            theta: 0.0,
        };
        let eraser = Pose {
            x: 0.5,
            y: 0.5 + 0.025 + 0.0275 - 0.001,
            theta: 0.0,
        };
        observed.insert("remote".into(), remote);
        observed.insert("eraser".into(), eraser);
        assert!(!j.valid(&observed));
        let (push, cost) = j.separation(&s, &observed).expect("a parting push");
        assert!(push.fraction <= 0.3, "a short push: {push:?}");
        let mut after = observed.clone();
        after.insert(push.object.clone(), push.predicted);
        assert!(j.valid(&after), "{push:?}");
        assert!((j.cost(&after) - cost).abs() < 1e-12);
        // A valid state has nothing to part.
        assert!(j.separation(&s, &after).is_none());
    }

    #[test]
    fn feedback_shortens_the_push_to_land_on_a_near_waypoint() {
        let (j, observed) = judge_of("clean", None);
        let waypoint = ahead(&j, &observed, "eraser", 0.55);
        let (push, off) = j.track(&observed, "eraser", &waypoint).unwrap();
        assert_eq!(push.primitive, Primitive::PushPosX);
        assert!(
            (push.fraction - 0.55).abs() < 0.01,
            "fraction {}",
            push.fraction
        );
        assert!(off < 0.01, "lands on the waypoint: {off}");
        // With whole pushes only, the same waypoint is missed by about half a push.
        let (j, observed) = judge_of("clean", Some(1.0));
        let (push, off) = j.track(&observed, "eraser", &waypoint).unwrap();
        assert_eq!(push.fraction, 1.0);
        assert!(off > 0.3, "{off}");
    }

    #[test]
    fn with_the_feedback_clearance_an_object_a_little_inside_the_plans_can_follow_its_route() {
        // The eraser (5.5 cm wide) along the table's near edge, half the plans' clearance from
        // it: a push along the edge — a route planned at their clearance, which the eraser
        // drifted off — breaks their clearance, but not the feedback's.
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/clean.json");
        let s = Scenario::load(&path).unwrap();
        let settings = QuerySettings {
            clearance: Some(crate::run::EXECUTION_CLEARANCE),
            ..Default::default()
        };
        let mut j =
            Judge::new(&request(&s, s.reference_models().unwrap(), None, &settings)).unwrap();
        let mut observed: BTreeMap<String, Pose> = s
            .objects
            .iter()
            .filter(|o| o.movable)
            .map(|o| (o.id.clone(), o.pose))
            .collect();
        observed.insert(
            "eraser".into(),
            Pose {
                x: 0.3,
                y: 0.0275 + 0.5 * crate::run::EXECUTION_CLEARANCE,
                theta: 0.0,
            },
        );
        let waypoint = ahead(&j, &observed, "eraser", 0.5);
        let planned = j.track(&observed, "eraser", &waypoint);
        assert!(
            planned.as_ref().is_none_or(|(_, off)| *off > 0.3),
            "with the plans' clearance the route is blocked: {planned:?}"
        );
        j.set_clearance(crate::run::FEEDBACK_CLEARANCE);
        let (push, off) = j.track(&observed, "eraser", &waypoint).unwrap();
        assert_eq!(push.primitive, Primitive::PushPosX);
        assert!(
            off < 0.01,
            "with the feedback clearance it follows it: {off}"
        );
    }

    #[test]
    fn descent_lands_an_object_a_part_push_from_its_best_pose() {
        // The eraser alone, square, 0.4 of its push+x short of the table's centre, drawn there
        // by the centroid term.
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/clean.json");
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let push = v["reference_models"]["eraser"]["push+x"]["mean"][0]
            .as_f64()
            .unwrap();
        let t = v["table"].clone();
        let centre = |lo: &str, hi: &str| 0.5 * (t[lo].as_f64().unwrap() + t[hi].as_f64().unwrap());
        let (cx, cy) = (centre("x_min", "x_max"), centre("y_min", "y_max"));
        let objects = v["objects"].as_array_mut().unwrap();
        objects.retain(|o| o["id"] == "eraser");
        objects[0]["pose"] = serde_json::json!({"x": cx - 0.4 * push, "y": cy, "theta": 0.0});
        v["objective"]["terms"]
            .as_array_mut()
            .unwrap()
            .retain(|t| t["kind"] == "centroid");
        let models = v["reference_models"].as_object_mut().unwrap();
        models.retain(|k, _| k == "eraser");
        let s: Scenario = serde_json::from_value(v).unwrap();
        let judge = |min_fraction| {
            let settings = QuerySettings {
                min_fraction,
                ..Default::default()
            };
            Judge::new(&request(&s, s.reference_models().unwrap(), None, &settings)).unwrap()
        };
        let observed: BTreeMap<String, Pose> = [("eraser".to_string(), s.objects[0].pose)].into();
        let now = judge(None).cost(&observed);
        let (push, gain) = judge(None).descent(&observed).unwrap();
        assert_eq!(push.primitive, Primitive::PushPosX);
        assert!((push.fraction - 0.4).abs() < 0.01, "{push:?}");
        assert!(
            gain > 0.97 * now,
            "lands on the centre: gain {gain} of {now}"
        );
        // A whole push would overshoot by 0.6 of a push: worse than staying.
        assert_eq!(judge(Some(1.0)).descent(&observed), None);
    }
}
