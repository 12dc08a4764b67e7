#!/usr/bin/env python3
"""Compares two builds of ffsr on one scenario, in alternating runs so that both share the
machine's load: per run, the step period and each process's CPU time per step (user + system, all
threads, from the per-step traces' samples of the process CPU clock), and the state log's sha256,
which must be the same for both builds (the speed work changes no result).

  python3 scripts/compare_builds.py OLD_BIN NEW_BIN [--scenario FILE] [--reps N] [--in-process]

OLD_BIN and NEW_BIN are build/bin folders (e.g. a worktree's at an earlier commit). Prints one
line per run, then the medians side by side. docs/performance.md quotes its output."""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile

from benchmark import cpu_per_step  # scripts/benchmark.py, beside this script

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(bin_dir, scenario, work, extra):
    trace = os.path.join(work, "trace")
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(trace)
    env = dict(os.environ, FFSR_TRACE=trace)
    env.setdefault("CYCLONEDDS_URI", "file://" + os.path.join(ROOT, "configs", "dds", "localhost.xml"))
    out = os.path.join(work, "run")
    r = subprocess.run([os.path.join(bin_dir, "ffsr"), "run", scenario, "--out", out, "--quiet", "--no-plot", "--force"] + extra,
                       env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        s = json.load(open(os.path.join(out, "summary.json")))
    except (OSError, ValueError):
        sys.exit("%s left no summary:\n%s" % (bin_dir, r.stdout))
    if s["end_reason"] != "completed":
        sys.exit("%s: the run did not complete (%s)" % (bin_dir, s["end_reason"]))
    return 1e6 * s["wall_time_s"] / s["steps"], cpu_per_step(trace), s["state_log_sha256"]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old")
    p.add_argument("new")
    p.add_argument("--scenario", default=os.path.join(ROOT, "configs", "ch4_setpoint_avsc.json"))
    p.add_argument("--reps", type=int, default=4)
    p.add_argument("--in-process", action="store_true")
    a = p.parse_args()
    extra = ["--in-process"] if a.in_process else []
    work = tempfile.mkdtemp(prefix="compare_builds_")
    results = {"old": [], "new": []}
    shas = set()
    for i in range(a.reps):
        for tag in ("old", "new"):
            period, cpu, sha = run(getattr(a, tag), a.scenario, os.path.join(work, tag), extra)
            shas.add(sha)
            results[tag].append((period, cpu))
            print("%s %d: %.0f us/step  %s" % (tag, i, period, "  ".join("%s %.0f" % kv for kv in sorted(cpu.items()))), flush=True)
    shutil.rmtree(work, ignore_errors=True)
    if len(shas) != 1:
        sys.exit("the two builds give different state logs: %s" % sorted(shas))
    print("\nmedians (us per step), old -> new; state log %s in every run" % next(iter(shas))[:16])
    print("  step period: %.0f -> %.0f" % tuple(statistics.median(x[0] for x in results[t]) for t in ("old", "new")))
    def median_cpu(tag, who):  # over the runs whose trace has that process's samples
        v = [x[1][who] for x in results[tag] if who in x[1]]
        return (statistics.median(v), len(v)) if v else (float("nan"), 0)
    for who in sorted(set().union(*(x[1] for x in results["old"] + results["new"]))):
        (old, n_old), (new, n_new) = median_cpu("old", who), median_cpu("new", who)
        print("  %s CPU: %.0f -> %.0f%s" % (who, old, new, "" if n_old == n_new == a.reps else
                                            " (runs with samples: %d and %d)" % (n_old, n_new)))


if __name__ == "__main__":
    main()
