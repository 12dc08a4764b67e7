#!/usr/bin/python3
"""overview.png of one run's results folder: what happened, on one page.

    ffsr-overview RESULTS_DIR [--out FILE]      (`ffsr run` calls it unless --no-plot)

Panels, each with the phases shaded (joint torques are what the plant applied: the arm's and,
where a force controller drives joint_force, its part too): the base attitude (Euler angles of the scenario's
sequence, deg); the end-effector distance to the grapple point (a scenario with a target) or
to where it ends (one without); the contact force against the desired force (with a target
and a force-controlled capture); the wheel and the joint torques with their limits.

Reads only the results folder (state.csv, summary.json, events.jsonl, diagnostics_*.csv) and
the scenario file the summary names. Uses Debian's python3-matplotlib; exits 3 with one line
if it is not there, so that the caller can say so and go on.
"""
import csv
import json
import math
import os
import sys

try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError as e:
    print("ffsr-overview: matplotlib is not available (%s); apt-get install python3-matplotlib" % e, file=sys.stderr)
    sys.exit(3)


def read_csv(path):
    """A `name {unit}` CSV as a dict of column name (without unit) -> list of floats or strings."""
    with open(path, newline="") as f:
        rows = csv.reader(f)
        header = [h.split(" {")[0] for h in next(rows)]
        cols = {h: [] for h in header}
        for row in rows:
            if len(row) != len(header):
                break  # a cut last row (a run that died): stop at the last whole one
            for h, v in zip(header, row):
                cols[h].append(v)
    for h, vals in cols.items():
        try:
            cols[h] = [float(v) if v != "" else math.nan for v in vals]
        except ValueError:
            pass
    return cols


