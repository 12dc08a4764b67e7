"""Bad input gets a clear error and nothing is lost: a wrong scenario fails at load with one
line naming the file and the key, before any process starts; commands from strangers, other
runs or stale steps are rejected, counted per sender and logged once, never applied; Ctrl-C
leaves a summary saying `stopped` and a complete state.csv."""
import copy
import json
import os
import signal
import subprocess
import time

import harness as h

d = h.scratch("bad_input")
good = h.load_default()


def bad(name, mutate, key):
    s = copy.deepcopy(good)
    mutate(s)
    refused(name, h.write_scenario(d, name, s), key)


def refused(name, path, key):
    out = os.path.join(d, "out_" + name)
    p = h.ffsr("run", path, "--out", out, timeout=30)
    lines = [l for l in p.stderr.splitlines() if l.strip()]
    ok = (p.returncode == 1 and len(lines) == 1 and path in lines[0] and key in lines[0] and "expected" in lines[0]
          and not os.path.exists(out))
    h.check(ok, "%s: one line naming the file and %s, no process started" % (name, key), p.stderr)


bad("missing_key", lambda s: s["robot"]["base"].pop("mass_kg"), "robot.base")
bad("wrong_type", lambda s: s.__setitem__("dt_s", "fast"), "dt_s")
bad("negative_mass", lambda s: s["robot"]["links"][1].__setitem__("mass_kg", -10), "robot.links[1].mass_kg")
bad("unknown_controller_type", lambda s: s["controllers"][0].__setitem__("type", "magic_pd"), "controllers[0].type")

# The spacecraft description (Chapter 3's deploying satellite): each wrong key named at load.
with open(os.path.join(h.ROOT, "configs", "ch3_b_cimsmc.json")) as f:
    ch3 = json.load(f)


def bad3(name, mutate, key):
    s = copy.deepcopy(ch3)
    mutate(s)
    refused(name, h.write_scenario(d, name, s), key)


def three_wheels(s):
    s["robot"]["wheels"].pop()
    s["initial_state"]["wheel_speeds_rad_s"].pop()


bad3("ch3_zero_axis", lambda s: s["robot"]["wheels"][1].__setitem__("axis", [0, 0, 0]), "robot.wheels[1].axis")
bad3("ch3_three_wheels", three_wheels, "robot.wheels")
bad3("ch3_negative_resistance", lambda s: s["robot"]["wheels"][2]["motor"].__setitem__("resistance_ohm", -1.3),
     "robot.wheels[2].motor.resistance_ohm")
bad3("ch3_profile_past_180", lambda s: s["robot"]["appendages"][0]["profile"].__setitem__("final_angle_deg", 200),
     "robot.appendages[0].profile.final_angle_deg")
bad3("ch3_profile_below_0", lambda s: s["robot"]["appendages"][0]["profile"].__setitem__("initial_angle_deg", -5),
     "robot.appendages[0].profile.initial_angle_deg")
bad("unknown_channel", lambda s: s["phases"][0]["assign"].__setitem__("thrusters", "joint_pd"), "phases[0].assign")
bad("unknown_controller_id", lambda s: s["phases"][1]["assign"].__setitem__("joints", "ghost"), "phases[1].assign.joints")
def no_way_out(s):
    s["phases"][0]["exits"] = s["phases"][0]["exits"][:1]  # reach -> hold only
    s["phases"][1]["exits"] = [{"to": "reach", "after_s": 1}]  # hold -> reach only


bad("no_way_out", no_way_out, "phases")
bad("param_size", lambda s: s["controllers"][1]["params"].__setitem__("kp", [1, 2]), "controllers[1].params.kp")
bad("unknown_param", lambda s: s["controllers"][1]["params"].__setitem__("kq", [1, 2, 3]), "controllers[1].params.kq")
bad("bad_policy", lambda s: s.__setitem__("channels", {"joints": {"fault_policy": "pray"}}), "channels.joints.fault_policy")
bad("name_outside_results", lambda s: s.__setitem__("name", "../x"), "name")
bad("no_step", lambda s: s.__setitem__("dt_s", 1e10), "max_time_s")
# metrics: a bad entry is refused at load, naming its key, before any process starts.
metric = {"name": "ee_final", "kind": "final", "column": "ee_x"}
bad("metric_unknown_kind", lambda s: s.__setitem__("metrics", [metric, dict(metric, name="m", kind="mean")]), "metrics[1].kind")
bad("metric_unknown_column", lambda s: s.__setitem__("metrics", [metric, dict(metric, name="m", column="qq")]),
    'metrics[1].column: expected a state.csv column (one of t, step,')
