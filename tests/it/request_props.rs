//! Property tests standing in for a fuzzer (cargo-fuzz needs a nightly toolchain): arbitrary
//! and mutated bytes → `prost::Message::decode` → `PlanJob::try_from` → if valid, the core
//! planner with a 200-node cap; and structured requests (a valid one with random NaNs,
//! negatives, empties and missing fields). Nothing may panic; every refusal names a field.
//! `PROPTEST_CASES` sets the cases per property (default 48); `scripts/fuzz.sh` runs more.
//! Each property prints how far its cases got — undecodable, refused by validation (naming a
//! field), or planned — so a run that never reaches the planner says so.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use prost::Message;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};
use taskspace_core::{Silent, Termination};
use taskspace_proto::{PlanJob, v1};
use taskspace_tests::plan_request;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(48)
}

/// How far one case got through decode → validation → planner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Reached {
    /// `prost` refused the bytes.
    Undecodable,
    /// Validation refused the request, naming a field.
    Refused,
    /// Valid: the core planner ran on it.
    Planned,
}

/// Validates and, if valid, plans with at most 200 nodes (2 workers, 2 s at most).
fn check(request: &v1::PlanRequest) -> Reached {
    match PlanJob::try_from(request) {
        Ok(mut job) => {
            job.options.workers = job.options.workers.clamp(1, 2);
            let t = Termination::MaxNodes(200).or(Termination::Deadline(
                Instant::now() + Duration::from_secs(2),
            ));
            let outcome =
                taskspace_core::plan_parallel(&job.problem, &job.options, &t, job.seed, &Silent);
            // The cap is per worker; a worker may finish the iteration it is in.
            let cap = (200 + 16) * job.options.workers;
            assert!(
                outcome.nodes <= cap,
                "node cap kept: {} > {cap}",
                outcome.nodes
            );
            Reached::Planned
        }
        Err(e) => {
            assert!(!e.field.is_empty(), "a refusal names a field: {e}");
            assert!(!e.reason.is_empty(), "a refusal says why: {e}");
            Reached::Refused
        }
    }
}

fn check_bytes(bytes: &[u8]) -> Reached {
    match v1::PlanRequest::decode(bytes) {
        Ok(request) => check(&request),
        Err(_) => Reached::Undecodable,
    }
}

/// How many executions of a property reached each stage.
#[derive(Debug, Default)]
struct Tally {
    executions: u64,
    crashes: u64,
    undecodable: u64,
    refused: u64,
    planned: u64,
}

impl Tally {
    fn add(&mut self, r: Reached) {
        match r {
            Reached::Undecodable => self.undecodable += 1,
            Reached::Refused => self.refused += 1,
            Reached::Planned => self.planned += 1,
        }
    }
}

/// Runs `property` over `strategy`, counting executions, panics and how far each case got;
/// prints `NAME: N executions, M crashes; U undecodable, R refused by validation, P planned`
/// and fails on any crash. Returns the tally for the property's own floor on what it reached.
fn run<S: Strategy>(name: &str, strategy: S, property: impl Fn(S::Value) -> Reached) -> Tally
where
    S::Value: std::fmt::Debug,
{
    let mut runner = TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    });
    let tally = std::cell::RefCell::new(Tally::default());
    let result = runner.run(&strategy, |v| {
        tally.borrow_mut().executions += 1;
        let reached = catch_unwind(AssertUnwindSafe(|| property(v))).map_err(|p| {
            tally.borrow_mut().crashes += 1;
            let what = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            TestCaseError::fail(format!("panicked: {what}"))
        })?;
        tally.borrow_mut().add(reached);
        Ok(())
    });
    let t = tally.into_inner();
    println!(
        "{name}: {} executions, {} crashes; {} undecodable, {} refused by validation, {} planned",
        t.executions, t.crashes, t.undecodable, t.refused, t.planned
    );
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
    t
}

fn valid() -> v1::PlanRequest {
    plan_request(
        "tset3",
        v1::PlannerOptions {
            seed: 1,
            ..Default::default()
        },
    )
}

#[test]
fn arbitrary_bytes_never_panic() {
    let t = run(
        "arbitrary bytes",
        prop::collection::vec(any::<u8>(), 0..512),
        |b| check_bytes(&b),
    );
    // Random bytes mostly fail to decode, so how many reached validation is only reported;
    // the mutated and structured properties below are the ones that must reach it.
    assert_eq!(t.undecodable + t.refused + t.planned, t.executions);
}

