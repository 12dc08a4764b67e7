"""The README's main job: configs/default.json runs to `completed` as separate processes, with
a state for every step, in under a minute, conserving momentum (no external force or torque)."""
import math
import os
import time

import harness as h

d = h.scratch("default_scenario")
t0 = time.time()
code, s, out = h.run(os.path.join(h.ROOT, "configs", "default.json"), os.path.join(d, "run"), tag="dflt")
wall = time.time() - t0
h.check(code == 0 and s and s["end_reason"] == "completed", "default scenario completes (exit %s)" % code, out)
h.check(wall < 60, "it finishes in under a minute here (%.1f s)" % wall)
names, rows = h.read_state(os.path.join(d, "run"))
h.check([int(r["step"]) for r in rows] == list(range(s["steps"] + 1)), "a state for every step 0..%d" % s["steps"])
h.check(s["faults"] == [] and s["rejected_samples"] == 0, "no fault, no rejected sample")
scale_L = max(r["max_body_L"] for r in rows)
scale_P = max(r["max_body_P"] for r in rows)
dL = max(math.sqrt(sum((r["L_" + a] - rows[0]["L_" + a]) ** 2 for a in "xyz")) for r in rows)
dP = max(math.sqrt(sum((r["P_" + a] - rows[0]["P_" + a]) ** 2 for a in "xyz")) for r in rows)
h.check(dL / scale_L < 1e-8 and dP / scale_P < 1e-8,
        "momentum conserved: angular %.1e, linear %.1e (relative to the largest body momentum)" % (dL / scale_L, dP / scale_P))
h.done()
