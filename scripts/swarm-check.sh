#!/usr/bin/env bash
# The swarm stack (deploy/swarm/stack.yml) on this machine's Docker engine, for real, and the
# scale-out figures it gives. Not part of .ci/run (it takes minutes and a swarm); run by hand:
#
#   scripts/swarm-check.sh
#
# What it does, every step under a timeout, all traffic between the stack's own containers
# (the checks run in containers attached to the stack's overlay network, nothing is published):
#   0. a single-node swarm if there is none (`docker swarm init --advertise-addr 127.0.0.1`;
#      left active afterwards), the base images if missing (docker/make_base_images.sh), the
#      image taskspace:local from the top-level Dockerfile and taskspace-prometheus:local from
#      deploy/prometheus/ (BUILD=0 skips both builds when the images exist), promtool on
#      deploy/prometheus/swarm.yml;
#   1. `docker stack deploy --resolve-image never` (the images are local, no registry), then
#      waits for 3 healthy planner tasks, a healthy sim and Prometheus, and for the demo to end;
#   a. 64 concurrent plans (`taskspace load --concurrency 64 --requests 64` on
#      dns:///tasks.planner:50051) and the share of them each replica served, from each task's
#      own /metrics (the delta of taskspace_requests_total{method="Plan"} per task IP): each
#      must be within 20-45 %;
#   b. one `taskspace plan --portfolio 3` query (3 seeds on 3 replicas, one merged stream);
#   c. 20 plans, 4 at a time, during which one planner task's container is `docker kill`ed:
#      none of the 20 may fail (the client fails over), and the service must be back at 3
#      healthy tasks;
#   d. every metrics endpoint (each planner task, the sim) scraped, and Prometheus' targets API
#      showing each of them up;
#   then removes the stack (KEEP=1 leaves it) and prints one line per figure and a last summary
#   line; exits non-zero if any figure failed (2 if it could not get that far).
#
# Env: STACK (default taskspace_check; its network is ${STACK}_net), STACK_FILE (default
#      deploy/swarm/stack.yml), BUILD=0, KEEP=1,
#      LOAD_BUDGET_MS (a: 1000), KILL_SCENARIO (c: scenarios/tset12.json), KILL_BUDGET_MS
#      (c: 4000), KILL_AFTER_S (c: 3), HEALTH_TIMEOUT_S (180), DEMO_TIMEOUT_S (600).
# Needs: root (for make_base_images.sh, if the base images are missing), docker with a
#        BuildKit-capable client (as docker/run_compose.sh finds one).
set -uo pipefail
cd "$(dirname "$0")/.." || exit 2
ROOT=$PWD

STACK=${STACK:-taskspace_check}
STACK_FILE=${STACK_FILE:-deploy/swarm/stack.yml}
NET=${STACK}_net
IMAGE=taskspace:local
PROM_IMAGE=taskspace-prometheus:local
BUILD=${BUILD:-1}
KEEP=${KEEP:-0}
LOAD_BUDGET_MS=${LOAD_BUDGET_MS:-1000}
KILL_SCENARIO=${KILL_SCENARIO:-scenarios/tset12.json}
KILL_BUDGET_MS=${KILL_BUDGET_MS:-4000}
KILL_AFTER_S=${KILL_AFTER_S:-3}
HEALTH_TIMEOUT_S=${HEALTH_TIMEOUT_S:-180}
DEMO_TIMEOUT_S=${DEMO_TIMEOUT_S:-600}
# The stack's ports (tests/it/docker_files/deploy.rs checks them against deploy/swarm/stack.yml).
PLANNER=dns:///tasks.planner:50051
PLANNER_METRICS=9464
SIM_METRICS=9465
LABEL=taskspace.swarm-check=$STACK

