"""Scale on one host and one DDS domain (issue 12, item 7):

1. 100 participants: 20 runs of configs/pd_reach.json (5 participants each: launcher,
   orchestrator, plant, two controllers) started together, all waiting at step 0 at once, then
   resumed together: every run completes with the state log it gives alone.
2. Time to step 0 at 50 participants: 10 runs started together, with the shipped per-run
   discovery ("discovery": "run") and with the whole domain discovering everyone ("domain"),
   measured in this same test so that the comparison holds on a loaded machine. Per-run
   discovery must be faster; the figures are printed (docs/architecture.md quotes them).
3. No participant index left: under a configuration allowing 7 participants on the domain, a
   second run cannot have its indices: it says so in one line and ends at once, and the first
   run is not disturbed.

  python3 test_scale.py [--runs N]   (N runs of 5 participants in part 1; default 20)
"""
import argparse
import copy
import os
import statistics
import subprocess
import time

import harness as h

ap = argparse.ArgumentParser()
ap.add_argument("--runs", type=int, default=20)
ARGS, _ = ap.parse_known_args()

d = h.scratch("scale")
# pd_reach, patient (h.patient: step timeout 10 s, lease 5 s): 20 runs (100 processes) on 2 busy
# cores. This test is about discovery and isolation, not fault detection (test_faults and
# test_kill_schedules test that at the shipped values).
patient = h.patient(h.load_default())
PD_REACH = h.write_scenario(d, "pd_reach_patient", patient)
domain_wide = h.patient(h.load_default())
domain_wide["runtime"]["discovery"] = "domain"
DOMAIN_WIDE = h.write_scenario(d, "pd_reach_domain", domain_wide)


def started(out):
    return any(e.get("kind") == "start" for e in h.read_events(out))


def start_together(path, n, label):
    """Starts n paused runs at once; returns [(Popen, run id, out, seconds to step 0 or None)]."""
    t0 = time.time()
    runs = []
    for i in range(n):
        out = os.path.join(d, "%s%d" % (label, i))
        p, rid = h.start_run(path, out, "--paused", tag="%s%d" % (label, i))
        runs.append((p, rid, out))
    at = {}
    until = t0 + 120
    while len(at) < n and time.time() < until and not any(p.poll() is not None for p, _, _ in runs):
        for i, (_, _, out) in enumerate(runs):
            if i not in at and started(out):
                at[i] = time.time() - t0
        time.sleep(0.01)
    return [(p, rid, out, at.get(i)) for i, (p, rid, out) in enumerate(runs)]


def finish(runs, verb="resume"):
    for p, rid, out, _ in runs:
        r = h.ffsr("ctl", verb, "--run", rid)
        if r.returncode != 0:
            print("  info: ctl %s %s: %s" % (verb, rid, (r.stdout + r.stderr).strip()))
    results = []
    for p, rid, out, _ in runs:
        try:
            stdout, stderr = p.communicate(timeout=300)
        except subprocess.TimeoutExpired:
            p.kill()
            stdout, stderr = p.communicate()
        results.append((p.returncode, h.read_summary(out), stdout + stderr))
    return results


# Alone: the state log every run must give, and the baseline time to step 0.
code, alone, out = h.run(PD_REACH, os.path.join(d, "alone"), tag="scale_alone")
h.check(code == 0 and alone and alone["end_reason"] == "completed", "pd_reach alone completes", out)
expected_sha = alone["state_log_sha256"] if alone else None

# 1. 100 participants.
n = ARGS.runs
runs = start_together(PD_REACH, n, "many")
waiting = [r for r in runs if r[3] is not None]
processes = sum(len(h.processes_of(rid)) for _, rid, _, _ in runs)
h.check(len(waiting) == n, "%d runs (%d participants with their launchers) all wait at step 0 together; the last after %.1f s"
        % (n, 5 * n, max((r[3] for r in waiting), default=0)))
