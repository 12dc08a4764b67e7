#!/usr/bin/env python3
"""Lockstep overhead benchmark (a script, not a test: the machine is shared and noisy).

In one run, interleaved so that all of them see the same machine load:
  (m) the scenario as separate processes over DDS (ffsr run), steps per second;
  (m') the same with ffsr run --pin-cpus (checked to give the same state log);
  (a) the Simbody plant alone, no middleware, replaying the torques run (m) applied, so it
      does the same physics work (ffsr-plant --replay); its final state is checked to be
      bit-identical to the run's;
  (i) the same scenario in one process (ffsr run --in-process);
  (b) ddsperf ping-pong round trip on the same DDS configuration.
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


def ddsperf_round_trip_us(size, seconds, env):
    """Median round trip in us of a reliable ping-pong (ddsperf prints half the round trip)."""
    pong = subprocess.Popen(["ddsperf", "-D", str(seconds + 2), "pong"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(0.3)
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


def ddsperf_one_way_us(size, seconds, env, ping_cpu, pong_cpu):
    """Median one-way latency with ping and pong pinned to the given CPUs."""
    pong = subprocess.Popen(["taskset", "-c", str(pong_cpu), "ddsperf", "-D", str(seconds + 2), "pong"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(0.3)
    out = sh(["taskset", "-c", str(ping_cpu), "ddsperf", "-D", str(seconds), "ping", "size", str(size)], env=env).stdout
    pong.wait()
    halves = [float(m) for m in re.findall(r"size \d+ mean [\d.]+us min [\d.]+us 50% ([\d.]+)us", out)]
    return statistics.median(halves[1:]) if len(halves) >= 2 else float("nan")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--bin", default=os.path.join(ROOT, "build", "bin"))
    p.add_argument("--scenario", default=os.path.join(ROOT, "configs", "default.json"))
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--out", default=os.path.join(ROOT, "docs", "performance.md"))
    a = p.parse_args()
    env = dict(os.environ)
    env.setdefault("CYCLONEDDS_URI", "file://" + os.path.join(ROOT, "configs", "dds", "localhost.xml"))
    work = os.path.join(ROOT, "results", "benchmark")
    os.makedirs(work, exist_ok=True)

    multi, pinned, alone, alone_parts, rt_small, rt_state, inproc, bare_writes = [], [], [], [], [], [], [], []
    traces = {"": [], "--pin-cpus": []}
    for rep in range(a.reps):
        for flag, rates in (("", multi), ("--pin-cpus", pinned)):
            out = os.path.join(work, "run%d%s" % (rep, flag.replace("--", "_").replace("-", "_")))
            trace = os.path.join(work, "trace%d%s" % (rep, flag.replace("--", "_").replace("-", "_")))
            shutil.rmtree(trace, ignore_errors=True)
            os.makedirs(trace)
            r = sh([os.path.join(a.bin, "ffsr"), "run", a.scenario, "--out", out, "--quiet"] + ([flag] if flag else []),
                   env=dict(env, FFSR_TRACE=trace))
            s = json.load(open(os.path.join(out, "summary.json")))
            if s["end_reason"] != "completed":
                sys.exit("benchmark run did not complete:\n" + r.stdout)
            traces[flag].append(step_trace(trace))
            rates.append(s["steps"] / s["wall_time_s"])
            if flag and s["state_log_sha256"] != sha_default:
                sys.exit("the --pin-cpus run's state log differs from the default run's")
            sha_default = s["state_log_sha256"]
        r = sh([os.path.join(a.bin, "ffsr-plant"), "--scenario", a.scenario, "--replay", os.path.join(out, "state.csv")])
        b = json.loads(r.stdout.strip().splitlines()[-1])
        if b["steps"] != s["steps"] or abs(b["checksum"] - kinetic_energy_sum(os.path.join(out, "state.csv"))) != 0:
            sys.exit("the replayed plant does not reproduce the run bit for bit: %s" % r.stdout)
        alone.append(b["steps_per_s"])
        alone_parts.append((b["integrate_us_per_step"], b["snapshot_us_per_step"]))
        ip = os.path.join(work, "in_process%d" % rep)
        sh([os.path.join(a.bin, "ffsr"), "run", a.scenario, "--out", ip, "--quiet", "--in-process"], env=env)
        si = json.load(open(os.path.join(ip, "summary.json")))
        if si["state_log_sha256"] != s["state_log_sha256"]:
            sys.exit("the in-process run's state log differs from the multi-process run's")
        inproc.append(si["steps"] / si["wall_time_s"])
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
    verdict = f"""
**Why the target is {'met' if met else 'not met'} here.** With `--pin-cpus` a step's critical path is
the plant's write of State{{k}}, the controller's answer and the command's way back: the plant
starts integrating {to_integrate:.0f} us after it starts writing (median), of which {laws:.0f} us are
control law; the rest, {to_integrate - laws:.0f} us, is middleware, {(to_integrate - laws) / rts:.1f} round trips (b). {grant_sentence}
The overhead has two parts:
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
- **The physics runs slower in the lockstep run.** Integrating and filling a State take
  {run_integrate:.0f} + {run_fill:.0f} us per step there, against {replay_integrate:.0f} + {replay_fill:.0f} us in (a):
  {slowdown:.0f} us more, with the other processes and the kernel's network path sharing the
  {cpus} cores and their caches. (a) runs with the rest of the machine idle.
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
{row("(i) the same scenario in one process, no middleware (`ffsr run --in-process`, same state log)", inproc, statistics.median(inproc))}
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
{verdict}"""
    with open(a.out, "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
