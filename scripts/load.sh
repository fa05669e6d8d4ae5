#!/usr/bin/env bash
# Load on loopback: 64 concurrent streaming plans against one release planner, bounded in count
# (REQUESTS, default 128) and time (120 s), twice: with the default --max-jobs (2 x cores: the
# rest are refused at once with RESOURCE_EXHAUSTED) and with --max-jobs 64 (all admitted).
# Prints completed / rejected / p50 and p99 time to first plan / the server's peak memory.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-target}"
cargo build --release -q -p taskspace-server --bin taskspace-planner -p taskspace-client --bin taskspace
bin="$CARGO_TARGET_DIR/release"
port="${PORT:-50561}"
run() {
  local label="$1"; shift
  "$bin/taskspace-planner" --listen "127.0.0.1:$port" "$@" 2>/dev/null &
  local pid=$!
  trap 'kill "$pid" 2>/dev/null || true' EXIT
  for _ in $(seq 50); do
    "$bin/taskspace-planner" probe --addr "http://127.0.0.1:$port" >/dev/null 2>&1 && break
    sleep 0.1
  done
  echo "== $label"
  "$bin/taskspace" load --no-retry --url "http://127.0.0.1:$port" --concurrency "${CONCURRENCY:-64}" \
    --requests "${REQUESTS:-128}" --budget-ms "${BUDGET_MS:-500}" --timeout-s 120 \
    --scenario "${SCENARIO:-scenarios/tset3.json}" --server-pid "$pid" || true
  kill -TERM "$pid"; wait "$pid" 2>/dev/null || true
  trap - EXIT
}
run "planner with default limits (--max-jobs = 2 x $(nproc) cores)"
run "planner with --max-jobs 64" --max-jobs 64
