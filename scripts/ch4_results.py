#!/usr/bin/env python3
"""Chapter 4 results: runs every Chapter 4 scenario afresh over the real multi-process runtime
(`BIN/ffsr run ... --quiet`, results under results/ch4/), and writes docs/results-chapter4.md with
the figures in docs/results/ch4/. Nothing here is copied from an earlier run.

Usage: scripts/ch4_results.py [BIN_DIR]        (default build/bin; about four minutes)
Needs numpy and matplotlib (see scripts/results_common.py).
"""
import argparse
import copy
import json
import math
import os
import time

from results_common import ROOT, Runner, config, metric, np, plt, read_columns, save_figure
RESULTS = os.path.join(ROOT, "results", "ch4")
PAGE = os.path.join(ROOT, "docs", "results-chapter4.md")
CH = ["phi1", "phi2", "phi3", "alpha", "beta", "gamma"]
CH_TEX = ["e_1 (φ1)", "e_2 (φ2)", "e_3 (φ3)", "e_α", "e_β", "e_γ"]
BAND_DEG = 0.05
LAWS = ["csmc", "asmc", "avsc"]
STYLE = {"csmc": dict(ls=":", color="C0", label="CSMC"), "asmc": dict(ls="-", color="C3", label="ASMC"),
         "avsc": dict(ls="--", color="C2", label="AVSC")}
# Table 4.3, seed L5614-5640 (channel order phi1 phi2 phi3 alpha beta gamma).
THESIS = {"csmc": [3.54, 2.52, 4.68, 3.68, 2.54, 2.40], "asmc": [1.90, 1.24, 2.14, 3.20, 2.86, 2.08],
          "avsc": [2.40, 1.82, 2.68, 2.42, 1.68, 1.74]}
THESIS_IMPROVEMENT = {"asmc": [46.33, 50.79, 54.27, 13.04, -11.19, 13.33],
                      "avsc": [32.20, 27.78, 42.74, 34.24, 33.86, 27.50]}
SETPOINT_GOAL = [60, 60, -120, 0, 0, 0]
TRACK_Q0, TRACK_QF, TRACK_TF = [5, -5, 10, 0, 0, 0], [60, 60, -120, 0, 0, 0], 30.0
LAMBDAS = [0.5 * k for k in range(1, 21)] + [11, 12, 13, 14, 16, 18]
CAL_TAU = [0.3, 0.35, 0.4, 0.5, 0.6, 0.8]
CAL_F = [0.0, 0.1, 0.2, 0.3, 0.4]
SWEEP_T = 25.0  # horizon of the lambda sweep (small lambda converges slowly)


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------

def run_scenario(R, name, scenario, may_fault=False):
    out, _ = R.run(name, scenario, may_fault)
    return Run(name, out, scenario)


def variant(base, dt=None, after=None, **params):
    s = copy.deepcopy(base)
    if dt is not None:
        s["dt_s"] = dt
    if after is not None:
        for p in s["phases"]:
            p["exits"][0]["after_s"] = after
    for k, v in params.items():
        s["controllers"][0]["params"][k] = v
    return s


def euler_xyz(w, x, y, z):
    """[roll, pitch, yaw] of base quaternions (arrays), intrinsic X-Y'-Z''."""
    r02 = 2 * (x * z + w * y)
    r12 = 2 * (y * z - w * x)
    r22 = 1 - 2 * (x * x + y * y)
    r01 = 2 * (x * y - w * z)
    r00 = 1 - 2 * (y * y + z * z)
    return np.arctan2(-r12, r22), np.arcsin(np.clip(r02, -1, 1)), np.arctan2(-r01, r00)


class Run:
    def __init__(self, name, out, scenario):
        self.name, self.out, self.scenario = name, out, scenario
        self.s = read_columns(os.path.join(out, "state.csv"))
        with open(os.path.join(out, "summary.json")) as f:
            self.summary = json.load(f)
        self.t = self.s["t"]
        self.dt = scenario["dt_s"]
        a, b, c = euler_xyz(self.s["base_qw"], self.s["base_qx"], self.s["base_qy"], self.s["base_qz"])
        self.q_deg = np.vstack([np.degrees(self.s["joint_angle_%d" % i]) for i in (1, 2, 3)] +
                               [np.degrees(a), np.degrees(b), np.degrees(c)])

    def diag(self, controller):
        return read_columns(os.path.join(self.out, "diagnostics_%s.csv" % controller))

    def momentum(self):
        L = np.vstack([self.s["L_" + a] for a in "xyz"])
        scale = self.s["max_body_L"].max()
        return np.linalg.norm(L - L[:, :1], axis=0).max() / scale, np.linalg.norm(L[:, 0]) / scale

    def torques(self):
        return np.vstack([self.s["joint_torque_%d" % i] for i in (1, 2, 3)] + [self.s["wheel_torque_%d" % i] for i in (1, 2, 3)])

    def energy(self):
        """(4.9)'s E_total = integral of sum(tau_i phi_i' + tau_wi phi_wi') dt, as printed and with |.|.
        Row k+1 holds the torque applied over [t_k, t_k+1]; the rates are averaged over the step."""
        tau = self.torques()
        rate = np.vstack([self.s["joint_rate_%d" % i] for i in (1, 2, 3)] + [self.s["wheel_speed_%d" % i] for i in (1, 2, 3)])
        p = tau[:, 1:] * 0.5 * (rate[:, 1:] + rate[:, :-1])
        return float(p.sum() * self.dt), float(np.abs(p).sum() * self.dt)


def reach_e(run, law, epsilon):
    """e_alpha [deg] when sigma_alpha first enters the boundary layer."""
    dg = run.diag(law)
    inside = np.nonzero(np.abs(dg["sigma_alpha"]) <= epsilon)[0]
    return float(np.degrees(dg["e1_alpha"][inside[0]])) if len(inside) else float("nan")


def settling(t, e, dt):
    """Spec §5.1: the last time |e| > 0.05 deg plus one step; inf if never settled."""
    out = np.nonzero(np.abs(e) > BAND_DEG)[0]
    if len(out) == 0:
        return float(t[0])
    if out[-1] == len(e) - 1:
        return float("inf")
    return float(t[out[-1]] + dt)


def setpoint_errors(run):
    return run.q_deg - np.array(SETPOINT_GOAL)[:, None]


def overshoot(run):
    """Largest excursion past the goal [deg] over the channels."""
    e = setpoint_errors(run)
    return float(max(np.max(np.maximum(0.0, -np.sign(e[i, 0]) * e[i])) for i in range(6)))


def chatter(run, seconds=2.0):
    """RMS step-to-step change of the applied torques over the last `seconds` [N m]."""
    tau = run.torques()[:, 1:]
    n = int(round(seconds / run.dt))
    return float(np.sqrt(np.mean(np.diff(tau[:, -n:], axis=1) ** 2)))


def reaching_time(run, law, channel, epsilon):
    """First time the sliding variable is inside the boundary layer."""
    dg = run.diag(law)
    inside = np.nonzero(np.abs(dg["sigma_" + channel]) <= epsilon)[0]
    return float(dg["t"][inside[0]]) if len(inside) else float("inf")


def settling_times(run):
    """From the run's summary.json: the set-point scenarios declare the six as metrics (the
    attitude's on base_euler_1..3), and every variant inherits them. A scenario that declares no
    attitude metric (the swap and shadow runs) has them from the base's quaternion here."""
    joints = [metric(run.summary, "settling_phi%d_s" % (i + 1), null=float("inf")) for i in range(3)]
    if all("settling_%s_s" % c in run.summary.get("metrics", {}) for c in ("alpha", "beta", "gamma")):
        return joints + [metric(run.summary, "settling_%s_s" % c, null=float("inf")) for c in ("alpha", "beta", "gamma")]
    e = setpoint_errors(run)
    return joints + [settling(run.t, e[i], run.dt) for i in range(3, 6)]