#[test]
fn mutated_encodings_of_a_valid_request_never_panic() {
    let encoded = valid().encode_to_vec();
    let n = encoded.len();
    let strategy = (
        prop::collection::vec((0..n, any::<u8>()), 0..8),
        prop::option::of(0..n),
    );
    let t = run("mutated bytes", strategy, |(edits, cut)| {
        let mut b = encoded.clone();
        for (i, v) in edits {
            b[i] = v;
        }
        if let Some(c) = cut {
            b.truncate(c);
        }
        check_bytes(&b)
    });
    assert!(
        t.refused + t.planned > 0,
        "no case reached validation: {t:?}"
    );
}

/// A value that breaks validation more often than chance would.
fn nasty() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-1.0),
        Just(-1e-12),
        Just(1e12),
        Just(f64::MIN_POSITIVE),
        -2.0..2.0f64,
        any::<f64>(),
    ]
}

fn object(r: &mut v1::PlanRequest, k: usize) -> Option<&mut v1::Object> {
    let objects = &mut r.scene.as_mut()?.objects;
    let n = objects.len().max(1);
    objects.get_mut(k % n)
}

fn term(r: &mut v1::PlanRequest, k: usize) -> Option<&mut v1::Term> {
    r.objective.as_mut()?.terms.get_mut(k % 3)
}

fn model(r: &mut v1::PlanRequest, k: usize) -> Option<&mut v1::PrimitiveModel> {
    r.models.get_mut(k % 3)?.primitives.get_mut(k % 6)
}

fn table(r: &mut v1::PlanRequest) -> Option<&mut v1::Table> {
    r.scene.as_mut()?.table.as_mut()
}

/// One edit of a valid request: which field (by index), a number, and a small integer.
fn edit(r: &mut v1::PlanRequest, which: u8, x: f64, k: usize) {
    let shape = |kind| Some(v1::Shape { kind: Some(kind) });
    match which % 24 {
        0..=8 => {
            let Some(o) = object(r, k) else { return };
            match which % 24 {
                0 => o.pose.get_or_insert_default().x = x,
                1 => o.pose.get_or_insert_default().y = x,
                2 => o.pose.get_or_insert_default().theta = x,
                3 => o.pose = None,
                4 => o.shape = shape(v1::shape::Kind::Disk(v1::Disk { radius: x })),
                5 => {
                    o.shape = shape(v1::shape::Kind::Box(v1::Box {
                        length: x,
                        width: 0.1,
                    }))
                }
                6 => o.shape = None,
                7 => {
                    o.id = if k.is_multiple_of(2) {
                        String::new()
                    } else {
                        "plate-1".into()
                    }
                }
                _ => o.movable = !o.movable,
            }
        }
        9 => table(r).into_iter().for_each(|t| t.x_max = x),
        10 => table(r).into_iter().for_each(|t| t.y_min = x),
        11 => term(r, k).into_iter().for_each(|t| t.weight = x),
        12 => term(r, k).into_iter().for_each(|t| t.period = Some(x)),
        13 => term(r, k)
            .into_iter()
            .for_each(|t| t.select = vec![["*", "class:none", "id:", "", "junk"][k % 5].into()]),
        14 => term(r, k).into_iter().for_each(|t| t.kind = (k % 7) as i32),
        15 if !r.models.is_empty() => {
            let m = k % r.models.len();
            r.models.remove(m);
        }
        16 => model(r, k)
            .into_iter()
            .for_each(|p| p.mean.get_or_insert_default().dx = x),
        17 => model(r, k)
            .into_iter()
            .for_each(|p| p.covariance = vec![x; k % 10]),
        18 => model(r, k)
            .into_iter()
            .for_each(|p| p.primitive = (k % 9) as i32),
        19 => {
            let o = r.options.get_or_insert_default();
            o.epsilon = Some(x);
            o.rho_position_weight = Some(-x);
        }
        20 => {
            let o = r.options.get_or_insert_default();
            o.pusher_radius = Some(x);
            o.clearance = Some(x);
        }
        21 => {
            let o = r.options.get_or_insert_default();
            o.gd_period = Some((k % 4) as u32);
            o.workers = (k % 70) as u32;
            o.max_nodes = k as u64;
            o.target_cost = Some(x);
        }
        22 => match k % 3 {
            0 => r.scene = None,
            1 => r.objective = None,
            _ => r.options = None,
        },
        _ => {}
    }
}

#[test]
fn structured_bad_requests_never_panic() {
    let base = valid();
    let strategy = prop::collection::vec((any::<u8>(), nasty(), 0usize..1000), 0..5);
    let t = run("structured requests", strategy, |edits| {
        let mut r = base.clone();
        for (which, x, k) in edits {
            edit(&mut r, which, x, k);
        }
        check(&r)
    });
    // Zero to four edits of a valid request: some stay valid and reach the planner.
    assert!(t.planned > 0 && t.refused > 0, "both stages reached: {t:?}");
}
