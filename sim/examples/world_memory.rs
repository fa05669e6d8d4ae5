//! The figure behind `--max-world-objects`: what one world of 500 disks costs in resident
//! memory, and how much stays resident once the worlds are closed. Builds ten such worlds in an
//! in-process Bridge service (no network), reading `/proc/self/statm` (Linux) around them.
//! Run with `cargo run --release -p taskspace-sim --example world_memory`.

use taskspace_proto::fixtures::disk_grid as disks;
use taskspace_proto::v1::{self, bridge_server::Bridge};
use taskspace_sim::{BridgeService, SimLimits};

/// Worlds built.
const WORLDS: usize = 10;
/// Disks in each.
const DISKS: usize = 500;

/// Resident bytes of this process.
fn resident_bytes() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: u64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|p| p.parse().ok())
        .unwrap_or(0);
    pages * 4096
}

#[tokio::main]
async fn main() {
    let service = BridgeService::with_limits(SimLimits {
        max_world_objects: WORLDS * DISKS,
        ..SimLimits::default()
    });
    let start = resident_bytes();
    let mut ids = Vec::new();
    for _ in 0..WORLDS {
        let created = service
            .create_world(tonic::Request::new(disks(DISKS)))
            .await;
        ids.push(created.expect("a world").into_inner().world_id);
    }
    let full = resident_bytes();
    for world_id in ids {
        let close = v1::CloseWorldRequest { world_id };
        service
            .close_world(tonic::Request::new(close))
            .await
            .expect("closed");
    }
    let closed = resident_bytes();
    let per_world = (full - start) as f64 / WORLDS as f64;
    println!(
        "{WORLDS} worlds of {DISKS} disks: {:.1} MB each ({:.0} KB per object); after closing all, {:.1} MB of {:.1} MB still resident",
        per_world / 1e6,
        per_world / DISKS as f64 / 1e3,
        closed.saturating_sub(start) as f64 / 1e6,
        (full - start) as f64 / 1e6
    );
}
