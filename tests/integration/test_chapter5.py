"""Chapter 5 over real processes and DDS: Example 1 (capture of a tumbling target), Example 2
(screw driving at k_delta 200 and 400 N/m), momentum step by step through contact, the rigid
connection and post-capture, bit-reproducibility, and a controller of the full mission killed in the capture phase
handled by its channel's policy (the mission itself: test_main_job.py).

Every check is a statement of the thesis (spec 05 §8, §9) that this implementation
reproduces; docs/results-chapter5.md gives the numbers beside the thesis's and says what is
not reproduced."""
import csv
import json
import math
import os
import re
import signal
import subprocess
import time

import harness as h

d = h.scratch("chapter5")


def cfg(name):
    return os.path.join(h.ROOT, "configs", name)


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    names = [x.split(" {")[0] for x in rows[0]]
    out = []
    for r in rows[1:]:
        row = {}
        for n, v in zip(names, r):
            try:
                row[n] = float(v)
            except ValueError:
                row[n] = v
        out.append(row)
    return out


def at(rows, t):
    return min(rows, key=lambda r: abs(r["t"] - t))


def yaw_deg(r, prefix="base"):
    return math.degrees(2 * math.atan2(r[prefix + "_qz"], r[prefix + "_qw"]))


def run(name, scenario, *extra, timeout=600):
    out = os.path.join(d, name)
    code, summary, text = h.run(scenario, out, *extra, tag=name, timeout=timeout)
    h.check(code == 0 and summary and summary["end_reason"] == "completed", "%s completes (exit %s)" % (name, code), text)
    return out, summary


def scratch_copy(src, name, edit):
    with open(src) as f:
        s = json.load(f)
    edit(s)
    return h.write_scenario(d, name, s)


# ---------------------------------------------------------------------------------------
# Example 1 (spec 05 §8): 3-link capture of a tumbling target, k_delta 50 N/m, twice.
print("Example 1")
out1, s1 = run("ex1", cfg("ch5_ex1_capture.json"))
out1b, s1b = run("ex1_again", cfg("ch5_ex1_capture.json"))
h.check(s1["state_log_sha256"] == s1b["state_log_sha256"],
        "Example 1 twice gives the same state log, weld included (%s)" % s1["state_log_sha256"][:16])
# The plant alone, replaying the run's applied torques and phases (the latch included), reaches
# the same states: the sum of the kinetic energy over every step is identical to the last bit.
replayed = subprocess.run([os.path.join(h.BIN, "ffsr-plant"), "--scenario", cfg("ch5_ex1_capture.json"), "--replay",
                             os.path.join(out1, "state.csv")], stdout=subprocess.PIPE, text=True, timeout=300)
with open(os.path.join(out1, "state.csv")) as f:
    lines = list(csv.reader(f))
ke = [n.split(" {")[0] for n in lines[0]].index("kinetic_energy")
recorded_ke = sum(float(r[ke]) for r in lines[2:])
replayed_ke = json.loads(replayed.stdout.strip().splitlines()[-1])["checksum"] if replayed.returncode == 0 else None
h.check(replayed_ke == recorded_ke, "ffsr-plant --replay reproduces Example 1, weld included (kinetic energy sum %r vs %r)"
        % (replayed_ke, recorded_ke))
rows = read_csv(os.path.join(out1, "state.csv"))
hyb = read_csv(os.path.join(out1, "diagnostics_capture_hybrid.csv"))
spans = {p["name"]: (p["first_step"], p["last_step"]) for p in s1["phases"]}
h.check(spans.get("capture", (None,))[0] == 0 and spans.get("rigid_connection", (None,))[0] == 5000
        and spans.get("post_capture", (None,))[0] == 6000,
        "timeline: capture from 0 s, rigid connection from 5 s, post-capture from 6 s (%s)" % spans)
attached = [r for r in rows if r["target_attached"] == 1]
h.check(attached and attached[0]["step"] == 6000 and len(attached) == len(rows) - 6000,
        "the rigid connection is made at t = 6 s and kept")

capture = [r for r in rows if r["t"] <= 5.0]
h.check(max(r["contact_normal_force"] for r in capture) <= 0.0, "the contact force is never a pull (unilateral)")
opened = [r["t"] for r in capture if r["contact_normal_force"] == 0 and r["t"] > 0.05]
h.check(all(r["contact_normal_force"] < 0 for r in capture if 0.05 <= r["t"] <= 4.8),
        "the robot keeps pushing from 0.05 s to 4.8 s (contact opens at %.3f s, where |F_d| < 0.02 N)"
        % (opened[0] if opened else float("nan")))
