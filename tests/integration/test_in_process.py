"""`ffsr run --in-process` (plant, phases and controllers in one process, the same code, no
middleware) against the lockstep runtime (separate processes over Cyclone DDS): for scenarios
with a schedule swap, shadows, event guards and the Chapter 5 contact and latch, the state logs
are bit-identical, and so are the phases, the assignments, every applied and shadow command
and every diagnostics row, and summary.json's `metrics`. Wall times are printed, not asserted."""
import glob
import json
import os

import harness as h

d = h.scratch("in_process")


def rows(path):
    """A CSV file's header and its rows, sorted, without `unapplied` rows (the lockstep
    runtime records the last step's commands only if they arrive before the end)."""
    with open(path) as f:
        lines = f.read().splitlines()
    return lines[0], sorted(l for l in lines[1:] if ",unapplied" not in l)


for name in ("ch4_setpoint_avsc", "pd_reach", "ch4_swap_csmc_to_avsc", "ch4_shadow_asmc", "ch5_ex1_capture"):
    scenario = os.path.join(h.ROOT, "configs", name + ".json")
    code_a, a, text_a = h.run(scenario, os.path.join(d, name + "_in_process"), "--in-process", tag="ip")
    code_b, b, text_b = h.run(scenario, os.path.join(d, name + "_processes"), tag="mp")
    h.check(code_a == 0 and code_b == 0 and a and b and a["end_reason"] == b["end_reason"] == "completed"
            and a.get("mode") == "in-process", "%s: both complete" % name, text_a + text_b)
    if not (a and b):
        continue
    h.check(a["state_log_sha256"] == b["state_log_sha256"] and a["steps"] == b["steps"],
            "%s: state log bit-identical to the multi-process run (%d steps, %s)" % (name, a["steps"], a["state_log_sha256"][:16]))
    h.check(a["phases"] == b["phases"] and a["assignments"] == b["assignments"],
            "%s: same phases and channel hand-overs" % name)
    with open(scenario) as f:
        declared = [m["name"] for m in json.load(f).get("metrics", [])]
    h.check(a.get("metrics") == b.get("metrics") and sorted(a["metrics"]) == sorted(declared),
            "%s: the same metrics in one process and as separate processes (%d declared: %s)"
            % (name, len(declared), ", ".join("%s=%s" % kv for kv in sorted(a.get("metrics", {}).items())[:4])),
            "%s\n%s" % (a.get("metrics"), b.get("metrics")))
    files = ["commands.csv"] + [os.path.basename(p) for p in glob.glob(os.path.join(d, name + "_processes", "diagnostics_*.csv"))]
    same, extra = True, 0
    for f in files:
        (ha, ra), (hb, rb) = rows(os.path.join(d, name + "_in_process", f)), rows(os.path.join(d, name + "_processes", f))
        # A shadow is never waited for: its rows for the last integrated step may miss in the
        # lockstep run (the run ended first). Anything else must be identical.
        only = sorted(set(ra) - set(rb))
        extra += len(only)
        same = same and ha == hb and set(rb) <= set(ra) and all(
            int(r.split(",")[1]) == a["steps"] - 1 and ",shadow" in r for r in only)
    h.check(same, "%s: every command (active and shadow) and diagnostics row identical (%s; %d late shadow rows)"
            % (name, ", ".join(files), extra))
    print("  %s: wall %.2f s in one process, %.2f s as separate processes" % (name, a["wall_time_s"], b["wall_time_s"]))

p = h.ffsr("run", os.path.join(h.ROOT, "configs", "ch4_setpoint_avsc.json"), "--in-process", "--paused", "--out", os.path.join(d, "refused"))
h.check(p.returncode != 0 and "--in-process" in p.stderr, "--in-process refuses --paused with a clear error: %s" % p.stderr.strip()[:200])
h.done()
