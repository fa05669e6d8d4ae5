//! The taskspace command line's library: scenario and model files, the benchmark, and (in
//! other modules) planning, learning and the closed loop against the services.

pub mod bench;
pub mod scenario;
