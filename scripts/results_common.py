"""What scripts/ch4_results.py and scripts/ch5_results.py share: the plotting imports (numpy and
matplotlib from Debian's python3-numpy / python3-matplotlib; if the python3 found first lacks them,
the importing script re-runs itself under /usr/bin/python3), reading a run's CSV files and the metrics of its summary.json, running a
scenario afresh with `ffsr run --quiet`, and saving a figure for a results page."""
import csv
import json
import os
import subprocess
import sys
import time

try:
    import matplotlib
    import numpy as np
except ImportError:
    if os.path.exists("/usr/bin/python3") and os.path.realpath(sys.executable) != os.path.realpath("/usr/bin/python3"):
        os.execv("/usr/bin/python3", ["/usr/bin/python3"] + sys.argv)
    raise
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def config(name):
    """A shipped scenario, `configs/NAME` (".json" optional)."""
    with open(os.path.join(ROOT, "configs", name if name.endswith(".json") else name + ".json")) as f:
        return json.load(f)


def metric(summary, name, null=float("nan")):
    """A number the scenario's `metrics` declare, as the run wrote it into summary.json (evaluated
    from its state.csv by the run itself); `null` where the run reports none (e.g. not settled)."""
    if name not in summary.get("metrics", {}):
        raise RuntimeError("%s: no metric %s in its summary.json (run before its scenario declared it? run it afresh)"
                           % (summary.get("run_id"), name))
    v = summary["metrics"][name]
    return null if v is None else float(v)


def read_columns(path):
    """A `name {unit}` CSV file as columns: numpy floats (empty cells NaN), or strings."""
    with open(path) as f:
        rows = list(csv.reader(f))
    names = [x.split(" {")[0] for x in rows[0]]
    cols = {}
    for j, n in enumerate(names):
        vals = [r[j] for r in rows[1:]]
        try:
            cols[n] = np.array([float(v) if v != "" else np.nan for v in vals])
        except ValueError:
            cols[n] = np.array(vals)
    return cols


class Runner:
    """Runs scenarios afresh over the multi-process runtime, each in RESULTS/<name>/ (the scenario
    file actually run in RESULTS/scenarios/), and keeps count of the runs and their wall time."""

    def __init__(self, bin_dir, results, tag, reuse=False):
        self.bin, self.results, self.tag, self.reuse = bin_dir, results, tag, reuse
        self.env = dict(os.environ)
        self.env.setdefault("CYCLONEDDS_URI", "file://" + os.path.join(ROOT, "configs", "dds", "localhost.xml"))
        self.count = 0
        self.wall = 0.0
        os.makedirs(os.path.join(results, "scenarios"), exist_ok=True)

    def run(self, name, scenario, may_fault=False):
        """Writes the scenario and runs it; returns (results folder, wall time in s). A run that
        ends in a fault, or `error` on the plant's divergence check, is an error unless `may_fault`
        (a run meant to show a law failing). With `reuse`, a finished folder is read
        instead of run again (for editing a page only)."""
        path = os.path.join(self.results, "scenarios", name + ".json")
        with open(path, "w") as f:
            json.dump(scenario, f, indent=1)
        out = os.path.join(self.results, name)
        self.count += 1
        if self.reuse and os.path.exists(os.path.join(out, "summary.json")):
            return out, 0.0
        rid = "%s_%s_%d" % (self.tag, "".join(c if c.isalnum() else "_" for c in name), os.getpid())
        t0 = time.time()
        p = subprocess.run([os.path.join(self.bin, "ffsr"), "run", path, "--out", out, "--run-id", rid, "--quiet", "--no-plot", "--force"],
                           env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        wall = time.time() - t0
        self.wall += wall
        diverged = p.returncode == 1 and "plant diverged" in p.stdout
        if p.returncode != 0 and not (may_fault and (p.returncode == 2 or diverged)):
            raise RuntimeError("ffsr run %s failed (%d):\n%s" % (path, p.returncode, p.stdout))
        print("  %-40s %5.1f s" % (name, wall), flush=True)
        return out, wall


def save_figure(fig, folder, name, tight=False):
    """Saves `fig` as docs/results/FOLDER/NAME; returns its path relative to docs/."""
    os.makedirs(os.path.join(ROOT, "docs", "results", folder), exist_ok=True)
    if tight:
        fig.tight_layout()
    fig.savefig(os.path.join(ROOT, "docs", "results", folder, name), dpi=110)
    plt.close(fig)
    return "results/%s/%s" % (folder, name)