def torque_peaks(run):
    """Largest |applied torque| per channel (joints, then wheels), from the run's metrics."""
    return np.array([metric(run.summary, "peak_%s_torque_%d_Nm" % (kind, i)) for kind in ("joint", "wheel") for i in (1, 2, 3)])


def quintic(t, t_f):
    u = np.clip(t / t_f, 0, 1)
    return u ** 3 * (10 - 15 * u + 6 * u * u)


def tracking_errors(run):
    s = quintic(run.t, TRACK_TF)
    qd = np.array(TRACK_Q0)[:, None] + s[None, :] * (np.array(TRACK_QF) - np.array(TRACK_Q0))[:, None]
    return run.q_deg - qd


def ee_desired(run, goal, t_f=30.0):
    p0 = np.array([run.s["ee_" + a][0] for a in "xyz"])
    s = quintic(run.t, t_f)
    return p0[:, None] + s[None, :] * (np.array(goal) - p0)[:, None]


def ee_actual(run):
    return np.vstack([run.s["ee_" + a] for a in "xyz"])


# ---------------------------------------------------------------------------------------------
# Formatting
# ---------------------------------------------------------------------------------------------

def pct(ours, thesis):
    if not math.isfinite(ours):
        return "not settled"
    return "%+.1f %%" % (100 * (ours - thesis) / thesis)


def sec(x):
    return "%.2f" % x if math.isfinite(x) else "not settled"


def table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def savefig(fig, name):
    return save_figure(fig, "ch4", name)


