#!/usr/bin/env python3
"""Lockstep overhead benchmark (a script, not a test: the machine is shared and noisy).

In one run, interleaved so that all three see the same machine load:
  (m) the scenario as separate processes over DDS (ffsr run), steps per second;
  (a) the Simbody plant alone, no middleware, replaying the torques run (m) applied, so it
      does the same physics work (ffsr-plant --replay); its final state is checked to be
      bit-identical to the run's;
  (b) ddsperf ping-pong round trip on the same DDS configuration.
The lockstep overhead per step is 1/(m) - 1/(a), reported as a multiple of (b).
Writes docs/performance.md. Usage: scripts/benchmark.py [--bin build/bin] [--scenario S] [--reps N]
"""
import argparse
import csv
import json
import os
import re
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


TIMING_FIELDS = [  # FFSR_PLANT_TIMING columns, in step order
    ("snapshot_ns", "the plant fills State{k} (Simbody kinematics, momentum; physics work)"),
    ("write_ns", "the plant's dds_write of State{k} to its readers"),
    ("grant_after_ns", "from the end of that write to the orchestrator's grant"),
    ("last_command_after_ns", "from the end of that write to the last controller command"),
    ("its_compute_ns", "of which the controller's control law (compute_ns in its Command)"),
    ("integrate_ns", "the plant integrates step k (physics work)"),
]