def euler_deg(qw, qx, qy, qz, sequence):
    """Base attitude as three angles (deg) of the scenario's Euler sequence (ZYX or XYZ)."""
    # Rotation matrix of the unit quaternion (body to inertial).
    r = [[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
         [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
         [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]]
    clamp = lambda x: max(-1.0, min(1.0, x))
    if sequence == "XYZ":  # R = Rx(a) Ry(b) Rz(c)
        b = math.asin(clamp(r[0][2]))
        a = math.atan2(-r[1][2], r[2][2])
        c = math.atan2(-r[0][1], r[0][0])
    else:  # ZYX: R = Rz(a) Ry(b) Rx(c); listed as roll (x), pitch (y), yaw (z)
        b = math.asin(clamp(-r[2][0]))
        a = math.atan2(r[1][0], r[0][0])
        c = math.atan2(r[2][1], r[2][2])
        return [math.degrees(c), math.degrees(b), math.degrees(a)]
    return [math.degrees(a), math.degrees(b), math.degrees(c)]


def limits_of(scenario, part):
    """Torque limits (N m) of the scenario's links or wheels, None where unlimited."""
    out = []
    for item in scenario.get("robot", {}).get(part, []):
        lim = next((v for k, v in item.items() if k.startswith(("torque_limit", "max_torque"))), None)
        out.append(lim)
    return out


def main(argv):
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if argv else 2
    d = argv[0]
    out = argv[argv.index("--out") + 1] if "--out" in argv else os.path.join(d, "overview.png")
    summary = json.load(open(os.path.join(d, "summary.json")))
    scenario = {}
    try:
        scenario = json.load(open(summary.get("scenario_file", "")))
    except (OSError, ValueError):
        pass
    s = read_csv(os.path.join(d, "state.csv"))
    t = s["t"]
    if not t:
        print("ffsr-overview: %s has no state rows; nothing to plot" % d, file=sys.stderr)
        return 1
    has_target = "grapple_x" in s
    # The force loop's controller: a capture_hybrid whole, or the part of it on joint_force.
    force_diag = os.path.join(d, "diagnostics_" + next(
        (c["id"] for c in scenario.get("controllers", []) if c.get("type") == "capture_hybrid"
         and c.get("params", {}).get("loop", "both") != "motion"), "") + ".csv")
    force = read_csv(force_diag) if has_target and os.path.exists(force_diag) else None

    panels = ["attitude", "distance"] + (["force"] if force else []) + ["wheels", "joints"]
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 2.3 * len(panels) + 0.8), sharex=True)
    title = "%s: %s after %.2f s simulated (%d steps), %s" % (
        summary.get("scenario"), summary.get("end_reason"), summary.get("sim_time_s", 0), summary.get("steps", 0),
        summary.get("run_id"))
    fig.suptitle(title, fontsize=11)

    # Phases, shaded on every panel and named on the first.
    dt = summary.get("dt_s", t[1] - t[0] if len(t) > 1 else 1.0)
    shades = ["#e8f0fb", "#fdf1e3", "#e9f6ea", "#f6e9f3", "#f2f2f2"]
    for i, p in enumerate(summary.get("phases", [])):
        a, b = p["first_step"] * dt, (p["last_step"] + 1) * dt
        for ax in axes:
            ax.axvspan(a, b, color=shades[i % len(shades)], zorder=0)
        axes[0].text((a + b) / 2, 1.02, p["name"], transform=axes[0].get_xaxis_transform(), ha="center",
                     va="bottom", fontsize=8)

    seq = scenario.get("initial_state", {}).get("euler_sequence", "ZYX")
    ang = [euler_deg(w, x, y, z, seq) for w, x, y, z in zip(s["base_qw"], s["base_qx"], s["base_qy"], s["base_qz"])]
    ax = axes[panels.index("attitude")]
    for i, name in enumerate(("roll (x)", "pitch (y)", "yaw (z)") if seq != "XYZ" else ("alpha (x)", "beta (y)", "gamma (z)")):
        ax.plot(t, [a[i] for a in ang], label=name, lw=1)
    ax.set_ylabel("base attitude\n(deg, %s)" % seq)
    ax.legend(loc="upper right", fontsize=7, ncol=3)

    ax = axes[panels.index("distance")]
    ee = list(zip(s["ee_x"], s["ee_y"], s["ee_z"]))
    if has_target:
        goal = list(zip(s["grapple_x"], s["grapple_y"], s["grapple_z"]))
        label = "to the grapple point"
    else:
        goal = [ee[-1]] * len(ee)
        label = "to its final position"
    dist = [math.dist(p, g) for p, g in zip(ee, goal)]
    ax.semilogy(t, [max(x, 1e-9) for x in dist], lw=1, color="C3")
    ax.set_ylabel("end effector\n%s (m)" % label.replace("to ", "to\n", 1) if len(label) > 20 else "end effector %s (m)" % label)

    if force:
        ax = axes[panels.index("force")]
        ax.plot(force["t"], force["force"], lw=1, label="contact force (normal)")
        ax.plot(force["t"], force["force_desired"], lw=1, ls="--", color="k", label="desired")
        ax.set_ylabel("force (N)")
        ax.legend(loc="upper right", fontsize=7)

    for part, col, key in (("wheels", "wheel_torque_", "wheels"), ("joints", "joint_torque_", "links")):
        ax = axes[panels.index(part)]
        n = 1
        while col + str(n) in s:
            ax.plot(t, s[col + str(n)], lw=0.8, label="%s %d" % (part[:-1], n))
            n += 1
        for lim in sorted({l for l in limits_of(scenario, key) if l}):
            ax.axhline(lim, color="r", lw=0.7, ls=":")
            ax.axhline(-lim, color="r", lw=0.7, ls=":")
        ax.set_ylabel("%s torque\n(N m)" % part[:-1])
        ax.legend(loc="upper right", fontsize=7, ncol=n - 1)
    axes[-1].set_xlabel("simulated time (s); dotted red: torque limits")
    for ax in axes:
        ax.grid(True, lw=0.3)
        ax.set_xlim(t[0], t[-1])
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print("ffsr-overview: wrote %s" % out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
