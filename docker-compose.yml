# The whole loop in one `docker compose up`: a planner, a sim bridge and a demo client that
# waits for both to be healthy, runs the closed loop on scenarios/clean.json and writes its
# report to ./out (index.html, run.json, models.json).
#
# All three services run the one image of the top-level Dockerfile; each names `build: .` so
# that `docker compose up` builds it (BuildKit's cache makes the second and third builds
# no-ops) instead of trying to pull `taskspace:local` from a registry.
#
# scripts/compose-local.sh runs this same topology as plain processes on loopback ports, and
# tests/docker_files.rs checks every command and flag here against the binaries' --help.
# Kept to plain block YAML (no anchors, no multi-line strings) so that test can read it.

services:
  planner:
    build: .
    image: taskspace:local
    command: ["taskspace-planner", "--listen", "0.0.0.0:50051"]
    ports:
      - "127.0.0.1:50051:50051"
    healthcheck:
      test: ["CMD", "taskspace-planner", "probe", "--addr", "http://127.0.0.1:50051"]
      interval: 5s
      timeout: 5s
      start_period: 10s
      retries: 6
    stop_grace_period: 10s

  sim:
    build: .
    image: taskspace:local
    command: ["taskspace-sim", "serve", "--listen", "0.0.0.0:50052"]
    ports:
      - "127.0.0.1:50052:50052"
    healthcheck:
      test: ["CMD", "taskspace-sim", "probe", "--addr", "http://127.0.0.1:50052"]
      interval: 5s
      timeout: 5s
      start_period: 10s
      retries: 6
    stop_grace_period: 10s

  demo:
    build: .
    image: taskspace:local
    depends_on:
      planner:
        condition: service_healthy
      sim:
        condition: service_healthy
    command: ["taskspace", "run", "scenarios/clean.json", "--planner", "http://planner:50051", "--sim", "http://sim:50052", "--report", "/out"]
    # Started as root only so that the image's entrypoint (docker/entrypoint.sh) can run the
    # demo as the owner of the mounted ./out: the report is then the host user's, whoever
    # that is (root, uid 1000, any other). Create ./out first, or the engine creates it owned
    # by root. TASKSPACE_UID/TASKSPACE_GID (both) run the demo as exactly that user instead.
    user: "${TASKSPACE_UID:-0}:${TASKSPACE_GID:-0}"
    volumes:
      - ./out:/out
    healthcheck:
      disable: true
    restart: "no"
