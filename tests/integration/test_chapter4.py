"""Chapter 4 over the real runtime (orchestrator, Simbody plant and one ffsr-controller per controller,
as separate processes over Cyclone DDS): the set-point study against Table 4.3, joint-space tracking,
the task-space study of Table 4.4, and the live CSMC -> AVSC swap and ASMC shadow. Every run conserves
the total angular momentum (wheels included). Only what is reproduced is asserted; what is not is
printed with its gap (docs/results-chapter4.md gives the reasons)."""
import json
import math
import os

import harness as h

d = h.scratch("chapter4")
CH = ["phi1", "phi2", "phi3", "alpha", "beta", "gamma"]
BAND_DEG = 0.05
# Table 4.3 (seed L5614-5640), channel order phi1 phi2 phi3 alpha beta gamma.
THESIS = {"csmc": [3.54, 2.52, 4.68, 3.68, 2.54, 2.40],
          "asmc": [1.90, 1.24, 2.14, 3.20, 2.86, 2.08],
          "avsc": [2.40, 1.82, 2.68, 2.42, 1.68, 1.74]}
SETPOINT_GOAL = [60, 60, -120, 0, 0, 0]


def config(name):
    with open(os.path.join(h.ROOT, "configs", name + ".json")) as f:
        return json.load(f)


def euler_xyz(w, x, y, z):
    """[roll, pitch, yaw] of the base quaternion, intrinsic X-Y'-Z'' (the scenarios' sequence)."""
    r02 = 2 * (x * z + w * y)
    r12 = 2 * (y * z - w * x)
    r22 = 1 - 2 * (x * x + y * y)
    r01 = 2 * (x * y - w * z)
    r00 = 1 - 2 * (y * y + z * z)
    return [math.atan2(-r12, r22), math.asin(max(-1.0, min(1.0, r02))), math.atan2(-r01, r00)]


def q_deg(row):
    att = euler_xyz(row["base_qw"], row["base_qx"], row["base_qy"], row["base_qz"])
    return [math.degrees(row["joint_angle_%d" % i]) for i in (1, 2, 3)] + [math.degrees(a) for a in att]


def settling(t, e, dt):
    """Spec §5.1: the last time |e| > 0.05 deg, plus one step."""
    for k in range(len(e) - 1, -1, -1):
        if abs(e[k]) > BAND_DEG:
            return float("inf") if k == len(e) - 1 else t[k] + dt
    return t[0]


def quintic(t, t_f=30.0):
    u = min(1.0, max(0.0, t / t_f))
    return u ** 3 * (10 - 15 * u + 6 * u * u)


momentum = []


def run(name, scenario=None):
    """Runs a scenario (a configs/ file, or a variant) and returns the state rows."""
    path = os.path.join(h.ROOT, "configs", name + ".json") if scenario is None else h.write_scenario(d, name, scenario)
    out = os.path.join(d, name)
    code, s, log = h.run(path, out, tag="ch4")
    h.check(code == 0 and s and s["end_reason"] == "completed" and s["faults"] == [],
            "%s completes as separate processes, no fault" % name, log)
    if not s or code != 0:
        h.done()
    _, rows = h.read_state(out)
    scale = max(r["max_body_L"] for r in rows)
    dl = max(math.sqrt(sum((r["L_" + a] - rows[0]["L_" + a]) ** 2 for a in "xyz")) for r in rows)
    l0 = math.sqrt(sum(rows[0]["L_" + a] ** 2 for a in "xyz"))
    momentum.append((name, dl / scale, l0 / scale))
    return rows, s, out


def settling_times(rows, dt):
    t = [r["t"] for r in rows]
    q = [q_deg(r) for r in rows]
    return [settling(t, [x[i] - SETPOINT_GOAL[i] for x in q], dt) for i in range(6)]


def fmt(v):
    return " ".join("%s %.2f" % (c, x) for c, x in zip(CH, v))