WORK=$(mktemp -d /tmp/swarm-check.XXXXXX)
T0=$(date +%s)
log() { printf '[swarm-check] %s\n' "$*" >&2; }
now() { date +%s.%N; }
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }
FIGURES=()
FAILED=()
# figure NAME ok|fail TEXT: one line of the report.
figure() {
    local name=$1 ok=$2; shift 2
    if [ "$ok" = ok ]; then FIGURES+=("$name: $* -- ok"); else FIGURES+=("$name: $* -- FAILED"); FAILED+=("$name"); fi
    log "${FIGURES[-1]}"
}
report() {
    local n=${#FIGURES[@]} total
    total=$(( $(date +%s) - T0 ))
    printf '%s\n' "${FIGURES[@]}"
    if [ "${#FAILED[@]}" -eq 0 ]; then
        echo "swarm-check: ok ($n of $n figures) in $total s"
    else
        echo "swarm-check: FAILED (${#FAILED[@]} of $n figures: ${FAILED[*]}) in $total s"
    fi
}
die() {
    log "error: $*"
    FIGURES+=("abort: $*"); FAILED+=("abort")
    report
    exit 2
}

# --- cleanup: the check's own containers, then the stack (unless KEEP=1)
SHIM=""
RENICE_PID=""
stack_gone() { ! docker network inspect "$NET" >/dev/null 2>&1 && [ -z "$(docker service ls -q --filter "label=com.docker.stack.namespace=$STACK")" ]; }
# The stack, then its named volumes (the demo's report and samples, Prometheus' data: a
# stack rm keeps them, and a demo on the next deploy would resume the last one's samples).
remove_stack() {
    timeout 60 docker stack rm "$STACK" >/dev/null 2>&1
    local gone=""
    for _ in $(seq 1 60); do
        stack_gone && [ -z "$(docker ps -aq --filter "label=com.docker.stack.namespace=$STACK")" ] && { gone=1; break; }
        sleep 1
    done
    [ -n "$gone" ] || { log "warning: $STACK's services, containers or network still there after 60 s"; return 1; }
    vols=$(docker volume ls -q --filter "label=com.docker.stack.namespace=$STACK")
    [ -z "$vols" ] || timeout 60 docker volume rm $vols >/dev/null || { log "warning: volumes $vols not removed"; return 1; }
}
cleanup() {
    [ -n "$RENICE_PID" ] && kill "$RENICE_PID" 2>/dev/null
    ids=$(docker ps -aq --filter "label=$LABEL" 2>/dev/null)
    [ -n "$ids" ] && timeout 30 docker rm -f $ids >/dev/null 2>&1
    if [ "$KEEP" != 1 ] && docker info --format '{{.Swarm.LocalNodeState}}' 2>/dev/null | grep -qx active; then
        remove_stack
    fi
    [ -n "$SHIM" ] && rm -rf "$SHIM"
    log "logs: $WORK"
}
trap cleanup EXIT

command -v docker >/dev/null || die "no docker CLI"
timeout 20 docker info >/dev/null 2>&1 || die "no Docker engine answers"

# --- 0. swarm, images
state=$(timeout 20 docker info --format '{{.Swarm.LocalNodeState}}')
if [ "$state" != active ]; then
    log "no swarm ($state): docker swarm init --advertise-addr 127.0.0.1"
    timeout 60 docker swarm init --advertise-addr 127.0.0.1 >/dev/null || die "docker swarm init failed"
fi
if ! docker image inspect rust:1-bookworm >/dev/null 2>&1 || ! docker image inspect debian:bookworm-slim >/dev/null 2>&1; then
    [ "$(id -u)" = 0 ] || die "the base images are missing and making them needs root"
    timeout 1200 bash docker/make_base_images.sh >"$WORK/base-images.log" 2>&1 || die "docker/make_base_images.sh failed ($WORK/base-images.log)"
fi

# A docker client that builds with BuildKit (the Dockerfile's RUN --mount): a CLI with buildx,
# or one older than 23, which talks to the engine's built-in BuildKit itself (the CLI on PATH
# may be >= 23 without the buildx plugin: Debian's /usr/bin/docker is then the one).
docker_ok_for_buildkit() {
    "$1" buildx version >/dev/null 2>&1 && return 0
    local v; v=$("$1" version --format '{{.Client.Version}}' 2>/dev/null) || return 1
    [ "${v%%.*}" -lt 23 ] 2>/dev/null
}
BUILDER=$(command -v docker)
if ! docker_ok_for_buildkit "$BUILDER"; then
    alt=""
    for cand in /usr/bin/docker /usr/local/bin/docker; do
        [ -x "$cand" ] && [ "$cand" != "$BUILDER" ] && docker_ok_for_buildkit "$cand" && { alt=$cand; break; }
    done
    [ -n "$alt" ] || die "$BUILDER has no buildx plugin and no pre-23 docker client was found"
    log "adapt: $BUILDER has no buildx; building with $alt"
    BUILDER=$alt
fi

build() {  # build TAG CONTEXT LOG
    local t1; t1=$(now)
    # The build runs in the engine's BuildKit, not under this shell: lower its processes'
    # priority (cgroup /docker/buildkit/...) so a concurrent build elsewhere is not starved.
    (
        for _ in $(seq 1 600); do
            for f in /proc/[0-9]*/cgroup; do
                grep -q ':/docker/buildkit/' "$f" 2>/dev/null || continue
                p=${f#/proc/}; p=${p%/cgroup}
                renice -n 10 -p "$p" >/dev/null 2>&1
            done
            sleep 3
        done
    ) &
    RENICE_PID=$!
    DOCKER_BUILDKIT=1 BUILDKIT_PROGRESS=plain timeout 1800 nice "$BUILDER" build -t "$1" "$2" >"$3" 2>&1
    local rc=$?
    kill "$RENICE_PID" 2>/dev/null; RENICE_PID=""
    [ "$rc" = 0 ] || { tail -n 20 "$3" >&2; return 1; }
    BUILT="$1 ($(secs "$t1" "$(now)") s, $(docker image inspect "$1" --format '{{.Size}}' | awk '{ printf "%d MB", $1 / 1e6 }'))"
}
BUILDS=""
for pair in "$IMAGE ." "$PROM_IMAGE deploy/prometheus"; do
    set -- $pair
    if [ "$BUILD" = 1 ] || ! docker image inspect "$1" >/dev/null 2>&1; then
        log "building $1 from $2 (log: $WORK/build-${1%%:*}.log)"
        build "$1" "$2" "$WORK/build-${1%%:*}.log" || die "building $1 failed ($WORK/build-${1%%:*}.log)"
        BUILDS+="${BUILDS:+, }built $BUILT"
    else
        BUILDS+="${BUILDS:+, }$1 as it was (BUILD=0)"
    fi
done
promtool=$(timeout 60 docker run --rm --network none --label "$LABEL" -v "$ROOT/deploy/prometheus/swarm.yml:/swarm.yml:ro" \
    --entrypoint promtool "$PROM_IMAGE" check config /swarm.yml 2>&1)
if [ $? = 0 ]; then figure images ok "$BUILDS; promtool: deploy/prometheus/swarm.yml valid"
else figure images fail "$BUILDS; promtool: $(echo "$promtool" | tail -n 1)"; fi

# --- 1. deploy
if docker network inspect "$NET" >/dev/null 2>&1 || [ -n "$(docker service ls -q --filter "label=com.docker.stack.namespace=$STACK")" ] \
    || [ -n "$(docker volume ls -q --filter "label=com.docker.stack.namespace=$STACK")" ]; then
    log "removing the stack $STACK left from before"
    remove_stack || die "could not remove the old stack $STACK"
fi
t_deploy=$(now)
timeout 120 docker stack deploy --resolve-image never -c "$STACK_FILE" "$STACK" >"$WORK/deploy.log" 2>&1 \
    || { cat "$WORK/deploy.log" >&2; die "docker stack deploy failed: $(tail -n 1 "$WORK/deploy.log")"; }

containers() {  # containers SERVICE [health]: ids of the service's running containers
    docker ps -q --filter "label=com.docker.swarm.service.name=${STACK}_$1" ${2:+--filter health=$2}
}
healthy=0; sim_ok=0; prom_ok=0
end=$(( $(date +%s) + HEALTH_TIMEOUT_S ))
while [ "$(date +%s)" -lt "$end" ]; do
    healthy=$(containers planner healthy | wc -l)
    sim_ok=$(containers sim healthy | wc -l)
    prom_ok=$(containers prometheus healthy | wc -l)
    [ "$healthy" -ge 3 ] && [ "$sim_ok" -ge 1 ] && [ "$prom_ok" -ge 1 ] && break
    sleep 2
done
t_healthy=$(secs "$t_deploy" "$(now)")
if [ "$healthy" -ge 3 ] && [ "$sim_ok" -ge 1 ] && [ "$prom_ok" -ge 1 ]; then
    figure deploy ok "planner $healthy/3 healthy, sim healthy, prometheus healthy after $t_healthy s"
else
    docker stack ps --no-trunc "$STACK" >&2
    for s in planner sim prometheus; do docker service logs --tail 5 "${STACK}_$s" >&2 2>&1; done
    figure deploy fail "planner $healthy/3 healthy, sim $sim_ok/1, prometheus $prom_ok/1 after $t_healthy s"
    die "the stack is not healthy"
fi

# The demo: runs to success, tried again on failure (restart on-failure, 6 attempts at most:
# swarm has no depends_on, so its first try may come before the planner's name resolves).
demo_done=""; tries=0
end=$(( $(date +%s) + DEMO_TIMEOUT_S ))
while [ "$(date +%s)" -lt "$end" ]; do
    states=$(docker service ps --format '{{.CurrentState}}' "${STACK}_demo" 2>/dev/null)
    tries=$(printf '%s\n' "$states" | grep -c .)
    printf '%s\n' "$states" | grep -q '^Complete' && { demo_done=Complete; break; }
    [ "$(printf '%s\n' "$states" | grep -c '^Failed')" -ge 7 ] && { demo_done=Failed; break; }
    sleep 3
done
timeout 30 docker service logs --raw "${STACK}_demo" >"$WORK/demo.log" 2>&1
demo_line=$(grep -E '^[A-Za-z0-9_.-]+: [0-9]+ pushes' "$WORK/demo.log" | tail -n 1)
if [ "$demo_done" = Complete ]; then
    figure demo ok "Complete after $(secs "$t_deploy" "$(now)") s, $tries task(s): ${demo_line:-$(tail -n 1 "$WORK/demo.log")}"
else
    figure demo fail "${demo_done:-not done} after $(secs "$t_deploy" "$(now)") s, $tries task(s): $(tail -n 3 "$WORK/demo.log" | tr '\n' ' ')"
fi

# --- checks from containers on the stack's network
on_net() {  # on_net SECONDS IMAGE ARGS...: a container on the stack's network, removed after
    local t=$1; shift
    timeout "$t" docker run --rm --label "$LABEL" --network "$NET" "$@"
}
# Each planner task's IP and its Plan calls so far, one line each ("IP COUNT", COUNT ERR if its
# /metrics did not answer), from tasks.planner's A records.
SCRAPE_PLANNERS='
for ip in $(getent ahostsv4 tasks.planner | awk "{ print \$1 }" | sort -u); do
    m=$(curl -fsS --max-time 5 "http://$ip:$PORT/metrics") || { echo "$ip ERR"; continue; }
    printf "%s\n" "$m" | awk -v ip="$ip" "/^taskspace_requests_total[{]/ && /method=\"Plan\"/ { s += \$NF } END { printf \"%s %d\\n\", ip, s }"
done'
plan_calls() {
    on_net 60 -e PORT=$PLANNER_METRICS --entrypoint sh "$PROM_IMAGE" -c "$SCRAPE_PLANNERS" 2>>"$WORK/scrape.err"
}
load_figures() {  # the load's summary as "C completed, R refused, F failed; p50 ..., p99 ..."
    local f=$1 sum ttfp
    sum=$(grep -oE '[0-9]+ completed, [0-9]+ refused [^,]*, [0-9]+ failed' "$f" | tail -n 1 | sed 's/ (RESOURCE_EXHAUSTED)//')
    ttfp=$(grep -oE 'p50 [0-9.]+ ms, p99 [0-9.]+ ms' "$f" | tail -n 1)
    echo "${sum:-no summary}; first plan ${ttfp:-?}"
}
count() { grep -oE "[0-9]+ $2" "$1" | tail -n 1 | awk '{ print $1 }'; }

# --- a. 64 concurrent plans, the share each replica served
plan_calls >"$WORK/a-before.txt"
on_net 300 "$IMAGE" taskspace load --url "$PLANNER" --concurrency 64 --requests 64 \
    --budget-ms "$LOAD_BUDGET_MS" --scenario scenarios/clean.json >"$WORK/a-load.txt" 2>&1
a_rc=$?
plan_calls >"$WORK/a-after.txt"
shares=$(awk 'NR == FNR { before[$1] = $2; next }
    { ip[++n] = $1; d[n] = ($2 == "ERR" || before[$1] == "" || before[$1] == "ERR") ? -1 : $2 - before[$1] }
    END {
        total = 0; bad = (n != 3)
        for (i = 1; i <= n; i++) { if (d[i] < 0) bad = 1; else total += d[i] }
        for (i = 1; i <= n; i++) {
            p = (total > 0 && d[i] >= 0) ? 100 * d[i] / total : -1
            if (p < 20 || p > 45) bad = 1
            printf "%s%s %s (%.0f %%)", (i > 1 ? ", " : ""), ip[i], (d[i] < 0 ? "no metrics" : d[i]), p
        }
        printf "; %d Plan calls in all%s\n", total, (bad ? " BAD" : "")
    }' "$WORK/a-before.txt" "$WORK/a-after.txt")
a_ok=ok
[ "$a_rc" = 0 ] || a_ok=fail
case $shares in *BAD) a_ok=fail ;; esac
[ "$(count "$WORK/a-load.txt" completed)" = 64 ] || a_ok=fail
client_view=$(grep -E '^replica ' "$WORK/a-load.txt" | sed 's/^replica //' | paste -sd ',' - | sed 's/,/, /g')
figure a "$a_ok" "load --concurrency 64 --requests 64 exit $a_rc: $(load_figures "$WORK/a-load.txt"); served per task (its /metrics): ${shares% BAD} (each within 20-45 %); the client counted ${client_view:-nothing}"
[ "$a_ok" = ok ] || { log "load said:"; tail -n 12 "$WORK/a-load.txt" >&2; }

# --- b. one portfolio query: 3 seeds on 3 replicas, one merged anytime stream
on_net 120 "$IMAGE" taskspace plan scenarios/tset6.json --server "$PLANNER" --portfolio 3 \
    --budget-ms 2000 --out /tmp/plan.json >"$WORK/b-plan.txt" 2>&1
b_rc=$?
b_line=$(grep -v '^\s*$' "$WORK/b-plan.txt" | tail -n 1)
if [ "$b_rc" = 0 ]; then figure b ok "plan --portfolio 3 exit 0: $b_line"
else figure b fail "plan --portfolio 3 exit $b_rc: $b_line"; fi

# --- c. 20 plans, 4 at a time, one planner task killed mid-run: none may fail
KILLRUN=${STACK}_killrun
docker rm -f "$KILLRUN" >/dev/null 2>&1
t_c=$(now)
if timeout 30 docker run -d --name "$KILLRUN" --label "$LABEL" --network "$NET" "$IMAGE" \
    taskspace load --url "$PLANNER" --concurrency 4 --requests 20 --budget-ms "$KILL_BUDGET_MS" \
    --scenario "$KILL_SCENARIO" --timeout-s 240 >/dev/null; then
    sleep "$KILL_AFTER_S"
    victim=$(containers planner healthy | head -n 1)
    victim_name=$(docker inspect --format '{{.Name}}' "$victim" 2>/dev/null | sed 's|^/||; s|\.[a-z0-9]*$||')
    t_kill=$(secs "$t_c" "$(now)")
    timeout 30 docker kill "$victim" >/dev/null 2>&1 && killed=yes || killed=no
    running=$(docker inspect --format '{{.State.Running}}' "$KILLRUN" 2>/dev/null)
    c_rc=$(timeout 300 docker wait "$KILLRUN" 2>/dev/null || echo timeout)
    t_end=$(secs "$t_c" "$(now)")
    docker logs "$KILLRUN" >"$WORK/c-load.txt" 2>&1
    docker rm -f "$KILLRUN" >/dev/null 2>&1
    c_ok=ok
    [ "$killed" = yes ] && [ "$running" = true ] && [ "$c_rc" = 0 ] || c_ok=fail
    [ "$(count "$WORK/c-load.txt" failed)" = 0 ] && [ "$(count "$WORK/c-load.txt" completed)" = 20 ] || c_ok=fail
    mid="load still running then: $running"
    figure c "$c_ok" "$victim_name killed ($killed) at $t_kill s of $t_end s, $mid; load exit $c_rc: $(load_figures "$WORK/c-load.txt")"
    [ "$c_ok" = ok ] || { log "load said:"; tail -n 12 "$WORK/c-load.txt" >&2; }
else
    figure c fail "the load container did not start"
fi
# The killed task is replaced (restart_policy): back at 3 healthy tasks.
t_r=$(now); healthy=0
end=$(( $(date +%s) + HEALTH_TIMEOUT_S ))
while [ "$(date +%s)" -lt "$end" ]; do
    healthy=$(containers planner healthy | wc -l)
    [ "$healthy" -ge 3 ] && [ "$(containers planner | wc -l)" -eq 3 ] && break
    sleep 1
done
if [ "$healthy" -ge 3 ]; then figure recovery ok "planner back at $healthy/3 healthy tasks $(secs "$t_r" "$(now)") s after the run"
else figure recovery fail "planner at $healthy/3 healthy tasks after $HEALTH_TIMEOUT_S s"; fi

# --- d. every metrics endpoint, and Prometheus' view of them
SCRAPE_ALL='
scrape() {  # scrape NAME PORT: "NAME OK/N" for every address of tasks.NAME, and who did not answer
    n=0; ok=0; bad=""
    for ip in $(getent ahostsv4 "tasks.$1" | awk "{ print \$1 }" | sort -u); do
        n=$((n + 1))
        if curl -fsS --max-time 5 "http://$ip:$2/metrics" | grep -q "^taskspace_"; then ok=$((ok + 1)); else bad="$bad $ip"; fi
    done
    printf "%s %d/%d%s" "$1" "$ok" "$n" "${bad:+ (not answering:$bad)}"
}
echo "$(scrape planner "$PLANNER_PORT"), $(scrape sim "$SIM_PORT")"'
scraped=$(on_net 60 -e PLANNER_PORT=$PLANNER_METRICS -e SIM_PORT=$SIM_METRICS --entrypoint sh "$PROM_IMAGE" -c "$SCRAPE_ALL" 2>>"$WORK/scrape.err")
# Prometheus re-resolves every 5 s and scrapes every 5 s: the replacement task appears, the
# killed one drops out; wait until its targets are the 3 planner tasks and the sim, all up.
TARGETS='curl -fsS --max-time 5 http://prometheus:9090/api/v1/targets | jq -r "
    [.data.activeTargets[] | {job: .labels.job, health}] | group_by(.job)[]
    | \"\(.[0].job) \(map(select(.health == \"up\")) | length)/\(length)\""  | tr "\n" " "'
targets=""
end=$(( $(date +%s) + 90 ))
while [ "$(date +%s)" -lt "$end" ]; do
    targets=$(on_net 30 --entrypoint sh "$PROM_IMAGE" -c "$TARGETS" 2>>"$WORK/scrape.err")
    case " $targets" in *" planner 3/3 "*"sim 1/1 "*) break ;; esac
    sleep 3
done
d_ok=ok
[ "$scraped" = "planner 3/3, sim 1/1" ] || d_ok=fail
case " $targets" in *" planner 3/3 "*"sim 1/1 "*) ;; *) d_ok=fail ;; esac
figure d "$d_ok" "/metrics with taskspace_ series from ${scraped:-none}; Prometheus targets up: ${targets% }"

# --- the stack goes
if [ "$KEEP" = 1 ]; then
    figure teardown ok "KEEP=1: stack $STACK left running (docker stack rm $STACK)"
else
    t_rm=$(now)
    if remove_stack; then figure teardown ok "stack $STACK removed in $(secs "$t_rm" "$(now)") s"
    else figure teardown fail "stack $STACK not gone after 60 s"; fi
fi
report
[ "${#FAILED[@]}" -eq 0 ]