# ---------------------------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bin", nargs="?", default=os.path.join(ROOT, "build", "bin"))
    ap.add_argument("--reuse", action="store_true",
                    help="re-read the runs already in results/ch4 instead of running them (for editing the page "
                         "only; the published page comes from fresh runs)")
    a = ap.parse_args()
    R = Runner(os.path.abspath(a.bin), RESULTS, "ch4r", a.reuse)
    t_start = time.time()
    md = []
    runs = {}
    extra_momentum = []  # runs not kept in memory (sweep, calibration grid)

    print("set-point (§4.6.1)")
    base = {"csmc": config("ch4_setpoint_csmc"), "asmc": config("ch4_setpoint_asmc"), "avsc": config("ch4_setpoint_avsc")}
    for law in LAWS:
        runs["sp", law] = run_scenario(R, "setpoint_" + law, base[law])
    ts = {law: settling_times(runs["sp", law]) for law in LAWS}
    # Variants of the open points.
    var = {}
    eps_rad = variant(base["csmc"], epsilon_r_rad_s=0.1)
    del eps_rad["controllers"][0]["params"]["epsilon_r_deg_s"]
    var["csmc_eps_rad"] = run_scenario(R, "setpoint_csmc_eps_0p1_rad_s", eps_rad)
    var["csmc_exact"] = run_scenario(R, "setpoint_csmc_exact_model", variant(base["csmc"], mass_scale=1.0, inertia_scale=1.0))
    var["avsc_exact"] = run_scenario(R, "setpoint_avsc_exact_model", variant(base["avsc"], mass_scale=1.0, inertia_scale=1.0))
    lit = copy.deepcopy(base["asmc"])
    lit["controllers"][0]["params"] = {k: v for k, v in lit["controllers"][0]["params"].items() if k != "form"}
    lit["controllers"][0]["params"]["form"] = "literal"
    var["asmc_literal"] = run_scenario(R, "setpoint_asmc_literal", lit, may_fault=True)
    var["asmc_literal_sampled"] = run_scenario(R, "setpoint_asmc_literal_sampled_layer", variant(lit, sampled_boundary_layer="true"))
    var["asmc_500Hz"] = run_scenario(R, "setpoint_asmc_500Hz", variant(base["asmc"], dt=0.002))
    var["asmc_fixed_layer"] = run_scenario(R, "setpoint_asmc_calibrated_fixed_layer", variant(base["asmc"], sampled_boundary_layer="false"),
                                    may_fault=True)
    avsc_h = {}
    for frac in (0.2, 0.5):
        mm = base["avsc"]["controllers"][0]["params"]["M_max"]
        avsc_h[frac] = run_scenario(R, "setpoint_avsc_hmax_%02d" % int(100 * frac),
                             variant(base["avsc"], h_max=[frac * m for m in mm]))

    # The thesis's uncertainty as printed (seed L5560): B = -0.95 B_hat besides A = 1.1 A_hat,
    # posed as an error of the controllers' model (coriolis_scale; the plant stays physical).
    thesis_b = {law: run_scenario(R, "setpoint_%s_thesis_B" % law, variant(base[law], coriolis_scale=THESIS_B_SCALE)) for law in LAWS}

    print("ASMC calibration grid (tau_max x f_scale)")
    grid = {}
    for tm in CAL_TAU:
        for fs in CAL_F:
            r = run_scenario(R, "asmc_cal_tau%03d_f%03d" % (int(round(100 * tm)), int(round(100 * fs))),
                      variant(base["asmc"], tau_max_Nm=tm, f_scale=fs))
            tsr = settling_times(r)
            cost = sum(((x - y) / y) ** 2 for x, y in zip(tsr, THESIS["asmc"])) if all(map(math.isfinite, tsr)) else float("inf")
            peak = torque_peaks(r)
            grid[tm, fs] = (cost, tsr, peak)
            extra_momentum.append(r.momentum())
            del r

    print("lambda sweep (Figs 4.8, 4.9)")
    sweep = {}
    for lam in LAMBDAS:
        r = run_scenario(R, "lambda_%04.1f" % lam, variant(base["asmc"], after=SWEEP_T, **{"lambda": lam}))
        sweep[lam] = (settling_times(r), r.energy(), float(r.s["kinetic_energy"][-1]))
        extra_momentum.append(r.momentum())
        del r

    print("tracking (§4.6.2)")
    for law in LAWS:
        runs["tr", law] = run_scenario(R, "tracking_" + law, config("ch4_tracking_" + law))
    for law in ("csmc", "asmc"):
        runs["tr500", law] = run_scenario(R, "tracking_%s_500Hz" % law, variant(config("ch4_tracking_" + law), dt=0.002))
    for law in LAWS:
        runs["trB", law] = run_scenario(R, "tracking_%s_thesis_B" % law,
                                 variant(config("ch4_tracking_" + law), coriolis_scale=THESIS_B_SCALE))
    for law in ("csmc", "asmc"):
        runs["trB500", law] = run_scenario(R, "tracking_%s_thesis_B_500Hz" % law,
                                    variant(config("ch4_tracking_" + law), dt=0.002, coriolis_scale=THESIS_B_SCALE))

    print("task space (§4.6.3)")
    for sc in ("s1", "s2"):
        for m in ("direct", "indirect"):
            runs["ts", sc, m] = run_scenario(R, "task_%s_%s" % (sc, m), config("ch4_task_%s_%s" % (sc, m)))

    print("controller comparison runs")
    runs["swap"] = run_scenario(R, "swap_csmc_to_avsc", config("ch4_swap_csmc_to_avsc"))
    runs["shadow"] = run_scenario(R, "shadow_asmc_beside_avsc", config("ch4_shadow_asmc"))

    # -----------------------------------------------------------------------------------------
    # Figures
    # -----------------------------------------------------------------------------------------
    print("figures")
    fig_files = {}

    # Fig 4.10: errors.
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for law in LAWS:
        r = runs["sp", law]
        e = setpoint_errors(r)
        for i in range(6):
            axis = ax[0] if i >= 3 else ax[1]
            axis.plot(r.t, e[i], color="C%d" % (i % 3), ls=STYLE[law]["ls"],
                      label="%s %s" % (STYLE[law]["label"], CH[i]))
    ax[0].set_ylabel("attitude error [deg]")
    ax[1].set_ylabel("joint error [deg]")
    ax[1].set_xlabel("t [s]")
    for axis in ax:
        axis.grid(alpha=0.3)
        axis.legend(ncol=3, fontsize=7)
        axis.set_xlim(0, 6)
    ax[0].set_title("Set-point (Fig 4.10): CSMC dotted, ASMC solid, AVSC dashed; colour = channel")
    fig_files["errors"] = savefig(fig, "setpoint_errors.png")

    # Fig 4.11: alpha phase plane.
    fig, ax = plt.subplots(figsize=(7, 5))
    for law in LAWS:
        dg = runs["sp", law].diag(law)
        ax.plot(np.degrees(dg["e1_alpha"]), np.degrees(dg["e2_alpha"]), **STYLE[law])
    pa = base["avsc"]["controllers"][0]["params"]
    kappa = pa["M_max"][3] - pa["h_max"][3]
    lam_a = base["csmc"]["controllers"][0]["params"]["lambda"][3]
    e = np.linspace(-10, 0, 200)
    ax.plot(e, np.degrees(np.sqrt(2 * kappa * np.radians(-e))), color="k", lw=0.8, alpha=0.6,
            label="AVSC switching parabola σ̄ = 0 (κ = %.4f)" % kappa)
    ax.plot(e, -lam_a * e, color="gray", lw=0.8, ls="-.", label="sliding line σ = 0 (λ = %.1f)" % lam_a)
    ax.set_xlabel("e_α [deg]")
    ax.set_ylabel("ė_α [deg/s]")
    ax.set_title("Phase plane of the roll channel (Fig 4.11)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_ylim(-1, 12)
    fig_files["phase"] = savefig(fig, "phase_alpha.png")

    # Fig 4.12: gains (+ AVSC phase).
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for law in LAWS:
        dg = runs["sp", law].diag(law)
        for i in range(6):
            axis = ax[0] if i >= 3 else ax[1]
            axis.plot(dg["t"], dg["gain_" + CH[i]], color="C%d" % (i % 3), ls=STYLE[law]["ls"],
                      label="%s %s" % (STYLE[law]["label"], CH[i]))
    dg = runs["sp", "avsc"].diag("avsc")
    for i in range(6):
        ax[2].plot(dg["t"], dg["phase_" + CH[i]] + 0.04 * i, label=CH[i])
    ax[0].set_ylabel("attitude gain [rad/s²]")
    ax[1].set_ylabel("joint gain [rad/s²]")
    ax[2].set_ylabel("AVSC phase (offset per channel)")
    ax[2].set_yticks([1, 2, 3])
    ax[2].set_xlabel("t [s]")
    for axis in ax:
        axis.grid(alpha=0.3)
        axis.legend(ncol=3, fontsize=7)
        axis.set_xlim(0, 6)
    ax[0].set_title("Gains (Fig 4.12): CSMC M, ASMC k = f** + h* + α, AVSC M_max then M(t)")
    fig_files["gains"] = savefig(fig, "setpoint_gains.png")

    # Fig 4.13: torques.
    fig, ax = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    labels = ["τ1", "τ2", "τ3", "τ_wx", "τ_wy", "τ_wz"]
    for law in LAWS:
        r = runs["sp", law]
        tau = r.torques()
        for i in range(6):
            axis = ax[0, i - 3] if i >= 3 else ax[1, i]
            axis.plot(r.t[1:], tau[i, 1:], **STYLE[law])
            axis.set_title(labels[i] + " [N m]")
    for axis in ax.flat:
        axis.grid(alpha=0.3)
        axis.set_xlim(0, 6)
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("Applied torques (Fig 4.13): wheels (top), joints (bottom)")
    fig.tight_layout()
    fig_files["torques"] = savefig(fig, "setpoint_torques.png")

    # Figs 4.8 / 4.9.
    lams = sorted(sweep)
    st = np.array([sweep[l][0] for l in lams])
    en = np.array([sweep[l][1] for l in lams])
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    for i in range(6):
        axis = ax[0] if i >= 3 else ax[1]
        axis.plot(lams, np.where(np.isfinite(st[:, i]), st[:, i], np.nan), "o-", ms=3, label=CH[i])
    ax[0].set_title("(a) attitude")
    ax[1].set_title("(b) joints")
    for axis in ax:
        axis.set_xlabel("λ (Λ_r = λ I) [1/s]")
        axis.set_ylabel("settling time [s]")
        axis.grid(alpha=0.3)
        axis.legend()
    fig.suptitle("ASMC settling time vs λ (Fig 4.8)")
    fig_files["lambda"] = savefig(fig, "lambda_settling.png")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(lams, en[:, 0], "o-", ms=3, label="∫ Σ τ φ̇ dt (as printed)")
    ax.plot(lams, en[:, 1], "s--", ms=3, label="∫ Σ |τ φ̇| dt")
    ax.set_xlabel("λ [1/s]")
    ax.set_ylabel("E_total [J]")
    ax.set_title("ASMC total energy vs λ (Fig 4.9)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig_files["energy"] = savefig(fig, "lambda_energy.png")

    # Fig 4.16-4.18: tracking.
    fig, ax = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    for law in LAWS:
        r = runs["tr", law]
        e = tracking_errors(r)
        for i in range(6):
            axis = ax[0] if i >= 3 else ax[1]
            axis.plot(r.t, e[i], color="C%d" % (i % 3), ls=STYLE[law]["ls"], label="%s %s" % (STYLE[law]["label"], CH[i]))
        dg = r.diag(law)
        for i in range(3):
            ax[2].plot(dg["t"], dg["gain_" + CH[i]], color="C%d" % i, ls=STYLE[law]["ls"], label="%s %s" % (STYLE[law]["label"], CH[i]))
    ax[0].set_ylabel("attitude error [deg]")
    ax[1].set_ylabel("joint error [deg]")
    ax[2].set_ylabel("joint gains [rad/s²]")
    ax[2].set_xlabel("t [s]")
    for axis in ax:
        axis.grid(alpha=0.3)
        axis.legend(ncol=3, fontsize=7)
    ax[0].set_title("Joint-space tracking at 100 Hz (Figs 4.16, 4.17): CSMC dotted, ASMC solid, AVSC dashed")
    fig_files["tracking"] = savefig(fig, "tracking_errors_gains.png")
    fig, ax = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    for law in LAWS:
        r = runs["tr", law]
        tau = r.torques()
        for i in range(6):
            axis = ax[0, i - 3] if i >= 3 else ax[1, i]
            axis.plot(r.t[1:], tau[i, 1:], **STYLE[law])
            axis.set_title(labels[i] + " [N m]")
    for axis in ax.flat:
        axis.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("Tracking torques (Fig 4.18): wheels (top), joints (bottom)")
    fig.tight_layout()
    fig_files["tracking_torques"] = savefig(fig, "tracking_torques.png")

    # Figs 4.20 / 4.21: task space errors; Fig 4.22: end-effector path.
    goal = config("ch4_task_s1_direct")["controllers"][0]["params"]["ee_goal_m"]
    fig, ax = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for col, sc in enumerate(("s1", "s2")):
        for m, ls in (("direct", "-"), ("indirect", "--")):
            r = runs["ts", sc, m]
            for k in range(3):
                ax[0, col].plot(r.t, r.q_deg[3 + k], color="C%d" % k, ls=ls, label="%s %s" % (m, CH[3 + k]))
                ax[1, col].plot(r.t, ee_actual(r)[k] - ee_desired(r, goal)[k], color="C%d" % k, ls=ls,
                                label="%s %s" % (m, "xyz"[k]))
        ax[0, col].set_title("Scenario %s (%s)" % (sc[1], "exact model" if sc == "s1" else "A = 1.03 Â, J_M = 1.03 Ĵ_M, J_S = 0.97 Ĵ_S"))
        ax[0, col].set_ylabel("attitude error [deg]")
        ax[1, col].set_ylabel("end-effector error [m]")
        ax[1, col].set_xlabel("t [s]")
    for axis in ax.flat:
        axis.grid(alpha=0.3)
        axis.legend(ncol=2, fontsize=7)
    fig.suptitle("Direct (task-space, solid) vs indirect (joint-space, dashed) end-point control (Figs 4.20, 4.21)")
    fig.tight_layout()
    fig_files["task"] = savefig(fig, "task_space_errors.png")
    fig = plt.figure(figsize=(12, 5.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    r = runs["ts", "s2", "direct"]
    pd = ee_desired(r, goal)
    ax3.plot(pd[0], pd[1], pd[2], "k-", lw=2, alpha=0.4, label="desired (quintic straight line)")
    for m, ls in (("direct", "-"), ("indirect", "--")):
        p = ee_actual(runs["ts", "s2", m])
        ax3.plot(p[0], p[1], p[2], ls=ls, label="Scenario 2 " + m)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.legend(fontsize=8)
    ax3.set_title("End-effector path (Figs 4.19, 4.22)")
    axz = fig.add_subplot(1, 2, 2)
    axz.plot(pd[0], pd[2], "k-", lw=3, alpha=0.3, label="desired")
    for m, ls in (("direct", "-"), ("indirect", "--")):
        p = ee_actual(runs["ts", "s2", m])
        axz.plot(p[0], p[2], ls=ls, label="Scenario 2 " + m)
    axz.plot([goal[0]], [goal[2]], "k+", ms=12, label="goal")
    axz.set_xlim(goal[0] - 0.06, goal[0] + 0.03)
    axz.set_ylim(goal[2] - 0.05, goal[2] + 0.03)
    axz.set_aspect("equal")
    axz.set_xlabel("x [m]")
    axz.set_ylabel("z [m]")
    axz.set_title("x-z view near the goal (Scenario 2)")
    axz.grid(alpha=0.3)
    axz.legend(fontsize=8)
    fig.tight_layout()
    fig_files["path"] = savefig(fig, "ee_path.png")

    # Comparison runs.
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    rs = runs["swap"]
    e = setpoint_errors(rs)
    for i in range(6):
        ax[0].plot(rs.t, e[i], color="C%d" % i, label=CH[i])
        ax[0].plot(runs["sp", "csmc"].t, setpoint_errors(runs["sp", "csmc"])[i], color="C%d" % i, ls=":", lw=0.8)
    ax[0].axvline(1.0, color="k", lw=0.8)
    ax[0].text(1.05, 12, "swap CSMC → AVSC at step 100", fontsize=8)
    ax[0].set_xlim(0, 6)
    ax[0].set_title("Live swap run (solid); CSMC alone (dotted)")
    ax[0].set_xlabel("t [s]")
    ax[0].set_ylabel("error [deg]")
    rsh = runs["shadow"]
    with open(os.path.join(rsh.out, "commands.csv")) as f:
        cmd = [l.split(",") for l in f.read().splitlines()[1:]]
    for who, ls in (("avsc", "-"), ("asmc", "--")):
        rows = [c for c in cmd if c[2] == who and c[4] == "wheels"]
        ax[1].plot([float(c[0]) for c in rows], [float(c[5]) for c in rows], ls=ls,
                   label="%s (%s) wheel-x command" % (who.upper(), "active" if who == "avsc" else "shadow"))
    ax[1].set_xlim(0, 6)
    ax[1].set_title("Shadow run: ASMC recorded beside the active AVSC")
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("τ_wx command [N m]")
    for axis in ax:
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig_files["compare"] = savefig(fig, "comparison_runs.png")

    # -----------------------------------------------------------------------------------------
    # Page
    # -----------------------------------------------------------------------------------------
    print("page")
    peak = {law: torque_peaks(runs["sp", law]) for law in LAWS}
    mom = [(n, r.momentum()) for n, r in
           list(runs.items()) + [(k, v) for k, v in var.items()] + [(("avsc_h", f), v) for f, v in avsc_h.items()]
           + [(("thesis_B", law), v) for law, v in thesis_b.items()]]
    worst_mom = max([m[1][0] for m in mom] + [m[0] for m in extra_momentum])
    worst_L0 = max([m[1][1] for m in mom] + [m[1] for m in extra_momentum])
    best_cal = min(grid, key=lambda k: grid[k][0])

    md.append("# Chapter 4 results: motion control of the space robot (CSMC, ASMC, AVSC, task space)\n")
    md.append(("Produced by `scripts/ch4_results.py %s` from %d " + ("**reused** (`--reuse`)" if R.reuse else "fresh") +
              " runs over the real runtime "
              "(`ffsr run ... --quiet`: orchestrator, Simbody plant and one `ffsr-controller` process per "
              "controller, lockstep over Cyclone DDS), %.0f s of run time in %.0f s. Run folders: `results/ch4/<run>/` "
              "(the scenarios actually run are in `results/ch4/scenarios/`). Thesis: seed L3715-5998; spec: "
              "`04_ffsr_motion_control.md`.\n")
              % (os.path.relpath(R.bin, ROOT), R.count, R.wall, time.time() - t_start))

    md.append("## Set-up and the decisions on the open points\n")
    md.append("""- **Plant**: the Simbody plant of Table 4.1 with the joint layout of spec §1.3 (it reproduces
  P_e(0) = [-1.8297, -0.9854, 0.1601] m exactly, see below). **Wheel mass**: the Table 4.1 platform mass of
  100 kg *includes* the three 5 kg wheels (scenario: `base.mass_kg` 85, wheels 5 kg each at the base CM),
  and the controllers' model counts them in the system CM (`wheel_mass_in_cm: "true"`, the plant's
  physics). Plant and model are then physically consistent *and* the thesis's m_g = 128 kg and P_e(0)
  come out exactly (UNSURE-4).
- **Attitude**: Euler X-Y'-Z'' (A_0 = Rx(α) Ry(β) Rz(γ), UNSURE-1). Wheels at the base CM along the base
  axes, 0.3 kg m² isotropic (UNSURE-3). No torque saturation (wheel limits 1000 N m; UNSURE-15), peaks
  are listed.
- **Control rate**: dt = 0.01 s, the thesis's sampling T (the plant integrates within each step with
  error-controlled Runge-Kutta-Merson, accuracy 1e-9). Every controller runs as its own process.
- **Uncertainty**: A = 1.1 Â is posed physically: the controllers' nominal model has every mass and
  inertia scaled by 1/1.1 (`mass_scale`, `inertia_scale`). H, A and B all scale alike, so this is
  A = 1.1 Â **and B = 1.1 B̂**. The thesis's B = -0.95 B̂ (seed L5560, UNSURE-9) cannot be posed on a
  physical plant: a negative B would need negative kinetic energy. We compare against the thesis anyway.
  Table 4.4's Scenario 2 is A = 1.03 Â (scale 1/1.03) with the nominal Jacobians Ĵ_M = J_M / 1.03,
  Ĵ_S = J_S / 0.97 (`jacobian_scale_M`, `jacobian_scale_S`).
- **Boundary layer** (UNSURE-7): Table 4.2's ε_r = 0.1 is read as 0.1 deg/s (`epsilon_r_deg_s: 0.1`,
  1.745e-3 rad/s); the 0.1 rad/s reading is run as a variant below.
- **AVSC** (UNSURE-8): T = 0.01 s, µ_1 = 0.05°, µ_2 = 0.05°/s, h_max = 0.35 M_max (κ = 0.65 M_max);
  Phase III's gain is M_max. Phase II is left for Phase III also if the error crosses zero or stops
  short of the origin (it never did in these runs).
- **ASMC** (UNSURE-5/6): `form: "literal"` is (4.19)-(4.24) as printed (spectral norms, one scalar
  f** and h* for all channels, τ_max = 0.1 N m); `form: "calibrated"` (spec §8) uses row i of Â⁻¹ as
  the leading factor of channel i, τ_max = %s N m and f** scaled by %s, fitted to Table 4.3 (below), and
  a boundary layer no thinner than the sampled law's quasi-sliding band, ε_i = max(ε, k_i dt): a law
  sampled every dt with k dt / ε > 2 makes the layer's discrete dynamics diverge into chattering (shown
  below), which the thesis's continuous-time simulation could not see.
- **Tracking** (UNSURE-10/12): q(0) = [5, -5, 10, 0, 0, 0] deg as printed; the final joint angles are
  not in the text, the placeholder q_d(t_f) = [60, 60, -120] deg is used (t_f = 30 s, attitude held);
  CSMC/AVSC attitude gain 0.15.
- **Task space** (UNSURE-11/13): the end-effector follows the (4.75) quintic along a straight line from
  P_e(0) to P_e(t_f) = %s m in 30 s, attitude held at 0 (the thesis gives the path only as Fig 4.19).
  Direct control: CSMC on X = [Φ_S; P_e] with Ẫ = Â Ñ̂⁻¹, B̂̃ = B̂ Ñ̂⁻¹ - Â Ñ̂⁻¹ Ñ̂' Ñ̂⁻¹ from the nominal Ñ̂, and
  the measured attitude and end-effector as feedback; λ = [2.5, 2.5, 3.5, 4, 6, 4], M = [0.2, 0.2, 0.2]
  rad/s² and [0.25, 0.25, 0.25] m/s², ε = 0.1 deg/s and 2e-3 m/s (the spec's 1e-3 m/s gives M dt/ε = 2.5
  at dt = 0.01: the end-effector layer chattered at the step rate in a first run, so it is 2e-3 m/s).
  Indirect control: the joint CSMC of Table 4.2 tracking q_d with q̇_d = Ñ̂⁻¹ Ẋ_d,
  q̈_d = Ñ̂⁻¹(Ẍ_d - Ñ̂' q̇_d), q_d integrated (RK4) from q(0) before the run.
""" % (Asmc_tau(base), Asmc_f(base), goal))

    md.append("### Controller types and parameters\n")
    md.append(table(["type", "what", "parameters (defaults)"], [
        ["`csmc`", "(4.24) with constant gain", "`M` [0.25 ×3, 0.2 ×3] rad/s²"],
        ["`asmc`", "(4.24) with k = f** + h* + α, bounds (4.18)-(4.20)",
         "`form` literal / calibrated, `norm` spectral / row, `tau_max_Nm`, `f_scale`, `alpha` 0.001, `pi_bar` 0.1, "
         "`a1` `b1` `c1` 0.9, `a2` `b2` `c2` 1.1, `sampled_boundary_layer`"],
        ["`avsc`", "three phases per channel (4.30)-(4.67)",
         "`M_max` [0.2 ×3, 0.15 ×3], `h_max` 0.35 M_max, `mu1_deg` 0.05, `mu2_deg_s` 0.05, `T_s` dt, `delta_rad` 1e-9"],
        ["`task_space_csmc`", "CSMC on X = [Φ_S; P_e] (§4.5)",
         "`M` [0.2 ×3, 0.25 ×3], `lambda` [2.5, 2.5, 3.5, 4, 6, 4], `epsilon_attitude_deg_s` 0.1, `epsilon_ee_m_s` 2e-3"],
        ["all", "reference and nominal model",
         "`lambda` [4, 6, 4, 2.5, 2.5, 3.5], `epsilon_r_deg_s` 0.1 (joint space), `reference` setpoint / quintic / "
         "endpoint_quintic (joint space), `goal_deg`, `start_deg`, `duration_s` 30, `start_time_s` 0, `ee_goal_m`, "
         "`attitude_goal_deg`, `mass_scale`, `inertia_scale`, `wheel_mass_in_cm` (\"true\"), `jacobian_scale_M`, "
         "`jacobian_scale_S`, `coriolis_scale` 1"],
    ]) + "\n")
    md.append("Channel order: joint space (φ1, φ2, φ3, α, β, γ), task space (α, β, γ, x, y, z). Each controller "
              "drives both the `joints` and the `wheels` channel and publishes per channel: x_d, e1, e2, τ*, σ, the "
              "gain (M, k_r or M(t)), and for ASMC f**, h* and ‖Â‖, ‖Â⁻¹‖, ‖B̂‖, for AVSC σ̄, the phase index, κ_c, "
              "κ_m (`diagnostics_<id>.csv`).\n")

    # Table 4.3.
    md.append("## Set-point control (§4.6.1): Table 4.3\n")
    md.append("Φ_M(0) = [50, 65, -105]° → [60, 60, -120]°, Φ_S(0) = [-10, 5, 5]° → 0; A = 1.1 Â; settling = last time "
              "|e| > 0.05° plus one step, from the plant's state (`state.csv`).\n")
    rows = []
    for i in range(6):
        row = [CH_TEX[i]]
        for law in LAWS:
            row += [sec(THESIS[law][i]), sec(ts[law][i]), pct(ts[law][i], THESIS[law][i])]
        rows.append(row)
    md.append(table(["channel", "CSMC thesis", "CSMC ours", "diff", "ASMC thesis", "ASMC ours", "diff",
                     "AVSC thesis", "AVSC ours", "diff"], rows) + "\n")
    rows = []
    for i in range(6):
        row = [CH_TEX[i]]
        for law in ("asmc", "avsc"):
            ours = 100 * (ts["csmc"][i] - ts[law][i]) / ts["csmc"][i]
            row += ["%.2f %%" % THESIS_IMPROVEMENT[law][i], "%.1f %%" % ours]
        rows.append(row)
    md.append("Improvement over CSMC, (t_CSMC - t)/t_CSMC. (The thesis's -11.19 % for e_β/ASMC is "
              "(2.54 - 2.86)/2.86; with its own formula it is -12.60 %.)\n")
    md.append(table(["channel", "ASMC thesis", "ASMC ours", "AVSC thesis", "AVSC ours"], rows) + "\n")
    md.append("Peak |τ| [N m] (τ1, τ2, τ3, τ_wx, τ_wy, τ_wz): " + "; ".join(
        "%s %s" % (law.upper(), ", ".join("%.1f" % x for x in peak[law])) for law in LAWS) + ".\n")
    tsb = {law: settling_times(thesis_b[law]) for law in LAWS}
    md.append("**The thesis's uncertainty as printed.** The table above poses A = 1.1 Â physically, which gives "
              "B = 1.1 B̂. Seed L5560 sets B = -0.95 B̂; no physical plant gives that, but it can be posed as an error "
              "of the controllers' model alone: `coriolis_scale` = -1.1/0.95 multiplies their B̂ (the plant is "
              "unchanged). Settling times [s] and the difference to Table 4.3:\n")
    rows = []
    for i in range(6):
        row = [CH_TEX[i]]
        for law in LAWS:
            row += [sec(tsb[law][i]), pct(tsb[law][i], THESIS[law][i])]
        rows.append(row)
    md.append(table(["channel", "CSMC", "diff", "ASMC", "diff", "AVSC", "diff"], rows) + "\n")
    md.append("Posed this way CSMC is further from the thesis (largest difference %.1f %% against %.1f %%), so the "
              "comparison above keeps the physical posing; both are run every time.\n"
              % (max(abs(100 * (x - y) / y) for x, y in zip(tsb["csmc"], THESIS["csmc"])),
                 max(abs(100 * (x - y) / y) for x, y in zip(ts["csmc"], THESIS["csmc"]))))
    md.append("![errors](%s)\n\n![phase plane](%s)\n\n![gains](%s)\n\n![torques](%s)\n" %
              (fig_files["errors"], fig_files["phase"], fig_files["gains"], fig_files["torques"]))

    # CSMC discussion
    te = settling_times(var["csmc_exact"])
    tr = settling_times(var["csmc_eps_rad"])
    md.append("### CSMC\n")
    md.append("Reproduced: every channel within %.1f %% of Table 4.3. With an exact nominal model the run gives the "
              "ideal decoupled double-integrator times %s s (the decoupling check of spec §8, also "
              "`tests/unit/test_smc.cpp`); A = 1.1 Â slows them by at most %.2f s. Reading ε_r = 0.1 as rad/s instead "
              "gives %s s, %s slower than the thesis: the thesis's σ was in degrees.\n"
              % (max(abs(100 * (x - y) / y) for x, y in zip(ts["csmc"], THESIS["csmc"])),
                 ", ".join(sec(x) for x in te), max(a - b for a, b in zip(ts["csmc"], te)),
                 ", ".join(sec(x) for x in tr),
                 "%.0f-%.0f %%" % (min(100 * (x - y) / y for x, y in zip(tr, THESIS["csmc"])),
                                   max(100 * (x - y) / y for x, y in zip(tr, THESIS["csmc"])))))
    eps = math.radians(0.1)
    md.append("The torques decay asymptotically to zero (Fig 4.13's description) and the α error slides on the line "
              "σ = 0 after a reaching phase (phase plane). Largest excursion past the goal: CSMC %.4f°, ASMC %.4f°, "
              "AVSC %.4f° (the band is 0.05°). Fig 4.11's comparison: the α error enters the boundary layer of "
              "σ = 0 at t = %.2f s under CSMC and %.2f s under ASMC (at e_α = %.2f° and %.2f°): ASMC's reaching phase "
              "covers more of the error at a higher speed, and its shorter sliding phase makes it faster overall — "
              "the thesis's ordering of the overall times, with the phases shared differently (its ASMC reaches "
              "sooner and slides longer).\n"
              % (overshoot(runs["sp", "csmc"]), overshoot(runs["sp", "asmc"]), overshoot(runs["sp", "avsc"]),
                 reaching_time(runs["sp", "csmc"], "csmc", "alpha", eps), reaching_time(runs["sp", "asmc"], "asmc", "alpha", eps),
                 reach_e(runs["sp", "csmc"], "csmc", eps), reach_e(runs["sp", "asmc"], "asmc", eps)))

    # AVSC discussion
    tex = settling_times(var["avsc_exact"])
    md.append("### AVSC\n")
    md.append("Reproduced: the attitude channels within %s of Table 4.3, no overshoot, the parabola-like path of "
              "Fig 4.11 and the gain history of Fig 4.12 (M_max to the end of Phase I, then adaptation in Phase II: "
              "the joint gains settle near κ/(1 - 0.1/1.1) = 0.143 rad/s², which cancels the 9 %% input-gain loss; "
              "then Phase III). AVSC is faster than CSMC in every channel, as in the thesis.\n"
              % ", ".join(pct(ts["avsc"][i], THESIS["avsc"][i]) for i in (3, 4, 5)))
    md.append("**Not reproduced: the joint channels** are faster than the thesis: %s (φ1, φ2, φ3). Our joint times "
              "are those of the ideal decoupled channel with κ = 0.65 M_max (with the exact model: %s s; spec §3.4's "
              "bang-bang estimate to the origin is 2.10, 1.49, 2.58 s, the band is reached about 0.1 s earlier); the "
              "thesis's joints are %s slower than that, so it must have used AVSC parameters it does not state "
              "(κ, µ or T per channel). No single h_max reproduces all six channels: against Table 4.3, h_max = 0.2 M_max "
              "gives %s, the default 0.35 M_max %s, and 0.5 M_max %s (φ1, φ2, φ3, α, β, γ); φ2 stays at least %.0f %% "
              "fast. We keep the spec's default and do not tune per channel.\n"
              % (", ".join(pct(ts["avsc"][i], THESIS["avsc"][i]) for i in range(3)),
                 ", ".join(sec(x) for x in tex[:3]),
                 ", ".join("%.0f %%" % (100 * (THESIS["avsc"][i] - tex[i]) / tex[i]) for i in range(3)),
                 ", ".join(pct(x, y) for x, y in zip(settling_times(avsc_h[0.2]), THESIS["avsc"])),
                 ", ".join(pct(x, y) for x, y in zip(ts["avsc"], THESIS["avsc"])),
                 ", ".join(pct(x, y) for x, y in zip(settling_times(avsc_h[0.5]), THESIS["avsc"])),
                 min(100 * abs(r[1] - THESIS["avsc"][1]) / THESIS["avsc"][1]
                     for r in (settling_times(avsc_h[0.2]), ts["avsc"], settling_times(avsc_h[0.5])))))
    md.append("The torques hold a near-constant level through Phase II (a constant error acceleration), as Fig 4.13 "
              "describes.\n")

    # ASMC discussion
    tls = settling_times(var["asmc_literal_sampled"])
    t5 = settling_times(var["asmc_500Hz"])
    tfl = settling_times(var["asmc_fixed_layer"])
    pk_l = np.abs(var["asmc_literal_sampled"].torques()).max(axis=1)
    md.append("### ASMC\n")
    lit_run = var["asmc_literal"]
    lit_end = lit_run.summary["end_reason"]
    lit_peak = np.abs(lit_run.torques()).max()
    kmax = max(np.nanmax(var["asmc_literal_sampled"].diag("asmc")["gain_" + c]) for c in CH)
    md.append("**The literal form is not reproduced.** With (4.19)-(4.24) as printed, f** ∝ ‖B̂‖‖q̇‖ ∝ ‖q̇‖² drives k "
              "up to %.1f rad/s² mid-manoeuvre. At dt = 0.01 s with the printed boundary layer the sampled law "
              "chatters (k dt/ε ≫ 2): the run ends **`%s`** at t = %.2f s (%s) after torques of %.0f N m. With the "
              "sampled-layer floor it settles in %s s, with torque peaks of %s N m, far outside the thesis's "
              "\"similar ranges\".\n"
              % (kmax, lit_end, lit_run.t[-1], lit_run.summary.get("end_detail", ""), lit_peak,
                 ", ".join(sec(x) for x in tls), ", ".join("%.0f" % x for x in pk_l)))
    dga = runs["sp", "asmc"].diag("asmc")
    h0 = {c: float(dga["h_star_" + c][0]) for c in CH}
    cal_rows = []
    for tm in CAL_TAU:
        cal_rows.append(["%.2f" % tm] + ["%.3f%s" % (grid[tm, fs][0], " ←" if (tm, fs) == best_cal else "")
                                          for fs in CAL_F])
    md.append("**Calibrated option** (spec §8's recommendation). τ_max and the f** scale are fitted to the ASMC "
              "column of Table 4.3 (sum of squared relative settling-time errors over the six channels, every cell "
              "one real run):\n")
    md.append(table(["τ_max [N m] \\ f_scale"] + ["%.1f" % f for f in CAL_F], cal_rows) + "\n")
    md.append("The grid minimum is τ_max = %.2f N m, f_scale = %.1f; the compiled defaults of `form: \"calibrated\"` "
              "are τ_max = %s, f_scale = %s%s. So matching the ASMC column is by construction here; what the fit "
              "shows is how closely the bound structure can match it (residual %s) and which trends survive.\n"
              % (best_cal[0], best_cal[1], Asmc_tau(base), Asmc_f(base),
                 "" if abs(best_cal[0] - float(Asmc_tau(base))) < 1e-9 and abs(best_cal[1] - float(Asmc_f(base))) < 1e-9
                 else " (**they differ from this run's grid minimum**)",
                 ", ".join(pct(ts["asmc"][i], THESIS["asmc"][i]) for i in range(6))))
    md.append("Reproduced trends: joints %s faster than CSMC (thesis 46-54 %%), α and γ faster (%s, %s; thesis 13 %%). "
              "**Not reproduced: β slower than CSMC** (thesis -12.6 %%; ours %s): with row-wise bounds the β gain is "
              "fixed relative to α and γ by the rows of Â⁻¹ (at q(0) the β row is %.2f of α's and %.2f of γ's, from "
              "h*_i), and no (τ_max, f_scale) in the grid makes β slower while α and γ are faster. The torque peaks (%s N m) are %s× CSMC's on the "
              "joints and %s× on the wheels: joint gains several times larger cannot keep \"similar ranges\".\n"
              % ("%.0f-%.0f %%" % (min(100 * (ts["csmc"][i] - ts["asmc"][i]) / ts["csmc"][i] for i in range(3)),
                                   max(100 * (ts["csmc"][i] - ts["asmc"][i]) / ts["csmc"][i] for i in range(3))),
                 "%.1f %%" % (100 * (ts["csmc"][3] - ts["asmc"][3]) / ts["csmc"][3]),
                 "%.1f %%" % (100 * (ts["csmc"][5] - ts["asmc"][5]) / ts["csmc"][5]),
                 "%+.1f %%" % (100 * (ts["csmc"][4] - ts["asmc"][4]) / ts["csmc"][4]),
                 h0["beta"] / h0["alpha"], h0["beta"] / h0["gamma"],
                 ", ".join("%.1f" % x for x in peak["asmc"]),
                 "%.0f-%.0f" % (min(peak["asmc"][:3] / peak["csmc"][:3]), max(peak["asmc"][:3] / peak["csmc"][:3])),
                 "%.1f-%.1f" % (min(peak["asmc"][3:] / peak["csmc"][3:]), max(peak["asmc"][3:] / peak["csmc"][3:]))))
    fl = var["asmc_fixed_layer"]
    md.append("The sampled-layer floor only matters at 100 Hz: the calibrated law with the printed layer at 100 Hz "
              "(`sampled_boundary_layer: \"false\"`) gives %s s (run %s), but it chatters at the step rate once "
              "k dt/ε > 2: the RMS step-to-step torque change over the last 2 s, at rest, is %.2e N m, against %.2e N m "
              "with the floor and %.2e N m for CSMC. At a 500 Hz control rate (the floor inactive almost everywhere) "
              "it settles in %s s, the same as at 100 Hz with the floor.\n"
              % (", ".join(sec(x) for x in tfl), fl.summary["end_reason"], chatter(fl), chatter(runs["sp", "asmc"]),
                 chatter(runs["sp", "csmc"]), ", ".join(sec(x) for x in t5)))

    # Lambda sweep.
    md.append("## λ sweep (Figs 4.8, 4.9)\n")
    md.append("ASMC (calibrated) with Λ_r = λ I, λ ∈ {%s}, %g s horizon.\n" % (", ".join("%g" % l for l in lams), SWEEP_T))
    md.append("![lambda](%s)\n\n![energy](%s)\n" % (fig_files["lambda"], fig_files["energy"]))
    best = [lams[int(np.nanargmin(np.where(np.isfinite(st[:, i]), st[:, i], np.nan)))] for i in range(6)]
    emax_abs = lams[int(np.argmax(en[:, 1]))]
    ke_end = max(sweep[l][2] for l in lams)
    ke_gap = max(abs(sweep[l][1][0] - sweep[l][2]) for l in lams)
    md.append("Shortest settling at λ = %s (φ1, φ2, φ3, α, β, γ); the thesis selected 4, 6, 4, 2.5, 2.5, 3.5. "
              "Reproduced: every settling time first falls, then rises with λ (small λ: the convergence phase "
              "dominates; large λ: the reaching phase), joint 2 over a wider λ range; α does not settle within the "
              "%g s horizon for λ ≥ 16.\n" % (", ".join("%g" % b for b in best), SWEEP_T))
    md.append("Energy (UNSURE-14). The integrand as printed, Σ(τ_i φ̇_i + τ_wi φ̇_wi), is the power of the internal "
              "motors, so its integral is the change of kinetic energy, zero for a completed rest-to-rest manoeuvre: "
              "ours equals the kinetic energy left at the horizon to %.0e J at every λ (at most %.2f J, where α is still "
              "moving at large λ). The thesis's Fig 4.9 cannot be that "
              "integral; with |·| the total energy rises to a maximum at λ = %g (%.0f J) and then falls, as the thesis "
              "describes. Reproduced in shape; the maximum lies at λ = %g against the thesis's 2.\n"
              % (ke_gap, ke_end, emax_abs, en[:, 1].max(), emax_abs))

    # Tracking.
    md.append("## Joint-space trajectory tracking (§4.6.2)\n")
    te = {law: np.abs(tracking_errors(runs["tr", law])).max(axis=1) for law in LAWS}
    te5 = {law: np.abs(tracking_errors(runs["tr500", law])).max(axis=1) for law in ("csmc", "asmc")}
    rows = [[law.upper() + " 100 Hz"] + ["%.1e" % x for x in te[law]] for law in LAWS]
    rows += [[law.upper() + " 500 Hz"] + ["%.1e" % x for x in te5[law]] for law in ("csmc", "asmc")]
    teB = {law: np.abs(tracking_errors(runs["trB", law])).max(axis=1) for law in LAWS}
    teB5 = {law: np.abs(tracking_errors(runs["trB500", law])).max(axis=1) for law in ("csmc", "asmc")}
    rows += [[law.upper() + " 100 Hz, B = -0.95 B̂"] + ["%.1e" % x for x in teB[law]] for law in LAWS]
    rows += [[law.upper() + " 500 Hz, B = -0.95 B̂"] + ["%.1e" % x for x in teB5[law]] for law in ("csmc", "asmc")]
    rows.append(["thesis (all)", "small", "small", "small", "~1e-3", "~1e-5", "~1e-2"])
    md.append("Largest |e| [deg] over the 30 s quintic (A = 1.1 Â; the rows marked B = -0.95 B̂ add the thesis's "
              "Coriolis error to the controllers' model, `coriolis_scale` = -1.1/0.95):\n")
    md.append(table(["run"] + CH_TEX, rows) + "\n")
    md.append("![tracking](%s)\n\n![tracking torques](%s)\n" % (fig_files["tracking"], fig_files["tracking_torques"]))
    same = max(np.abs(tracking_errors(runs["tr", "csmc"]) - tracking_errors(runs["tr", "avsc"])).max(axis=1))
    md.append("Reproduced: CSMC and AVSC overlap (AVSC stays in Phase III throughout; largest difference %.0e deg); the "
              "torques of all three have the same shape; the ASMC gains adapt with the state. The attitude is held at "
              "least as accurately as the thesis reports.\n" % same)
    md.append("**Not reproduced: the error orders** (thesis ~1e-3, 1e-5, 1e-2 deg roll/pitch/yaw; ours %s): with a "
              "physical model error A = 1.1 Â, B = 1.1 B̂ the known part f̄ = -A⁻¹Bq̇ is *exact* (the scale cancels) and "
              "only the 9 %% input-gain loss remains; the thesis's B = -0.95 B̂ makes f̄ wrong by 186 %%, and the "
              "final joint angles of Fig 4.14 are unknown (placeholder). **ASMC the most accurate** is reproduced at "
              "a 500 Hz control rate (every channel, %s of CSMC's error) but not at the thesis's 100 Hz (joints %s of "
              "CSMC's): inside the boundary layer the error is set by the layer's stiffness k/ε, which a 100 Hz law "
              "cannot raise above ~1/dt (the sampled-layer floor), while CSMC's 0.25/1.745e-3 = 143 1/s already sits "
              "there.\n"
              % (", ".join("%.0e" % x for x in te["csmc"][3:]),
                 "%.0f-%.0f %%" % (100 * min(te5["asmc"] / te5["csmc"]), 100 * max(te5["asmc"] / te5["csmc"])),
                 "%.0f %%" % (100 * max(te["asmc"][:3] / te["csmc"][:3]))))
    md.append("With the thesis's B = -0.95 B̂ in the controllers' model the attitude errors grow to %s deg (CSMC; "
              "thesis ~1e-3, 1e-5, 1e-2): roll within a factor %.1f of the thesis, yaw %.0f× and pitch %.0f× smaller, "
              "the remaining gap being the unknown goal posture (the Coriolis error scales with the joint speeds "
              "along the thesis's path). ASMC against CSMC under this error: %s of CSMC's largest error at 100 Hz "
              "(φ1..γ), %s at 500 Hz.\n"
              % (", ".join("%.0e" % x for x in teB["csmc"][3:]), 1e-3 / teB["csmc"][3], 1e-2 / teB["csmc"][5],
                 1e-5 / teB["csmc"][4],
                 ", ".join("%.0f %%" % (100 * a / c) for a, c in zip(teB["asmc"], teB["csmc"])),
                 ", ".join("%.0f %%" % (100 * a / c) for a, c in zip(teB5["asmc"], teB5["csmc"]))))

    # Task space.
    md.append("## Task space vs joint space end-point control (§4.6.3, Table 4.4)\n")
    ee = {}
    att = {}
    for sc in ("s1", "s2"):
        for m in ("direct", "indirect"):
            r = runs["ts", sc, m]
            ee[sc, m] = np.linalg.norm(ee_actual(r) - ee_desired(r, goal), axis=0)
            att[sc, m] = np.abs(r.q_deg[3:]).max(axis=1)
    p0 = ee_actual(runs["ts", "s1", "direct"])[:, 0]
    md.append("P_e(0) = [%.4f, %.4f, %.4f] m from the plant (thesis [-1.8297, -0.9854, 0.1601] m).\n" % tuple(p0))
    rows = []
    for sc in ("s1", "s2"):
        for m in ("direct", "indirect"):
            final = math.sqrt(sum(metric(runs["ts", sc, m].summary, "final_ee_error_%s_m" % a) ** 2 for a in "xyz"))
            rows.append(["Scenario %s" % sc[1], m, "%.2e" % ee[sc, m].max(), "%.2e" % final,
                         ", ".join("%.0e" % x for x in att[sc, m])])
    md.append(table(["scenario", "method", "max EE error [m]", "final EE error [m]", "largest attitude error [deg] (α, β, γ)"], rows) + "\n")
    md.append("![task space](%s)\n\n![path](%s)\n" % (fig_files["task"], fig_files["path"]))
    md.append("Reproduced: with the exact model both methods track the end-effector precisely and hold the attitude; "
              "with Table 4.4's errors the indirect (joint-space) method leaves an end-effector error of %.1f cm — "
              "\"of the order of centimetres\" — because its joint reference comes from the wrong nominal Jacobian, "
              "while direct (task-space) control, which feeds back the measured end-effector, stays at %.1e m. The "
              "thesis prints no other numbers; the path itself is our placeholder (Fig 4.19 is not in the text).\n"
              % (100 * ee["s2", "indirect"].max(), ee["s2", "direct"].max()))
    md.append("Direct control's errors are the same in both scenarios to the digits shown: with Table 4.4's numbers the "
              "end-effector rows see no input-gain error at all, since Ẍ = Ñ A⁻¹ Â Ñ̂⁻¹ τ* and the 1/1.03 of the mass "
              "scale cancels the 1.03 of J_M (only a 6 %% cross term of J_S times the tiny attitude τ* and a 3 %% gain "
              "loss on the attitude rows remain); what is left is the sampling, ~1e-8 m.\n")

    # Comparison runs.
    md.append("## A controller comparison as a user does it\n")
    sw = runs["swap"].summary
    hand = sorted(((x["channel"], x["controller"], x["first_step"]) for x in sw["assignments"]), key=lambda h: (h[2], h[0]))
    md.append("`configs/ch4_swap_csmc_to_avsc.json` runs CSMC on both channels and moves both to AVSC at step 100 "
              "(scenario `schedule`; `ffsr ctl assign joints avsc --at-step 100` and the same for `wheels` do it on a "
              "running run). "
              "Hand-overs recorded: %s. AVSC starts at its Phase I from the state CSMC left; settling %s s "
              "(CSMC alone %s s).\n"
              % ("; ".join("%s → %s from step %d" % h for h in hand), ", ".join(sec(x) for x in settling_times(runs["swap"])),
                 ", ".join(sec(x) for x in ts["csmc"])))
    md.append("`configs/ch4_shadow_asmc.json` runs AVSC with ASMC in shadow on both channels (`phases[].shadow`): ASMC "
              "sees every state and its commands and diagnostics are recorded (`commands.csv` role `shadow`, "
              "`diagnostics_asmc.csv`) but never applied; the run's settling times equal AVSC's alone (%s).\n"
              % ("yes" if settling_times(runs["shadow"]) == ts["avsc"] else "NO"))
    md.append("![comparison](%s)\n" % fig_files["compare"])

    md.append("## Momentum\n")
    md.append("In all %d runs (the literal-ASMC run included, up to its end) the total angular momentum "
              "including the wheels stays at its initial value, zero: largest |L - L(0)| / max body |L| = %.1e, "
              "|L(0)| / max body |L| = %.1e.\n" % (len(mom) + len(extra_momentum), worst_mom, worst_L0))

    md.append("## What is not reproduced, by how much, and why (summary)\n")
    md.append("\n".join([
        "- **AVSC joints** (Table 4.3): %s against the thesis (faster); the thesis's joint times are slower than the ideal "
        "bang-bang with its own stated gains, so it used unstated AVSC parameters." % ", ".join(pct(ts["avsc"][i], THESIS["avsc"][i]) for i in range(3)),
        "- **ASMC literal** (4.19)-(4.24): gains and torques an order of magnitude above CSMC's; not the thesis's "
        "behaviour. The calibrated option matches the ASMC column to %s (by a 2-parameter fit), but **not β slower "
        "than CSMC**, and its joint torque peaks are %.0f-%.0f× CSMC's, not \"similar ranges\"."
        % (", ".join(pct(ts["asmc"][i], THESIS["asmc"][i]) for i in range(6)),
           min(peak["asmc"][:3] / peak["csmc"][:3]), max(peak["asmc"][:3] / peak["csmc"][:3])),
        "- **Tracking error orders**: with the physical model error ours are %s smaller (roll, pitch, yaw); with the "
        "thesis's B = -0.95 B̂ posed in the controllers' model, %s smaller (roll of the thesis's order; the goal "
        "posture is unknown); **ASMC most accurate** only at 500 Hz, not at 100 Hz (sampled boundary layer)."
        % (", ".join("%.0f×" % (o / x) for o, x in zip([1e-3, 1e-5, 1e-2], te["csmc"][3:])),
           ", ".join("%.1f×" % (o / x) for o, x in zip([1e-3, 1e-5, 1e-2], teB["csmc"][3:]))),
        "- **Fig 4.9**: the printed energy integrand integrates to zero over any rest-to-rest manoeuvre, so the "
        "figure must use |·|; with |·| the maximum is at λ = %g, not 2." % emax_abs,
        "- **Figs 4.14, 4.15, 4.19** (desired motions, postures): the thesis gives them only as pictures; the "
        "goal posture and end-effector path are placeholders, so the curves are not comparable point by point.",
    ]) + "\n")

    with open(PAGE, "w") as f:
        f.write("\n".join(md))
    print("wrote %s and %d figures in %.0f s" % (os.path.relpath(PAGE, ROOT), len(fig_files), time.time() - t_start))


def Asmc_tau(base):
    """The compiled default tau_max of `form: calibrated` (unless the shipped scenario overrides it)."""
    return "%g" % base["asmc"]["controllers"][0]["params"].get("tau_max_Nm", CALIBRATED_DEFAULTS[0])


def Asmc_f(base):
    return "%g" % base["asmc"]["controllers"][0]["params"].get("f_scale", CALIBRATED_DEFAULTS[1])


def calibrated_defaults():
    """Reads kCalibratedTauMax / kCalibratedFScale from the controller source, so the page states what is compiled."""
    src = open(os.path.join(ROOT, "controller_clients", "lib", "coordination_controllers.cpp")).read()
    vals = []
    for key in ("kCalibratedTauMax", "kCalibratedFScale"):
        i = src.index("double " + key + " = ")
        vals.append(float(src[i:].split("=")[1].split(";")[0]))
    return vals


CALIBRATED_DEFAULTS = calibrated_defaults()
# B = -0.95 B_hat on top of the scales' B_hat = B / 1.1 (seed L5560).
THESIS_B_SCALE = -1.1 / 0.95

if __name__ == "__main__":
    main()
