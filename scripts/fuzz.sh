#!/usr/bin/env bash
# Property-based fuzzing of request decoding + validation + a 200-node plan (tests/request_props.rs).
# cargo-fuzz needs a nightly toolchain, which this machine does not have; this runs the same
# pipeline under proptest for a fixed number of cases per property and prints
# "N executions, M crashes". Usage: PROPTEST_CASES=2000 scripts/fuzz.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export PROPTEST_CASES="${PROPTEST_CASES:-1000}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-target}"
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
cargo test --release -p taskspace-tests --test request_props -- --nocapture --test-threads 1 >"$log" 2>&1 || status=$?
grep -E 'executions, [0-9]+ crashes' "$log" || { tail -40 "$log"; exit 1; }
awk '/executions, [0-9]+ crashes/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^executions/) n += $i; if ($(i+1) ~ /^crashes/) m += $i } }
     END { printf "total: %d executions, %d crashes (PROPTEST_CASES=%s per property)\n", n, m, ENVIRON["PROPTEST_CASES"] }' "$log"
if [ "$status" -ne 0 ]; then tail -40 "$log"; fi
exit "$status"
