"""The Chapter 4 set-point (configs/ch4_setpoint_avsc.json, the default scenario before the mission)
runs to `completed` as separate processes, with a state for every step, in under a minute,
conserving momentum (no external force or torque).
With --pin-cpus each process runs where the launcher put it, and the state log is the same."""
import math
import os
import time

import harness as h

d = h.scratch("setpoint_processes")
t0 = time.time()
code, s, out = h.run(os.path.join(h.ROOT, "configs", "ch4_setpoint_avsc.json"), os.path.join(d, "run"), tag="dflt")
wall = time.time() - t0
h.check(code == 0 and s and s["end_reason"] == "completed", "the set-point scenario completes (exit %s)" % code, out)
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

# --pin-cpus: the plant alone on the first CPU, the controller and the orchestrator (nice 19) on
# the rest; the physics does not move.
out_p = os.path.join(d, "pinned")
p, rid = h.start_run(os.path.join(h.ROOT, "configs", "ch4_setpoint_avsc.json"), out_p, "--paused", "--pin-cpus", tag="pin")
h.wait_until_paused(rid)
cpus = sorted(os.sched_getaffinity(0))
placed = {}
for who in ("plant", "avsc"):
    placed[who] = sorted(os.sched_getaffinity(h.pid_of(out_p, who)))
orch = h.processes_of(rid, "ffsr-orchestrator")
placed["orchestrator"] = sorted(os.sched_getaffinity(orch[0])) if orch else None
orch_nice = os.getpriority(os.PRIO_PROCESS, orch[0]) if orch else None
h.ffsr("ctl", "resume", "--run", rid)
stdout, stderr = p.communicate(timeout=120)
sp = h.read_summary(out_p)
if len(cpus) >= 2:
    h.check(placed["plant"] == cpus[:1] and placed["avsc"] == cpus[1:2] and placed["orchestrator"] == cpus[1:] and orch_nice == 19,
            "--pin-cpus: plant on CPU %s, controller on %s, orchestrator on %s at nice %s" % (placed["plant"], placed["avsc"],
                                                                                          placed["orchestrator"], orch_nice))
else:
    h.check("not pinning" in stderr and placed["plant"] == cpus, "--pin-cpus on one CPU: says so and does not pin", stderr)
h.check(p.returncode == 0 and sp and sp["state_log_sha256"] == s["state_log_sha256"],
        "--pin-cpus: completes with the same state log (%s)" % (sp and sp["state_log_sha256"][:12]), stdout + stderr)
h.done()
