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
Every process's FFSR_TRACE step trace says where a step's time goes.
The lockstep overhead per step is 1/(m) - 1/(a), reported as a multiple of (b).
Writes docs/performance.md. Usage: scripts/benchmark.py [--bin build/bin] [--scenario S] [--reps N]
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


def replay(bin_dir, scenario, state_csv, cpu=None):
    """ffsr-plant --replay: its JSON result line."""
    r = sh(on_cpu(cpu) + [os.path.join(bin_dir, "ffsr-plant"), "--scenario", scenario, "--replay", state_csv])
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


def skeleton(bin_dir, scenario, env, physics, steps=3000):
    """One skeleton lockstep run: the plant's JSON line (period, work, overhead, us)."""
    exe = os.path.join(bin_dir, "ffsr-wire-bench")
    rid = "skeleton_%d_%d" % (os.getpid(), int(time.time() * 1000) % 100000000)
    pin = on_cpu if os.cpu_count() > 1 else (lambda c: [])
    base = [exe, "--scenario", scenario, "--run-id", rid, "--skeleton"]
    others = [subprocess.Popen(["nice", "-n", "19"] + pin(1) + base + ["orchestrator"], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
              subprocess.Popen(pin(1) + base + ["controller"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    r = sh(pin(0) + base + ["plant", "--steps", str(steps)] + (["--physics"] if physics else ["--work-us", "120"]),
           env=env, timeout=120)
    for p in others:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
    return json.loads(r.stdout.strip().splitlines()[-1])


def ddsperf_one_way_us(size, seconds, env, ping_cpu, pong_cpu):
    """Median one-way latency with ping and pong pinned to the given CPUs."""
    pong = start_pong(seconds + 2, env, pong_cpu)
    out = sh(on_cpu(ping_cpu) + ["ddsperf", "-D", str(seconds), "ping", "size", str(size)], env=env).stdout
    pong.wait()
    halves = [float(m) for m in re.findall(r"size \d+ mean [\d.]+us min [\d.]+us 50% ([\d.]+)us", out)]
    return statistics.median(halves[1:]) if len(halves) >= 2 else float("nan")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--bin", default=os.path.join(ROOT, "build", "bin"))
    p.add_argument("--scenario", default=os.path.join(ROOT, "configs", "ch4_setpoint_avsc.json"))
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--out", default=os.path.join(ROOT, "docs", "performance.md"))
    a = p.parse_args()
    env = dict(os.environ)
    env.setdefault("CYCLONEDDS_URI", "file://" + os.path.join(ROOT, "configs", "dds", "localhost.xml"))
    work = os.path.join(ROOT, "results", "benchmark")
    os.makedirs(work, exist_ok=True)

    multi, pinned, alone, alone_parts, rt_small, rt_state, inproc, bare_writes = [], [], [], [], [], [], [], []
    quiet, beside = [], []  # (c): the replay pinned to CPU 0, other CPUs idle / CPU 1 busy with a ping-pong
    skel_spin, skel_physics = [], []  # (s)
    traces = {"": [], "--pin-cpus": []}
    cpu_use = {"": [], "--pin-cpus": []}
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
            rates.append(s["steps"] / s["wall_time_s"])
            if flag and s["state_log_sha256"] != sha_default:
                sys.exit("the --pin-cpus run's state log differs from the default run's")
            sha_default = s["state_log_sha256"]
        b = replay(a.bin, a.scenario, os.path.join(out, "state.csv"))
        if b["steps"] != s["steps"] or abs(b["checksum"] - kinetic_energy_sum(os.path.join(out, "state.csv"))) != 0:
            sys.exit("the replayed plant does not reproduce the run bit for bit: %s" % b)
        alone.append(b["steps_per_s"])
        alone_parts.append((b["integrate_us_per_step"], b["snapshot_us_per_step"]))
        ip = os.path.join(work, "in_process%d" % rep)
        sh([os.path.join(a.bin, "ffsr"), "run", a.scenario, "--out", ip, "--quiet", "--no-plot", "--in-process", "--force"], env=env)
        si = json.load(open(os.path.join(ip, "summary.json")))
        if si["state_log_sha256"] != s["state_log_sha256"]:
            sys.exit("the in-process run's state log differs from the multi-process run's")
        inproc.append(si["steps"] / si["wall_time_s"])
        if os.cpu_count() > 1:
            quiet.append(replay(a.bin, a.scenario, os.path.join(out, "state.csv"), 0))
            beside.append(replay_beside_pingpong(a.bin, a.scenario, os.path.join(out, "state.csv"), env, 1))
        skel_spin.append(skeleton(a.bin, a.scenario, env, False))
        skel_physics.append(skeleton(a.bin, a.scenario, env, True))
        w = sh([os.path.join(a.bin, "ffsr-wire-bench"), "--scenario", a.scenario], env=env)
        bare_writes.append(json.loads(w.stdout.strip().splitlines()[-1]))
        rt_small.append(ddsperf_round_trip_us(12, 4, env))
        rt_state.append(ddsperf_round_trip_us(1024, 4, env))
        print("rep %d: multi-process %.0f steps/s (--pin-cpus %.0f), plant alone %.0f steps/s, ddsperf RT %.1f us (12 B) %.1f us (1 KiB)"
              % (rep, multi[-1], pinned[-1], alone[-1], rt_small[-1], rt_state[-1]), flush=True)
    cpus = os.cpu_count()
    same_cpu = ddsperf_one_way_us(1024, 4, env, 0, 0)
    cross_cpu = ddsperf_one_way_us(1024, 4, env, 0, 1) if cpus > 1 else float("nan")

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
    bare_state = statistics.median(x["state_write_us"] for x in bare_writes)
    bare_command = statistics.median(x["command_write_us"] for x in bare_writes)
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
    sk_spin = statistics.median(x["overhead_us"] for x in skel_spin)
    sk_phys = statistics.median(x["overhead_us"] for x in skel_physics)
    sk_phys_in = statistics.median(x["physics_in_loop_us"] for x in skel_physics)
    sk_phys_alone = statistics.median(x["work_us"] for x in skel_physics)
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
    def row(label, rates, med):
        return "| %s | %.0f steps/s (%.0f us/step) | %s |" % (label, med, 1e6 / med, ", ".join("%.0f" % x for x in rates))
    text = f"""# Performance: lockstep overhead

Measured by `python3 scripts/benchmark.py --reps {a.reps}` (scenario `{os.path.relpath(a.scenario, ROOT)}`,
{s['steps']} steps of {s['dt_s']} s, {processes} processes) on this project's CI machine kind ({cpus} cores,
{uname}). All measurements are interleaved in the same run so that they share the machine's load. The
machine is shared and noisy: the figures are medians of {a.reps} repetitions, and only their ratios
mean much.

| what | median | all repetitions |
|---|---|---|
{row("(m) scenario as separate processes over DDS (`ffsr run`)", multi, m)}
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


if __name__ == "__main__":
    main()
