//! The end of a run: the world closed, the final state judged by the planner, the record.

use super::super::record::{RunRecord, Summary};
use super::{Episode, Stop};
use crate::sight::{Sight, true_poses};
use taskspace_proto::v1;

impl Episode<'_> {
    /// Closes the world and assembles the record; the final state is judged by the planner's
    /// `Evaluate`, independently of the loop's own judge. `learn` is the pushes and seconds
    /// learning took, for the summary.
    pub(in crate::run) async fn finish(
        self,
        stop: Stop,
        learn: (usize, f64),
    ) -> anyhow::Result<RunRecord> {
        let scenario = self.given.scenario;
        let end = self
            .services
            .planner
            .evaluate(v1::EvaluateRequest {
                scene: Some(scenario.scene(Some(&self.world.seen))),
                objective: Some(scenario.objective()),
            })
            .await?
            .into_inner();
        let truth = true_poses(&mut self.services.bridge, &self.world.id).await?;
        let true_end = match &truth {
            Some(poses) => Some(
                self.services
                    .planner
                    .evaluate(v1::EvaluateRequest {
                        scene: Some(scenario.scene(Some(poses))),
                        objective: Some(scenario.objective()),
                    })
                    .await?
                    .into_inner(),
            ),
            None => None,
        };
        let _ = self
            .services
            .bridge
            .close_world(v1::CloseWorldRequest {
                world_id: self.world.id.clone(),
            })
            .await;
        let summary = Summary {
            scenario: scenario.name.clone(),
            pushes: self.log.steps.len(),
            replans: self.log.plans.len().saturating_sub(1),
            corrections: self.log.steps.iter().filter(|s| s.correction).count(),
            initial_cost: self.start.cost,
            final_cost: end.cost,
            target_cost: self.target.cost,
            final_valid: end.valid,
            learn_pushes: learn.0,
            learn_seconds: learn.1,
            plan_seconds: self.log.plan_seconds,
            execute_seconds: self.log.execute_seconds,
            stop: stop.to_string(),
            stop_rule: stop.rule().to_string(),
            retreat_pushes: self.log.retreat_pushes,
            true_final_cost: true_end.as_ref().map(|e| e.cost),
            true_final_valid: true_end.as_ref().map(|e| e.valid),
        };
        let eyes = &self.world.eyes;
        let camera = (eyes.sight() == Sight::Camera).then(|| eyes.tally().clone());
        let snapshot = eyes.last().cloned();
        Ok(RunRecord {
            summary,
            initial_observed_poses: self.start.seen,
            final_observed_poses: self.world.seen,
            target_poses: self.target.poses,
            steps: self.log.steps,
            plans: self.log.plans,
            models: self.given.models.clone(),
            final_true_poses: truth,
            camera,
            snapshot,
        })
    }
}
