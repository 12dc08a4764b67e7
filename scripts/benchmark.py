#!/usr/bin/env python3
"""Lockstep overhead benchmark (a script, not a test: the machine is shared and noisy).

In one run, interleaved so that all of them see the same machine load:
  (m) the scenario as separate processes over DDS (ffsr run), steps per second;
  (m') the same with ffsr run --pin-cpus (checked to give the same state log);
  (a) the Simbody plant alone, no middleware, replaying the torques run (m) applied, so it
      does the same physics work (ffsr-plant --replay); its final state is checked to be
      bit-identical to the run's;
  (i) the same scenario in one process (ffsr run --in-process);
  (b) ddsperf ping-pong round trip on the same DDS configuration;
  (c) the plant alone again, pinned to the first CPU, once with the other CPUs idle and once
      while a ddsperf ping-pong runs on the second CPU: how much mere activity on another
      core slows the physics on this machine;
  (s) a skeleton lockstep (ffsr-wire-bench --skeleton): the same three processes, topics, QoS and
      samples, placed as --pin-cpus does, but the controller answers at once and the orchestrator
      only reads and grants. The plant's work is either a spin of fixed length or the scenario's
      Simbody physics (zero torques), timed alone in the same process: the floor the protocol
      itself sets on this machine, with no control law, no checks and no recording.
  (a0) the bare integration: ffsr-plant --replay --bare steps Simbody's integrator under the same
      torques and fills no State: the floor the plant alone (a) is compared with;
  the mission (configs/ch5_mission.json, 1 kHz) as separate processes and in one process: real-time
      factors;
  scaling: the default scenario with 1, 2, 4, 8 more controllers of its first one's kind in shadow
      (generated variants), and a 3- and a 7-link arm (generated from configs/pd_reach.json).
Every process's FFSR_TRACE step trace says where a step's time goes: each (m) and (m') run is made
twice, traced for that and untraced for its rate (the traces cost the step several per cent).
One table gives every target ratio with its measured value (median and every repetition).
The lockstep overhead per step is 1/(m) - 1/(a), reported as a multiple of (b).
Writes docs/performance.md. Usage: scripts/benchmark.py [--bin build/bin] [--scenario S] [--reps N] [--quick]
--quick: one repetition, no mission, no (c)/(s) rows, shadow 0/1 and arms 3/7 only; writes
results/benchmark/performance_quick.md unless --out is given (a smoke check, about a minute).
"""
import argparse
import csv
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def sh(args, **kw):
    return subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)


def on_cpu(cpu):
    """The command prefix that pins a process to `cpu` (none for None)."""
    return ["taskset", "-c", str(cpu)] if cpu is not None else []