ferr = max(abs(r["force_error"]) for r in hyb if r["t"] <= 5.0)
h.check(ferr <= 0.03 * 2, "force error within 3 %% of the 2 N amplitude: %.2f %%" % (100 * ferr / 2))
peak = min(r["force"] for r in hyb)
h.check(-2.06 < peak < -1.94, "the pushing force peaks at the desired 2 N (%.3f N)" % peak)
yerr = max(abs(r["motion_error_1"]) for r in hyb if r["t"] <= 6.0)
h.check(3e-5 < yerr < 1e-3, "end-effector error along y_T of the order of 1e-4 m: %.2e m" % yerr)

h.check(abs(yaw_deg(rows[0]) + 10) < 1e-9, "base yaw starts at -10 deg")
inside = [r for r in rows if r["t"] >= 2.6 and r["t"] < 6.0]
h.check(abs(yaw_deg(at(rows, 2.0))) < 1.0 and all(abs(yaw_deg(r)) < 0.05 for r in inside),
        "base yaw within 1 deg at 2 s (%.3f deg) and within 0.05 deg from 2.6 s to the connection"
        % yaw_deg(at(rows, 2.0)))
h.check(not any(r["joint_torque_saturated_%d" % i] for r in rows if r["t"] < 6.0 for i in (1, 2, 3)),
        "joint torques within +-10 N m through capture and rigid connection (max %.2f N m)"
        % max(abs(r["joint_torque_%d" % i]) for r in rows if r["t"] < 6.0 for i in (1, 2, 3)))
h.check(max(abs(r["wheel_torque_%d" % i]) for r in rows for i in (1, 2, 3)) <= 5.0,
        "wheel torques within +-5 N m")
before = max(abs(r["joint_torque_%d" % i]) for r in rows if 5.0 <= r["t"] < 6.0 for i in (1, 2, 3))
spike = max(abs(r["joint_torque_%d" % i]) for r in rows if 6.0 <= r["t"] <= 6.05 for i in (1, 2, 3))
h.check(spike > 2 * before, "the torques jump at the switch to post-capture (%.2f -> %.2f N m)" % (before, spike))
r6 = at(rows, 6.0)
h.check(r6["base_x"] > rows[0]["base_x"] + 0.1 and r6["target_x"] < rows[0]["target_x"] - 0.1,
        "base and target move apart along x_I (base %+.3f m, target %+.3f m by 6 s)"
        % (r6["base_x"] - rows[0]["base_x"], r6["target_x"] - rows[0]["target_x"]))
w5 = at(rows, 5.0)["target_wz"]
h.check(-0.12 < w5 < -0.08, "the target tumbles about z_T: %.4f rad/s at 5 s (derived -0.1)" % w5)
h.check(abs(rows[-1]["target_wz"]) < 1e-3 and all(abs(rows[-1]["joint_rate_%d" % i]) < 1e-3 for i in (1, 2, 3)),
        "post-capture detumbles: target %.1e rad/s, joints at rest at 15 s" % rows[-1]["target_wz"])
gap = abs(at(rows, 5.999)["ee_wz"] - at(rows, 5.999)["target_wz"])
h.check(gap < 5e-3, "a small end-effector/target rate gap at the connection: %.1e rad/s" % gap)
dL, dP = h.momentum_drift(rows)
h.check(dL < 1e-8 and dP < 1e-8,
        "momentum of robot + target per step (L - D t): %.1e, %.1e of the largest body momentum" % (dL, dP))

# ---------------------------------------------------------------------------------------
# Example 2 (spec 05 §9): 4-link screw driving; k_delta 400 (full run) and 200 (to 6 s).
print("Example 2")
out400, s400 = run("ex2_k400", cfg("ch5_ex2_screw_k400.json"))
k200 = scratch_copy(cfg("ch5_ex2_screw_k200.json"), "ex2_k200_to_6s", lambda s: s.update(max_time_s=6.0))
out200, s200 = run("ex2_k200", k200)
result = {}
for k, out in ((400, out400), (200, out200)):
    rows2 = read_csv(os.path.join(out, "state.csv"))
    hyb2 = read_csv(os.path.join(out, "diagnostics_capture_hybrid.csv"))
    r5 = at(rows2, 5.0)
    peak4 = max(abs(r["joint_rate_4"]) for r in rows2)
    result[k] = {
        "ferr": max(abs(r["force_error"]) for r in hyb2 if r["t"] <= 5.0) / 2,
        "h5": r5["insertion_depth"],
        "h_over": max(r["insertion_depth"] for r in rows2 if r["t"] <= 6.0) - 0.030,
        "tip_over": max(r["contact_penetration"] for r in rows2 if r["t"] <= 5.0) - 0.030,
        "stop": abs(r5["joint_rate_4"]) / peak4,
        "peak4": peak4,
        "drift": h.momentum_drift(rows2),
    }
    h.check(abs(result[k]["h5"] - 0.030) < 1e-4, "k %d: 30 mm insertion at 5 s (%.4f mm)" % (k, 1e3 * result[k]["h5"]))
    h.check(result[k]["stop"] < 0.01 and peak4 > 45,
            "k %d: joint 4 spins (peak %.1f rad/s) and stops at 30 mm (%.2f %% of its peak at 5 s)"
            % (k, peak4, 100 * result[k]["stop"]))
    h.check(result[k]["h_over"] < 1e-5, "k %d: the thread never passes 30 mm (no unscrewing): %+.4f mm"
            % (k, 1e3 * result[k]["h_over"]))
    h.check(max(result[k]["drift"]) < 1e-8, "k %d: momentum per step within %.1e" % (k, max(result[k]["drift"])))
