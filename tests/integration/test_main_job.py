"""The main job, as `bash scripts/run.sh` runs it: configs/default.json is the design card's
mission (approach -> capture -> rigid connection -> post-capture, configs/ch5_mission.json).
It completes as separate processes, every phase switch fired by its state guard (no time-out
exit), one process per controller; the summary's phase list matches the phase events; the
progress line says what the guard waits for; overview.png is written and is a valid PNG of a
sensible size; momentum follows the one external torque (the constant base disturbance)."""
import json
import os
import shutil
import struct
import subprocess

import harness as h

d = h.scratch("main_job")
out = os.path.join(d, "default")
scenario_path = os.path.join(h.ROOT, "configs", "default.json")
with open(scenario_path) as f:
    scenario = json.load(f)
h.check(os.path.realpath(scenario_path) == os.path.realpath(os.path.join(h.ROOT, "configs", "ch5_mission.json")),
        "configs/default.json is the mission (configs/ch5_mission.json)")

p, rid = h.start_run(scenario_path, out, "--plot", tag="main", quiet=False)
stdout, stderr = p.communicate(timeout=600)
s = h.read_summary(out)
h.check(p.returncode == 0 and s and s["end_reason"] == "completed", "the mission completes (exit %s)" % p.returncode,
        stdout + stderr)

h.check(s and s["faults"] == [] and s["rejected_samples"] == 0, "no fault, no rejected sample (a controller that misses "
        "its step timeout, e.g. on a machine far beyond its cores, changes the run)", s and s["faults"])

# Every switch fired by its state guard, logged with its values.
events = [e for e in h.read_events(out) if e["kind"] == "phase"]
path = [(e["from"], e["to"]) for e in events]
h.check(path == [("approach", "capture"), ("capture", "rigid_connection"), ("rigid_connection", "post_capture"),
                 ("post_capture", "end")], "phases in order: %s" % path)
expected = ["ee_to_grapple_distance_m", "contact_force_N", "target_attached", "target_rate_rad_s"]
h.check(all(e["reason"].startswith("exits[0]:") and sig in e["reason"] and "phase_time_s >=" not in e["reason"]
            for e, sig in zip(events, expected)),
        "every switch is triggered by its state guard, not a time-out", "\n".join(e["reason"] for e in events))

# The summary's phases: the same spans and the same reasons as the events.
phases = s["phases"] if s else []
h.check([ph["name"] for ph in phases] == [e["from"] for e in events], "summary phases = event phases")
h.check(all(ph["ended_by"] == e["reason"] and ph["last_step"] == e["step"] for ph, e in zip(phases, events))
        and all(phases[i + 1]["first_step"] == events[i]["first_step"] for i in range(len(phases) - 1)),
        "each phase in the summary ends at its event's step, ended by its event's reason", phases)

# One process per controller, plus the plant and the orchestrator.
ids = [c["id"] for c in scenario["controllers"]]
pids = [s["participants"].get(i, {}).get("pid") for i in ids] if s else []
plant_pid = s["participants"]["plant"]["pid"] if s else None
h.check(None not in pids and len(set(pids)) == len(ids) and plant_pid not in pids and len(ids) + 2 >= 5,
        "%d processes: the orchestrator, the plant and one per controller (%s)" % (len(ids) + 2, dict(zip(ids, pids))))

# The progress line (not a terminal: one line every 2 s) names the guard and who drives what.
h.check("ffsr: phase capture: force (joint_force) <- capture_force, arm (joints) <- capture_arm, "
        "attitude (wheels) <- capture_base" in stdout, "a new phase names the controller of each role", stdout[-3000:])
h.check("-> capture: tip distance to the grapple point" in stdout and "(needs < 0.002 m)" in stdout,
        "the progress line says what the approach's guard waits for", stdout[-3000:])
h.check("ended by exits[0]: ee_to_grapple_distance_m < 0.002" in stdout, "the end summary gives each phase's end")

# overview.png: a PNG of a sensible size.
png = os.path.join(out, "overview.png")
ok, size = False, (0, 0)
if os.path.exists(png):
    with open(png, "rb") as f:
        head = f.read(24)
    ok = head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    size = struct.unpack(">II", head[16:24]) if ok else (0, 0)
