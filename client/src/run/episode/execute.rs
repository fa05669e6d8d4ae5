//! Executing one push: applied on the bridge, the world read again, the push recorded with
//! how far it landed from its one-push prediction.

use super::super::DEFAULT_PUSH_DISTANCE;
use super::{Best, Episode, PlannedStep, Pose, StepRecord, Stop};
use std::time::Instant;
use taskspace_core::pose::wrap_angle;
use taskspace_proto::v1;

/// How an executed push landed.
pub(super) enum Landing {
    /// Near its one-push prediction.
    AsPredicted,
    /// So far from it that the loop replans: something unmodelled happened (a collision, a
    /// slip).
    Surprise,
    /// An object was lost: the run stops.
    Stop(Stop),
}

impl Episode<'_> {
    /// Applies one push on the bridge, observes, and records it: apply → observe → evaluate →
    /// record. Returns how it landed: as predicted, so far from its one-push prediction that
    /// the loop should replan, or with an object lost.
    pub(super) async fn execute_step(&mut self, step: &PlannedStep) -> anyhow::Result<Landing> {
        self.course.remaining.pop_front();
        self.course.recovering = false;
        let predicted = self
            .judge
            .predict(
                &self.world.observed,
                &step.object,
                step.primitive,
                step.fraction,
            )
            .unwrap_or(step.predicted);
        let observation = match self.apply(step).await? {
            Ok(observation) => observation,
            Err(lost) => return Ok(Landing::Stop(lost)),
        };
        let lost = self.look_after(step, predicted, &observation).await?;
        let (drift, turn_error) =
            self.world
                .observed
                .get(&step.object)
                .map_or((f64::INFINITY, f64::INFINITY), |o| {
                    (
                        (o.x - predicted.x).hypot(o.y - predicted.y),
                        wrap_angle(o.theta - predicted.theta).abs(),
                    )
                });
        let observed_cost = self.observed_cost();
        if observed_cost < self.best.cost - self.min_gain() {
            self.best = Best {
                cost: observed_cost,
                at_push: self.pushes() + 1,
                at_plan: self.log.plans.len(),
            };
        }
        self.log.steps.push(StepRecord {
            from_plan: self.course.record,
            object: step.object.clone(),
            primitive: step.primitive.name().to_string(),
            fraction: step.fraction,
            predicted,
            planned_cost: step.cost,
            observed: self.world.seen.clone(),
            observed_cost,
            drift,
            turn_error,
            replan: false,
            correction: self.course.corrections > 0,
        });
        self.show(observed_cost, drift);
        if let Some(lost) = lost {
            return Ok(Landing::Stop(Stop::ObjectLost(format!(
                "{lost} left the table"
            ))));
        }
        let surprise =
            drift > self.settings.drift_position || turn_error > self.settings.drift_angle;
        Ok(if surprise {
            Landing::Surprise
        } else {
            Landing::AsPredicted
        })
    }

    /// Applies `step` on the bridge (its time counted as execution): the observation after
    /// it, or the stop when the bridge refuses it because an object is lost.
    async fn apply(&mut self, step: &PlannedStep) -> anyhow::Result<Result<v1::Observation, Stop>> {
        let t = Instant::now();
        let applied = self
            .services
            .bridge
            .apply_primitive(v1::ApplyPrimitiveRequest {
                world_id: self.world.id.clone(),
                object_id: step.object.clone(),
                primitive: taskspace_proto::models::primitive_to(step.primitive) as i32,
                distance: (step.fraction < 1.0).then(|| step.fraction * self.push_distance()),
            })
            .await;
        self.log.execute_seconds += t.elapsed().as_secs_f64();
        match applied {
            Ok(o) => Ok(Ok(o.into_inner().observation.unwrap_or_default())),
            Err(status) if status.code() == tonic::Code::FailedPrecondition => {
                Ok(Err(Stop::ObjectLost(status.message().to_string())))
            }
            Err(status) => Err(status.into()),
        }
    }

    /// Reads the world after `step` (predicted to leave its object at `predicted`) from
    /// `observation`: what was seen, and the estimate the loop plans from; the object that
    /// left the table, if one did.
    async fn look_after(
        &mut self,
        step: &PlannedStep,
        predicted: Pose,
        observation: &v1::Observation,
    ) -> anyhow::Result<Option<String>> {
        let world = &mut self.world;
        let look = world
            .eyes
            .look(&mut self.services.bridge, &world.id, observation)
            .await?;
        world.seen = look.poses;
        if look.ambiguous.contains(&step.object) {
            // The camera could not read the pushed object: where the push was predicted to
            // leave it stands in for where it was last seen.
            world.seen.insert(step.object.clone(), predicted);
            world.eyes.assume(&step.object, predicted);
        }
        world.observed = self
            .judge
            .estimate(&world.seen, self.settings.observation_tolerance);
        Ok(look.lost)
    }

    /// The full length of a push on the bridge (m): what the models were learned with.
    fn push_distance(&self) -> f64 {
        self.settings
            .sim
            .push_distance
            .unwrap_or(DEFAULT_PUSH_DISTANCE)
    }

    /// Shows the push just recorded, its cost and drift, on the progress bar.
    fn show(&self, cost: f64, drift: f64) {
        if let Some(b) = self.given.bar {
            b.set_message(format!(
                "push {} of plan {}: cost {cost:.4} (target {:.4}), drift {:.1} mm",
                self.pushes(),
                self.log.plans.len(),
                self.target.cost,
                drift * 1e3
            ));
        }
    }
}
