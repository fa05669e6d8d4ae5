//! The bound on every message the planner streams: gRPC clients refuse more than 4 MiB by
//! default, so an update that would exceed it ends the stream with `RESOURCE_EXHAUSTED`
//! instead of a message nobody can read.

use taskspace_proto::{ApiError, v1};
use tracing::warn;

/// Largest message this server streams: gRPC clients refuse more than 4 MiB by default.
pub const MAX_STREAMED_BYTES: usize = 4 * 1024 * 1024 - 1024;

/// The update, or `RESOURCE_EXHAUSTED` if it would encode to more than
/// [`MAX_STREAMED_BYTES`] (no accepted request reaches it: ids are bounded and violations
/// listed up to `MAX_VIOLATIONS`; this is the backstop).
pub(crate) fn fit(update: v1::PlanUpdate) -> Result<v1::PlanUpdate, tonic::Status> {
    let n = prost::Message::encoded_len(&update);
    if n > MAX_STREAMED_BYTES {
        warn!(
            bytes = n,
            "an update would exceed the streamed message limit"
        );
        return Err(ApiError::Exhausted(format!(
            "the plan would encode to {n} bytes, more than the {MAX_STREAMED_BYTES} a client accepts; ask for fewer nodes or shorter ids"
        ))
        .into());
    }
    Ok(update)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_oversized_update_is_refused_not_streamed() {
        let big = v1::PlanUpdate {
            update: Some(v1::plan_update::Update::Improved(v1::PlanImproved {
                plan: Some(v1::Plan {
                    final_poses: (0..20_000)
                        .map(|i| v1::ObjectPose {
                            id: format!("{i:0>256}"),
                            pose: None,
                        })
                        .collect(),
                    ..Default::default()
                }),
                nodes: 0,
                elapsed_s: 0.0,
            })),
        };
        assert_eq!(fit(big).unwrap_err().code(), tonic::Code::ResourceExhausted);
        assert!(fit(v1::PlanUpdate::default()).is_ok());
    }
}