h.check(processes == 5 * n, "%d processes of theirs are up, launchers counted: %d participants" % (processes, processes))
results = finish(runs)
done = [s for code, s, _ in results if code == 0 and s and s["end_reason"] == "completed"]
h.check(len(done) == n, "all %d runs complete (%d did)" % (n, len(done)),
        [o[-400:] for code, s, o in results if not (code == 0 and s and s["end_reason"] == "completed")][:2])
h.check(all(s["state_log_sha256"] == expected_sha for s in done) and all(s["rejected_samples"] == 0 for s in done),
        "each gives the state log it gives alone, and none saw a foreign sample")

# 2. Time to step 0 at 50 participants, per-run discovery against domain-wide discovery.
times = {}
for mode, path in (("run", PD_REACH), ("domain", DOMAIN_WIDE)):
    runs = start_together(path, 10, "fifty_" + mode)
    t = [r[3] for r in runs if r[3] is not None]
    times[mode] = t
    h.check(len(t) == 10, "discovery \"%s\": 10 runs (50 participants) started together all reach step 0" % mode)
    print("  info: discovery \"%s\": time to step 0 of 10 runs started together: median %.2f s, max %.2f s"
          % (mode, statistics.median(t) if t else 0, max(t) if t else 0))
    finish(runs, "stop")
if times["run"] and times["domain"]:
    h.check(max(times["run"]) < statistics.median(times["domain"]),
            "per-run discovery brings 50 participants to step 0 sooner than domain-wide discovery (%.2f s < %.2f s)"
            % (max(times["run"]), statistics.median(times["domain"])))

# 3. No participant index left (7 on this domain: the first run's 5, then 2 of the second's). On a
# domain of its own: the index count is per domain and host, and anything else on this machine
# using domain 0 (another test, another user) would take indices too.
ALONE = 77
own_domain = copy.deepcopy(patient)
own_domain["runtime"]["domain_id"] = ALONE
PD_REACH_ALONE = h.write_scenario(d, "pd_reach_own_domain", own_domain)
with open(os.path.join(h.ROOT, "configs", "dds", "localhost.xml")) as f:
    small = f.read().replace("<MaxAutoParticipantIndex>119<", "<MaxAutoParticipantIndex>6<")
h.check("<MaxAutoParticipantIndex>6<" in small, "a configuration with room for 7 participants")
with open(os.path.join(d, "seven.xml"), "w") as f:
    f.write(small)
saved = h.ENV["CYCLONEDDS_URI"]
h.ENV["CYCLONEDDS_URI"] = "file://" + os.path.join(d, "seven.xml")
first = start_together(PD_REACH_ALONE, 1, "first")
h.check(first[0][3] is not None, "the first run waits at step 0")
t0 = time.time()
p2, rid2 = h.start_run(PD_REACH_ALONE, os.path.join(d, "second"), tag="second")
stdout, stderr = p2.communicate(timeout=60)
took = time.time() - t0
code, s, out = p2.returncode, h.read_summary(os.path.join(d, "second")), stdout + stderr
# Its stderr (stdout has the summary, which gives the cause too).
lines = [line for line in stderr.splitlines() if "participant index" in line]
h.check(code != 0 and s and s["end_reason"] == "error", "the second run ends `error` (exit %s)" % code, out)
h.check(len(lines) == 1 and "no free participant index on domain %d" % ALONE in lines[0],
        "its terminal says so in one line: %s" % (lines[0] if lines else None), out)
h.check(took < 10, "at once: %.1f s after it started, not after the 30 s start timeout" % took)
h.check(not h.processes_of(rid2), "no process of the second run is left")
(code1, s1, out1), = finish(first)
h.check(code1 == 0 and s1 and s1["end_reason"] == "completed" and s1["state_log_sha256"] == expected_sha and s1["rejected_samples"] == 0,
        "the first run, undisturbed, completes with its state log", out1[-600:])
h.ENV["CYCLONEDDS_URI"] = saved
h.done()