# ---- §4.6.1 set-point: Table 4.3 ----------------------------------------------------------------
ts = {}
for law, name in (("csmc", "ch4_setpoint_csmc"), ("asmc", "ch4_setpoint_asmc"), ("avsc", "ch4_setpoint_avsc")):
    rows, s, _ = run(name)
    ts[law] = settling_times(rows, s["dt_s"])
    print("  %s settling [s]: %s  (thesis %s)" % (law, fmt(ts[law]), fmt(THESIS[law])))
    if law != "asmc":
        e0 = [x - g for x, g in zip(q_deg(rows[0]), SETPOINT_GOAL)]
        overshoot = max(max(0.0, -math.copysign(1, e0[i]) * (q_deg(r)[i] - SETPOINT_GOAL[i])) for r in rows for i in range(6))
        h.check(overshoot < BAND_DEG, "%s: no overshoot beyond the 0.05 deg band (%.4f deg)" % (law, overshoot))


def rel(ours, thesis):
    return (ours - thesis) / thesis


for i, c in enumerate(CH):
    h.check(abs(rel(ts["csmc"][i], THESIS["csmc"][i])) < 0.10,
            "CSMC %s settles within 10 %% of Table 4.3: %.2f s vs %.2f s (%+.1f %%)"
            % (c, ts["csmc"][i], THESIS["csmc"][i], 100 * rel(ts["csmc"][i], THESIS["csmc"][i])))
for i, c in enumerate(CH[3:], start=3):
    h.check(abs(rel(ts["avsc"][i], THESIS["avsc"][i])) < 0.10,
            "AVSC %s settles within 10 %% of Table 4.3: %.2f s vs %.2f s (%+.1f %%)"
            % (c, ts["avsc"][i], THESIS["avsc"][i], 100 * rel(ts["avsc"][i], THESIS["avsc"][i])))
# AVSC joints: phi1 and phi3 are within 20 %; phi2 is not reproduced (faster than the thesis by about
# a fifth: the thesis's joint channels are slower than the ideal bang-bang, with AVSC parameters it
# does not state). Printed, not claimed.
for i in (0, 2):
    h.check(abs(rel(ts["avsc"][i], THESIS["avsc"][i])) < 0.20,
            "AVSC %s settles within 20 %% of Table 4.3: %.2f s vs %.2f s (%+.1f %%)"
            % (CH[i], ts["avsc"][i], THESIS["avsc"][i], 100 * rel(ts["avsc"][i], THESIS["avsc"][i])))
print("  not claimed: AVSC phi2 %.2f s vs %.2f s (%+.1f %%)"
      % (ts["avsc"][1], THESIS["avsc"][1], 100 * rel(ts["avsc"][1], THESIS["avsc"][1])))
h.check(all(ts["avsc"][i] < ts["csmc"][i] for i in range(6)),
        "AVSC settles faster than CSMC in every channel (Table 4.3's improvement column)")
# ASMC (calibrated option): the trends of Table 4.3.
h.check(all(ts["asmc"][i] <= 0.7 * ts["csmc"][i] for i in range(3)),
        "ASMC joints settle at least 30 %% faster than CSMC: %s" % fmt(ts["asmc"][:3]))
h.check(ts["asmc"][3] < ts["csmc"][3] and ts["asmc"][5] < ts["csmc"][5],
        "ASMC alpha and gamma settle faster than CSMC (%.2f < %.2f, %.2f < %.2f)"
        % (ts["asmc"][3], ts["csmc"][3], ts["asmc"][5], ts["csmc"][5]))
print("  not claimed: ASMC beta slower than CSMC (thesis -12.6 %%): ours %.2f s vs CSMC %.2f s"
      % (ts["asmc"][4], ts["csmc"][4]))

# ---- §4.6.2 joint-space tracking ----------------------------------------------------------------
Q0 = [5, -5, 10, 0, 0, 0]
QF = [60, 60, -120, 0, 0, 0]


def tracking_errors(rows):
    """Largest |q - q_d| per channel, deg, q_d the (4.75) quintic."""
    worst = [0.0] * 6
    for r in rows:
        s = quintic(r["t"])
        q = q_deg(r)
        for i in range(6):
            worst[i] = max(worst[i], abs(q[i] - (Q0[i] + s * (QF[i] - Q0[i]))))
    return worst


track = {}
for law in ("csmc", "asmc", "avsc"):
    rows, _, _ = run("ch4_tracking_" + law)
    track[law] = tracking_errors(rows)
    print("  tracking %s, largest |e| [deg]: %s" % (law, " ".join("%s %.1e" % (c, x) for c, x in zip(CH, track[law]))))
