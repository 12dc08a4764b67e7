#!/usr/bin/env bash
# Builds the ffsr-cosim image (docker/Dockerfile) with podman, storage in the project's
# container cache (scripts/container_env.sh).
#
#   bash scripts/container_image.sh            # -> localhost/ffsr-cosim:latest
#
#   FFSR_BASE_IMAGE   the Debian 12 base. Default: localhost/ffsr-debian:bookworm, made here
#                     by debootstrap (no registry needed; its tarball is cached). Set it to
#                     docker.io/library/debian:bookworm-slim where a registry is reachable.
#                     (scripts/container_base.sh; FFSR_DEBIAN_MIRROR and
#                     FFSR_DEBIAN_SECURITY_MIRROR are read there).
#   FFSR_IMAGE        the image name (default localhost/ffsr-cosim:latest)
# apt runs inside the build with the host's network (--network host).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/container_env.sh"
cd "$ROOT"

FFSR_IMAGE="${FFSR_IMAGE:-localhost/ffsr-cosim:latest}"
LOCAL_BASE=localhost/ffsr-debian:bookworm
BASE="${FFSR_BASE_IMAGE:-$LOCAL_BASE}"
log() { echo "container_image: $*" >&2; }
t0=$SECONDS

# The build containers' bundles go to this cache's tmp/ (not /var/tmp), so that what an
# interrupted build leaves can be told from anybody else's.
build_tmp="$FFSR_CONTAINER_CACHE/tmp"
mkdir -p "$build_tmp"

# Stops and removes what builds of this cache left: RUN steps still running under runc
# (a stopped `podman build` does not stop them), and the builds' working containers.
sweep() {
  runc list --format json 2>/dev/null | python3 -c '
import json, sys
for c in json.load(sys.stdin) or []:
    if c.get("bundle", "").startswith(sys.argv[1]):
        print(c["id"])' "$build_tmp/" | while read -r id; do
    runc kill "$id" KILL >/dev/null 2>&1 || true
    for _ in 1 2 3 4 5 6 7 8 9 10; do runc delete -f "$id" >/dev/null 2>&1 && break; sleep 0.2; done
  done
  for id in $(podman ps -a --external --format '{{.ID}} {{.Names}}' | awk '$2 ~ /-working-container$/ {print $1}'); do
    podman rm -f "$id" >/dev/null 2>&1 || true
  done
}

# One build at a time per cache, so that the sweep never touches a build in progress.
exec 9> "$FFSR_CONTAINER_CACHE/build.lock"
flock 9
sweep

# Runs podman in its own process group; if this script is stopped, so are podman and its
# build container, and no compiler is left running.
run_podman() {
  TMPDIR="$build_tmp" setsid podman "$@" &
  local pid=$!
  # (|| true: under set -e a failing kill would end the trap before the sweep)
  trap "kill -TERM -- -$pid 2>/dev/null || true; sleep 2; kill -KILL -- -$pid 2>/dev/null || true; sweep || true; exit 143" TERM INT HUP
  local rc=0
  wait "$pid" || rc=$?
  trap - TERM INT HUP
  return $rc
}

[ "$BASE" != "$LOCAL_BASE" ] || bash scripts/container_base.sh

t1=$SECONDS
: > "$FFSR_CONTAINER_CACHE/build.log"
log "building $FFSR_IMAGE from docker/Dockerfile (BASE=$BASE) ..."
# The build stage is tagged too (FFSR_IMAGE-build), so that its cached layers are not
# "dangling": pruning then removes only what earlier builds left behind.
build_tag="${FFSR_IMAGE%:*}-build:${FFSR_IMAGE##*:}"
for target in build final; do
  # cpu-shares: a build container is one cgroup, which the kernel weighs like a single host
  # process; give it the weight of the nproc compiler processes it runs, or a loaded machine
  # starves it several times more than a build on the host.
  args=(build --network host --layers --cpu-shares "$((1024 * $(nproc)))" --build-arg "BASE=$BASE" --build-arg "FFSR_VERSION=$(git describe --always --dirty --tags 2>/dev/null || echo unknown)" -f docker/Dockerfile)
  if [ "$target" = build ]; then args+=(--target build -t "$build_tag"); else args+=(-t "$FFSR_IMAGE"); fi
  run_podman "${args[@]}" . >> "$FFSR_CONTAINER_CACHE/build.log" 2>&1 \
    || { log "image build failed; see $FFSR_CONTAINER_CACHE/build.log"; tail -n 30 "$FFSR_CONTAINER_CACHE/build.log" >&2; exit 1; }
done
podman image prune -f >/dev/null 2>&1 || true
size="$(podman image inspect --format '{{.Size}}' "$FFSR_IMAGE")"
log "image $FFSR_IMAGE built in $((SECONDS - t1)) s ($((size / 1000000)) MB); total $((SECONDS - t0)) s"