h.check(result[200]["ferr"] < result[400]["ferr"] and result[400]["ferr"] > 1.5 * result[200]["ferr"]
        and result[400]["ferr"] <= 0.037,
        "the force error grows with k_delta, about x2 from 200 to 400 N/m (%.2f %% -> %.2f %%; thesis 1.8 -> 3.7 %%)"
        % (100 * result[200]["ferr"], 100 * result[400]["ferr"]))
h.check(result[200]["tip_over"] > 3 * result[400]["tip_over"],
        "the tip overshoots 30 mm far more at 200 N/m than at 400 N/m (%.2f mm vs %.2f mm)"
        % (1e3 * result[200]["tip_over"], 1e3 * result[400]["tip_over"]))
rows400 = read_csv(os.path.join(out400, "state.csv"))
h.check(at(rows400, 5.0)["target_wx"] > 1e-4 and abs(rows400[-1]["target_wx"]) < 1e-4,
        "the friction torque turns the target about x_T (%.1e rad/s at 5 s), stopped after capture"
        % at(rows400, 5.0)["target_wx"])

# ---------------------------------------------------------------------------------------
# The full mission (approach, capture, rigid connection, post-capture; configs/ch5_mission.json)
# is the default scenario: tests/integration/test_main_job.py runs it and checks its switches,
# its processes and its momentum.
# A controller killed in the capture phase: the wheels channel fails over to its standby.
killed = scratch_copy(cfg("ch5_mission.json"), "mission_kill",
                      lambda s: s["phases"][3].update(exits=[{"to": "end", "after_s": 2}]))
outk = os.path.join(d, "mission_kill")
p, rid = h.start_run(killed, outk, tag="kill")
victim = None
# The phase from the orchestrator itself (`ffsr ctl status`), not from state.csv: the recorder
# writes at nice 19 and can trail the run by more than the capture phase lasts (about 2 s) on a
# busy machine.
pid = h.pid_of(outk, "capture_base", timeout=300)
until = time.time() + 300
while time.time() < until and p.poll() is None:
    code, msg = h.ctl(rid, "status")
    if code == 0 and re.search(r", phase capture,", msg):
        victim = pid
        h.kill_quietly(victim, signal.SIGKILL)
        break
    time.sleep(0.05)
stdout, stderr = p.communicate(timeout=300)
sk = h.read_summary(outk)
h.check(victim is not None, "capture_base killed in the capture phase")
h.check(p.returncode == 0 and sk and sk["end_reason"] == "completed",
        "the mission still completes (exit %s)" % p.returncode, stdout + stderr)
faults = sk["faults"] if sk else []
h.check(len(faults) == 1 and faults[0]["participant"] == "capture_base" and faults[0]["policy"] == "failover"
        and faults[0].get("standby") == "standby_attitude" and faults[0]["channels"] == ["wheels"],
        "the fault is named and the wheels fail over to standby_attitude", faults)
stepk = faults[0]["step"] if faults else -1
rowsk = read_csv(os.path.join(outk, "state.csv")) if sk else []
in_capture = [r for r in rowsk if r["step"] == stepk]
h.check(in_capture and in_capture[0]["phase"] == "capture", "the fault happened in the capture phase")
wheels = [a for a in (sk["assignments"] if sk else []) if a["channel"] == "wheels"]
h.check(any(a["controller"] == "standby_attitude" and a["first_step"] >= stepk for a in wheels),
        "standby_attitude drives the wheels from the fault on (%s)" % wheels)
h.done()
