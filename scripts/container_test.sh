#!/usr/bin/env bash
# Scenario tests in containers, for CI: builds the image, runs each scenario as separate
# containers (plant, orchestrator, one per controller; docker/compose.yaml's layout, through
# podman-compose) and fails with a report unless every scenario ends `completed` and passes
# its checks.
#
#   bash scripts/container_test.sh [--out DIR] [--compare-host BIN_DIR] SCENARIO...
#
#   --out DIR            results (default results/containers): DIR/NAME/ is the scenario's
#                        results folder (the orchestrator's summary.json, state.csv, ...),
#                        with compose.yaml and containers/*.log (each container's output)
#   --compare-host BIN   also run each scenario on the host with BIN/ffsr and require the
#                        same state_log_sha256 (DIR/NAME/host/)
#   FFSR_CONTAINER_TIMEOUT_S   per scenario, default 300
#   FFSR_CONTAINER_CACHE, FFSR_BASE_IMAGE, FFSR_IMAGE: see scripts/container_env.sh and
#                        scripts/container_image.sh
# Checks per scenario: every container exits 0; summary.json says `completed`, no fault, no
# rejected sample; the participants are exactly the plant and the scenario's controllers;
# state.csv has one row per step. DIR/report.json holds the results, DIR/report.txt the table.
set -euo pipefail
usage() { echo "usage: $0 [--out DIR] [--compare-host BIN_DIR] SCENARIO..." >&2; exit 2; }
out="" host_bin="" scenarios=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$(realpath -m "${2:?}")"; shift 2 ;;
    --compare-host) host_bin="$(realpath -m "${2:?}")"; shift 2 ;;
    -h|--help) usage ;;
    -*) usage ;;
    *) [ -f "$1" ] || { echo "container_test: no scenario file $1" >&2; exit 2; }
       scenarios+=("$(realpath "$1")"); shift ;;
  esac
