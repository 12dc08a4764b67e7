"""Several runs side by side on one machine and one DDS domain: configs/pd_reach.json, a second
run of it, and a variant with other gains and other controller ids run at the same time. Each
run only sees its own samples (its DDS partition is ffsr_run_<run id>): no rejected sample,
no foreign participant (ids and pids), and each gives the state_log_sha256 it gives alone."""
import copy
import os
import time

import harness as h

d = h.scratch("side_by_side")
a = h.load_default()
b = copy.deepcopy(a)
b["name"] = "pd_reach_b"
rename = {"attitude_pd": "attitude_pd_b", "joint_pd": "joint_pd_b"}
for c in b["controllers"]:
    c["id"] = rename[c["id"]]
b["controllers"][0]["params"].update({"kp": [150, 150, 150], "kd": [120, 120, 120]})
b["controllers"][1]["params"].update({"kp": [40, 40, 15], "kd": [55, 55, 14]})
for p in b["phases"]:
    p["assign"] = {ch: rename[c] for ch, c in p["assign"].items()}
# Three runs' 15 processes on 2 busy cores: this test is about isolation, not fault detection
# (test_faults, test_kill_schedules), so both scenarios are patient (h.patient).
h.patient(a)
h.patient(b)
path_a = h.write_scenario(d, "pd_reach_a", a)
path_b = h.write_scenario(d, "pd_reach_b", b)
h.check(a["runtime"]["domain_id"] == b["runtime"]["domain_id"], "both scenarios on DDS domain %d" % a["runtime"]["domain_id"])
expected = {"a": {"plant", "attitude_pd", "joint_pd"}, "a2": {"plant", "attitude_pd", "joint_pd"},
            "b": {"plant", "attitude_pd_b", "joint_pd_b"}}
paths = {"a": path_a, "a2": path_a, "b": path_b}

# Alone, one after the other.
alone = {}
for key in ("a", "b"):
    code, s, out = h.run(paths[key], os.path.join(d, "alone_" + key), tag="alone" + key)
    h.check(code == 0 and s and s["end_reason"] == "completed", "%s alone completes" % os.path.basename(paths[key]), out)
    alone[key] = s["state_log_sha256"] if s else None
h.check(alone["a"] and alone["b"] and alone["a"] != alone["b"],
        "the two scenarios give different state logs (%s, %s)" % ((alone["a"] or "")[:12], (alone["b"] or "")[:12]))

# Side by side: all three start paused, so that every participant of every run is on the
# domain together; once all three are waiting at step 0 they are resumed together.
runs = {}
for key in ("a", "a2", "b"):
    out = os.path.join(d, "together_" + key)
    p, rid = h.start_run(paths[key], out, "--paused", tag="sbs" + key)
    runs[key] = (p, rid, out)


def started(out):
    return any(e.get("kind") == "start" for e in h.read_events(out))


until = time.time() + 60
while time.time() < until and not all(started(out) for _, _, out in runs.values()):
    time.sleep(0.02)
h.check(all(started(out) for _, _, out in runs.values()), "all three runs meet their participants and wait at step 0")
for key, (p, rid, out) in runs.items():
    r = h.ffsr("ctl", "resume", "--run", rid)
    h.check(r.returncode == 0, "resume %s (%s)" % (key, r.stdout.strip() or r.stderr.strip()))
t_resumed = time.time()
ended = {}
until = time.time() + 180
while len(ended) < len(runs) and time.time() < until:
    for key, (p, rid, out) in runs.items():
        if key not in ended and p.poll() is not None:
            ended[key] = time.time()
    time.sleep(0.005)
h.check(len(ended) == len(runs) and min(ended.values()) > t_resumed,
        "the three runs stepped at the same time (all resumed %.3f s before the first ended)" %
        ((min(ended.values()) - t_resumed) if ended else 0))

summaries = {}
for key, (p, rid, out) in runs.items():
    if p.poll() is None:
        p.kill()
    stdout, stderr = p.communicate()
    s = h.read_summary(out)
    summaries[key] = s
    name = "%s (run %s)" % (key, rid)
    h.check(p.returncode == 0 and s and s["end_reason"] == "completed", "%s completes side by side" % name, stdout + stderr)
    h.check(s and s["rejected_samples"] == 0, "%s: rejected_samples == 0 (%s)" % (name, s and s["rejected_samples"]))
    h.check(s and set(s["participants"]) == expected[key],
            "%s: participants are its own: %s" % (name, sorted(s["participants"]) if s else None))
    ref = alone["b" if key == "b" else "a"]
    h.check(s and s["state_log_sha256"] == ref, "%s: same state_log_sha256 as alone (%s)" % (name, (ref or "")[:16]),
            s and s["state_log_sha256"])
    h.check(s and not [e for e in h.read_events(out) if e.get("kind") == "rejected"], "%s: no rejected sample in events.jsonl" % name)
pids = {key: {v["pid"] for v in s["participants"].values()} for key, s in summaries.items() if s}
h.check(len(pids) == 3 and not (pids["a"] & pids["a2"]) and not (pids["a"] & pids["b"]) and not (pids["a2"] & pids["b"]),
        "no run counts a process of another as its participant (pids %s)" % {k: sorted(v) for k, v in pids.items()})
h.done()
