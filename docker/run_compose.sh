#!/usr/bin/env bash
# The project's end-to-end check of its Dockerfile and docker-compose.yml on the local Docker
# engine (run by docker/ci.sh in CI, and by hand after changing the container files):
#
#   1. `mkdir -p out && DOCKER_BUILDKIT=1 <compose> up --build --exit-code-from demo` in a scratch
#      copy of the checkout (the checkout itself is never written to): the image builds, planner
#      and sim become healthy (their compose health checks), the demo runs the closed loop and
#      exits 0, out/index.html is written and owned by the invoking user;
#   2. `docker run --rm -p 127.0.0.1:50051:50051 taskspace:local`: the image's own HEALTHCHECK
#      turns healthy, a probe from the host answers SERVING, and `docker stop` ends it within
#      its grace period (SIGTERM, not SIGKILL);
#   3. `<compose> down`, the single container removed; images are kept.
#
# The last line printed is one summary, e.g.
#   compose: build ok (340 s, 335 MB), planner healthy, sim healthy, demo exit 0, report ok; run: healthy (5.4 s), host probe ok, stop 0.2 s (exit 0); 395 s
# ("build ok (N s": from start to the containers' creation; a warm cache makes it 1-2 s.)
# and the exit status is non-zero if any step failed.
#
# Usage: run_compose.sh CHECKOUT
# Needs: the base images `rust:1-bookworm` and `debian:bookworm-slim` (make_base_images.sh makes
#        them where there is no registry), docker, and `docker compose` or `docker-compose`.
# Env:   WORKDIR       scratch copy (default: a new /tmp/run_compose.XXXXXX, kept, printed)
#        KEEP_SYNTAX=1 keep the Dockerfile's `# syntax=` line (needs a registry to pull the
#                      frontend image; by default the copy drops it and uses the engine's
#                      built-in Dockerfile frontend, which has RUN --mount)
#        UP_TIMEOUT    seconds for the whole `up --build` (default 1800)
#        COLD=1        first `docker builder prune -af`: drops this engine's whole build cache,
#                      the cargo registry and target cache mounts included, to time a cold build
#        AS_README=1   run the README's plain command: no TASKSPACE_UID/GID set, so the demo
#                      runs as the compose file's default user
#        PREBUILT=DIR  the image takes taskspace, taskspace-planner and taskspace-sim from DIR
#                      (copied to the scratch copy's docker/prebuilt/) instead of compiling them:
#                      `<compose> build --build-arg BINARIES=prebuilt`, then `up` without
#                      --build. CI uses the binaries its tests ran (the Dockerfile's build stage
#                      is then not run; without PREBUILT it is, from a cold or warm cache)
#        TASKSPACE_UID / TASKSPACE_GID  the demo's user (default: the invoking user's ids, as
#                      the README says to set when your uid is not 1000)
#
# Adaptations to an engine without a registry, each printed as "adapt: ..." when made (none of
# them touches the checkout):
#   - `# syntax=docker/dockerfile:1` is removed from the copy's Dockerfile (unless KEEP_SYNTAX=1);
#   - if the `docker` on PATH has BuildKit only through a buildx plugin that is missing (CLI >= 23
#     without buildx), compose is run with a `docker` that talks to the engine's built-in
#     BuildKit itself: a client older than 23 (Debian's docker.io ships /usr/bin/docker).
set -uo pipefail

log()  { printf '[run_compose] %s\n' "$*" >&2; }
die()  { log "error: $*"; echo "compose: FAILED ($*)"; exit 2; }
now()  { date +%s.%N; }
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }

[ $# -eq 1 ] || { echo "usage: $0 CHECKOUT" >&2; exit 2; }
SRC=$(cd "$1" 2>/dev/null && pwd) || die "no such checkout: $1"
[ -f "$SRC/Dockerfile" ] && [ -f "$SRC/docker-compose.yml" ] || die "$SRC has no Dockerfile/docker-compose.yml"
if [ -n "${PREBUILT:-}" ]; then
    PREBUILT=$(cd "$PREBUILT" 2>/dev/null && pwd) || die "PREBUILT: no such folder"
fi
T0=$(now)
UP_TIMEOUT=${UP_TIMEOUT:-1800}
IMAGE=taskspace:local
PROJECT=taskspace_check
SINGLE=taskspace_check_single

command -v docker >/dev/null || die "no docker CLI"
timeout 20 docker info >/dev/null 2>&1 || die "docker engine not reachable"
for img in rust:1-bookworm debian:bookworm-slim; do
    docker image inspect "$img" >/dev/null 2>&1 \
        || log "warning: base image $img not in the engine's store (make_base_images.sh); the build will try to pull it"
done

# Ports the compose file publishes must be free on loopback.
for port in 50051 50052; do
    if ss -Hltn "sport = :$port" 2>/dev/null | grep -q .; then
        die "port 127.0.0.1:$port is in use (another planner/sim?); stop it first"
    fi
done

# --- a docker client that can build with BuildKit
SHIM=""
docker_ok_for_buildkit() {  # $1: path of a docker client
    "$1" buildx version >/dev/null 2>&1 && return 0
    local v; v=$("$1" version --format '{{.Client.Version}}' 2>/dev/null) || return 1
    [ "${v%%.*}" -lt 23 ] 2>/dev/null
}
DOCKER_BIN=$(command -v docker)
if ! docker_ok_for_buildkit "$DOCKER_BIN"; then
    alt=""
    for cand in /usr/bin/docker /usr/local/bin/docker; do
        [ -x "$cand" ] && [ "$cand" != "$DOCKER_BIN" ] && docker_ok_for_buildkit "$cand" && { alt=$cand; break; }
    done
    [ -n "$alt" ] || die "$DOCKER_BIN has no buildx plugin and no pre-23 docker client was found: DOCKER_BUILDKIT=1 builds cannot run"
    SHIM=$(mktemp -d /tmp/run_compose_shim.XXXXXX)
    ln -s "$alt" "$SHIM/docker"
    export PATH="$SHIM:$PATH"
    log "adapt: $DOCKER_BIN ($("$DOCKER_BIN" version --format '{{.Client.Version}}' 2>/dev/null)) has no buildx; using $alt ($("$alt" version --format '{{.Client.Version}}')) for builds"
fi

# --- compose v2 plugin, else compose v1
if docker compose version >/dev/null 2>&1; then
    COMPOSE=(docker compose); COMPOSE_NAME="docker compose $(docker compose version --short 2>/dev/null)"
elif command -v docker-compose >/dev/null; then
    COMPOSE=(docker-compose); COMPOSE_NAME="docker-compose $(docker-compose version --short 2>/dev/null)"
else
    die "neither 'docker compose' nor 'docker-compose' is installed"
fi
log "compose: $COMPOSE_NAME; docker (builds): $(docker version --format 'client {{.Client.Version}}, engine {{.Server.Version}}')"

# --- scratch copy of the checkout: tracked and untracked-but-not-ignored files, as git sees them
WORKDIR=${WORKDIR:-$(mktemp -d /tmp/run_compose.XXXXXX)}
mkdir -p "$WORKDIR"
GIT=(git -c safe.directory="$SRC" -C "$SRC")   # the checkout may belong to another user
if "${GIT[@]}" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    "${GIT[@]}" ls-files -z --cached --others --exclude-standard \
        | (cd "$SRC" && tar --null -T - -cf - 2>/dev/null) | tar -C "$WORKDIR" -xf - \
        || die "copying $SRC"
    REV=$("${GIT[@]}" rev-parse --short HEAD 2>/dev/null)$("${GIT[@]}" diff --quiet HEAD 2>/dev/null || echo "+dirty")
else
    tar -C "$SRC" --exclude=./target --exclude=./out --exclude=./.git -cf - . | tar -C "$WORKDIR" -xf - || die "copying $SRC"
    REV="(not git)"
fi
log "checkout $SRC at $REV copied to $WORKDIR"
cd "$WORKDIR" || die "cd $WORKDIR"
UP_BUILD=(--build)
if [ -n "${PREBUILT:-}" ]; then
    mkdir -p docker/prebuilt
    for b in taskspace taskspace-planner taskspace-sim; do
        [ -x "$PREBUILT/$b" ] || die "PREBUILT=$PREBUILT has no executable $b"
        cp "$PREBUILT/$b" docker/prebuilt/
    done
    UP_BUILD=()
    log "adapt: PREBUILT=$PREBUILT: the image takes its binaries from there (BINARIES=prebuilt)"
fi
if [ "${KEEP_SYNTAX:-0}" != 1 ] && head -n 1 Dockerfile | grep -q '^# *syntax='; then
    log "adapt: removed '$(head -n 1 Dockerfile)' from the copy's Dockerfile (no registry to pull the frontend image from)"
    sed -i '1d' Dockerfile
fi

if [ "${AS_README:-0}" = 1 ]; then
    unset TASKSPACE_UID TASKSPACE_GID   # the README's plain command: the compose file's own default user
else
    export TASKSPACE_UID=${TASKSPACE_UID:-$(id -u)} TASKSPACE_GID=${TASKSPACE_GID:-$(id -g)}
fi
export DOCKER_BUILDKIT=1 COMPOSE_DOCKER_CLI_BUILD=1 BUILDKIT_PROGRESS=plain
log "demo user: ${TASKSPACE_UID:-compose default}:${TASKSPACE_GID:-compose default} (invoking user: $(id -u):$(id -g))"
rm -rf out && mkdir -p out
if [ "${COLD:-0}" = 1 ]; then
    log "COLD=1: docker builder prune -af (build cache and cache mounts)"
    docker builder prune -af >/dev/null || die "docker builder prune failed"
fi

# A service's container (running or exited), by compose's labels: the same for v1 and v2.
svc_id() {
    docker ps -aq --filter "label=com.docker.compose.project=$PROJECT" \
        --filter "label=com.docker.compose.service=$1" | head -n 1
}

cleanup() {
    [ -n "${RENICE_PID:-}" ] && kill "$RENICE_PID" 2>/dev/null
    [ -n "${HEALTH_PID:-}" ] && kill "$HEALTH_PID" 2>/dev/null
    docker rm -f "$SINGLE" >/dev/null 2>&1
    (cd "$WORKDIR" && timeout 60 "${COMPOSE[@]}" -p "$PROJECT" down --remove-orphans >/dev/null 2>&1)
    [ -n "$SHIM" ] && rm -rf "$SHIM"
}
trap cleanup EXIT

# The build runs in the engine's BuildKit, not under this shell: lower the priority of the
# build's processes (cgroup /docker/buildkit/...) so a concurrent build elsewhere is not starved.
(
    end=$(( $(date +%s) + UP_TIMEOUT ))
    while [ "$(date +%s)" -lt "$end" ]; do
        for f in /proc/[0-9]*/cgroup; do
            grep -q ':/docker/buildkit/' "$f" 2>/dev/null || continue
            p=${f#/proc/}; p=${p%/cgroup}
            [ "$(ps -o ni= -p "$p" 2>/dev/null | tr -d ' ')" = 10 ] || renice -n 10 -p "$p" >/dev/null 2>&1
        done
        sleep 3
    done
) &
RENICE_PID=$!

# First time each server container reports healthy (or unhealthy), as seconds since it started.
started_at() { date -d "$(docker inspect --format '{{.State.StartedAt}}' "$1")" +%s.%N; }
HEALTH_DIR=$WORKDIR/.health; mkdir -p "$HEALTH_DIR"
(
    end=$(( $(date +%s) + UP_TIMEOUT ))
    while [ "$(date +%s)" -lt "$end" ]; do
        for svc in planner sim; do
            [ -e "$HEALTH_DIR/$svc" ] && continue
            id=$(svc_id "$svc")
            [ -n "$id" ] || continue
            st=$(docker inspect --format '{{if .State.Health}}{{.State.Health.Status}}{{end}}' "$id" 2>/dev/null)
            case $st in healthy|unhealthy) echo "$st $(secs "$(started_at "$id")" "$(now)")" >"$HEALTH_DIR/$svc" ;; esac
        done
        [ -e "$HEALTH_DIR/planner" ] && [ -e "$HEALTH_DIR/sim" ] && break
        sleep 0.5
    done
) &
HEALTH_PID=$!

# --- 1. compose up
LOG=$WORKDIR/compose-up.log
stamp() { while IFS= read -r line; do printf '%(%s)T %s\n' -1 "$line"; done; }
UP_RC=0
if [ -n "${PREBUILT:-}" ]; then
    log "running: ${COMPOSE[*]} -p $PROJECT build --build-arg BINARIES=prebuilt (log: $LOG)"
    timeout "$UP_TIMEOUT" nice "${COMPOSE[@]}" -p "$PROJECT" build --build-arg BINARIES=prebuilt 2>&1 \
        | stamp >"$LOG"
    UP_RC=${PIPESTATUS[0]}
fi
if [ "$UP_RC" = 0 ]; then
    log "running: mkdir -p out && DOCKER_BUILDKIT=1 ${COMPOSE[*]} -p $PROJECT up ${UP_BUILD[*]} --exit-code-from demo (log: $LOG)"
    timeout "$UP_TIMEOUT" nice "${COMPOSE[@]}" -p "$PROJECT" up "${UP_BUILD[@]}" --exit-code-from demo 2>&1 \
        | stamp >>"$LOG"
    UP_RC=${PIPESTATUS[0]}
fi
T_UP=$(now)
kill "$RENICE_PID" 2>/dev/null; RENICE_PID=""
log "up exited $UP_RC after $(secs "$T0" "$T_UP") s"

FAIL=0
# Build: the containers exist only once the image was built.
if [ -n "$(svc_id planner)" ] && docker image inspect "$IMAGE" >/dev/null 2>&1; then
    T_BUILT=$(awk '/Creating .*planner/ { print $1; exit }' "$LOG")
    SIZE=$(docker image inspect "$IMAGE" --format '{{.Size}}' | awk '{ printf "%d MB", $1 / 1e6 }')
    BUILD="build ok ($SIZE)"
    [ -n "$T_BUILT" ] && BUILD="build ok ($(awk -v a="$T0" -v b="$T_BUILT" 'BEGIN { printf "%d", b - a }') s, $SIZE)"
    log "image $IMAGE: $SIZE"
else
    BUILD="build FAILED"; FAIL=1
    grep -E 'ERROR|error|failed' "$LOG" | tail -n 15 >&2
fi

kill "$HEALTH_PID" 2>/dev/null; HEALTH_PID=""
HEALTH=""
for svc in planner sim; do
    st=""; at=""
    [ -e "$HEALTH_DIR/$svc" ] && read -r st at <"$HEALTH_DIR/$svc"
    id=$(svc_id "$svc")
    if [ "$st" != healthy ] && [ -n "$id" ]; then
        # Docker marks a stopped container unhealthy, so a short run may end before the poller
        # saw "healthy": a passing check in the health log (the last 5) means it was healthy.
        first_ok=$(docker inspect --format '{{range .State.Health.Log}}{{if eq .ExitCode 0}}{{.Start}}{{"\n"}}{{end}}{{end}}' "$id" 2>/dev/null | head -n 1)
        if [ -n "$first_ok" ]; then
            st=healthy; at="$(secs "$(started_at "$id")" "$(date -d "${first_ok% UTC}" +%s.%N)") (from its health log)"
        fi
    fi
    if [ "$st" = healthy ]; then
        HEALTH+=", $svc healthy"; log "$svc: healthy ${at} s after start"
        [ -n "$id" ] && log "$svc probe said: $(docker inspect --format '{{range .State.Health.Log}}{{if eq .ExitCode 0}}{{.Output}}{{end}}{{end}}' "$id" 2>/dev/null | head -n 1)"
    else
        if [ -n "$st" ]; then HEALTH+=", $svc $st"; else HEALTH+=", $svc never healthy"; fi
        FAIL=1
        log "$svc: ${st:-no health status}"
        [ -n "$id" ] && docker inspect --format '{{range .State.Health.Log}}  check rc {{.ExitCode}}: {{.Output}}{{"\n"}}{{end}}' "$id" >&2
    fi
done

DEMO_ID=$(svc_id demo)
if [ -n "$DEMO_ID" ]; then
    DEMO_RC=$(docker inspect --format '{{.State.ExitCode}}' "$DEMO_ID")
    log "demo printed (last lines):"
    docker logs --tail 8 "$DEMO_ID" 2>&1 | sed 's/^/    /' >&2
    SUMMARY_LINE=$(docker logs "$DEMO_ID" 2>&1 | grep -E '[0-9]+ pushes, [0-9]+ replans' | tail -n 1)
else
    DEMO_RC="none (never started)"
fi
[ "$DEMO_RC" = 0 ] && [ "$UP_RC" = 0 ] || FAIL=1
DEMO="demo exit $DEMO_RC"
[ "$UP_RC" != "$DEMO_RC" ] && DEMO+=" (up exit $UP_RC)"

if [ -s out/index.html ]; then
    OWNER=$(stat -c '%u:%g' out/index.html)
    if [ "$OWNER" = "$(id -u):$(id -g)" ]; then REPORT="report ok"; else REPORT="report owned by $OWNER, not $(id -u):$(id -g)"; FAIL=1; fi
    log "out/: $(cd out && ls | tr '\n' ' ')(owner $OWNER)"
else
    REPORT="report MISSING (no out/index.html)"; FAIL=1
fi

timeout 60 "${COMPOSE[@]}" -p "$PROJECT" down --remove-orphans >/dev/null 2>&1 || log "warning: compose down failed"

# --- 2. one container: the image's default command and HEALTHCHECK
RUN="run skipped (no image)"
if docker image inspect "$IMAGE" >/dev/null 2>&1; then
    docker rm -f "$SINGLE" >/dev/null 2>&1
    if docker run -d --rm --name "$SINGLE" -p 127.0.0.1:50051:50051 "$IMAGE" >/dev/null; then
        st=""; t1=$(now)
        for _ in $(seq 1 90); do   # start-period 10 s + 6 retries x 5 s, with room
            st=$(docker inspect --format '{{if .State.Health}}{{.State.Health.Status}}{{end}}' "$SINGLE" 2>/dev/null)
            [ "$st" = healthy ] || [ "$st" = unhealthy ] && break
            docker inspect "$SINGLE" >/dev/null 2>&1 || { st="exited"; break; }
            sleep 1
        done
        RUN="run: ${st:-no health} ($(secs "$t1" "$(now)") s)"
        [ "$st" = healthy ] || { FAIL=1; docker logs "$SINGLE" 2>&1 | tail -n 5 >&2; }
        # From the host, through the published port: the checkout's release binary if it has one,
        # else the same binary from the image on the host network namespace.
        HOST_PROBE="$SRC/target/release/taskspace-planner"
        if [ -x "$HOST_PROBE" ]; then
            out=$(timeout 10 "$HOST_PROBE" probe --addr http://127.0.0.1:50051 2>&1); prc=$?
            how="host probe"
        else
            out=$(timeout 20 docker run --rm --network host "$IMAGE" taskspace-planner probe --addr http://127.0.0.1:50051 2>&1); prc=$?
            how="probe via --network host"
        fi
        log "$how: rc $prc ${out:+($out)}"
        if [ "$prc" = 0 ]; then RUN+=", $how ok"; else RUN+=", $how FAILED (rc $prc)"; FAIL=1; fi
        # docker stop: SIGTERM, then SIGKILL after the grace period (10 s by default).
        WAITF=$WORKDIR/.single-exit
        (docker wait "$SINGLE" >"$WAITF" 2>/dev/null) &
        WAIT_PID=$!
        sleep 0.5
        ts=$(now)
        timeout 30 docker stop "$SINGLE" >/dev/null 2>&1
        te=$(now)
        wait "$WAIT_PID" 2>/dev/null
        ec=$(cat "$WAITF" 2>/dev/null); ec=${ec:-?}
        st_s=$(secs "$ts" "$te")
        RUN+=", stop $st_s s (exit $ec)"
        log "docker stop: $st_s s, exit code $ec (137 would mean SIGKILL after the grace period)"
        if [ "$ec" = 137 ] || awk -v s="$st_s" 'BEGIN { exit !(s >= 10) }'; then FAIL=1; fi
        docker inspect "$SINGLE" >/dev/null 2>&1 && { log "warning: $SINGLE still there after stop"; FAIL=1; }
    else
        RUN="run FAILED to start"; FAIL=1
    fi
fi

TOTAL=$(awk -v a="$T0" -v b="$(now)" 'BEGIN { printf "%d", b - a }')
[ -n "${SUMMARY_LINE:-}" ] && log "demo's summary: $SUMMARY_LINE"
log "work copy (log, out/): $WORKDIR"
echo "compose: $BUILD${HEALTH}, $DEMO, $REPORT; $RUN; $TOTAL s"
exit "$FAIL"