thesis_orders = [1e-3, 1e-5, 1e-2]  # roll, pitch, yaw (seed L5809-5813)
for law in ("csmc", "asmc", "avsc"):
    h.check(all(track[law][3 + k] <= thesis_orders[k] for k in range(3)),
            "tracking %s: attitude held at least as accurately as the thesis's 1e-3 / 1e-5 / 1e-2 deg" % law)
# The thesis's uncertainty as printed, B = -0.95 B_hat, posed in the controllers' model only
# (coriolis_scale = -1.1/0.95 on top of the 1/1.1 scales): the roll error comes out at the
# thesis's order, 1e-3 deg; pitch and yaw stay smaller (printed, not claimed).
sc = config("ch4_tracking_csmc")
sc["controllers"][0]["params"]["coriolis_scale"] = -1.1 / 0.95
rows, _, _ = run("ch4_tracking_csmc_thesis_B", sc)
tb = tracking_errors(rows)
print("  tracking csmc, B = -0.95 B_hat in the model, largest |e| [deg]: %s"
      % " ".join("%s %.1e" % (c, x) for c, x in zip(CH, tb)))
h.check(1e-4 <= tb[3] <= 1e-2, "tracking csmc with the thesis's B = -0.95 B_hat: roll error of the thesis's order "
        "1e-3 deg (%.1e)" % tb[3])
h.check(all(tb[3 + k] > 3 * track["csmc"][3 + k] for k in range(3)),
        "the Coriolis model error makes every attitude error larger than with the physical posing")
print("  not claimed: pitch and yaw of the thesis's orders (ours %.0e and %.0e vs 1e-5 and 1e-2 deg; the goal "
      "posture of Fig 4.14 is unknown)" % (tb[4], tb[5]))
h.check(max(abs(a - b) for a, b in zip(track["csmc"], track["avsc"])) < 1e-9,
        "tracking: AVSC stays in Phase III, so its run overlaps CSMC's")
# ASMC's accuracy needs a boundary layer stiffer than a 100 Hz law can hold: at 500 Hz it is the most
# accurate in every channel; at the thesis's 100 Hz it is not (printed).
fast = {}
for law in ("csmc", "asmc"):
    sc = config("ch4_tracking_" + law)
    sc["dt_s"] = 0.002
    rows, _, _ = run("ch4_tracking_%s_500Hz" % law, sc)
    fast[law] = tracking_errors(rows)
h.check(all(fast["asmc"][i] < fast["csmc"][i] for i in range(6)),
        "tracking at a 500 Hz control rate: ASMC is the most accurate in every channel (%s)"
        % " ".join("%s %.0f %%" % (c, 100 * a / b) for c, a, b in zip(CH, fast["asmc"], fast["csmc"])))
print("  not claimed: ASMC the most accurate at 100 Hz (joint errors %s of CSMC's)"
      % " ".join("%.0f %%" % (100 * a / b) for a, b in zip(track["asmc"][:3], track["csmc"][:3])))

# ---- §4.6.3 task space (Table 4.4) --------------------------------------------------------------
def ee_error(rows, goal):
    p0 = [rows[0]["ee_" + a] for a in "xyz"]
    worst = 0.0
    for r in rows:
        s = quintic(r["t"])
        worst = max(worst, math.sqrt(sum((r["ee_" + a] - (p0[k] + s * (goal[k] - p0[k]))) ** 2
                                         for k, a in enumerate("xyz"))))
    return worst


ee = {}
for sc in ("s1", "s2"):
    for method in ("direct", "indirect"):
        name = "ch4_task_%s_%s" % (sc, method)
        goal = config(name)["controllers"][0]["params"]["ee_goal_m"]
        rows, _, _ = run(name)
        ee[sc, method] = ee_error(rows, goal)
        if sc == "s1" and method == "direct":
            p0 = [rows[0]["ee_" + a] for a in "xyz"]
            h.check(all(abs(a - b) < 5e-5 for a, b in zip(p0, [-1.8297, -0.9854, 0.1601])),
                    "P_e(0) is the thesis's [-1.8297, -0.9854, 0.1601] m: %s" % ["%.5f" % x for x in p0])
print("  end-effector error [m]: " + ", ".join("%s %s %.2e" % (k[0], k[1], v) for k, v in sorted(ee.items())))
h.check(ee["s1", "direct"] < 1e-3 and ee["s1", "indirect"] < 1e-3,
        "Scenario 1 (exact model): direct and indirect both track the end-effector path to < 1 mm")