h.check(ok and 800 <= size[0] <= 4000 and 600 <= size[1] <= 4000 and os.path.getsize(png) > 30000,
        "overview.png is a valid PNG of %dx%d px, %d bytes" % (size[0], size[1], os.path.getsize(png) if ok else 0))

# The capture's hybrid law split between the arm (motion) and force processes is the whole law
# to rounding: the same scenario with one capture_hybrid process (loop both) switches phases at
# the same steps and stays within rounding of this run (in one process: quicker, and the same
# code as the processes, tests/integration/test_in_process.py).
whole = json.loads(json.dumps(scenario))
ctl = {c["id"]: c for c in whole["controllers"]}
h.check(ctl["capture_arm"]["params"].get("loop") == "motion" and ctl["capture_force"]["params"].get("loop") == "force",
        "the capture's arm and force loops are separate controllers (capture_arm, capture_force)")
ctl["capture_arm"]["params"]["loop"] = "both"
whole["controllers"] = [c for c in whole["controllers"] if c["id"] != "capture_force"]
for ph in whole["phases"]:
    ph["assign"].pop("joint_force", None)
whole_path = h.write_scenario(d, "mission_whole_law", whole)
code_w, sw, text_w = h.run(whole_path, os.path.join(d, "whole"), "--in-process", tag="whole")
h.check(code_w == 0 and sw and [(p["first_step"], p["last_step"]) for p in sw["phases"]] ==
        [(p["first_step"], p["last_step"]) for p in phases], "the whole law switches phases at the same steps", text_w)
if sw:
    _, rows_w = h.read_state(os.path.join(d, "whole"))
    _, rows_s = h.read_state(out)
    cols = ["joint_torque_%d" % i for i in (1, 2, 3)] + ["ee_x", "ee_y", "ee_z", "contact_normal_force"]
    gap = {c: max(abs(a[c] - b[c]) for a, b in zip(rows_w, rows_s)) for c in cols}
    h.check(len(rows_w) == len(rows_s) and max(gap[c] for c in cols[:3]) < 1e-5 and max(gap[c] for c in cols[3:6]) < 1e-8
            and gap["contact_normal_force"] < 1e-6,
            "split and whole law agree to rounding: joint torques within %.1e N m, tip within %.1e m, contact force "
            "within %.1e N" % (max(gap[c] for c in cols[:3]), max(gap[c] for c in cols[3:6]), gap["contact_normal_force"]))

# Momentum: only the base disturbance torque acts.
names, rows = h.read_state(out)
dL, dP = h.momentum_drift(rows, tuple(scenario["plant"]["base_disturbance_torque_Nm"]))
h.check(dL < 1e-8 and dP < 1e-8, "momentum follows the disturbance torque to %.1e (relative)" % max(dL, dP))

# --no-plot: no figure. A missing plotter is said in one line and the run still succeeds: the
# launcher alone in a folder without ffsr-overview beside it (an in-process run needs nothing else).
pd = os.path.join(h.ROOT, "configs", "pd_reach.json")
out2 = os.path.join(d, "no_plot")
r = h.ffsr("run", pd, "--in-process", "--no-plot", "--out", out2)
h.check(r.returncode == 0 and not os.path.exists(os.path.join(out2, "overview.png")), "--no-plot writes no overview.png")
lone = os.path.join(d, "lone_bin")
os.makedirs(lone, exist_ok=True)
shutil.copy2(os.path.join(h.BIN, "ffsr"), lone)
out3 = os.path.join(d, "no_plotter")
r = subprocess.run([os.path.join(lone, "ffsr"), "run", pd, "--in-process", "--quiet", "--out", out3], env=h.ENV,
                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=120)
h.check(r.returncode == 0 and "no overview.png" in r.stderr and "ffsr-overview is missing" in r.stderr
        and not os.path.exists(os.path.join(out3, "overview.png")),
        "without the plotter the run completes and says why there is no overview.png", r.stderr)
h.done()
