# syntax=docker/dockerfile:1
#
# One image with the three taskspace binaries (taskspace-planner, taskspace-sim, taskspace)
# and the shipped scenarios. The default command serves the planner on 0.0.0.0:50051;
# docker-compose.yml runs the sim and the demo client from the same image.
#
#   docker build -t taskspace .
#   docker run --rm -p 50051:50051 taskspace
#
# Checked without a Docker engine by tests/docker_files.rs (commands and flags against the
# binaries' --help, ports, COPY paths against .dockerignore).

# --- build: an official Rust image (the workspace needs rustc >= 1.90, edition 2024).
# The protos compile with protox, so no system protoc is needed.
FROM rust:1-bookworm AS build
WORKDIR /src
# Every workspace member's manifest must be present for cargo to load the workspace.
COPY Cargo.toml Cargo.lock ./
COPY proto proto
COPY server server
COPY sim sim
COPY client client
COPY tests tests
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked \
        --bin taskspace --bin taskspace-planner --bin taskspace-sim \
 && install -D -m 0755 -t /dist/bin \
        target/release/taskspace target/release/taskspace-planner target/release/taskspace-sim

# --- runtime: slim Debian (same glibc as the build image), no compiler, no cargo.
FROM debian:bookworm-slim
RUN groupadd --system --gid 10001 taskspace \
 && useradd --system --uid 10001 --gid taskspace --home-dir /app --shell /usr/sbin/nologin taskspace \
 && mkdir -p /app /out \
 && chown taskspace:taskspace /out
COPY --from=build /dist/bin/ /usr/local/bin/
WORKDIR /app
COPY scenarios scenarios
USER taskspace:taskspace
# 50051: taskspace.v1.Planner (taskspace-planner); 50052: taskspace.v1.Bridge (taskspace-sim).
EXPOSE 50051 50052
# grpc.health.v1 check of the planner; the compose file overrides it for the sim service.
HEALTHCHECK --interval=5s --timeout=5s --start-period=10s --retries=6 \
    CMD ["taskspace-planner", "probe", "--addr", "http://127.0.0.1:50051"]
CMD ["taskspace-planner", "--listen", "0.0.0.0:50051"]
