#!/usr/bin/env bash
# Coverage-guided fuzzing (cargo-fuzz, libFuzzer) of the three targets in fuzz/:
#   plan_request    PlanRequest bytes -> decode -> validate -> a 200-node, 1 s plan -> encode
#   bridge_request  CreateWorld / ApplyPrimitive / ApplyTipPath bytes -> validate -> a bounded push
#   scenario_json   scenario / model JSON -> the client's and the sim's readers -> validation
# Each runs for SECONDS (default 60), one after another, from a corpus seeded with the shipped
# scenarios (fuzz/corpus/TARGET, kept between runs), and the script prints per target
# "TARGET: N executions, M crashes in S s" and a total. A crash leaves its input in
# fuzz/artifacts/TARGET/ and the script exits 1; once fixed, it goes to fuzz/regressions/TARGET/,
# which every run replays first.
#
# Usage: scripts/fuzz.sh [SECONDS] [TARGET...]
#   FUZZ_SMOKE=1  CI smoke: skip cleanly (exit 0) where cargo-fuzz or a toolchain that accepts
#                 libFuzzer's flags (RUSTC_BOOTSTRAP=1 -Z...) is missing.
# Needs: cargo install cargo-fuzz. Builds with RUSTC_BOOTSTRAP=1 on the stable toolchain,
# release with debug assertions (overflow checks), no sanitizer (safe Rust; throughput).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(plan_request bridge_request scenario_json)
export RUSTC_BOOTSTRAP=1
flags=(-s none -a)

skip() {
    if [ "${FUZZ_SMOKE:-0}" = 1 ]; then
        echo "fuzz smoke skipped: $1"
        exit 0
    fi
    echo "fuzz: $1" >&2
    exit 1
}
command -v cargo >/dev/null || skip "cargo is not installed"
cargo fuzz --version >/dev/null 2>&1 || skip "cargo-fuzz is not installed (cargo install cargo-fuzz)"
rustc -Z help >/dev/null 2>&1 || skip "this toolchain refuses -Z flags even with RUSTC_BOOTSTRAP=1"

if ! (cd fuzz && cargo fuzz build "${flags[@]}" 2>/tmp/fuzz-build.$$.log); then
    tail -30 /tmp/fuzz-build.$$.log >&2
    rm -f /tmp/fuzz-build.$$.log
    echo "fuzz: the targets do not build" >&2
    exit 1
fi
rm -f /tmp/fuzz-build.$$.log

total_runs=0
total_crashes=0
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
for t in "${targets[@]}"; do
    # The smoke starts from the seeds alone (replaying a grown corpus takes longer than it runs).
    if [ "${FUZZ_SMOKE:-0}" = 1 ]; then corpus="$scratch/$t"; else corpus="$PWD/fuzz/corpus/$t"; fi
    mkdir -p "$corpus" "fuzz/artifacts/$t"
    if [ -z "$(ls -A "$corpus")" ]; then
        case "$t" in
        scenario_json) cp scenarios/*.json "$corpus"/ ;;
        *) (cd fuzz && FUZZ_SEEDS_DIR="$corpus" cargo fuzz run "${flags[@]}" "$t" "$corpus" -- -runs=0 >/dev/null 2>&1) ;;
        esac
    fi
    before=$(ls "fuzz/artifacts/$t" | wc -l)
    log=$(mktemp)
    started=$(date +%s)
    status=0
    # Inputs that once crashed or hung (fuzz/regressions/TARGET, kept in git) run first, as seeds.
    regressions=()
    [ -d "fuzz/regressions/$t" ] && regressions=("$PWD/fuzz/regressions/$t")
    (cd fuzz && cargo fuzz run "${flags[@]}" "$t" "$corpus" "${regressions[@]}" -- \
        -max_total_time="$seconds" -timeout=20 -rss_limit_mb=3072 -print_final_stats=1 \
        >"$log" 2>&1) || status=$?
    took=$(($(date +%s) - started))
    runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
    runs=${runs:-0}
    crashes=$(($(ls "fuzz/artifacts/$t" | wc -l) - before))
    if [ "$status" -ne 0 ] && [ "$crashes" -eq 0 ]; then crashes=1; fi
    echo "$t: $runs executions, $crashes crashes in $took s (corpus $(ls "$corpus" | wc -l) inputs)"
    if [ "$crashes" -ne 0 ]; then
        grep -E 'panicked|ERROR|SUMMARY|Test unit written' "$log" | head -10
    fi
    rm -f "$log"
    total_runs=$((total_runs + runs))
    total_crashes=$((total_crashes + crashes))
done
echo "total: $total_runs executions, $total_crashes crashes (${seconds} s per target)"
[ "$total_crashes" -eq 0 ]
