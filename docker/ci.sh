#!/usr/bin/env bash
# CI's container check: builds the image and runs the compose demo on the local Docker engine,
# exactly as the README's compose command does, with the two base images made from Debian
# packages where there is no registry (docker/make_base_images.sh; skipped when the engine
# already has them). Prints one line saying SKIPPED, with why, when no engine answers; fails
# when the image does not build, a service is not healthy, or the demo does not exit 0.
#
# Usage: docker/ci.sh   (from anywhere; checks the checkout this script is in)
set -euo pipefail
cd "$(dirname "$0")/.."
t0=$(date +%s)
skip() { echo "container check: SKIPPED ($*)"; exit 0; }

command -v docker >/dev/null || skip "no docker CLI on PATH"
timeout 20 docker info >/dev/null 2>&1 || skip "no Docker engine answers (docker info failed)"
have_bases() {
    docker image inspect rust:1-bookworm >/dev/null 2>&1 \
        && docker image inspect debian:bookworm-slim >/dev/null 2>&1
}
if ! have_bases; then
    [ "$(id -u)" = 0 ] || skip "the base images are missing and making them needs root"
    bash docker/make_base_images.sh
fi
t1=$(date +%s)
if ! command -v docker-compose >/dev/null && ! docker compose version >/dev/null 2>&1; then
    [ "$(id -u)" = 0 ] || skip "no compose tool, and installing one needs root"
    apt-get install -y -q docker-compose >/dev/null
fi
# The README's plain command (the compose file's default user), as whoever runs CI.
AS_README=1 bash docker/run_compose.sh .
t2=$(date +%s)
echo "container check: base images $((t1 - t0)) s, compose build + demo + single run $((t2 - t1)) s"
