//! The taskspace command line's library: each subcommand's `exec` (`commands`), scenario and
//! model files, the embedded services, how the client reaches a service (`transport`, `stream`),
//! planning over gRPC, the closed loop, and the benchmarks.

pub mod bench;
pub mod cli;
pub mod commands;
pub mod embedded;
pub mod generate;
pub mod generated_bench;
pub mod latency;
pub mod learn;
pub mod loop_bench;
pub mod output;
pub mod plan;
pub mod portfolio;
pub mod portfolio_bench;
pub mod progress;
pub mod report;
pub mod run;
pub mod scenario;
pub mod sight;
pub mod stream;
pub mod transport;
