"""Chapter 3 on the product runtime: the deploying clamshell satellite under (a) SMC, (b) CIMSMC,
(c) TVIMSMC, (d) SQC2S with the small delta_bar and (e) with the large one, each the full 0-4000 s
deployment (40000 steps) in one process (`--in-process`), and (b) once more over real processes and
DDS, bit-identical to its in-process log. Then the thesis's R checks (spec 03 §9) as they come out on
the multibody plant: a statement the plant reproduces is asserted as such; one it does not reproduce
is asserted as the finding, with the thesis's figure in the message, so that either changing shows
here. docs/results-chapter3.md (scripts/ch3_results.py) gives the figures and the reasons.

Figures of merit, as in tests/unit/deploying_reference_sim.hpp: settling = the first time after which
all |Euler errors| < 0.1 deg and stay; energy = the sum of the wheels' electrical energy at the end;
chattering = sign changes (and total variation) per wheel per second of the commanded wheel torques
over the second half of the run."""
import csv
import math
import os
import re
import time

import harness as h

d = h.scratch("chapter3")
RUNS = [("a", "ch3_a_smc.json"), ("b", "ch3_b_cimsmc.json"), ("c", "ch3_c_tvimsmc.json"),
        ("d", "ch3_d_sqc2s_small.json"), ("e", "ch3_e_sqc2s_large.json")]
TABLE_3_1 = {"J_xx": 28168.0, "J_yy": 54665.0, "J_zz": 48620.0, "J_xz": -12477.0}
BAND = math.radians(0.1)

# What the multibody plant gives for each R check (True: the thesis's statement holds here). A
# statement that does not hold is asserted NOT to hold: see docs/results-chapter3.md for why.
HOLDS = {
    "R1_H": True, "R1_M": False, "R2": True, "R3": True, "R4": True, "R5": True,
    "R7": True, "R8": True, "R10": True, "R11": True, "R13": True,
}


def cfg(name):
    return os.path.join(h.ROOT, "configs", name)


def spin_inertia(scenario_file):
    """The wheels' spin_inertia_kgm2 as the scenario gives it (0.1 kg m² if it does not)."""
    with open(scenario_file) as f:
        m = re.search(r'"spin_inertia_kgm2"\s*:\s*([-+0-9.eE]+)', f.read())
    return float(m.group(1)) if m else 0.1


def columns(out, wanted):
    """The `wanted` columns of state.csv (names without units) as lists of floats."""
    with open(os.path.join(out, "state.csv")) as f:
        rd = csv.reader(f)
        names = [x.split(" {")[0] for x in next(rd)]
        idx = [names.index(n) for n in wanted]
        cols = [[] for _ in wanted]
        for r in rd:
            for c, i in zip(cols, idx):
                c.append(float(r[i]))
    return dict(zip(wanted, cols))