done
[ ${#scenarios[@]} -gt 0 ] || usage
for tool in podman podman-compose python3; do
  command -v "$tool" >/dev/null || { echo "container_test: $tool is missing (bash scripts/setup.sh --tests installs it)" >&2; exit 1; }
done
if [ -n "$host_bin" ] && [ ! -x "$host_bin/ffsr" ]; then
  echo "container_test: --compare-host: no $host_bin/ffsr" >&2; exit 1
fi
source "$(dirname "${BASH_SOURCE[0]}")/container_env.sh"
cd "$ROOT"
out="${out:-$ROOT/results/containers}"
unset FFSR_RESULTS  # the generated compose files name the results folder
mkdir -p "$out"
timeout_s="${FFSR_CONTAINER_TIMEOUT_S:-300}"
log() { echo "container_test: $*" >&2; }
t_all=$SECONDS

# Stopped (Ctrl-C, SIGTERM): the image build stops its podman and build container, and the
# EXIT trap below takes the containers of the scenario down.
child=""
on_signal() {
  if [ -n "$child" ]; then kill -TERM "$child" 2>/dev/null || true; wait "$child" 2>/dev/null || true; fi
  exit 130
}
trap on_signal INT TERM HUP

# ---- the image ----
t=$SECONDS
bash scripts/container_image.sh &
child=$!
wait "$child" || { rc=$?; log "the image build failed (exit $rc)"; exit 1; }
child=""
image_s=$((SECONDS - t))

# ---- one compose project per scenario ----
project="" compose_file=""
teardown() {
  [ -n "$project" ] || return 0
  podman-compose -p "$project" -f "$compose_file" down >> "$(dirname "$compose_file")/containers/compose.log" 2>&1 || true
  podman network rm -f "${project}_default" >/dev/null 2>&1 || true
  project=""
}
trap teardown EXIT

# The exit code of a container, or "timeout" / "missing".
wait_code() {
  local c rc=0
  c="$(timeout "$2" podman wait "$1" 2>/dev/null)" || rc=$?
  if [ $rc = 0 ]; then echo "$c"; elif [ $rc = 124 ]; then echo timeout; else echo missing; fi
}

results=()
i=0
for scenario in "${scenarios[@]}"; do
  i=$((i + 1))
  name="$(basename "$scenario" .json)"
  dir="$out/$name"
  rm -rf "$dir"
  mkdir -p "$dir/containers"
  run_id="ctr_$(printf '%s' "$name" | tr -c 'A-Za-z0-9_' '_')_$$"
  compose_file="$dir/compose.yaml"
  bash scripts/container_compose.sh "$scenario" -o "$compose_file" --results "$dir"
  services=($(/usr/bin/python3 -c 'import sys,yaml; print(" ".join(yaml.safe_load(open(sys.argv[1]))["services"]))' "$compose_file"))
  t=$SECONDS
  log "[$i/${#scenarios[@]}] $name: ${#services[@]} containers (${services[*]}), run id $run_id"
  project="ffsr_ctr${i}_$$"
  export FFSR_RUN_ID="$run_id"
  : > "$dir/containers/compose.log"
  up_ok=1
  podman-compose -p "$project" -f "$compose_file" up -d --no-build >> "$dir/containers/compose.log" 2>&1 || up_ok=0
  # The orchestrator ends the run; the others leave on its stop grant.
  declare -A code=()
  [ "$up_ok" = 1 ] || log "$name: podman-compose up failed; see $dir/containers/compose.log"
  code[orchestrator]="$(wait_code "ffsr-$run_id-orchestrator" "$timeout_s")"
  [ "${code[orchestrator]}" != timeout ] || log "$name: the orchestrator did not finish within $timeout_s s; stopping"
  for svc in "${services[@]}"; do
    [ "$svc" = orchestrator ] || code[$svc]="$(wait_code "ffsr-$run_id-$svc" 30)"
  done
  for svc in "${services[@]}"; do
    podman logs "ffsr-$run_id-$svc" > "$dir/containers/$svc.log" 2>&1 || true
  done
  teardown
  container_s=$((SECONDS - t))
  codes="$(for svc in "${services[@]}"; do printf '%s=%s ' "$svc" "${code[$svc]}"; done)"
  unset code
  host_dir=""
  if [ -n "$host_bin" ]; then
    host_dir="$dir/host"
    "$host_bin/ffsr" run "$scenario" --out "$host_dir" --quiet --no-plot --force > "$dir/host.log" 2>&1 || true
  fi
  results+=("$(python3 - "$dir" "$scenario" "$codes" "$container_s" "$host_dir" <<'PY'
import json, os, sys
dir_, scenario, codes, seconds, host_dir = sys.argv[1:6]
codes = dict(c.split("=", 1) for c in codes.split())
problems = []
bad = {k: v for k, v in codes.items() if v != "0"}
if bad:
    problems.append("containers that did not exit 0: " + ", ".join("%s (%s)" % kv for kv in sorted(bad.items())))
summary = {}
try:
    with open(os.path.join(dir_, "summary.json")) as f:
        summary = json.load(f)
except (OSError, ValueError) as e:
    problems.append("no summary.json (%s)" % e.__class__.__name__)
if summary:
    if summary.get("end_reason") != "completed":
        problems.append("end_reason %s: %s" % (summary.get("end_reason"), summary.get("end_detail")))
    if summary.get("faults"):
        problems.append("faults: %s" % json.dumps(summary["faults"]))
    if summary.get("rejected_samples", 0) != 0:
        problems.append("rejected_samples %s" % summary["rejected_samples"])
    with open(scenario) as f:
        expected = {"plant"} | {c["id"] for c in json.load(f)["controllers"]}
    got = set(summary.get("participants", {}))
    if got != expected:
        problems.append("participants %s, expected %s" % (sorted(got), sorted(expected)))
    try:
        with open(os.path.join(dir_, "state.csv")) as f:
            rows = sum(1 for _ in f) - 1
    except OSError:
        rows = -1
    if rows != summary.get("steps", -2) + 1:
        problems.append("state.csv has %d rows for %s steps" % (rows, summary.get("steps")))
host_sha = None
if host_dir:
    try:
        with open(os.path.join(host_dir, "summary.json")) as f:
            host_sha = json.load(f).get("state_log_sha256")
    except (OSError, ValueError):
        problems.append("the host run left no summary (see host.log)")
    if host_sha and host_sha != summary.get("state_log_sha256"):
        problems.append("state_log_sha256 %s differs from the host run's %s" % (summary.get("state_log_sha256"), host_sha))
print(json.dumps({"scenario": os.path.basename(dir_), "file": scenario, "ok": not problems, "problems": problems,
                  "end_reason": summary.get("end_reason"), "steps": summary.get("steps"),
                  "state_log_sha256": summary.get("state_log_sha256"), "host_state_log_sha256": host_sha,
                  "containers": codes, "seconds": int(seconds), "results": dir_}))
PY
)")
  ok="$(printf '%s' "${results[-1]}" | python3 -c 'import json,sys; print(json.load(sys.stdin)["ok"])')"
  log "$name: $([ "$ok" = True ] && echo passed || echo FAILED) in ${container_s} s ($dir)"
done

# ---- the report ----
printf '%s\n' "${results[@]}" > "$out/results.jsonl"
python3 - "$out" "$image_s" "$((SECONDS - t_all))" <<'PY'
import json, sys
out, image_s, total_s = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
with open(out + "/results.jsonl") as f:
    rs = [json.loads(l) for l in f if l.strip()]
lines = ["container scenario tests: image %d s, total %d s" % (image_s, total_s),
         "%-28s %-7s %-10s %6s %5s  %s" % ("scenario", "result", "end", "steps", "s", "state_log_sha256")]
for r in rs:
    sha = (r["state_log_sha256"] or "-")[:16]
    if r["host_state_log_sha256"]:
        sha += " (host: %s)" % ("same" if r["host_state_log_sha256"] == r["state_log_sha256"] else r["host_state_log_sha256"][:16])
    lines.append("%-28s %-7s %-10s %6s %5d  %s" % (r["scenario"], "ok" if r["ok"] else "FAILED", r["end_reason"] or "-",
                                                   r["steps"] if r["steps"] is not None else "-", r["seconds"], sha))
    for p in r["problems"]:
        lines.append("    - " + p)
    if not r["ok"]:
        lines.append("    see %s/containers/*.log" % r["results"])
failed = sum(not r["ok"] for r in rs)
lines.append("%d passed, %d failed" % (len(rs) - failed, failed))
text = "\n".join(lines)
print(text)
with open(out + "/report.txt", "w") as f:
    f.write(text + "\n")
with open(out + "/report.json", "w") as f:
    json.dump({"image_build_s": image_s, "total_s": total_s, "scenarios": rs}, f, indent=1)
sys.exit(1 if failed else 0)
PY
