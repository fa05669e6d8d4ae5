//! `PlanRequest` bytes → decode → validate (as the server does, with its default limits) → a
//! plan capped at 200 nodes and 1 s → the final message encoded. Never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use prost::Message;
use rand::SeedableRng;
use std::time::{Duration, Instant};
use taskspace_core::{Silent, Termination, plan_parallel, reliability};
use taskspace_proto::plan::{plan_to, violations_to};
use taskspace_proto::{PlanJob, v1};

/// The objects a fuzzed scene may have: the server's 500 would only make executions slower.
const MAX_OBJECTS: usize = 24;

fuzz_target!(
    init: taskspace_fuzz::write_seeds("plan_request"),
    |data: &[u8]| {
        let Ok(msg) = v1::PlanRequest::decode(data) else {
            return;
        };
        if msg.scene.as_ref().is_some_and(|s| s.objects.len() > MAX_OBJECTS) {
            return;
        }
        let Ok(mut job) = PlanJob::try_from(&msg) else {
            return;
        };
        job.options.workers = 1;
        let termination = Termination::MaxNodes(job.max_nodes.unwrap_or(200).min(200))
            .or(Termination::Deadline(Instant::now() + Duration::from_secs(1)));
        let outcome = plan_parallel(&job.problem, &job.options, &termination, job.seed, &Silent);
        let p = &job.problem;
        let reliability = (!outcome.plan.is_empty()).then(|| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(job.seed);
            let tolerance = job.reliability_tolerance.unwrap_or_else(|| {
                reliability::default_tolerance(outcome.initial_cost, &outcome.plan)
            });
            reliability::estimate(p, &outcome.plan, job.reliability_samples.min(8), tolerance, &mut rng, &|| false)
        });
        let wire = plan_to(&p.scene, &p.objective, &outcome.plan, reliability.as_ref());
        let violations = violations_to(&p.scene, &outcome.violations);
        assert!(violations.len() <= taskspace_proto::plan::MAX_VIOLATIONS);
        let _ = wire.encoded_len();
    }
);
