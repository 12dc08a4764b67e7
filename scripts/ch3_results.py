#!/usr/bin/env python3
"""Chapter 3 results: runs the five Chapter 3 scenarios (a)-(e) afresh over the real multi-process
runtime (`BIN/ffsr run ... --quiet --no-plot`: orchestrator, plant and one process per controller
over Cyclone DDS), each again `--in-process` (the two state logs must be bit-identical), and (b) in
the thesis's one-body form; writes docs/results-chapter3.md with the figures in docs/results/ch3/.
Nothing here is copied from an earlier run. Raw results: results/ch3/ (not committed).

Usage: scripts/ch3_results.py [BIN_DIR] [--reuse]   (default build/bin; 11 runs of 4000 s)
  --reuse  reads finished result folders instead of running them again (for editing the page only;
           the page then says so).
Needs numpy and matplotlib (see scripts/results_common.py).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time

from results_common import ROOT, config, np, plt, read_columns, save_figure

RESULTS = os.path.join(ROOT, "results", "ch3")
PAGE = os.path.join(ROOT, "docs", "results-chapter3.md")

# name, scenario file, label
RUNS = [
    ("a", "ch3_a_smc.json", "(a) SMC"),
    ("b", "ch3_b_cimsmc.json", "(b) CIMSMC"),
    ("c", "ch3_c_tvimsmc.json", "(c) TVIMSMC"),
    ("d", "ch3_d_sqc2s_small.json", "(d) SQC2S, small delta_bar"),
    ("e", "ch3_e_sqc2s_large.json", "(e) SQC2S, large delta_bar"),
]
THESIS_FORM = ("b_tf", "ch3_b_cimsmc_thesis_form.json", "(b) CIMSMC, thesis form (one body, J(t))")
TABLE_3_1 = {"J_xx": 28168.0, "J_yy": 54665.0, "J_zz": 48620.0, "J_xy": 0.0, "J_xz": -12477.0, "J_yz": 0.0}
J_NAMES = ["J_xx", "J_yy", "J_zz", "J_xy", "J_xz", "J_yz"]
BAND_DEG = 0.1
T_DEPLOY = 4000.0
KAPPA = 0.1  # TwistingParams::surplus_fraction


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------

def ffsr_run(bin_dir, scenario, out, tag, in_process=False, reuse=False):
    """One `ffsr run`; returns (summary, wall time in s as measured here)."""
    if reuse and os.path.exists(os.path.join(out, "summary.json")):
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        if s.get("end_reason") == "completed":
            return s, float(s.get("wall_time_s", float("nan")))
    env = dict(os.environ)
    env.setdefault("CYCLONEDDS_URI", "file://" + os.path.join(ROOT, "configs", "dds", "localhost.xml"))
    rid = "%s_%s_%d" % ("ch3r", "".join(ch if ch.isalnum() else "_" for ch in tag), os.getpid())
    cmd = [os.path.join(bin_dir, "ffsr"), "run", scenario, "--out", out, "--run-id", rid, "--quiet", "--no-plot"]
    if in_process:
        cmd.append("--in-process")
    t0 = time.time()
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.time() - t0
    if p.returncode != 0:
        raise RuntimeError("%s failed (%d):\n%s" % (" ".join(cmd), p.returncode, p.stdout))
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    if summary.get("end_reason") != "completed":
        raise RuntimeError("%s: end_reason %s" % (out, summary.get("end_reason")))
    return summary, wall


def find_key(obj, key):
    """The first value of `key` anywhere in a JSON document, or None."""
    if isinstance(obj, dict):
        if key in obj:
            return obj[key]
        obj = list(obj.values())
    if isinstance(obj, list):
        for v in obj:
            r = find_key(v, key)
            if r is not None:
                return r
    return None


class Run:
    """One finished multi-process run (state.csv, diagnostics) with its in-process twin's summary."""

    def __init__(self, name, label, scenario_file, out, summary, wall, summary_ip=None, wall_ip=None):
        self.name, self.label, self.file, self.out = name, label, scenario_file, out
        self.summary, self.wall, self.summary_ip, self.wall_ip = summary, wall, summary_ip, wall_ip
        if isinstance(scenario_file, dict):  # a variant written under results/ch3/scenarios/
            self.scenario, self.file = scenario_file, "results/ch3/scenarios/%s.json" % name
        else:
            self.scenario = config(scenario_file)
        self.s = read_columns(os.path.join(out, "state.csv"))
        self.d = {}
        for f in os.listdir(out):
            if f.startswith("diagnostics_") and f.endswith(".csv"):
                self.d[f[len("diagnostics_"):-4]] = read_columns(os.path.join(out, f))
        self.t = self.s["t"]
        self.n_wheels = len([c for c in self.s if c.startswith("wheel_speed_") and not c.startswith("wheel_speed_saturated")])
        jw = find_key(self.scenario, "spin_inertia_kgm2")
        self.J_w = float(jw) if jw is not None else 0.1
        self.m = metrics(self)


# ---------------------------------------------------------------------------------------------
# Figures of merit (the definitions of the reference simulation, tests/unit/deploying_reference_sim.hpp)
# ---------------------------------------------------------------------------------------------

def euler_deg(run):
    return [np.degrees(run.s[c]) for c in ("roll_error", "pitch_error", "yaw_error")]


