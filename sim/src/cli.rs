//! The `taskspace-sim` command line, as clap reads it: the binary parses it, and the
//! container tests check command lines against it (`Cli::try_parse_from`).

use clap::{Parser, Subcommand};
use taskspace_physics::mit;

/// `taskspace-sim`: serve, replay the MIT pushes, bench, or probe a server.
#[derive(Parser)]
#[command(
    name = "taskspace-sim",
    version,
    about = "The taskspace sim / robot bridge (taskspace.v1.Bridge) on rapier3d physics"
)]
pub struct Cli {
    /// Address to listen on when serving (the default command).
    #[arg(long, default_value = "127.0.0.1:50052")]
    pub listen: String,
    /// Most worlds held at once (one more gets RESOURCE_EXHAUSTED until one is closed).
    #[arg(long, default_value_t = crate::DEFAULT_MAX_WORLDS)]
    pub max_worlds: usize,
    /// Most worlds one client (by IP address) holds at once (one more gets RESOURCE_EXHAUSTED
    /// naming this cap).
    #[arg(long, default_value_t = crate::service::DEFAULT_MAX_WORLDS_PER_CLIENT)]
    pub max_worlds_per_client: usize,
    /// Most objects over all live worlds (≈ 85 KB each): admission by size, RESOURCE_EXHAUSTED
    /// beyond.
    #[arg(long, default_value_t = crate::service::DEFAULT_MAX_WORLD_OBJECTS)]
    pub max_world_objects: usize,
    /// Seconds without a call after which a world is removed (0: never); every call restarts it.
    #[arg(long, default_value_t = crate::service::DEFAULT_WORLD_TTL.as_secs_f64())]
    pub world_ttl_s: f64,
    /// Most objects in one scene.
    #[arg(long, default_value_t = crate::service::MAX_OBJECTS)]
    pub max_objects: usize,
    /// Most waypoints in one tip path.
    #[arg(long, default_value_t = crate::service::MAX_WAYPOINTS)]
    pub max_waypoints: usize,
    /// Largest request, bytes.
    #[arg(long, default_value_t = crate::service::MAX_MESSAGE_BYTES)]
    pub max_message_bytes: usize,
    /// Longest push one call may simulate, seconds (a 5 cm push at 5 cm/s is 1.1 s).
    #[arg(long, default_value_t = crate::service::MAX_SIM_SECONDS)]
    pub max_sim_seconds: f64,
    /// Most points of one polygon outline.
    #[arg(long, default_value_t = crate::service::MAX_POLYGON_POINTS)]
    pub max_polygon_points: usize,
    /// TLS and token.
    #[command(flatten)]
    pub security: taskspace_serving::security::SecurityArgs,
    /// HTTP/2 limits: streams per connection, keepalive, body timeout, bytes in flight.
    #[command(flatten)]
    pub transport: taskspace_serving::transport::TransportArgs,
    /// Prometheus metrics on a port of their own (`--metrics-listen`).
    #[command(flatten)]
    pub metrics: taskspace_serving::metrics::MetricsArgs,
    /// A subcommand (none: serve).
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Serve the Bridge, grpc.health.v1 and reflection (also the default without a command).
    Serve {
        /// Address to listen on.
        #[arg(long)]
        listen: Option<String>,
        /// Prometheus metrics, as the top-level `--metrics-listen` (this one wins).
        #[command(flatten)]
        metrics: taskspace_serving::metrics::MetricsArgs,
    },
    /// Replay recorded real pushes (MIT push data set format) and print the final-pose errors
    /// per shape and overall, beside the "stays put" and "rigid with the tip" baselines.
    ReplayMit {
        /// The data file, e.g. data/mit-push/abs-train.json.
        file: String,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Object–surface friction (default: calibrated on abs-train.json).
        #[arg(long, default_value_t = mit::CALIBRATED_SURFACE_FRICTION)]
        surface_friction: f64,
        /// Tip–object friction (default: calibrated on abs-train.json).
        #[arg(long, default_value_t = mit::CALIBRATED_TIP_FRICTION)]
        tip_friction: f64,
        /// Use the outlines exactly as given, without registering their heading to the
        /// recorded frame from the tips' starting contacts.
        #[arg(long)]
        no_align: bool,
    },
    /// Time simulated 5 cm primitive pushes in a scene (CPU ms per push).
    Bench {
        /// Scenario file.
        #[arg(long, default_value = "scenarios/clean30.json")]
        scene: String,
        /// Pushes to time.
        #[arg(long, default_value_t = 200)]
        pushes: usize,
        /// Seed choosing objects and primitives.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Read overhead camera pictures of each scenario under each lighting and print how far
    /// perception's poses are from the sim's true ones (median, p90), how often objects are
    /// classified right, and how touching pairs are read.
    BenchPerception {
        /// Scenario files (default: every scenario in scenarios/ but reference.json).
        scenarios: Vec<String>,
        /// Pictures per scenario and lighting, a random push before each.
        #[arg(long, default_value_t = 20)]
        frames: usize,
        /// Touching pairs posed per scenario and lighting.
        #[arg(long, default_value_t = 20)]
        pairs: usize,
        /// The camera's pixel, m.
        #[arg(long, default_value_t = 0.002)]
        pixel_size: f64,
        /// Lightings (default: all).
        #[arg(long, value_enum, value_delimiter = ',')]
        conditions: Vec<crate::perception_bench::Condition>,
        /// Seed of the pushes, noise and pairs.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print JSON lines instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Check a server's grpc.health.v1 status for the Bridge: print `ADDR:
    /// taskspace.v1.Bridge SERVING` and exit 0, or say why not and exit 1 (health checks).
    Probe {
        /// Server URL.
        #[arg(long, default_value = "http://127.0.0.1:50052")]
        addr: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_listen_parses_before_and_after_serve_and_a_bad_one_names_the_flag() {
        let at: std::net::SocketAddr = "0.0.0.0:9465".parse().unwrap();
        let top = Cli::try_parse_from(["taskspace-sim", "--metrics-listen", "0.0.0.0:9465"]);
        assert_eq!(top.unwrap().metrics.metrics_listen, Some(at));
        let cli = Cli::try_parse_from([
            "taskspace-sim",
            "serve",
            "--listen",
            "0.0.0.0:50052",
            "--metrics-listen",
            "0.0.0.0:9465",
        ])
        .unwrap();
        let Some(Command::Serve { metrics, .. }) = cli.command else {
            panic!("serve");
        };
        assert_eq!(metrics.metrics_listen, Some(at));
        let none = Cli::try_parse_from(["taskspace-sim", "serve"]).unwrap();
        assert_eq!(
            none.metrics.metrics_listen, None,
            "no metrics port by default"
        );
        let bad = Cli::try_parse_from(["taskspace-sim", "--metrics-listen", "nine"]);
        let e = bad.err().expect("refused").to_string();
        assert!(e.contains("--metrics-listen"), "{e}");
    }
}