def plant_timing(path):
    """Per-step medians and means [us] of the plant's trace, and the median step period."""
    with open(path) as f:
        rows = list(csv.DictReader(f))[5:]  # the first steps include warm-up
    out = {}
    for k, _ in TIMING_FIELDS:
        v = [int(r[k]) / 1e3 for r in rows if int(r[k]) >= 0]
        out[k] = (statistics.median(v), statistics.mean(v))
    pub = [int(r["published_ns"]) for r in rows]
    per = [(b - a) / 1e3 for a, b in zip(pub, pub[1:])]
    out["period"] = (statistics.median(per), statistics.mean(per))
    return out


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

    multi, alone, rt_small, rt_state, traces, inproc = [], [], [], [], [], []
    for rep in range(a.reps):
        out = os.path.join(work, "run%d" % rep)
        trace = os.path.join(work, "plant_timing%d.csv" % rep)
        r = sh([os.path.join(a.bin, "ffsr"), "run", a.scenario, "--out", out, "--quiet"],
               env=dict(env, FFSR_PLANT_TIMING=trace))
        traces.append(plant_timing(trace))
        s = json.load(open(os.path.join(out, "summary.json")))
        if s["end_reason"] != "completed":
            sys.exit("benchmark run did not complete:\n" + r.stdout)
        multi.append(s["steps"] / s["wall_time_s"])
        r = sh([os.path.join(a.bin, "ffsr-plant"), "--scenario", a.scenario, "--replay", os.path.join(out, "state.csv")])
        b = json.loads(r.stdout.strip().splitlines()[-1])
        if b["steps"] != s["steps"] or abs(b["checksum"] - kinetic_energy_sum(os.path.join(out, "state.csv"))) != 0:
            sys.exit("the replayed plant does not reproduce the run bit for bit: %s" % r.stdout)
        alone.append(b["steps_per_s"])
        ip = os.path.join(work, "in_process%d" % rep)
        sh([os.path.join(a.bin, "ffsr"), "run", a.scenario, "--out", ip, "--quiet", "--in-process"], env=env)
        si = json.load(open(os.path.join(ip, "summary.json")))
        if si["state_log_sha256"] != s["state_log_sha256"]:
            sys.exit("the in-process run's state log differs from the multi-process run's")
        inproc.append(si["steps"] / si["wall_time_s"])
        rt_small.append(ddsperf_round_trip_us(12, 4, env))
        rt_state.append(ddsperf_round_trip_us(1024, 4, env))
        print("rep %d: multi-process %.0f steps/s, plant alone %.0f steps/s, ddsperf RT %.1f us (12 B) %.1f us (1 KiB)"
              % (rep, multi[-1], alone[-1], rt_small[-1], rt_state[-1]), flush=True)

    m, pa = statistics.median(multi), statistics.median(alone)
    rts, rtl = statistics.median(rt_small), statistics.median(rt_state)
    overhead_us = 1e6 / m - 1e6 / pa
    per_rep = [1e6 / x - 1e6 / y for x, y in zip(multi, alone)]
    uname = sh(["uname", "-srm"]).stdout.strip()
    med = lambda k, i: statistics.median(t[k][i] for t in traces)
    breakdown = "\n".join("| %s | %.1f | %.1f |" % (what, med(k, 0), med(k, 1)) for k, what in TIMING_FIELDS)
    cpus = os.cpu_count()
    w = med("write_ns", 0)
    verdict = "" if overhead_us <= 3 * rts else f"""
**Why the target is not met here.** The plant's write of one State to its two readers alone
takes {w:.0f} us (median), {w / rts:.1f} round trips: a reliable sample goes out as one unicast
datagram per matched reader (the shipped configuration has no multicast), so each send with
the wake-up of its reader costs about {w / 2:.0f} us here, {w / 2 / rts:.1f} of a whole ping-pong. The critical path of a
step holds four such sends (State to the controller and the orchestrator, the command to the
plant and the orchestrator) against the ping-pong's two, plus the control law and both
processes' (de)serialisation, before any contention for the {cpus} cores. What would cut it:
multicast on loopback (one send for both State readers), the orchestrator reading the applied
commands from the next State instead of the Command topic (one send per command), or a shared
memory transport.
"""
    text = f"""# Performance: lockstep overhead

Measured by `python3 scripts/benchmark.py --reps {a.reps}` (scenario `{os.path.relpath(a.scenario, ROOT)}`,
{s['steps']} steps of {s['dt_s']} s) on this project's CI machine kind ({cpus} cores, {uname}), all
three measurements interleaved in the same run so that they share the machine's load. The machine
is shared and noisy: the figures are medians of {a.reps} repetitions, and only their ratios mean
much.

| what | median | all repetitions |
|---|---|---|
| (m) scenario as separate processes over DDS (`ffsr run`) | {m:.0f} steps/s ({1e6 / m:.0f} us/step) | {', '.join('%.0f' % x for x in multi)} |
| (a) Simbody plant alone, no middleware, same torques (`ffsr-plant --replay`) | {pa:.0f} steps/s ({1e6 / pa:.0f} us/step) | {', '.join('%.0f' % x for x in alone)} |
| (i) the same scenario in one process, no middleware (`ffsr run --in-process`, same state log) | {statistics.median(inproc):.0f} steps/s ({1e6 / statistics.median(inproc):.0f} us/step) | {', '.join('%.0f' % x for x in inproc)} |
| (b) `ddsperf` reliable ping-pong round trip, 12 B | {rts:.1f} us | {', '.join('%.1f' % x for x in rt_small)} |
| (b') `ddsperf` reliable ping-pong round trip, 1 KiB (a State sample is about that size) | {rtl:.1f} us | {', '.join('%.1f' % x for x in rt_state)} |

**Lockstep overhead per step** = 1/(m) − 1/(a) = **{overhead_us:.0f} us** (per repetition:
{', '.join('%.0f' % x for x in per_rep)} us), that is **{overhead_us / rts:.1f}x** the 12-byte round trip
and **{overhead_us / rtl:.1f}x** the 1 KiB one. Target: at most 3x. {'Met.' if overhead_us <= 3 * rts else 'Not met: see below.'}

The replayed plant reproduces every run's state log bit for bit (checked by the script: the sum of
the kinetic energy over all steps is identical), so (a) does exactly the physics work of (m) and the
difference is the middleware and the protocol: per step, State to the controllers and the
orchestrator, Command and Grant back to the plant (one round trip on the critical path), plus the
controllers' control laws, the orchestrator's guard evaluation and recording, and the context
switches of {3 + 2} processes on {cpus} cores.

## Where a step's time goes

The plant's own per-step trace (`FFSR_PLANT_TIMING=FILE ffsr run ...`, steady clock, one row per
step) in the same runs; medians over the repetitions of each run's median and mean, in us:

| part of step k | median | mean |
|---|---|---|
{breakdown}
| step period (State{{k}} to State{{k+1}}) | {med("period", 0):.1f} | {med("period", 1):.1f} |

The plant waits for both the grant and the commands, which are computed in parallel; the
longer of the two waits, plus the write, is the middleware's share of a step. A reliable
ping-pong between two idle processes is (b); a step needs one such round trip from the
plant to the slower of its two answerers, with a third process (the other answerer)
competing for the same {cpus} cores, and the means carry the tail of every wake-up that lands
on a busy core.
{verdict}"""
    with open(a.out, "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
