#!/usr/bin/env bash
# Runs the docker-compose.yml topology as plain processes on loopback ports, wired exactly as
# the compose file wires the containers, for machines without a Docker engine:
#
#   compose service   container                           here
#   planner           taskspace-planner --listen 0.0.0.0:50051   --listen 127.0.0.1:$PLANNER_PORT
#   sim               taskspace-sim serve --listen 0.0.0.0:50052 --listen 127.0.0.1:$SIM_PORT
#   (healthchecks)    <bin> probe --addr http://127.0.0.1:PORT   the same, polled until serving
#   demo              taskspace run scenarios/clean.json --planner http://planner:50051
#                       --sim http://sim:50052 --report /out      ... http://127.0.0.1:PORT, --report ./out
#
# Usage: scripts/compose-local.sh            (PLANNER_PORT=50051 SIM_PORT=50052 OUT=out by default)
# The servers' logs go to $OUT/planner.log and $OUT/sim.log; both servers are stopped (SIGTERM)
# when the script exits, however it exits.
set -euo pipefail
cd "$(dirname "$0")/.."

PLANNER_PORT="${PLANNER_PORT:-50051}"
SIM_PORT="${SIM_PORT:-50052}"
OUT="${OUT:-out}"
TARGET="${CARGO_TARGET_DIR:-target}"
BIN="$TARGET/release"
HEALTH_TIMEOUT_S="${HEALTH_TIMEOUT_S:-60}"

echo "== building release binaries (into $TARGET)"
cargo build --release --bin taskspace --bin taskspace-planner --bin taskspace-sim

mkdir -p "$OUT"
pids=()
stop_servers() {
    local pid
    for pid in "${pids[@]}"; do
        kill -TERM "$pid" 2>/dev/null || true
    done
    for pid in "${pids[@]}"; do
        wait "$pid" 2>/dev/null || true
    done
    [ "${#pids[@]}" -eq 0 ] || echo "== stopped planner and sim"
}
trap stop_servers EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# Fail early instead of probing someone else's server on the same port.
for port in "$PLANNER_PORT" "$SIM_PORT"; do
    if (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then
        echo "port $port on 127.0.0.1 is already in use; set PLANNER_PORT / SIM_PORT" >&2
        exit 1
    fi
done

echo "== planner: taskspace-planner --listen 127.0.0.1:$PLANNER_PORT (log $OUT/planner.log)"
"$BIN/taskspace-planner" --listen "127.0.0.1:$PLANNER_PORT" >"$OUT/planner.log" 2>&1 &
pids+=("$!")
planner_pid="$!"
echo "== sim: taskspace-sim serve --listen 127.0.0.1:$SIM_PORT (log $OUT/sim.log)"
"$BIN/taskspace-sim" serve --listen "127.0.0.1:$SIM_PORT" >"$OUT/sim.log" 2>&1 &
pids+=("$!")
sim_pid="$!"

# wait_healthy NAME PID LOG PROBE...: the compose healthcheck's probe, polled until it passes.
wait_healthy() {
    local name="$1" pid="$2" log="$3"
    shift 3
    local deadline=$((SECONDS + HEALTH_TIMEOUT_S))
    until "$@" >/dev/null 2>&1; do
        if ! kill -0 "$pid" 2>/dev/null; then
            echo "$name exited before becoming healthy; its log:" >&2
            tail -n 20 "$log" >&2
            exit 1
        fi
        if [ "$SECONDS" -ge "$deadline" ]; then
            echo "$name not healthy after ${HEALTH_TIMEOUT_S}s; its log:" >&2
            tail -n 20 "$log" >&2
            exit 1
        fi
        sleep 0.2
    done
    echo "== $name healthy: $*"
}
wait_healthy planner "$planner_pid" "$OUT/planner.log" \
    "$BIN/taskspace-planner" probe --addr "http://127.0.0.1:$PLANNER_PORT"
wait_healthy sim "$sim_pid" "$OUT/sim.log" \
    "$BIN/taskspace-sim" probe --addr "http://127.0.0.1:$SIM_PORT"

echo "== demo: taskspace run scenarios/clean.json --planner http://127.0.0.1:$PLANNER_PORT --sim http://127.0.0.1:$SIM_PORT --report $OUT"
"$BIN/taskspace" run scenarios/clean.json \
    --planner "http://127.0.0.1:$PLANNER_PORT" \
    --sim "http://127.0.0.1:$SIM_PORT" \
    --report "$OUT"
echo "== report in $OUT/ (index.html, run.json, models.json)"
