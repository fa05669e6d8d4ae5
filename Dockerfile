# One image with the three taskspace binaries (taskspace-planner, taskspace-sim, taskspace)
# and the shipped scenarios. The default command serves the planner on 0.0.0.0:50051;
# docker-compose.yml runs the sim and the demo client from the same image.
#
#   docker build -t taskspace .
#   docker run --rm -p 50051:50051 taskspace
#
# Needs BuildKit (for the cache mounts): the default builder from Engine 23, DOCKER_BUILDKIT=1
# with Engine 20.10. No `# syntax=` line: the engine's built-in Dockerfile frontend has
# `RUN --mount`, so nothing is pulled but the two base images.
#
# Checked without a Docker engine by tests/docker_files.rs (commands and flags against the
# binaries' --help, ports, COPY paths against .dockerignore, the entrypoint's behaviour), and
# on an engine by the shared run_compose.sh (README "Docker").

# Where the binaries come from: BINARIES=source (the default) compiles them in the build stage
# below; BINARIES=prebuilt takes the three from docker/prebuilt/ in the build context instead
# (CI's container check puts there the binaries its tests just ran, so CI compiles the
# workspace once; the build stage and its base image are then not used).
ARG BINARIES=source

# --- build: an official Rust image (the workspace needs rustc >= 1.90, edition 2024).
# The protos compile with protox, so no system protoc is needed.
FROM rust:1-bookworm AS build
WORKDIR /src
# Every workspace member's manifest must be present for cargo to load the workspace.
COPY Cargo.toml Cargo.lock ./
COPY domain domain
COPY perception perception
COPY proto proto
COPY serving serving
COPY server server
COPY sim sim
COPY client client
COPY tests tests
# Read at compile time (the generator's template is an include_str!); tests/docker_files.rs
# fails when a file a crate embeds or a build script reads is not copied into this stage.
COPY scenarios scenarios
# Lean binaries: the release profile's line tables (kept for local backtraces) are most of a
# binary's size (the planner: 67 MB with them, 10.7 MB without), and the symbol table is a
# quarter of the rest (8.0 MB without). Panic messages keep their file:line (that is data, not
# debug info); only RUST_BACKTRACE's frames are unnamed in the image.
# The target cache outlives builds, and cargo judges the workspace's sources fresh by mtime:
# COPY keeps the context's mtimes, so a source edited before the cache's last build (a clone,
# an older checkout) would ship a stale binary. Touching them rebuilds the workspace's crates
# each time (about a minute); the dependencies stay cached.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    find domain perception proto serving server sim client tests scenarios -type f -exec touch {} + \
 && CARGO_PROFILE_RELEASE_DEBUG=false CARGO_PROFILE_RELEASE_STRIP=symbols \
    cargo build --release --locked \
        --bin taskspace --bin taskspace-planner --bin taskspace-sim \
 && install -D -m 0755 -t /dist/bin \
        target/release/taskspace target/release/taskspace-planner target/release/taskspace-sim

FROM build AS binaries-source
FROM scratch AS binaries-prebuilt
COPY docker/prebuilt/ /dist/bin/
FROM binaries-${BINARIES} AS binaries

# --- runtime: slim Debian (same glibc as the build image), no compiler, no cargo.
# The user: uid/gid 10001, a regular (not --system) account, so useradd has no range to warn
# about and the id matches no host account; no home, no lastlog/faillog entry.
FROM debian:bookworm-slim
RUN groupadd --gid 10001 taskspace \
 && useradd --uid 10001 --gid taskspace --no-create-home --no-log-init \
        --home-dir /app --shell /usr/sbin/nologin taskspace \
 && mkdir -p /app /out \
 && chown taskspace:taskspace /out
COPY --from=binaries /dist/bin/ /usr/local/bin/
# Runs the command as given; started as root (compose's demo) it runs it as the owner of
# /out instead, so the report on the host belongs to whoever owns ./out (docker/entrypoint.sh).
COPY --chmod=0755 docker/entrypoint.sh /usr/local/bin/taskspace-entrypoint
WORKDIR /app
COPY scenarios scenarios
USER taskspace:taskspace
# 50051: taskspace.v1.Planner (taskspace-planner); 50052: taskspace.v1.Bridge (taskspace-sim).
EXPOSE 50051 50052
# grpc.health.v1 check of the planner; the compose file overrides it for the sim service.
HEALTHCHECK --interval=5s --timeout=5s --start-period=10s --retries=6 \
    CMD ["taskspace-planner", "probe", "--addr", "http://127.0.0.1:50051"]
ENTRYPOINT ["taskspace-entrypoint"]
CMD ["taskspace-planner", "--listen", "0.0.0.0:50051"]
