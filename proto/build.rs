//! Compiles the taskspace.v1 protos without a system `protoc`: protox parses them in pure Rust,
//! tonic-prost-build generates the messages and services, and the encoded descriptor set is
//! written for gRPC server reflection.

use std::path::PathBuf;

const PROTOS: &[&str] = &[
    "taskspace/v1/scene.proto",
    "taskspace/v1/planner.proto",
    "taskspace/v1/sim.proto",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out_dir = PathBuf::from(std::env::var("OUT_DIR")?);
    for proto in PROTOS {
        println!("cargo:rerun-if-changed={proto}");
    }
    let fds = protox::compile(PROTOS, ["."])?;
    std::fs::write(
        out_dir.join("taskspace_descriptor.bin"),
        prost::Message::encode_to_vec(&fds),
    )?;
    tonic_prost_build::configure()
        .build_client(true)
        .build_server(true)
        .compile_fds(fds)?;
    Ok(())
}
