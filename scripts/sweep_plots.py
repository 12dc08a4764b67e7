#!/usr/bin/python3
"""plots/ of a sweep folder: what the dispersions did to each metric.

    ffsr-sweep-plots SWEEP_DIR        (`ffsr sweep` calls it unless --no-plot)

Reads SWEEP_DIR/sweep.csv and writes into SWEEP_DIR/plots/:
  hist_METRIC.png            the metric's histogram over the variants that completed (and how
                             many of them left it undefined, e.g. never settled);
  scatter_METRIC__KEY.png    the metric against each varied key (a grid key or a draw), the
                             variants that did not complete marked at the bottom;
  end_reasons.png            how the variants ended.
Uses Debian's python3-matplotlib; exits 3 with one line if it is not there.
"""
import csv
import os
import re
import sys

try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError as e:
    print("ffsr-sweep-plots: matplotlib is not available (%s); apt-get install python3-matplotlib" % e, file=sys.stderr)
    sys.exit(3)

FIXED = ("variant", "end_reason", "end_detail", "steps", "state_log_sha256")


def number(text):
    try:
        return float(text)
    except ValueError:
        return None


def safe(name):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name.strip("/"))


def main(argv):
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 64
    folder = argv[1]
    with open(os.path.join(folder, "sweep.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        print("ffsr-sweep-plots: sweep.csv has no variants", file=sys.stderr)
        return 1
    columns = list(rows[0].keys())
    metrics = [c for c in columns if c.startswith("metric.")]
    keys = [c for c in columns if c not in FIXED and not c.startswith("metric.")]
    out = os.path.join(folder, "plots")
    os.makedirs(out, exist_ok=True)
    done = [r for r in rows if r["end_reason"] == "completed"]
    written = 0

    reasons = {}
    for r in rows:
        reasons[r["end_reason"]] = reasons.get(r["end_reason"], 0) + 1
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.bar(list(reasons), list(reasons.values()), color="tab:blue")
    ax.set_ylabel("variants")
    ax.set_title("how the %d variants ended" % len(rows))
    fig.tight_layout()
    fig.savefig(os.path.join(out, "end_reasons.png"), dpi=90)
    plt.close(fig)
    written += 1

    for m in metrics:
        values = [number(r[m]) for r in done]
        defined = [v for v in values if v is not None]
        fig, ax = plt.subplots(figsize=(6, 4))
        if defined:
            ax.hist(defined, bins=min(40, max(5, len(defined) // 5)), color="tab:blue")
        ax.set_xlabel(m[len("metric."):])
        ax.set_ylabel("variants")
        ax.set_title("%s: %d completed, %d undefined, %d did not complete"
                     % (m[len("metric."):], len(defined), len(values) - len(defined), len(rows) - len(done)), fontsize=9)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "hist_%s.png" % safe(m[len("metric."):])), dpi=90)
        plt.close(fig)
        written += 1
        for k in keys:
            xs = [number(r[k]) for r in rows]
            if any(x is None for x in xs):
                continue  # a grid of non-numbers (e.g. controller types): the histogram says it
            fig, ax = plt.subplots(figsize=(6, 4))
            ok = [(number(r[k]), number(r[m])) for r in done if number(r[m]) is not None]
            bad = [number(r[k]) for r in rows if r["end_reason"] != "completed"]
            if ok:
                ax.scatter([p[0] for p in ok], [p[1] for p in ok], s=10, color="tab:blue", label="completed")
            if bad:
                low = min([p[1] for p in ok], default=0.0)
                ax.scatter(bad, [low] * len(bad), s=25, marker="x", color="tab:red", label="did not complete")
            ax.set_xlabel(k)
            ax.set_ylabel(m[len("metric."):])
            if ok or bad:
                ax.legend(fontsize=8)
            fig.tight_layout()
            fig.savefig(os.path.join(out, "scatter_%s__%s.png" % (safe(m[len("metric."):]), safe(k))), dpi=90)
            plt.close(fig)
            written += 1
    print("ffsr-sweep-plots: %d plots in %s" % (written, out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