def settling_time(t, errs, band):
    """The first time after which every |error| < band and stays (inf if never)."""
    worst = np.max(np.abs(np.vstack(errs)), axis=0)
    outside = np.where(worst >= band)[0]
    if len(outside) == 0:
        return t[0]
    k = outside[-1] + 1
    return t[k] if k < len(t) else float("inf")


def wheels(run, prefix):
    return np.vstack([run.s["%s%d" % (prefix, i + 1)] for i in range(run.n_wheels)])


def chatter(t, cmd, t0, t1):
    """Sign changes per wheel per second and total variation per wheel per second (N m/s) of the
    commanded torques over samples with t0 <= t <= t1 (pairs whose later sample is in the window)."""
    k = np.where((t >= t0) & (t <= t1))[0]
    k = k[k >= 1]
    if len(k) == 0:
        return float("nan"), float("nan")
    span = t[k[-1]] - t[k[0] - 1]
    a, b = cmd[:, k - 1], cmd[:, k]
    changes = np.sum(a * b < 0)
    tv = np.sum(np.abs(b - a))
    n = cmd.shape[0]
    return changes / (n * span), tv / (n * span)


def at_time(t, x, when):
    return x[..., int(np.argmin(np.abs(t - when)))]


def metrics(run):
    t = run.t
    T = t[-1]
    e = euler_deg(run)
    emax = np.max(np.abs(np.vstack(e)), axis=0)
    E = wheels(run, "wheel_energy_")
    cmd = wheels(run, "wheel_torque_cmd_")
    H = run.J_w * wheels(run, "wheel_speed_")
    M = np.vstack([run.s["dipole_" + a] for a in "xyz"])
    vsat = wheels(run, "wheel_voltage_saturated_")
    w = np.vstack([run.s["omega_ob_" + a] for a in "xyz"])
    late = t >= 500
    m = {
        "T": T,
        "settle": settling_time(t, e, BAND_DEG),
        "err_after_500": np.max(emax[late]),
        "err_last_500": np.max(emax[t >= T - 500]),
        "err_600": at_time(t, emax, 600.0),
        "w_last_500": np.max(np.abs(w[:, t >= T - 500])),
        "E_end": E[:, -1].copy(),
        "E_600": at_time(t, E, 600.0).copy(),
        "H_max": np.max(np.abs(H)),
        "H_max_500": np.max(np.abs(H[:, late])),
        "H_end": np.max(np.abs(H[:, -1])),
        "M_max": np.max(np.abs(M)),
        "M_max_500": np.max(np.abs(M[:, late])),
        "vsat_frac": float(np.mean(np.any(vsat > 0.5, axis=0))),
        "speed_max": np.max(np.abs(wheels(run, "wheel_speed_"))),
        "cmd_max": np.max(np.abs(cmd)),
    }
    m["E_tot"] = float(np.sum(m["E_end"]))
    m["E_tot_600"] = float(np.sum(m["E_600"]))
    m["sc_half"], m["tv_half"] = chatter(t, cmd, T / 2, T)
    m["sc_600"], m["tv_600"] = chatter(t, cmd, 0.0, 600.0)
    m["sc_all"], m["tv_all"] = chatter(t, cmd, 0.0, T)
    return m


def tvimsmc_estimate(run):
    """TVIMSMC's J_hat(t) = J(t) + kappa sin(pi t/T_d) dJ_ext, dJ_ext the signed extreme deviation of
    each entry from J(0) over the deployment (TwistingParams), from the plant's exact J."""
    t = run.t
    out = {}
    for c in J_NAMES:
        J = run.s[c]
        dev = J - J[0]
        ext = dev[int(np.argmax(np.abs(dev)))]
        tau = np.clip(t / T_DEPLOY, 0, 1)
        out[c] = J + KAPPA * np.sin(math.pi * tau) * ext
    return out


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------

def save(fig, name):
    return save_figure(fig, "ch3", name, tight=True)


