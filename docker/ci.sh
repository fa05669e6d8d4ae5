#!/usr/bin/env bash
# CI's container check: builds the image and runs the compose demo on the local Docker engine,
# exactly as the README's compose command does, with the base images made from Debian packages
# where there is no registry (docker/make_base_images.sh; skipped when the engine already has
# them). Prints one line saying SKIPPED, with why, when no engine answers; fails when the image
# does not build, a service is not healthy, or the demo does not exit 0.
#
# Usage: docker/ci.sh          the whole check (from anywhere; checks the checkout it is in)
#        docker/ci.sh bases    only the base images (.ci/run starts this early, in the background)
# Env:   PREBUILT=DIR  the image takes its three binaries from DIR instead of compiling them
#                      (docker/run_compose.sh PREBUILT; only debian:bookworm-slim is needed).
#                      .ci/run passes the binaries its tests ran; without it the Dockerfile's
#                      build stage compiles them (about 400 s cold on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
t0=$(date +%s)
skip() { echo "container check: SKIPPED ($*)"; exit 0; }

command -v docker >/dev/null || skip "no docker CLI on PATH"
timeout 20 docker info >/dev/null 2>&1 || skip "no Docker engine answers (docker info failed)"
bases=(debian:bookworm-slim)
[ -n "${PREBUILT:-}" ] || bases+=(rust:1-bookworm)
have_bases() {
    local img
    for img in "${bases[@]}"; do docker image inspect "$img" >/dev/null 2>&1 || return 1; done
}
if ! have_bases; then
    [ "$(id -u)" = 0 ] || skip "the base images are missing and making them needs root"
    SLIM_ONLY=$([ -n "${PREBUILT:-}" ] && echo 1 || echo 0) bash docker/make_base_images.sh
fi
t1=$(date +%s)
if [ "${1:-}" = bases ]; then
    echo "container check: base images ${bases[*]} ready in $((t1 - t0)) s"
    exit 0
fi
if ! command -v docker-compose >/dev/null && ! docker compose version >/dev/null 2>&1; then
    [ "$(id -u)" = 0 ] || skip "no compose tool, and installing one needs root"
    apt-get install -y -q docker-compose >/dev/null
fi
# The README's plain command (the compose file's default user), as whoever runs CI.
AS_README=1 bash docker/run_compose.sh .
t2=$(date +%s)
how=$([ -n "${PREBUILT:-}" ] && echo "prebuilt binaries" || echo "binaries compiled in the build stage")
echo "container check ($how): base images $((t1 - t0)) s, compose build + demo + single run $((t2 - t1)) s"
