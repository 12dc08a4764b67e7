"""Saturation the user can see (issue 14, item 8). The capture attitude law clips its wheel
torques to the wheels' limits before it sends them, so the plant never cuts anything itself:
still the state's `wheel_torque_saturated_k` says when an applied torque sits at its limit,
and the law's `torques_clipped {1}` diagnostic says how many it cut. On pd_reach's robot
(5 N m wheels) with an attitude goal, every step's count of saturated wheels in State{k+1} is
the law's count for step k; in processes and in one process alike. With wheels that can give
what the law asks, both stay 0."""
import copy
import csv
import os

import harness as h

d = h.scratch("saturation")
base = h.load_default()
base["controllers"].append({"id": "base", "type": "capture_base_attitude",
                            "params": {"kp": [4, 4, 4], "kd": [4, 4, 4], "goal_deg": [10, -5, 8]}})
base["phases"] = [{"name": "reach", "assign": {"wheels": "base", "joints": "joint_pd"},
                   "exits": [{"to": "end", "after_s": 8}]}]
m = len(base["robot"]["wheels"])


def counts(out):
    """Per step: wheels flagged saturated in the state, and the law's clip count (None past its last command)."""
    with open(os.path.join(out, "state.csv")) as f:
        states = list(csv.DictReader(f))
    with open(os.path.join(out, "diagnostics_base.csv")) as f:
        diag = {int(r["step {1}"]): float(r["torques_clipped {1}"]) for r in csv.DictReader(f)}
    flagged = [sum(int(r["wheel_torque_saturated_%d {1}" % (k + 1)]) for k in range(m)) for r in states]
    return flagged, [diag.get(k) for k in range(len(states))]


def check_run(name, scenario, *extra, saturates):
    out = os.path.join(d, name)
    code, s, text = h.run(h.write_scenario(d, name, scenario), out, *extra, tag="sat")
    h.check(code == 0 and s and s["end_reason"] == "completed", "%s: completes" % name, text[-1500:])
    flagged, clipped = counts(out)
    # State{k+1} carries the torques of step k: the law's step-k count.
    pairs = list(zip(flagged[1:], clipped[:-1]))
    h.check(flagged[0] == 0 and all(f == c for f, c in pairs),
            "%s: each state's saturated wheels = the law's torques_clipped of the step before" % name,
            [(k, f, c) for k, (f, c) in enumerate(pairs) if f != c][:10])
    n_sat = sum(1 for f in flagged if f)
    if saturates:
        h.check(n_sat >= 50 and n_sat < len(flagged) - 50,
                "%s: saturates at first (%d of %d steps), then not" % (name, n_sat, len(flagged)))
    else:
        h.check(n_sat == 0 and all(c == 0 for c in clipped[:-1]), "%s: nothing saturates: flags and torques_clipped 0" % name)
    return flagged


a = check_run("processes", base, saturates=True)
b = check_run("in_process", base, "--in-process", saturates=True)
h.check(a == b, "the same flags in processes and in one process")
strong = copy.deepcopy(base)
for w in strong["robot"]["wheels"]:
    w["torque_limit_Nm"] = 1000
check_run("strong_wheels", strong, "--in-process", saturates=False)
h.done()
