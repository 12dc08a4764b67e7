"""`ffsr sweep` on local cores: bad sweep files fail before any run, naming the entry; a sweep of
200 variants keeps both cores busy (from its own record), survives a variant that diverges and
one whose process crashes, and each row's state log is the variant's run alone; a sweep killed
midway and resumed runs only the missing variants and ends with the same sweep.csv as one that
was never interrupted; as separate processes over DDS a variant that faults is recorded and the
rest give the in-process state logs."""
import csv
import json
import os
import re
import signal
import subprocess
import time

import harness as h

d = h.scratch("sweep")
BASE = os.path.join(h.ROOT, "configs", "ch4_setpoint_csmc.json")
FFSR = os.path.join(h.BIN, "ffsr")


def write(name, sweep):
    path = os.path.join(d, name + ".json")
    with open(path, "w") as f:
        json.dump(sweep, f, indent=1)
    return path


def rows(folder):
    with open(os.path.join(folder, "sweep.csv"), newline="") as f:
        return list(csv.DictReader(f))


def records_in(folder):
    # A variant's record is NNNN.json; a kill can land while one is being written, which leaves its
    # NNNN.json.tmp (not a record: --resume runs that variant again and the rename replaces it).
    return sorted(f for f in os.listdir(folder) if f.endswith(".json")) if os.path.isdir(folder) else []


def record(folder):
    with open(os.path.join(folder, "sweep.json")) as f:
        return json.load(f)


def sweep_processes(folder):
    """The `ffsr run` processes of this sweep folder (their command line names its variants)."""
    return h.pids_with("ffsr run " + folder + "/variants/")


def variant_of(pid):
    """The variant number of an `ffsr run .../variants/NNNN.json` process (None if it is gone)."""
    try:
        with open("/proc/%d/cmdline" % pid, "rb") as f:
            m = re.search(rb"/variants/(\d{4})\.json", f.read())
    except OSError:
        return None
    return int(m.group(1)) if m else None


ONE_SECOND = {"name": "duration", "pointer": "/phases/0/exits/0/after_s", "values": [1]}

# Bad sweep files: each fails before anything runs and names the entry.
bad = [
    ("unknown_pointer", {"name": "b", "base": BASE, "grid": [{"pointer": "/robot/bse/mass_kg", "values": [80]}]},
     'grid[0].pointer: expected a key of the base scenario', 'no key "bse" at /robot'),
    ("out_of_range", {"name": "b", "base": BASE, "seed": 3, "draws": 40,
                      "random": [{"name": "m2", "pointer": "/robot/links/1/mass_kg", "normal": {"mean": 10, "sd": 10}}]},
     "robot.links[1].mass_kg: expected a positive number", 'the key is set by random[0] "m2"'),
    ("empty_grid", {"name": "b", "base": BASE, "grid": [{"pointer": "/robot/base/mass_kg", "values": []}]},
     "grid[0].values: expected at least one value", "zero variants"),
    ("zero_draws", {"name": "b", "base": BASE, "seed": 1, "draws": 0,
                    "random": [{"pointer": "/robot/base/mass_kg", "uniform": {"min": 80, "max": 90}}]},
     "draws: expected a whole number >= 1", "zero draws"),
    ("bad_bounds", {"name": "b", "base": BASE, "seed": 1, "draws": 2,
                    "random": [{"pointer": "/robot/base/mass_kg", "uniform": {"min": 90, "max": 80}}]},
     "random[0].uniform.max: expected a number > min", "80"),
]
for name, sweep, says, also in bad:
    out = os.path.join(d, "bad_" + name)
    r = h.ffsr("sweep", write("bad_" + name, sweep), "--out", out, timeout=120)
    h.check(r.returncode == 1 and says in r.stderr and also in r.stderr,
            "bad sweep file (%s) fails naming the entry: %s" % (name, says), "exit %d: %s" % (r.returncode, r.stderr))
    h.check(not os.path.exists(out), "bad sweep file (%s): no run, no folder left" % name)

# 200 variants: a gain scale (lambda and M together) over 199 values near 1 and one of 100,
# which makes the plant diverge within a few steps.
gains = [0.8 + 0.4 * k / 198 for k in range(199)] + [100.0]
big = write("big", {"name": "big", "base": BASE,
                    "grid": [ONE_SECOND, {"name": "gain", "pointers": ["/controllers/0/params/lambda", "/controllers/0/params/M"],
                                          "scale": True, "values": gains}]})
