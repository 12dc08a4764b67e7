"""Kill schedules: SIGKILL, and SIGSTOP then SIGCONT, of each process kind (the plant, a
controller, the orchestrator) at seeded random steps of configs/pd_reach.json, under `abort` and
under `hold`. Every trial: the right process is named (and no other), within 1 s of the signal
(the fault event's unix_time_s against the test's own clock at the signal), summary.json is
complete, and every file of the results folder holds whole rows. A stopped and resumed
orchestrator is no fault of anyone's: that run completes.

  python3 test_kill_schedules.py [--trials N] [--seed S] [--cases TEXT]   (N trials per case; the
  issue asks 20, and 50 of the plant's and the stopped orchestrator's: --cases "plant|orchestrator SIGSTOP")
"""
import argparse
import copy
import os
import random
import signal
import statistics
import subprocess
import time

import harness as h

p = argparse.ArgumentParser()
p.add_argument("--trials", type=int, default=int(os.environ.get("FFSR_KILL_TRIALS", "3")))
p.add_argument("--seed", type=int, default=20261216)
p.add_argument("--cases", default="", help="only the cases whose name contains this (e.g. 'plant SIGKILL')")
ARGS, _ = p.parse_known_args()

d = h.scratch("kill_schedules")
# Long enough for a random step (20..600) to kill at on a loaded machine, short enough for many
# trials: 15 s simulated.
base = h.long_run(15)
abort_path = h.write_scenario(d, "abort", base)
hold = copy.deepcopy(base)
hold["channels"] = {"wheels": {"fault_policy": "hold"}, "joints": {"fault_policy": "hold"}}
hold_path = h.write_scenario(d, "hold", hold)

# (case name, victim kind, signal, scenario, policy, end_reason expected). "by hand": the
# processes are started without the launcher, as on several hosts: only DDS liveliness and the
# timeouts can tell.
CASES = [
    ("plant SIGKILL", "plant", signal.SIGKILL, abort_path, "abort", "fault"),
    ("plant SIGSTOP", "plant", signal.SIGSTOP, abort_path, "abort", "fault"),
    ("controller SIGKILL abort", "controller", signal.SIGKILL, abort_path, "abort", "fault"),
    ("controller SIGSTOP abort", "controller", signal.SIGSTOP, abort_path, "abort", "fault"),
    ("controller SIGKILL hold", "controller", signal.SIGKILL, hold_path, "hold", "completed"),
    ("controller SIGSTOP hold", "controller", signal.SIGSTOP, hold_path, "hold", "completed"),
    ("plant SIGKILL hold", "plant", signal.SIGKILL, hold_path, "abort", "fault"),
    ("orchestrator SIGKILL", "orchestrator", signal.SIGKILL, abort_path, "abort", "fault"),
    ("orchestrator SIGSTOP", "orchestrator", signal.SIGSTOP, abort_path, None, "completed"),
    ("orchestrator SIGSTOP hold", "orchestrator", signal.SIGSTOP, hold_path, None, "completed"),
    ("by hand: controller SIGKILL", "controller", signal.SIGKILL, abort_path, "abort", "fault"),
    ("by hand: plant SIGSTOP", "plant", signal.SIGSTOP, abort_path, "abort", "fault"),
    ("by hand: orchestrator SIGSTOP", "orchestrator", signal.SIGSTOP, hold_path, None, "completed"),
]


def start_by_hand(path, out):
    """The run's processes without the launcher; returns (their Popens, orchestrator first, run id)."""
    rid = h.run_id("ksh")
    os.makedirs(out)
    log = open(out + ".log", "w")
    cmds = [["ffsr-orchestrator", "--out", out], ["ffsr-plant"], ["ffsr-controller", "--id", "attitude_pd"],
            ["ffsr-controller", "--id", "joint_pd"]]
    procs = [subprocess.Popen([os.path.join(h.BIN, c[0]), "--scenario", path, "--run-id", rid] + c[1:], env=h.ENV,
                              stdout=log, stderr=subprocess.STDOUT) for c in cmds]
    return procs, rid

if ARGS.cases:
    CASES = [c for c in CASES if any(part in c[0] for part in ARGS.cases.split("|"))]
rng = random.Random(ARGS.seed)
latencies = {c[0]: [] for c in CASES}
outcomes = {c[0]: [] for c in CASES}


def orchestrator_pid(rid):
    until = time.time() + 60
    while time.time() < until:
        pids = h.processes_of(rid, "ffsr-orchestrator")
        if pids:
            return pids[0]
        time.sleep(0.005)
    raise AssertionError("no orchestrator of run %s" % rid)