def metrics(out, J_w):
    W = range(1, 5)
    want = ["t", "roll_error", "pitch_error", "yaw_error", "dipole_x", "dipole_y", "dipole_z",
            "J_xx", "J_yy", "J_zz", "J_xy", "J_xz", "J_yz"]
    want += ["wheel_speed_%d" % i for i in W] + ["wheel_energy_%d" % i for i in W] + ["wheel_torque_cmd_%d" % i for i in W]
    want += ["wheel_voltage_%d" % i for i in W]
    s = columns(out, want)
    t = s["t"]
    n = len(t)
    err = [max(abs(s["roll_error"][k]), abs(s["pitch_error"][k]), abs(s["yaw_error"][k])) for k in range(n)]
    outside = [k for k in range(n) if err[k] >= BAND]
    settle = t[0] if not outside else (t[outside[-1] + 1] if outside[-1] + 1 < n else float("inf"))
    half = next(k for k in range(n) if t[k] >= t[-1] / 2)
    changes = tv = 0.0
    for i in W:
        c = s["wheel_torque_cmd_%d" % i]
        for k in range(max(half, 1), n):
            if c[k] * c[k - 1] < 0:
                changes += 1
            tv += abs(c[k] - c[k - 1])
    span = 4 * (t[-1] - t[max(half, 1) - 1])
    late = [k for k in range(n) if t[k] >= 500]
    dip = [s["dipole_" + a] for a in "xyz"]
    m = {
        "settle": settle,
        "err_last_500": math.degrees(max(err[k] for k in range(n) if t[k] >= t[-1] - 500)),
        "E": sum(s["wheel_energy_%d" % i][-1] for i in W),
        "E_i": [s["wheel_energy_%d" % i][-1] for i in W],
        "sc": changes / span,
        "tv": tv / span,
        "H_max": J_w * max(abs(x) for i in W for x in s["wheel_speed_%d" % i]),
        "speed_max": max(abs(x) for i in W for x in s["wheel_speed_%d" % i]),
        "volt_max": max(abs(x) for i in W for x in s["wheel_voltage_%d" % i]),
        "M_max": max(abs(x) for c in dip for x in c),
        "M_max_500": max(abs(c[k]) for c in dip for k in late),
        "J": {c: s[c] for c in ("J_xx", "J_yy", "J_zz", "J_xy", "J_xz", "J_yz")},
    }
    return m


def fmt_t(x):
    return "never" if x == float("inf") else "%.1f s" % x


def finding(key, holds, message):
    """Asserts the R check `key` comes out as HOLDS says: reproduced, or the documented finding."""
    if HOLDS[key]:
        h.check(holds, "%s reproduced: %s" % (key, message))
    else:
        h.check(not holds, "%s NOT reproduced on the multibody plant (the documented finding): %s" % (key, message))


# ---------------------------------------------------------------------------------------
print("Chapter 3, (a)-(e) over 0-4000 s in one process, two at a time (one per core)")
M, S = {}, {}
pending = list(RUNS)
running = []
while pending or running:
    while pending and len(running) < 2:
        name, f = pending.pop(0)
        p, _ = h.start_run(cfg(f), os.path.join(d, name), "--in-process", tag="ch3" + name)
        running.append((name, f, p, time.time()))
    name, f, p, t0 = running.pop(0)
    stdout, stderr = p.communicate(timeout=1200)
    wall = time.time() - t0
    summary = h.read_summary(os.path.join(d, name))
    ok = p.returncode == 0 and summary and summary["end_reason"] == "completed" and summary["steps"] == 40000
    h.check(ok, "(%s) %s completes 40000 steps in-process (%.1f s wall)" % (name, f, wall), stdout + stderr)
    if not ok:
        h.done()
    S[name] = summary
    M[name] = metrics(os.path.join(d, name), spin_inertia(cfg(f)))

print("(b) over real processes and DDS")
t0 = time.time()
code, smp, text = h.run(cfg("ch3_b_cimsmc.json"), os.path.join(d, "b_processes"), tag="ch3bmp", timeout=900)
h.check(code == 0 and smp and smp["end_reason"] == "completed",
        "(b) completes over processes (%.1f s wall)" % (time.time() - t0), text)
h.check(smp and smp["state_log_sha256"] == S["b"]["state_log_sha256"],
        "(b): the multi-process state log is bit-identical to the in-process one (%s)" % S["b"]["state_log_sha256"][:16])

a, b, c, dd, e = (M[n] for n, _ in RUNS)
print("The thesis's R checks (spec 03 §9)")
finding("R1_H", b["H_max"] <= 30.0, "(b) max |H_i| = %.2f N m s over the whole run (thesis: <= 30 N m s)" % b["H_max"])
finding("R1_M", b["M_max"] <= 400.0,
        "(b) max |M_i| = %.0f A m² over the whole run, %.0f A m² for t >= 500 s (thesis: <= 400 A m²)" % (b["M_max"], b["M_max_500"]))