def start_pong(seconds, env, cpu=None):
    """A ddsperf pong in the background, given the head start a ping needs to find it."""
    pong = subprocess.Popen(on_cpu(cpu) + ["ddsperf", "-D", str(seconds), "pong"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(0.3)  # a ping started before its pong is there does not ping-pong
    return pong


def ddsperf_round_trip_us(size, seconds, env):
    """Median round trip in us of a reliable ping-pong (ddsperf prints half the round trip)."""
    pong = start_pong(seconds + 2, env)
    out = sh(["ddsperf", "-D", str(seconds), "ping", "size", str(size)], env=env).stdout
    pong.wait()
    halves = [float(m) for m in re.findall(r"size \d+ mean [\d.]+us min [\d.]+us 50% ([\d.]+)us", out)]
    if len(halves) < 2:
        raise RuntimeError("ddsperf gave no latency lines:\n" + out)
    return 2 * statistics.median(halves[1:])  # the first second includes discovery


def kinetic_energy_sum(state_csv):
    with open(state_csv) as f:
        rows = list(csv.reader(f))
    i = [n.split(" {")[0] for n in rows[0]].index("kinetic_energy")
    return sum(float(r[i]) for r in rows[2:])


def step_trace(trace_dir):
    """Per-step offsets [us] from FFSR_TRACE files: for every step, each (process, mark)'s first
    occurrence after the plant's write of State{k} and before its write of State{k+1}.
    Returns {(who, mark): (median, mean)} and durations {name: (median, mean)}."""
    marks = []
    for f in os.listdir(trace_dir):
        if f.endswith(".cpu.csv"):
            continue
        who = f[:-len(".csv")]
        with open(os.path.join(trace_dir, f)) as fh:
            marks += [(int(r["ns"]), who, r["mark"]) for r in csv.DictReader(fh)]
    marks.sort()
    starts = [t for t, who, m in marks if who == "plant" and m == "write_begin"][5:]  # skip warm-up
    offsets, idx = {}, 0
    for a, b in zip(starts, starts[1:]):
        while marks[idx][0] < a:
            idx += 1
        seen, j = {}, idx
        while j < len(marks) and marks[j][0] < b:
            t, who, m = marks[j]
            seen.setdefault((who, m), (t - a) / 1e3)
            j += 1
        seen[("plant", "next_write_begin")] = (b - a) / 1e3
        for k, v in seen.items():
            offsets.setdefault(k, []).append(v)
    n = len(starts) - 1
    return {k: (statistics.median(v), statistics.mean(v)) for k, v in offsets.items() if len(v) >= n // 2}


def law_cpu_us(trace_dir, who):
    """Median CPU time [us] of `who`'s control law per step: its thread's CPU clock at
    compute_begin and compute_end (preemption in between is not counted, as it is in the marks'
    wall-clock span)."""
    path = os.path.join(trace_dir, who + ".csv")
    if not os.path.exists(path):
        return float("nan")
    begin, spans = {}, []
    with open(path) as fh:
        for r in csv.DictReader(fh):
            cpu = int(r.get("thread_cpu_ns") or -1)
            if cpu < 0:
                continue
            if r["mark"] == "compute_begin":
                begin[r["step"]] = cpu
            elif r["mark"] == "compute_end" and r["step"] in begin:
                spans.append((cpu - begin.pop(r["step"])) / 1e3)
    return statistics.median(spans[5:]) if len(spans) > 10 else float("nan")


def cpu_per_step(trace_dir):
    """CPU time [us] per step of each process (user + system, all its threads), from the
    samples FFSR_TRACE takes every 256 marks: first to last sample, over the steps between."""
    out = {}
    for f in os.listdir(trace_dir):
        if not f.endswith(".cpu.csv"):
            continue
        with open(os.path.join(trace_dir, f)) as fh:
            rows = [r for r in csv.DictReader(fh) if int(r["step"]) >= 5]  # skip warm-up
        if len(rows) >= 2 and int(rows[-1]["step"]) > int(rows[0]["step"]):
            out[f[:-len(".cpu.csv")]] = ((int(rows[-1]["cpu_ns"]) - int(rows[0]["cpu_ns"])) / 1e3 /
                                         (int(rows[-1]["step"]) - int(rows[0]["step"])))
    return out


def replay(bin_dir, scenario, state_csv, cpu=None, bare=False):
    """ffsr-plant --replay (--bare: the integration alone): its JSON result line."""
    r = sh(on_cpu(cpu) + [os.path.join(bin_dir, "ffsr-plant"), "--scenario", scenario, "--replay", state_csv] +
           (["--bare"] if bare else []))
    return json.loads(r.stdout.strip().splitlines()[-1])


def replay_beside_pingpong(bin_dir, scenario, state_csv, env, cpu):
    """The replay on CPU 0 while a ddsperf ping and pong exchange 1 KiB samples on CPU `cpu`."""
    pong = start_pong(12, env, cpu)
    ping = subprocess.Popen(on_cpu(cpu) + ["ddsperf", "-D", "10", "ping", "size", "1024"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.5)  # past discovery
    try:
        return replay(bin_dir, scenario, state_csv, 0)
    finally:
        for proc in (ping, pong):
            proc.kill()
            proc.wait()


def phase_parts(scenario, index=0):
    """The controllers of a scenario's phase `index`: (active, shadows), in the scenario's order.
    Shadows are the phase's and each failover channel's standby (the orchestrator adds it)."""
    sc = json.load(open(scenario))
    phase = sc["phases"][index]
    active = set(phase.get("assign", {}).values())
    shadow = {s for ss in phase.get("shadow", {}).values() for s in ss}
    shadow |= {c["standby"] for c in sc.get("channels", {}).values() if c.get("fault_policy") == "failover"}
    ids = [c["id"] for c in sc["controllers"]]
    return [i for i in ids if i in active], [i for i in ids if i in shadow - active]


def skeleton(bin_dir, scenario, env, physics, steps=3000, pinned=True, shadows=0, whole_phase=False, phase=0):
    """One skeleton lockstep run: the plant's JSON line (period, work, overhead, us), with "cpu":
    each process's CPU time per step by its id ("plant", "orchestrator", a controller's id).
    pinned: placed as --pin-cpus places a run, else as the default run (no taskset, no nice).
    shadows: that many more controllers answering every State, which the plant does not wait for.
    whole_phase: every controller of the scenario, as in its phase `phase`: the active ones answer
    and are waited for, its shadows (a failover standby too) answer, the others take no part
    (the plant sends them no State, as ffsr-plant does not)."""
    exe = os.path.join(bin_dir, "ffsr-wire-bench")
    rid = "skeleton_%d_%d" % (os.getpid(), int(time.time() * 1000) % 100000000)
    pin = on_cpu if pinned and os.cpu_count() > 1 else (lambda c: [])
    nice = ["nice", "-n", "19"] if pinned else []
    base = [exe, "--scenario", scenario, "--run-id", rid, "--skeleton"]
    # ffsr-wire-bench names controller I as the scenario's, or past the last FIRST_shadowI.
    ids = [c["id"] for c in json.load(open(scenario))["controllers"]]
    roles = [nice + pin(1) + base + ["orchestrator"]]
    if whole_phase:
        active, shadow = phase_parts(scenario, phase)
        to, idle = active + shadow, [i for i in ids if i not in active + shadow]
        roles += [pin(1) + base + ["controller", "--index", str(ids.index(i))] + (["--silent"] if i in idle else []) for i in ids]
        answers = len(active)
    else:
        roles += [pin(1) + base + ["controller"]]
        roles += [pin(1) + base + ["controller", "--index", str(100 + j)] for j in range(1, shadows + 1)]
        to, idle, answers = [ids[0]] + ["%s_shadow%d" % (ids[0], 100 + j) for j in range(1, shadows + 1)], [], 1
    others = [subprocess.Popen(r, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True) for r in roles]
    r = sh(pin(0) + base + ["plant", "--steps", str(steps), "--to", ",".join(to), "--answers", str(answers)] +
           (["--idle", ",".join(idle)] if idle else []) +
           (["--physics"] if physics else ["--work-us", "120"]), env=env, timeout=180)
    out = json.loads(r.stdout.strip().splitlines()[-1])
    out["cpu"] = {"plant": out["cpu_us_per_step"]}
    for p in others:
        try:
            text, _ = p.communicate(timeout=10)
            line = json.loads(text.strip().splitlines()[-1])
            out["cpu"][line["id"]] = line["cpu_us_per_step"]
        except (subprocess.TimeoutExpired, ValueError, IndexError):
            p.kill()
            p.wait()
    return out


def ddsperf_one_way_us(size, seconds, env, ping_cpu, pong_cpu):
    """Median one-way latency with ping and pong pinned to the given CPUs."""
    pong = start_pong(seconds + 2, env, pong_cpu)
    out = sh(on_cpu(ping_cpu) + ["ddsperf", "-D", str(seconds), "ping", "size", str(size)], env=env).stdout
    pong.wait()
    halves = [float(m) for m in re.findall(r"size \d+ mean [\d.]+us min [\d.]+us 50% ([\d.]+)us", out)]
    return statistics.median(halves[1:]) if len(halves) >= 2 else float("nan")


def run_summary(bin_dir, scenario, out, env, extra=()):
    """ffsr run SCENARIO: its summary.json (exits if the run did not complete)."""
    r = sh([os.path.join(bin_dir, "ffsr"), "run", scenario, "--out", out, "--quiet", "--no-plot", "--force"] + list(extra), env=env)
    try:
        s = json.load(open(os.path.join(out, "summary.json")))
    except (OSError, ValueError):
        sys.exit("benchmark run of %s left no summary:\n%s" % (scenario, r.stdout))
    if s["end_reason"] != "completed":
        sys.exit("benchmark run of %s did not complete:\n%s" % (scenario, r.stdout))
    return s


def shadow_variant(scenario, count, path):
    """The scenario with `count` more controllers of its first controller's kind, in shadow on
    every channel that one drives, in every phase: what each shadow costs the step."""
    sc = json.load(open(scenario))
    base = sc["controllers"][0]
    for j in range(1, count + 1):
        c = json.loads(json.dumps(base))
        c["id"] = "%s_shadow%d" % (base["id"], j)
        sc["controllers"].append(c)
        for ph in sc["phases"]:
            for channel, who in ph.get("assign", {}).items():
                if who == base["id"]:
                    ph.setdefault("shadow", {}).setdefault(channel, []).append(c["id"])
    sc["name"] = "%s_shadow%d" % (sc["name"], count)
    with open(path, "w") as f:
        json.dump(sc, f, indent=1)
    return path


def arm_variant(links, path):
    """configs/pd_reach.json with an arm of `links` links (the first as shipped, the others like
    its second, their joint axes alternating), one 10 s phase: how the step grows with the arm."""
    sc = json.load(open(os.path.join(ROOT, "configs", "pd_reach.json")))
    shipped = sc["robot"]["links"]
    arm = [shipped[0]]
    for i in range(1, links):
        link = json.loads(json.dumps(shipped[1]))
        link["name"] = "link%d" % (i + 1)
        link["joint_axis"] = [0, 0, 1] if i % 2 else [0, 1, 0]
        arm.append(link)
    sc["robot"]["links"] = arm
    sc["initial_state"]["joint_angles_deg"] = [5 * (-1) ** i for i in range(links)]
    sc["initial_state"]["joint_rates_deg_s"] = [0] * links
    for c in sc["controllers"]:
        if c["type"] == "joint_pd":
            c["params"] = {"kp": [30] * links, "kd": [45] * links, "goal_deg": [10 * (-1) ** i for i in range(links)]}
    sc["phases"] = [{"name": "reach", "assign": sc["phases"][0]["assign"], "exits": [{"to": "end", "after_s": 10}]}]
    sc["name"] = "pd_reach_%d_links" % links
    with open(path, "w") as f:
        json.dump(sc, f, indent=1)
    return path


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--bin", default=os.path.join(ROOT, "build", "bin"))
    p.add_argument("--scenario", default=os.path.join(ROOT, "configs", "ch4_setpoint_avsc.json"))
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--out", default=None)
    p.add_argument("--quick", action="store_true", help="a smoke check: one repetition, fewer rows")
    a = p.parse_args()
    if a.quick:
        a.reps = 1
    if a.out is None:
        a.out = os.path.join(ROOT, "results", "benchmark", "performance_quick.md") if a.quick else os.path.join(ROOT, "docs", "performance.md")
    env = dict(os.environ)
    env.setdefault("CYCLONEDDS_URI", "file://" + os.path.join(ROOT, "configs", "dds", "localhost.xml"))
    work = os.path.join(ROOT, "results", "benchmark")
    os.makedirs(work, exist_ok=True)

    multi, pinned, alone, alone_parts, rt_small, rt_state, inproc, bare_writes = [], [], [], [], [], [], [], []
    quiet, beside = [], []  # (c): the replay pinned to CPU 0, other CPUs idle / CPU 1 busy with a ping-pong
    skel_spin, skel_physics = [], []  # (s)
    skel_default = []  # floors: (s') in the default placement
    # The mission's skeleton, one per kind of phase (its active and shadow counts), and the bound
    # they give the whole mission, weighted by the steps of each phase in the same repetition.
    skel_mission, mission_bound = {}, []
    bare = []  # (a0): us per step of the integration alone
    mission_multi, mission_inproc = [], []  # real-time factors
    shadow_counts = [1] if a.quick else [1, 2, 4, 8]
    shadow_period = {k: [] for k in [0] + shadow_counts}  # us per step, default placement
    arm_links = [3, 7]
    arm_alone, arm_multi = {n: [] for n in arm_links}, {n: [] for n in arm_links}  # us per step
    mission = os.path.join(ROOT, "configs", "ch5_mission.json")
    mission_spec = json.load(open(mission))
    mission_kind = {}  # phase name -> its kind: (active, shadow) counts
    mission_kinds = {}  # kind -> the first phase of that kind
    for i, ph in enumerate(mission_spec["phases"]):
        act, sha = phase_parts(mission, i)
        mission_kind[ph["name"]] = (len(act), len(sha))
        mission_kinds.setdefault(mission_kind[ph["name"]], i)
    mission_active, mission_shadow = phase_parts(mission)
    skel_shadow = {k: [] for k in shadow_counts}
    variants = {k: shadow_variant(a.scenario, k, os.path.join(work, "shadow%d.json" % k)) for k in shadow_counts}
    arms = {n: arm_variant(n, os.path.join(work, "arm%d.json" % n)) for n in arm_links}
    traces = {"": [], "--pin-cpus": []}
    cpu_use = {"": [], "--pin-cpus": []}
    law_cpu = {"": [], "--pin-cpus": []}  # per run: each controller's law, CPU time per step
    sha_default = None  # the default placement's state log, which --pin-cpus must give too
    for rep in range(a.reps):
        for flag, rates in (("", multi), ("--pin-cpus", pinned)):
            out = os.path.join(work, "run%d%s" % (rep, flag.replace("--", "_").replace("-", "_")))
            trace = os.path.join(work, "trace%d%s" % (rep, flag.replace("--", "_").replace("-", "_")))
            shutil.rmtree(trace, ignore_errors=True)
            os.makedirs(trace)
            r = sh([os.path.join(a.bin, "ffsr"), "run", a.scenario, "--out", out, "--quiet", "--no-plot", "--force"] + ([flag] if flag else []),
                   env=dict(env, FFSR_TRACE=trace))
            s = json.load(open(os.path.join(out, "summary.json")))
            if s["end_reason"] != "completed":
                sys.exit("benchmark run did not complete:\n" + r.stdout)
            traces[flag].append(step_trace(trace))
            cpu_use[flag].append(cpu_per_step(trace))
            law_cpu[flag].append({f[:-len(".csv")]: law_cpu_us(trace, f[:-len(".csv")]) for f in os.listdir(trace)
                                  if f.startswith("controller_") and f.endswith(".csv") and not f.endswith(".cpu.csv")})
            # The rate from the same run without the traces, which cost the step several per cent.
            su = run_summary(a.bin, a.scenario, out + "_untraced", env, [flag] if flag else [])
            if su["state_log_sha256"] != s["state_log_sha256"]:
                sys.exit("the untraced run's state log differs from the traced one's")
            rates.append(su["steps"] / su["wall_time_s"])
            if flag and s["state_log_sha256"] != sha_default:
                sys.exit("the --pin-cpus run's state log differs from the default run's")
            sha_default = s["state_log_sha256"]
        b = replay(a.bin, a.scenario, os.path.join(out, "state.csv"))
        if b["steps"] != s["steps"] or abs(b["checksum"] - kinetic_energy_sum(os.path.join(out, "state.csv"))) != 0:
            sys.exit("the replayed plant does not reproduce the run bit for bit: %s" % b)
        alone.append(b["steps_per_s"])
        alone_parts.append((b["integrate_us_per_step"], b["snapshot_us_per_step"]))
        b0 = replay(a.bin, a.scenario, os.path.join(out, "state.csv"), bare=True)
        if b0["steps"] != s["steps"]:
            sys.exit("the bare replay did not step as many steps: %s" % b0)
        bare.append(b0["us_per_step"])
        shadow_period[0].append(1e6 / multi[-1])
        ip = os.path.join(work, "in_process%d" % rep)
        sh([os.path.join(a.bin, "ffsr"), "run", a.scenario, "--out", ip, "--quiet", "--no-plot", "--in-process", "--force"], env=env)
        si = json.load(open(os.path.join(ip, "summary.json")))
        if si["state_log_sha256"] != s["state_log_sha256"]:
            sys.exit("the in-process run's state log differs from the multi-process run's")
        inproc.append(si["steps"] / si["wall_time_s"])
        for k in shadow_counts:
            sk = run_summary(a.bin, variants[k], os.path.join(work, "shadow%d_run" % k), env)
            if sk["state_log_sha256"] != s["state_log_sha256"]:
                sys.exit("the run with %d shadow controllers has another state log" % k)
            shadow_period[k].append(1e6 * sk["wall_time_s"] / sk["steps"])
        for n in arm_links:
            ao = os.path.join(work, "arm%d_run" % n)
            sa = run_summary(a.bin, arms[n], ao, env)
            arm_multi[n].append(1e6 * sa["wall_time_s"] / sa["steps"])
            arm_alone[n].append(replay(a.bin, arms[n], os.path.join(ao, "state.csv"))["us_per_step"])
        if not a.quick:
            sm = run_summary(a.bin, mission, os.path.join(work, "mission"), env)
            si_m = run_summary(a.bin, mission, os.path.join(work, "mission_in_process"), env, ["--in-process"])
            if si_m["state_log_sha256"] != sm["state_log_sha256"]:
                sys.exit("the mission's in-process state log differs from its multi-process one")
            mission_multi.append(sm["real_time_factor"])
            mission_inproc.append(si_m["real_time_factor"])
        if a.quick:
            # The bounds' skeletons, once each, short: every process answers and reports its CPU.
            for extra, who in ((dict(shadows=1), 4), (dict(whole_phase=True), 2 + len(mission_active) + len(mission_shadow))):
                sk = skeleton(a.bin, mission if "whole_phase" in extra else a.scenario, env, True, steps=300, pinned=False, **extra)
                # Every process reports; the idle ones (no State, so no CPU per step) with 0.
                if len(sk["cpu"]) < who or sum(v > 0 for v in sk["cpu"].values()) != who:
                    sys.exit("a skeleton (%s) did not report every process's CPU: %s" % (extra, sk))
            rt_small.append(ddsperf_round_trip_us(12, 3, env))
            rt_state.append(ddsperf_round_trip_us(1024, 3, env))
            print("rep %d: multi-process %.0f steps/s (--pin-cpus %.0f), plant alone %.0f steps/s, bare %.0f us/step"
                  % (rep, multi[-1], pinned[-1], alone[-1], bare[-1]), flush=True)
            continue
        if os.cpu_count() > 1:
            quiet.append(replay(a.bin, a.scenario, os.path.join(out, "state.csv"), 0))
            beside.append(replay_beside_pingpong(a.bin, a.scenario, os.path.join(out, "state.csv"), env, 1))
        skel_spin.append(skeleton(a.bin, a.scenario, env, False))
        skel_physics.append(skeleton(a.bin, a.scenario, env, True))
        # The floors of the targets: the same skeleton in the default placement, with 1, 2, 4, 8
        # shadow controllers, and the mission's plant with its six controllers as in the approach
        # (one active, the failover standby in shadow, four taking no part).
        skel_default.append(skeleton(a.bin, a.scenario, env, True, pinned=False))
        for k in shadow_counts:
            skel_shadow[k].append(skeleton(a.bin, a.scenario, env, True, pinned=False, shadows=k))
        periods = {}  # kind -> this repetition's skeleton period
        for kind, i in mission_kinds.items():
            sk = skeleton(a.bin, mission, env, True, pinned=False, whole_phase=True, phase=i)
            skel_mission.setdefault(kind, []).append(sk)
            periods[kind] = sk["period_us"]
        # Each phase of this repetition's mission run at the period of the skeleton of its kind.
        weighted = steps = 0
        for ph in sm["phases"]:
            n = ph["last_step"] - ph["first_step"] + 1
            weighted += n * periods[mission_kind[ph["name"]]]
            steps += n
        mission_bound.append(1e6 * mission_spec["dt_s"] / (weighted / steps))
        w = sh([os.path.join(a.bin, "ffsr-wire-bench"), "--scenario", a.scenario], env=env)
        bare_writes.append(json.loads(w.stdout.strip().splitlines()[-1]))
        rt_small.append(ddsperf_round_trip_us(12, 4, env))
        rt_state.append(ddsperf_round_trip_us(1024, 4, env))
        print("rep %d: multi-process %.0f steps/s (--pin-cpus %.0f), plant alone %.0f steps/s, ddsperf RT %.1f us (12 B) %.1f us (1 KiB)"
              % (rep, multi[-1], pinned[-1], alone[-1], rt_small[-1], rt_state[-1]), flush=True)
    cpus = os.cpu_count()
    same_cpu = ddsperf_one_way_us(1024, 4, env, 0, 0) if not a.quick else float("nan")
    cross_cpu = ddsperf_one_way_us(1024, 4, env, 0, 1) if cpus > 1 and not a.quick else float("nan")

    m, mp, pa = statistics.median(multi), statistics.median(pinned), statistics.median(alone)
    rts, rtl = statistics.median(rt_small), statistics.median(rt_state)
    overhead_us = 1e6 / m - 1e6 / pa
    overhead_pinned_us = 1e6 / mp - 1e6 / pa
    per_rep = [1e6 / x - 1e6 / y for x, y in zip(multi, alone)]
    per_rep_pinned = [1e6 / x - 1e6 / y for x, y in zip(pinned, alone)]
    uname = sh(["uname", "-srm"]).stdout.strip()
    processes = 1 + len(s["participants"])  # the orchestrator and everyone who announced
    controllers = sorted(k for k, v in s["participants"].items() if v["role"] == "controller")

    def at(who, mark, i=0, flag="--pin-cpus"):  # median over repetitions of each run's median (i=0) or mean (i=1)
        v = [t[(who, mark)][i] for t in traces[flag] if (who, mark) in t]
        return statistics.median(v) if v else float("nan")

    def span(who, m0, m1, i=0, flag="--pin-cpus"):
        return at(who, m1, i, flag) - at(who, m0, i, flag)

    rows = [("the plant has written State{k} (dds_write to every reader)", ("plant", "write_end"))]
    for c in controllers:
        w = "controller_" + c
        rows += [(f"controller {c} has State{{k}} (its listener runs)", (w, "state_in")),
                 (f"controller {c}'s control law (duration)", (w, "compute_begin", "compute_end")),
                 (f"controller {c} has written Command{{k}}", (w, "write_end"))]
    rows += [("the orchestrator has State{k}", ("orchestrator", "state_in")),
             ("the orchestrator has written the grant", ("orchestrator", "grant_write_end")),
             ("the plant has the grant", ("plant", "grant_in")),
             ("the plant has a command", ("plant", "command_in")),
             ("the plant starts integrating step k", ("plant", "integrate_begin")),
             ("it integrates (physics; duration)", ("plant", "integrate_begin", "integrate_end")),
             ("it fills State{k+1} (Simbody kinematics, momentum; physics; duration)", ("plant", "fill_begin", "next_write_begin")),
             ("step period: the plant writes State{k+1}", ("plant", "next_write_begin"))]
    table = []
    for what, key in rows:
        cells = []
        for flag in ("", "--pin-cpus"):
            for i in (0, 1):
                cells.append(span(key[0], key[1], key[2], i, flag) if len(key) == 3 else at(key[0], key[1], i, flag))
        table.append("| %s | %s |" % (what, " | ".join("%.1f" % x for x in cells)))
    table = "\n".join(table)

    replay_integrate = statistics.median(x[0] for x in alone_parts)
    replay_fill = statistics.median(x[1] for x in alone_parts)
    run_integrate = span("plant", "integrate_begin", "integrate_end")
    run_fill = span("plant", "fill_begin", "next_write_begin")
    to_integrate = at("plant", "integrate_begin")
    laws = sum(span("controller_" + c, "compute_begin", "compute_end") for c in controllers)
    slowdown = run_integrate + run_fill - replay_integrate - replay_fill
    met = overhead_pinned_us <= 3 * rts
    grant_slack = to_integrate + run_integrate - at("plant", "grant_in")
    grant_sentence = (f"""The
grant is off it: the plant's listener has it {grant_slack:.0f} us before the integration ends (medians), and the
plant integrates step k as soon as the commands are in, needing the grant only to publish
State{{k+1}}.""" if grant_slack > 0 else f"""The
grant is off it too: the orchestrator has written it {at("orchestrator", "grant_write_end"):.0f} us after the plant started
writing, during the integration. It waits in the plant's socket for the plant's one receive thread,
which is integrating, and reading it afterwards takes {-grant_slack:.0f} us (medians).""")
    c0 = "controller_" + controllers[0] if controllers else None
    state_write = at("plant", "write_end")
    bare_state = statistics.median(x["state_write_us"] for x in bare_writes) if bare_writes else float("nan")
    bare_command = statistics.median(x["command_write_us"] for x in bare_writes) if bare_writes else float("nan")
    command_write = at(c0, "write_end") - at(c0, "compute_end") if c0 else float("nan")
    def median_of(runs, key):
        v = [r[key] for r in runs if key in r]
        return statistics.median(v) if v else float("nan")

    quiet_us = statistics.median(x["us_per_step"] for x in quiet) if quiet else float("nan")
    beside_us = statistics.median(x["us_per_step"] for x in beside) if beside else float("nan")
    beside_reps = ", ".join("%.0f/%.0f" % (q["us_per_step"], b["us_per_step"]) for q, b in zip(quiet, beside))
    who = ["plant"] + ["controller_" + c for c in controllers] + ["orchestrator"]
    cpu_rows = []
    for w in who:
        cpu_rows.append("| %s | %.0f | %.0f |" % (w.replace("_", " "), median_of(cpu_use[""], w), median_of(cpu_use["--pin-cpus"], w)))
    period_default, period_pinned = 1e6 / m, 1e6 / mp
    cpu_rows.append("| all processes, as a share of %d cores over a step | %.0f %% | %.0f %% |" % (
        cpus, 100 * sum(median_of(cpu_use[""], w) for w in who) / (cpus * period_default),
        100 * sum(median_of(cpu_use["--pin-cpus"], w) for w in who) / (cpus * period_pinned)))
    cpu_table = "\n".join(cpu_rows)
    def med(v):
        v = list(v)
        return statistics.median(v) if v else float("nan")
    sk_spin = med(x["overhead_us"] for x in skel_spin)
    sk_phys = med(x["overhead_us"] for x in skel_physics)
    sk_phys_in = med(x["physics_in_loop_us"] for x in skel_physics)
    sk_phys_alone = med(x["work_us"] for x in skel_physics)
    sk_spin_reps = ", ".join("%.0f" % x["overhead_us"] for x in skel_spin)
    sk_phys_reps = ", ".join("%.0f" % x["overhead_us"] for x in skel_physics)
    middleware = to_integrate - laws
    rest = overhead_pinned_us - middleware - laws - slowdown
    tail = at("plant", "next_write_begin", 1) - at("plant", "next_write_begin", 0)
    co_run = beside_us - quiet_us
    co_run = 0.0 if abs(co_run) < 0.5 else co_run  # no "-0"
    verdict = f"""
**Why the target is {'met' if met else 'not met'} here.** With `--pin-cpus` a step's critical path is
the plant's write of State{{k}}, the controller's answer and the command's way back: the plant
starts integrating {to_integrate:.0f} us after it starts writing (median), of which {laws:.0f} us are
control law; the rest, {middleware:.0f} us, is middleware, {middleware / rts:.1f} round trips (b). {grant_sentence}
So the {overhead_pinned_us:.0f} us of overhead per step are, in us (medians of the traces and of (a), so
they add up only roughly):

| part | us per step | x round trip (b) |
|---|---|---|
| middleware on the critical path: the two writes, two wake-ups, taking the samples, the plant's checks | {middleware:.0f} | {middleware / rts:.1f} |
| the control law | {laws:.0f} | {laws / rts:.1f} |
| the physics running slower than in (a): integrating and filling a State take {run_integrate:.0f} + {run_fill:.0f} us in the run, {replay_integrate:.0f} + {replay_fill:.0f} us in (a) | {slowdown:.0f} | {slowdown / rts:.1f} |
| the rest: the slow steps (the overhead comes from the mean step, the parts above from medians, and the mean step period in the traces is {tail:.0f} us longer than the median), the grant read after the integration, bookkeeping | {rest:.0f} | {rest / rts:.1f} |

- **Each write costs about as much as a whole ping-pong hop.** Writing State{{k}} to its
  {len(controllers) + 1} readers takes {state_write:.0f} us, and writing Command{{k}} to its 2 readers
  (plant and orchestrator) takes {command_write:.0f} us: one unicast datagram per reader, as the shipped
  configuration has no multicast. The same writes with no reader matched take {bare_state:.1f} and
  {bare_command:.1f} us (`ffsr-wire-bench`: our conversion and Cyclone's serialisation), so nearly all of
  it is the sends and the wake-ups of the readers. A one-way `ddsperf` hop (1 KiB, one reader) takes {same_cpu:.1f} us
  between two processes on one core and {cross_cpu:.1f} us between two cores, and that includes the
  reader's side. A step's two hops then cost the receiving side again: taking and converting the
  sample, and for the plant its checks and the checkpoint. It starts integrating
  {to_integrate - at("plant", "command_in"):.0f} us after its listener has the command.
- **The physics runs slower in the run{'' if beside_us - quiet_us > 0.5 * slowdown else ", and not because the other core is busy"}.** (c): the plant
  alone on CPU 0 takes {quiet_us:.0f} us per step with the other CPU idle and {beside_us:.0f} us while a bare
  `ddsperf` ping-pong runs on CPU 1 (per repetition, idle/busy: {beside_reps}): {co_run:.0f} us
  of the {slowdown:.0f}. The rest happens on the plant's own core, which in the run also sends State
  (including the receivers' side of the kernel's loopback path), receives the commands and the
  grant, and switches threads for them. Context switches are dear on this virtual machine: perf puts
  the kernel's `pvm_irq_enable` on top of every process's profile. Which cache or TLB effect
  slows the physics after them is not measured here.

**The floor the protocol sets here.** The skeleton lockstep (s) passes the step's samples between
three processes placed as `--pin-cpus` places them, with the same topics, QoS and samples, and
does nothing else: no control law, no checks, no recording. Its overhead is {sk_spin:.0f} us per step,
**{sk_spin / rts:.1f} round trips**, with a spin as the plant's work. With the real physics as the work (s') it is
{sk_phys:.0f} us, **{sk_phys / rts:.1f} round trips**: the physics takes {sk_phys_in:.0f} us per step inside that loop against {sk_phys_alone:.0f} us alone in
the same process. So the protocol's own messages, with the wake-ups they cost on this 2-vCPU
virtual machine, take {sk_phys / rts:.1f} of the 3 round trips the target allows before any of our
processes' work. With the control law on the critical path, which the overhead's definition counts,
that floor is {sk_phys + laws:.0f} us, **{(sk_phys + laws) / rts:.1f} round trips**. Our run adds {overhead_pinned_us - sk_phys:.0f} us to (s'): the control
law ({laws:.0f} us), the checks and conversions on every sample, and the orchestrator's recording on the
controller's core.
""" if not met else ""
    # The targets (issue 15), each a ratio of quantities measured in the same repetition.
    def ratio_row(what, limit, per_rep, at_most=True, fmt="%.2f", bound=()):
        """A target's row; `bound`: per repetition, the best value the protocol alone allows,
        from the skeleton (s) of the same repetition (nothing for a target it does not bound)."""
        per_rep = [x for x in per_rep if x == x]
        bound = [x for x in bound if x == x]
        value = statistics.median(per_rep) if per_rep else float("nan")
        ok = (value <= limit) if at_most else (value >= limit)
        b = statistics.median(bound) if bound else float("nan")
        b_ok = (b <= limit) if at_most else (b >= limit)
        b_cell = ("%s (%s)" % (fmt % b, ", ".join(fmt % x for x in bound))) if bound else "—"
        verdict = "met" if ok else ("**missed**; the bound is beyond the limit" if bound and not b_ok else "**missed**")
        return ("| %s | %s %s | **%s** | %s | %s | %s |" % (what, "<=" if at_most else ">=", fmt % limit, fmt % value,
                                                            ", ".join(fmt % x for x in per_rep), b_cell, verdict), ok)

    us_a = [1e6 / x for x in alone]
    c0_id = controllers[0] if controllers else ""
    def law_of(t):  # the first controller's law, median of a run's trace (us)
        w = "controller_" + c0_id
        return t[(w, "compute_end")][0] - t[(w, "compute_begin")][0] if (w, "compute_end") in t and (w, "compute_begin") in t else float("nan")
    laws_rep = [law_of(t) for t in traces[""]]
    targets = [
        ratio_row("(a)/(a0): plant alone vs the bare integration", 1.15, [x / y for x, y in zip(us_a, bare)]),
        ratio_row("(i)/(a): in one process vs the plant alone", 1.15, [1e6 / x / y for x, y in zip(inproc, us_a)],
                  bound=[(y + w["law_us"]) / y for y, w in zip(us_a, bare_writes)]),
        ratio_row("(m')/(a): separate processes, `--pin-cpus`, vs the plant alone", 1.6, [1e6 / x / y for x, y in zip(pinned, us_a)],
                  bound=[(k["period_us"] + l) / k["work_us"] for k, l in zip(skel_physics, laws_rep)]),
        ratio_row("(m)/(a): separate processes, default placement, vs the plant alone", 2.0, [1e6 / x / y for x, y in zip(multi, us_a)],
                  bound=[(k["period_us"] + l) / k["work_us"] for k, l in zip(skel_default, laws_rep)]),
        ratio_row("orchestrator CPU per step, default placement [us]", 25, [c.get("orchestrator", float("nan")) for c in cpu_use[""]], fmt="%.0f",
                  bound=[k["cpu"].get("orchestrator", float("nan")) for k in skel_default]),
        ratio_row("orchestrator CPU per step, `--pin-cpus` [us]", 25, [c.get("orchestrator", float("nan")) for c in cpu_use["--pin-cpus"]], fmt="%.0f",
                  bound=[k["cpu"].get("orchestrator", float("nan")) for k in skel_physics]),
    ]
    for c in controllers:
        w = "controller_" + c
        # Its process's CPU per step less its law's (the law's thread CPU clock, so that time
        # it spent preempted counts in neither).
        extra = [cu.get(w, float("nan")) - lc.get(w, float("nan")) for cu, lc in zip(cpu_use[""], law_cpu[""])]
        targets.append(ratio_row(f"controller {c}: CPU per step beyond its control law's CPU, default placement [us]", 15, extra, fmt="%.0f",
                                 bound=[k["cpu"].get(c, float("nan")) for k in skel_default]))
    if mission_multi:
        targets.append(ratio_row("mission `configs/ch5_mission.json`: real-time factor, separate processes", 4, mission_multi, False, "%.1f",
                                 bound=mission_bound))
        targets.append(ratio_row("mission: real-time factor, in one process (`--in-process`)", 8, mission_inproc, False, "%.1f"))
    for k in shadow_counts:
        targets.append(ratio_row(f"{k} shadow controller{'s' if k > 1 else ''}: added step time per shadow, as a share of the step without (default placement)",
                                 0.10, [(x / y - 1) / k for x, y in zip(shadow_period[k], shadow_period[0])],
                                 bound=[(sk["period_us"] - s0["period_us"]) / k / y for sk, s0, y in zip(skel_shadow[k], skel_default, shadow_period[0])]))
    targets.append(ratio_row("arm of 7 vs 3 links: plant alone, cost ratio (linear: 7/3)", 7 / 3, [x / y for x, y in zip(arm_alone[7], arm_alone[3])]))
    targets.append(ratio_row("arm of 7 vs 3 links: separate processes, step ratio (linear: 7/3)", 7 / 3, [x / y for x, y in zip(arm_multi[7], arm_multi[3])]))
    target_table = "\n".join(r for r, ok in targets)
    def skel_row(what, runs):
        if not runs:
            return ""
        return "| %s | %.0f | %s | %.0f | %s |" % (
            what, med(k["period_us"] for k in runs), ", ".join("%.0f" % k["period_us"] for k in runs), med(k["work_us"] for k in runs),
            ", ".join("%s %.0f" % (w.replace("_", " "), med(k["cpu"].get(w, float("nan")) for k in runs)) for w in runs[0]["cpu"]))
    skeleton_rows = "" if not skel_physics else "\n".join(
        ["The skeletons behind the bounds (medians; CPU time per step of each process, user + system, all threads):", "",
         "| skeleton (scenario's physics as the plant's work) | period [us] | repetitions | physics alone [us] | CPU per step [us] |",
         "|---|---|---|---|---|",
         skel_row("default scenario, placed as `--pin-cpus`", skel_physics),
         skel_row("default scenario, default placement", skel_default)] +
        [skel_row("default scenario, default placement, %d shadow%s" % (k, "" if k == 1 else "s"), skel_shadow[k]) for k in shadow_counts] +
        [skel_row("mission, default placement, as in its phase %s (%d active, %d in shadow (the failover standby), %d taking no part)" % (
            mission_spec["phases"][i]["name"], na, ns, len(mission_spec["controllers"]) - na - ns), skel_mission[(na, ns)])
         for (na, ns), i in sorted(mission_kinds.items(), key=lambda x: x[1]) if skel_mission.get((na, ns))])
    met_count = sum(ok for r, ok in targets)
    scaling_rows = "\n".join(
        ["| default scenario, %d shadow controller%s (`ffsr run`) | %.0f us/step | %s |" % (
            k, "" if k == 1 else "s", statistics.median(shadow_period[k]), ", ".join("%.0f" % x for x in shadow_period[k]))
         for k in [0] + shadow_counts] +
        ["| arm of %d links (`configs/pd_reach.json` variant): plant alone / `ffsr run` | %.0f / %.0f us/step | %s |" % (
            n, statistics.median(arm_alone[n]), statistics.median(arm_multi[n]),
            ", ".join("%.0f/%.0f" % xy for xy in zip(arm_alone[n], arm_multi[n]))) for n in arm_links] +
        (["| mission `configs/ch5_mission.json` (1 kHz): real-time factor separate processes / in one process | %.1f / %.1f | %s |" % (
            statistics.median(mission_multi), statistics.median(mission_inproc),
            ", ".join("%.1f/%.1f" % xy for xy in zip(mission_multi, mission_inproc)))] if mission_multi else []))

    def row(label, rates, med):
        return "| %s | %.0f steps/s (%.0f us/step) | %s |" % (label, med, 1e6 / med, ", ".join("%.0f" % x for x in rates))
    text = f"""# Performance: lockstep overhead

Measured by `python3 scripts/benchmark.py {'--quick' if a.quick else '--reps %d' % a.reps}` (scenario `{os.path.relpath(a.scenario, ROOT)}`,
{s['steps']} steps of {s['dt_s']} s, {processes} processes) on this project's CI machine kind ({cpus} cores,
{uname}). All measurements are interleaved in the same run so that they share the machine's load. The
machine is shared and noisy: the figures are medians of {a.reps} repetitions, and only their ratios
mean much.

## Targets

Each target is a ratio of two quantities measured in the same repetition; the value is the median
of the repetitions' ratios. {met_count} of {len(targets)} met.

The bound is the best value the protocol alone allows on this machine, measured in the same
repetition by the skeleton lockstep (s) (`ffsr-wire-bench --skeleton`: the same processes, topics,
QoS and samples, each process answering at once; no control law, no checks, no recording):
- (i)/(a): the plant alone plus the control law (timed alone and warm by `ffsr-wire-bench`), over
  the plant alone: a step in one process does both, one after the other.
- (m')/(a) and (m)/(a): the skeleton's step with the scenario's physics, plus the control law, over
  the same physics alone in the skeleton's process; placed as the run is.
- the CPU rows: the skeleton's orchestrator and controller, which only take the samples and answer.
- the mission: its skeleton phase by phase (its plant, and its six controllers as each phase has them: the
  active ones answering, the failover standby answering in shadow, the others taking no part and sent no
  State), one skeleton per kind of phase; 1 ms over the mean of their periods, weighted by the steps of
  each phase in the same repetition's mission run.
- the shadows: what each skeleton shadow (answering every State) adds to the skeleton's step, as
  a share of the real step without shadows.

| target | limit | measured | repetitions | bound (repetitions) | |
|---|---|---|---|---|---|
{target_table}

{skeleton_rows}

## Measurements

| what | median | all repetitions |
|---|---|---|
{row("(a0) the bare integration: Simbody's integrator stepping under the same torques, no State filled (`ffsr-plant --replay --bare`)", [1e6 / x for x in bare], 1e6 / statistics.median(bare))}
{scaling_rows}
{row("(m) scenario as separate processes over DDS (`ffsr run`; untraced, as every rate here: a traced twin of each run gives the tables below)", multi, m)}
{row("(m') the same with `ffsr run --pin-cpus` (plant alone on one core; controllers and a nice-19 orchestrator on the other)", pinned, mp)}
{row("(a) Simbody plant alone, no middleware, same torques (`ffsr-plant --replay`)", alone, pa)}
| (c) the plant alone as (a), pinned to CPU 0: other CPUs idle / a `ddsperf` ping-pong on CPU 1 | {quiet_us:.0f} / {beside_us:.0f} us/step | {beside_reps} |
{row("(i) the same scenario in one process, no middleware (`ffsr run --in-process`, same state log)", inproc, statistics.median(inproc))}
| (s) skeleton lockstep (`ffsr-wire-bench --skeleton`, placed as `--pin-cpus`): the step's messages only, the plant spinning 120 us; overhead = period − 120 us | {sk_spin:.0f} us = {sk_spin / rts:.1f}x (b) | {sk_spin_reps} |
| (s') the same with the scenario's Simbody physics as the plant's work; overhead = period − the same physics alone | {sk_phys:.0f} us = {sk_phys / rts:.1f}x (b) | {sk_phys_reps} |
| (b) `ddsperf` reliable ping-pong round trip, 12 B | {rts:.1f} us | {', '.join('%.1f' % x for x in rt_small)} |
| (b') `ddsperf` reliable ping-pong round trip, 1 KiB (a State sample is about that size) | {rtl:.1f} us | {', '.join('%.1f' % x for x in rt_state)} |

**Lockstep overhead per step** = 1/(m) − 1/(a):
- default placement: **{overhead_us:.0f} us** (per repetition {', '.join('%.0f' % x for x in per_rep)} us), that is
  **{overhead_us / rts:.1f}x** the 12-byte round trip and {overhead_us / rtl:.1f}x the 1 KiB one;
- with `--pin-cpus`: **{overhead_pinned_us:.0f} us** (per repetition {', '.join('%.0f' % x for x in per_rep_pinned)} us), that is
  **{overhead_pinned_us / rts:.1f}x** the 12-byte round trip and {overhead_pinned_us / rtl:.1f}x the 1 KiB one.

Target: at most 3x. {'Met with --pin-cpus.' if met else 'Not met: see below.'}

The replayed plant reproduces every run's state log bit for bit: the script checks that the sum of
the kinetic energy over all steps is identical. So (a) does exactly the physics work of (m). (i)
gives the same state log as (m), checked by its sha256, and so does (m').

## Where a step's time goes

Every process keeps a per-step trace (`FFSR_TRACE=DIR ffsr run ...`). Each process writes
`DIR/<id>.csv` on the steady clock, which the processes of one host share. The table gives offsets
from the moment the plant starts writing State{{k}}, taking the first occurrence in each step. It
shows medians over the repetitions of each run's median and mean, in us:

| event of step k | default, median | default, mean | `--pin-cpus`, median | `--pin-cpus`, mean |
|---|---|---|---|---|
{table}

The plant integrates step k once it holds every command the assignment of State{{k}} names. It
publishes State{{k+1}} once it also holds the grant. A grant that names other sources (a fault
declared meanwhile) takes the step back, and the plant integrates it again
(`PlantModel::checkpoint`/`restore`). Either way the integrator restarts at t_k whenever the
grant's sources differ from the expected ones, so the state log does not depend on which came
first.

In the default placement the scheduler often puts the controller on the core where the
orchestrator is busy with the same State, and the orchestrator, woken by the controller's command,
preempts it before the command has reached the plant. `--pin-cpus` avoids both. It is not the
default: several runs sharing a machine (a sweep) would all pin their plants to the same core.

CPU time per step of each process (user + system, all threads; from the traces' samples of the
process CPU clock), medians over the repetitions, in us:

| process | default | `--pin-cpus` |
|---|---|---|
{cpu_table}
{verdict}"""
    with open(a.out, "w") as f:
        f.write(text)
    print(text)
    print("targets:\n" + target_table)


if __name__ == "__main__":
    main()
