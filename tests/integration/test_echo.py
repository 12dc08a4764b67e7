"""ffsr-echo, `ros2 topic echo` for a run: joined late to a pd_reach run (paused at step 20,
stepped on until every echo has printed, then resumed), it prints valid JSON lines whose steps
increase and equal state.csv for those steps, and says at the end how many it printed and
missed; --fields filters (JSON and table); --count stops it; the commands topic gives one line
per command and channel; an unknown field is an error naming it and the valid ones (exit status
2); and the run's state log is the one of the same scenario run without an observer."""
import json
import os
import re
import subprocess
import time

import harness as h

d = h.scratch("echo")
SCENARIO = os.path.join(h.ROOT, "configs", "pd_reach.json")
ECHO = os.path.join(h.BIN, "ffsr-echo")

code, ref, text = h.run(SCENARIO, os.path.join(d, "reference"), "--in-process", tag="echoref", timeout=600)
h.check(code == 0 and ref and ref["end_reason"] == "completed", "the reference run completes", text[-2000:])

out = os.path.join(d, "run")
# Joined late, and sure to have joined: a run of about a second could end before six echoes have
# started and matched on a busy machine, so the run waits, paused at step 20, and steps on a
# little at a time until each has printed something.
run, rid = h.start_run(SCENARIO, out, "--paused", tag="echo")
h.wait_until_paused(rid, timeout=120)
code, msg = h.ctl(rid, "step", "20")
h.check(code == 0, "the paused run steps to 20 (%s)" % msg)


def echo(*args):
    """Its output goes to files: a pipe nobody reads would stall it (and it would miss steps)."""
    n = len(os.listdir(d))
    o, e = open(os.path.join(d, "echo%d.out" % n), "w+"), open(os.path.join(d, "echo%d.err" % n), "w+")
    return subprocess.Popen([ECHO] + list(args), env=h.ENV, stdout=o, stderr=e, text=True), o, e


full = echo("state", "--run", out)
fields = echo("state", "--run", rid, "--fields", "step,base_x,phase")
table = echo("state", "--run", out, "--fields", "step,ee_x", "--format", "table")
commands = echo("commands", "--run", out, "--count", "10")
diagnostics = echo("diagnostics", "--run", out, "--count", "4", "--format", "table")
diagnostics_bad = echo("diagnostics", "--run", out, "--fields", "step,bogus")


def printed(echo_, lines_=1):
    """The echo has printed `lines_` lines, or has already exited."""
    p, o, _ = echo_
    with open(o.name) as f:
        return len(f.read().splitlines()) >= lines_ or p.poll() is not None


until = time.time() + 120
while time.time() < until and not all(printed(x, n) for x, n in ((full, 1), (fields, 1), (table, 2), (commands, 1),
                                                                 (diagnostics, 2), (diagnostics_bad, 1))):
    h.ctl(rid, "step", "2")
    time.sleep(0.2)
code, msg = h.ctl(rid, "resume")
h.check(code == 0, "every echo has printed, and the run resumes (%s)" % msg)
bad = subprocess.run([ECHO, "state", "--run", out, "--fields", "step,no_such_field"], env=h.ENV,
                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=120)
h.check(bad.returncode == 2 and "no_such_field" in bad.stderr and "base_x" in bad.stderr and bad.stdout == "",
        "an unknown field exits 2, naming it and listing the valid ones", bad.stderr)
stdout, stderr = run.communicate(timeout=600)
h.check(run.returncode == 0, "the run completes with echo attached", (stdout + stderr)[-2000:])
results = {}
for name, (p, o, e) in (("full", full), ("fields", fields), ("table", table), ("commands", commands),
                        ("diagnostics", diagnostics), ("diagnostics_bad", diagnostics_bad)):
    try:
        p.wait(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
    o.seek(0)
    e.seek(0)
    results[name] = (o.read(), e.read(), p.returncode)
    want = 2 if name.endswith("_bad") else 0
    h.check(results[name][2] == want, "echo %s exits by itself (%d)" % (name, want), results[name][1])

s = h.read_summary(out)
h.check(s and ref and s["state_log_sha256"] == ref["state_log_sha256"],
        "the run's state log equals the one without echo (%s)" % (s or {}).get("state_log_sha256", "")[:16])
names, rows = h.read_state(out)

o, e, _ = results["full"]
try:
    lines = [json.loads(x) for x in o.splitlines()]
except ValueError as err:
    lines = []
    h.check(False, "every line is JSON", str(err))
steps = [x["step"] for x in lines]
h.check(lines and steps[0] > 0 and all(b > a for a, b in zip(steps, steps[1:])) and steps[-1] == len(rows) - 1,
        "joined late at step %s: %d JSON lines, steps increasing, to the last step %d" % (steps[:1], len(lines), len(rows) - 1))
cols = [n for n in names if n != "phase"]
mismatch = [x["step"] for x in lines if any(x[c] != rows[int(x["step"])][c] for c in cols) or x["phase"] != rows[int(x["step"])]["phase"]]
h.check(not mismatch and all(x["t_s"] == x["t"] for x in lines),
        "every line equals its state.csv row in all %d columns (and t_s = t)" % len(names), mismatch[:5])
gaps = sum(b - a - 1 for a, b in zip(steps, steps[1:]))
m = re.search(r"printed (\d+), missed (\d+)", e)
h.check(m and int(m.group(1)) == len(lines) and int(m.group(2)) == gaps,
        "at exit it says how many it printed and missed (%s)" % e.strip(), e)

o, e, _ = results["fields"]
fl = [json.loads(x) for x in o.splitlines()]
h.check(fl and all(list(x) == ["step", "base_x", "phase"] and x["base_x"] == rows[int(x["step"])]["base_x"] for x in fl),
        "--fields step,base_x,phase prints just those, in that order (%d lines)" % len(fl))

o, e, _ = results["table"]
tl = o.splitlines()
h.check(len(tl) > 2 and tl[0].split() == ["step", "ee_x"]
        and all(float(r.split()[1]) == rows[int(r.split()[0])]["ee_x"] for r in tl[1:]),
        "--format table: a header, then one row per step (%d rows)" % (len(tl) - 1), tl[:3])

o, e, _ = results["commands"]
cl = [json.loads(x) for x in o.splitlines()]
h.check(len(cl) == 10 and all({"step", "controller", "role", "channel", "values"} <= set(x) for x in cl)
        and "--count reached" in e and "printed 10" in e,
        "commands --count 10: ten lines (step, controller, role, channel, values), then it stops", o + e)
o, e, _ = results["diagnostics"]
dl = o.splitlines()
h.check(len(dl) == 5 and {"step", "role", "controller", "attitude_error", "max_joint_error"} <= set(dl[0].split())
        and {r.split()[dl[0].split().index("controller")] for r in dl[1:]} == {"attitude_pd", "joint_pd"},
        "diagnostics --format table: the columns of both controllers, a row per controller and step", o + e)
o, e, _ = results["diagnostics_bad"]
h.check("bogus" in e and "attitude_error" in e and "max_joint_error" in e and o == "",
        "a diagnostics field no controller has is an error naming it and every controller's fields", e)
h.done()
