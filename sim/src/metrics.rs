//! The bridge's own figures, registered beside `taskspace_requests_total` (see
//! `taskspace_serving::metrics`). Every name below is a contract with the operators' dashboards:
//!
//! | name | type | what |
//! | --- | --- | --- |
//! | `taskspace_open_worlds` | gauge | worlds alive: in the table, or closed or expired but still held by a call finishing |
//! | `taskspace_worlds_created_total` | counter | worlds put in the table (CreateWorld answered OK) |
//! | `taskspace_worlds_closed_total` | counter | worlds removed by CloseWorld |
//! | `taskspace_worlds_expired_total` | counter | worlds removed after the idle TTL |
//! | `taskspace_pushes_total{outcome}` | counter | ApplyPrimitive and ApplyTipPath calls by how they ended: `ok`; `refused` (nothing pushed: an invalid request, an unknown, expired or fixed object or world, an object off the table); `deadline` (the client's deadline, DEADLINE_EXCEEDED); `cancelled` (the client went away); `shutdown` (the server stopping, UNAVAILABLE); `failed` (anything else: INTERNAL, the simulated-time limit) |
//!
//! The world figures are read from the table when scraped (a few atomic loads, no lock).

use crate::BridgeService;
use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, EncodeLabelSet, EncodeMetric};
use prometheus_client::metrics::counter::{ConstCounter, Counter};
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::ConstGauge;
use prometheus_client::registry::Registry;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Weak};
use taskspace_serving::Activity;

/// The labels of `taskspace_pushes_total`.
#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct PushLabels {
    /// How the push ended (see the module's table).
    outcome: &'static str,
}

/// The push figures of one service (clones share them): the outcomes it exports, and the
/// pushes under way and answered, which raise its [`Activity`] as they move.
#[derive(Clone, Debug, Default)]
pub struct BridgeMetrics {
    pushes: Family<PushLabels, Counter>,
    running: Arc<AtomicUsize>,
    answered: Arc<AtomicU64>,
    activity: Activity,
}

/// How a push call ended, as `taskspace_pushes_total` labels it.
pub fn push_outcome(code: tonic::Code) -> &'static str {
    use tonic::Code;
    match code {
        Code::Ok => "ok",
        Code::InvalidArgument
        | Code::NotFound
        | Code::FailedPrecondition
        | Code::ResourceExhausted => "refused",
        Code::DeadlineExceeded => "deadline",
        Code::Cancelled => "cancelled",
        Code::Unavailable => "shutdown",
        _ => "failed",
    }
}

impl BridgeMetrics {
    /// A push call started: counted when [`Push::ended`] says how, `cancelled` if dropped
    /// first (its client went away).
    pub fn push(&self) -> Push {
        self.running.fetch_add(1, Ordering::SeqCst);
        self.activity.moved();
        Push(Some(self.clone()))
    }

    /// Push calls under way: arrived and not yet answered.
    pub fn pushes_running(&self) -> usize {
        self.running.load(Ordering::SeqCst)
    }

    /// Push calls answered so far, however they ended.
    pub fn pushes_answered(&self) -> u64 {
        self.answered.load(Ordering::SeqCst)
    }

    /// The signal raised each time a push starts or is answered (and, from the service, each
    /// time worlds expire).
    pub fn activity(&self) -> &Activity {
        &self.activity
    }
}

/// One push call not yet counted.
#[derive(Debug)]
pub struct Push(Option<BridgeMetrics>);

impl Push {
    /// The call answered `result`.
    pub fn ended<T>(mut self, result: &Result<T, tonic::Status>) {
        let code = result
            .as_ref()
            .map_or_else(|s| s.code(), |_| tonic::Code::Ok);
        self.add(push_outcome(code));
    }

    fn add(&mut self, outcome: &'static str) {
        if let Some(m) = self.0.take() {
            m.pushes.get_or_create(&PushLabels { outcome }).inc();
            m.answered.fetch_add(1, Ordering::SeqCst);
            m.running.fetch_sub(1, Ordering::SeqCst);
            m.activity.moved();
        }
    }
}

impl Drop for Push {
    fn drop(&mut self) {
        self.add("cancelled");
    }
}

/// The world figures, read from the service when scraped.
#[derive(Debug)]
struct Worlds(Weak<BridgeService>);

impl Collector for Worlds {
    fn encode(&self, mut encoder: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let Some(service) = self.0.upgrade() else {
            return Ok(());
        };
        let tally = service.world_tally();
        let open = ConstGauge::new(service.live_worlds() as i64);
        let m = encoder.encode_descriptor(
            "open_worlds",
            "Worlds alive: in the table, or closed or expired but still held by a call finishing.",
            None,
            open.metric_type(),
        )?;
        open.encode(m)?;
        let counters = [
            ("worlds_created", "Worlds created.", tally.created),
            (
                "worlds_closed",
                "Worlds removed by CloseWorld.",
                tally.closed,
            ),
            (
                "worlds_expired",
                "Worlds removed after the idle TTL.",
                tally.expired,
            ),
        ];
        for (name, help, n) in counters {
            let c = ConstCounter::new(n);
            let m = encoder.encode_descriptor(name, help, None, c.metric_type())?;
            c.encode(m)?;
        }
        Ok(())
    }
}

/// Registers `service`'s figures in `registry` (under its `taskspace_` prefix): the pushes,
/// and the worlds read from the service at each scrape (nothing once it is gone).
pub fn register(service: &Arc<BridgeService>, registry: &mut Registry) {
    registry.register(
        "pushes",
        "ApplyPrimitive and ApplyTipPath calls by outcome (ok, refused, deadline, cancelled, shutdown, failed)",
        service.metrics().pushes.clone(),
    );
    registry.register_collector(Box::new(Worlds(Arc::downgrade(service))));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcomes_name_what_the_push_did() {
        assert_eq!(push_outcome(tonic::Code::Ok), "ok");
        assert_eq!(push_outcome(tonic::Code::NotFound), "refused");
        assert_eq!(push_outcome(tonic::Code::DeadlineExceeded), "deadline");
        assert_eq!(push_outcome(tonic::Code::Unavailable), "shutdown");
        assert_eq!(push_outcome(tonic::Code::OutOfRange), "failed");
    }

    #[test]
    fn a_push_dropped_unanswered_is_cancelled() {
        let m = BridgeMetrics::default();
        drop(m.push());
        m.push().ended::<()>(&Ok(()));
        let cancelled = m.pushes.get_or_create(&PushLabels {
            outcome: "cancelled",
        });
        assert_eq!(cancelled.get(), 1);
        drop(cancelled);
        assert_eq!(
            m.pushes.get_or_create(&PushLabels { outcome: "ok" }).get(),
            1
        );
    }
}
