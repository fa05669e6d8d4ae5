//! The end-to-end suite, one test binary: real servers on port 0 talked to over gRPC (and raw
//! HTTP/2 where a generated client would not misbehave), the CLI's files, the container and
//! orchestrator files. A module a behaviour; waits are on events the servers raise (their
//! `wait_until`, a proxy's tally, a stream's messages), never on a timer.
//!
//! Run one room with `cargo test -p taskspace-tests --test it ROOM::`, e.g. `faults::`.

mod bounded_requests;
mod bridge;
mod camera;
mod closed_loop;
mod contact;
mod docker_files;
mod faults;
mod hardening;
mod loop_branches;
mod metrics;
mod planner;
mod proxy;
mod replicas;
mod request_props;
mod security;
mod transport_limits;
mod world_lifetimes;