def fig_inertia(b, c):
    est = tvimsmc_estimate(c)
    fig, axs = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True)
    for ax, comp in zip(axs.flat, J_NAMES):
        ax.plot(b.t, b.s[comp], "C0", lw=1.5, label="plant's exact J (multibody, about the CM)")
        ax.plot(c.t, est[comp], "C1", lw=1.0, label="TVIMSMC's J_hat(t) = J + 0.1 sin(pi t/4000) dJ_ext")
        ax.axhline(TABLE_3_1[comp], color="k", ls="--", lw=1, label="Table 3.1 constant J_hat (SMC, CIMSMC, SQC2S)")
        ax.set_title(comp.replace("J_", "J").replace("J", "J_", 1) + " (kg m²)", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axs[1]:
        ax.set_xlabel("t (s)")
    axs[0, 0].legend(fontsize=6.5, loc="lower right")
    fig.suptitle("Fig 3.8: inertia components during the deployment (from run (b) and (c))", fontsize=10)
    return save(fig, "fig3_8_inertia.png")


def fig_momentum(b, tf):
    fig, axs = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for col, run in enumerate((b, tf)):
        H = run.J_w * wheels(run, "wheel_speed_")
        for i in range(run.n_wheels):
            axs[0, col].plot(run.t, H[i], lw=1, label="H_%d" % (i + 1))
        for j, a in enumerate("xyz"):
            axs[1, col].plot(run.t, run.s["dipole_" + a], lw=1, color="C%d" % (j + 4), label="M_" + a)
        axs[0, col].axhline(30, color="k", ls="--", lw=0.8)
        axs[0, col].axhline(-30, color="k", ls="--", lw=0.8)
        axs[1, col].axhline(400, color="k", ls="--", lw=0.8)
        axs[1, col].axhline(-400, color="k", ls="--", lw=0.8)
        axs[0, col].set_title(run.label, fontsize=9)
        axs[0, col].set_ylabel("wheel momentum H_i (N m s)")
        axs[1, col].set_ylabel("dipole M (A m²)")
        axs[1, col].set_xlabel("t (s)")
        for ax in axs[:, col]:
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("Fig 3.11: wheel momenta and magnetorquer dipole, CIMSMC (dashed: the thesis's 30 N m s and 400 A m²)",
                 fontsize=10)
    return save(fig, "fig3_11_momentum_dipole.png")


def fig_per_run(runs, name, title, ylabel, series, zoom=None):
    """One row per run; `series(run)` gives [(label, x)]; `zoom` = (t0, t1) adds a right column."""
    ncol = 2 if zoom else 1
    fig, axs = plt.subplots(len(runs), ncol, figsize=(11 if zoom else 8, 2.1 * len(runs)), squeeze=False,
                            gridspec_kw=dict(width_ratios=[2, 1]) if zoom else None)
    for r, run in enumerate(runs):
        for lab, x in series(run):
            axs[r, 0].plot(run.t, x, lw=0.8, label=lab)
            if zoom:
                k = (run.t >= zoom[0]) & (run.t <= zoom[1])
                axs[r, 1].plot(run.t[k], x[k], lw=0.8, marker=".", ms=2)
        axs[r, 0].set_ylabel(ylabel, fontsize=8)
        axs[r, 0].set_title(run.label, fontsize=9, loc="left")
        for ax in axs[r]:
            ax.grid(alpha=0.3)
        if zoom:
            axs[r, 1].set_title("zoom %g-%g s" % zoom, fontsize=8)
    axs[0, 0].legend(fontsize=7, loc="upper right", ncol=4)
    for ax in axs[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title, fontsize=10)
    return save(fig, name)


def fig_euler_zoom(runs):
    """Fig 3.12: Euler errors, full run and the first 800 s with the 0.1 deg band."""
    fig, axs = plt.subplots(len(runs), 2, figsize=(11, 2.1 * len(runs)), squeeze=False, gridspec_kw=dict(width_ratios=[2, 1]))
    for r, run in enumerate(runs):
        for lab, x in zip(("roll", "pitch", "yaw"), euler_deg(run)):
            axs[r, 0].plot(run.t, x, lw=0.8, label=lab)
            k = run.t <= 800
            axs[r, 1].plot(run.t[k], x[k], lw=0.8)
        axs[r, 1].set_ylim(-0.5, 0.5)
        for ax, right in zip(axs[r], (run.t[-1], 800)):
            ax.axhline(BAND_DEG, color="k", ls=":", lw=0.7)
            ax.axhline(-BAND_DEG, color="k", ls=":", lw=0.7)
            ax.grid(alpha=0.3)
            if np.isfinite(run.m["settle"]) and run.m["settle"] <= right:
                ax.axvline(run.m["settle"], color="0.5", ls="--", lw=0.8)
        axs[r, 1].set_xlim(0, 800)
        axs[r, 0].set_ylabel("error (deg)", fontsize=8)
        axs[r, 0].set_title("%s: settles at %s" % (run.label, fmt_t(run.m["settle"])), fontsize=9, loc="left")
        axs[r, 1].set_title("0-800 s, +-0.5 deg (dotted: 0.1 deg)", fontsize=8)
    axs[0, 0].legend(fontsize=7, loc="upper right", ncol=3)
    for ax in axs[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Fig 3.12: attitude errors (3-2-1 Euler angles of the body w.r.t. the orbit frame); dashed: settling",
                 fontsize=10)
    return save(fig, "fig3_12_euler_errors.png")


# ---------------------------------------------------------------------------------------------
# Page
# ---------------------------------------------------------------------------------------------

def fmt_t(x):
    return "never" if not np.isfinite(x) else "%.1f s" % x


def kj(x):
    return "%.1f kJ" % (x / 1e3)


def ratio(a, b):
    return a / b if b else float("inf")


def verdict(ok, yes="reproduced", no="not reproduced"):
    return "**%s**" % (yes if ok else no)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bin", nargs="?", default=os.path.join(ROOT, "build", "bin"))
    ap.add_argument("--reuse", action="store_true")
    args = ap.parse_args()
    bin_dir = os.path.abspath(args.bin)
    os.makedirs(RESULTS, exist_ok=True)
    print("Chapter 3 runs (fresh, %s):" % bin_dir, flush=True)
    t_all = time.time()
    runs = {}
    for name, f, label in RUNS + [THESIS_FORM]:
        scen = os.path.join(ROOT, "configs", f)
        out = os.path.join(RESULTS, name)
        s_mp, w_mp = ffsr_run(bin_dir, scen, out, name, reuse=args.reuse)
        s_ip, w_ip = ffsr_run(bin_dir, scen, out + "_inproc", name + "_ip", in_process=True, reuse=args.reuse)
        same = s_mp["state_log_sha256"] == s_ip["state_log_sha256"]
        print("  %-5s multi-process %6.1f s, in-process %6.1f s, %d steps, state logs %s (%s)"
              % (name, w_mp, w_ip, s_mp["steps"], "identical" if same else "DIFFER", s_mp["state_log_sha256"][:16]), flush=True)
        if not same:
            raise RuntimeError("%s: multi-process and in-process state logs differ: %s vs %s"
                               % (name, s_mp["state_log_sha256"], s_ip["state_log_sha256"]))
        runs[name] = Run(name, label, f, out, s_mp, w_mp, s_ip, w_ip)
    # R9: delta_f swept by 100x around (b)'s 0.01 N m/s, multi-process only
    for df in (0.001, 0.1):
        name = "b_delta_f_%g" % df
        v = config("ch3_b_cimsmc.json")
        att = next(ctl for ctl in v["controllers"] if ctl["id"] == "attitude")
        att.setdefault("params", {})["delta_f_Nm_s"] = [df] * 3
        os.makedirs(os.path.join(RESULTS, "scenarios"), exist_ok=True)
        path = os.path.join(RESULTS, "scenarios", name + ".json")
        with open(path, "w") as f:
            json.dump(v, f, indent=1)
        s_mp, w_mp = ffsr_run(bin_dir, path, os.path.join(RESULTS, name), name, reuse=args.reuse)
        print("  %-5s multi-process %6.1f s" % (name, w_mp), flush=True)
        runs[name] = Run(name, "(b), delta_f %g N m/s" % df, v, os.path.join(RESULTS, name), s_mp, w_mp)
    wall_all = time.time() - t_all
    kept = kept_sections()
    five = [runs[n] for n, _, _ in RUNS]
    a, b, c, d, e, tf = (runs[n] for n in ("a", "b", "c", "d", "e", "b_tf"))

    # ---------------- figures
    figs = {}
    figs["3.8"] = fig_inertia(b, c)
    figs["3.11"] = fig_momentum(b, tf)
    figs["3.12"] = fig_euler_zoom(five)
    figs["3.13"] = fig_per_run(five, "fig3_13_omega_ob.png", "Fig 3.13: omega_ob (rad/s), zoom 0-800 s on the right",
                               "omega_ob (rad/s)", lambda r: [("omega_ob_" + x, r.s["omega_ob_" + x]) for x in "xyz"],
                               zoom=(0, 800))
    zoom = (3000.0, 3010.0)
    # Fig 3.14: the actual torques over the run, and the commands over a 10 s window (chattering)
    fig, axs = plt.subplots(len(five), 2, figsize=(11, 2.1 * len(five)), squeeze=False, gridspec_kw=dict(width_ratios=[2, 1]))
    for r, run in enumerate(five):
        k = (run.t >= zoom[0]) & (run.t <= zoom[1])
        for i in range(run.n_wheels):
            axs[r, 0].plot(run.t, run.s["wheel_torque_%d" % (i + 1)], lw=0.6, label="wheel %d" % (i + 1))
            axs[r, 1].plot(run.t[k], run.s["wheel_torque_cmd_%d" % (i + 1)][k], lw=0.8, marker=".", ms=2)
        axs[r, 0].set_title("%s: %.2f sign changes /s per wheel (2nd half)" % (run.label, run.m["sc_half"]), fontsize=9, loc="left")
        axs[r, 0].set_ylabel("tau_wa (N m)", fontsize=8)
        axs[r, 1].set_title("commands tau_wc, %g-%g s" % zoom, fontsize=8)
        for ax in axs[r]:
            ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=7, loc="upper right", ncol=4)
    for ax in axs[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Fig 3.14: actual wheel torques (left) and the commanded torques over a 10 s window (right)", fontsize=10)
    figs["3.14"] = save(fig, "fig3_14_wheel_torques.png")
    figs["3.15"] = fig_per_run(five, "fig3_15_energy.png", "Fig 3.15: cumulative electrical energy per wheel, E_i = integral |V_i I_i| dt (kJ)",
                               "E_i (kJ)", lambda r: [("wheel %d" % (i + 1), r.s["wheel_energy_%d" % (i + 1)] / 1e3) for i in range(r.n_wheels)])

    # ---------------- numbers for the R table
    mb, ma, mc, md, me, mt = b.m, a.m, c.m, d.m, e.m, tf.m
    Jb = {cname: b.s[cname] for cname in J_NAMES}
    ext = {cname: (np.max(Jb[cname]) if TABLE_3_1[cname] >= 0 else np.min(Jb[cname])) for cname in J_NAMES}
    dev = {cname: 100 * (ext[cname] - TABLE_3_1[cname]) / TABLE_3_1[cname] for cname in ("J_xx", "J_yy", "J_zz", "J_xz")}
    off_diag = max(np.max(np.abs(Jb["J_xy"])), np.max(np.abs(Jb["J_yz"])))
    jxz_max = np.max(Jb["J_xz"])
    dJ = max(np.max(Jb[cname]) - np.min(Jb[cname]) for cname in J_NAMES)

    R = []
    r1h = mb["H_max"] <= 30
    r1m = mb["M_max"] <= 400
    R.append(("R1", "|H_i| <= 30 N m s and |M_i| <= 400 A m² (CIMSMC, K_M = 0.001)",
              "max |H_i|, max |M_i| of (b), whole run and t >= 500 s",
              "H: %.1f N m s (whole), %.1f (t >= 500 s); M: %.0f A m² (whole), %.0f (t >= 500 s). Thesis form: H %.1f / %.1f, M %.0f / %.0f"
              % (mb["H_max"], mb["H_max_500"], mb["M_max"], mb["M_max_500"], mt["H_max"], mt["H_max_500"], mt["M_max"], mt["M_max_500"]),
              "H: %s; M: %s%s" % (verdict(r1h), verdict(r1m), "" if r1m else
                                  " (the §4.5 geometry; spec §13.3 and Decisions §13.3 predicted it; no dipole limit is set)")))
    r2 = np.isfinite(ma["settle"]) and np.isfinite(mb["settle"])
    R.append(("R2", "SMC and CIMSMC reach steady state in the error and omega_ob", "(a), (b) settle (0.1 deg) before 4000 s; omega_ob over the last 500 s",
              "(a) %s, (b) %s; max |omega_ob| last 500 s: %.1e, %.1e rad/s; max error last 500 s %.4f, %.4f deg"
              % (fmt_t(ma["settle"]), fmt_t(mb["settle"]), ma["w_last_500"], mb["w_last_500"], ma["err_last_500"], mb["err_last_500"]),
              verdict(r2)))
    r3 = ma["sc_half"] > 2 * mb["sc_half"]
    R.append(("R3", "SMC's wheel torques chatter; CIMSMC's are continuous and smooth",
              "sign changes /s per wheel of tau_wc (2nd half) (a) > 2 x (b); total variation",
              "sign changes %.2f vs %.3f /s (x%.0f); TV %.3g vs %.3g N m/s (x%.0f)"
              % (ma["sc_half"], mb["sc_half"], ratio(ma["sc_half"], mb["sc_half"]), ma["tv_half"], mb["tv_half"], ratio(ma["tv_half"], mb["tv_half"])),
              verdict(r3) + "; (b)'s few crossings are its small sampled twisting ripple where its mean torque is near zero "
              "(the zoom of Fig 3.14)"))
    r4 = ma["E_tot"] > 2 * mb["E_tot"] and bool(np.all(ma["E_end"] > mb["E_end"]))
    R.append(("R4", "SMC consumes much more wheel energy", "E(a) > 2 E(b), and E_i(a) > E_i(b) for each wheel",
              "%s vs %s (x%.1f); per wheel (a) [%s] vs (b) [%s] kJ"
              % (kj(ma["E_tot"]), kj(mb["E_tot"]), ratio(ma["E_tot"], mb["E_tot"]),
                 ", ".join("%.1f" % (x / 1e3) for x in ma["E_end"]), ", ".join("%.1f" % (x / 1e3) for x in mb["E_end"])),
              verdict(r4)))
    ds = abs(mc["settle"] - mb["settle"]) / mb["settle"] if np.isfinite(mb["settle"]) and np.isfinite(mc["settle"]) else float("inf")
    de = abs(mc["E_tot"] - mb["E_tot"]) / mb["E_tot"]
    r5 = ds <= 0.1 and de <= 0.1
    R.append(("R5", "CIMSMC and TVIMSMC regulate alike, without a significant difference", "(b), (c) settling and energy within 10 %",
              "settling %s vs %s (%+.1f %%); energy %s vs %s (%+.1f %%)"
              % (fmt_t(mb["settle"]), fmt_t(mc["settle"]), 100 * (mc["settle"] - mb["settle"]) / mb["settle"] if np.isfinite(ds) else float("nan"),
                 kj(mb["E_tot"]), kj(mc["E_tot"]), 100 * (mc["E_tot"] - mb["E_tot"]) / mb["E_tot"]),
              verdict(r5)))
    R.append(("R6", "a constant inertia bound suffices despite a ~1e4 kg m² change", "design conclusion: R5 with the plant's J change",
              "largest component change %.0f kg m²; R5 %s" % (dJ, "holds" if r5 else "does not hold"),
              verdict(r5, "reproduced (as R5)", "not reproduced (R5 fails)")))
    r7 = np.isfinite(mb["settle"]) and md["settle"] > mb["settle"] and md["sc_half"] < 0.1 * max(ma["sc_half"], 1e-12)
    R.append(("R7", "SQC2S with smaller delta_bar: smooth torques, degraded state errors (slower)",
              "(d) settles after (b); (d) sign changes < 1/10 of (a)'s",
              "(d) %s vs (b) %s; sign changes %.3f /s (TV %.2g N m/s); max error t >= 500 s %.3f deg against (b)'s %.4f deg"
              % (fmt_t(md["settle"]), fmt_t(mb["settle"]), md["sc_half"], md["tv_half"], md["err_after_500"], mb["err_after_500"]),
              verdict(r7)))
    r8 = me["settle"] < md["settle"] and me["sc_half"] > 10 * max(md["sc_half"], 1e-3)
    R.append(("R8", "SQC2S with larger delta_bar: faster, smaller errors, torques not smooth", "(e) settles before (d); (e) sign changes > 10 x (d)",
              "(e) %s vs (d) %s; sign changes %.2f vs %.3f /s; max error t >= 500 s %.4f vs %.4f deg"
              % (fmt_t(me["settle"]), fmt_t(md["settle"]), me["sc_half"], md["sc_half"], me["err_after_500"], md["err_after_500"]),
              verdict(r8)))
    m9 = [runs["b_delta_f_%g" % df].m for df in (0.001, 0.1)]
    r9 = all(np.isfinite(x["settle"]) for x in m9) and abs(m9[0]["settle"] - m9[1]["settle"]) <= 0.1 * mb["settle"]
    R.append(("R9", "delta_f barely affects CIMSMC", "(b) at delta_f 0.001 and 0.1 N m/s (100x): settling within 10 % of (b)'s",
              "settling %s (0.001), %s (0.01, (b)), %s (0.1); energy %s, %s, %s"
              % (fmt_t(m9[0]["settle"]), fmt_t(mb["settle"]), fmt_t(m9[1]["settle"]), kj(m9[0]["E_tot"]), kj(mb["E_tot"]), kj(m9[1]["E_tot"])),
              verdict(r9)))
    r10 = np.isfinite(mb["settle"]) and mb["settle"] < md["settle"] and abs(md["E_tot"] - mb["E_tot"]) / mb["E_tot"] <= 0.25
    R.append(("R10", "CIMSMC responds faster than SQC2S (d) at comparable energy", "t_settle(b) < t_settle(d); E(d) within 25 % of E(b)",
              "%s vs %s; %s vs %s (%+.1f %%)" % (fmt_t(mb["settle"]), fmt_t(md["settle"]), kj(mb["E_tot"]), kj(md["E_tot"]),
                                               100 * (md["E_tot"] - mb["E_tot"]) / mb["E_tot"]),
              verdict(r10)))
    r11 = np.isfinite(mb["settle"]) and me["settle"] <= 1.1 * mb["settle"] and me["E_tot"] > mb["E_tot"] and me["sc_half"] > 2 * mb["sc_half"]
    R.append(("R11", "raising SQC2S's torques (e) to match CIMSMC's settling chatters and costs more energy",
              "t_settle(e) <= 1.1 t_settle(b); E(e) > E(b); (e) sign changes > 2 x (b)",
              "%s vs %s; %s vs %s; sign changes %.2f vs %.3f /s" % (fmt_t(me["settle"]), fmt_t(mb["settle"]), kj(me["E_tot"]), kj(mb["E_tot"]),
                                                                me["sc_half"], mb["sc_half"]),
              verdict(r11) + ("; (e) is not just comparable but faster than (b)" if me["settle"] < 0.9 * mb["settle"] else "")))
    r12 = r3 and r5 and r10
    R.append(("R12", "TASMC: no chattering, smooth torques, faster than SQC2S at comparable energy, copes with the J change under saturation",
              "R3 and R5 and R10", "R3 %s, R5 %s, R10 %s; voltage-saturated steps (b): %.1f %%" %
              ("holds" if r3 else "fails", "holds" if r5 else "fails", "holds" if r10 else "fails", 100 * mb["vsat_frac"]),
              verdict(r12)))
    r13 = max(abs(v) for v in dev.values()) < 0.1 and off_diag < 1e-6 * 1e4 and jxz_max <= 1e-9
    R.append(("R13", "J(t): stowed to deployed, extrema ≈ Table 3.1, Jxy = Jyz = 0, Jxz <= 0", "the plant's logged J about the CM",
              "extrema vs Table 3.1: %s; max |Jxy|, |Jyz| %.2g kg m²; max Jxz %.3g kg m²"
              % (", ".join("%s %+.3f %%" % (k, v) for k, v in dev.items()), off_diag, jxz_max),
              verdict(r13)))

    # ---------------- page
    rel_bin = os.path.relpath(bin_dir, ROOT)
    L = []
    w = L.append
    w("# Chapter 3 results: attitude control of the deploying clamshell satellite (SMC, CIMSMC, TVIMSMC, SQC2S)")
    w("")
    w("Generated by `scripts/ch3_results.py %s`%s from fresh runs of the product runtime: the five scenarios (a)-(e) "
      "and (b) in the thesis's one-body form, each multi-process (`ffsr run SCENARIO --out DIR --quiet --no-plot`: orchestrator, "
      "plant and one process per controller over Cyclone DDS) and again `--in-process`, and (b) at delta_f 0.001 and 0.1 N m/s "
      "(multi-process, for R9); %d runs, %.0f s of wall time in all. "
      "Raw results: `results/ch3/` (not committed). Thesis: seed L1609-3715 (Chapter 3) and L8503-8800 (Appendix A); spec "
      "`03_deploying_spacecraft.md` (§9 R1-R13, §10 signals, §13 findings); issue 13."
      % (rel_bin, " --reuse (page re-written from existing result folders)" if args.reuse else "", sum(2 if r.summary_ip else 1 for r in runs.values()), wall_all))
    w("")
    w("## Status")
    w("")
    w("- **Built and run here:**")
    w("  - the product plant (`plant_server/`): the clamshell as a Simbody multibody. B1 is the base; the trailing half B2 "
      "turns on a prescribed hinge (a Simbody custom Motion, 0 to 180 deg over 0-4000 s), so the hinge's reaction torque "
      "acts on B1. Four DC-motor wheel drives (PI current loop, 12 V) stepped with the plant, magnetorquers on the "
      "`magnetorquers` channel, and the orbit environment (gravity gradient, App. A aerodynamics, the tilted dipole);")
    w("  - the thesis's form, `plant.form varying_inertia`: one rigid body with J(t) and the J' term (3.8), leaving out "
      "the relative momentum of B2 (scenario `configs/ch3_b_cimsmc_thesis_form.json`);")
    w("  - the five attitude controllers as processes (`ch3_smc`, `ch3_cimsmc`, `ch3_tvimsmc`, `ch3_sqc2s` on `wheels`) "
      "and `magnetic_unloading` on `magnetorquers`, at 10 Hz;")
    w("  - this page's script and the integration test `tests/integration/test_chapter3.py` (five full 4000 s runs "
      "in-process and one multi-process run of (b) checked bit-identical).")
    w("- **Outcome:** %s of R1-R13 reproduced on the multibody plant; not reproduced: %s (the table below says why)."
      % (", ".join(r[0] for r in R if "**not " not in r[4]),
         ", ".join(r[0] + ("'s dipole bound" if r[0] == "R1" else "") for r in R if "**not " in r[4]) or "none"))
    w("- **Every multi-process state log is bit-identical to its in-process twin** (`state_log_sha256`, table below).")
    w("- **The multibody plant is not the thesis's plant.** Uncontrolled, opening B2 by 180 deg turns B1 back by about "
      "90 deg: the hinge's reaction is a large internal torque the wheels must absorb. The thesis's one-body J(t) leaves "
      "it out, and so did the reference simulation of the unit tests. On (b) this changes the settling time and the "
      "energy little, the wheel momentum and the dipole during the deployment more; both forms are reported for (b).")
    w("")
    w("## Runs")
    w("")
    w("Each run: 4000 s at dt 0.1 s (40000 steps), initial error [5, 3, -5] deg (3-2-1), controllers at 10 Hz. "
      "Settling: the first time after which all |Euler errors| < 0.1 deg and stay. Energy: the sum of the wheels' "
      "electrical energy, integral |V I| dt. Chattering: sign changes per wheel per second of the commanded wheel "
      "torques tau_wc, and their total variation (TV) per wheel per second, over the second half of the run (2000-4000 s) "
      "and over 0-600 s. H_i = J_w Omega_i with J_w = %.2f kg m²." % b.J_w)
    w("")
    w("Commands (for each row): `%s/ffsr run configs/SCENARIO --out results/ch3/NAME --quiet --no-plot` and the same "
      "with `--in-process --out results/ch3/NAME_inproc`." % rel_bin)
    w("")
    cols = [("run", lambda r: r.label), ("scenario", lambda r: "`%s`" % r.file),
            ("settling", lambda r: fmt_t(r.m["settle"])),
            ("max err t >= 500 s", lambda r: "%.4f deg" % r.m["err_after_500"]),
            ("max err last 500 s", lambda r: "%.4f deg" % r.m["err_last_500"]),
            ("energy 4000 s", lambda r: kj(r.m["E_tot"])),
            ("energy 600 s", lambda r: kj(r.m["E_tot_600"])),
            ("sign changes /s (2nd half; 0-600 s)", lambda r: "%.3f; %.3f" % (r.m["sc_half"], r.m["sc_600"])),
            ("TV N m/s (2nd half; 0-600 s)", lambda r: "%.3g; %.3g" % (r.m["tv_half"], r.m["tv_600"])),
            ("max \\|H_i\\| (all; t >= 500 s)", lambda r: "%.2f; %.2f N m s" % (r.m["H_max"], r.m["H_max_500"])),
            ("max \\|M_i\\| (all; t >= 500 s)", lambda r: "%.0f; %.0f A m²" % (r.m["M_max"], r.m["M_max_500"])),
            ("steps at 12 V", lambda r: "%.1f %%" % (100 * r.m["vsat_frac"])),
            ("peak \\|Omega_i\\|", lambda r: "%.0f rad/s" % r.m["speed_max"]),
            ("wall: multi-process; in-process", lambda r: "%.1f s; %.1f s" % (r.wall, r.wall_ip)),
            ("state_log_sha256 (both)", lambda r: "`%s…`" % r.summary["state_log_sha256"][:12])]
    allruns = five + [tf]
    for part in (cols[:9], cols[:1] + cols[9:]):
        w("| " + " | ".join(c[0] for c in part) + " |")
        w("|" + "---|" * len(part))
        for r in allruns:
            w("| " + " | ".join(c[1](r) for c in part) + " |")
        w("")
    w("Energy per wheel at 4000 s (and at 600 s), kJ:")
    w("")
    w("| run | E_1 | E_2 | E_3 | E_4 |")
    w("|---|---|---|---|---|")
    for r in allruns:
        w("| %s | %s |" % (r.label, " | ".join("%.1f (%.1f)" % (x / 1e3, y / 1e3) for x, y in zip(r.m["E_end"], r.m["E_600"]))))
    w("")
    w("## The thesis's R1-R13 on the product runs")
    w("")
    w("| # | the thesis's statement | the check | our figure | outcome |")
    w("|---|---|---|---|---|")
    for row in R:
        w("| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |")
    w("")
    w("## (b) CIMSMC: the multibody plant beside the thesis's one-body form")
    w("")
    w("| quantity | multibody (`ch3_b_cimsmc.json`) | thesis form (`ch3_b_cimsmc_thesis_form.json`) |")
    w("|---|---|---|")
    for lab, f in [("settling", lambda m: fmt_t(m["settle"])), ("max error t >= 500 s", lambda m: "%.4f deg" % m["err_after_500"]),
                   ("energy 600 s; 4000 s", lambda m: "%s; %s" % (kj(m["E_tot_600"]), kj(m["E_tot"]))),
                   ("max |H_i| all; t >= 500 s; at 4000 s", lambda m: "%.2f; %.2f; %.2f N m s" % (m["H_max"], m["H_max_500"], m["H_end"])),
                   ("max |M_i| all; t >= 500 s", lambda m: "%.0f; %.0f A m²" % (m["M_max"], m["M_max_500"])),
                   ("sign changes /s 2nd half; TV", lambda m: "%.3f; %.3g N m/s" % (m["sc_half"], m["tv_half"])),
                   ("steps at 12 V", lambda m: "%.1f %%" % (100 * m["vsat_frac"])),
                   ("peak |Omega_i|", lambda m: "%.0f rad/s" % m["speed_max"])]:
        w("| %s | %s | %s |" % (lab.replace("|", "\\|"), f(mb), f(mt)))
    w("")
    w(COMPARISON_NOTE(b, tf))
    w("")
    w("## What is left")
    w("")
    w("- Run on the product plant only through the reference simulation so far: the literal J_w = J_m option "
      "(Decisions §11.1), the 100 Hz control rate (§13.8), the clamp sweep (§13.1), the delta_bar sweep and the printed "
      "SQC2S gain (§13.2).")
    w("- R9 is checked here (two extra runs of (b)), not in `tests/integration/test_chapter3.py`, which keeps to "
      "the five runs and one multi-process run.")
    w("- R11's premise (SQC2S needs to chatter to match CIMSMC's settling) is not tested: (e) already settles in "
      "half (b)'s time, and no smooth-but-fast delta_bar was run on the product plant.")
    w("")
    w("## Figures")
    w("")
    for key, cap in [("3.8", "Fig 3.8: the plant's exact J(t), Table 3.1's constant J_hat (dashed) and TVIMSMC's J_hat(t)"),
                     ("3.11", "Fig 3.11: wheel momenta and dipole of (b), multibody and thesis form"),
                     ("3.12", "Fig 3.12: Euler errors, (a)-(e)"), ("3.13", "Fig 3.13: omega_ob, (a)-(e)"),
                     ("3.14", "Fig 3.14: wheel torques, (a)-(e), with the commands over a 10 s window"),
                     ("3.15", "Fig 3.15: cumulative electrical energy per wheel, (a)-(e)")]:
        w("![%s](%s)" % (cap, figs[key]))
        w("")
    w(kept)
    with open(PAGE, "w") as f:
        f.write("\n".join(L).rstrip() + "\n")
    print("wrote %s (%d runs, %.0f s)" % (os.path.relpath(PAGE, ROOT), sum(2 if r.summary_ip else 1 for r in runs.values()), wall_all))


# The reference simulation's (b) over 0-4000 s (the page's kept "Reference" section and Decisions §13.3)
REF_B = {"settle": 383.5, "E_tot": 44.0e3, "H_max": 19.7, "H_max_500": 7.6, "M_max": 883.0, "M_max_500": 517.0}


def COMPARISON_NOTE(b, tf):
    mb, mt = b.m, tf.m
    Hb = np.max(np.abs(b.J_w * at_time(b.t, wheels(b, "wheel_speed_"), 2000.0)))
    Ht = np.max(np.abs(tf.J_w * at_time(tf.t, wheels(tf, "wheel_speed_"), 2000.0)))
    return "\n".join([
        "- **Regulation and energy hardly differ.** Settling %s (multibody) against %s (thesis form); energy %s against %s "
        "(%+.1f %%). The 5 deg slew of the first ~400 s dominates both, and the deployment is slow (hinge rate at most "
        "pi/2000 = 1.6e-3 rad/s at 2000 s)." % (fmt_t(mb["settle"]), fmt_t(mt["settle"]), kj(mb["E_tot"]), kj(mt["E_tot"]),
                                                 100 * (mb["E_tot"] - mt["E_tot"]) / mt["E_tot"]),
        "- **The wheel momentum and the dipole during the deployment differ.** In the multibody plant the hinge's reaction "
        "torque (B2's momentum relative to B1) acts on B1 and the wheels take it up; the one-body form has only the J' omega "
        "term. For t >= 500 s: max |H_i| %.2f against %.2f N m s, max |M_i| %.0f against %.0f A m²; at mid-deployment "
        "(2000 s, the largest hinge rate) the largest |H_i| is %.2f against %.2f N m s. The magnetic unloading dumps the "
        "difference, so it never comes near the 30 N m s bound." % (mb["H_max_500"], mt["H_max_500"], mb["M_max_500"], mt["M_max_500"], Hb, Ht),
        "- **The thesis form reproduces the reference simulation of the unit tests** (a separate RK4 code): settling %s "
        "(reference %.1f s), energy %s (%.1f kJ), max |H_i| %.1f / %.1f N m s (%.1f / %.1f), max |M_i| %.0f / %.0f A m² "
        "(%.0f / %.0f), whole run / t >= 500 s."
        % (fmt_t(mt["settle"]), REF_B["settle"], kj(mt["E_tot"]), REF_B["E_tot"] / 1e3, mt["H_max"], mt["H_max_500"],
           REF_B["H_max"], REF_B["H_max_500"], mt["M_max"], mt["M_max_500"], REF_B["M_max"], REF_B["M_max_500"]),
    ])


KEPT = ("## Decisions", "## Reference", "## What the unit tests assert")


def kept_sections():
    """The sections of the current page that this script does not compute and keeps as they are:
    the Decisions (why each default was chosen; edited by hand where the product runs change a
    figure), the reference simulation's figures and what the unit tests assert."""
    if not os.path.exists(PAGE):
        return ""
    with open(PAGE) as f:
        lines = f.read().split("\n")
    out, keep = [], False
    for line in lines:
        if line.startswith("## "):
            keep = line.startswith(KEPT)
        if keep:
            out.append(line)
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    sys.exit(main())