out = os.path.join(d, "big")
p = subprocess.Popen([FFSR, "sweep", big, "--out", out, "--run-timeout", "120"], env=h.ENV, stdout=subprocess.PIPE,
                     stderr=subprocess.PIPE, text=True)
# One variant's process crashes: the first from 100 on that the test finds running, stopped
# first so that the crash cannot come after its summary (one found finished is let go, and the
# next is taken: a variant lives a tenth of a second).
victim = None
until = time.time() + 300
while victim is None and time.time() < until and p.poll() is None:
    for pid in h.pids_with("ffsr run " + out + "/variants/"):
        i = variant_of(pid)
        if i is None or not 100 <= i < 190:  # 199 is the diverging one
            continue
        try:
            os.kill(pid, signal.SIGSTOP)
        except ProcessLookupError:  # gone between the scan and the signal: too late for this one
            continue
        if os.path.exists(os.path.join(out, "runs", "%04d" % i, "summary.json")):
            os.kill(pid, signal.SIGCONT)  # too late: it has finished
            continue
        os.kill(pid, signal.SIGSEGV)
        os.kill(pid, signal.SIGCONT)
        victim = i
        break
    time.sleep(0.005)
stdout, stderr = p.communicate(timeout=900)
h.check(p.returncode == 0, "a 200-variant sweep with a diverging and a crashing variant ends (exit 0)", stdout + stderr[-2000:])
h.check(victim is not None, "a variant's process (%s) was caught running and crashed by the test" % victim)
victim = 100 if victim is None else victim
table = rows(out)
reasons = {}
for row in table:
    reasons[row["end_reason"]] = reasons.get(row["end_reason"], 0) + 1
h.check(len(table) == 200 and reasons == {"completed": 198, "error": 1, "crashed": 1},
        "200 rows: 198 completed, the diverging one error, the crashed one crashed: %s" % reasons)
h.check("plant diverged" in table[199]["end_detail"] and table[199]["gain"] == "100",
        "the gain-100 variant ends diverged: " + table[199]["end_detail"][:120])
h.check(table[victim]["end_reason"] == "crashed" and "SIGSEGV" in table[victim]["end_detail"],
        "the crashed variant's row says how: " + table[victim]["end_detail"][:160])
session = record(out)["sessions"][-1]
cpus = len(os.sched_getaffinity(0))
h.check(session["jobs"] == cpus and session["variants_run"] == 200, "the sweep ran %d at a time (one per CPU)" % cpus, session)
if cpus >= 2:
    h.check(session["runs_in_parallel"] >= 1.5,
            "both cores in use: wall %.1f s against the runs' sum %.1f s (%.2f at once; %.2f CPUs busy)"
            % (session["wall_time_s"], session["sum_run_wall_time_s"], session["runs_in_parallel"], session["cpus_busy"]))
plots = os.listdir(os.path.join(out, "plots")) if os.path.isdir(os.path.join(out, "plots")) else []
h.check("end_reasons.png" in plots and "hist_settling_phi1_s.png" in plots and "scatter_settling_phi1_s__gain.png" in plots,
        "plots/: how the variants ended, each metric's histogram, each metric against each varied key (%d files)" % len(plots))
h.check(table[0].get("metric.peak_joint_torque_1_Nm") and table[0]["metric.settling_phi1_s"] == ""
        and table[victim]["metric.peak_joint_torque_1_Nm"] == "",
        "sweep.csv carries the scenario's metrics (a 1 s run: a torque peak, not yet settled; the crashed run: none)")
for i in (0, 57, 198):
    alone = os.path.join(d, "alone_%d" % i)
    rc, summary, said = h.run(os.path.join(out, "variants", "%04d.json" % i), alone, "--in-process", tag="alone")
    h.check(summary and summary["state_log_sha256"] == table[i]["state_log_sha256"],
            "variant %d run alone gives the sweep's state log sha256" % i)