def trial(case, n, attempt=0):
    name, kind, sig, path, policy, expected_end = case
    victim = rng.choice(["attitude_pd", "joint_pd"]) if kind == "controller" else kind
    at_row = rng.randint(20, 600)
    stop_s = rng.uniform(2.0, 5.0) if kind == "orchestrator" else rng.uniform(1.2, 2.0)
    label = "%s #%d (%s at row %d%s)" % (name, n, victim, at_row, ", stopped %.1f s" % stop_s if sig == signal.SIGSTOP else "")
    out = os.path.join(d, "%s_%d%s" % (name.replace(" ", "_").replace(":", ""), n, "_again%d" % attempt if attempt else ""))
    by_hand = name.startswith("by hand")
    if by_hand:
        procs, rid = start_by_hand(path, out)
    else:
        proc, rid = h.start_run(path, out, tag="ks")
    pid = orchestrator_pid(rid) if victim == "orchestrator" else h.pid_of(out, victim)
    h.wait_rows(out, at_row)
    t_signal = time.time()
    os.kill(pid, sig)
    if sig == signal.SIGSTOP:
        time.sleep(stop_s)
        h.kill_quietly(pid, signal.SIGCONT)
    if by_hand:
        code = h.wait_run(procs, timeout=180)
        stdout, stderr = open(out + ".log").read(), ""
    else:
        stdout, stderr = proc.communicate(timeout=180)
        code = proc.returncode
    s = h.read_summary(out)
    ctx = label + ": "
    # On a loaded machine the recorder's rows reach state.csv late (its worker thread lags),
    # so the signal may come after the run's end although the file had few rows: then there is
    # nothing to name, and the trial is void (counted, and made again). The orchestrator's `end`
    # event has the wall clock of the end.
    # (A run that ended with no fault within 50 ms after it is void too: its last step was done.)
    ends = [e for e in h.read_events(out) if e.get("kind") == "end" and "unix_time_s" in e]
    ended = ends[-1]["unix_time_s"] if ends else float("inf")
    if ended < t_signal or (ended < t_signal + 0.05 and s and not s["faults"]):
        print("  info: %s: void, the run ended %.3f s before the signal" % (label, t_signal - ends[-1]["unix_time_s"]))
        return False
    complete = s is not None and all(k in s for k in ("end_reason", "end_detail", "steps", "faults", "state_log_sha256"))
    h.check(complete and s["end_reason"] == expected_end,
            ctx + "summary.json complete, end_reason %s (got %s, exit %d)" % (expected_end, s and s.get("end_reason"), code),
            (stdout + stderr)[-3000:])
    problems = h.whole_rows_problems(out)
    h.check(not problems, ctx + "every file holds whole rows", problems)
    if not s:
        outcomes[name].append("no summary")
        return True
    names, rows = h.read_state(out) if os.path.exists(os.path.join(out, "state.csv")) else ([], [])
    h.check([int(r["step"]) for r in rows] == list(range(len(rows))) and len(rows) == s["states_recorded"],
            ctx + "state.csv: every step once, %d rows as the summary says" % len(rows))
    faults = s["faults"]
    if sig == signal.SIGSTOP and kind == "orchestrator":
        h.check(faults == [], ctx + "no fault of anyone's after the orchestrator's stop", faults)
        outcomes[name].append("%s, %d faults" % (s["end_reason"], len(faults)))
        return True
    named = [f["participant"] for f in faults]
    h.check(named == [victim], ctx + "the fault names %s and no one else (%s)" % (victim, named), faults)
    f = faults[0] if faults else {}
    if policy and faults:
        h.check(f.get("policy") == policy, ctx + "policy %s applied (%s)" % (policy, f.get("policy")))
    latency = f.get("unix_time_s", float("inf")) - t_signal
    latencies[name].append(latency)
    outcomes[name].append("%s %s %s %.3f s" % (s["end_reason"], f.get("participant"), f.get("kind"), latency))
    h.check(latency < 1.0, ctx + "named within 1 s of the signal: %.3f s (%s)" % (latency, f.get("kind")))
    return True


t0 = time.time()
voids = 0
for case in CASES:
    for n in range(ARGS.trials):
        for attempt in range(5):
            if trial(case, n, attempt):
                break
            voids += 1
print("  info: %d trials in %.0f s (%d void, made again)" % (ARGS.trials * len(CASES), time.time() - t0, voids))
for case in CASES:
    name = case[0]
    lat = sorted(latencies[name])
    kinds = {}
    for o in outcomes[name]:
        kinds[o.rsplit(" ", 2)[0] if lat else o] = kinds.get(o.rsplit(" ", 2)[0] if lat else o, 0) + 1
    dist = ("latency min %.3f median %.3f max %.3f s" % (lat[0], statistics.median(lat), lat[-1])) if lat else "no fault expected"
    print("  info: %-26s %2d trials: %s; outcomes %s" % (name, len(outcomes[name]), dist, kinds))
h.done()
