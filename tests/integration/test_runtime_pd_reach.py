"""The PD reach scenario (configs/pd_reach.json) over real processes and DDS: completes with every step published,
is bit-reproducible, and conserves momentum while the wheels and the arm move."""
import math
import os

import harness as h

d = h.scratch("runtime_pd_reach")
scenario = os.path.join(h.ROOT, "configs", "pd_reach.json")
code1, s1, out1 = h.run(scenario, os.path.join(d, "a"), tag="def")
code2, s2, out2 = h.run(scenario, os.path.join(d, "b"), tag="def")

h.check(code1 == 0 and s1 and s1["end_reason"] == "completed", "PD reach scenario completes (exit %s)" % code1, out1)
h.check(code2 == 0 and s2 and s2["end_reason"] == "completed", "second run completes")
for key in ["end_reason", "steps", "sim_time_s", "wall_time_s", "real_time_factor", "phases", "assignments",
            "faults", "state_log_sha256"]:
    h.check(key in s1, "summary has %s" % key)
h.check(s1["state_log_sha256"] == s2["state_log_sha256"] and len(s1["state_log_sha256"]) == 64,
        "two runs give the same state_log_sha256 (%s)" % s1["state_log_sha256"][:16])

names, rows = h.read_state(os.path.join(d, "a"))
h.check(names[0] == "t" and open(os.path.join(d, "a", "state.csv")).readline().startswith("t {s},"),
        "state.csv first column is the time in s, header `name {unit}`")
steps = [int(r["step"]) for r in rows]
h.check(steps == list(range(s1["steps"] + 1)), "a state for every step 0..%d, none missed or doubled" % s1["steps"])
h.check(all(abs(r["t"] - 0.01 * r["step"]) < 1e-12 for r in rows), "t = k dt for every row")
h.check(s1["rejected_samples"] == 0 and s1["faults"] == [], "no rejected sample, no fault")
phase_names = [p["name"] for p in s1["phases"]]
h.check(phase_names == ["reach", "hold"], "phases reach then hold (%s)" % phase_names)
switch = [e for e in h.read_events(os.path.join(d, "a")) if e["kind"] == "phase"]
h.check(len(switch) == 2 and switch[0]["to"] == "hold" and "ee_distance_m" in switch[0]["reason"],
        "reach ends on the end-effector guard, not the time-out: %s" % (switch[0]["reason"] if switch else None))
last = rows[-1]
goal = [-1.6215, -0.73926, 0.59018]
dist = math.sqrt(sum((last["ee_" + a] - g) ** 2 for a, g in zip("xyz", goal)))
h.check(dist < 0.002, "end-effector at the goal at the end (%.2e m)" % dist)
att = 2 * math.degrees(math.sqrt(sum(last["base_q" + a] ** 2 for a in "xyz")))
peak_att = max(2 * math.degrees(math.sqrt(sum(r["base_q" + a] ** 2 for a in "xyz"))) for r in rows)
h.check(att < 0.05 and peak_att < 5, "base attitude held (peak %.3f deg, final %.4f deg)" % (peak_att, att))

# Momentum: no external force or torque acts, so L and P keep their initial value.
scale_L = max(r["max_body_L"] for r in rows)
scale_P = max(r["max_body_P"] for r in rows)
dL = max(math.sqrt(sum((r["L_" + a] - rows[0]["L_" + a]) ** 2 for a in "xyz")) for r in rows)
dP = max(math.sqrt(sum((r["P_" + a] - rows[0]["P_" + a]) ** 2 for a in "xyz")) for r in rows)
h.check(dL / scale_L < 1e-8, "angular momentum conserved: max |L-L0| / max body |L| = %.2e < 1e-8" % (dL / scale_L))
h.check(dP / scale_P < 1e-8, "linear momentum conserved: max |P-P0| / max body |P| = %.2e < 1e-8" % (dP / scale_P))
wheel_peak = max(abs(r["wheel_speed_%d" % i]) for r in rows for i in (1, 2, 3))
joint_travel = max(abs(rows[-1]["joint_angle_%d" % i] - rows[0]["joint_angle_%d" % i]) for i in (1, 2, 3))
h.check(wheel_peak > 0.1 and joint_travel > 0.2,
        "while the wheels (peak %.2f rad/s) and the arm (%.2f rad) move" % (wheel_peak, joint_travel))

cmd_rows = h.read_commands(os.path.join(d, "a"))
applied = [r for r in cmd_rows if r["role"] == "active"]
h.check(len(applied) == 2 * s1["steps"] and all(r["role"] in ("active", "unapplied") for r in cmd_rows),
        "commands.csv: one applied row per controller per step (%d)" % len(applied))

# The plant alone, replaying the torques the run applied, reproduces the run bit for bit:
# the middleware carries the numbers exactly and adds nothing to the physics.
import json
import subprocess
r = subprocess.run([os.path.join(h.BIN, "ffsr-plant"), "--scenario", scenario, "--replay", os.path.join(d, "a", "state.csv")],
                   stdout=subprocess.PIPE, text=True, env=h.ENV)
replay = json.loads(r.stdout.strip().splitlines()[-1])
ke_sum = sum(row["kinetic_energy"] for row in rows[1:])
h.check(replay["steps"] == s1["steps"] and replay["checksum"] == ke_sum,
        "the plant alone, replaying the applied torques, reproduces the run's kinetic energy exactly (%r)" % replay["checksum"])
h.done()