# Killed midway, resumed: the same sweep.csv as an uninterrupted sweep, and only the rest ran.
mc = write("mc", {"name": "mc", "base": BASE, "seed": 20261224, "draws": 40, "grid": [ONE_SECOND],
                  "random": [{"name": "base_scale", "pointers": ["/robot/base/mass_kg", "/robot/base/inertia_kgm2"], "scale": True,
                              "uniform": {"min": 0.9, "max": 1.1}},
                             {"name": "roll0", "pointer": "/initial_state/base_attitude_deg/0",
                              "truncated_normal": {"mean": -10, "sd": 3, "min": -16, "max": -4}}]})
whole, cut = os.path.join(d, "mc_whole"), os.path.join(d, "mc_cut")
r = h.ffsr("sweep", mc, "--out", whole, "--no-plot", "--quiet", timeout=600)
h.check(r.returncode == 0, "the 40-variant sweep ends", r.stderr[-1000:])
p = subprocess.Popen([FFSR, "sweep", mc, "--out", cut, "--no-plot", "--quiet"], env=h.ENV, stdout=subprocess.PIPE,
                     stderr=subprocess.PIPE, text=True)
until = time.time() + 300
results = os.path.join(cut, "results")
while time.time() < until and p.poll() is None and len(records_in(results)) < 15:
    time.sleep(0.01)
p.send_signal(signal.SIGKILL)
p.communicate(timeout=60)
recorded = len(records_in(results))
h.check(15 <= recorded < 40, "the sweep was killed midway (%d of 40 recorded)" % recorded)
leftover = time.time() + 30
while sweep_processes(cut) and time.time() < leftover:
    time.sleep(0.1)
h.check(not sweep_processes(cut), "a killed sweep leaves no run behind (each dies with it)")
r = h.ffsr("sweep", mc, "--out", cut, "--resume", "--no-plot", timeout=600)
h.check(r.returncode == 0 and "(%d to run, the rest recorded)" % (40 - recorded) in r.stdout,
        "--resume runs only the %d missing variants" % (40 - recorded), r.stdout + r.stderr[-1000:])
h.check(record(cut)["sessions"][-1]["variants_run"] == 40 - recorded, "the resumed session's record says so too")
h.check(sorted(os.listdir(results)) == ["%04d.json" % i for i in range(40)], "after the resume results/ holds the 40 records and nothing else",
        sorted(os.listdir(results)))
with open(os.path.join(whole, "sweep.csv")) as a, open(os.path.join(cut, "sweep.csv")) as b:
    h.check(a.read() == b.read(), "the resumed sweep.csv is the uninterrupted one, byte for byte")
r = h.ffsr("sweep", mc, "--out", cut, timeout=60)
h.check(r.returncode == 1 and "--resume continues a sweep, --force replaces it" in r.stderr, "a used sweep folder is refused without --resume or --force",
        r.stderr)
other = write("mc_other", dict(json.load(open(mc)), seed=1))
r = h.ffsr("sweep", other, "--out", cut, "--resume", timeout=60)
h.check(r.returncode == 1 and "holds another plan" in r.stderr, "--resume refuses a folder made by another plan", r.stderr)

# As separate processes over DDS: a variant whose step timeout no plant can meet faults; the
# sweep goes on, and the others give the in-process state logs.
mp = write("mp", {"name": "mp", "base": BASE, "grid": [ONE_SECOND, {"name": "step_timeout", "pointer": "/runtime/step_timeout_s",
                                                                    "values": [5.0, 1e-6, 10.0]}]})
r = h.ffsr("sweep", mp, "--out", os.path.join(d, "mp"), "--multi-process", "--no-plot", "--run-timeout", "120", timeout=600)
multi = rows(os.path.join(d, "mp"))
h.check(r.returncode == 0 and [x["end_reason"] for x in multi] == ["completed", "fault", "completed"],
        "multi-process: the impossible step timeout faults, the sweep goes on: %s" % [x["end_reason"] for x in multi],
        r.stdout + r.stderr[-1000:])
r = h.ffsr("sweep", mp, "--out", os.path.join(d, "mp_in"), "--no-plot", "--quiet", timeout=600)
inproc = rows(os.path.join(d, "mp_in"))
h.check([x["state_log_sha256"] for x in inproc][0::2] == [x["state_log_sha256"] for x in multi][0::2],
        "multi-process and in-process sweeps give the same state logs")
h.done()
