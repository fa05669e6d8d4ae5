//! The taskspace command line's library: scenario and model files, the embedded services,
//! planning over gRPC, and the benchmark.

pub mod bench;
pub mod cli;
pub mod embedded;
pub mod generate;
pub mod generated_bench;
pub mod latency;
pub mod learn;
pub mod load;
pub mod loop_bench;
pub mod output;
pub mod plan;
pub mod portfolio;
pub mod portfolio_bench;
pub mod report;
pub mod run;
pub mod scenario;
pub mod sight;
pub mod stream;
pub mod transport;