bad("metric_no_goal", lambda s: s.__setitem__("metrics", [dict(metric, kind="max_error")]), 'metrics[0]: expected key "goal"')
bad("metric_band_zero", lambda s: s.__setitem__("metrics", [dict(metric, kind="settling_time", goal=0, band=0)]), "metrics[0].band")
bad("metric_unknown_phase", lambda s: s.__setitem__("metrics", [dict(metric, phase="docking")]), "metrics[0].phase")
deep = os.path.join(d, "deep.json")  # crashed the loader (SIGSEGV) before the nesting limit
with open(deep, "w") as f:
    f.write('{"name": ' + "[" * 200000 + "]" * 200000 + "}")
refused("deep", deep, "name[0][0]")

# Rejected samples: a rogue participant sends commands from a stranger, from another run,
# for a stale step and with non-finite values. The run must not notice them.
scenario = os.path.join(h.ROOT, "configs", "pd_reach.json")
code, ref, out = h.run(scenario, os.path.join(d, "clean"), tag="clean")
out = os.path.join(d, "rogue")
p, rid = h.start_run(scenario, out, "--paused", tag="rogue")
rogue = subprocess.Popen([os.path.join(h.BIN, "..", "tests", "..", "bin", "ffsr-rogue"), "--run-id", rid, "--first-step", "0",
                          "--count", "5"], env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
h.pid_of(out, "plant")
time.sleep(1.0)  # the rogue's endpoints match the plant's
h.wait_until_paused(rid)
h.ffsr("ctl", "resume", "--run", rid, check=True)
stdout, stderr = p.communicate(timeout=120)
rogue_out = rogue.communicate(timeout=30)[0]
s = h.read_summary(out)
h.check(p.returncode == 0 and s["end_reason"] == "completed", "with a rogue participant the run completes", stdout + stderr)
h.check(rogue.returncode == 0, "the rogue sent its bad commands", rogue_out)
h.check(s["state_log_sha256"] == ref["state_log_sha256"], "rejected commands were never applied: same state log as a clean run")
# The rogue is one participant: its samples are counted together under its GUID, and logged
# once. A stranger's are rejected as a stranger's; those under joint_pd's id (another run's, a
# stale step's) as an impersonation, whatever their header says.
events = [e for e in h.read_events(out) if e["kind"] == "rejected"]
by_sender = s.get("rejected_by_sender", [])
h.check(len(events) == 1 and events[0]["sender"] == "rogue" and "stranger" in events[0]["reason"] and events[0]["host"],
        "rejected and logged once, naming the rogue, its host and why: %s" % [e["reason"] for e in events])
h.check(s["rejected_samples"] == 20 and len(by_sender) == 1 and by_sender[0]["samples"] == 20 and by_sender[0]["sender"] == "rogue",
        "20 rejected samples counted (%d), all under the rogue's participant: 5 rounds x 4 bad commands" % s["rejected_samples"],
        by_sender)
h.check(s["faults"] == [], "no controller is blamed for the rogue's samples")

# Ctrl-C: the launcher stops every process, the summary says `stopped`, state.csv is complete.
long = copy.deepcopy(good)
long["phases"] = [{"name": "reach", "assign": {"wheels": "attitude_pd", "joints": "joint_pd"},
                   "exits": [{"to": "end", "after_s": 500}]}]
long["max_time_s"] = 600
path = h.write_scenario(d, "long", long)
out = os.path.join(d, "ctrl_c")
p, rid = h.start_run(path, out, tag="ctrlc")
h.wait_rows(out, 1000)
p.send_signal(signal.SIGINT)
stdout, stderr = p.communicate(timeout=30)
s = h.read_summary(out)
h.check(p.returncode == 3 and s and s["end_reason"] == "stopped", "Ctrl-C: summary says stopped, exit 3 (got %s)" % p.returncode,
        stdout + stderr)
names, rows = h.read_state(out)
h.check(len(rows) == s["steps"] + 1 and [int(r["step"]) for r in rows] == list(range(len(rows))),
        "Ctrl-C: state.csv complete up to the last step (%d rows)" % len(rows))
left = h.processes_of(rid)
h.check(not left, "Ctrl-C: no process of the run is left (%s)" % left)
h.done()