finding("R2", a["settle"] < 4000 and b["settle"] < 4000 and a["err_last_500"] < 0.1 and b["err_last_500"] < 0.1,
        "(a) settles at %s, (b) at %s; last 500 s within %.4f, %.4f deg"
        % (fmt_t(a["settle"]), fmt_t(b["settle"]), a["err_last_500"], b["err_last_500"]))
finding("R3", a["sc"] > 2 * b["sc"] and a["tv"] > 2 * b["tv"],
        "tau_wc sign changes (2nd half) %.3f /s (a) against %.3f /s (b); total variation %.3g against %.3g N m/s"
        % (a["sc"], b["sc"], a["tv"], b["tv"]))
finding("R4", a["E"] > 2 * b["E"], "energy (a) %.1f kJ against (b) %.1f kJ" % (a["E"] / 1e3, b["E"] / 1e3))
finding("R5", abs(c["settle"] - b["settle"]) <= 0.1 * b["settle"] and abs(c["E"] - b["E"]) <= 0.1 * b["E"],
        "(c) against (b): settling %s against %s, energy %.1f against %.1f kJ (within 10 %%)"
        % (fmt_t(c["settle"]), fmt_t(b["settle"]), c["E"] / 1e3, b["E"] / 1e3))
finding("R7", dd["settle"] > b["settle"] and dd["sc"] < 0.1 * a["sc"],
        "(d) settles at %s, after (b) at %s, and is smooth: %.3f sign changes /s against (a)'s %.3f"
        % (fmt_t(dd["settle"]), fmt_t(b["settle"]), dd["sc"], a["sc"]))
finding("R8", e["settle"] < dd["settle"] and e["sc"] > 10 * max(dd["sc"], 1e-3),
        "(e) settles at %s, before (d) at %s, and chatters: %.3f sign changes /s against (d)'s %.3f"
        % (fmt_t(e["settle"]), fmt_t(dd["settle"]), e["sc"], dd["sc"]))
finding("R10", b["settle"] < dd["settle"] and abs(dd["E"] - b["E"]) <= 0.25 * b["E"],
        "(b) settles at %s, before (d) at %s, at comparable energy: %.1f against %.1f kJ (within 25 %%)"
        % (fmt_t(b["settle"]), fmt_t(dd["settle"]), b["E"] / 1e3, dd["E"] / 1e3))
finding("R11", e["settle"] <= 1.1 * b["settle"] and e["E"] > b["E"] and e["sc"] > 2 * b["sc"],
        "(e) settles at %s against (b)'s %s (<= 1.1 x), uses %.1f against %.1f kJ, chatters %.3f against %.3f /s"
        % (fmt_t(e["settle"]), fmt_t(b["settle"]), e["E"] / 1e3, b["E"] / 1e3, e["sc"], b["sc"]))
J = b["J"]
ext = {k: (max(J[k]) if v > 0 else min(J[k])) for k, v in TABLE_3_1.items()}
worst = max(abs(ext[k] - v) / abs(v) for k, v in TABLE_3_1.items())
finding("R13", worst < 1e-3 and max(abs(x) for k in ("J_xy", "J_yz") for x in J[k]) < 1e-3 * 1e4 and max(J["J_xz"]) <= 1e-6,
        "the plant's J: extrema within %.3f %% of Table 3.1 (0.1 %% allowed), Jxy = Jyz = 0, Jxz <= 0 (max %.3g)"
        % (100 * worst, max(J["J_xz"])))
print("The actuators' limits")
h.check(all(M[n]["speed_max"] <= 387.2 for n, _ in RUNS),
        "no wheel passes the 387.1 rad/s no-load speed (peak %.1f rad/s)" % max(M[n]["speed_max"] for n, _ in RUNS))
h.check(all(M[n]["volt_max"] <= 12.0 + 1e-9 for n, _ in RUNS),
        "no wheel voltage beyond 12 V (peak %.3f V)" % max(M[n]["volt_max"] for n, _ in RUNS))
h.done()
