"""SIGKILL of the orchestrator at random steps: the launcher notices, stops the other
processes, and writes summary.json itself: end_reason `fault`, the orchestrator named as died,
the last step of state.csv as the run's, and state.csv cut back to whole rows (a row being
written when the orchestrator died is cut off, and the summary says so). Exit status 2, and no
process of the run is left. A fault before the death is kept in that summary, and the
scenario's metrics are evaluated from the rows kept."""
import hashlib
import os
import random
import signal
import time

import harness as h

d = h.scratch("orchestrator_killed")
long_run = h.long_run(100)
# The launcher's summary evaluates the scenario's metrics from the rows the folder holds.
long_run["metrics"] = [{"name": "last_step", "kind": "max", "column": "step"}]
path = h.write_scenario(d, "long", long_run)
long_run["channels"] = {"wheels": {"fault_policy": "abort"}, "joints": {"fault_policy": "hold"}}
hold_path = h.write_scenario(d, "long_hold", long_run)

rng = random.Random(12)
# Rows of state.csv at which to kill: before the first state, early, and at random later; the
# last trial stops the orchestrator, leaves a partial row in state.csv and events.jsonl as a
# write cut short would, and only then kills it.
# The one after it kills a controller under `hold` first: its fault is in the launcher's summary too.
trials = [0, 1] + sorted(rng.randint(2, 3000) for _ in range(5)) + ["partial", "after a fault"]


def kill_at(trial, rows):
    label = "trial %d (%s)" % (trial, rows if isinstance(rows, str) else "at %d rows" % rows)
    out = os.path.join(d, "t%d" % trial)
    p, rid = h.start_run(hold_path if rows == "after a fault" else path, out, tag="ok%d" % trial)
    until = time.time() + 60
    orch = []
    while not orch and time.time() < until:
        orch = h.processes_of(rid, "ffsr-orchestrator")
        time.sleep(0.005)
    if rows == "partial":
        h.wait_rows(out, 500)
        os.kill(orch[0], signal.SIGSTOP)
        time.sleep(0.1)  # a write in progress completes before the stop
        with open(os.path.join(out, "state.csv"), "a") as f:
            f.write("5.01,501,rea")
        with open(os.path.join(out, "events.jsonl"), "a") as f:
            f.write('{"kind":"pha')
    elif rows == "after a fault":
        joint_pd = h.pid_of(out, "joint_pd")
        h.wait_rows(out, 300)
        os.kill(joint_pd, signal.SIGKILL)
        until = time.time() + 30
        while time.time() < until and not any(e.get("policy") == "hold" for e in h.read_events(out)):
            time.sleep(0.01)
        h.wait_rows(out, h.state_rows(out) + 100)  # the run goes on under hold
    elif rows:
        h.wait_rows(out, rows)
    os.kill(orch[0], signal.SIGKILL)
    t_kill = time.time()
    stdout, stderr = p.communicate(timeout=60)
    print("  info: %s: the launcher ended %.2f s after the kill" % (label, time.time() - t_kill))
    s = h.read_summary(out)
    ctx = label + ": "
    h.check(p.returncode == 2 and s is not None and s["end_reason"] == "fault",
            ctx + "the run ends `fault`, exit 2 (got %s)" % p.returncode, stdout + stderr)
    if not s:
        return
    f = s["faults"][-1] if s["faults"] else {}
    h.check(f.get("participant") == "orchestrator" and f.get("kind") == "died" and "signal 9" in f.get("detail", "")
            and "orchestrator died" in s["end_detail"] and s.get("written_by") == "launcher",
            ctx + "the launcher's summary names the orchestrator: %s" % f.get("detail"), s)
    h.check("orchestrator" in stderr and "died" in stderr, ctx + "so does its terminal", stderr)
    problems = h.whole_rows_problems(out)
    h.check(not problems, ctx + "every file holds whole rows only", problems)
    if os.path.exists(os.path.join(out, "state.csv")):
        names, data = h.read_state(out)
        with open(os.path.join(out, "state.csv"), "rb") as fh:
            digest = hashlib.sha256(fh.read()).hexdigest()
    else:  # killed before it made the file
        data, digest = [], ""
    last = int(data[-1]["step"]) if data else 0
    h.check(s["steps"] == last and s["states_recorded"] == len(data) and [int(r["step"]) for r in data] == list(range(len(data)))
            and s["state_log_sha256"] == digest,
            ctx + "summary: last step %d = state.csv's last row (%d rows, every step once), and its hash" % (s["steps"], len(data)))
    h.check(s.get("metrics") == {"last_step": float(last) if data else None},
            ctx + "its metrics come from the rows kept (last_step %s)" % s.get("metrics"))
    cut = {c["file"]: c["bytes"] for c in s.get("partial_lines_cut", [])}
    if rows == "after a fault":
        first = s["faults"][0] if len(s["faults"]) == 2 else {}
        h.check(first.get("participant") == "joint_pd" and first.get("policy") == "hold",
                ctx + "the controller's fault before it is in the summary too (%s)" % first, s["faults"])
    if rows == "partial":
        h.check(cut.get("state.csv") == len("5.01,501,rea") and cut.get("events.jsonl") == len('{"kind":"pha'),
                ctx + "the summary says which partial rows were cut, and how long (%s)" % cut)
        h.check("partial row" in stderr, ctx + "and so does the terminal", stderr)
    elif not isinstance(rows, str):
        h.check(rows == 0 or len(data) >= rows, ctx + "state.csv keeps the %d rows seen before the kill (%d)" % (rows, len(data)))
        if cut:  # a write cut by the kill: possible, rare
            print("  info: %s cut %s" % (label, cut))
    left = h.processes_of(rid)
    h.check(not left, ctx + "no process of the run is left (%s)" % left)


t0 = time.time()
for i, rows in enumerate(trials):
    kill_at(i, rows)
print("  info: %d trials in %.1f s" % (len(trials), time.time() - t0))
h.done()