h.check(0.01 <= ee["s2", "indirect"] < 0.1,
        "Scenario 2: indirect (joint-space) end-point error is of the order of centimetres (%.1f cm)"
        % (100 * ee["s2", "indirect"]))
h.check(ee["s2", "direct"] < 1e-3 and ee["s2", "direct"] < ee["s2", "indirect"] / 20,
        "Scenario 2: direct (task-space) control stays well below (%.3f mm)" % (1e3 * ee["s2", "direct"]))

# ---- controller comparison as a user does it ----------------------------------------------------
trace = os.path.join(d, "swap_trace")
os.makedirs(trace, exist_ok=True)
h.ENV["FFSR_TRACE"] = trace  # every process's step trace: which States each controller received
rows, s, out = run("ch4_swap_csmc_to_avsc")
del h.ENV["FFSR_TRACE"]
swaps = sorted((a["channel"], a["controller"], a["first_step"]) for a in s["assignments"])
h.check(swaps == [("joints", "avsc", 100), ("joints", "csmc", 0), ("wheels", "avsc", 100), ("wheels", "csmc", 0)],
        "swap run: both channels move from CSMC to AVSC at step 100", swaps)


def marks(who):
    """(ns, step, mark) of a process's trace."""
    with open(os.path.join(trace, who + ".csv")) as f:
        return [(int(r[0]), int(r[1]), r[2]) for r in (line.split(",") for line in f.read().splitlines()[1:])]


# A controller receives State only in the steps it takes part in (its own partition): between
# those, only the plant's hello every 0.1 s. Before that, it received every State of the run.
plant_marks = marks("plant")
run_from = min(ns for ns, k, m in plant_marks if m == "write_begin" and k == 0)
run_to = max(ns for ns, k, m in plant_marks if m == "write_begin")
for who, idle in (("csmc", "after step 99"), ("avsc", "before step 100")):
    c = marks("controller_" + who)
    computed = [ns for ns, k, m in c if m == "compute_begin"]
    lo, hi = (max(computed), run_to) if who == "csmc" else (run_from, min(computed))
    received = sum(1 for ns, k, m in c if m == "state_in" and lo < ns < hi)
    allowed = 2 + 10 * (hi - lo) / 1e9
    h.check(received <= allowed, "swap run: %s, taking no part %s, receives %d States over %.2f s (its hellos only: at most %.0f, "
            "not one per step)" % (who, idle, received, (hi - lo) / 1e9, allowed))
ts_swap = settling_times(rows, s["dt_s"])
h.check(all(x < 10 for x in ts_swap), "swap run: every channel settles after the hand-over (%s)" % fmt(ts_swap))
rows, s, out = run("ch4_shadow_asmc")
shadow = [r for r in h.read_commands(out) if r["controller"] == "asmc" and r["role"] == "shadow"]
# No step waits for a shadow: on a busy machine its commands for the last few steps come after the
# stop grant (seen: the last 5 of 1000), and the orchestrator drains them before it concludes.
shadow_steps = sorted({r["step"] for r in shadow})
h.check(shadow_steps == list(range(s["steps"])) and len(shadow) == 2 * s["steps"],
        "shadow run: ASMC's commands are recorded on both channels for every one of the %d integrated steps (%d steps)"
        % (s["steps"], len(shadow_steps)))
end = h.end_event(out)
h.check(end and end.get("shadow_drain", {"complete": True})["complete"],
        "shadow run: the end drained what the shadow still owed, if anything (%s)" % (end and end.get("shadow_drain")))
h.check(os.path.exists(os.path.join(out, "diagnostics_asmc.csv")) and os.path.exists(os.path.join(out, "diagnostics_avsc.csv")),
        "shadow run: both controllers' diagnostics are recorded")
h.check(settling_times(rows, s["dt_s"]) == ts["avsc"], "shadow run: the shadow changes nothing (same settling as AVSC alone)")

# ---- momentum, every run ------------------------------------------------------------------------
worst = max(momentum, key=lambda m: m[1])
h.check(all(m[1] < 1e-8 and m[2] < 1e-8 for m in momentum),
        "total angular momentum incl. wheels stays at its initial value (zero) in all %d runs: worst |L - L0| / "
        "max body |L| = %.1e (%s)" % (len(momentum), worst[1], worst[0]))
h.done()
