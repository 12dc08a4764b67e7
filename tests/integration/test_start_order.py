"""Processes started by hand, in any order and with delays, still meet at step 0 and give
the same state log as the launcher's run."""
import json
import os
import subprocess
import time

import harness as h

d = h.scratch("start_order")
scenario = os.path.join(h.ROOT, "configs", "pd_reach.json")
code, ref, out = h.run(scenario, os.path.join(d, "ref"), tag="ref")
h.check(code == 0, "reference run completes", out)

ORDERS = {
    "controllers_first": [("attitude_pd", 0.0), ("joint_pd", 0.7), ("plant", 0.7), ("orchestrator", 0.5)],
    "orchestrator_first": [("orchestrator", 0.0), ("plant", 1.0), ("joint_pd", 0.3), ("attitude_pd", 0.8)],
    "plant_last": [("joint_pd", 0.0), ("orchestrator", 0.4), ("attitude_pd", 0.4), ("plant", 1.2)],
}


def start(who, scenario, rid, out, *extra):
    """One process of a run, started by hand as a user would."""
    if who == "orchestrator":
        cmd = ["ffsr-orchestrator", "--out", out]
    elif who == "plant":
        cmd = ["ffsr-plant"]
    else:
        cmd = ["ffsr-controller", "--id", who]
    return subprocess.Popen([os.path.join(h.BIN, cmd[0]), "--scenario", scenario, "--run-id", rid] + cmd[1:] + list(extra),
                            env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


for name, order in ORDERS.items():
    rid = h.run_id(name[:6])
    out = os.path.join(d, name)
    procs = {}
    for who, delay in order:
        time.sleep(delay)
        procs[who] = start(who, scenario, rid, out)
    code = procs["orchestrator"].wait(timeout=120)
    for who, p in procs.items():
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            h.check(False, "%s: %s exits by itself at the end" % (name, who))
    s = h.read_summary(out)
    h.check(code == 0 and s and s["end_reason"] == "completed", "%s: completes" % name, procs["orchestrator"].stdout.read())
    h.check(s and s["state_log_sha256"] == ref["state_log_sha256"], "%s: same state log as the launcher's run" % name)
    rc = {who: p.returncode for who, p in procs.items()}
    h.check(all(v == 0 for v in rc.values()), "%s: every process exits 0 (%s)" % (name, rc))

# Matching is not delivery: the barrier also waits for a hello on every step stream. A plant that
# never says hello on its State stream is matched everywhere, yet the run must not start, and the
# error must say what it waited for.
mute = json.load(open(scenario))
mute["runtime"]["start_timeout_s"] = 10  # long enough for four processes to start and match on a busy machine
mute_path = h.write_scenario(d, "mute", mute)
rid = h.run_id("mute")
out = os.path.join(d, "mute")
procs = {"plant": start("plant", mute_path, rid, out, "--inject", "mute-hello")}
procs.update({who: start(who, mute_path, rid, out) for who in ("orchestrator", "joint_pd", "attitude_pd")})
code = procs["orchestrator"].wait(timeout=60)
for p in procs.values():
    try:
        p.wait(timeout=15)
    except subprocess.TimeoutExpired:
        p.kill()
s = h.read_summary(out)
detail = s.get("end_detail", "") if s else ""
h.check(code != 0 and s and s["end_reason"] == "error" and s["steps"] == 0, "mute plant: the run does not start", detail)
h.check("plant (no hello on its state at the orchestrator yet)" in detail and "joint_pd (not matched)" in detail,
        "mute plant: the error names the missing hello, and the controllers that have not heard the plant", detail)
h.done()
