#!/usr/bin/env bash
# The fresh-machine check: a clean clone of the project runs the README's run command
# (`bash scripts/run.sh`: set-up, build, the default scenario) as root in a container made
# from the bare Debian 12 base (scripts/container_base.sh: debootstrap minbase, nothing
# preinstalled), the way a new user's machine would. Packages come from Debian's archive
# through the host's network; the container shares the host's loopback for DDS.
#
#   bash scripts/fresh_machine_check.sh [--out DIR] [--ref REF]
#
#   --out DIR   where the clone, its results and the log go (default results/fresh_machine)
#   --ref REF   what to clone (default HEAD: committed work only, as a new user gets it)
#   FFSR_FRESH_TIMEOUT_S   the limit for the whole run command (default 1500)
#
# Exit 0 when run.sh exits 0, the default scenario's summary says `completed`, overview.png is
# written, and the set-up
# installed nothing that only the tests need (podman, debootstrap, Fast DDS, Java, ...). Otherwise
# it fails loudly with the step that failed (the last "setup: step:" line run.sh printed,
# or "the run" after set-up) and the tail of the log. DIR/fresh.log holds everything.
set -euo pipefail
usage() { echo "usage: $0 [--out DIR] [--ref REF]" >&2; exit 2; }
out="" ref=HEAD
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$(realpath -m "${2:?}")"; shift 2 ;;
    --ref) ref="${2:?}"; shift 2 ;;
    *) usage ;;
  esac
done
source "$(dirname "${BASH_SOURCE[0]}")/container_env.sh"
cd "$ROOT"
out="${out:-$ROOT/results/fresh_machine}"
timeout_s="${FFSR_FRESH_TIMEOUT_S:-1500}"
log() { echo "fresh_machine_check: $*" >&2; }
fail() { log "FAILED: $*"; exit 1; }
t0=$SECONDS

bash scripts/container_base.sh || fail "step: making the Debian 12 base image (scripts/container_base.sh)"

rm -rf "$out"
mkdir -p "$out"
git clone --quiet --no-hardlinks "$ROOT" "$out/src" 2>"$out/clone.log" || fail "step: git clone of $ROOT ($(cat "$out/clone.log"))"
git -C "$out/src" checkout --quiet --detach "$(git rev-parse "$ref")" || fail "step: checking out $ref"
commit="$(git -C "$out/src" rev-parse --short HEAD)"
log "clean clone of $commit in $out/src; running 'bash scripts/run.sh' in a bare Debian 12 container ..."

# Downloaded .deb files are kept between checks (they are downloads, not installed packages),
# so a second check on the same machine does not fetch them again.
apt_cache="$FFSR_CONTAINER_CACHE/apt-archives"
mkdir -p "$apt_cache/partial"
name="ffsr-fresh-$$"
cleanup() { podman rm -f "$name" >/dev/null 2>&1 || true; }
trap cleanup EXIT
trap 'cleanup; exit 130' INT TERM HUP
rc=0
timeout --signal=TERM "$timeout_s" podman run --rm --name "$name" --network host \
  -v "$out/src:/root/ffsr-cosim" -v "$apt_cache:/var/cache/apt/archives" -w /root/ffsr-cosim \
  -e HOME=/root -e TERM=dumb localhost/ffsr-debian:bookworm \
  bash -c 'rc=0; bash scripts/run.sh results/default || rc=$?
           mkdir -p results; dpkg-query -W -f="\${binary:Package}\n" > results/installed-packages.txt; exit $rc' > "$out/fresh.log" 2>&1 || rc=$?
elapsed=$((SECONDS - t0))

summary="$out/src/results/default/summary.json"
end_reason="$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1])).get("end_reason"))' "$summary" 2>/dev/null || echo none)"
if [ "$rc" != 0 ] || [ "$end_reason" != completed ]; then
  failed_step="$(grep -o 'setup: FAILED at step: .*' "$out/fresh.log" | tail -n 1 | sed 's/setup: FAILED at step: //')"
  if [ -z "$failed_step" ]; then
    last_step="$(grep -o 'setup: step: .*' "$out/fresh.log" | tail -n 1 | sed 's/setup: step: //')"
    if [ "$last_step" = "build (cmake --build build)" ] && grep -q '^ffsr: run ' "$out/fresh.log"; then
      failed_step="the run (build/bin/ffsr run configs/default.json)"
    else
      failed_step="${last_step:-before set-up began}"
    fi
  fi
  [ "$rc" != 124 ] || failed_step="$failed_step (stopped after $timeout_s s)"
  echo "---- the last lines of $out/fresh.log ----" >&2
  tail -n 40 "$out/fresh.log" >&2
  fail "run.sh on a fresh Debian 12 (clone of $commit) exit $rc, end_reason $end_reason; step: $failed_step"
fi
[ -s "$out/src/results/default/overview.png" ] || fail "step: the run (it completed but wrote no overview.png; see $out/fresh.log)"
# What only the tests use must not come with a run (scripts/packages-test.txt).
test_only="$(grep -xE 'podman|podman-compose|debootstrap|libfastrtps.*|fastddsgen|openjdk-.*|default-jre.*|libgtest-dev|nodejs|npm|slurm-wlm|slurmctld|slurmd|slurm-client|munge' \
             "$out/src/results/installed-packages.txt" | tr '\n' ' ' || true)"
[ -z "$test_only" ] || fail "step: the run's set-up installed packages only the tests need: $test_only"
log "passed in $elapsed s: set-up, build and the default scenario ($end_reason) on a bare Debian 12 (clone of $commit)"
grep -E '^setup: (step|installing)' "$out/fresh.log" | sed 's/^/  /' >&2
