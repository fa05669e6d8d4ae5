//! The bridge from the planner's threads to the response stream: anytime results become
//! `PlanUpdate` messages.

use taskspace_core::{Objective, Observer, Plan, Scene, Stats, StopFlag};
use taskspace_proto::plan::plan_to;
use taskspace_proto::v1;
use tokio::sync::mpsc;

/// Sends improvements (waiting for room: they are throttled by the planner) and progress
/// (dropped when the client is behind). If the client has gone, it sets the stop flag.
pub struct StreamObserver<'a> {
    /// Where updates go.
    pub tx: mpsc::Sender<Result<v1::PlanUpdate, tonic::Status>>,
    /// The scene, for ids.
    pub scene: &'a Scene,
    /// The objective, for the per-term breakdown.
    pub objective: &'a Objective,
    /// Set when the receiver is gone.
    pub stop: StopFlag,
}

impl Observer for StreamObserver<'_> {
    fn improved(&self, plan: &Plan, stats: &Stats) {
        let update = v1::plan_update::Update::Improved(v1::PlanImproved {
            plan: Some(plan_to(self.scene, self.objective, plan)),
            nodes: stats.nodes as u64,
            elapsed_s: stats.elapsed.as_secs_f64(),
        });
        if self
            .tx
            .blocking_send(Ok(v1::PlanUpdate {
                update: Some(update),
            }))
            .is_err()
        {
            self.stop.stop();
        }
    }

    fn progress(&self, stats: &Stats) {
        let update = v1::plan_update::Update::Progress(v1::PlanProgress {
            nodes: stats.nodes as u64,
            best_cost: stats.best_cost,
            elapsed_s: stats.elapsed.as_secs_f64(),
        });
        if let Err(mpsc::error::TrySendError::Closed(_)) = self.tx.try_send(Ok(v1::PlanUpdate {
            update: Some(update),
        })) {
            self.stop.stop();
        }
    }
}

/// Sets the stop flag when dropped: held by the response stream, so a client that goes away
/// stops its planner within one iteration.
pub struct StopOnDrop(pub StopFlag);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        self.0.stop();
    }
}
