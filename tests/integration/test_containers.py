"""Containers for real: scripts/container_test.sh builds the image (docker/Dockerfile, on a
Debian 12 base made by debootstrap when no registry is reachable) and runs configs/pd_reach.json
as separate containers (plant, orchestrator, one per controller) with podman-compose; then the
shipped docker/compose.yaml is run the way docs/deployment.md tells a user to. Both must end
`completed` with the state_log_sha256 of the same scenario run directly on the host.

A cold run (nothing cached) makes the base and builds the image: several minutes. The cache
is FFSR_CONTAINER_CACHE (default .containers/); it is never required."""
import json
import os
import signal
import subprocess
import time

import harness as h

d = h.scratch("containers")
scenario = os.path.join(h.ROOT, "configs", "pd_reach.json")

# The reference: the same scenario on the host, with the launcher.
code, ref, out = h.run(scenario, os.path.join(d, "host"), tag="ctrref")
h.check(code == 0 and ref and ref["end_reason"] == "completed", "host reference run completes", out)
ref_sha = ref["state_log_sha256"] if ref else None

# The shipped compose file is what the generator writes for pd_reach.
p = subprocess.run(["bash", os.path.join(h.ROOT, "scripts", "container_compose.sh"), scenario,
                    "-o", os.path.join(h.ROOT, "docker", "compose.yaml"), "--results", os.path.join(h.ROOT, "results", "compose"),
                    "--check"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
h.check(p.returncode == 0, "docker/compose.yaml is up to date with scripts/container_compose.sh", p.stdout)

# ONE command for CI: image + scenario in containers + report.
# Its own process group: if it overruns, the whole group is stopped (the image build stops
# its build container itself), so no compiler is left running into the next test.
LIMIT_S = 1200  # ctest stops this test at 1500 s (tests/CMakeLists.txt)
t0 = time.time()
p = subprocess.Popen(["bash", os.path.join(h.ROOT, "scripts", "container_test.sh"), "--out", os.path.join(d, "ctr"),
                      "--compare-host", h.BIN, scenario], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                     start_new_session=True)
try:
    output, _ = p.communicate(timeout=LIMIT_S)
except subprocess.TimeoutExpired:
    os.killpg(p.pid, signal.SIGTERM)
    try:
        output, _ = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        output, _ = p.communicate()
    output += "\n(stopped after %d s)" % LIMIT_S
elapsed = time.time() - t0
print("  ---- scripts/container_test.sh (%.0f s) ----\n  " % elapsed + output.strip().replace("\n", "\n  "), flush=True)
h.check(p.returncode == 0, "scripts/container_test.sh passes (exit %d, %.0f s)" % (p.returncode, elapsed))
report = {}
try:
    with open(os.path.join(d, "ctr", "report.json")) as f:
        report = json.load(f)
except (OSError, ValueError) as e:
    h.check(False, "container_test.sh wrote report.json", e)
r = (report.get("scenarios") or [{}])[0]
containers = r.get("containers", {})
h.check(len(containers) >= 4 and all(v == "0" for v in containers.values()),
        "pd_reach ran as %d separate containers, each exited 0 (%s)" % (len(containers), containers))
h.check(r.get("end_reason") == "completed", "the containers' run ends completed")
h.check(r.get("state_log_sha256") == ref_sha and ref_sha,
        "container run state_log_sha256 == host run's (%s)" % (ref_sha or "")[:16],
        "containers %s, host %s" % (r.get("state_log_sha256"), ref_sha))
print("  image build %s s, scenario in containers %s s" % (report.get("image_build_s"), r.get("seconds")), flush=True)

# docker/compose.yaml itself, as docs/deployment.md shows (podman-compose: up -d, wait, down).
env = dict(os.environ)
env["FFSR_RUN_ID"] = "ctrcompose_%d" % os.getpid()
env["FFSR_RESULTS"] = os.path.join(d, "compose")
project = "ffsr_compose_%d" % os.getpid()
compose = os.path.join(h.ROOT, "docker", "compose.yaml")
sh = ("source scripts/container_env.sh && "
      "podman-compose -p {p} -f {f} up -d --no-build > {log} 2>&1; "
      "code=$(timeout 120 podman wait ffsr-$FFSR_RUN_ID-orchestrator) || code=none; "
      "podman-compose -p {p} -f {f} down >> {log} 2>&1; podman network rm -f {p}_default >/dev/null 2>&1; "
      "echo \"orchestrator exit $code\"").format(p=project, f=compose, log=os.path.join(d, "compose.log"))
p = subprocess.run(["bash", "-c", sh], cwd=h.ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                   text=True, timeout=240)
s = h.read_summary(os.path.join(d, "compose"))
h.check("orchestrator exit 0" in p.stdout and s and s["end_reason"] == "completed",
        "docker/compose.yaml with podman-compose: completed", p.stdout + open(os.path.join(d, "compose.log")).read()[-3000:])
h.check(s and s["state_log_sha256"] == ref_sha, "docker/compose.yaml run state_log_sha256 == host run's")
h.check(s and set(s["participants"]) == {"plant", "attitude_pd", "joint_pd"} and
        {v["host"] for v in s["participants"].values()} == {"plant", "ctl-attitude-pd", "ctl-joint-pd"},
        "each participant announced from its own container (hosts %s)" %
        (sorted(v["host"] for v in s["participants"].values()) if s else None))
h.done()
